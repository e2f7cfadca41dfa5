"""``flapjax vehicle``: the motor-driven vehicle's hovering limit cycle, Floquet multipliers and full-state
LQR: :func:`flapjax.vehicle.run` on the config, saved into ``--out``."""

from ._runner import study_command

HELP, EXAMPLE, add_arguments, run = study_command("vehicle")
