"""The vehicle co-design study (``flapjax design configs/vehicle_design.toml``): base limit cycle ->
:class:`~flapjax.design.VehicleDesignProblem` -> the optimisation core -> baselines and checks -> summary.json.

* **co-design**: :func:`flapjax.optimize.solve` (multi-start augmented Lagrangian with L-BFGS inner
  steps, no KKT polish: the problem gives no curvature, see :mod:`._problem`), envelope
  sensitivities for every array field (body mass, air density, R_a, K_a, limits, bounds).
* **baseline_sequential**: what a practitioner does today: Zhang & Deng's gear (N_g = 10) and the Table 1
  wing as given in the vehicle config, the spring by Zhang & Deng's rule (omega_n at the wingbeat
  frequency: K_s = (m_w S^2 / 3 + eta_g N_g^2 J_m + J_g) (2 pi f)^2), then the LQR weights optimised on that
  vehicle alone (:func:`flapjax.vehicle.vehicle_lqr`, full diagonal weights). Their group means (log) make
  start 0 of the co-design, so that the co-design starts from the sequential design.
* **baseline_derivative_free**: the core's Nelder-Mead on the same joint problem from the same base
  design, with the co-design's wall time as its budget (evaluations = wall time / time per evaluation).
* checks: the optimum's exact constraints and hover residual; ``random_starts`` solves from random
  starts ("no better start"); dP*/d(body mass) against central differences of the re-solved optimum
  (warm re-solves of the perturbed problem from the optimum).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ... import optimize as opt
from ...progress import info, progress, stages
from ...study import Study
from .._config import sweep_is_active
from .._results import starts_table

__all__ = ["run_vehicle_design", "build_vehicle_design", "QUICK", "QUICK_LQR"]

QUICK = dict(blade_elements=4, steps=40, samples=24, starts=1, outer=2, inner=4, random_starts=0,
             derivative_free_evaluations=3, polish=False, check_sensitivities=False)
"""The ``quick = true`` settings of ``[design]`` (tests): coarse model, one start, few iterations, no KKT polish
and no sensitivity check."""
QUICK_LQR = dict(starts=1, steps=20, rounds=2)
"""The ``quick = true`` settings of ``[lqr]``: the sequential design's weights from one start, 20 Adam steps."""


def _settings(d: dict, hinged: bool = False) -> dict:
    """The ``[design]`` settings, with :data:`QUICK`'s where ``quick = true``; wings on pitch hinges keep the
    config's steps (the plates flip at each stroke reversal: 40 steps per period do not resolve it)."""
    s = dict(d)
    if d["quick"]:
        s.update(QUICK)
        if hinged:
            s["steps"] = d["steps"]
    return s


def _options(s, *, starts=None, seed=None, spread="base"):
    from ...linalg import batched_lapack

    # the starts run without the polish; the picked optimum is polished once (_polish_options)
    return opt.SolverOptions(starts=int(starts or s["starts"]), seed=int(s["seed"] if seed is None else seed),
                             start_spread=s["start_spread"] if spread == "base" else spread, inner_solver="lbfgs",
                             outer=int(s["outer"]), inner=int(s["inner"]), polish=False, track_best=True,
                             inner_max_step=None if s["max_step"] is None else float(s["max_step"]),
                             map_starts=not batched_lapack(),  # flapjax.linalg: the XLA:CPU switch
                             progress=True)  # seconds per evaluation: a line per L-BFGS step


def _polish_options(s):
    # Newton on central differences of the exact gradients (the hover chain gives first derivatives only): 2n
    # gradient evaluations for the blocks, then polish_steps + 5 per active-set round (central), or one per step
    # and backtrack and 4 per round (central_damped)
    return opt.SolverOptions(polish=True, polish_hessian=str(s["polish_hessian"]), polish_steps=int(s["polish_steps"]),
                             polish_rounds=3, kkt_tol=float(s["kkt_tol"]), polish_active=float(s["polish_active"]),
                             polish_bound_active=float(s["polish_bound_active"]),
                             polish_multipliers=str(s["polish_multipliers"]), progress=True)


