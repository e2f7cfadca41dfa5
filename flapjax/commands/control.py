"""``flapjax control``: per-wingbeat LQR of the 3D hover model (Vejdani et al. 2022, Secs. 5.2, 6)."""

from __future__ import annotations

import time
from pathlib import Path

HELP = "optimise per-wingbeat LQR weights at the hover limit cycle and simulate closed-loop recovery"
EXAMPLE = "flapjax control configs/control.toml --out results/control"

# the tables of configs/control.toml that are not hover-model tables
CONTROL_TABLES = ("control", "optimiser", "recovery", "basin")
# top-level tables that identify a control config (for `flapjax config show`): its own and the hover model's
CONFIG_TABLES = CONTROL_TABLES + ("body", "wing", "aero", "limit_cycle", "output")


def resolve_config(path) -> dict:
    """The fully resolved control config (over configs/control.toml and configs/vejdani2022.toml, SI units)."""
    return load_control_config(path)


def _schema():
    from ..config import Field

    return {
        "control": {
            "state": Field(str, "reduced", choices=("reduced", "full"), doc="LQR state: 8-state quotient or all 12"),
            "limit_cycle_file": Field(str, "", doc="jacobians.json from `flapjax hover` to reuse; '' = solve"),
            "scaled": Field(bool, True, doc="weights on non-dimensional states (/ state_scale) and inputs (/ T_ref)"),
        },
        "optimiser": {
            "starts": Field(int, 8, positive=True, doc="multi-start Adam runs (vmapped)"),
            "steps": Field(int, 200, positive=True, doc="Adam steps per start"),
            "learning_rate": Field(float, 0.1, positive=True, doc="Adam learning rate on log weights"),
            "sharpness_start": Field(float, 20.0, positive=True, doc="initial smooth-max sharpness"),
            "sharpness_end": Field(float, 1e5, positive=True, doc="final smooth-max sharpness"),
            "init_scale": Field(float, 1.0, nonnegative=True, doc="std of random initial log weights"),
            "seed": Field(int, 0, nonnegative=True, doc="random seed of the starts"),
            "baseline_max_evaluations": Field(int, 4000, positive=True, doc="Nelder-Mead evaluation budget"),
            "log_weight_bound": Field(float, 3.0, doc="box |log q_i|, |log r_j| <= this (<= 0: unbounded)"),
        },
        "recovery": {
            "wingbeats": Field(int, 50, positive=True, doc="closed-loop wingbeats per perturbation"),
            "segment_min": Field(float, 0.5, positive=True, max=1.0, doc="segment lower limit / reference"),
            "segment_max": Field(float, 1.5, min=1.0, doc="segment upper limit / reference"),
            "pitch": Field(float, 0.08726646259971647, unit="rad", doc="nose-down pitch perturbation"),
            "roll": Field(float, 0.08726646259971647, unit="rad", doc="roll perturbation"),
            "yaw_rate": Field(float, 0.8726646259971648, unit="rad/s", doc="yaw-rate perturbation"),
            "lateral_velocity": Field(float, 0.05, unit="m/s", doc="lateral velocity perturbation"),
            "vertical_velocity": Field(float, 0.05, unit="m/s", doc="vertical velocity perturbation"),
            "forward_velocity": Field(float, 0.05, unit="m/s", doc="forward velocity perturbation"),
            "linear_check_pitch": Field(float, 0.003490658503988659, unit="rad",
                                        doc="small pitch for the linear-vs-nonlinear check"),
        },
        "basin": {
            "sizes": Field(list, [0.02, 0.05, 0.1, 0.2, 0.4], positive=True, doc="scaled perturbation sizes"),
            "samples": Field(int, 16, nonnegative=True, doc="random perturbations per size (0: skip)"),
            "wingbeats": Field(int, 30, positive=True, doc="closed-loop wingbeats per sample"),
            "tolerance": Field(float, 0.05, positive=True, doc="recovered: final scaled error < this x initial"),
            "seed": Field(int, 1, nonnegative=True, doc="random seed"),
        },
    }


