"""``flapjax bench``: the compile / run split of every subsystem's main computation.

Each case runs one public computation twice in this process: *cold* (its programs are
traced and compiled; the persistent cache is switched off for the whole benchmark, so
cold means cold) and *warm* (the median of ``repeat`` more calls: programs already
compiled). The compile and run times of the cold call come from
:func:`flapjax.compilation.timings` (tracing and compilation apart from execution).

Cases (in this order; later ones reuse the hover limit cycle of the first):

- ``sweep``: the Table I sweep (``flapjax.actuator.run_benchmark``: 10 wings x 251
  frequencies, against a scipy ``solve_ivp`` loop, gradient, scaling, memory);
- ``hover_limit_cycle``: :func:`flapjax.hover.find_limit_cycle` on the shipped config;
- ``hover_poincare``: the Poincare map with its Jacobians (:func:`flapjax.hover.poincare_jacobians`);
- ``linkage_design``: the four-bar link-length design on ``configs/linkage.toml``;
- ``codesign``: the wing-6 co-design of ``configs/design.toml`` (:func:`flapjax.optimize.solve`);
- ``lqr_weights``: the LQR weight optimisation at the hover limit cycle (Vejdani Sec. 5.2);
- ``vehicle``: the motor-driven vehicle's Poincare map with its Jacobians
  (:func:`flapjax.vehicle.vehicle_jacobians`, ``configs/vehicle_direct.toml``).
"""

from __future__ import annotations

import resource
import time

import numpy as np

__all__ = ["CASES", "run_benchmarks"]

CASES = ("sweep", "hover_limit_cycle", "hover_poincare", "linkage_design", "codesign", "lqr_weights", "vehicle")
"""The benchmark cases of ``flapjax bench``, in the order they run (module docstring)."""


def _measure(fn, repeat: int) -> dict:
    """Cold call (with its compile / run split), then the median warm call."""
    import jax

    from .compilation import summarize, timings

    with timings() as log:
        t = time.perf_counter()
        jax.block_until_ready(fn())
        cold = time.perf_counter() - t
    s = summarize(log)
    warm = []
    for _ in range(max(int(repeat), 1)):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        warm.append(time.perf_counter() - t)
    return {"cold_s": cold, "trace_s": s["trace_s"], "compile_s": round(s["trace_s"] + s["compile_s"], 3),
            "run_s": s["run_s"], "warm_s": float(np.median(warm)), "programs": s["programs"]}


def _hover():
    import jax.numpy as jnp

    from .config import resolve
    from .hover import params_from_config, shape_guess

    cfg = resolve("hover", None)
    lc = cfg["limit_cycle"]
    shape0 = shape_guess(lc)
    return params_from_config(cfg), jnp.asarray(shape0), int(lc["segments_per_interval"]), int(lc["steps"]), \
        int(lc["max_iterations"])


