"""``flapjax linkage``: four-bar flapping linkage analysis and link-length design.

Vejdani et al. 2022, Sec. 2: runs :func:`flapjax.linkage.run` on the config (merged over
the shipped configs/linkage.toml) and saves the study into ``--out``.
"""

from __future__ import annotations

from ._runner import add_study_arguments, run_study

HELP = "four-bar flapping linkage: kinematics, symmetry design of L1..L4, motor profiles"
EXAMPLE = "flapjax linkage configs/linkage.toml --out results/linkage"


def add_arguments(parser) -> None:
    add_study_arguments(parser, "linkage", "configs/linkage.toml")


def run(args) -> int:
    from .. import linkage

    return run_study(args, "linkage", "linkage", linkage.run)