def _redesign_and_solve(problem, res, s):
    """``[design] weight_redesigns = N``: N times, the LQR weight groups re-designed at the AL optimum's physical
    design (:func:`~flapjax.design.vehicle._redesign.redesign_weights`) and the AL solved again from there; then
    (with the polish) once more at the last AL's optimum, the polish's start (:func:`_polish_start`). A re-design
    that lowers the smooth radius by less than 1e-6 ends them. Returns ``(result, x_polish, reports)``: the last
    AL's result (the evaluations, wall and compile times of all of them and the first one's initial objective),
    the polish's start (``None``: the result's own) and one report per re-design (the radius before and after, and
    the AL that followed it)."""
    from ._redesign import redesign_weights

    reports, x_polish = [], None
    n = int(s["weight_redesigns"])
    for j in range(n + 1 if (n and s["polish"]) else n):
        x_w, rd = redesign_weights(problem, res.x, seed=int(s["seed"]) + j)
        reports.append(rd)
        if not rd["spectral_radius_smooth_after"] < rd["spectral_radius_smooth_before"] * (1.0 - 1e-6):
            res = dataclasses.replace(res, evaluations=res.evaluations + rd["model_evaluations"])
            break
        last = j == n
        info(f"vehicle co-design: LQR weights re-designed at the optimum's physical design ({rd['starts']} starts, "
             f"{rd['lqr_evaluations']} LQR evaluations, {rd['wall_s']:.1f} s): smooth spectral radius "
             f"{rd['spectral_radius_smooth_before']:.4f} -> {rd['spectral_radius_smooth_after']:.4f}; "
             + ("the polish starts there" if last else "solving again"))
        res = dataclasses.replace(res, wall_s=res.wall_s + rd["wall_s"], evaluations=res.evaluations + rd["model_evaluations"])
        if last:
            x_polish = x_w
            break
        nxt = opt.solve(problem, _options(s), x0=jnp.asarray(x_w), sensitivities=True)
        rd["augmented_lagrangian"] = {"objective": nxt.objective, "evaluations": nxt.evaluations, "wall_s": nxt.wall_s}
        res = dataclasses.replace(nxt, objective_initial=res.objective_initial,
                                  evaluations=res.evaluations + nxt.evaluations, wall_s=res.wall_s + nxt.wall_s,
                                  compile_s=res.compile_s + nxt.compile_s)
    return res, x_polish, reports


def _polish_start(problem, res, x_w, s):
    """The AL result ``res`` moved to ``x_w`` (its physical design with re-designed LQR weights) for the polish: the
    spectral radius's AL multiplier, which belonged to the AL's weights, is reset where the re-design took the radius
    out of the polish's active margin (``polish_active``). Its one evaluation at ``x_w`` is counted."""
    x_w = np.asarray(x_w, np.float64)
    u_w = np.asarray(problem.to_u(jnp.asarray(x_w)))
    mult = np.asarray(res.multipliers, np.float64).copy()
    c = float(np.asarray(problem.evaluate(jnp.asarray(x_w)).inequality)[0])
    if c < -float(s["polish_active"]):
        mult[list(problem.inequality_names).index("spectral_radius")] = 0.0
    return dataclasses.replace(res, u=u_w, x=x_w, design={v: float(x_w[j]) for j, v in enumerate(problem.variables)},
                               multipliers=mult, evaluations=res.evaluations + 1)  # the evaluation above


def _resonant_spring(p, f_hz):
    """Zhang & Deng's rule: K_s with omega_n = 2 pi f for the rod wing plus the reflected drive inertia."""
    from ...vehicle import reflected_inertia

    J = float(p.body.wing_mass) * float(p.body.wing_length) ** 2 / 3.0 + float(np.asarray(reflected_inertia(p.drive))[0])
    return J * (2 * np.pi * f_hz) ** 2


def _sweep_only(values: dict) -> bool:
    """Whether a ``vehicle_design`` config runs its ``[sweep]`` alone (``co_design = false``: no co-design)."""
    return sweep_is_active(values["sweep"]) and not values["sweep"]["co_design"]


