"""The control study: hover limit cycle -> Jacobians -> reduced LQR -> weight design -> closed loop
(Vejdani et al. 2022, Secs. 5.2 and 6). ``flapjax control`` runs :func:`run`."""

from __future__ import annotations

import collections
import concurrent.futures
import json
import time
from pathlib import Path

import numpy as np

from ._plots import figures as _figures

__all__ = ["run", "limit_cycle", "README_FILES", "STATE_NAMES", "U_NAMES", "PERTURBATIONS"]

STATE_NAMES = ["x", "y", "z", "roll", "pitch", "yaw", "x_dot", "y_dot", "z_dot", "roll_dot", "pitch_dot", "yaw_dot"]
"""Names of the 12 body states (positions, angles, their rates)."""
U_NAMES = ["t_R1", "t_R2", "t_R3", "t_R4", "t_L1", "t_L3"]
"""Names of the six time segments of the split-cycle control u (s)."""
# name -> (state index, label); yaw, lateral, vertical and forward act on rates/velocities
# because yaw, x, y, z positions are neutral (not regulated in the reduced state).
PERTURBATIONS = {
    "pitch": (4, "nose-down pitch angle (+pitch: Ry turns body x toward -z)"),
    "roll": (3, "roll angle"),
    "yaw_rate": (11, "yaw rate"),
    "lateral_velocity": (7, "lateral velocity y_dot"),
    "vertical_velocity": (8, "vertical velocity z_dot"),
    "forward_velocity": (6, "forward velocity x_dot"),
}
"""Perturbation name -> (state index, label) of the recovery runs (yaw, x, y, z act on rates: their positions are neutral)."""

README_FILES = {
    "summary.json": "spectral radius before/after, weights q, r and gain K, the standard design keys (problem, "
                    "objective, design, constraints, sensitivities, evaluations, wall_s, status), the Nelder-Mead "
                    "baseline, recoveries (each with a status), basin of attraction, status counts, resolved config "
                    "and provenance",
    "gain.json": "the gain K, reduction P, limit cycle (x*, u*) and reduced Jacobians A_r, B_r",
    "time_intervals.png": "controlled time intervals during the nose-down pitch recovery (cf. Vejdani Fig. 8)",
    "loads.png": "aero loads during the pitch recovery (cf. Vejdani Fig. 9)",
    "eigenvalues.png": "closed-loop eigenvalues with identity and optimised weights",
    "recovery_errors.png": "scaled reduced-state error per wingbeat, per perturbation",
    "basin.png": "fraction of random perturbations recovered vs size",
}
"""What each file of a ``flapjax control`` output folder is (its README.txt)."""


def limit_cycle(config, params=None):
    """The hover limit cycle ``(x*, u*, source)`` of a control config.

    From ``control.limit_cycle_file`` (a jacobians.json of ``flapjax hover``) if it is
    periodic to 1e-8 (scaled) on this model, else solved by
    :func:`flapjax.hover.find_limit_cycle` with the ``[limit_cycle]`` table.
    """
    import jax.numpy as jnp

    from ..config import ConfigError, resolve
    from ..hover import find_limit_cycle, params_from_config, poincare_map, shape_guess, state_scale

    cfg_obj = resolve("control", config)
    cfg = cfg_obj.values
    p = params_from_config(cfg_obj) if params is None else params
    lc_cfg = cfg["limit_cycle"]
    k, steps = int(lc_cfg["segments_per_interval"]), int(lc_cfg["steps"])
    f = cfg["control"]["limit_cycle_file"]
    if f:
        try:
            d = json.loads(Path(f).read_text())
            x, u = np.asarray(d["x_star"], float), np.asarray(d["u_star"], float)
        except (OSError, ValueError, KeyError) as e:
            raise ConfigError(f, "control.limit_cycle_file", f"cannot read x_star/u_star: {e}")
        x1, st = poincare_map(p, x, u, steps, k)
        res = float(jnp.max(jnp.abs((x1 - x) / state_scale(p, jnp.asarray(u)))))
        if int(st) == 0 and res < 1e-8:
            return x, u, f"file {f} (periodicity residual {res:.1e})"
        from ..progress import info

        info(f"control: {f} is not a limit cycle of this model (residual {res:.1e}); solving")
    shape0 = shape_guess(lc_cfg)
    fb = tuple(lc_cfg["fraction_bounds"])
    lc = find_limit_cycle(p, shape0, objective=lc_cfg["objective"], k=k, steps=steps, bounds=(fb, fb),
                          max_steps=int(lc_cfg["max_iterations"]), outer_iters=int(lc_cfg["outer_iterations"]))
    return np.asarray(lc.x_star), np.asarray(lc.u_star), \
        f"solved ({lc.objective}, residual {lc.periodicity_residual:.1e})"


