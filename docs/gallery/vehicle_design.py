"""Vehicle co-design (quick settings): spring, gear, wing and LQR weights of
the direct-drive vehicle for the least hover power, and 27 designs around
it."""
import sys
from pathlib import Path

from flapjax import config, design

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
grid = {"spring_stiffness": {"start": 4.5e-3, "stop": 7.5e-3, "num": 3},
        "gear_ratio": {"start": 8.0, "stop": 13.0, "num": 3},
        "wing_span": {"start": 65.0, "stop": 85.0, "num": 3}}
# configs/vehicle_sweep.toml with the co-design marked, coarse and quick
cfg = config.load("vehicle_design", "configs/vehicle_sweep.toml", {
    "design": {"quick": True},
    "sweep": {"co_design": True, "lqr_candidates": 4, "chunk_size": 27,
              "grid": grid}})
study = design.run(cfg)
study.figures["pareto.png"](out / "vehicle_pareto.png")
print(study.headline)
