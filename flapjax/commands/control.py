"""``flapjax control``: per-wingbeat LQR of the 3D hover model (Vejdani et al. 2022, Secs. 5.2, 6).

The pipeline is :func:`flapjax.control.run`; this module only wires it to the CLI.
"""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command(
    "control",
    "optimise per-wingbeat LQR weights at the hover limit cycle and simulate closed-loop recovery",
    "flapjax control configs/control.toml --out results/control",
    "configs/control.toml (and configs/vejdani2022.toml)",
)