def _dare_check(A, B, q, r):
    """Relative difference of our DARE solution from scipy.linalg.solve_discrete_are."""
    import scipy.linalg

    from ._lqr import dlqr

    d = dlqr(A, B, np.diag(q), np.diag(r))
    try:
        S_ref = scipy.linalg.solve_discrete_are(A, B, np.diag(q), np.diag(r))
        return float(np.linalg.norm(np.asarray(d.S) - S_ref) / np.linalg.norm(S_ref))
    except (np.linalg.LinAlgError, ValueError):
        return None


def _loads_over_beats(p, sim, steps):
    """Forces / weight and torques / (weight x wing length) along the closed-loop trajectory."""
    from ..hover import simulate_cycle

    U = np.asarray(sim["u"])
    d = simulate_cycle(p, np.asarray(sim["y"][:-1]), U, points_per_interval=12, steps=steps)  # one batch
    t0 = np.concatenate([[0.0], np.cumsum(U[:, :4].sum(axis=1))[:-1]])
    ts, F, M = [t0[i] + np.asarray(d["t"][i]) for i in range(len(U))], np.asarray(d["force"]), np.asarray(d["moment"])
    W, S = float(p.weight), float(p.wing_length)
    return np.concatenate(ts), F.reshape(-1, 3) / W, M.reshape(-1, 3) / (W * S)


