"""Per-wingbeat LQR of the hover model: tie handling (sharpness annealing) and the acceptance figures.

Run:  /work/venv/bin/python experiments/lqr_recovery.py [CONFIG] [--out results/lqr_experiment]
      [--limit-cycle results/hover/jacobians.json]

Measures (printed, and written to OUT/experiment.json):
  * DARE vs scipy.linalg.solve_discrete_are on the reduced hover (A, B), identity and optimised weights;
  * the weight optimisation with the annealed smooth max vs a fixed low sharpness (20) and a
    fixed high one (1e5, effectively the hard max, whose gradient picks one of tied moduli),
    same starts and steps: exact spectral radius reached;
  * the top closed-loop moduli at the optimum (ties);
  * the weight box (optimiser.log_weight_bound) vs spectral radius, gain size and the
    nonlinear nose-down pitch / roll recovery (wingbeats to 1 %, saturated beats);
  then runs ``flapjax control`` into OUT/control for the recovery / basin / plots.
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

    from flapjax.control import _weights as L
    from flapjax.cli import main as cli
    from flapjax.commands.control import _limit_cycle, load_control_config
    from flapjax.control._lqr import dlqr
    from flapjax.hover import (NEUTRAL_STATES, neutral_directions, params_from_config, poincare_jacobians,
                               poincare_map, state_scale)
    from flapjax.io import write_json

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_control_config(a.config)
    if a.limit_cycle:
        cfg["control"]["limit_cycle_file"] = a.limit_cycle
    p = params_from_config(cfg)
    k, steps = int(cfg["limit_cycle"]["segments_per_interval"]), int(cfg["limit_cycle"]["steps"])
    x_star, u_star, src = _limit_cycle(cfg, p)
    _, A, B, _ = poincare_jacobians(p, x_star, u_star, steps, k)
    P, E, free = L.reduction(neutral_directions(x_star), NEUTRAL_STATES)
    Ar, Br = L.reduce_system(np.asarray(A), np.asarray(B), P, E)
    n, m = Ar.shape[0], Br.shape[1]
    oc, rc = cfg["optimiser"], cfg["recovery"]
    scale_r = np.asarray(state_scale(p, jnp.asarray(u_star)))[free]
    sx, su = (scale_r, np.full(m, float(np.sum(u_star[:4])))) if cfg["control"]["scaled"] else (np.ones(n),
                                                                                                np.ones(m))
    Ar, Br = L.scale_system(Ar, Br, sx, su)
    bound = oc["log_weight_bound"] if oc["log_weight_bound"] > 0 else None
    res = {"limit_cycle": src, "open_loop_max_modulus": float(np.max(np.abs(np.linalg.eigvals(Ar))))}

    def dare_err(q, r):
        d = dlqr(Ar, Br, np.diag(q), np.diag(r))
        S = scipy.linalg.solve_discrete_are(Ar, Br, np.diag(q), np.diag(r))
        return float(np.linalg.norm(np.asarray(d.S) - S) / np.linalg.norm(S))

    res["dare_vs_scipy_identity"] = dare_err(np.ones(n), np.ones(m))
    # the full 12-state SI (A, B) too (neutral multipliers at 1, stabilisable through B)
    A12, B12 = np.asarray(A), np.asarray(B)
    d12 = dlqr(A12, B12, np.eye(12), np.eye(m))
    S12 = scipy.linalg.solve_discrete_are(A12, B12, np.eye(12), np.eye(m))
    res["dare_vs_scipy_full12_identity"] = float(np.linalg.norm(np.asarray(d12.S) - S12) / np.linalg.norm(S12))
    res["full12_identity_spectral_radius"] = float(d12.spectral_radius)
    runs = {}
    for name, sh in (("annealed", (oc["sharpness_start"], oc["sharpness_end"])), ("fixed_20", (20.0, 20.0)),
                     ("fixed_1e5", (1e5, 1e5))):
        t0 = time.perf_counter()
        wr = L.optimise_weights(Ar, Br, starts=oc["starts"], steps=oc["steps"], lr=oc["learning_rate"],
                                sharpness=sh, init_scale=oc["init_scale"], seed=oc["seed"], bound=bound)
        mods = np.sort(np.abs(np.linalg.eigvals(Ar - Br @ wr.K)))[::-1]
        runs[name] = dict(spectral_radius=wr.spectral_radius, wall_s=time.perf_counter() - t0,
                          evaluations=wr.evaluations, top_moduli=mods[:4].tolist(),
                          per_start=wr.per_start.tolist())
        if name == "annealed":
            res["dare_vs_scipy_optimised"] = dare_err(wr.q, wr.r)
        print(f"{name:>10}: rho = {wr.spectral_radius:.5f}  top moduli {np.round(mods[:4], 5)}")
    res["sharpness_ablation"] = runs
    step = lambda x, u: poincare_map(p, x, u, steps, k)  # noqa: E731
    box = []
    for b in (0.5, 1.0, 2.0, 3.0, None):
        wr = L.optimise_weights(Ar, Br, starts=oc["starts"], steps=oc["steps"], lr=oc["learning_rate"],
                                sharpness=(oc["sharpness_start"], oc["sharpness_end"]), init_scale=oc["init_scale"],
                                seed=oc["seed"], bound=b)
        K = L.unscale_gain(wr.K, sx, su)
        row = dict(bound=b, spectral_radius=wr.spectral_radius, max_abs_K_s_per_unit=float(np.abs(K).max()))
        for name in ("pitch", "roll"):
            idx = L.PERTURBATIONS[name][0]
            x0 = np.array(x_star, float)
            x0[idx] += rc[name]
            sim = L.closed_loop(step, x_star, u_star, K, P, x0, rc["wingbeats"], rc["segment_min"],
                                rc["segment_max"])
            met = L.recovery_metrics(sim, x_star, u_star, P, scale_r)
            row[name] = dict(wingbeats_to_1pct=met["wingbeats_to_1pct"], saturated_beats=met["saturated_beats"],
                             max_period_change=met["max_period_change"])
        box.append(row)
        print(f"bound {b}: rho = {wr.spectral_radius:.4f}  max|K| = {row['max_abs_K_s_per_unit']:.3f}  "
              f"pitch {row['pitch']}  roll {row['roll']}")
    res["weight_box"] = box
    write_json(out / "experiment.json", res)
    print(f"DARE vs scipy: identity {res['dare_vs_scipy_identity']:.1e}, optimised "
          f"{res['dare_vs_scipy_optimised']:.1e}, full 12-state SI {res['dare_vs_scipy_full12_identity']:.1e}")
    argv = ["control"] + ([a.config] if a.config else []) + ["--out", str(out / "control")]
    if a.limit_cycle:
        f = out / "control_override.toml"
        f.write_text(f'[control]\nlimit_cycle_file = "{a.limit_cycle}"\n')
        if a.config:
            print("note: --limit-cycle with CONFIG: the CLI run uses the override file only")
        argv = ["control", str(f), "--out", str(out / "control")]
    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
