"""Zhang & Deng Fig. 7(d): predicted vs simulated amplitude at ω_n (eq. (38)) and at ω_p (eqs. (31)+(34)).

    python experiments/fig7d_amplitudes.py [CONFIG] [--out DIR]
"""

import matplotlib.pyplot as plt

from _common import out_dir, parse, study, table
from flapjax.actuator import fig7d

args = parse(__doc__)
st = study(args.config)
rows = []
for w in st.wings():
    rows.append(
        [
            w["name"],
            w["amplitude_at_natural_deg"],
            w["amplitude_at_natural_predicted_deg"],
            100 * (w["amplitude_at_natural_predicted_deg"] / w["amplitude_at_natural_deg"] - 1),
            w["amplitude_at_peak_deg"],
            w["amplitude_at_peak_predicted_deg"],
            100 * (w["amplitude_at_peak_predicted_deg"] / w["amplitude_at_peak_deg"] - 1),
        ]
    )
table(rows, ["wing", "A_n sim", "A_n (38)", "err %", "A_p sim", "A_p pred", "err %"])
p = out_dir(args.out) / "fig7d_amplitudes.png"
fig7d(st).savefig(p, dpi=120)
plt.close("all")
print(f"wrote {p}")
