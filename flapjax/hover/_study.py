"""The hover study: config -> limit cycle, Floquet multipliers, cycle means, loads -> :class:`~flapjax.study.Study`.

The chain of ``flapjax hover`` (Vejdani et al. 2022, Secs. 3-5.1): the multiple-shooting
limit cycle (Sec. 4, optionally optimised for power or frequency), the Floquet
multipliers of the Poincare map (eq. (4)), the cycle-mean loads and power, a dense
simulation of the cycle, and the figures (Figs. 7 and 9 analogues).
"""

from __future__ import annotations

import functools
import time

import numpy as np

from ..study import Study
from ._plots import FIGURES as _FIGURES

__all__ = ["run", "README_FILES", "U_NAMES", "X_NAMES"]

U_NAMES = ["t_R1", "t_R2", "t_R3", "t_R4", "t_L1", "t_L3"]
X_NAMES = ["x", "y", "z", "roll", "pitch", "yaw", "x_dot", "y_dot", "z_dot", "roll_dot", "pitch_dot", "yaw_dot"]
SHAPE_KEYS = ["T_s", "downstroke_fraction", "downstroke_bias", "upstroke_bias", "downstroke_bias_R_minus_L",
              "upstroke_bias_R_minus_L"]

README_FILES = {
    "summary.json": "the hover limit cycle: period, time intervals u*, state x*, residuals, mean loads and power, "
                    "Floquet multipliers, status and status counts, resolved config and provenance",
    "jacobians.json": "Poincare-map Jacobians dP/dx, dP/du at (x*, u*) (reusable by `flapjax control` "
                      "through control.limit_cycle_file)",
    "wing_kinematics.png": "flapping angle and velocity of both wings on the limit cycle (cf. Fig. 7)",
    "aero_loads.png": "aero force / weight and moment about the body CoM, global frame (cf. Fig. 9)",
    "wing_torques.png": "motor torques and mechanical power of both wings (eq. (3))",
    "body_states.png": "the 12 body states along the limit cycle",
}


def run(config=None) -> Study:
    """Run the hover study.

    Arguments:
        config: a hover :class:`~flapjax.config.Config`, a TOML path, a raw dict (merged over
            the shipped ``vejdani2022.toml``) or ``None`` (the shipped file).

    Returns:
        a :class:`~flapjax.study.Study`: summary (``frequency_hz``, ``u_star``, ``x_star``,
        residuals, mean loads and power, Floquet multipliers, status, ...), ``jacobians.json``
        and the four figures; ``data`` holds the :class:`LimitCycle`, the Floquet dict,
        the cycle means, the dense simulation and the :class:`HoverParams`.
    """
    import jax.numpy as jnp

    from ..config import resolve
    from ..progress import debug, stages
    from ..status import CAUSES, Status
    from ._config import params_from_config, shape_guess
    from ._limit_cycle import find_limit_cycle, floquet
    from ._poincare import cycle_means, simulate_cycle

    cfg = resolve("hover", config)
    p = params_from_config(cfg)
    lc_cfg = cfg["limit_cycle"]
    k, steps = int(lc_cfg["segments_per_interval"]), int(lc_cfg["steps"])
    shape0 = shape_guess(lc_cfg)
    fb = tuple(lc_cfg["fraction_bounds"])
    bar = stages("hover", ("limit cycle", "Floquet multipliers", "cycle means", "dense simulation"))
    t0 = time.perf_counter()
    lc = find_limit_cycle(p, shape0, objective=lc_cfg["objective"], k=k, steps=steps, bounds=(fb, fb),
                          max_steps=int(lc_cfg["max_iterations"]), outer_iters=int(lc_cfg["outer_iterations"]))
    solve_s = time.perf_counter() - t0
    bar.update(1)
    x, u = jnp.asarray(lc.x_star), jnp.asarray(lc.u_star)
    fl = floquet(p, x, u, steps=steps, k=k)
    bar.update(1)
    cm = cycle_means(p, x, u, steps=steps, k=k)
    bar.update(1)
    sim = simulate_cycle(p, x, u, points_per_interval=int(cfg["output"]["points_per_interval"]), steps=steps * k)
    bar.update(1)
    bar.close()
    debug(f"hover: limit cycle solved in {solve_s:.2f} s")
    T = float(lc.shape[0])
    lam = fl["multipliers"]
    status = Status(lc.status).name.lower()
    summary = {
        "period_s": T,
        "frequency_hz": 1.0 / T,
        "u_star": lc.u_star,
        "x_star": lc.x_star,
        "periodicity_residual": lc.periodicity_residual,
        "mean_force_N": cm["mean_force_N"],
        "mean_torque_Nm": cm["mean_torque_Nm"],
        "weight_N": float(p.weight),
        "mean_power_W": float(cm["mean_power_W"]),
        "floquet_multipliers": [[float(z.real), float(z.imag)] for z in lam],
        "status": status,
        "mean_aero_power_W": float(cm["mean_aero_power_W"]),
        "peak_torque_Nm": np.max(np.abs(np.asarray(sim["tau"])), axis=0),
        "floquet_neutral": fl["neutral"].tolist(),
        "floquet_neutral_residual": fl["neutral_residual"],
        "max_floquet_modulus_non_neutral": float(np.max(np.abs(lam[~fl["neutral"]]))),
        "u_names": U_NAMES,
        "x_names": X_NAMES,
        "shape": dict(zip(SHAPE_KEYS, lc.shape.tolist())),
        "objective": lc.objective,
        "objective_value": lc.objective_value,
        "shooting_segments": 6 * k,
        "shooting_residual": lc.shooting_residual,
        "newton_iterations": lc.iterations,
        "solve_time_s": solve_s,
        "status_counts": {"limit_cycle": {status: 1}},
    }
    if lc.optimization is not None:
        o = lc.optimization
        summary["optimization"] = {key: o[key] for key in ("objective", "objective_initial", "design", "evaluations",
                                                          "wall_s", "compile_s", "status")}
    jac = {"dP_dx": fl["A"], "dP_du": fl["B"], "x_star": lc.x_star, "u_star": lc.u_star, "steps": steps,
           "segments_per_interval": k, "status": status}
    figures = {name: functools.partial(draw, sim=sim, p=p, T=T) for name, draw in _FIGURES.items()}
    headline = (f"hover: {status}  f = {1 / T:.3f} Hz  residual = {lc.periodicity_residual:.2e}  "
                f"F_z/W = {float(cm['mean_force_N'][2]) / float(p.weight):.9f}  P = {summary['mean_power_W']:.4f} W  "
                f"max |lambda| = {summary['max_floquet_modulus_non_neutral']:.4f}")
    summary["cause"] = None
    if status != "ok":  # no limit cycle: its cause, and no figure or headline numbers presented as results
        res = lc.periodicity_residual
        summary["cause"] = (f"no limit cycle: {CAUSES[Status(lc.status)]} ({lc.iterations} Newton iterations, "
                            + (f"periodicity residual {res:.1e})" if np.isfinite(res) else "the iterate is not finite)"))
        headline, figures = f"hover: {status}: {summary['cause']}", {}
    return Study(kind="hover", title="flapjax hover: 3D hovering limit cycle (Vejdani et al. 2022)", summary=summary,
                 config=cfg, status=status, headline=headline, files={"jacobians.json": jac}, figures=figures,
                 readme=dict(README_FILES), exempt=("floquet_multipliers", "max_floquet_modulus_non_neutral"),
                 data={"limit_cycle": lc, "floquet": fl, "cycle_means": cm, "simulation": sim, "params": p})
