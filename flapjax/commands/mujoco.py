"""``flapjax mujoco``: fly the vehicle's hovering limit cycle in MuJoCo with flapjax's aerodynamics and motor
voltage (:func:`flapjax.mujoco.run`), and compare it with flapjax's own wingbeat; saved into ``--out``."""

from __future__ import annotations

from ._runner import add_study_arguments, run_study

HELP = "fly the vehicle's hover in MuJoCo (exported model, flapjax's aerodynamics and motors) against flapjax"
EXAMPLE = "flapjax mujoco configs/vehicle_direct.toml --out results/mujoco"


def add_arguments(p):
    add_study_arguments(p, "vehicle", "configs/vehicle_direct.toml (and configs/vejdani2022.toml)")
    p.add_argument("--hover", default=None, metavar="DIR",
                   help="take the hover (x_star, u_star, period_s) from a finished `flapjax vehicle` run's folder "
                        "instead of solving the limit cycle again")
    p.add_argument("--wingbeats", type=int, default=1, help="wingbeats flown in MuJoCo (default 1)")
    p.add_argument("--steps", type=int, default=2000, help="MuJoCo RK4 steps per wingbeat (default 2000)")
    p.add_argument("--recovery", action="store_true",
                   help="also fly the --hover run's LQR from its 5 deg pitch perturbation (recovery.wingbeats) and "
                        "compare the wingbeats to 1 %% with flapjax's")


def run(args) -> int:
    from ..config import ConfigError

    if args.wingbeats < 1 or args.steps < 100:
        raise ConfigError("<command line>", "--wingbeats" if args.wingbeats < 1 else "--steps",
                          "must be >= 1 (wingbeats) and >= 100 (steps)")
    from ..mujoco import run as study

    return run_study(args, "mujoco", "vehicle", study, hover=args.hover, wingbeats=args.wingbeats, steps=args.steps,
                     recovery=args.recovery)