def build_vehicle_design(config=None, *, ahead: bool = False) -> dict:
    """The base limit cycle and the :class:`~flapjax.design.VehicleDesignProblem` of a ``vehicle_design`` config.

    Arguments:
        config: a Config, a TOML path or ``None`` (the shipped ``configs/vehicle_design.toml``).
        ahead: prepare the chain's gradient program in the background first (a co-design's; not for a
            sweep-only config).

    Returns:
        dict ``config``, ``settings`` (the [design] table with the quick settings applied), ``params`` (the
        design model's VehicleParams), ``cycle`` (its base cycle: :func:`~flapjax.design.solve_base_cycle`'s
        dict, from the guess of :func:`flapjax.vehicle.limit_cycle_guess`), ``limits``, ``frequency_hz`` and
        ``problem`` (None when the base cycle did not converge).
    """
    from ...config import default_config_path, resolve
    from ...vehicle import initial_waveform, limit_cycle_guess, vehicle_params_from_config
    from ._config import VARIABLE_NAMES
    from ._chain import compile_chain_ahead, solve_base_cycle
    from ._problem import vehicle_design_problem, weight_groups

    cfg = resolve("vehicle_design", default_config_path("vehicle_design") if config is None else config)
    c = cfg.values
    s = _settings(c["design"], c["hinge"]["enabled"])
    p = vehicle_params_from_config(cfg)
    p = dataclasses.replace(p, body=dataclasses.replace(p.body, n_segments=int(s["blade_elements"])))
    steps = int(s["steps"])
    wf, mo, cons = c["waveform"], c["motor"], c["design"]["constraints"]
    fourbar = c["drive"]["kind"] == "fourbar"
    limits = dict(spectral_radius=cons["spectral_radius_max"],
                  stroke=cons["stroke_max"] if cons["stroke_max"] is not None else c["stops"]["angle"],
                  voltage=cons["voltage_max"] if cons["voltage_max"] is not None else mo["voltage_max"],
                  current=cons["current_max"] if cons["current_max"] is not None else mo["current_max"])
    if fourbar:
        limits["transmission_min"] = cons["transmission_angle_min"]
    if cons["pitch_margin_min"] is not None:
        limits["pitch_margin"] = cons["pitch_margin_min"]
    u0, T0, free = initial_waveform(p, c)
    variables = {VARIABLE_NAMES[k]: tuple(v) for k, v in c["design"]["variables"].items() if v}
    weights = tuple(weight_groups(p.n_inputs, p.n_states)) if s["weights"] else ()
    kw = dict(variables=variables, weights=weights, weight_bound=float(s["log_weight_bound"]), limits=limits,
              steps=steps, samples=int(s["samples"]), newton_steps=int(c["limit_cycle"]["max_iterations"]),
              tol=float(c["limit_cycle"]["tolerance"]), free=free)
    if ahead and not _sweep_only(c):  # the co-design's gradients, from the first moment the shapes are known
        compile_chain_ahead(vehicle_design_problem(p, (np.zeros(p.n_states), u0, T0), **kw))
    y0, u0, T0 = limit_cycle_guess(p, u0, T0, steps=steps, settle=int(wf["settle"]))
    problem, lc = solve_base_cycle(vehicle_design_problem(p, (y0, u0, T0), **kw))
    f0 = float(lc["frequency_hz"]) if fourbar else float(c["drive"]["frequency"])
    return dict(config=cfg, settings=s, params=p, cycle=lc, limits=limits, frequency_hz=f0,
                problem=problem if lc["status"] == 0 else None)


