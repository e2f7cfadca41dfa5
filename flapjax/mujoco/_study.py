"""``flapjax mujoco``: fly the vehicle's hovering limit cycle in MuJoCo and compare it with flapjax's.

The hover comes from flapjax's limit cycle (:func:`flapjax.vehicle.find_vehicle_limit_cycle` on the config,
or a finished ``flapjax vehicle`` run's ``summary.json``: ``hover=DIR``). :func:`flapjax.mujoco.simulate`
plays its voltage waveform for ``wingbeats`` wingbeats from its state; flapjax's trajectory of the same
wingbeat (:func:`flapjax.vehicle.trajectory`) is the reference. The figures of agreement: the largest scaled
state difference along the first wingbeat, the end-of-wingbeat return |y(T) - y*| / scale, and the mean
aerodynamic force against the weight.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

__all__ = ["run", "hover_from_summary", "plot_comparison", "render_strip"]


def hover_from_summary(path):
    """(y*, u*, T, the whole summary dict) of a ``flapjax vehicle`` run's folder (its summary.json) or of the file."""
    from ..config import ConfigError

    p = Path(path)
    p = p / "summary.json" if p.is_dir() else p
    try:
        s = json.loads(p.read_text())
        y, u, T = np.asarray(s["x_star"], float), np.asarray(s["u_star"], float), float(s["period_s"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(p, "--hover", f"not a finished `flapjax vehicle` run's summary ({type(e).__name__}: {e})")
    if y.shape != (16,) or u.shape != (6,) or s.get("drive", "direct") != "direct":
        raise ConfigError(p, "--hover", "needs a direct-drive vehicle's hover (16 states, 6 waveform inputs)")
    return y, u, T, s


def _recovery(p, c, s, y_star, u_star, T, steps, file):
    """The summary's LQR flown in MuJoCo from its 5 deg pitch perturbation: the beats to 1 % against flapjax's."""
    from ..config import ConfigError
    from ..vehicle import input_scale, state_scale, vehicle_recovery_metrics
    from ._runtime import lqr_controller, simulate

    lqr = s.get("lqr") or {}
    rec = {r.get("perturbation"): r for r in lqr.get("recovery") or []}
    if lqr.get("K") is None or "pitch" not in rec:
        raise ConfigError(file, "--recovery", "the --hover run has no LQR gain and pitch recovery "
                                              "(lqr.K, lqr.recovery)")
    K, r = np.asarray(lqr["K"], float), rec["pitch"]
    y0 = np.array(y_star)
    y0[int(r["state_index"])] += float(r["size"])
    vmax, pcm = float(c["motor"]["voltage_max"]), float(c["lqr"]["period_change_max"])
    ctrl = lqr_controller(p, y_star, u_star, T, K, vmax, pcm)
    n = int(c["recovery"]["wingbeats"])
    sim = simulate(p, y0, u_star, T, wingbeats=n, steps=steps, controller=ctrl)
    run = dict(y=sim["y"], u=sim["u"], saturated=np.array(ctrl.saturated), period_change=sim["T"] / T - 1,
               status=sim["status"])
    sx, su = np.asarray(state_scale(p, T)), input_scale(p, T if K.shape[0] == len(u_star) + 1 else None)
    met = vehicle_recovery_metrics(run, y_star, u_star, sx, su[:len(u_star)])
    return dict(perturbation="pitch", size=float(r["size"]), wingbeats=n, status=met["status"],
                wingbeats_to_1pct=met["wingbeats_to_1pct"], flapjax_wingbeats_to_1pct=r.get("wingbeats_to_1pct"),
                saturated_beats=met["saturated_beats"], final_error=met["final_error"], errors=met["errors"])


def _solve_hover(p, c):
    from ..vehicle import find_vehicle_limit_cycle, initial_waveform

    wf = c["waveform"]
    u0, T0, free = initial_waveform(p, c)
    lc = find_vehicle_limit_cycle(p, u0, T0, free=free, steps=int(wf["steps"]), settle=int(wf["settle"]),
                                  rtol=c["limit_cycle"]["tolerance"], atol=c["limit_cycle"]["tolerance"],
                                  max_steps=int(c["limit_cycle"]["max_iterations"]),
                                  voltage_max=float(c["motor"]["voltage_max"]), samples=int(c["output"]["samples"]))
    return lc.y_star, lc.u_star, lc.period_s, lc.status


def run(config=None, *, hover=None, wingbeats: int = 1, steps: int = 2000, samples: int = 100, recovery: bool = False,
        out=None):
    """The study (module docstring): a :class:`flapjax.study.Study` with summary keys ``wingbeats``, ``steps``,
    ``period_s``, ``max_scaled_difference`` (first wingbeat, MuJoCo against flapjax), ``return_residual``
    (per wingbeat, |y(kT) - y*| / scale), ``mean_force_N`` (per wingbeat), ``weight_N``,
    ``force_error_rel`` (max |mean F - (0, 0, W)| / W) and ``status``. With ``recovery`` (and a ``hover`` run
    holding its LQR), ``recovery``: the run's gain flown in MuJoCo from its 5 deg pitch perturbation for
    ``recovery.wingbeats`` wingbeats, ``wingbeats_to_1pct`` against the run's ``flapjax_wingbeats_to_1pct``.
    With ``out`` (a folder), the exported model is written there as ``vehicle.xml``."""
    import jax.numpy as jnp

    from ..config import ConfigError, resolve
    from ..status import Status
    from ..study import Study
    from ..vehicle import Direct, state_scale, to_mjcf, trajectory, vehicle_params_from_config
    from ._runtime import _require_mujoco, simulate

    cfg = resolve("vehicle", config)
    c = cfg.values
    p = vehicle_params_from_config(cfg)
    if not isinstance(p.drive.transmission, Direct):
        raise ConfigError(cfg.file, "drive.kind", "flapjax mujoco flies direct drives only (the four-bar's "
                                                  "crank-to-stroke map is not a MuJoCo joint)")
    if steps % samples:
        raise ConfigError("<command line>", "--steps", f"must be a multiple of the {samples} samples per wingbeat")
    _require_mujoco()
    if recovery and hover is None:
        raise ConfigError("<command line>", "--recovery", "needs --hover (a `flapjax vehicle` run with its LQR)")
    if hover is not None:
        y_star, u_star, T, hover_summary = hover_from_summary(hover)
        hover_status = Status.OK
    else:
        y_star, u_star, T, hover_status = _solve_hover(p, c)
    sim = simulate(p, y_star, u_star, T, wingbeats=wingbeats, steps=steps, save_every=steps // samples)
    ts = np.clip(sim["t"][:samples + 1], 0.0, T)  # MuJoCo's summed steps end a rounding past T
    tr, _ = trajectory(p, jnp.asarray(y_star), jnp.asarray(u_star), T, jnp.asarray(ts), int(c["waveform"]["steps"]))
    y_fj = np.asarray(tr["state"])
    sc = np.asarray(state_scale(p, T))
    diff = float(np.max(np.abs(sim["y_saved"][:samples + 1] - y_fj) / sc))
    ret = np.max(np.abs(sim["y"][1:] - y_star[None]) / sc, axis=1)
    W = float(p.body.weight)
    ferr = float(np.max(np.abs(sim["mean_force_N"] - np.array([0.0, 0.0, W])) / W))
    rec = _recovery(p, c, hover_summary, y_star, u_star, T, steps, hover) if recovery else None
    ok = sim["status"] == Status.OK and hover_status == Status.OK
    status = "ok" if ok else ("hover_" + Status(hover_status).name.lower() if hover_status != Status.OK
                              else Status(sim["status"]).name.lower())
    mjcf = to_mjcf(p, stops="force", timestep=T / steps, voltage_max=float(c["motor"]["voltage_max"]))
    render = "not asked (no --out)"
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "vehicle.xml").write_text(mjcf)
        picks = np.linspace(0, samples, 7).round().astype(int)[:-1]
        render = render_strip(Path(out) / "frames.png", params=p, model=sim["model"],
                              states=sim["y_saved"][picks]) or "frames.png"
    summary = dict(wingbeats=int(wingbeats), steps=int(steps), timestep_s=T / steps, period_s=T,
                   hover_from=str(hover) if hover is not None else "limit cycle solved on this config",
                   y_star=y_star, u_star=u_star, max_scaled_difference=diff, return_residual=ret,
                   mean_force_N=sim["mean_force_N"], weight_N=W, force_error_rel=ferr, render=render, status=status)
    if rec is not None:
        summary["recovery"] = rec
    t = sim["t"]
    names = ["x", "y", "z", "roll", "pitch", "yaw", "phi_L", "phi_R"]
    names += [n + "_dot" for n in names]
    table = {"t_s": t, **{n: sim["y_saved"][:, i] for i, n in enumerate(names)}}
    headline = (f"mujoco: {wingbeats} wingbeat(s) at {1 / T:.3f} Hz; MuJoCo vs flapjax {diff:.1e} (scaled), "
                f"return {ret[0]:.1e}, mean force vs weight {ferr:.1e}")
    if rec is not None:
        headline += (f"; 5 deg pitch recovered to 1 % in {rec['wingbeats_to_1pct']} wingbeats "
                     f"(flapjax {rec['flapjax_wingbeats_to_1pct']})")
    return Study(kind="mujoco", title="the vehicle's hover flown in MuJoCo (flapjax.mujoco)", summary=summary,
                 config=cfg, status=status, headline=headline, tables={"trajectory.csv": table},
                 figures={"comparison.png": lambda path: plot_comparison(path, t=ts, y_mj=sim["y_saved"][:samples + 1],
                                                                         y_fj=y_fj)},
                 readme={"trajectory.csv": "MuJoCo's state (flapjax's coordinates, SI) at every sample",
                         "comparison.png": "the first wingbeat, MuJoCo (lines) against flapjax (markers)",
                         "vehicle.xml": "the exported MJCF model (flapjax.vehicle.to_mjcf, stops='force')",
                         "frames.png": "MuJoCo's rendering at six instants of the first wingbeat (with a renderer)"},
                 data=dict(sim=sim, y_flapjax=y_fj, mjcf=mjcf))


run.takes_out = True


def render_strip(path, *, params, model, states, size=(240, 240)):
    """Render the vehicle at each flapjax state with MuJoCo's offscreen renderer and write the frames side by
    side as one PNG (headless machines need ``MUJOCO_GL=egl`` or ``osmesa`` in the environment).

    Returns:
        ``None`` when written, else why not (no OpenGL context, ...).
    """
    import mujoco
    from matplotlib.image import imsave

    from ._runtime import to_mujoco_state

    try:
        with warnings.catch_warnings():  # a missing display is a reason returned, not a warning
            warnings.simplefilter("ignore")
            r = mujoco.Renderer(model, size[0], size[1])
    except Exception as e:  # noqa: BLE001 - any renderer failure means "no renderer here"
        why = str(e).splitlines()[0] if str(e) else ""
        return f"no renderer ({type(e).__name__}: {why}); set MUJOCO_GL=egl or osmesa"
    d = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.distance, cam.elevation, cam.azimuth = 3.5 * float(params.body.wing_length), -30.0, 150.0
    frames = []
    try:
        for y in states:
            qpos, qvel = to_mujoco_state(params, y)
            d.qpos[:], d.qvel[:] = np.asarray(qpos), np.asarray(qvel)
            mujoco.mj_forward(model, d)
            cam.lookat[:] = d.xpos[model.body("body").id]
            r.update_scene(d, camera=cam)
            frames.append(r.render().copy())
    finally:
        r.close()
    imsave(path, np.concatenate(frames, axis=1))
    return None


def plot_comparison(path, *, t, y_mj, y_fj):
    """Six states over the first wingbeat, one per panel (left stroke angle and rate, body pitch and its
    rate, CoM x and z): MuJoCo as a line, flapjax as markers."""
    from .. import plotting as P

    ms = 1e3 * np.asarray(t)
    rows = [(6, np.degrees, P.label("left stroke angle φ_L", "deg")),
            (14, np.degrees, P.label("left stroke rate", "deg/s")),
            (4, np.degrees, P.label("body pitch", "deg")), (12, np.degrees, P.label("pitch rate", "deg/s")),
            (0, lambda v: 1e3 * v, P.label("CoM x (forward)", "mm")),
            (2, lambda v: 1e3 * v, P.label("CoM z (up)", "mm"))]
    fig, ax = P.figure(3, 2, sharex=True, size=(7.6, 7.0), title="one hover wingbeat: MuJoCo against flapjax")
    for a, (i, conv, lab) in zip(ax.ravel(), rows):
        P.line(a, ms, conv(y_mj[:, i]), 0, "MuJoCo (exported model, flapjax forces)", markers=None)
        P.line(a, ms, conv(y_fj[:, i]), 1, "flapjax (its own equations)", markers=14, linestyle="none")
        a.set_ylabel(lab)
    for a in ax[-1]:
        a.set_xlabel(P.label("time", "ms"))
    P.legend(fig)
    P.save(fig, path)
