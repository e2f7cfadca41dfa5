"""Per-wingbeat LQR of the hover model: tie handling (sharpness annealing) and the acceptance figures.

Run:  .venv/bin/python experiments/lqr_recovery.py [CONFIG] [--out results/lqr_experiment]
      [--limit-cycle results/hover/jacobians.json]

Measures (printed, and written to OUT/experiment.json):
  * DARE vs scipy.linalg.solve_discrete_are on the reduced hover (A, B), identity and optimised weights,
    and on the full 12-state SI (A, B);
  * the weight design (flapjax.control.LQRWeights on the flapjax.optimize core) with the annealed smooth
    max vs a fixed low sharpness (20) and a fixed high one (1e5, effectively the hard max, whose gradient
    picks one of tied moduli), same starts and steps: exact spectral radius reached;
  * the top closed-loop moduli at the optimum (ties);
  * the weight box (optimiser.log_weight_bound) vs spectral radius, gain size and the nonlinear
    nose-down pitch / roll recovery (wingbeats to 1 %, saturated beats);
  then runs the control study (flapjax.control.run) into OUT/control for the recovery / basin / plots.
Public API only.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import flapjax  # noqa: F401


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=None)
    ap.add_argument("--out", default="results/lqr_experiment")
    ap.add_argument("--limit-cycle", default=None, help="jacobians.json from `flapjax hover` (skips the solve)")
    a = ap.parse_args()
    import jax.numpy as jnp
    import scipy.linalg

    from flapjax import control as C
    from flapjax.config import load
    from flapjax.hover import (NEUTRAL_STATES, neutral_directions, params_from_config, poincare_jacobians,
                               poincare_map, state_scale)
    from flapjax.io import write_json

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load("control", a.config, overrides={"control": {"limit_cycle_file": a.limit_cycle}} if a.limit_cycle
               else None)
    p = params_from_config(cfg)
    k, steps = int(cfg["limit_cycle"]["segments_per_interval"]), int(cfg["limit_cycle"]["steps"])
    x_star, u_star, src = C.limit_cycle(cfg, p)
    _, A, B, _ = poincare_jacobians(p, x_star, u_star, steps, k)
    P, E, free = C.reduction(neutral_directions(x_star), NEUTRAL_STATES)
    Ar, Br = C.reduce_system(np.asarray(A), np.asarray(B), P, E)
    n, m = Ar.shape[0], Br.shape[1]
    oc, rc = cfg["optimiser"], cfg["recovery"]
    scale_r = np.asarray(state_scale(p, jnp.asarray(u_star)))[free]
    sx, su = (scale_r, np.full(m, float(np.sum(u_star[:4])))) if cfg["control"]["scaled"] else (np.ones(n),
                                                                                                np.ones(m))
    Ar, Br = C.scale_system(Ar, Br, sx, su)
    bound = oc["log_weight_bound"] if oc["log_weight_bound"] > 0 else None
    res = {"limit_cycle": src, "open_loop_max_modulus": float(np.max(np.abs(np.linalg.eigvals(Ar))))}

    def dare_err(q, r):
        d = C.dlqr(Ar, Br, np.diag(q), np.diag(r))
        S = scipy.linalg.solve_discrete_are(Ar, Br, np.diag(q), np.diag(r))
        return float(np.linalg.norm(np.asarray(d.S) - S) / np.linalg.norm(S))

    def design(sharpness, b):
        problem = C.weight_problem(Ar, Br, bound=b, sharpness=sharpness)
        opts = C.weight_options(problem, starts=oc["starts"], steps=oc["steps"], rounds=oc["rounds"],
                                lr=oc["learning_rate"], init_scale=oc["init_scale"], seed=oc["seed"])
        return C.design_weights(problem, opts, sensitivities=False)

    res["dare_vs_scipy_identity"] = dare_err(np.ones(n), np.ones(m))
    # the full 12-state SI (A, B) too (neutral multipliers at 1, stabilisable through B)
    A12, B12 = np.asarray(A), np.asarray(B)
    d12 = C.dlqr(A12, B12, np.eye(12), np.eye(m))
    S12 = scipy.linalg.solve_discrete_are(A12, B12, np.eye(12), np.eye(m))
    res["dare_vs_scipy_full12_identity"] = float(np.linalg.norm(np.asarray(d12.S) - S12) / np.linalg.norm(S12))
    res["full12_identity_spectral_radius"] = float(d12.spectral_radius)
    runs = {}
    for name, sh in (("annealed", (oc["sharpness_start"], oc["sharpness_end"])), ("fixed_20", (20.0, 20.0)),
                     ("fixed_1e5", (1e5, 1e5))):
        t0 = time.perf_counter()
        wd = design(sh, bound)
        mods = np.sort(np.abs(np.linalg.eigvals(Ar - Br @ wd.K)))[::-1]
        runs[name] = dict(spectral_radius=wd.spectral_radius, wall_s=time.perf_counter() - t0,
                          evaluations=wd.result.evaluations, top_moduli=mods[:4].tolist(),
                          per_start=[s["objective"] for s in wd.result.starts])
        if name == "annealed":
            res["dare_vs_scipy_optimised"] = dare_err(wd.q, wd.r)
        print(f"{name:>10}: rho = {wd.spectral_radius:.5f}  top moduli {np.round(mods[:4], 5)}")
    res["sharpness_ablation"] = runs
    from flapjax import orbit
    from flapjax.hover import HoverMap

    hmap = HoverMap(p, steps, k, float(rc["segment_min"]), float(rc["segment_max"]))
    box = []
    for b in (0.5, 1.0, 2.0, 3.0, None):
        wd = design((oc["sharpness_start"], oc["sharpness_end"]), b)
        K = C.unscale_gain(wd.K, sx, su)
        row = dict(bound=b if b is not None else f"unbounded (box +-{C.UNBOUNDED_BOX:g})",
                   spectral_radius=wd.spectral_radius, max_abs_K_s_per_unit=float(np.abs(K).max()))
        for name in ("pitch", "roll"):
            idx = C.PERTURBATIONS[name][0]
            x0 = np.array(x_star, float)
            x0[idx] += rc[name]
            sim = orbit.closed_loop(hmap, x_star, u_star, K @ P, x0[None], rc["wingbeats"])[0]
            met = orbit.recovery_metrics(sim, x_star, scale_r, P=P)
            row[name] = dict(status=met["status"], wingbeats_to_1pct=met["wingbeats_to_1pct"], saturated_beats=met["saturated_beats"],
                             max_period_change=met["max_period_change"])
        box.append(row)
        print(f"bound {row['bound']}: rho = {wd.spectral_radius:.4f}  max|K| = {row['max_abs_K_s_per_unit']:.3f}  "
              f"pitch {row['pitch']}  roll {row['roll']}")
    res["weight_box"] = box
    write_json(out / "experiment.json", res)
    print(f"DARE vs scipy: identity {res['dare_vs_scipy_identity']:.1e}, optimised "
          f"{res['dare_vs_scipy_optimised']:.1e}, full 12-state SI {res['dare_vs_scipy_full12_identity']:.1e}")
    study = C.run(cfg)
    study.save(out / "control")
    print(f"{study.headline}  -> {out / 'control'}")
    return 0 if study.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
