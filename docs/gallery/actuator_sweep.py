"""Zhang & Deng (2017) Figs. 7(d), 8, 9 and 11(d): the ten Table I wings at
6 V."""
import sys
from pathlib import Path

from flapjax import actuator

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
# the shipped configs/zhang2017.toml on a 0.5 Hz grid
study = actuator.run({"frequency": {"step": 0.5}})
for name in ("fig8_frequency_response.png", "fig7d_amplitudes.png",
             "fig9_characteristic.png", "fig11cd_peak_frequencies.png"):
    study.figures[name](out / name)
print(study.headline)
