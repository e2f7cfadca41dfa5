"""Linkage design study (Vejdani et al. 2022, Sec. 2): the issue-4 acceptance figures, on the public API.

Runs, on the shipped config (configs/linkage.toml):
  0. kinematics figures: autodiff G vs eq. (2), J_design vs scipy, dJ/dL vs central FD;
  1. quadrature error of J_design against node count (vs a 256-node reference);
  2. the vmapped multi-start design (flapjax.optimize.solve on flapjax.linkage.LinkageDesign),
     with the evaluation counter cross-checked by a host callback inside the objective;
  3. the Nelder-Mead baseline (flapjax.optimize.nelder_mead) from the same starts;
  4. constraint check by dense sampling and the local feasible-neighbour check;
  5. the envelope sensitivities against central differences of the re-solved optimum;
  6. the free-gear-ratio variant.

Usage: .venv/bin/python experiments/linkage_design.py [--quick]
(several minutes on 2 cores, mostly compilation; --quick runs only section 0)
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import flapjax  # noqa: F401
from flapjax import linkage as L
from flapjax import optimize as O


def kinematics_figures():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "linkage"))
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


COUNT = {"n": 0}


class CountedDesign(L.LinkageDesign):
    """The same problem, counting objective evaluations on the host."""

    def evaluate(self, y):
        jax.debug.callback(lambda: COUNT.__setitem__("n", COUNT["n"] + 1))
        return super().evaluate(y)


def main():
    kinematics_figures()
    if "--quick" in sys.argv:
        return
    cfg = L.load_config(None)
    d = cfg["design"]
    lk0 = L.initial_linkage(cfg.values)
    prob = L.design_problem(cfg.values)
    opts = L.solver_options(d["starts"], d["seed"], d["outer_iterations"], d["inner_iterations"])

    print("1. quadrature error of J_design (relative to 256 nodes)")
    for lk, name in [(lk0, "initial"), (L.make_linkage(1.0, 5.9, 1.3755, 6.0, 1.5), "near-optimal")]:
        ref = float(L.j_design(lk, 256))
        errs = {n: abs(float(L.j_design(lk, n)) - ref) / ref for n in (8, 16, 24, 32, 64, 128)}
        print(f"   {name}: " + ", ".join(f"N={n}: {e:.1e}" for n, e in errs.items()))

    print("2. gradient design with evaluation counter check")
    U = O.start_points(prob, opts)
    counted = CountedDesign(*(getattr(prob, f.name) for f in dataclasses.fields(prob)))
    one = O.solve(counted, dataclasses.replace(opts, starts=1), u_starts=U[:1], sensitivities=False)
    # the core counts the L-BFGS evaluations; the host also sees one constraint evaluation per outer
    # round (multiplier update) and one at the start (objective_initial)
    print(f"   start 0: reported evaluations {one.evaluations}, host-counted {COUNT['n']} "
          f"(incl. 1 per outer round for the multiplier update and 1 for objective_initial)")
    res = O.solve(prob, opts, u_starts=U)
    J = res.objective * prob.j_ref
    print(f"   J = {J:.17g}, evaluations total {res.evaluations}, wall {res.wall_s:.2f} s "
          f"(+{res.compile_s:.1f} s compile), status {res.status}, per start {[s['status'] for s in res.starts]}")

    print("3. Nelder-Mead baseline from the same starts (same reduced problem, exact penalty)")
    t0 = time.perf_counter()
    base = O.nelder_mead(prob, U, max_evaluations=d["baseline_maxfev"])
    print(f"   J = {base['objective'] * prob.j_ref:.17g}, evaluations total {base['evaluations']}, "
          f"wall {base['wall_s']:.2f} s (+{time.perf_counter() - t0 - base['wall_s']:.1f} s compile), "
          f"violation {base['violation']:.1e}; ratio {base['evaluations'] / res.evaluations:.1f}x")

    print("4. constraints of the optimum")
    x = np.asarray(res.info["ratios"])
    lk = prob.linkage(jnp.asarray(x))
    beta = jnp.linspace(0.0, 2 * jnp.pi, 100001)
    mu = np.degrees(np.asarray(L.transmission_angle(lk, beta)))
    ph = np.asarray(L.wing_angle(lk, beta))
    u = np.asarray(L.asin_argument(lk, beta))
    print(f"   stroke {math.degrees(float(L.stroke(lk).stroke)):.10f} deg (sampled {math.degrees(ph.max() - ph.min()):.10f}),"
          f" transmission [{mu.min():.4f}, {mu.max():.4f}] deg, max |asin arg| {np.abs(u).max():.4f},"
          f" ratios {x[:3].round(6).tolist()} in [{d['ratio_min']}, {d['ratio_max']}]")
    print(f"   local check: {O.local_check(prob, res, n_dirs=400)}")

    print("5. envelope sensitivities dJ*/dtheta vs central differences (active set read off the AL point)")
    uu, mult = np.asarray(res.u), np.asarray(res.multipliers)
    sets = (uu <= 1e-9, uu >= 1 - 1e-9, np.r_[mult[:prob.m] > 0, np.ones(prob.p, bool)])
    chk = O.check_sensitivities(prob, dataclasses.replace(res, sets=sets))
    for name, e in chk["entries"].items():
        print(f"   {name:14s} autodiff {e['autodiff'] * prob.j_ref:+.8e}  FD {e['finite_difference'] * prob.j_ref:+.8e}")
    print(f"   max rel error {chk['max_rel_error']:.1e} (significant entries), max elasticity error "
          f"{chk['max_elasticity_error']:.1e}")

    print("6. free gear ratio in [1, 3]")
    v2 = copy.deepcopy(cfg.values)
    v2["design"]["free_gear_ratio"] = True
    prob2 = L.design_problem(v2)
    U2 = O.start_points(prob2, opts)
    r2 = O.solve(prob2, opts, u_starts=U2)
    base2 = O.nelder_mead(prob2, U2, max_evaluations=d["baseline_maxfev"])
    print(f"   gradient: x = {np.asarray(r2.info['ratios']).round(6).tolist()}, J = {r2.objective * prob2.j_ref:.10g}, "
          f"evaluations {r2.evaluations}, status {r2.status}")
    print(f"   Nelder-Mead: J = {base2['objective'] * prob2.j_ref:.10g}, evaluations {base2['evaluations']}")
    print(f"   local check: {O.local_check(prob2, r2, n_dirs=200)}")


if __name__ == "__main__":
    main()
