"""The vehicle study: config -> hovering limit cycle -> Floquet multipliers -> full-state LQR -> recoveries.

``flapjax vehicle`` runs :func:`run`: the limit cycle of the motor-driven vehicle
(:func:`flapjax.vehicle.find_vehicle_limit_cycle`), the multipliers of its Poincare map, the
per-wingbeat LQR on the waveform inputs (with ``lqr.period_input`` the period too) over all 16 states
(:func:`flapjax.vehicle.vehicle_lqr`),
the nonlinear recoveries from a nose-down pitch, a roll and an altitude offset, and the figures.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from ..study import Study
from ._plots import plot_chord_lines, plot_power_flow, plot_recovery, plot_wingbeat

__all__ = ["run", "README_FILES", "STATE_NAMES", "state_names", "pitch_report"]

STATE_NAMES = ["x", "y", "z", "roll", "pitch", "yaw", "s_L", "s_R", "x_dot", "y_dot", "z_dot", "roll_dot",
               "pitch_dot", "yaw_dot", "s_L_dot", "s_R_dot"]
"""Names of the 16 vehicle states (body pose, drive angles, their rates)."""


def state_names(p) -> list[str]:
    """Names of the vehicle's states: :data:`STATE_NAMES`, with a pitch hinge the pitch angles beta_L, beta_R
    after the drive angles and their rates after the drive rates."""
    if p.hinge is None:
        return list(STATE_NAMES)
    return STATE_NAMES[:8] + ["beta_L", "beta_R"] + STATE_NAMES[8:] + ["beta_L_dot", "beta_R_dot"]


def pitch_report(p, lc) -> dict:
    """The wings' pitch on the limit cycle (with a hinge): the pitch from the vertical plate over the wingbeat, its
    range, the angle of attack at mid-stroke (the largest stroke rate; beta on the downstroke, 180 deg - beta on
    the upstroke), the fraction of the wingbeat beyond the stops, and the mean power lost in the hinges' dampers."""
    tr = lc.trajectory
    beta, phid = np.asarray(tr["beta"]), np.asarray(tr["phi_dot"])
    psi = np.degrees(beta - np.pi / 2)
    stop = float(np.degrees(p.hinge.stop_angle_rad))
    down, up = np.argmax(phid, axis=0), np.argmin(phid, axis=0)
    w = np.arange(beta.shape[1])
    return {"pitch_from_vertical_deg": psi.tolist(), "pitch_min_deg": psi.min(0).tolist(),
            "pitch_max_deg": psi.max(0).tolist(), "stop_angle_deg": stop,
            "within_stops": bool(np.all(np.abs(psi) < stop)),
            "time_at_stops_fraction": np.mean(np.abs(psi) >= stop, axis=0).tolist(),
            "angle_of_attack_mid_downstroke_deg": np.degrees(beta[down, w]).tolist(),
            "angle_of_attack_mid_upstroke_deg": (180.0 - np.degrees(beta[up, w])).tolist(),
            "pitch_damping_loss_W": np.asarray(lc.power["pitch_damping_loss"]).tolist()}

README_FILES = {
    "summary.json": "the hovering limit cycle (frequency, inputs u*, state x*, residual, mean force vs weight, "
                    "powers, peak current, stroke amplitude, Floquet multipliers), the LQR (spectral radius, gain, "
                    "recoveries), status, resolved config and provenance",
    "wingbeat.png": "wing stroke angles, motor voltages and currents over one wingbeat",
    "power_flow.png": "mean power flow per motor: electrical -> copper, motor and gear losses, mechanical -> aero",
    "recovery.png": "body states during the closed-loop recoveries",
    "chord_lines.png": "with a pitch hinge: the left wing's chord line at instants along the wingbeat",
}
"""What each file of a ``flapjax vehicle`` output folder is (its README.txt)."""


