"""Zhang & Deng Fig. 11(c)/(d): simulated peak frequency vs the corrected (eqs. (31)+(34)) and linear predictions.

    python experiments/fig11cd_peak_frequencies.py [CONFIG] [--out DIR]
"""

import matplotlib.pyplot as plt

from _common import out_dir, parse, study, table
from flapjax.actuator import fig11cd

args = parse(__doc__)
st = study(args.config)
rows, ok = [], True
for w in st.wings():
    dc = w["f_peak_corrected_hz"] - w["f_peak_amplitude_hz"]
    dl = w["f_peak_linear_hz"] - w["f_peak_amplitude_hz"]
    ok &= abs(dc) < 0.3 and abs(dc) < abs(dl)
    rows.append([w["name"], w["f_natural_hz"], w["f_peak_amplitude_hz"], w["f_peak_corrected_hz"], dc, w["f_peak_linear_hz"], dl])
table(rows, ["wing", "f_n", "f_peak sim", "corrected", "diff Hz", "linear", "diff Hz"])
print("corrected within 0.3 Hz and closer than linear for every wing:", ok)
p = out_dir(args.out) / "fig11cd_peak_frequencies.png"
fig11cd(st).savefig(p, dpi=120)
plt.close("all")
print(f"wrote {p}")
