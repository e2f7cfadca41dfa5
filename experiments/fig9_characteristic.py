"""Zhang & Deng Fig. 9: characteristic frequencies and lifts per wing (simulation, 0.1 Hz grid refined).

Prints the acceptance figures: max-velocity, max-lift and max-efficiency frequencies
relative to f_n, and the peak-amplitude frequency against f_n.

    python experiments/fig9_characteristic.py [CONFIG] [--out DIR]
"""

import matplotlib.pyplot as plt

from _common import out_dir, parse, study, table
from flapjax.actuator import fig9

args = parse(__doc__)
st = study(args.config)
rows, worst = [], [0.0, 0.0, 0.0]
for w in st.wings():
    fn = w["f_natural_hz"]
    rel = [100 * (w[k] / fn - 1) for k in ("f_max_velocity_hz", "f_max_lift_hz", "f_max_efficiency_hz")]
    worst = [max(a, abs(b)) for a, b in zip(worst, rel)]
    rows.append([w["name"], fn, w["f_peak_amplitude_hz"], w["f_max_velocity_hz"], w["f_max_lift_hz"], w["f_max_efficiency_hz"], *rel, 1e3 * w["lift_at_peak_amplitude_N"], 1e3 * w["max_lift_N"]])
table(rows, ["wing", "f_n", "f_peakA", "f_maxV", "f_maxL", "f_maxE", "dV %", "dL %", "dE %", "L@peak mN", "Lmax mN"])
print(f"max |f_maxV/f_n - 1| = {worst[0]:.3f} %   max |f_maxL/f_n - 1| = {worst[1]:.3f} %   max |f_maxE/f_n - 1| = {worst[2]:.3f} %")
print("peak-amplitude frequency below f_n for every wing:", all(w["f_peak_amplitude_hz"] < w["f_natural_hz"] for w in st.wings()))
p = out_dir(args.out) / "fig9_characteristic.png"
fig9(st).savefig(p, dpi=120)
plt.close("all")
print(f"wrote {p}")