def initial_waveform(p, values: dict):
    """The limit-cycle solve's start from a resolved vehicle config: (u0 [p.n_inputs], T0 [s], free coordinates).

    Cosine waveform (direct drive): ``[waveform]`` amplitude, bias and split-cycle for both motors; levels
    (four-bar): V_d, V_u = level_mean +- level_split / 2 on each half's levels and the split-cycle. ``free``: :data:`FREE_DEFAULT`'s
    for the waveform (the period too where ``drive.free_frequency``).
    """
    from ._hover import FREE_DEFAULT, controls_to_u

    wf, dr = values["waveform"], values["drive"]
    T0 = 1.0 / dr["frequency"]
    if p.waveform == "cosine":
        u0 = np.array([wf["amplitude"], wf["bias"], wf["split_cycle"]] * 2)
        return u0, T0, FREE_DEFAULT["cosine_free_T" if dr["free_frequency"] else "cosine"]
    k0 = np.array([T0, wf["level_mean"], wf["level_split"], wf["split_cycle"], 0.0, 0.0, 0.0])
    return np.asarray(controls_to_u(p, k0)[0]), T0, FREE_DEFAULT["levels"]


def run(config=None) -> Study:
    """Run the vehicle study.

    Arguments:
        config: a vehicle :class:`~flapjax.config.Config`, a TOML path, a raw dict (merged over
            the shipped ``vehicle_direct.toml``) or ``None`` (the shipped file).

    Returns:
        a :class:`~flapjax.study.Study` (summary keys: ``drive``, ``frequency_hz``, ``u_star``,
        ``x_star``, ``periodicity_residual``, ``mean_force_N``, ``weight_N``, the powers,
        ``current_peak_A``, ``stroke_amplitude_deg``, ``floquet_multipliers``, ``lqr``, ``status``).
    """

    from ..config import resolve
    from ..progress import stages
    from ..status import Status
    from ._config import vehicle_params_from_config
    from ._control import input_scale, vehicle_lqr
    from ._hover import find_vehicle_limit_cycle, state_scale, vehicle_floquet

    cfg = resolve("vehicle", config)
    c = cfg.values
    p = vehicle_params_from_config(cfg)
    wf, dr, mo = c["waveform"], c["drive"], c["motor"]
    steps = int(wf["steps"])
    u0, T0, free = initial_waveform(p, c)
    vmax = float(mo["voltage_max"])
    bar = stages("vehicle", ("limit cycle", "Floquet multipliers", "LQR weights", "recovery", "trajectory"))
    t0 = time.perf_counter()
    lc = find_vehicle_limit_cycle(p, u0, T0, free=free, steps=steps, settle=int(wf["settle"]),
                                  rtol=c["limit_cycle"]["tolerance"], atol=c["limit_cycle"]["tolerance"],
                                  max_steps=int(c["limit_cycle"]["max_iterations"]), voltage_max=vmax,
                                  samples=int(c["output"]["samples"]))
    solve_s = time.perf_counter() - t0
    bar.update(1)
    T = lc.period_s
    found = lc.status in (Status.OK, Status.CANNOT_HOVER)
    fl = vehicle_floquet(p, lc.y_star, lc.u_star, T, steps) if found else None
    bar.update(1)
    cc = c["lqr"]
    with_T = bool(cc["period_input"])
    sx, su = np.asarray(state_scale(p, T)), input_scale(p, T if with_T else None)
    lqr, recovery, runs = None, [], {}
    if found:
        B = np.hstack([fl["B"], fl["B_period"][:, None]]) if with_T else fl["B"]
        lqr = vehicle_lqr(fl["A"], B, sx, su, design=cc["design"], starts=cc["starts"], steps=cc["steps"],
                          rounds=cc["rounds"], lr=cc["learning_rate"], bound=cc["log_weight_bound"], seed=cc["seed"],
                          method=cc["method"], screen=cc["screen"], max_iter=cc["max_iterations"],
                          log_weights=cc["log_weights"] or None)
        if cc["tune_evaluations"] and lqr["status"] == "ok":
            lqr = _tuned(p, lc, fl["A"], B, sx, su, lqr, c, steps)
    bar.update(1)
    if lqr is not None and lqr["status"] == "ok":
        recovery, runs = _recoveries(p, lc, lqr["K"], sx, su, c, vmax, steps)
    bar.update(1)
    tr = lc.trajectory  # the limit cycle's dense pass (output.samples points), not computed twice
    bar.update(1)
    bar.close()

    status, cause = verdict(lc, lqr, recovery, c)
    result = _result(p, lc, fl, lqr, recovery, c, with_T)
    if p.hinge is not None and found:
        result["pitch"] = pitch_report(p, lc)
    summary = {"drive": dr["kind"], "status": status, "cause": cause}
    if found:  # a limit cycle (one that needs more than the voltage limit too): its quantities are results
        summary.update(result)
    else:  # none: what the solver stopped at is kept apart, so that nothing reads it as a result
        summary["last_iterate"] = result
    summary.update({
        "newton_iterations": lc.iterations,
        "steps": steps,
        "solve_time_s": solve_s,
        "status_counts": {"limit_cycle": {Status(lc.status).name.lower(): 1},
                          "recovery": {r["status"]: sum(1 for q in recovery if q["status"] == r["status"])
                                       for r in recovery}},
    })
    figures = {}
    if found:  # no figure of a cycle that was not found; no "recovery" of a vehicle that cannot hover
        figures = {"wingbeat.png": functools.partial(plot_wingbeat, tr=tr, T=T),
                   "power_flow.png": functools.partial(plot_power_flow, power=lc.power)}
        if p.hinge is not None:
            figures["chord_lines.png"] = functools.partial(plot_chord_lines, tr=tr,
                                                           radius=float(p.body.wing_length) / np.sqrt(3.0),
                                                           chord=float(p.body.wing_chord))
        if runs and lc.status == Status.OK:
            figures["recovery.png"] = functools.partial(plot_recovery, runs=runs, y_star=lc.y_star)
    headline = _headline(dr["kind"], status, cause, lc, lqr, recovery, int(c["recovery"]["wingbeats"]))
    return Study(kind="vehicle", title="flapjax vehicle: motor-driven hovering robot", summary=summary, config=cfg,
                 status=status, headline=headline, figures=figures, readme=dict(README_FILES),
                 files={"jacobians.json": {"dP_dy": fl["A"], "dP_du": fl["B"], "dP_dT": fl["B_period"],
                                           "x_star": lc.y_star, "u_star": lc.u_star, "period_s": T,
                                           "steps": steps}} if fl else {},
                 exempt=("floquet_multipliers", "lqr", "floquet_neutral"),
                 data={"limit_cycle": lc, "floquet": fl, "lqr": lqr, "recoveries": runs, "trajectory": tr,
                       "params": p})


