"""``flapjax export``: write a vehicle config as a simulator model file (MJCF for MuJoCo,
:func:`flapjax.vehicle.to_mjcf`).

The config is a ``vehicle`` config (merged over the shipped ``configs/vehicle_direct.toml``). An existing
``--out`` is kept unless ``--force``. The actuators' control range comes from ``motor.voltage_max``.
"""

from __future__ import annotations

import sys
from pathlib import Path

HELP = "export a vehicle as a MuJoCo (MJCF) model: free body, stroke hinges, springs, stops, drive inertia, motors"
EXAMPLE = "flapjax export configs/vehicle_direct.toml --format mjcf --out vehicle.xml"


def add_arguments(p):
    p.add_argument("config", nargs="?", default=None, metavar="CONFIG",
                   help="vehicle TOML merged over the shipped configs/vehicle_direct.toml (default: that file alone)")
    p.add_argument("--format", default="mjcf", choices=["mjcf"], help="model format (default mjcf)")
    p.add_argument("--out", default=None, metavar="FILE", help="output file (default: vehicle.xml)")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.add_argument("--stops", default="limit", choices=["limit", "force"],
                   help="stroke stops as MuJoCo joint limits (limit, default) or as a range only, their smooth "
                        "contact torque left to the caller (force; what flapjax.mujoco uses)")
    p.add_argument("--timestep", type=float, default=None, metavar="S",
                   help="MuJoCo RK4 time step [s] (default 2.5e-5)")


def run(args) -> int:
    from ..config import ConfigError
    from ..progress import info
    from ..vehicle import load_config, to_mjcf, vehicle_params_from_config
    from ..vehicle._mjcf import DEFAULT_TIMESTEP

    out = Path(args.out if args.out is not None else "vehicle.xml")
    if out.exists() and not args.force:
        raise ConfigError(out, "--out", "exists; use --force to replace it")
    if out.is_dir():
        raise ConfigError(out, "--out", "is a folder; name a file")
    if not out.parent.is_dir():
        raise ConfigError(out, "--out", f"folder {out.parent} does not exist")
    dt = DEFAULT_TIMESTEP if args.timestep is None else args.timestep
    if not dt > 0:
        raise ConfigError("<command line>", "--timestep", f"must be positive, got {dt}")
    cfg = load_config(args.config)
    params = vehicle_params_from_config(cfg)
    try:
        text = to_mjcf(params, stops=args.stops, timestep=dt, voltage_max=cfg.values["motor"]["voltage_max"])
    except ValueError as e:
        raise ConfigError(args.config or "configs/vehicle_direct.toml", "<vehicle>", str(e)) from None
    out.write_text(text)
    drive = cfg.values["drive"]["kind"]
    print(f"export: {drive} vehicle as MJCF -> {out}")
    if drive == "fourbar":
        print("note: the four-bar's crank-to-stroke map is not in the file (see flapjax.vehicle.to_mjcf)",
              file=sys.stderr)
    info("units SI, frames: flapjax's (x forward, y left, z up); see docs/guide/mujoco.md")
    return 0
