"""Co-design study over Table I: for every wing, the spring K_s and gear N_g that maximise mean
lift, and those that maximise efficiency, at 6 V, driven at each design's natural frequency,
with the stroke half-amplitude in [15°, 60°] and the peak current below the stall current.
Compared with the paper's fixed design (K_s = 0.00588 N·m/rad, N_g = 10) at its f_n.

All 10 wings x 2 objectives x 8 starts run as one vmapped program per objective
(:func:`flapjax.optimize.solve_many`). Usage: ``python experiments/codesign_table1.py [CONFIG]``
(default: the shipped configs/design.toml, whose [design] table supplies bounds and limits).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from flapjax.design import build_problem, design_config, bench_metrics  # noqa: E402
from flapjax.optimize import SolverOptions, solve_many  # noqa: E402


def _weighted(p, w):
    """The same problem with the static objective label "weighted" and weights w (they pick the metric)."""
    return dataclasses.replace(p, objective="weighted", weights=jnp.asarray(w, jnp.float64))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=None)
    ap.add_argument("--out", default="results/experiments", help="folder for codesign_table1.json")
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--outer", type=int, default=8, help="augmented-Lagrangian rounds per start")
    ap.add_argument("--inner", type=int, default=100, help="Adam steps per round (the KKT polish finishes)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cfg = design_config(args.config)
    names = cfg.problem.names
    # both objectives as weighted problems w·(lift, efficiency, −power) with w = e_lift or
    # e_efficiency: the same static structure, so all 2 x 10 problems share one compilation
    weights = {"max_lift": [1.0, 0.0, 0.0], "max_efficiency": [0.0, 1.0, 0.0]}
    probs = [_weighted(build_problem(cfg, wing=name), w) for w in weights.values() for name in names]
    res = solve_many(probs, SolverOptions(starts=args.starts, outer=args.outer, inner=args.inner))
    sol = [{"x": r.design, "objective": r.objective, "status": r.status, "metrics": r.info} for r in res]
    results = {"max_lift": sol[: len(names)], "max_efficiency": sol[len(names):]}
    # the paper's design (K_s = 0.00588, N_g = 10 from zhang2017.toml) at its own f_n
    method = cfg.design["method"]
    paper = [bench_metrics(cfg.bench(i), method) for i in range(len(names))]
    c = cfg.design["constraints"]
    wall = time.perf_counter() - t0
    rows = []
    hdr = (f"{'wing':>4} | {'paper: L mN':>11} {'eff':>6} {'A deg':>6} | {'max lift: K_s':>13} {'N_g':>6} {'L mN':>7} {'gain':>7} {'st':>3}"
           f" | {'max eff: K_s':>12} {'N_g':>6} {'eff':>6} {'gain':>7} {'st':>3}")
    print(hdr)
    print("-" * len(hdr))
    for i, name in enumerate(names):
        p = paper[i]
        L0, e0, A0 = float(p.lift_mean_N), float(p.efficiency), float(np.degrees(p.amplitude_rad))
        ml, me = results["max_lift"][i], results["max_efficiency"][i]
        gL = ml["metrics"]["lift_mean_N"] / L0 - 1
        gE = me["metrics"]["efficiency"] / e0 - 1
        feas0 = np.radians(A0) <= c["amplitude_max"] and np.radians(A0) >= c["amplitude_min"]
        print(f"{name:>4} | {1e3 * L0:11.2f} {e0:6.3f} {A0:5.1f}{'' if feas0 else '*'} | {ml['x']['actuator.spring.stiffness']:13.5f} "
              f"{ml['x']['actuator.gear.ratio']:6.2f} {1e3 * ml['metrics']['lift_mean_N']:7.2f} {100 * gL:+6.1f}% {'ok' if ml['status'] == 'ok' else '!!':>3}"
              f" | {me['x']['actuator.spring.stiffness']:12.5f} {me['x']['actuator.gear.ratio']:6.2f} {me['metrics']['efficiency']:6.3f} {100 * gE:+6.1f}% {'ok' if me['status'] == 'ok' else '!!':>3}")
        rows.append({"wing": name, "paper": {"lift_mean_N": L0, "efficiency": e0, "amplitude_deg": A0, "feasible": bool(feas0)}, "max_lift": ml, "max_efficiency": me, "lift_gain": gL, "efficiency_gain": gE})
    print(f"* the paper's design violates the amplitude window [{np.degrees(c['amplitude_min']):.0f}, {np.degrees(c['amplitude_max']):.0f}] deg")
    print(f"gains are relative to the paper's design at its f_n; {len(names)} wings x 2 objectives x {args.starts} starts in {wall:.1f} s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "codesign_table1.json").write_text(json.dumps({"rows": rows, "wall_s": wall, "config": str(cfg.source)}, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
