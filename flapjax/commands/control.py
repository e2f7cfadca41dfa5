"""``flapjax control``: per-wingbeat LQR of the 3D hover model (Vejdani et al. 2022, Secs. 5.2, 6).

The pipeline is :func:`flapjax.control.run`; this module only wires it to the CLI.
"""

from __future__ import annotations

HELP = "optimise per-wingbeat LQR weights at the hover limit cycle and simulate closed-loop recovery"
EXAMPLE = "flapjax control configs/control.toml --out results/control"


def add_arguments(parser):
    from ._runner import add_study_arguments

    add_study_arguments(parser, "control", "configs/control.toml (and configs/vejdani2022.toml)")


def run(args) -> int:
    from ..control import run as run_control
    from ._runner import run_study

    return run_study(args, "control", "control", run_control)
