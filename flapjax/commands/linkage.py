"""``flapjax linkage``: four-bar flapping linkage analysis and link-length design (Vejdani et al. 2022,
Sec. 2): :func:`flapjax.linkage.run` on the config, saved into ``--out``."""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command("linkage")
