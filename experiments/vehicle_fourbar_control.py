"""How fast the four-bar vehicle's LQR recovers a 5° pitch, and what limits it (issue 13), measured.

Run:  .venv/bin/python experiments/vehicle_fourbar_control.py RUN [--config configs/vehicle_fourbar.toml]
      [--samples 3000]

RUN is the output folder of ``flapjax vehicle configs/vehicle_fourbar.toml --out RUN --allow-failures``
(its ``jacobians.json`` and ``summary.json``: the limit cycle, dP/dy, dP/du and the designed gain).
Prints, for the three perturbations of the study (5° pitch, 5° roll, 1 cm altitude):
  * the linear closed loop z_{k+1} = (A - B K) z_k of the designed gain: the scaled error after k beats
    and the states that carry it, and the slowest closed-loop modes;
  * small to large pitch perturbations on the nonlinear model against that linear prediction;
  * a random search over diagonal LQR weights (scipy.linalg.solve_discrete_are; |log q|, |log r| within the
    config's ``lqr.log_weight_bound``) for the smallest linear error after 15 beats, and the nonlinear
    recoveries (40 beats) of the six best weightings.
Works for any ``waveform.level_count`` and with ``lqr.period_input`` (the shipped four-bar: 8 levels per
motor and the period).
Public API only.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import scipy.linalg

import flapjax  # noqa: F401  (float64)
from flapjax import vehicle as vh
from flapjax.config import resolve
from flapjax.control import scale_system, unscale_gain
from flapjax.vehicle import input_scale, state_scale, vehicle_closed_loop, vehicle_recovery_metrics

PERTURBATIONS = ((4, np.deg2rad(5.0), "pitch 5 deg"), (3, np.deg2rad(5.0), "roll 5 deg"), (2, 0.01, "altitude 1 cm"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="output folder of flapjax vehicle configs/vehicle_fourbar.toml")
    ap.add_argument("--config", default="configs/vehicle_fourbar.toml", help="the config RUN was made from")
    ap.add_argument("--samples", type=int, default=3000, help="random weightings searched")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    run = Path(a.run)
    d = json.loads((run / "jacobians.json").read_text())
    s = json.loads((run / "summary.json").read_text())
    cfg = resolve("vehicle", a.config)
    c = cfg.values
    p = vh.vehicle_params_from_config(cfg)
    y, u, T = np.array(d["x_star"]), np.array(d["u_star"]), float(d["period_s"])
    A, B, K = np.array(d["dP_dy"]), np.array(d["dP_du"]), np.array(s["lqr"]["K"])
    with_T = bool(c["lqr"]["period_input"])  # the period is an input too: B gains dP/dT, K a row
    if with_T:
        B = np.hstack([B, np.array(d["dP_dT"])[:, None]])
    sx, su = np.asarray(state_scale(p, T)), np.asarray(input_scale(p, T if with_T else None))
    vmax, steps = float(c["motor"]["voltage_max"]), int(c["waveform"]["steps"])
    Acl = A - B @ K
    Z0 = np.zeros((len(PERTURBATIONS), A.shape[0]))
    for i, (idx, size, _) in enumerate(PERTURBATIONS):
        Z0[i, idx] = size

    print(f"designed gain: spectral radius {np.max(np.abs(np.linalg.eigvals(Acl))):.3f}")
    print("linear scaled error / initial after k beats (and the three states that carry it):")
    for i, (_, _, name) in enumerate(PERTURBATIONS):
        n0 = np.linalg.norm(Z0[i] / sx)
        parts = []
        for k in (1, 5, 10, 15, 20, 30):
            zk = np.linalg.matrix_power(Acl, k) @ Z0[i] / sx / n0
            top = ",".join(str(int(j)) for j in np.argsort(-np.abs(zk))[:3])
            parts.append(f"k={k}: {np.linalg.norm(zk):.3g} [{top}]")
        print(f"  {name:14s} " + "  ".join(parts))
    w, V = np.linalg.eig(Acl)
    for j in np.argsort(-np.abs(w))[:4]:
        v = np.abs(V[:, j] / sx)
        v /= np.linalg.norm(v)
        print(f"  mode |lambda| {abs(w[j]):.3f}: states {[(int(i), round(float(v[i]), 2)) for i in np.argsort(-v)[:4]]}")

    print("nonlinear against linear, nose-down pitch (scaled error / initial after beats 1, 3, 8, 15):")
    sizes = np.deg2rad([0.01, 0.5, 2.0, 5.0])
    Y0 = np.repeat(y[None], len(sizes), axis=0)
    Y0[:, 4] += sizes
    pmax = float(c["lqr"]["period_change_max"])
    runs = vehicle_closed_loop(p, y, u, T, K, Y0, 15, vmax, steps=steps, period_change_max=pmax)
    for sz, r in zip(sizes, runs):
        e = np.linalg.norm((r["y"] - y) / sx, axis=1)
        z0 = np.zeros_like(y)
        z0[4] = sz
        lin = [np.linalg.norm(np.linalg.matrix_power(Acl, k) @ z0 / sx) / np.linalg.norm(z0 / sx) for k in (1, 3, 8, 15)]
        nl = [e[k] / e[0] if k < len(e) else float("nan") for k in (1, 3, 8, 15)]
        print(f"  {np.rad2deg(sz):5.2f} deg: nonlinear {np.round(nl, 3)}  linear {np.round(lin, 3)}  "
              f"saturated beats {int(np.sum(r['saturated']))}")

    At, Bt = scale_system(A, B, sx, su)
    Z0t = Z0 / sx

    def gain(q, r):
        S = scipy.linalg.solve_discrete_are(At, Bt, np.diag(q), np.diag(r))
        return np.linalg.solve(np.diag(r) + Bt.T @ S @ Bt, Bt.T @ S @ At)

    def linear_e15(Kt):
        Ac = At - Bt @ Kt
        return float(np.max(np.linalg.norm(np.linalg.matrix_power(Ac, 15) @ Z0t.T, axis=0)
                            / np.linalg.norm(Z0t, axis=1))), float(np.max(np.abs(np.linalg.eigvals(Ac))))

    bound = float(c["lqr"]["log_weight_bound"])
    print(f"random search over {a.samples} diagonal weightings (|log q|, |log r| <= {bound:g}):")
    rng = np.random.default_rng(a.seed)
    rows = []
    for _ in range(a.samples):
        q, r = np.exp(rng.uniform(-bound, bound, At.shape[0])), np.exp(rng.uniform(-bound, bound, Bt.shape[1]))
        try:
            Kt = gain(q, r)
        except (np.linalg.LinAlgError, ValueError):
            continue
        rows.append((*linear_e15(Kt), Kt))
    rows.sort(key=lambda t: t[0])
    K_scaled = unscale_gain(K, 1 / sx, 1 / su)  # the designed SI gain on the scaled system (the inverse map)
    print(f"  {len(rows)} solved; smallest linear 15-beat error {rows[0][0]:.3g} (designed gain: "
          f"{linear_e15(K_scaled)[0]:.3g}); spectral radii "
          f"{min(t[1] for t in rows):.3f}-{max(t[1] for t in rows):.3f}")
    for e15, rho, Kt in rows[:6]:
        runs = vehicle_closed_loop(p, y, u, T, unscale_gain(Kt, sx, su), y[None] + Z0, 40, vmax, steps=steps,
                                   period_change_max=pmax)
        mets = [vehicle_recovery_metrics(rn, y, u, sx, su[:len(u)]) for rn in runs]
        beats = [m["wingbeats_to_1pct"] for m in mets]
        print(f"  linear e15 {e15:.3g}, rho {rho:.3f}: nonlinear beats to 1 % {beats}, final error "
              f"{['%.2g' % m['final_error'] for m in mets]}, saturated beats {[m['saturated_beats'] for m in mets]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