def _tuned(p, lc, A, B, sx, su, lqr: dict, values: dict, steps: int) -> dict:
    """Stage 3's ``lqr.tune_evaluations``: the weights tuned on the nonlinear recoveries from the design's
    (:func:`~flapjax.vehicle.tune_vehicle_weights`); the LQR's dict with the tuned gain where the tuning lowered
    its objective, and its report as ``tuning`` either way."""
    from ..progress import info
    from ._control import tune_vehicle_weights

    cc = values["lqr"]
    theta0 = np.log(np.concatenate([lqr["q"], lqr["r"]]))
    info(f"vehicle: tuning the LQR weights on the nonlinear recoveries ({cc['tune_evaluations']} evaluations, "
         f"a few seconds each)")
    t = tune_vehicle_weights(p, lc.y_star, lc.u_star, lc.period_s, A, B, sx, su, theta0, values, steps=steps,
                             evaluations=cc["tune_evaluations"], bound=cc["tune_bound"], wingbeats=cc["tune_wingbeats"])
    report = {k: t[k] for k in ("offsets", "groups", "beats_before", "beats_after", "objective_before",
                                "objective_after", "evaluations", "wall_s", "status")}
    info(f"vehicle: tuned weights {t['status']}: wingbeats to 1 % (pitch, roll, altitude) {t['beats_before']} -> "
         f"{t['beats_after']} in {t['evaluations']} evaluations, {t['wall_s']:.0f} s")
    if t["status"] != "ok":
        return dict(lqr, tuning=report)
    n = len(lqr["q"])
    eig = np.linalg.eigvals(np.asarray(A) - np.asarray(B) @ t["K"])
    rho = float(np.max(np.abs(eig)))
    return dict(lqr, K=t["K"], q=np.exp(t["theta"][:n]), r=np.exp(t["theta"][n:]), eigenvalues=eig,
                spectral_radius=rho, status="ok" if rho < 1.0 else "unstable", tuning=report)


