"""Vejdani et al. (2022) Figs. 1 and 3: the four-bar linkage before and after
its design."""
import sys
from pathlib import Path

from flapjax import linkage

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
# configs/linkage.toml, two starts
study = linkage.run({"design": {"starts": 2, "baseline": False}})
for name in ("mechanism.png", "fig3_phidot_vs_phi.png", "phi_G_vs_beta.png"):
    study.figures[name](out / name)
print(study.headline)