def run(config=None):
    """The control study.

    Arguments:
        config: a :class:`flapjax.config.Config` of kind ``"control"``, a path, a raw dict
            or ``None`` (the shipped ``configs/control.toml``).

    Returns:
        A :class:`flapjax.study.Study`: summary (standard design keys plus the spectral
        radii, weights, gain, baseline, recoveries, basin), ``gain.json`` and the figures;
        ``data`` holds the weight design, the systems and the simulations.
    """
    import jax.numpy as jnp

    from ..config import resolve
    from .. import orbit
    from ..hover import NEUTRAL_STATES, HoverMap, neutral_directions, params_from_config, poincare_jacobians, state_scale
    from ..progress import info, stages
    from ..status import Status, count_status
    from ..study import Study, render_ahead
    from . import _weights as W
    from ._lqr import dlqr

    cfg_obj = resolve("control", config)
    cfg = cfg_obj.values
    p = params_from_config(cfg_obj)
    k, steps = int(cfg["limit_cycle"]["segments_per_interval"]), int(cfg["limit_cycle"]["steps"])
    oc, rc, bc = cfg["optimiser"], cfg["recovery"], cfg["basin"]
    bar = stages("control", ("limit cycle and Poincare Jacobians", "LQR weights", "recovery", "loads",
                             "Nelder-Mead baseline", "basin of attraction"))
    t_start = time.perf_counter()

    x_star, u_star, lc_source = limit_cycle(cfg_obj, p)
    _, A, B, st = poincare_jacobians(p, x_star, u_star, steps, k)
    A, B = np.asarray(A), np.asarray(B)
    if cfg["control"]["state"] == "reduced":
        P, E, free = W.reduction(neutral_directions(x_star), NEUTRAL_STATES)
    else:
        P, E, free = np.eye(12), np.eye(12), np.arange(12)
    Ar, Br = W.reduce_system(A, B, P, E)
    scale_r = np.asarray(state_scale(p, jnp.asarray(u_star)))[free]
    n, m = Ar.shape[0], Br.shape[1]
    T_ref = float(np.sum(np.asarray(u_star)[:4]))
    sx, su = (scale_r, np.full(m, T_ref)) if cfg["control"]["scaled"] else (np.ones(n), np.ones(m))
    At, Bt = W.scale_system(Ar, Br, sx, su)  # the weights act on this (non-dimensional) system
    bound = oc["log_weight_bound"] if oc["log_weight_bound"] > 0 else None
    if bound is None:
        info(f"control: log_weight_bound <= 0: the wide box |log q|, |log r| <= {W.UNBOUNDED_BOX:g} stands in "
             "for unbounded weights")
    bar.update(1)

    r0 = dlqr(At, Bt, np.eye(n), np.eye(m))
    rho0 = float(r0.spectral_radius)
    eig0 = np.linalg.eigvals(At - Bt @ np.asarray(r0.K))
    problem = W.weight_problem(At, Bt, bound=bound, sharpness=(oc["sharpness_start"], oc["sharpness_end"]))
    opts = W.weight_options(problem, starts=oc["starts"], steps=oc["steps"], rounds=oc["rounds"],
                            lr=oc["learning_rate"], init_scale=oc["init_scale"], seed=oc["seed"])
    # the Nelder-Mead baseline and the basin need nothing from the stages that follow them: they run in
    # threads beside them (XLA releases the GIL; two programs, or a program and Python, share the cores)
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=2, thread_name_prefix="flapjax-control")
    try:
        nm_job = pool.submit(W.weight_baseline, problem, max_evaluations=oc["baseline_max_evaluations"])
        wd = W.design_weights(problem, opts)
        res = wd.result
        bar.update(1)
        dare_err = {"identity_weights": _dare_check(At, Bt, np.ones(n), np.ones(m)),
                    "optimised_weights": _dare_check(At, Bt, wd.q, wd.r)}
        K = W.unscale_gain(wd.K, sx, su)
        Acl = Ar - Br @ K
        eig1 = np.linalg.eigvals(Acl)

        hmap = HoverMap(p, steps, k, float(rc["segment_min"]), float(rc["segment_max"]))  # the segment limits
        K_full = K @ P  # on the full state: u = u* - K P (x - x*)

        def basin_job():
            t0 = time.perf_counter()
            D = orbit.random_directions(bc["samples"], free, scale_r, 12, seed=bc["seed"])
            rows = orbit.basin(hmap, x_star, u_star, K_full, scale_r, D, bc["sizes"], bc["wingbeats"], P=P,
                               fraction=bc["tolerance"])
            return rows, time.perf_counter() - t0

        basin_future = pool.submit(basin_job) if bc["samples"] > 0 else None
        # every recovery run (and the small linear check) in one batched closed-loop program
        names = list(PERTURBATIONS)
        X0 = np.repeat(np.asarray(x_star, dtype=float)[None], len(names) + 1, axis=0)
        for i, name in enumerate(names):
            X0[i, PERTURBATIONS[name][0]] += rc[name]
        X0[-1, 4] += rc["linear_check_pitch"]
        runs = orbit.closed_loop(hmap, x_star, u_star, K_full, X0, max(int(rc["wingbeats"]), 5))
        recovery, errors, sims = [], {}, {}
        for i, name in enumerate(names):
            idx = PERTURBATIONS[name][0]
            sim = runs[i]
            met = orbit.recovery_metrics(sim, x_star, scale_r, P=P)
            recovery.append(dict(perturbation=name, size=rc[name], state_index=idx,
                                 wingbeats_to_1pct=met["wingbeats_to_1pct"],
                                 max_period_change=met["max_period_change"], saturated=met["saturated"],
                                 saturated_beats=met["saturated_beats"], status=met["status"]))
            errors[name] = met["errors"]
            sims[name] = sim
        sim_s = {key: v[:6] if key == "y" else v[:5] for key, v in runs[-1].items() if key != "status"}
        sim_s["status"] = runs[-1]["status"]
        lin = orbit.linear_prediction_error(Acl, sim_s, x_star, scale_r, P=P, beats=5)
        lin.update(size=rc["linear_check_pitch"], saturated=bool(np.any(sim_s["saturated"])))
        bar.update(1)

        try:
            sp = sims["pitch"]
            loads = _loads_over_beats(p, dict(y=sp["y"][:16], u=sp["u"][:15]), steps * k)  # first 15 beats
        except Exception as e:  # a figure must not fail the run
            info(f"control: loads plot skipped ({e})")
            loads = None
        bar.update(1)
        # the figures that do not show the basin are drawn while it runs (Study.save writes them)
        drawn = render_ahead(_figures(sims["pitch"], np.asarray(u_star), loads, eig0, eig1, [], errors),
                             busy=lambda: basin_future is not None and not basin_future.done())
        nm = nm_job.result()
        bar.update(1)
        basin_rows, basin_s = basin_future.result() if basin_future is not None else ([], None)
        bar.update(1)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    bar.close()

    code = Status.__members__.get(wd.status.upper(), Status.NOT_CONVERGED)  # the design's status string
    status = Status(max(int(code), int(st))).name.lower()
    sens = res.sensitivities
    # dF*/d(bound) (lower = -bound, upper = bound): the envelope terms of the bounds at which the design
    # sits; interior terms vanish at a stationary point and are left out (the Adam iterate is not exactly one)
    b_now = float(problem.upper[0])
    d_bound = sum(sens[f"upper[{i}]"] if th >= b_now else -sens[f"lower[{i}]"]
                  for i, th in enumerate(wd.theta) if abs(th) >= b_now)
    summary = {"problem": "control: LQR weights minimising the closed-loop spectral radius (Vejdani 2022 Sec. 5.2)"}
    summary.update(res.summary())
    summary.update({
        "objective": wd.spectral_radius,
        "objective_smoothed": res.objective,
        "objective_note": ("objective: the exact spectral radius max|eig(A_r - B_r K)| at the design; "
                           "objective_smoothed and the sensitivities are of the log-sum-exp smooth max at "
                           f"sharpness {oc['sharpness_end']:g} (the last annealing stage), at the best Adam "
                           "iterate (no KKT polish: the radius is not smooth where moduli tie)"),
        "sensitivity_to_log_weight_bound": float(d_bound),
        "sensitivity_note": ("envelope sensitivities dF/d(A, B entries, bounds) of the smoothed objective at the "
                             "design (flapjax.optimize.Result.sensitivities); the bound one sums the terms of the "
                             "bounds the design sits on. The design is the best Adam iterate of a non-smooth, "
                             "multimodal problem, not a verified KKT point: read them as local slopes"),
        "status": status,
        "spectral_radius_initial": rho0,
        "spectral_radius": wd.spectral_radius,
        "q": wd.q,
        "r": wd.r,
        "K": K,
        "baseline": {"method": "flapjax.optimize.nelder_mead (adaptive), exact spectral radius, from identity "
                               "weights, same box",
                     "spectral_radius": nm["spectral_radius"], "evaluations": nm["evaluations"],
                     "wall_s": nm["wall_s"], "message": nm["message"]},
        "optimiser": {"method": "flapjax.optimize.solve: projected Adam, vmapped multi-start, log-sum-exp smooth "
                                "max with the sharpness annealed geometrically over the rounds, best iterate by "
                                "the exact radius",
                      "starts": opts.starts, "rounds": opts.outer, "steps_per_round": opts.inner,
                      "per_start_spectral_radius": [s["objective"] for s in res.starts],
                      "sharpness": [oc["sharpness_start"], oc["sharpness_end"]], "compile_s": res.compile_s},
        "recovery": recovery,
        "linear_prediction": lin,
        "basin": basin_rows,
        "basin_wall_s": basin_s,
        "state": cfg["control"]["state"],
        "state_names": [STATE_NAMES[i] for i in free],
        "u_names": U_NAMES,
        "reduction_P": P,
        "open_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(Ar)],
        "closed_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in eig1],
        "dare_vs_scipy_rel_error": dare_err,
        "weights_on": ("non-dimensional: reduced states / state_scale, inputs (u - u*) / T_ref"
                       if cfg["control"]["scaled"] else "SI: reduced states, inputs in s"),
        "log_weight_bound": bound if bound is not None else f"unbounded (box +-{W.UNBOUNDED_BOX:g})",
        "basin_criterion": f"status ok and scaled error after {bc['wingbeats']} beats < {bc['tolerance']} x initial",
        "limit_cycle": {"source": lc_source, "x_star": x_star, "u_star": u_star, "T_ref": T_ref},
        "total_wall_s": time.perf_counter() - t_start,
        "status_counts": {
            "recovery": dict(collections.Counter(r["status"] for r in recovery)),
            "optimiser": dict(collections.Counter(s["status"] for s in res.starts)),
            "jacobians": count_status([int(st)]),
        },
    })
    from ..status import recovery_text

    pr = next(r for r in recovery if r["perturbation"] == "pitch")
    headline = (f"control: {status}  rho {rho0:.4f} -> {wd.spectral_radius:.4f} ({res.evaluations} evals, "
                f"{res.wall_s:.1f} s); Nelder-Mead {nm['spectral_radius']:.4f} ({nm['evaluations']} evals, "
                f"{nm['wall_s']:.1f} s); pitch: {recovery_text(pr, max(int(rc['wingbeats']), 5))}, "
                f"max |dT|/T {100 * pr['max_period_change']:.2f} %")
    return Study(kind="control", title="flapjax control: per-wingbeat LQR of the hover model (Vejdani et al. 2022)",
                 summary=summary, config=cfg_obj, status=status, headline=headline,
                 files={"gain.json": {"K": K, "P": P, "x_star": x_star, "u_star": u_star, "A_r": Ar, "B_r": Br}},
                 figures={**_figures(sims["pitch"], np.asarray(u_star), loads, eig0, eig1, basin_rows, errors), **drawn},
                 readme=README_FILES,
                 data={"design": wd, "baseline": nm, "A_r": Ar, "B_r": Br, "A_scaled": At, "B_scaled": Bt,
                       "P": P, "K": K, "simulations": sims, "x_star": x_star, "u_star": u_star},
                 exempt=("baseline", "optimiser", "dare_vs_scipy_rel_error", "basin", "recovery",
                         "open_loop_eigenvalues", "linear_prediction"))
