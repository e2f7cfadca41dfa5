"""``flapjax hover``: the hovering limit cycle of the 3D two-winged robot (Vejdani et al. 2022,
Secs. 3-5.1): :func:`flapjax.hover.run` on the config, saved into ``--out``."""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command("hover")
