"""The linkage study: analysis of the configured linkage, its link-length design, the motor profile.

config -> :class:`LinkageDesign` -> :func:`flapjax.optimize.solve` (+ Nelder-Mead baseline,
local check) -> inverse kinematics of split-cycle wing kinematics -> :class:`flapjax.study.Study`
(summary.json, CSVs, Figs. 1 and 3 of Vejdani et al. 2022 and the motor profile).
"""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp
import numpy as np

from ..compilation import program
from ..config import resolve
from ..optimize import nelder_mead, optimality_check, solve, start_points
from ..status import Status, count_status
from ..study import Study
from ._config import design_problem, initial_linkage
from ._design import complete_starts, solver_options
from ._plots import fig3 as _fig3, history as _history, mechanism as _mechanism, motor as _motor, phi_g as _phi_g
from ._inverse import forward_check, inverse_kinematics, split_cycle_profile
from ._kinematics import (grashof, rocker_angle, stroke, transmission, transmission_angle,
                          transmission_angle_range, transmission_eq2, wing_angle)

__all__ = ["run"]

TITLE = "flapjax linkage: four-bar linkage design (Vejdani et al. 2022, Sec. 2)"
README = {
    "summary.json": "optimised link lengths (m), J_design before/after, the standard design keys (problem, "
                    "objective, design, constraints, envelope sensitivities, evaluations, wall_s, status), the "
                    "Nelder-Mead baseline, per-start results, the local check, the motor profile summary, provenance",
    "motor_profile.csv": "motor angle, speed, acceleration and torques over one wingbeat (inverse kinematics), "
                         "with a per-sample status",
    "kinematics.csv": "wing angle, transmission G and transmission angle of the optimised linkage vs crank angle",
    "starts.csv": "every multi-start: starting link ratios, final J_design, status, feasibility, KKT polish",
    "*.png": "Fig. 3 (phi_dot vs phi), phi/G vs beta, mechanism drawings, optimisation history, motor profile",
}


def run(config=None) -> Study:
    """Analyse the configured linkage, design its link lengths and derive the motor profile.

    Arguments:
        config: a :class:`~flapjax.config.Config`, a TOML path, a dict of overrides or
            ``None`` (the shipped configs/linkage.toml).

    Returns:
        A :class:`~flapjax.study.Study`; ``data`` holds the problem, the
        :class:`~flapjax.optimize.Result`, the baseline, the linkages and the motor profile.
    """
    cfg = resolve("linkage", config)
    v = cfg.values
    d, inv = v["design"], v["inverse"]
    lk0 = initial_linkage(v)
    prob = design_problem(v)
    J0 = prob.j_ref  # J_design of the initial linkage (rad^3), the objective scale
    opts = solver_options(d["starts"], d["seed"], d["outer_iterations"], d["inner_iterations"])
    u0 = start_points(prob, opts)
    res = solve(prob, opts, u_starts=u0)
    lk = prob.linkage(jnp.asarray(res.info["ratios"]))
    base = nelder_mead(prob, u0, max_evaluations=d["baseline_maxfev"]) if d["baseline"] else None
    check = optimality_check(prob, res)

    T = 1.0 / inv["frequency"]
    fr = np.asarray(inv["segments"], float)
    tseg = tuple(T * fr / fr.sum())
    t = jnp.linspace(0.0, T, inv["samples"])
    beta = jnp.linspace(0.0, 2 * jnp.pi, 721)
    c = _curves(lk0, lk, beta, t, jnp.asarray(tseg), jnp.asarray(v["plot"]["crank_angles"], jnp.float64),
                jnp.asarray([inv["wing_inertia"], inv["aero_damping"], inv["rotor_inertia"]], jnp.float64))
    st, mp, phi, pd = c["stroke"], c["motor"], c["phi"], c["phi_dot"]
    fwd = forward_check(lk, tseg, st.stroke)
    ik_status = Status(int(jnp.max(mp.status))).name.lower()
    status = res.status if res.status != "ok" else ("ok" if ik_status == "ok" else f"motor_profile_{ik_status}")

    mlo, mhi = c["mu_range"]
    j_ref = prob.j_ref
    J = res.objective * j_ref
    summary = {
        "problem": {"kind": "linkage", "variables": list(prob.variables), "completed": prob.completed,
                    "inequalities": list(prob.inequality_names), "equalities": list(prob.equality_names),
                    "objective": "J_design (minimise), rad^3", "j_ref": j_ref},
        **res.summary(),
        "objective": J, "objective_initial": J0, "objective_normalised": res.objective,
        "sensitivities": {k: s * j_ref for k, s in res.sensitivities.items()},
        "status": status, "design_status": res.status,
        "L1": float(lk.L1), "L2": float(lk.L2), "L3": float(lk.L3), "L4": float(lk.L4),
        "gear_ratio": float(lk.gear_ratio), "stroke_deg": math.degrees(float(st.stroke)),
        "J_design_initial": J0, "J_design": J,
        "min_transmission_deg": math.degrees(float(mlo)), "max_transmission_deg": math.degrees(float(mhi)),
        "grashof": grashof(lk),
        "violation": max([0.0] + [abs(c["value"]) if c.get("kind") == "equality" else max(c["value"], 0.0)
                                  for c in res.constraints.values() if "kind" in c]),
        "J_per_start": [None if s["objective"] is None else s["objective"] * j_ref for s in res.starts],
        "status_per_start": [s["status"] for s in res.starts],
        "baseline": _baseline_summary(base, j_ref),
        "local_check": check,
        "downstroke_fraction": float(st.downstroke_fraction),
        "units": {"L": "m", "J_design": "rad^3 (wing coordinates, beta_dot = 1 rad/s)", "wall_s": "s",
                  "sensitivities": "dJ_design*/d(parameter), rad^3 per SI unit of the parameter"},
        "inverse_kinematics": {
            "frequency_hz": inv["frequency"],
            "max_motor_speed_rpm": float(jnp.max(mp.beta_dot)) * 60 / (2 * math.pi),
            "min_motor_speed_rpm": float(jnp.min(mp.beta_dot)) * 60 / (2 * math.pi),
            "max_motor_torque_Nm": float(jnp.max(jnp.abs(mp.motor_torque))),
            "forward_check_rel_error": fwd["rel_error"], "status": ik_status},
        "status_counts": {"motor_profile_samples": count_status(mp.status), "best_design": res.status,
                          "motor_profile": ik_status},
    }
    X0 = np.concatenate([np.asarray(complete_starts(prob, u0[i:i + 1])) for i in range(len(u0))])  # one shape: info()'s
    tables = {
        "motor_profile.csv": {"t_s": t, "phi_rad": phi, "phi_dot_rad_s": pd, "beta_rad": mp.beta,
                              "beta_dot_rad_s": mp.beta_dot, "beta_ddot_rad_s2": mp.beta_ddot,
                              "wing_torque_Nm": mp.wing_torque, "motor_torque_Nm": mp.motor_torque, "status": mp.status},
        "kinematics.csv": {"beta_rad": beta, "phi_wing_rad": c["final"]["phi"], "G": c["final"]["G"],
                           "G_eq2": c["final"]["G_eq2"], "transmission_angle_rad": c["final"]["mu"]},
        "starts.csv": {"start": np.arange(len(X0)), "x0_L2_L1": X0[:, 0], "x0_L3_L1": X0[:, 1], "x0_L4_L1": X0[:, 2],
                       "x0_gear_ratio": X0[:, 3],
                       "J_design": [np.nan if s["objective"] is None else s["objective"] * j_ref for s in res.starts],
                       "feasible": [int(s["feasible"]) for s in res.starts],
                       "polished": [int(s["polished"]) for s in res.starts],
                       "status": [int(Status[s["status"].upper()]) for s in res.starts]},
    }
    figures = {
        "fig3_phidot_vs_phi.png": functools.partial(_fig3, c, (J0, J), v["plot"]["motor_speeds_hz"]),
        "phi_G_vs_beta.png": functools.partial(_phi_g, c),
        "mechanism.png": functools.partial(_mechanism, lk, v["plot"]["crank_angles"], c),
        "optimisation_history.png": functools.partial(_history, res, base, j_ref),
        "motor_profile.png": functools.partial(_motor, t, pd, mp),
    }
    headline = headline_line(status, J0, J, summary["stroke_deg"])
    return Study("linkage", TITLE, summary, cfg, status=status, headline=headline, tables=tables, figures=figures,
                 readme=README, exempt=("J_per_start", "baseline", "local_check", "starts"),
                 data={"problem": prob, "result": res, "baseline": base, "initial": lk0, "linkage": lk,
                       "motor_profile": mp, "local_check": check})


