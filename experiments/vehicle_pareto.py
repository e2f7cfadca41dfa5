"""Vehicle sweep: the Pareto front of hover power against closed-loop spectral radius (issue 14).

Run:  XLA_FLAGS=--xla_force_host_platform_device_count=2 python experiments/vehicle_pareto.py \
          [CONFIG] [--out DIR] [--codesign results/vehicle_design/summary.json]

Public API only. Runs the vehicle sweep of CONFIG (default ``configs/vehicle_sweep.toml``: 1,000
designs, K_s x N_g x span, 10 x 10 x 10) with ``flapjax.design.run_vehicle_design``: every design
hovers (Newton, continuation from its nearest solved neighbour), and gets its power and the smallest
closed-loop spectral radius over 16 LQR weight sets. Saves the run (designs.csv, summary.json,
chunks/ for resuming) in ``--out`` unless a finished run is there (then only its chunks are read, e.g. of
``flapjax design configs/vehicle_sweep.toml --out DIR``) and draws ``vehicle_pareto.png``: every hovering design, those
within the stroke, voltage and current limits, the front of (power, rho) among them, the sequential
design and, with ``--codesign``, the co-design optimum of a finished ``flapjax design
configs/vehicle_design.toml`` run. Prints the front.

Check (exit 1 if it fails): three designs (the best feasible one, the front's smallest rho, the median
design) are re-solved by the co-design's own chain (``VehicleDesignProblem.info``: line-search and
optimistix Newton to 1e-11 from the base cycle, not the sweep's continuation) with the sweep's chosen
LQR weights; power and spectral radius agree to 1e-6 relative.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import flapjax  # noqa: F401  (float64)
from flapjax import design


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default="configs/vehicle_sweep.toml")
    ap.add_argument("--out", default="results/vehicle_pareto", help="output folder (chunks resume an interrupted run)")
    ap.add_argument("--codesign", default=None, help="summary.json of a vehicle co-design run, marked on the figure")
    a = ap.parse_args()
    out = Path(a.out)
    study = design.run_vehicle_design(a.config, out=out)
    if not (out / "summary.json").exists():  # a finished run in --out (its chunks reused) is left as it is
        study.save(out)
    sw = study.data["sweep"]
    seq = study.summary["baseline_sequential"]
    marks = [("sequential design", seq["spectral_radius_grouped_weights"], seq["objective"], "ks")]
    if a.codesign:
        cd = json.loads(Path(a.codesign).read_text())
        marks.append(("co-design optimum", cd["optimum"]["spectral_radius"], cd["objective"]["optimum"], "r*"))
    from flapjax.design.vehicle._plots import vehicle_pareto

    ok = sw["status"] == 0
    rho_max = float(study.summary["problem"]["limits"]["spectral_radius"])
    vehicle_pareto(sw["power_W"], sw["spectral_radius"], ok, sw["within"], sw["pareto"], rho_max,
                   out / "vehicle_pareto.png", marks)
    print(study.headline)
    i = np.flatnonzero(sw["pareto"])
    i = i[np.argsort(sw["spectral_radius"][i])]
    names = study.summary["sweep"]["paths"]
    print(f"{'rho':>8} {'power W':>9} {'V peak':>7} " + " ".join(f"{n:>16}" for n in names))
    cols = study.tables["designs.csv"]
    for j in i:
        print(f"{sw['spectral_radius'][j]:8.4f} {sw['power_W'][j]:9.4f} {sw['voltage_peak_V'][j]:7.3f} "
              + " ".join(f"{cols[n][j]:16.5g}" for n in names))
    print(f"figure: {out / 'vehicle_pareto.png'}")

    problem = study.data["problem"]
    cands = np.asarray(study.summary["sweep"]["lqr_candidates"]["log_weights"])
    feas = np.flatnonzero(sw["feasible"])
    picks = {"best feasible": int(feas[np.argmin(sw["power_W"][feas])]) if feas.size else None,
             "front, smallest rho": int(i[0]) if i.size else None,
             "median design": int(np.flatnonzero(ok)[np.sum(ok) // 2])}
    worst = 0.0
    for label, j in picks.items():
        if j is None:
            continue
        w = cands[int(sw["lqr_candidate"][j])]  # all design.WEIGHT_GROUPS, in order (the shipped file: all variables)
        x = np.concatenate([sw["X"][j], [w[list(design.WEIGHT_GROUPS).index(n)] for n in problem.weight_names]])
        ref = problem.info(x)
        e_p = abs(ref["power_W"] / sw["power_W"][j] - 1.0)
        e_r = abs(ref["spectral_radius"] / sw["spectral_radius"][j] - 1.0)
        worst = max(worst, e_p, e_r)
        print(f"check {label} (design {j}): power {sw['power_W'][j]:.9g} vs {ref['power_W']:.9g} W ({e_p:.1e}), "
              f"rho {sw['spectral_radius'][j]:.9g} vs {ref['spectral_radius']:.9g} ({e_r:.1e}), re-solve {ref['status']}")
    print(f"re-solve check: max relative difference {worst:.1e} (limit 1e-6): {'passed' if worst <= 1e-6 else 'FAILED'}")
    return 0 if worst <= 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
