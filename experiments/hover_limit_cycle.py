"""Hover limit cycle: the full multiple-shooting solve and the figures for the closing note.

Run:  /work/venv/bin/python experiments/hover_limit_cycle.py [--out results/hover_experiment] [--quick]

Measures (printed, and written to OUT/experiment.json):
  * cold limit-cycle solve time (M = 12 shooting segments), periodicity residual,
    mean vertical force vs weight, Floquet multipliers (neutral ones flagged);
  * warm Poincare map + full Jacobian time;
  * blade-element convergence on the limit cycle: mean force with N = 10 vs N = 200;
  * time-step convergence: limit-cycle map with 12 vs 48 steps per sub-interval;
  * pitch-reversal smoothing: mean force and power with a tanh width of 1 % and 3 % of T
    vs the exact switch.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import flapjax  # noqa: F401
from flapjax.hover import (HoverParams, cycle_means, find_limit_cycle, floquet, poincare_jacobians,
                           poincare_map, state_scale)
from flapjax.io import write_json


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/hover_experiment")
    ap.add_argument("--quick", action="store_true", help="M = 6 instead of 12")
    ap.add_argument("--objectives", action="store_true", help="also run min_power and min_frequency")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    k = 1 if a.quick else 2
    p = HoverParams()
    res = {}

    t0 = time.perf_counter()
    lc = find_limit_cycle(p, np.array([0.0547, 0.5, 0.5, 0.5, 0.0, 0.0]), k=k)
    res["cold_solve_s"] = time.perf_counter() - t0
    res["shooting_segments"] = 6 * k
    res["status"] = lc.status
    res["periodicity_residual"] = lc.periodicity_residual
    res["newton_iterations"] = lc.iterations
    x, u = jnp.asarray(lc.x_star), jnp.asarray(lc.u_star)
    steps = 12 * k
    cm = cycle_means(p, x, u, steps=steps)
    W = float(p.weight)
    res["frequency_hz"] = 1.0 / float(lc.shape[0])
    res["u_star"] = lc.u_star
    res["x_star"] = lc.x_star
    res["mean_force_N"] = cm["mean_force_N"]
    res["weight_N"] = W
    res["force_z_rel_error"] = (float(cm["mean_force_N"][2]) - W) / W
    res["mean_power_W"] = float(cm["mean_power_W"])
    fl = floquet(p, x, u, steps=12, k=k)
    res["floquet_abs"] = np.abs(fl["multipliers"])
    res["floquet_neutral"] = fl["neutral"]
    res["neutral_residual"] = fl["neutral_residual"]

    # warm P + Jacobian at the default discretisation
    poincare_jacobians(p, x, u)
    ts = []
    for _ in range(5):
        t1 = time.perf_counter()
        jax.block_until_ready(poincare_jacobians(p, x, u))
        ts.append(time.perf_counter() - t1)
    res["warm_map_jacobian_s"] = min(ts)

    # blade-element convergence and step convergence, on the limit cycle
    F10 = cycle_means(p, x, u, steps=steps)["mean_force_N"]
    F200 = cycle_means(HoverParams(n_segments=200), x, u, steps=steps)["mean_force_N"]
    res["blade_N10_vs_N200_rel"] = float(jnp.linalg.norm(F10 - F200) / jnp.linalg.norm(F200))
    y12, _ = poincare_map(p, x, u, steps=steps)
    y48, _ = poincare_map(p, x, u, steps=4 * steps)
    res["steps_x4_change_scaled"] = float(jnp.max(jnp.abs((y12 - y48) / state_scale(p, u))))

    # pitch smoothing
    T = float(lc.shape[0])
    res["pitch_smoothing"] = {}
    for frac in (0.01, 0.03):
        ps = HoverParams(pitch_smoothing=frac * T)
        c = cycle_means(ps, x, u, steps=steps)
        y, _ = poincare_map(ps, x, u, steps=steps)
        res["pitch_smoothing"][f"{frac:g}T"] = {
            "mean_force_z_rel_change": float((c["mean_force_N"][2] - cm["mean_force_N"][2]) / W),
            "mean_power_rel_change": float((c["mean_power_W"] - cm["mean_power_W"]) / cm["mean_power_W"]),
            "map_change_scaled": float(jnp.max(jnp.abs((y - y12) / state_scale(p, u)))),
        }

    if a.objectives:
        for obj in ("min_power", "min_frequency"):
            t1 = time.perf_counter()
            lo = find_limit_cycle(p, np.array([0.0547, 0.5, 0.5, 0.5, 0.0, 0.0]), k=1, objective=obj)
            res[obj] = {"time_s": time.perf_counter() - t1, "status": lo.status, "shape": lo.shape,
                        "objective_value": lo.objective_value, "periodicity_residual": lo.periodicity_residual}

    write_json(out / "experiment.json", res)
    print(json.dumps(flapjax.io.jsonable(res), indent=1))


if __name__ == "__main__":
    main()
