"""Linkage design study (Vejdani et al. 2022, Sec. 2): the issue-4 acceptance figures.

Runs, on the shipped config (configs/linkage.toml):
  0. kinematics figures: autodiff G vs eq. (2), J_design vs scipy, dJ/dL vs central FD;
  1. quadrature error of J_design against node count (vs a 256-node reference);
  2. the vmapped multi-start gradient design, with the objective-evaluation counter
     cross-checked by a host callback inside the objective;
  3. the two Nelder-Mead baselines (all constraints penalised / stroke eliminated);
  4. constraint check by dense sampling and the local feasible-neighbour check;
  5. the free-gear-ratio variant.

Usage: /work/venv/bin/python experiments/linkage_design.py [--quick]
(about 3-4 min on 2 cores; --quick runs only section 0, about 15 s)
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import flapjax  # noqa: F401
from flapjax import linkage as L
from flapjax.commands.linkage import _problem, load_config


def kinematics_figures():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import test_linkage as T

    B = jnp.linspace(0, 2 * jnp.pi, 2001)
    err = max(float(jnp.max(jnp.abs(L.transmission(lk, B) - L.transmission_eq2(lk, B)))) for lk in [T.LK] + T._designs(10))
    print(f"0. autodiff G vs eq. (2): max abs error {err:.1e} (11 designs x 2001 crank angles)")
    ref = T._j_reference(T.LK)
    print(f"   J_design (64 nodes) vs scipy quad + brentq: rel error {abs(float(L.j_design(T.LK, 64)) - ref) / ref:.1e}")
    Lv = jnp.array([1.0, 4.0, 1.6, 4.2])
    f = jax.jit(lambda v: L.j_design(L.make_linkage(v[0], v[1], v[2], v[3], 1.5)))
    g = np.asarray(jax.grad(f)(Lv))
    h = 1e-5
    fd = np.array([(float(f(Lv.at[i].add(h))) - float(f(Lv.at[i].add(-h)))) / (2 * h) for i in range(4)])
    print(f"   dJ/d(L1..L4) {g.round(8).tolist()} vs central FD (h=1e-5): max rel error "
          f"{np.max(np.abs(g - fd)) / np.max(np.abs(fd)):.1e}")


def main():
    kinematics_figures()
    if "--quick" in sys.argv:
        return
    cfg = load_config(None)
    d = cfg["design"]
    lk0 = L.make_linkage(*(cfg["linkage"][k] for k in ("L1", "L2", "L3", "L4", "gear_ratio")))
    prob = _problem(cfg, lk0)

    print("1. quadrature error of J_design (relative to 256 nodes)")
    for lk, name in [(lk0, "initial"), (L.make_linkage(1.0, 5.9, 1.3755, 6.0, 1.5), "near-optimal")]:
        ref = float(L.j_design(lk, 256))
        errs = {n: abs(float(L.j_design(lk, n)) - ref) / ref for n in (8, 16, 24, 32, 64, 128)}
        print(f"   {name}: " + ", ".join(f"N={n}: {e:.1e}" for n, e in errs.items()))

    print("2. gradient design with evaluation counter check")
    count = {"n": 0}
    orig = L._objective

    def counted(problem, x):
        jax.debug.callback(lambda: count.__setitem__("n", count["n"] + 1))
        return orig(problem, x)

    x0 = L.sample_starts(prob, d["starts"], d["seed"])
    L._objective = counted
    try:
        one = L.optimise_design(prob, x0[:1], n_outer=d["outer_iterations"], max_inner=d["inner_iterations"])
    finally:
        L._objective = orig
    # optimise_design runs the optimiser twice (compile + timed run) and _post_jit does not call _objective
    print(f"   start 0: reported evaluations {int(one.evaluations[0])}, host-counted {count['n'] // 2}")
    res = L.optimise_design(prob, x0, n_outer=d["outer_iterations"], max_inner=d["inner_iterations"])
    b = int(res.best)
    print(f"   J = {float(res.J[b]):.17g}, evaluations total {int(res.evaluations.sum())} "
          f"(per start {np.asarray(res.evaluations).tolist()}), wall {res.wall_s:.2f} s, "
          f"violation {float(res.violation[b]):.1e}, status {np.asarray(res.status).tolist()}")

    print("3. Nelder-Mead baselines from the same starts")
    for elim in (False, True):
        t0 = time.perf_counter()
        base = L.baseline_nelder_mead(prob, x0, maxfev=d["baseline_maxfev"], eliminate=elim)
        bb = base["best"]
        print(f"   eliminate={elim}: J = {base['J'][bb]:.17g}, evaluations total {int(base['evaluations'].sum())}, "
              f"wall {base['wall_s']:.2f} s (+{time.perf_counter() - t0 - base['wall_s']:.1f} s compile), "
              f"violation {base['violation'][bb]:.1e}; ratio {base['evaluations'].sum() / res.evaluations.sum():.1f}x")

    print("4. constraints of the optimum")
    xb = res.x[b]
    lk = prob.linkage(xb)
    beta = jnp.linspace(0.0, 2 * jnp.pi, 100001)
    mu = np.degrees(np.asarray(L.transmission_angle(lk, beta)))
    ph = np.asarray(L.wing_angle(lk, beta))
    u = np.asarray(L.asin_argument(lk, beta))
    print(f"   stroke {math.degrees(float(L.stroke(lk).stroke)):.10f} deg (sampled {math.degrees(ph.max() - ph.min()):.10f}),"
          f" transmission [{mu.min():.4f}, {mu.max():.4f}] deg, max |asin arg| {np.abs(u).max():.4f},"
          f" ratios {np.asarray(xb[:3]).round(6).tolist()} in [{d['ratio_min']}, {d['ratio_max']}]")
    print(f"   local check: {L.local_check(prob, xb, n_dirs=400)}")

    print("5. free gear ratio in [1, 3]")
    cfg2 = dict(cfg, design=dict(d, free_gear_ratio=True))
    prob2 = _problem(cfg2, lk0)
    x02 = L.sample_starts(prob2, d["starts"], d["seed"])
    r2 = L.optimise_design(prob2, x02)
    b2 = int(r2.best)
    base2 = L.baseline_nelder_mead(prob2, x02, eliminate=False)
    print(f"   gradient: x = {np.asarray(r2.x[b2]).round(6).tolist()}, J = {float(r2.J[b2]):.10g}, "
          f"evaluations {int(r2.evaluations.sum())}, status {np.asarray(r2.status).tolist()}")
    print(f"   Nelder-Mead (all penalised): J = {base2['J'][base2['best']]:.10g}, "
          f"evaluations {int(base2['evaluations'].sum())}")
    print(f"   local check: {L.local_check(prob2, r2.x[b2], n_dirs=200)}")


if __name__ == "__main__":
    main()
