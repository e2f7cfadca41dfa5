"""``flapjax hover``: hovering limit cycle of the 3D two-winged robot (Vejdani et al. 2022).

The pipeline is :func:`flapjax.hover.run`; this module only wires the CLI to it.
"""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command(
    "hover",
    "find the 3D hovering limit cycle (multiple shooting), its Floquet multipliers and loads",
    "flapjax hover configs/vejdani2022.toml --out results/hover",
    "configs/vejdani2022.toml",
)