def _run_sweep(cfg, problem, seq_groups, limits, out, marks=()) -> dict:
    """The ``[sweep]`` designs (:func:`flapjax.design.sweep_vehicle_designs`): tables, figure and summary entry."""
    from ...chunks import check_folder
    from ...status import Status, count_status, status_names
    from ._plots import vehicle_pareto
    from .._sweep import expand, pareto_mask
    from ._config import VARIABLE_NAMES
    from ._sweep import sweep_vehicle_designs, weight_candidates

    c = cfg.values
    sw = c["sweep"]
    names = {VARIABLE_NAMES[k]: k for k in VARIABLE_NAMES}
    physical = problem.setup.physical
    base = {names[n]: float(problem.x0[j]) for j, n in enumerate(physical)}
    paths, X = expand(sw, base)
    XX = np.tile(np.asarray([base[names[n]] for n in physical]), (X.shape[0], 1))
    for j, key in enumerate(paths):
        XX[:, physical.index(VARIABLE_NAMES[key])] = X[:, j]
    cands = weight_candidates(seq_groups, float(c["design"]["log_weight_bound"]), int(sw["lqr_candidates"]), int(sw["seed"]))
    folder = None if out is None else Path(out) / "chunks"
    key = sweep_key(c)
    if folder is not None:
        check_folder(folder, key, X.shape[0], int(sw["chunk_size"]))
    info(f"vehicle sweep: {X.shape[0]} designs over {', '.join(paths)} ({sw['newton_steps']} Newton + "
         f"{sw['chord_steps']} chord steps each, {len(cands)} LQR weight candidates, chunks of {sw['chunk_size']})")
    t0 = time.perf_counter()
    r = sweep_vehicle_designs(problem, XX, newton_steps=int(sw["newton_steps"]), chord_steps=int(sw["chord_steps"]),
                              candidates=cands, chunk=int(sw["chunk_size"]), folder=folder, key=key)
    wall = time.perf_counter() - t0
    ok = r["status"] == Status.OK
    lim = dict(stroke=np.degrees(limits["stroke"]), voltage=limits["voltage"], current=limits["current"])
    within = (ok & (r["stroke_amplitude_deg"] <= lim["stroke"] * (1 + 1e-9)) & (r["voltage_peak_V"] <= lim["voltage"])
              & (r["current_peak_A"] <= lim["current"]))
    feasible = within & (r["spectral_radius"] <= limits["spectral_radius"])
    front = pareto_mask(-r["spectral_radius"], r["power_W"], within)
    cols = {"design": np.arange(X.shape[0])}
    cols.update({names[n]: XX[:, j] for j, n in enumerate(physical)})
    cols.update({k: r[k] for k in r if k not in ("status", "chunks", "order", "parent")})
    cols.update(solve_order=r["order"], warm_start=r["parent"], feasible=feasible, pareto=front,
                status=status_names(r["status"]))
    best = int(np.argmin(np.where(feasible, r["power_W"], np.inf))) if feasible.any() else None
    summary = {"paths": list(paths), "designs": int(X.shape[0]), "wall_s": wall,
               "status_counts": count_status(r["status"]),
               "hovering": int(ok.sum()), "within_stroke_voltage_current": int(within.sum()),
               "feasible": int(feasible.sum()), "pareto": int(front.sum()),
               "best_feasible": None if best is None else {
                   "power_W": float(r["power_W"][best]), "spectral_radius": float(r["spectral_radius"][best]),
                   "voltage_peak_V": float(r["voltage_peak_V"][best]),
                   "design": {names[n]: float(XX[best, j]) for j, n in enumerate(physical)}},
               "lqr_candidates": {"count": int(len(cands)), "log_weights": cands.tolist(),
                                  "note": "0: identity, 1: the sequential design's grouped weights, then seeded random"},
               "newton_steps": int(sw["newton_steps"]), "chord_steps": int(sw["chord_steps"]),
               "chunks": dict(r["chunks"], chunk_size=int(sw["chunk_size"]))}
    figure = lambda path: vehicle_pareto(r["power_W"], r["spectral_radius"], ok, within, front,  # noqa: E731
                                         float(limits["spectral_radius"]), path, marks)
    return dict(summary=summary, table=cols, figure=figure, data=dict(r, X=XX, feasible=feasible, pareto=front, within=within))


def _attach_sweep(study: Study, sweep: dict) -> None:
    study.summary["sweep"] = sweep["summary"]
    study.tables["designs.csv"] = sweep["table"]
    study.readme["designs.csv"] = ("one row per design: its variables (SI), hover power, peak voltage, stroke, peak current, "
                                   "spectral radius (best LQR candidate, and identity weights), hover residual, force error, "
                                   "solve order and warm start, feasible, pareto, status")
    study.figures["pareto.png"] = sweep["figure"]
    study.readme["pareto.png"] = "hover power against closed-loop spectral radius: every hovering design and the Pareto front"
    study.readme["chunks/"] = "the sweep's saved chunks (resume an interrupted run with the same --out)"
    study.data["sweep"] = sweep["data"]


def _sweep_study(cfg, problem, seq, sweep, limits, f0, steps, s, wall) -> Study:
    """The study of a sweep-only run (``[sweep] co_design = false``): the standard keys for a batch of designs."""
    sm = sweep["summary"]
    best = sm["best_feasible"]
    status = "ok" if sm["hovering"] == sm["designs"] else "partial"
    summary = {"problem": {"kind": "vehicle_sweep", "drive": cfg.values["drive"]["kind"], "frequency_hz": f0, "limits": limits,
                           "steps": steps, "blade_elements": int(s["blade_elements"]), "samples": int(s["samples"]),
                           "variables": {v: [float(problem.lower[j]), float(problem.upper[j])]
                                         for j, v in enumerate(problem.variables)}},
               "objective": {"name": "min_power", "unit": "W", "best_feasible": None if best is None else best["power_W"]},
               "design": None if best is None else best["design"], "evaluations": sm["designs"], "wall_s": wall,
               "status": status, "baseline_sequential": seq}
    study = Study(kind="design", title=f"flapjax design (vehicle sweep): {cfg.file}", summary=summary, config=cfg,
                  status=status)
    study.readme["summary.json"] = "the vehicle sweep: counts, best feasible design, the sequential design, provenance"
    _attach_sweep(study, sweep)
    study.data["problem"] = problem
    study.headline = (f"vehicle sweep: {sm['designs']} designs in {sm['wall_s']:.0f} s, {sm['hovering']} hover, "
                      f"{sm['feasible']} feasible, {sm['pareto']} on the power-rho front"
                      + ("" if best is None else f"; best feasible {best['power_W']:.4g} W at rho {best['spectral_radius']:.3f}"))
    return study


