"""The motor-driven vehicle (direct drive): its hovering limit cycle, the
power flow of its motors and its closed-loop recoveries."""
import sys
from pathlib import Path

from flapjax import vehicle

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
study = vehicle.run("configs/vehicle_direct.toml")  # the shipped settings
for name in ("wingbeat.png", "power_flow.png", "recovery.png"):
    study.figures[name](out / name)
print(study.headline)
