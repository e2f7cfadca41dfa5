"""Co-design of Table I wing 6: spring and gear for maximum lift at 6 V,
amplitude <= 60 deg."""
import sys
from pathlib import Path

from flapjax import design

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
study = design.run({"design": {
    "wing": "6", "starts": 4, "grid_points": 60, "check_sensitivities": False,
    "variables": {"actuator.spring.stiffness": [0.001, 0.05],
                  "actuator.gear.ratio": [4.0, 30.0]}}})
for name in ("landscape.png", "sensitivity.png"):
    study.figures[name](out / name)
print(study.headline)
