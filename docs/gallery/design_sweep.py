"""A batch design sweep: 2,000 random spring, gear and wing-size designs of
wing 6 and their Pareto front."""
import sys
from pathlib import Path

from flapjax import design

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
study = design.run({"design": {"wing": "6"},
                    "sweep": {"random_samples": 2000, "random": {
                        "actuator.spring.stiffness": [0.002, 0.03],
                        "actuator.gear.ratio": [5.0, 25.0],
                        "wings.span": ["40 mm", "70 mm"],
                        "wings.chord": ["8 mm", "16 mm"]}}})
for name in ("pareto.png", "sweep_sensitivity.png"):
    study.figures[name](out / name)
print(study.headline)
