"""``flapjax linkage``: four-bar flapping linkage analysis and link-length design.

Vejdani et al. 2022, Sec. 2 (Figs. 1-4): kinematics of the initial design, gradient-based
multi-start design of L1..L4 against J_design with a Nelder-Mead baseline, and the motor
profile for split-cycle wing kinematics (Fig. 7) by inverse kinematics.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..config import ConfigError, Field, deep_merge, default_config_path, load_toml, validate

HELP = "four-bar flapping linkage: kinematics, symmetry design of L1..L4, motor profiles"
EXAMPLE = "flapjax linkage configs/linkage.toml --out results/linkage"

# top-level tables that identify a linkage config (for `flapjax config show`)
CONFIG_TABLES = ("linkage", "design", "plot", "inverse")

SCHEMA = {
    "linkage": {
        "L1": Field(float, 5.0, unit="mm", si="m", positive=True, doc="crank length"),
        "L2": Field(float, 20.0, unit="mm", si="m", positive=True, doc="coupler length"),
        "L3": Field(float, 6.91, unit="mm", si="m", positive=True, doc="rocker / wing gear arm"),
        "L4": Field(float, 21.0, unit="mm", si="m", positive=True, doc="ground link"),
        "gear_ratio": Field(float, 1.5, positive=True, doc="wing angle per rocker angle"),
    },
    "design": {
        "stroke_deg": Field(float, 140.0, unit="deg", si="rad", positive=True, max=2 * math.pi,
                            doc="wing stroke 2 phi0 (equality)"),
        "transmission_min_deg": Field(float, 30.0, unit="deg", si="rad", positive=True, max=math.pi / 2,
                                      doc="smallest transmission angle mu_min"),
        "ratio_min": Field(float, 1.2, positive=True, doc="lower bound on L2/L1, L3/L1, L4/L1 (> 1)"),
        "ratio_max": Field(float, 6.0, positive=True, doc="upper bound on L2/L1, L3/L1, L4/L1"),
        "free_gear_ratio": Field(bool, False, doc="gear ratio is a design variable"),
        "gear_ratio_min": Field(float, 1.0, positive=True, doc="lower bound on a free gear ratio"),
        "gear_ratio_max": Field(float, 3.0, positive=True, doc="upper bound on a free gear ratio"),
        "starts": Field(int, 8, min=1, max=1024, doc="multi-start count"),
        "seed": Field(int, 0, nonnegative=True, doc="seed of the starting points"),
        "quadrature_nodes": Field(int, 64, min=8, max=1024, doc="Gauss-Legendre nodes of J_design"),
        "outer_iterations": Field(int, 8, min=1, max=100, doc="augmented-Lagrangian updates"),
        "inner_iterations": Field(int, 40, min=1, max=1000, doc="L-BFGS iterations per update"),
        "baseline": Field(bool, True, doc="run the Nelder-Mead baseline"),
        "baseline_maxfev": Field(int, 4000, min=10, doc="baseline evaluations per start (at most)"),
    },
    "plot": {
        "motor_speeds_hz": Field(list, [10.0, 15.0, 20.0], unit="Hz", positive=True,
                                 doc="crank speeds for the Fig. 3 plot"),
        "crank_angles_deg": Field(list, [0.0, 60.0, 120.0, 180.0, 240.0, 300.0], unit="deg", si="rad",
                                  doc="crank angles of the mechanism drawings"),
    },
    "inverse": {
        "frequency": Field(float, 20.0, unit="Hz", positive=True, doc="wingbeat frequency"),
        "segments": Field(list, [0.25, 0.25, 0.25, 0.25], positive=True, doc="t1..t4 / T (Fig. 7)"),
        "samples": Field(int, 401, min=8, max=100000, doc="time samples of the motor profile"),
        "wing_inertia": Field(float, 3.75e-7, unit="kg*m^2", nonnegative=True, doc="wing inertia about the hinge"),
        "aero_damping": Field(float, 2.5e-7, unit="N*m*s^2", nonnegative=True, doc="quadratic aero damping"),
        "rotor_inertia": Field(float, 0.0, unit="kg*m^2", nonnegative=True, doc="motor rotor + crank inertia"),
    },
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", default=None, metavar="CONFIG",
                        help="TOML config (merged over the shipped configs/linkage.toml)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default: a fresh results/linkage-*)")
    parser.add_argument("--allow-failures", action="store_true",
                        help="exit 0 even if the design or the motor profile has a non-ok status")


README_FILES = {
    "summary.json": "optimised link lengths (m), J_design before/after, the Nelder-Mead baselines, per-start "
                    "statuses and status counts, the motor profile summary, resolved config and provenance",
    "motor_profile.csv": "motor angle, speed, acceleration and torques over one wingbeat (inverse kinematics), "
                         "with a per-sample status",
    "kinematics.csv": "wing angle, transmission G and transmission angle of the optimised linkage vs crank angle",
    "starts.csv": "every multi-start: starting and final link ratios, J_design, violation, evaluations, status",
    "*.png": "Fig. 3 (phi_dot vs phi), phi/G vs beta, mechanism drawings, optimisation history, motor profile",
}


def resolve_config(path) -> dict:
    """The fully resolved linkage config (defaults merged, SI units), checked as :func:`load_config` does."""
    return load_config(path)


def check_config(path: str | None) -> tuple[dict, Path]:
    """The cheap part of :func:`load_config`: schema, bounds and assembly of the initial linkage.

    Returns:
        ``(cfg, file)``: the validated config (SI) and the file named in errors.
    """
    from .. import linkage as L

    dpath = default_config_path("linkage")
    raw = load_toml(dpath)
    file = dpath
    if path is not None:
        raw = deep_merge(raw, load_toml(path))
        file = Path(path)
    cfg = validate(raw, SCHEMA, file=file)
    d = cfg["design"]
    if len(cfg["inverse"]["segments"]) != 4:
        raise ConfigError(file, "inverse.segments", f"needs four time fractions t1..t4 / T, got {len(cfg['inverse']['segments'])}")
    if d["ratio_min"] <= 1.0:
        raise ConfigError(file, "design.ratio_min", "must be > 1 so that the crank L1 is the shortest link (Grashof)")
    if d["ratio_max"] <= d["ratio_min"]:
        raise ConfigError(file, "design.ratio_max", "must exceed design.ratio_min")
    if d["free_gear_ratio"] and d["gear_ratio_max"] <= d["gear_ratio_min"]:
        raise ConfigError(file, "design.gear_ratio_max", "must exceed design.gear_ratio_min")
    lk = L.make_linkage(*(cfg["linkage"][k] for k in ("L1", "L2", "L3", "L4", "gear_ratio")))
    problems = L.check_linkage(lk)
    if problems:
        raise ConfigError(file, "linkage", "linkage cannot assemble: " + "; ".join(problems))
    return cfg, file


def load_config(path: str | None) -> dict:
    """Load, merge over the shipped default, validate, and check the linkage geometry.

    Raises:
        ConfigError naming the violated condition: the initial linkage does not assemble
        (Grashof crank-rocker, |asin argument of eq. (1)| <= 1), the ratio bounds are
        inconsistent, or the stroke is unreachable within the bounds and the
        transmission-angle limit.
    """
    from .. import linkage as L

    cfg, file = check_config(path)
    d = cfg["design"]
    lk = L.make_linkage(*(cfg["linkage"][k] for k in ("L1", "L2", "L3", "L4", "gear_ratio")))
    prob = _problem(cfg, lk)
    best = L.max_feasible_stroke(prob)
    if best < d["stroke_deg"]:
        gear = (f"gear ratio <= {d['gear_ratio_max']:g}" if d["free_gear_ratio"]
                else f"gear ratio {cfg['linkage']['gear_ratio']:g}")
        raise ConfigError(
            file, "design.stroke_deg",
            f"stroke {math.degrees(d['stroke_deg']):.2f} deg unreachable: with {gear}, link ratios in "
            f"[{d['ratio_min']:g}, {d['ratio_max']:g}] and transmission angle in "
            f"[{math.degrees(d['transmission_min_deg']):g}, {180 - math.degrees(d['transmission_min_deg']):g}] deg "
            f"the largest wing stroke is about {math.degrees(best):.2f} deg (raise the gear ratio or relax the limits)")
    return cfg


def _problem(cfg, lk):
    from .. import linkage as L

    d = cfg["design"]
    return L.make_problem(cfg["linkage"]["L1"], d["stroke_deg"], d["transmission_min_deg"], cfg["linkage"]["gear_ratio"],
                          d["ratio_min"], d["ratio_max"], free_gear=d["free_gear_ratio"], gear_lo=d["gear_ratio_min"],
                          gear_hi=d["gear_ratio_max"], n_nodes=d["quadrature_nodes"], reference=lk)


def run(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import jax.numpy as jnp
    import numpy as np

    from .. import io
    from .. import linkage as L
    from ..progress import progress
    from ..status import Status, count_status

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else io.fresh_run_dir("linkage")
    out.mkdir(parents=True, exist_ok=True)
    d = cfg["design"]
    lk0 = L.make_linkage(*(cfg["linkage"][k] for k in ("L1", "L2", "L3", "L4", "gear_ratio")))
    prob = _problem(cfg, lk0)
    J0 = float(L.j_design(lk0, d["quadrature_nodes"]))

    steps = ["starts", "gradient design", "baseline", "local check", "motor profile", "plots"]
    bar = progress(total=len(steps), desc="linkage", unit="step")
    x0 = L.sample_starts(prob, d["starts"], d["seed"])
    bar.update()
    res = L.optimise_design(prob, x0, n_outer=d["outer_iterations"], max_inner=d["inner_iterations"])
    bar.update()
    b = res.best
    xb = res.x[b]
    lk = prob.linkage(xb)
    base = base_red = None
    if d["baseline"]:
        # the baseline: every constraint (stroke equality included) as a penalty
        base = L.baseline_nelder_mead(prob, x0, maxfev=d["baseline_maxfev"], eliminate=False)
        # and Nelder-Mead on exactly the gradient method's reduced formulation
        base_red = L.baseline_nelder_mead(prob, x0, maxfev=d["baseline_maxfev"], eliminate=True)
    bar.update()
    check = L.local_check(prob, xb)
    bar.update()

    # inverse kinematics for split-cycle wing kinematics
    inv = cfg["inverse"]
    T = 1.0 / inv["frequency"]
    fr = np.asarray(inv["segments"], float)
    tseg = tuple(T * fr / fr.sum())
    t = jnp.linspace(0.0, T, inv["samples"])
    st = L.stroke(lk)
    phi, pd, pdd, ds = L.split_cycle_profile(t, tseg, st.stroke)
    mp = L.inverse_kinematics(lk, phi, pd, pdd, ds, wing_inertia=inv["wing_inertia"],
                              aero_damping=inv["aero_damping"], rotor_inertia=inv["rotor_inertia"])
    fwd = L.forward_check(lk, tseg, st.stroke)
    bar.update()

    status = int(res.status[b])
    ik_status = int(jnp.max(mp.status))
    mlo, mhi = L.transmission_angle_range(lk)
    summary = {
        "L1": float(lk.L1), "L2": float(lk.L2), "L3": float(lk.L3), "L4": float(lk.L4),
        "gear_ratio": float(lk.gear_ratio),
        "stroke_deg": math.degrees(float(st.stroke)),
        "J_design_initial": J0,
        "J_design": float(res.J[b]),
        "min_transmission_deg": math.degrees(float(mlo)),
        "max_transmission_deg": math.degrees(float(mhi)),
        "grashof": L.grashof(lk),
        "baseline": _base_summary(base, "scipy Nelder-Mead from the same starts over L2/L1, L3/L1, L4/L1 "
                                        "(sine-transformed box), exact penalty on the stroke equality and the "
                                        "transmission-angle inequalities"),
        "baseline_reduced": _base_summary(base_red, "scipy Nelder-Mead from the same starts on the gradient "
                                                    "method's reduced variables (stroke equality eliminated), "
                                                    "exact penalty on the inequalities"),
        "evaluations": int(np.sum(res.evaluations)),
        "wall_s": float(res.wall_s),
        "compile_s": float(res.compile_s),
        "status": Status(status).name.lower(),
        "violation": float(res.violation[b]),
        "evaluations_per_start": [int(v) for v in res.evaluations],
        "J_per_start": [float(v) for v in res.J],
        "status_per_start": [Status(int(c)).name.lower() for c in res.status],
        "units": {"L": "m", "J_design": "rad^3 (wing coordinates, beta_dot = 1 rad/s)", "wall_s": "s"},
        "downstroke_fraction": float(st.downstroke_fraction),
        "local_check": check,
        "inverse_kinematics": {
            "frequency_hz": inv["frequency"],
            "max_motor_speed_rpm": float(jnp.max(mp.beta_dot)) * 60 / (2 * math.pi),
            "min_motor_speed_rpm": float(jnp.min(mp.beta_dot)) * 60 / (2 * math.pi),
            "max_motor_torque_Nm": float(jnp.max(jnp.abs(mp.motor_torque))),
            "forward_check_rel_error": fwd["rel_error"],
            "status": Status(ik_status).name.lower(),
        },
        "status_counts": {"starts": count_status(res.status), "motor_profile_samples": count_status(mp.status),
                          "best_design": Status(status).name.lower(), "motor_profile": Status(ik_status).name.lower()},
        "provenance": io.provenance(cfg, config_file=args.config or default_config_path("linkage"), include_config=True),
    }
    io.mark_nonfinite(summary, exempt=("J_per_start", "baseline", "baseline_reduced", "local_check"))
    io.write_csv(out / "motor_profile.csv", {
        "t_s": t, "phi_rad": phi, "phi_dot_rad_s": pd, "beta_rad": mp.beta, "beta_dot_rad_s": mp.beta_dot,
        "beta_ddot_rad_s2": mp.beta_ddot, "wing_torque_Nm": mp.wing_torque, "motor_torque_Nm": mp.motor_torque,
        "status": mp.status})
    beta = jnp.linspace(0.0, 2 * jnp.pi, 721)
    io.write_csv(out / "kinematics.csv", {
        "beta_rad": beta, "phi_wing_rad": L.wing_angle(lk, beta), "G": L.transmission(lk, beta),
        "G_eq2": L.transmission_eq2(lk, beta), "transmission_angle_rad": L.transmission_angle(lk, beta)})
    io.write_csv(out / "starts.csv", {
        "start": np.arange(len(x0)), "x0_L2_L1": x0[:, 0], "x0_L3_L1": x0[:, 1], "x0_L4_L1": x0[:, 2],
        "L2_L1": res.x[:, 0], "L3_L1": res.x[:, 1], "L4_L1": res.x[:, 2], "gear_ratio": res.x[:, 3],
        "J_design": res.J, "violation": res.violation, "evaluations": res.evaluations, "status": res.status})
    _plots(out, lk0, lk, res, base, base_red, cfg, t, phi, pd, mp)
    io.write_readme(out, README_FILES, title="flapjax linkage: four-bar linkage design (Vejdani et al. 2022, Sec. 2)")
    io.write_json(out / "summary.json", summary)
    bar.update()
    bar.close()
    print(f"J_design {J0:.6g} -> {summary['J_design']:.6g} "
          f"(stroke {summary['stroke_deg']:.4f} deg, status {summary['status']}); wrote {out}")
    failed = summary["status"] != "ok" or summary["inverse_kinematics"]["status"] != "ok"
    if failed and not args.allow_failures:
        import sys

        print(f"error: design status {summary['status']}, motor profile status "
              f"{summary['inverse_kinematics']['status']}; use --allow-failures to exit 0", file=sys.stderr)
        return 1
    return 0


def _base_summary(base, method):
    import numpy as np

    if base is None:
        return None
    b = base["best"]
    return {"J_design": float(base["J"][b]), "evaluations": int(np.sum(base["evaluations"])),
            "wall_s": float(base["wall_s"]), "violation": float(base["violation"][b]),
            "J_per_start": [float(v) for v in base["J"]],
            "evaluations_per_start": [int(v) for v in base["evaluations"]], "method": method}


def _plots(out, lk0, lk, res, base, base_red, cfg, t, phi, pd, mp):
    import jax.numpy as jnp
    import matplotlib.pyplot as plt
    import numpy as np

    from .. import linkage as L

    beta = jnp.linspace(0.0, 2 * jnp.pi, 721)
    # Fig. 3: phi_dot vs phi for several motor speeds
    fig, axs = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, l, name in [(axs[0], lk0, "initial"), (axs[1], lk, "optimised")]:
        ph = np.degrees(np.asarray(L.wing_angle(l, beta)))
        G = np.asarray(l.gear_ratio * L.transmission(l, beta))
        for f in cfg["plot"]["motor_speeds_hz"]:
            ax.plot(ph, np.degrees(G * 2 * np.pi * f), label=f"beta_dot = {f:g} rev/s")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("wing angle phi (deg)")
        ax.set_title(f"{name}: J_design = {float(L.j_design(l)):.4g}")
    axs[0].set_ylabel("wing velocity phi_dot (deg/s)")
    axs[1].legend(fontsize=8)
    fig.suptitle("Wing velocity vs wing angle (cf. Vejdani et al. Fig. 3)")
    fig.tight_layout()
    fig.savefig(out / "fig3_phidot_vs_phi.png", dpi=120)
    plt.close(fig)

    # phi(beta) and G(beta)
    fig, axs = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for l, name in [(lk0, "initial"), (lk, "optimised")]:
        axs[0].plot(np.degrees(beta), np.degrees(np.asarray(L.wing_angle(l, beta))), label=name)
        axs[1].plot(np.degrees(beta), np.asarray(l.gear_ratio * L.transmission(l, beta)), label=name)
    st = L.stroke(lk)
    for ax in axs:
        ax.axvspan(np.degrees(float(st.beta_lo)), np.degrees(float(st.beta_hi)), color="0.9", label="downstroke (opt.)")
    axs[0].set_ylabel("wing angle phi (deg)")
    axs[1].set_ylabel("G = d phi / d beta (wing)")
    axs[1].set_xlabel("crank angle beta (deg)")
    axs[0].legend(fontsize=8)
    fig.suptitle("Eq. (1) and the transmission of eq. (2)")
    fig.tight_layout()
    fig.savefig(out / "phi_G_vs_beta.png", dpi=120)
    plt.close(fig)

    # mechanism drawings (Fig. 1)
    angs = cfg["plot"]["crank_angles_deg"]
    fig, axs = plt.subplots(1, len(angs), figsize=(2.4 * len(angs), 3.2))
    axs = np.atleast_1d(axs)
    s = 1e3  # mm
    for ax, b in zip(axs, angs):
        C = np.array([np.cos(b), np.sin(b)]) * float(lk.L1)
        R = np.array([0.0, float(lk.L4)])
        p = float(L.rocker_angle(lk, jnp.asarray(b)))
        D = R + float(lk.L3) * np.array([np.cos(p), np.sin(p)])
        ax.plot(*(s * np.array([[0, 0], C]).T), "r-", lw=3, label="crank L1")
        ax.plot(*(s * np.array([C, D]).T), "b-", lw=2, label="coupler L2")
        ax.plot(*(s * np.array([R, D]).T), "g-", lw=3, label="rocker L3")
        ax.plot(*(s * np.array([[0, 0], R]).T), "k--", lw=1, label="ground L4")
        ax.plot(*(s * np.array([[0, 0], R]).T), "ko")
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(s * float(lk.L1) * np.cos(th), s * float(lk.L1) * np.sin(th), ":", color="0.6", lw=0.8)
        pr = np.asarray(L.rocker_angle(lk, jnp.asarray(th)))
        ax.plot(s * float(lk.L3) * np.cos(pr), s * (float(lk.L4) + float(lk.L3) * np.sin(pr)), ":", color="g", lw=0.8)
        span = float(lk.L1 + lk.L3) * 1.15
        ax.set_xlim(-s * span, s * span)
        ax.set_ylim(-s * float(lk.L1) * 1.3, s * (float(lk.L4) + float(lk.L3) * 1.15))
        ax.set_aspect("equal")
        ax.set_title(f"beta = {np.degrees(b):.0f} deg", fontsize=9)
        ax.tick_params(labelsize=7)
    axs[0].legend(fontsize=6, loc="lower left")
    axs[0].set_ylabel("mm")
    fig.suptitle("Optimised four-bar linkage (cf. Vejdani et al. Fig. 1)")
    fig.tight_layout()
    fig.savefig(out / "mechanism.png", dpi=120)
    plt.close(fig)

    # optimisation history
    fig, ax = plt.subplots(figsize=(7, 4))
    for i in range(res.J.shape[0]):
        ax.semilogy(np.asarray(res.history_evals[i]), np.asarray(res.history_J[i]), "-", color="C0", alpha=0.5,
                    label="L-BFGS + aug. Lagrangian (each start)" if i == 0 else None)
    jref = float(L.j_design(lk0, cfg["design"]["quadrature_nodes"]))
    for b, c, name in [(base, "C1", "Nelder-Mead, all constraints penalised"),
                       (base_red, "C2", "Nelder-Mead, stroke eliminated")]:
        if b is not None:
            h = np.minimum.accumulate(b["history_merit"]) * jref
            ax.semilogy(np.arange(1, h.size + 1), h, "-", color=c, label=f"{name} (best start, merit)")
    ax.set_xscale("log")
    ax.set_xlabel("objective evaluations (log scale)")
    ax.set_ylabel("J_design (rad^3)")
    ax.legend(fontsize=8)
    ax.set_title("Design optimisation history")
    fig.tight_layout()
    fig.savefig(out / "optimisation_history.png", dpi=120)
    plt.close(fig)

    # motor profile (inverse kinematics)
    fig, axs = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    tm = 1e3 * np.asarray(t)
    axs[0].plot(tm, np.degrees(np.asarray(pd)))
    axs[0].set_ylabel("phi_dot (deg/s)")
    axs[1].plot(tm, np.asarray(mp.beta_dot) * 60 / (2 * np.pi))
    axs[1].set_ylabel("motor speed (rpm)")
    axs[2].plot(tm, 1e3 * np.asarray(mp.motor_torque))
    axs[2].set_ylabel("motor torque (mN m)")
    axs[2].set_xlabel("t (ms)")
    fig.suptitle("Motor profile for split-cycle wing kinematics (inverse of eq. (2))")
    fig.tight_layout()
    fig.savefig(out / "motor_profile.png", dpi=120)
    plt.close(fig)