def _recoveries(p, lc, K, sx, su, values: dict, vmax: float, steps: int) -> tuple[list, dict]:
    """Stage 4: the closed-loop recoveries from each of :data:`RECOVERY_PERTURBATIONS`, in one batched run.

    Returns:
        (the recovery entries with their statuses, the runs by perturbation name).
    """
    from ..status import Status
    from ._control import RECOVERY_PERTURBATIONS, recovery_states, vehicle_closed_loop, vehicle_recovery_metrics

    rc = values["recovery"]
    names = list(RECOVERY_PERTURBATIONS)
    Y0 = recovery_states(lc.y_star, values)
    sims = vehicle_closed_loop(p, lc.y_star, lc.u_star, lc.period_s, K, Y0, int(rc["wingbeats"]), vmax, steps=steps,
                               period_change_max=values["lqr"]["period_change_max"])
    recovery, runs = [], {}
    for i, name in enumerate(names):
        idx = RECOVERY_PERTURBATIONS[name][0]
        met = vehicle_recovery_metrics(sims[i], lc.y_star, lc.u_star, sx, su[:len(lc.u_star)])
        recovery.append(dict(perturbation=name, size=rc[name], state_index=idx,
                             wingbeats_to_1pct=met["wingbeats_to_1pct"],
                             max_period_change=met["max_period_change"],
                             max_input_change=met["max_input_change"],
                             max_voltage_change_V=met["max_voltage_change_V"], saturated=met["saturated"],
                             saturated_beats=met["saturated_beats"], final_error=met["final_error"],
                             final_offset=float(sims[i]["y"][-1, idx] - lc.y_star[idx]),
                             status=met["status"] if lc.status == Status.OK else "cannot_hover"))
        runs[name] = sims[i]
    return recovery, runs


def _result(p, lc, fl, lqr, recovery: list, values: dict, with_T: bool) -> dict:
    """The results of a limit cycle (or of the solver's last iterate): the cycle, its powers, Floquet
    multipliers, the LQR and the recoveries."""
    from ._waveform import input_names

    pw = lc.power
    lam = fl["multipliers"] if fl is not None else np.array([])
    stop = float(np.degrees(values["stops"]["angle"]))
    return {
        "frequency_hz": lc.frequency_hz,
        "period_s": lc.period_s,
        "u_star": lc.u_star,
        "u_names": input_names(p),
        "controls": dict(zip(lc.names, lc.controls.tolist())),
        "free": [lc.names[i] for i in lc.free],
        "x_star": lc.y_star,
        "x_names": state_names(p),
        "periodicity_residual": lc.periodicity_residual,
        "mean_force_N": lc.mean_force_N,
        "mean_moment_Nm": lc.mean_moment_Nm,
        "weight_N": lc.weight_N,
        "force_error_N": float(lc.mean_force_N[2] - lc.weight_N),
        "power_electrical_W": pw["electrical"],
        "power_copper_W": pw["copper"],
        "power_motor_loss_W": pw["motor_loss"],
        "power_gear_loss_W": pw["gear_loss"],
        "power_mechanical_W": pw["mechanical"],
        "power_aero_W": pw["aero"],
        "current_peak_A": lc.current_peak_A,
        "current_max_A": float(values["motor"]["current_max"]),
        "voltage_peak_V": lc.voltage_peak_V,
        "voltage_needed_V": lc.voltage_needed_V,
        "voltage_max_V": float(values["motor"]["voltage_max"]),
        "stroke_amplitude_deg": lc.stroke_amplitude_deg,
        "stroke_half_range_deg": lc.stroke_half_range_deg,
        "stroke_mean_deg": lc.stroke_mean_deg,
        "stroke_stop_deg": stop,
        "within_stops": bool(np.all(lc.stroke_amplitude_deg < stop)),
        "floquet_multipliers": [[float(z.real), float(z.imag)] for z in lam],
        "floquet_neutral": fl["neutral"].tolist() if fl is not None else [],
        "floquet_neutral_residual": fl["neutral_residual"] if fl is not None else None,
        "lqr": {
            "spectral_radius": lqr["spectral_radius"] if lqr else None,
            "spectral_radius_identity_weights": lqr["spectral_radius_identity"] if lqr else None,
            "K": lqr["K"] if lqr else None,
            "q": lqr["q"] if lqr else None,
            "r": lqr["r"] if lqr else None,
            "log_weights": np.log(np.concatenate([lqr["q"], lqr["r"]])).tolist() if lqr else None,
            "tuning": lqr.get("tuning") if lqr else None,
            "status": lqr["status"] if lqr else "not_run",
            "stabilizability": lqr["stabilizability"] if lqr else None,
            "closed_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in lqr["eigenvalues"]] if lqr else [],
            "state": f"full ({p.n_states} states: positions, heading and drive states included)",
            "inputs": input_names(p) + (["T"] if with_T else []),
            "weights_on": "states / state_scale, inputs / (1 V per voltage, 0.05 per sigma"
                          + (", 0.05 T for the period)" if with_T else ")"),
            "recovery": recovery,
        },
    }