def load_control_config(path=None) -> dict:
    """``configs/control.toml`` (and ``path`` over it) merged over ``configs/vejdani2022.toml``, validated."""
    from ..config import ConfigError, deep_merge, default_config_path, load_toml, validate
    from ..hover import SCHEMA as HOVER_SCHEMA

    raw = load_toml(default_config_path("control"))
    file = default_config_path("control")
    if path is not None:
        raw = deep_merge(raw, load_toml(path))
        file = path
    hover_raw = deep_merge(load_toml(default_config_path("vejdani2022")),
                           {k: v for k, v in raw.items() if k not in CONTROL_TABLES})
    schema = dict(HOVER_SCHEMA)
    schema.update(_schema())
    cfg = validate(deep_merge(hover_raw, {k: v for k, v in raw.items() if k in CONTROL_TABLES}), schema, file=file)
    _check_hover_part(cfg, file)
    lc_file = cfg["control"]["limit_cycle_file"]
    if lc_file and not Path(lc_file).is_file():
        raise ConfigError(file, "control.limit_cycle_file", f"no such file: {lc_file}")
    return cfg


def _check_hover_part(cfg, file):
    """The hover model's combination checks (as in :func:`flapjax.hover.load_hover_config`)."""
    from ..config import ConfigError

    if len(cfg["body"]["inertia"]) != 3:
        raise ConfigError(file, "body.inertia", f"expected 3 values, got {len(cfg['body']['inertia'])}")
    fb = cfg["limit_cycle"]["fraction_bounds"]
    if len(fb) != 2 or not fb[0] < fb[1]:
        raise ConfigError(file, "limit_cycle.fraction_bounds", f"expected [low, high] with low < high, got {fb}")


def add_arguments(parser):
    parser.add_argument("config", nargs="?", default=None, metavar="CONFIG",
                        help="TOML merged over the shipped configs/control.toml (and configs/vejdani2022.toml)")
    parser.add_argument("--out", metavar="DIR", default=None, help="output folder (default: results/control-<time>)")
    parser.add_argument("--allow-failures", action="store_true",
                        help="exit 0 even if the gain design or a recovery has a non-ok status")


README_FILES = {
    "summary.json": "spectral radius before/after, weights q, r and gain K, the Nelder-Mead baseline, recoveries "
                    "(each with a status), basin of attraction, status counts, resolved config and provenance",
    "gain.json": "the gain K, reduction P, limit cycle (x*, u*) and reduced Jacobians A_r, B_r",
    "*.png": "controlled time intervals, loads, closed-loop eigenvalues, recovery errors, basin of attraction",
}


def _limit_cycle(cfg, p):
    """(x*, u*, source) from ``control.limit_cycle_file`` if periodic to 1e-8, else solved."""
    import json

    import jax.numpy as jnp
    import numpy as np

    from ..config import ConfigError
    from ..hover import find_limit_cycle, poincare_map, state_scale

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
    shape0 = np.array([lc_cfg["period_guess"], lc_cfg["downstroke_fraction"], lc_cfg["downstroke_bias_guess"],
                       lc_cfg["upstroke_bias"], 0.0, 0.0])
    fb = tuple(lc_cfg["fraction_bounds"])
    lc = find_limit_cycle(p, shape0, objective=lc_cfg["objective"], k=k, steps=steps, bounds=(fb, fb),
                          max_steps=int(lc_cfg["max_iterations"]), outer_iters=int(lc_cfg["outer_iterations"]))
    return lc.x_star, lc.u_star, f"solved ({lc.objective}, residual {lc.periodicity_residual:.1e})"


def _loads_over_beats(p, sim, steps):
    """Forces / weight and torques / (weight x wing length) along the closed-loop trajectory."""
    import numpy as np

    from ..hover import simulate_cycle

    t0, ts, F, M = 0.0, [], [], []
    for x, u in zip(sim["x"][:-1], sim["u"]):
        d = simulate_cycle(p, x, u, points_per_interval=12, steps=steps)
        ts.append(t0 + np.asarray(d["t"]))
        F.append(np.asarray(d["force"]))
        M.append(np.asarray(d["moment"]))
        t0 += float(np.sum(u[:4]))
    W, S = float(p.weight), float(p.wing_length)
    return np.concatenate(ts), np.concatenate(F) / W, np.concatenate(M) / (W * S)