_SOLVER_ONLY = ("starts", "seed", "start_spread", "outer", "inner", "random_starts", "derivative_free_evaluations",
                "check_sensitivities", "check_parameters", "polish", "polish_hessian", "polish_steps", "kkt_tol",
                "weight_redesigns", "polish_active", "polish_bound_active", "polish_multipliers", "max_step")
"""``[design]`` keys that only steer the co-design's solver and checks: a vehicle sweep's designs do not depend on them."""


def sweep_key(values: dict) -> str:
    """The key of a vehicle sweep's saved chunks: the resolved config without ``[output]``, the
    ``[design]`` keys of :data:`_SOLVER_ONLY` and ``[sweep] co_design`` (so that changing how the
    co-design is solved or checked keeps the chunks, and anything else recomputes them)."""
    from ...config import config_hash

    v = {k: x for k, x in values.items() if k != "output"}
    v["design"] = {k: x for k, x in v["design"].items() if k not in _SOLVER_ONLY}
    v["sweep"] = {k: x for k, x in v["sweep"].items() if k != "co_design"}
    return config_hash(v)


_CHECKED = {"body_mass": ("body_mass",), "fixed": ("body_mass", "air_density", "resistance", "torque_constant"), "all": None}
"""``[design] check_parameters`` -> the sensitivities checked (None: all, the insignificant ones not re-solved)."""


_CHECK_STEP = 1e-4
"""The sensitivity check's relative step h / |θ| (at 1e-3 the stroke limit's truncation error was 1.8e-4)."""


def _sensitivity_check(problem, res, s) -> dict:
    """The envelope sensitivities dP*/dθ against central differences (h = 1e-4 |θ|) of the optimum re-solved by
    chord KKT Newton from the polished optimum with its active set and blocks
    (:func:`flapjax.optimize.check_sensitivities`); skipped for an unverified optimum (a full re-solve
    does not re-converge to 1e-4)."""
    which = s["check_parameters"]
    step = f"{_CHECK_STEP:.0e}".replace("e-0", "e-")  # 1e-4
    method = (f"central differences (h = {step} |θ|) of the re-solved optimum: chord KKT Newton from the polished "
              "optimum with its active set (flapjax.optimize.reoptimized_value)")
    if not res.verified:
        return {"parameters": which, "max_rel_error": None, "method": method,
                "skipped": "the optimum is not a verified KKT point (the polish did not verify)"}
    names = _CHECKED[which]
    least = opt.SIGNIFICANT_ELASTICITY if names is None else None  # "all": the insignificant ones are listed only
    total = len(names) if names is not None else sum(abs(e) >= least for e in opt.elasticities(problem, res).values())
    t0 = time.perf_counter()
    with progress(total=total, desc="sensitivity check", unit="parameter") as pb:
        chk = opt.check_sensitivities(problem, res, rel_step=_CHECK_STEP, names=names, steps=int(s["polish_steps"]),
                                      min_elasticity=least, progress=pb.update)
    out = dict(chk, parameters=which, method=method, wall_s=time.perf_counter() - t0)
    if "body_mass" in chk["entries"]:
        out["body_mass_W_per_gram"] = chk["entries"]["body_mass"]["autodiff"] * 1e-3
    return out


