"""``flapjax hover``: hovering limit cycle of the 3D two-winged robot (Vejdani et al. 2022)."""

from __future__ import annotations

import time
from pathlib import Path

HELP = "find the 3D hovering limit cycle (multiple shooting), its Floquet multipliers and loads"
EXAMPLE = "flapjax hover configs/vejdani2022.toml --out results/hover"


# top-level tables that identify a hover config (for `flapjax config show`)
CONFIG_TABLES = ("body", "wing", "aero", "limit_cycle", "output")


def resolve_config(path) -> dict:
    """The fully resolved hover config (merged over configs/vejdani2022.toml, SI units)."""
    from ..hover import load_hover_config

    return load_hover_config(path)


def add_arguments(parser):
    parser.add_argument("config", nargs="?", default=None, metavar="CONFIG",
                        help="TOML merged over the shipped configs/vejdani2022.toml")
    parser.add_argument("--out", metavar="DIR", default=None, help="output folder (default: results/hover-<time>)")
    parser.add_argument("--allow-failures", action="store_true",
                        help="exit 0 even if the limit cycle has a non-ok status")


README_FILES = {
    "summary.json": "the hover limit cycle: period, time intervals u*, state x*, residuals, mean loads and power, "
                    "Floquet multipliers, status and status counts, resolved config and provenance",
    "jacobians.json": "Poincare-map Jacobians dP/dx, dP/du at (x*, u*) (reusable by `flapjax control` "
                      "through control.limit_cycle_file)",
    "*.png": "wing kinematics, aero loads, wing torques and body states along the limit cycle",
}