def verdict(lc, lqr, recovery: list, values: dict) -> tuple[str, str | None]:
    """The study's status and its cause in words (``None`` when ok).

    The limit cycle's status first (the ODE solver failed, Newton did not converge, hover needs more than the
    voltage limit), then the LQR's (not stabilising), then the recoveries' (one that did not reach 1 %).

    Arguments:
        lc: the :class:`~flapjax.vehicle.VehicleLimitCycle`; lqr: :func:`~flapjax.vehicle.vehicle_lqr`'s dict or
            ``None``; recovery: the recovery entries; values: the resolved config's values.
    """
    from ..status import CAUSES, Status, recovery_text

    st = Status(lc.status)
    steps, stop = int(values["waveform"]["steps"]), float(np.degrees(values["stops"]["angle"]))
    if st == Status.MAX_STEPS:
        return "max_steps", (f"no limit cycle: {CAUSES[st]} on a wingbeat (Tsit5, waveform.steps = {steps} fixed "
                             f"steps per period, stops at +-{stop:g} deg); no multipliers, LQR or recoveries")
    if st == Status.NOT_CONVERGED:
        r = lc.periodicity_residual
        why = f"periodicity residual {r:.1e} > 1e-9" if np.isfinite(r) else "the iterate is not finite"
        return "not_converged", (f"no limit cycle: Newton did not converge in {lc.iterations} iterations ({why}); "
                                 "no multipliers, LQR or recoveries")
    if st == Status.CANNOT_HOVER:
        return "cannot_hover", (f"cannot hover: needs {lc.voltage_needed_V:.2f} V > {lc.voltage_max_V:g} V limit "
                                "(motor.voltage_max)")
    if st != Status.OK:
        return st.name.lower(), f"no limit cycle: {CAUSES[st]}"
    if lqr is None or lqr["status"] != "ok":
        rho = None if lqr is None else lqr.get("spectral_radius")
        shown = f"{rho:.4f}" if rho is not None and np.isfinite(rho) else "not finite"
        return "unstable", (f"the LQR does not stabilise the hover (closed-loop spectral radius {shown}, "
                            f"{lqr['status'] if lqr else 'not run'}); no recoveries")
    wingbeats = int(values["recovery"]["wingbeats"])
    bad = [f"{r['perturbation']} {recovery_text(r, wingbeats)}" for r in recovery if r["status"] != "ok"]
    if bad:
        return "not_converged", "; ".join(bad)
    return "ok", None


def _headline(drive: str, status: str, cause, lc, lqr, recovery: list, wingbeats: int) -> str:
    """The line ``flapjax vehicle`` prints: the failure and its cause first, the results only where there are some."""
    from ..status import Status, recovery_text

    if lc.status not in (Status.OK, Status.CANNOT_HOVER):
        return f"vehicle ({drive}): {status}: {cause}"
    cycle = (f"f = {lc.frequency_hz:.3f} Hz  V_peak = {lc.voltage_needed_V:.3f} V  "
             f"stroke = {lc.stroke_amplitude_deg[0]:.1f} deg  residual = {lc.periodicity_residual:.1e}  "
             f"P_el = {float(np.sum(lc.power['electrical'])):.3f} W")
    if lc.status == Status.CANNOT_HOVER:
        return f"vehicle ({drive}): {cause}; the cycle it would need: {cycle}"
    pr = next((r for r in recovery if r["perturbation"] == "pitch"), None)
    head = f"vehicle ({drive}): {status}" + (f" ({cause})" if cause else "")
    return (f"{head}  {cycle}"
            + (f"  rho = {lqr['spectral_radius']:.4f}" if lqr else "")
            + (f"  pitch: {recovery_text(pr, wingbeats)}" if pr else ""))