def run_vehicle_design(config=None, *, out=None) -> Study:
    """Run the vehicle co-design (module docstring).

    Arguments:
        config: a ``vehicle_design`` :class:`~flapjax.config.Config`, a TOML path, or ``None`` (the shipped
            ``configs/vehicle_design.toml``).
        out: the output folder, where a ``[sweep]`` keeps its resumable chunks (``out/chunks``; ``None``: in memory).

    Returns:
        A :class:`~flapjax.study.Study`: summary keys ``problem``, ``objective``, ``design``, ``constraints``,
        ``sensitivities``, ``evaluations``, ``wall_s``, ``status``, ``baseline_sequential``,
        ``baseline_derivative_free``, ``hover``, ``sensitivity_check``, ``random_starts``.
    """
    from ._problem import WEIGHT_GROUPS, _outputs_at, sequential_weights

    t_all = time.perf_counter()
    bar = stages("vehicle co-design", ("base vehicle", "sequential baseline", "co-design", "derivative-free baseline",
                                       "random starts", "sensitivity check"))
    built = build_vehicle_design(config, ahead=True)
    cfg, s, p, lc, limits, f0 = (built[k] for k in ("config", "settings", "params", "cycle", "limits", "frequency_hz"))
    c = cfg.values
    steps = int(s["steps"])
    problem = built["problem"]
    bar.update(1)
    if problem is None:
        bar.close()
        return Study(kind="design", title=f"flapjax design (vehicle): {cfg.file}", config=cfg, status="base_cycle_failed",
                     summary={"problem": {"kind": "vehicle"}, "status": "base_cycle_failed",
                              "base_cycle_residual": lc["periodicity_residual"]},
                     headline=f"vehicle co-design: base_cycle_failed: the base vehicle's limit cycle did not converge "
                              f"({_status_name(lc['status'])}, periodicity residual {lc['periodicity_residual']:.1e})")
    info(f"flapjax design (vehicle): min hover power over {', '.join(problem.variables)} "
         f"({s['starts']} starts, {steps} steps, {s['blade_elements']} blade elements)")
    sweep_only = _sweep_only(c)

    # ---- sequential baseline: the resonance rule for K_s on the given gear and wing, then the LQR weights
    x_seq = np.asarray(problem.initial()).copy()
    k = len(problem.setup.physical)
    if "spring.stiffness" in problem.setup.physical:
        j = problem.setup.physical.index("spring.stiffness")
        x_seq[j] = np.clip(_resonant_spring(p, f0), float(problem.lower[j]), float(problem.upper[j]))
    t0 = time.perf_counter()
    lq = dict(c["lqr"], **(QUICK_LQR if c["design"]["quick"] else {}))
    seq_lqr = sequential_weights(problem, x_seq, starts=lq["starts"], steps=lq["steps"], rounds=lq["rounds"],
                                 lr=lq["learning_rate"], bound=s["log_weight_bound"], seed=lq["seed"])
    # start 0 of the co-design is the sequential design itself: its LQR weights as group means (log), clipped
    theta = np.log(np.concatenate([np.asarray(seq_lqr["q"]), np.asarray(seq_lqr["r"])]))
    for j, name in enumerate(problem.weight_names):
        x_seq[k + j] = np.clip(np.mean(theta[list(problem.groups[name])]), -s["log_weight_bound"],
                               s["log_weight_bound"])
    seq_info = problem.info(x_seq)
    rule = ("the configured linkage (flapjax linkage, J_design), N_g and wing as given; then LQR weights optimised on "
            "that vehicle (flapjax.vehicle.vehicle_lqr)" if problem.setup.fourbar else
            "N_g and wing as given (Zhang & Deng's 10:1 gear, Vejdani Table 1 wing); K_s for omega_n at the "
            "wingbeat frequency; then LQR weights optimised on that vehicle (flapjax.vehicle.vehicle_lqr)")
    seq = {"rule": rule,
           "objective": seq_info["power_W"], "design": dict(zip(problem.setup.physical, map(float, x_seq[:k]))),
           "spectral_radius": float(seq_lqr["spectral_radius"]), "lqr_status": seq_lqr["status"],
           "spectral_radius_grouped_weights": seq_info["spectral_radius"],
           "design_grouped": dict(zip(problem.variables, map(float, x_seq))),
           "feasible": bool(seq_lqr["spectral_radius"] <= limits["spectral_radius"]
                            and all(v <= 1e-9 for n, v in seq_info["exact_margins"].items() if n != "spectral_radius")),
           "info": seq_info, "evaluations": 1, "wall_s": time.perf_counter() - t0}
    bar.update(1)

    # ---- [sweep]: many designs of the same model (the co-design too only with sweep.co_design = true)
    sweep = None
    if sweep_is_active(c["sweep"]):
        groups = np.zeros(len(WEIGHT_GROUPS))
        for j, name in enumerate(problem.weight_names):
            groups[list(WEIGHT_GROUPS).index(name)] = x_seq[k + j]
        marks = [("sequential design", seq_info["spectral_radius"], seq["objective"], "ks")]
        if sweep_only:
            bar.close()
            sweep = _run_sweep(cfg, problem, groups, limits, out, marks)
            return _sweep_study(cfg, problem, seq, sweep, limits, f0, steps, s, time.perf_counter() - t_all)

    # ---- co-design
    res = opt.solve(problem, _options(s), x0=jnp.asarray(x_seq), sensitivities=True)
    res, x_polish, redesigns = _redesign_and_solve(problem, res, s)
    if s["polish"]:
        al = {"objective": res.objective, "design": res.design, "evaluations": res.evaluations, "wall_s": res.wall_s}
        # the chord Newton from zero multipliers: its blocks then hold the power's curvature, not the differenced
        # curvature of the sharp smooth maxima (stroke, current), which misled it from the AL multipliers; the damped
        # Newton weights each constraint's Hessian by the current multipliers, from the AL's
        start = res if x_polish is None else _polish_start(problem, res, x_polish, s)
        pol = opt.polish_result(problem, start, _polish_options(s), zero_multipliers=s["polish_hessian"] == "central")
        if not pol.verified and start is not res:  # unverified: the AL's own result (its weights), with the note
            pol = dataclasses.replace(res, status=pol.status, verified=False, evaluations=pol.evaluations,
                                      wall_s=pol.wall_s, compile_s=pol.compile_s,
                                      info={**res.info, "polish": pol.info["polish"]})
        res = pol
        res.info["polish"]["augmented_lagrangian"] = al
    if redesigns:  # (summary.json's optimum)
        res.info["weight_redesigns"] = redesigns
    bar.update(1)
    x_opt = res.x
    o = _outputs_at(problem, jnp.asarray(x_opt))
    exact = np.asarray(o["exact"])
    lim = np.asarray(o["limits"])
    hover = {"periodicity_residual": float(o["residual"]), "force_error_N": float(o["force_error"]),
             "frequency_hz": float(1.0 / o["T"]), "u_star": np.asarray(o["u"]).tolist()}
    constraints = {}
    for i, name in enumerate(problem.inequality_names):
        constraints[name] = {"value": float(exact[i]), "limit": float(lim[i]),
                             "normalised_smooth": res.constraints[name]["value"],
                             "active": bool(res.constraints[name]["value"] > -1e-3),
                             "satisfied": bool(exact[i] <= lim[i] * (1 + 1e-6))}
    for name, e in res.constraints.items():
        if name.startswith("bound:"):
            constraints[name] = e

    # ---- derivative-free baseline, same wall time
    budget = int(s["derivative_free_evaluations"])
    if not budget:  # the co-design's wall time, in evaluations timed at its optimum
        t_ev = time.perf_counter()
        problem.info(x_opt)
        budget = max(int(res.wall_s / max(time.perf_counter() - t_ev, 1e-3)), 10)
    nm = opt.nelder_mead(problem, np.asarray(problem.to_u(jnp.asarray(x_seq)))[None], max_evaluations=budget,
                         scale=float(res.objective_initial) if np.isfinite(res.objective_initial) else 1.0)
    dfree = {"objective": nm["objective"], "design": nm["design"], "evaluations": nm["evaluations"], "wall_s": nm["wall_s"],
             "violation": nm["violation"], "budget_evaluations": budget, "message": nm["message"]}
    bar.update(1)

    # ---- random starts ("no better start"), in batches of the co-design's start count (its compiled program)
    rstarts = None
    if s["random_starts"] > 0:
        k0 = int(s["starts"])
        U = np.asarray(opt.start_points(problem, _options(s, starts=s["random_starts"] + 1, seed=s["seed"] + 1,
                                                          spread=None)))[1:]
        runs, wall_r, ev_r = [], 0.0, 0
        for a in range(0, len(U), k0):
            batch = U[a:a + k0]
            pad = np.concatenate([batch, np.repeat(batch[-1:], k0 - len(batch), 0)])
            rr = opt.solve(problem, _options(s), u_starts=pad, sensitivities=False)
            runs += rr.starts[:len(batch)]
            wall_r += rr.wall_s
            ev_r += rr.evaluations
        best = min([st["objective"] for st in runs if st["feasible"] and st["objective"] is not None], default=None)
        rstarts = {"starts": runs, "best_feasible": best, "wall_s": wall_r, "evaluations": ev_r,
                   "best_beats_optimum_by": None if best is None else (res.objective - best) / res.objective}
    bar.update(1)

    # ---- dP*/dθ: central differences of the re-solved optimum
    check = _sensitivity_check(problem, res, s) if s["check_sensitivities"] else None
    bar.update(1)
    bar.close()

    if sweep_is_active(c["sweep"]):  # (a sweep-only run returned above)
        marks.append(("co-design optimum", float(exact[0]), float(res.objective), "r*"))
        sweep = _run_sweep(cfg, problem, groups, limits, out, marks)

    info_opt = res.info
    ok_exact = all(e["satisfied"] for n, e in constraints.items() if not n.startswith("bound:"))
    status = res.status if res.status != "ok" else ("ok" if ok_exact and hover["periodicity_residual"] <= 1e-9
                                                    else "infeasible")
    change = (res.objective - seq["objective"]) / seq["objective"]  # the README's sign: a power cut is negative
    wall = time.perf_counter() - t_all
    summary = {
        "problem": {"kind": "vehicle", "drive": c["drive"]["kind"], "objective": "min_power", "frequency_hz": f0,
                    "variables": {v: [float(problem.lower[j]), float(problem.upper[j])] for j, v in enumerate(problem.variables)},
                    "limits": limits, "steps": steps, "blade_elements": int(s["blade_elements"]),
                    "samples": int(s["samples"]), "starts": int(s["starts"]), "quick": bool(c["design"]["quick"]),
                    "solver": {"inner_solver": "lbfgs", "outer": int(s["outer"]), "inner": int(s["inner"]),
                               "polish": (("chord KKT Newton" if s["polish_hessian"] == "central" else
                                           "damped KKT Newton (each function's Hessian held, exact first derivatives)")
                                          + f" on central differences of the exact gradients, {int(s['polish_steps'])} "
                                          f"steps per round, KKT tolerance {s['kkt_tol']:g}" if s["polish"] else False)}},
        "objective": {"name": "min_power", "unit": "W", "initial": res.objective_initial, "optimum": res.objective},
        "design": res.design, "constraints": constraints, "sensitivities": res.sensitivities,
        "sensitivity_check": check, "evaluations": res.evaluations, "wall_s": wall, "solve_wall_s": res.wall_s,
        "compile_s": res.compile_s, "status": status, "verified": res.verified, "optimum": info_opt, "hover": hover,
        "baseline_sequential": seq, "baseline_derivative_free": dfree, "random_starts": rstarts,
        "power_change_vs_sequential": change,
        "power_change_vs_derivative_free": (res.objective - dfree["objective"]) / dfree["objective"],
        "cause": None if status == "ok" else failure(status, constraints, hover, res),
        "starts": res.starts,
    }
    study = Study(kind="design", title=f"flapjax design (vehicle co-design): {cfg.file}", summary=summary, config=cfg,
                  status=status)
    study.readme["summary.json"] = ("co-designed vehicle: objective, design, exact constraints, sensitivities, hover "
                                    "residual, the sequential and derivative-free baselines, checks, provenance")
    study.tables["starts.csv"] = starts_table(res.starts)
    study.readme["starts.csv"] = ("one row per start of the co-design: power reached, feasibility, largest constraint "
                                  "violation, KKT polish, status")
    study.data.update(problem=problem, result=res, base_cycle=lc)
    if sweep is not None:
        _attach_sweep(study, sweep)
    active = [n for n, e in constraints.items() if e.get("active")]
    study.headline = headline(status, summary["cause"], res.objective, seq, dfree["objective"], active)
    return study