def run_benchmarks(cases=CASES, *, quick: bool = False, repeat: int = 3, scipy_points: int = 6,
                   scaling=(10, 100, 1000, 10000), log=print) -> dict:
    """Run the benchmark cases and return the ``--json`` document.

    Arguments:
        cases: names from :data:`CASES`.
        quick: small settings (a 2-start linkage design, a 1-start co-design, a 2-start LQR
            weight design, no scipy baseline or scaling in the sweep) for a fast check.
        repeat: warm calls per case (the median is reported).
        scipy_points, scaling: the sweep case's scipy baseline points and wing batches.
        log: where one line per case goes.

    Returns:
        ``{"cases": {name: {cold_s, trace_s, compile_s, run_s, warm_s, programs, ...}},
        "devices", "peak_rss_mb", "quick"}``.
    """
    import jax
    import jax.numpy as jnp

    from . import compilation
    from .progress import progress

    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise ValueError(f"unknown benchmark case(s) {unknown}; choose from {list(CASES)}")
    previous = compilation.cache_dir()
    compilation.disable()  # cold must mean cold
    out: dict = {}
    state: dict = {}
    try:
        for name in progress(list(cases), desc="bench", unit="case"):
            if name == "sweep":
                from .actuator import run_benchmark

                r = run_benchmark(scipy_points=0 if quick else scipy_points, scaling=() if quick else tuple(scaling),
                                  log=lambda *a: None)
                r.update(compile_s=max(r["cold_s"] - r["warm_s"], 0.0), run_s=r["warm_s"])
                out[name] = r
            elif name in ("hover_limit_cycle", "hover_poincare", "lqr_weights"):
                from .hover import find_limit_cycle, poincare_jacobians

                if "hover" not in state:
                    p, shape0, k, steps, iters = _hover()
                    state["hover"] = (p, shape0, k, steps, iters)
                p, shape0, k, steps, iters = state["hover"]
                if name == "hover_limit_cycle":
                    holder = {}

                    def lc():
                        holder["lc"] = find_limit_cycle(p, shape0, k=k, steps=steps, max_steps=iters)
                        return holder["lc"].x_star

                    out[name] = _measure(lc, repeat)
                    out[name]["residual"] = float(holder["lc"].periodicity_residual)
                    state["lc"] = holder["lc"]
                else:
                    if "lc" not in state:
                        state["lc"] = find_limit_cycle(p, shape0, k=k, steps=steps, max_steps=iters)
                    x, u = jnp.asarray(state["lc"].x_star), jnp.asarray(state["lc"].u_star)
                    if name == "hover_poincare":
                        out[name] = _measure(lambda: poincare_jacobians(p, x, u, steps, k), max(repeat, 5))
                    else:
                        out[name] = _lqr(p, x, u, steps, k, quick, repeat)
            elif name == "vehicle":
                out[name] = _vehicle(repeat)
            elif name == "linkage_design":
                out[name] = _linkage(quick, repeat)
            elif name == "codesign":
                out[name] = _codesign(quick, repeat)
            c = out[name]
            log(f"{name}: cold {c['cold_s']:.2f} s (compile {c['compile_s']:.2f} s, run {c['run_s']:.3f} s), "
                f"warm {c['warm_s'] * 1e3:.1f} ms")
    finally:
        if previous is not None:
            compilation.enable(previous, quiet=True)
    return {"cases": out, "devices": [str(d) for d in jax.devices()], "quick": bool(quick),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def _vehicle(repeat):
    """The vehicle's Poincare map with its Jacobians dP/d(y, u, T) (23 forward tangents), on the shipped
    direct-drive config at its hover waveform (cold: compile + first call; warm: the median)."""
    import jax.numpy as jnp

    from .config import resolve
    from .vehicle import vehicle_jacobians, vehicle_params_from_config

    cfg = resolve("vehicle", None)
    p = vehicle_params_from_config(cfg)
    steps, T = int(cfg["waveform"]["steps"]), 1.0 / cfg["drive"]["frequency"]
    y = jnp.zeros(16).at[14:16].set(-144.0)  # near the limit cycle's start (the drive at its reversal speed)
    u = jnp.asarray([5.913, 0.0, 0.5] * 2)
    r = _measure(lambda: vehicle_jacobians(p, y, u, T, steps), max(repeat, 3))
    r["steps"] = steps
    return r


def _linkage(quick, repeat):
    from .config import resolve
    from .linkage import design_problem
    from .linkage._design import solver_options
    from .optimize import solve, start_points

    v = resolve("linkage", None).values
    d = v["design"]
    prob = design_problem(v)
    opts = solver_options(2 if quick else d["starts"], d["seed"], d["outer_iterations"], d["inner_iterations"])
    u0 = start_points(prob, opts)
    holder = {}

    def go():
        holder["res"] = solve(prob, opts, u_starts=u0, sensitivities=False)
        return holder["res"].x

    r = _measure(go, repeat)
    r.update(objective=holder["res"].objective, status=holder["res"].status, starts=int(opts.starts))
    return r


def _codesign(quick, repeat):
    from .design._config import build_problem, design_config
    from .optimize import SolverOptions, solve

    cfg = design_config(None)
    d = cfg.design
    problem = build_problem(cfg)
    opts = SolverOptions(starts=1 if quick else d["starts"], seed=d["seed"])
    holder = {}

    def go():
        holder["res"] = solve(problem, opts, sensitivities=False)
        return holder["res"].x

    r = _measure(go, repeat)
    r.update(objective=holder["res"].objective, status=holder["res"].status, starts=int(opts.starts),
             wing=cfg.problem.names[cfg.wing_index()])
    return r


def _lqr(p, x, u, steps, k, quick, repeat):
    import jax.numpy as jnp

    from .config import resolve
    from .control import design_weights, reduce_system, reduction, scale_system, weight_options, weight_problem
    from .hover import NEUTRAL_STATES, neutral_directions, poincare_jacobians, state_scale

    oc = resolve("control", None)["optimiser"]
    _, A, B, _ = poincare_jacobians(p, x, u, steps, k)
    P, E, free = reduction(neutral_directions(np.asarray(x)), NEUTRAL_STATES)
    Ar, Br = reduce_system(np.asarray(A), np.asarray(B), P, E)
    sx = np.asarray(state_scale(p, jnp.asarray(u)))[free]
    At, Bt = scale_system(Ar, Br, sx, np.full(Br.shape[1], float(np.sum(np.asarray(u)[:4]))))
    bound = oc["log_weight_bound"] if oc["log_weight_bound"] > 0 else None
    problem = weight_problem(At, Bt, bound=bound, sharpness=(oc["sharpness_start"], oc["sharpness_end"]))
    opts = weight_options(problem, starts=2 if quick else oc["starts"], steps=oc["steps"], rounds=oc["rounds"],
                          lr=oc["learning_rate"], init_scale=oc["init_scale"], seed=oc["seed"])
    holder = {}

    def go():
        holder["wd"] = design_weights(problem, opts)
        return holder["wd"].K

    r = _measure(go, repeat)
    r.update(spectral_radius=float(holder["wd"].spectral_radius), starts=int(opts.starts))
    return r