def _baseline_summary(base, j_ref):
    if base is None:
        return None
    return {"J_design": base["objective"] * j_ref, "evaluations": base["evaluations"], "wall_s": base["wall_s"],
            "violation": base["violation"], "design": base["design"],
            "J_per_start": [s["objective"] * j_ref for s in base["per_start"]],
            "evaluations_per_start": [s["evaluations"] for s in base["per_start"]],
            "method": "scipy Nelder-Mead from the same starts on the same reduced problem (stroke equality "
                      "eliminated, sine-transformed box), exact penalty 100 on the constraints"}


@program
def _curves(lk0, lk, beta, t, t_seg, crank_angles, loads):
    """Every curve of the tables and figures, in one program: for the initial and the optimised
    linkage over the crank angles ``beta`` (eq. (1), eq. (2) both ways, the transmission angle, the
    rocker), and the motor profile of the optimised one on split-cycle kinematics at times ``t``."""
    def curves(lk_):
        return {"phi": wing_angle(lk_, beta), "G": transmission(lk_, beta), "nG": lk_.gear_ratio * transmission(lk_, beta),
                "G_eq2": transmission_eq2(lk_, beta), "mu": transmission_angle(lk_, beta),
                "rocker": rocker_angle(lk_, beta)}

    st = stroke(lk)
    phi, pd, pdd, ds = split_cycle_profile(t, tuple(t_seg[i] for i in range(4)), st.stroke)
    mp = inverse_kinematics(lk, phi, pd, pdd, ds, wing_inertia=loads[0], aero_damping=loads[1], rotor_inertia=loads[2])
    return {"beta": beta, "initial": curves(lk0), "final": curves(lk), "stroke": st, "motor": mp, "phi": phi,
            "phi_dot": pd, "mu_range": transmission_angle_range(lk), "rocker_at": rocker_angle(lk, crank_angles)}


def headline_line(status: str, J0: float, J: float, stroke_deg: float) -> str:
    """The line ``flapjax linkage`` prints: J_design from the configured linkage to the design's, or, for a
    failed design, its status and the last iterate (never headlined as an improvement)."""
    if status == "ok":
        return f"J_design {J0:.6g} -> {J:.6g} (stroke {stroke_deg:.4f} deg, status {status})"
    return (f"linkage: {status}: no design (last iterate J_design {J:.6g}, stroke {stroke_deg:.4f} deg; the configured "
            f"linkage {J0:.6g})")