run_vehicle_design.takes_out = True


def _status_name(code) -> str:
    from ...status import Status

    return Status(int(code)).name.lower() if isinstance(code, (int, np.integer)) else str(code)


def failure(status: str, constraints: dict, hover: dict, res) -> str:
    """Why a co-design is not ok, in words: each violated limit (value > limit), a hover residual above 1e-9,
    or the solver's status."""
    why = [f"{n} {e['value']:.4g} > limit {e['limit']:.4g}" for n, e in constraints.items()
           if not n.startswith("bound:") and not e["satisfied"]]
    if not hover["periodicity_residual"] <= 1e-9:
        why.append(f"hover residual {hover['periodicity_residual']:.1e} > 1e-9")
    if res.status != "ok":
        note = res.info.get("polish", {}).get("message") if not res.verified else None
        why.insert(0, f"the solver's status is {res.status}" + (f" ({note})" if note else ""))
    return "; ".join(why) or status


def signed_percent(x: float) -> str:
    """A relative change as the README writes it: ``−36.1 %`` (a true minus sign), ``+2.0 %``."""
    return f"{100 * x:+.1f} %".replace("-", "\u2212")


def headline(status: str, cause, power: float, seq: dict, dfree_power: float, active: list) -> str:
    """The co-design's line: the power and its change against the sequential design where the design is ok;
    otherwise the status and what failed, never a change (an infeasible design saves nothing)."""
    if status != "ok":
        return (f"vehicle co-design: {status}: {cause}; no design (last iterate {power:.5g} W, sequential "
                f"{seq['objective']:.5g} W)")
    change = (power - seq["objective"]) / seq["objective"]
    note = "" if seq.get("feasible", True) else ", itself infeasible"
    return (f"vehicle co-design: {power:.5g} W ({signed_percent(change)} against the sequential design's "
            f"{seq['objective']:.5g} W{note}; derivative-free {dfree_power:.5g} W); active: {', '.join(active) or 'none'}")