def _plots(out: Path, sim, u_star, loads, eig0, eig1, basin_rows, errors):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    Tref = float(np.sum(u_star[:4]))
    U = np.asarray(sim["u"]) / Tref
    k = np.arange(1, len(U) + 1)
    names = ["t_R1", "t_R2", "t_R3", "t_R4", "t_L1", "t_L3"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for j in range(6):
        ax.step(k, U[:, j], where="post", label=names[j])
    ax.step(k, U[:, :4].sum(axis=1), "k--", where="post", label="T")
    ax.set_xlabel("wingbeat")
    ax.set_ylabel("time interval / T_ref")
    ax.set_title("controlled time intervals, nose-down pitch (cf. Vejdani Fig. 8)", fontsize=10)
    ax.legend(ncol=4, fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "time_intervals.png", dpi=120)
    plt.close(fig)

    if loads is not None:
        t, F, M = loads
        fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        for j, c in enumerate("xyz"):
            ax[0].plot(t / Tref, F[:, j], lw=0.8, label=f"F_{c}")
            ax[1].plot(t / Tref, M[:, j], lw=0.8, label=f"M_{c}")
        ax[0].set_ylabel("force / BW")
        ax[1].set_ylabel("torque / (BW S)")
        ax[1].set_xlabel("t / T_ref")
        ax[0].legend(ncol=3, fontsize=8)
        ax[1].legend(ncol=3, fontsize=8)
        ax[0].set_title("aero loads during the pitch recovery (cf. Vejdani Fig. 9)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "loads.png", dpi=120)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 5))
    th = np.linspace(0, 2 * np.pi, 300)
    ax.plot(np.cos(th), np.sin(th), "k:", lw=0.8)
    ax.plot(eig0.real, eig0.imag, "o", mfc="none", label=f"identity weights, rho={np.max(np.abs(eig0)):.3f}")
    ax.plot(eig1.real, eig1.imag, "x", label=f"optimised, rho={np.max(np.abs(eig1)):.3f}")
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.legend(fontsize=8)
    ax.set_title("closed-loop eigenvalues of A - B K", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "eigenvalues.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, e in errors.items():
        ax.semilogy(np.arange(len(e)), np.maximum(e, 1e-12), label=name)
    ax.axhline(0.01, color="k", ls="--", lw=0.8)
    ax.set_xlabel("wingbeat")
    ax.set_ylabel("scaled error / initial")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "recovery_errors.png", dpi=120)
    plt.close(fig)

    if basin_rows:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.plot([b["size"] for b in basin_rows], [b["recovered_fraction"] for b in basin_rows], "o-")
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("perturbation size (scaled norm)")
        ax.set_ylabel("fraction recovered")
        ax.set_title("basin of attraction", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "basin.png", dpi=120)
        plt.close(fig)


def run(args) -> int:
    import collections

    import equinox as eqx
    import jax
    import jax.numpy as jnp
    import numpy as np
    import scipy.linalg

    import flapjax  # noqa: F401
    from flapjax.control import _weights as L
    from flapjax.control._lqr import dlqr
    from flapjax.hover import NEUTRAL_STATES, neutral_directions, params_from_config, poincare_jacobians, \
        poincare_map, state_scale, wingbeat
    from flapjax.io import fresh_run_dir, mark_nonfinite, provenance, write_json, write_readme
    from flapjax.progress import progress
    from flapjax.status import Status, count_status

    cfg = load_control_config(args.config)
    p = params_from_config(cfg)
    out = Path(args.out) if args.out else fresh_run_dir("control")
    out.mkdir(parents=True, exist_ok=True)
    k, steps = int(cfg["limit_cycle"]["segments_per_interval"]), int(cfg["limit_cycle"]["steps"])
    oc, rc, bc = cfg["optimiser"], cfg["recovery"], cfg["basin"]
    bar = progress(total=6, desc="control", unit="stage")
    t_start = time.perf_counter()

    x_star, u_star, lc_source = _limit_cycle(cfg, p)
    _, A, B, st = poincare_jacobians(p, x_star, u_star, steps, k)
    A, B = np.asarray(A), np.asarray(B)
    if cfg["control"]["state"] == "reduced":
        P, E, free = L.reduction(neutral_directions(x_star), NEUTRAL_STATES)
    else:
        P, E, free = np.eye(12), np.eye(12), np.arange(12)
    Ar, Br = L.reduce_system(A, B, P, E)
    scale_r = np.asarray(state_scale(p, jnp.asarray(u_star)))[free]
    n, m = Ar.shape[0], Br.shape[1]
    T_ref = float(np.sum(np.asarray(u_star)[:4]))
    if cfg["control"]["scaled"]:
        sx, su = scale_r, np.full(m, T_ref)
    else:
        sx, su = np.ones(n), np.ones(m)
    At, Bt = L.scale_system(Ar, Br, sx, su)  # the weights act on this (non-dimensional) system
    bound = oc["log_weight_bound"] if oc["log_weight_bound"] > 0 else None
    bar.update(1)

    # identity weights, and the DARE vs scipy on the hover system
    def dare_check(q, r):
        d = dlqr(At, Bt, np.diag(q), np.diag(r))
        try:
            S_ref = scipy.linalg.solve_discrete_are(At, Bt, np.diag(q), np.diag(r))
            return float(np.linalg.norm(np.asarray(d.S) - S_ref) / np.linalg.norm(S_ref))
        except (np.linalg.LinAlgError, ValueError):
            return None

    r0 = dlqr(At, Bt, np.eye(n), np.eye(m))
    rho0 = float(r0.spectral_radius)
    eig0 = np.linalg.eigvals(At - Bt @ np.asarray(r0.K))

    wr = L.optimise_weights(At, Bt, starts=oc["starts"], steps=oc["steps"], lr=oc["learning_rate"],
                            sharpness=(oc["sharpness_start"], oc["sharpness_end"]), init_scale=oc["init_scale"],
                            seed=oc["seed"], bound=bound)
    bar.update(1)
    nm = L.nelder_mead_baseline(At, Bt, max_evaluations=oc["baseline_max_evaluations"], bound=bound)
    bar.update(1)
    dare_err = {"identity_weights": dare_check(np.ones(n), np.ones(m)), "optimised_weights": dare_check(wr.q, wr.r)}
    K = L.unscale_gain(wr.K, sx, su)
    Acl = Ar - Br @ K
    eig1 = np.linalg.eigvals(Acl)

    step = lambda x, u: poincare_map(p, x, u, steps, k)  # noqa: E731
    lo, hi = rc["segment_min"], rc["segment_max"]
    recovery, errors, sims = [], {}, {}
    for name, (idx, _) in L.PERTURBATIONS.items():
        x0 = np.array(x_star, dtype=float)
        x0[idx] += rc[name]
        sim = L.closed_loop(step, x_star, u_star, K, P, x0, rc["wingbeats"], lo, hi)
        met = L.recovery_metrics(sim, x_star, u_star, P, scale_r)
        recovery.append(dict(perturbation=name, size=rc[name], state_index=idx,
                             wingbeats_to_1pct=met["wingbeats_to_1pct"],
                             max_period_change=met["max_period_change"], saturated=met["saturated"],
                             saturated_beats=met["saturated_beats"], status=Status(sim["status"]).name.lower()))
        errors[name] = met["errors"]
        sims[name] = sim
    x0 = np.array(x_star, dtype=float)
    x0[4] += rc["linear_check_pitch"]
    sim_s = L.closed_loop(step, x_star, u_star, K, P, x0, 5, lo, hi)
    lin = L.linear_prediction_error(Acl, sim_s, x_star, P, scale_r, beats=5)
    lin["size"] = rc["linear_check_pitch"]
    lin["saturated"] = bool(np.any(sim_s["saturated"]))
    bar.update(1)

    basin_rows = []
    basin_s = None
    if bc["samples"] > 0:
        t0 = time.perf_counter()
        step_b = eqx.filter_jit(jax.vmap(lambda x, u: wingbeat(p, x, u, steps=steps, k=k)[::3]))

        def step_batch(X, U):
            y, s = step_b(X, U)
            return y, s

        D = L.random_directions(bc["samples"], free, scale_r, seed=bc["seed"])
        basin_rows = L.basin(step_batch, x_star, u_star, K, P, scale_r, D, bc["sizes"], bc["wingbeats"], lo, hi,
                             fraction=bc["tolerance"])
        basin_s = time.perf_counter() - t0
    bar.update(1)

    try:
        sp = sims["pitch"]
        loads = _loads_over_beats(p, dict(x=sp["x"][:16], u=sp["u"][:15]), steps * k)  # first 15 beats
    except Exception as e:  # plots must not fail the run
        from flapjax.progress import info

        info(f"control: loads plot skipped ({e})")
        loads = None
    _plots(out, sims["pitch"], np.asarray(u_star), loads, eig0, eig1, basin_rows, errors)
    bar.update(1)
    bar.close()

    x_names = ["x", "y", "z", "roll", "pitch", "yaw", "x_dot", "y_dot", "z_dot", "roll_dot", "pitch_dot", "yaw_dot"]
    summary = {
        "spectral_radius_initial": rho0,
        "spectral_radius": wr.spectral_radius,
        "q": wr.q,
        "r": wr.r,
        "K": K,
        "baseline": {"method": "scipy Nelder-Mead (adaptive), exact spectral radius, from identity weights",
                     "spectral_radius": nm["spectral_radius"], "evaluations": nm["evaluations"],
                     "wall_s": nm["wall_s"], "message": nm["message"]},
        "evaluations": wr.evaluations,
        "evaluations_to_baseline_value": wr.evaluations_to(nm["spectral_radius"]),
        "wall_s": wr.wall_s,
        "optimiser": {"method": "optax Adam, vmapped multi-start, annealed log-sum-exp smooth max",
                      "starts": wr.starts, "steps": oc["steps"], "per_start_spectral_radius": wr.per_start,
                      "sharpness": [float(wr.sharpness[0]), float(wr.sharpness[-1])]},
        "recovery": recovery,
        "linear_prediction": lin,
        "basin": basin_rows,
        "basin_wall_s": basin_s,
        "status": Status(max(int(wr.status), int(st), 0 if wr.spectral_radius < 1.0 else int(Status.UNSTABLE))).name.lower(),
        "state": cfg["control"]["state"],
        "state_names": [x_names[i] for i in free],
        "u_names": ["t_R1", "t_R2", "t_R3", "t_R4", "t_L1", "t_L3"],
        "reduction_P": P,
        "open_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(Ar)],
        "closed_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in eig1],
        "dare_vs_scipy_rel_error": dare_err,
        "weights_on": ("non-dimensional: reduced states / state_scale, inputs (u - u*) / T_ref"
                       if cfg["control"]["scaled"] else "SI: reduced states, inputs in s"),
        "log_weight_bound": bound,
        "basin_criterion": f"status ok and scaled error after {bc['wingbeats']} beats < {bc['tolerance']} x initial",
        "limit_cycle": {"source": lc_source, "x_star": x_star, "u_star": u_star, "T_ref": float(np.sum(u_star[:4]))},
        "total_wall_s": time.perf_counter() - t_start,
        "status_counts": {
            "recovery": dict(collections.Counter(r["status"] for r in recovery)),
            "optimiser": count_status([wr.status]),
            "jacobians": count_status([int(st)]),
        },
        "provenance": provenance(cfg, config_file=args.config or "configs/control.toml", include_config=True),
    }
    mark_nonfinite(summary, exempt=("baseline", "optimiser", "dare_vs_scipy_rel_error", "basin", "recovery",
                                    "open_loop_eigenvalues", "linear_prediction"))
    write_json(out / "gain.json", {"K": K, "P": P, "x_star": x_star, "u_star": u_star, "A_r": Ar, "B_r": Br})
    write_readme(out, README_FILES, title="flapjax control: per-wingbeat LQR of the hover model (Vejdani et al. 2022)")
    write_json(out / "summary.json", summary)
    pr = next(r for r in recovery if r["perturbation"] == "pitch")
    print(f"control: {summary['status']}  rho {rho0:.4f} -> {wr.spectral_radius:.4f} ({wr.evaluations} evals, "
          f"{wr.wall_s:.1f} s); Nelder-Mead {nm['spectral_radius']:.4f} ({nm['evaluations']} evals, "
          f"{nm['wall_s']:.1f} s); pitch: {pr['wingbeats_to_1pct']} beats to 1 %, "
          f"max |dT|/T {100 * pr['max_period_change']:.2f} %  -> {out}")
    if summary["status"] != "ok" and not args.allow_failures:
        import sys

        print(f"error: control status {summary['status']}; use --allow-failures to exit 0", file=sys.stderr)
        return 1
    return 0
