"""``flapjax linkage``: four-bar flapping linkage analysis and link-length design.

Vejdani et al. 2022, Sec. 2: runs :func:`flapjax.linkage.run` on the config (merged over
the shipped configs/linkage.toml) and saves the study into ``--out``.
"""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command(
    "linkage",
    "four-bar flapping linkage: kinematics, symmetry design of L1..L4, motor profiles",
    "flapjax linkage configs/linkage.toml --out results/linkage",
    "configs/linkage.toml",
)
