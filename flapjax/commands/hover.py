"""``flapjax hover``: hovering limit cycle of the 3D two-winged robot (Vejdani et al. 2022).

The pipeline is :func:`flapjax.hover.run`; this module only wires the CLI to it.
"""

from __future__ import annotations

HELP = "find the 3D hovering limit cycle (multiple shooting), its Floquet multipliers and loads"
EXAMPLE = "flapjax hover configs/vejdani2022.toml --out results/hover"


def add_arguments(parser):
    from ._runner import add_study_arguments

    add_study_arguments(parser, "hover", "configs/vejdani2022.toml")


def run(args) -> int:
    from ..hover import run as run_hover
    from ._runner import run_study

    return run_study(args, "hover", "hover", run_hover)
