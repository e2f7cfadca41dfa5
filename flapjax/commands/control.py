"""``flapjax control``: per-wingbeat LQR of the 3D hover model (Vejdani et al. 2022, Sec. 5.2):
:func:`flapjax.control.run` on the config, saved into ``--out``."""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command("control")
