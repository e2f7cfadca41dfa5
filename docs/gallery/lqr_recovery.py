"""Vejdani et al. (2022) Sec. 5.2, Fig. 8: per-wingbeat LQR and a nose-down
pitch recovery."""
import sys
from pathlib import Path

from flapjax import control

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
# from hover_limit_cycle.py (same model settings); else solved here
cycle = out / "hover_jacobians.json"
study = control.run({
    "aero": {"n_segments": 4}, "limit_cycle": {"steps": 6},
    "control": {"limit_cycle_file": str(cycle) if cycle.exists() else ""},
    "optimiser": {"starts": 2, "steps": 40, "rounds": 4,
                  "baseline_max_evaluations": 200},
    "recovery": {"wingbeats": 20}, "basin": {"samples": 0}})
for name in ("eigenvalues.png", "time_intervals.png", "recovery_errors.png"):
    study.figures[name](out / name)
print(study.headline)
