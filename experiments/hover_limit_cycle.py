"""Hover limit cycle: the full multiple-shooting solve and the figures for the closing note.

Run:  python experiments/hover_limit_cycle.py [--out results/hover_experiment] [--quick] [--objectives]

Public API only (flapjax.hover, flapjax.io).

Measures (printed, and written to OUT/experiment.json):
  * cold limit-cycle solve time (M = 12 shooting segments), periodicity residual,
    mean vertical force vs weight, Floquet multipliers (neutral ones flagged);
  * warm Poincare map + full Jacobian time;
  * blade-element convergence on the limit cycle: mean force with N = 10 vs N = 200;
  * time-step convergence: limit-cycle map with 12 vs 48 steps per sub-interval;
  * Fig. 7 analogue: OUT/split_cycle_fig7.png (asymmetric four-segment kinematics);
  * pitch-reversal smoothing: mean force and power with a tanh width of 1 % and 3 % of T
    vs the exact switch;
  * with --objectives: min_power and min_frequency (M = 6) through flapjax.optimize
    (L-BFGS on the implicit gradient of the shooting solve): optimum, start value,
    evaluations, compile and run seconds.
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


def plot_split_cycle(out: Path, p: HoverParams, T: float = 0.0547):
    """Fig. 7 analogue: an asymmetric split cycle, u = {t_R1..t_R4, t_L1, t_L3}, both wings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flapjax.hover import segment_times, wing_kinematics

    u = jnp.array([0.30, 0.25, 0.20, 0.25, 0.20, 0.28]) * T
    Tu = float(jnp.sum(u[:4]))
    ts = jnp.linspace(0.0, Tu, 801)
    phi, dphi, _ = jax.jit(jax.vmap(lambda t: wing_kinematics(t, u, p.stroke_amplitude)))(ts)
    tw = np.asarray(segment_times(u))
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    for i, name in ((1, "right"), (0, "left")):
        ax[0].plot(ts / Tu, np.degrees(phi[:, i]), label=name)
        ax[1].plot(ts / Tu, np.degrees(dphi[:, i]), label=name)
        for c in np.cumsum(tw[i])[:3]:
            ax[1].axvline(c / Tu, color="C0" if i == 1 else "C1", lw=0.5, ls=":")
    ax[0].axhline(np.degrees(float(p.stroke_amplitude)), color="k", lw=0.5)
    ax[0].axhline(-np.degrees(float(p.stroke_amplitude)), color="k", lw=0.5)
    ax[0].set_ylabel("phi [deg]")
    ax[1].set_ylabel("phi_dot [deg/s]")
    ax[1].set_xlabel("t / T")
    ax[0].legend()
    ax[0].set_title("split-cycle kinematics, asymmetric u (cf. Vejdani et al. Fig. 7)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "split_cycle_fig7.png", dpi=120)
    plt.close(fig)


def model_checks(p: HoverParams) -> dict:
    """Model-level acceptance figures (the tests assert bounds; this prints the values)."""
    from scipy.integrate import solve_ivp

    from flapjax.hover import bias_forces, evaluate, kinetic_energy, mass_matrix, momentum_global, subintervals

    r = {}
    q = jax.random.uniform(jax.random.PRNGKey(0), (32, 8), minval=-1.2, maxval=1.2)
    D = np.asarray(jax.jit(jax.vmap(lambda q_: mass_matrix(p, q_)))(q))
    r["mass_matrix_max_asym_rel"] = float(np.max(np.abs(D - np.swapaxes(D, 1, 2))) / np.max(np.abs(D)))
    r["mass_matrix_min_eig"] = float(np.linalg.eigvalsh(D).min())
    pf = HoverParams(hinge_offset=0.007, hinge_height=0.012, wing_mass=0.5e-3)
    q0 = jnp.array([0.01, -0.02, 0.03, 0.2, -0.3, 0.4, -0.5, 0.7])
    qd0 = jnp.array([0.1, -0.05, 0.2, 1.0, -2.0, 0.5, 40.0, -25.0])
    rhs = jax.jit(lambda y: jnp.concatenate(
        [y[8:], jnp.linalg.solve(mass_matrix(pf, y[:8]), -bias_forces(pf, y[:8], y[8:], gravity_on=False))]))
    T10 = 10 * 0.055
    sol = solve_ivp(lambda t, y: np.asarray(rhs(y)), (0, T10), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-13, atol=1e-13, t_eval=np.linspace(0, T10, 11))
    ys = jnp.asarray(sol.y.T)
    E, lin, ang = jax.vmap(lambda y: (kinetic_energy(pf, y[:8], y[8:]),) + momentum_global(pf, y[:8], y[8:]))(ys)
    r["free_wings_10_beats_energy_rel"] = float(jnp.max(jnp.abs(E - E[0])) / E[0])
    r["free_wings_10_beats_linear_momentum_rel"] = float(
        jnp.max(jnp.linalg.norm(lin - lin[0], axis=1)) / jnp.linalg.norm(lin[0]))
    r["free_wings_10_beats_angular_momentum_rel"] = float(
        jnp.max(jnp.linalg.norm(ang - ang[0], axis=1)) / jnp.linalg.norm(ang[0]))
    U = jnp.full(6, 0.055 / 4)
    b, pc = subintervals(U)
    ev = jax.jit(lambda t, c: evaluate(p, t, jnp.zeros(12), c, U))
    m = 0.0
    for k in (0, 2, 3, 5):
        for f in np.linspace(0, 1, 21):
            e = ev(b[k] + f * (b[k + 1] - b[k]), pc[k])
            m = max(m, abs(float(e["force"][1])), abs(float(e["moment"][0])), abs(float(e["moment"][2])))
    r["symmetric_flapping_max_Fy_Mx_Mz"] = m
    return r


def objective_gradient_check() -> dict:
    """The implicit gradient of the min_power objective (ImplicitAdjoint of the shooting Newton,
    :class:`flapjax.hover.LimitCycleProblem`) against central differences of re-solved limit
    cycles, on a small model (4 blade elements, 6 steps per segment). ~2 min, mostly compilation,
    so it runs here rather than in the timed test suite."""
    from flapjax.hover import limit_cycle_problem

    prob, ok, _ = limit_cycle_problem(HoverParams(n_segments=4), np.array([0.0547, 0.5, 0.5, 0.5, 0.0, 0.0]),
                                      objective="min_power", steps=6)
    vg = jax.jit(jax.value_and_grad(lambda x: (lambda e: (e.objective, e.status))(prob.evaluate(x)), has_aux=True))
    x1 = prob.initial() + jnp.array([0.03, -0.02])
    (J1, st), g = vg(x1)
    h = 1e-4
    fd = np.array([(float(vg(x1 + h * e)[0][0]) - float(vg(x1 - h * e)[0][0])) / (2 * h) for e in np.eye(2)])
    rel = float(np.max(np.abs(np.asarray(g) - fd) / np.maximum(np.abs(fd), 1e-300)))
    return {"initial_solve_ok": bool(ok), "status": int(st), "objective_W": float(J1), "gradient": np.asarray(g),
            "central_difference": fd, "max_rel_error": rel, "passed": bool(rel < 1e-5 and int(st) == 0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/hover_experiment")
    ap.add_argument("--quick", action="store_true", help="M = 6 instead of 12")
    ap.add_argument("--objectives", action="store_true", help="also run min_power and min_frequency")
    ap.add_argument("--model-checks-only", action="store_true", help="only the model-level figures")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    k = 1 if a.quick else 2
    p = HoverParams()
    res = {}
    if a.model_checks_only:
        res = model_checks(p)
        write_json(out / "model_checks.json", res)
        print(json.dumps(res, indent=1))
        return
    plot_split_cycle(out, p)

    t0 = time.perf_counter()
    lc = find_limit_cycle(p, np.array([0.0547, 0.5, 0.5, 0.5, 0.0, 0.0]), k=k)
    res["cold_solve_s"] = time.perf_counter() - t0
    res["shooting_segments"] = 6 * k
    res["status"] = lc.status
    res["periodicity_residual"] = lc.periodicity_residual
    res["newton_iterations"] = lc.iterations
    x, u = jnp.asarray(lc.x_star), jnp.asarray(lc.u_star)
    steps = 12
    cm = cycle_means(p, x, u, steps=steps, k=k)
    W = float(p.weight)
    res["frequency_hz"] = 1.0 / float(lc.shape[0])
    res["u_star"] = lc.u_star
    res["x_star"] = lc.x_star
    res["mean_force_N"] = cm["mean_force_N"]
    res["weight_N"] = W
    res["force_z_rel_error"] = (float(cm["mean_force_N"][2]) - W) / W
    res["mean_power_W"] = float(cm["mean_power_W"])
    fl = floquet(p, x, u, steps=steps, k=k)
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
    F10 = cm["mean_force_N"]
    F200 = cycle_means(HoverParams(n_segments=200), x, u, steps=steps, k=k)["mean_force_N"]
    res["blade_N10_vs_N200_rel"] = float(jnp.linalg.norm(F10 - F200) / jnp.linalg.norm(F200))
    y12, _ = poincare_map(p, x, u, steps=steps, k=k)
    y48, _ = poincare_map(p, x, u, steps=4 * steps, k=k)
    res["steps_x4_change_scaled"] = float(jnp.max(jnp.abs((y12 - y48) / state_scale(p, u))))

    # pitch smoothing
    T = float(lc.shape[0])
    res["pitch_smoothing"] = {}
    for frac in (0.01, 0.03):
        ps = HoverParams(pitch_smoothing=frac * T)
        c = cycle_means(ps, x, u, steps=steps, k=k)
        y, _ = poincare_map(ps, x, u, steps=steps, k=k)
        res["pitch_smoothing"][f"{frac:g}T"] = {
            "mean_force_z_rel_change": float((c["mean_force_N"][2] - cm["mean_force_N"][2]) / W),
            "mean_power_rel_change": float((c["mean_power_W"] - cm["mean_power_W"]) / cm["mean_power_W"]),
            "map_change_scaled": float(jnp.max(jnp.abs((y - y12) / state_scale(p, u)))),
        }

    if a.objectives:
        res["objective_gradient_check"] = objective_gradient_check()
        print("min_power implicit gradient vs central differences:", res["objective_gradient_check"])
        for obj in ("min_power", "min_frequency"):
            t1 = time.perf_counter()
            lo = find_limit_cycle(p, np.array([0.0547, 0.5, 0.5, 0.5, 0.0, 0.0]), k=1, objective=obj)
            o = lo.optimization or {}
            res[obj] = {"time_s": time.perf_counter() - t1, "status": lo.status, "shape": lo.shape,
                        "objective_value": lo.objective_value, "objective_initial": o.get("objective_initial"),
                        "evaluations": o.get("evaluations"), "compile_s": o.get("compile_s"),
                        "run_s": o.get("wall_s"), "periodicity_residual": lo.periodicity_residual}

    write_json(out / "experiment.json", res)
    print(json.dumps(flapjax.io.jsonable(res), indent=1))


if __name__ == "__main__":
    main()
