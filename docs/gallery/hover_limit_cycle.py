"""Vejdani et al. (2022) Fig. 7 and Sec. 4: a hovering limit cycle of the
8-DoF model."""
import sys
from pathlib import Path

from flapjax import hover
from flapjax.io import write_json

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
# Table 1, coarse steps
study = hover.run({"aero": {"n_segments": 4}, "limit_cycle": {"steps": 6}})
for name in ("wing_kinematics.png", "aero_loads.png"):
    study.figures[name](out / name)
# reused by lqr_recovery.py
write_json(out / "hover_jacobians.json", study.files["jacobians.json"])
print(study.headline)