def _plots(out: Path, sim, p, T):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.asarray(sim["t"]) / T
    q, qd = np.asarray(sim["q"]), np.asarray(sim["qd"])
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    for i, name in ((6, "left"), (7, "right")):
        ax[0].plot(t, np.degrees(q[:, i]), label=name)
        ax[1].plot(t, np.degrees(qd[:, i]), label=name)
    ax[0].set_ylabel("flapping angle [deg]")
    ax[1].set_ylabel("flapping velocity [deg/s]")
    ax[1].set_xlabel("t / T")
    ax[0].legend()
    ax[0].set_title("wing kinematics on the limit cycle (cf. Vejdani et al. Fig. 7)")
    fig.tight_layout()
    fig.savefig(out / "wing_kinematics.png", dpi=120)
    plt.close(fig)

    W = float(p.weight)
    S = float(p.wing_length)
    F, M = np.asarray(sim["force"]) / W, np.asarray(sim["moment"]) / (W * S)
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    for j, c in enumerate("xyz"):
        ax[0].plot(t, F[:, j], label=f"F_{c}")
        ax[1].plot(t, M[:, j], label=f"M_{c}")
    ax[0].set_ylabel("force / BW")
    ax[1].set_ylabel("moment / (BW s)")
    ax[1].set_xlabel("t / T")
    ax[0].legend(ncol=3)
    ax[1].legend(ncol=3)
    ax[0].set_title("aero loads, global frame, about body CoM (cf. Fig. 9)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "aero_loads.png", dpi=120)
    plt.close(fig)

    tau, pw = np.asarray(sim["tau"]), np.asarray(sim["power"])
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    for i, name in ((0, "left"), (1, "right")):
        ax[0].plot(t, tau[:, i] * 1e3, label=name)
        ax[1].plot(t, pw[:, i], label=name)
    ax[0].set_ylabel("motor torque [mN m]")
    ax[1].set_ylabel("mechanical power [W]")
    ax[1].set_xlabel("t / T")
    ax[0].legend()
    ax[0].set_title("wing torques the motors supply (eq. (3))", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "wing_torques.png", dpi=120)
    plt.close(fig)

    X = np.asarray(sim["state"])
    names = ["x [mm]", "y [mm]", "z [mm]", "roll [deg]", "pitch [deg]", "yaw [deg]"]
    fig, ax = plt.subplots(2, 6, sharex=True, figsize=(14, 4.5))
    for j in range(6):
        f = 1e3 if j < 3 else np.degrees(1.0)
        ax[0, j].plot(t, X[:, j] * f)
        ax[0, j].set_title(names[j], fontsize=9)
        ax[1, j].plot(t, X[:, 6 + j] * f)
        ax[1, j].set_title("d/dt " + names[j].replace("]", "/s]"), fontsize=9)
        ax[1, j].set_xlabel("t / T")
    fig.suptitle("body states along the limit cycle")
    fig.tight_layout()
    fig.savefig(out / "body_states.png", dpi=120)
    plt.close(fig)


def run(args) -> int:
    import jax.numpy as jnp
    import numpy as np

    import flapjax  # noqa: F401
    from flapjax.io import fresh_run_dir, mark_nonfinite, provenance, write_json, write_readme
    from flapjax.progress import debug, progress
    from flapjax.status import Status
    from flapjax.hover import (cycle_means, find_limit_cycle, floquet, load_hover_config, params_from_config,
                               simulate_cycle)

    cfg = load_hover_config(args.config)
    p = params_from_config(cfg)
    lc_cfg = cfg["limit_cycle"]
    out = Path(args.out) if args.out else fresh_run_dir("hover")
    out.mkdir(parents=True, exist_ok=True)
    k, steps = int(lc_cfg["segments_per_interval"]), int(lc_cfg["steps"])
    shape0 = np.array([lc_cfg["period_guess"], lc_cfg["downstroke_fraction"], lc_cfg["downstroke_bias_guess"],
                       lc_cfg["upstroke_bias"], 0.0, 0.0])
    bar = progress(total=4, desc="hover", unit="stage")
    t0 = time.perf_counter()
    fb = tuple(lc_cfg["fraction_bounds"])
    lc = find_limit_cycle(p, shape0, objective=lc_cfg["objective"], k=k, steps=steps,
                          bounds=(fb, fb), max_steps=int(lc_cfg["max_iterations"]),
                          outer_iters=int(lc_cfg["outer_iterations"]))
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
    T = float(lc.shape[0])
    lam = fl["multipliers"]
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
        "status": Status(lc.status).name.lower(),
        "mean_aero_power_W": float(cm["mean_aero_power_W"]),
        "peak_torque_Nm": np.max(np.abs(np.asarray(sim["tau"])), axis=0),
        "floquet_neutral": fl["neutral"].tolist(),
        "floquet_neutral_residual": fl["neutral_residual"],
        "max_floquet_modulus_non_neutral": float(np.max(np.abs(lam[~fl["neutral"]]))),
        "u_names": ["t_R1", "t_R2", "t_R3", "t_R4", "t_L1", "t_L3"],
        "x_names": ["x", "y", "z", "roll", "pitch", "yaw", "x_dot", "y_dot", "z_dot", "roll_dot", "pitch_dot",
                    "yaw_dot"],
        "shape": dict(zip(["T_s", "downstroke_fraction", "downstroke_bias", "upstroke_bias",
                           "downstroke_bias_R_minus_L", "upstroke_bias_R_minus_L"], lc.shape.tolist())),
        "objective": lc.objective,
        "objective_value": lc.objective_value,
        "shooting_segments": 6 * k,
        "shooting_residual": lc.shooting_residual,
        "newton_iterations": lc.iterations,
        "solve_time_s": solve_s,
        "status_counts": {"limit_cycle": {Status(lc.status).name.lower(): 1}},
        "provenance": provenance(cfg, config_file=args.config or "configs/vejdani2022.toml", include_config=True),
    }
    mark_nonfinite(summary, exempt=("floquet_multipliers", "max_floquet_modulus_non_neutral"))
    debug(f"hover: limit cycle solved in {solve_s:.2f} s")
    write_json(out / "jacobians.json", {"dP_dx": fl["A"], "dP_du": fl["B"], "x_star": lc.x_star,
                                        "u_star": lc.u_star, "steps": steps, "segments_per_interval": k,
                                        "status": summary["status"]})
    _plots(out, sim, p, T)
    write_readme(out, README_FILES, title="flapjax hover: 3D hovering limit cycle (Vejdani et al. 2022)")
    write_json(out / "summary.json", summary)
    print(f"hover: {summary['status']}  f = {1 / T:.3f} Hz  residual = {lc.periodicity_residual:.2e}  "
          f"F_z/W = {float(cm['mean_force_N'][2]) / float(p.weight):.9f}  P = {summary['mean_power_W']:.4f} W  "
          f"max |lambda| = {summary['max_floquet_modulus_non_neutral']:.4f}  -> {out}")
    if summary["status"] != "ok" and not args.allow_failures:
        import sys

        print(f"error: limit cycle status {summary['status']}; use --allow-failures to exit 0", file=sys.stderr)
        return 1
    return 0
