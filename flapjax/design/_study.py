"""The co-design study: ``run(config) -> Study`` for a ``[design]`` table and/or a ``[sweep]`` table.

``[design]``: the :class:`~flapjax.design.DesignProblem` solved by the optimisation core
(:func:`flapjax.optimize.solve`: multi-start augmented Lagrangian, KKT polish,
envelope-theorem sensitivities), a dense grid check for 2 variables
(:func:`flapjax.optimize.grid_check`) and a central-difference check of every
sensitivity. ``[sweep]``: a batch of designs in resumable chunks (``out/chunks``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import optimize as opt
from ..config import ConfigError
from ..progress import info, progress
from ..study import Study
from ._config import DesignConfig, build_problem, design_config
from ._problem import OBJECTIVES
from ._results import check_named_sensitivities, named_sensitivities, physical_constraints, starts_table
from ._sweep import evaluate_designs, expand, feasible_mask, pareto_mask
from ._bench import get_values

__all__ = ["run", "design_kind", "STUDIES", "DESIGN_HINT"]

STUDIES = {"design": ("flapjax.design._study", "_run_actuator"),
           "vehicle_design": ("flapjax.design", "run_vehicle_design"),
           "linkage": ("flapjax.linkage", "run"), "control": ("flapjax.control", "run")}
"""The study of each design kind (``flapjax design`` and :func:`run`): kind -> (module, function)."""

DESIGN_HINT = ("flapjax design takes one kind's tables: start from configs/design.toml (resonant actuator), "
               "configs/vehicle_design.toml (vehicle), configs/linkage.toml or configs/control.toml")
"""What a design config whose kind cannot be told is advised (each file it names is one such config)."""

_SWEPT = ("lift_mean_N", "efficiency", "power_electrical_W", "power_aero_W", "amplitude_rad", "velocity_amplitude_rad_s",
          "current_peak_A", "frequency_hz", "natural_frequency_hz")


def _optimise(cfg: DesignConfig, study: Study) -> list[str]:
    d = cfg.design
    problem = build_problem(cfg)
    wing = cfg.problem.names[cfg.wing_index()]
    info(f"flapjax design: {d['objective']} over {', '.join(problem.variables)} for wing {wing} "
         f"({d['starts']} starts, {d['method']} steady state)")
    with progress(total=1, desc="optimise", unit="run") as pb:
        res = opt.solve(problem, opt.SolverOptions(starts=d["starts"], seed=d["seed"]))
        pb.update(1)
    sens, elas = named_sensitivities(problem, res)
    grid = grid_arrays = None
    if problem.n == 2 and d["grid_points"] > 0:
        with progress(total=d["grid_points"] ** 2, desc="grid check", unit="pt") as pb:
            grid, grid_arrays = opt.grid_check(problem, res, d["grid_points"], progress=pb.update, return_grid=True)
    check = check_named_sensitivities(problem, res, sens) if d["check_sensitivities"] else None
    constraints = physical_constraints(problem, res)
    unit = OBJECTIVES[problem.objective][2]
    study.summary.update({
        "problem": {"kind": "actuator", "wing": wing, "frequency": d["frequency"], "method": d["method"], "starts": d["starts"],
                    "variables": {v: [float(problem.lower[j]), float(problem.upper[j])] for j, v in enumerate(problem.variables)}},
        "objective": {"name": problem.objective, "unit": unit, "initial": res.objective_initial, "optimum": res.objective},
        "design": res.design, "constraints": constraints, "sensitivities": sens, "elasticities": elas,
        "sensitivity_check": check, "grid_check": grid, "metrics_at_optimum": res.info, "starts": res.starts,
        "verified": res.verified, "compile_s": res.compile_s,
        "evaluations": res.evaluations + (grid["points"] if grid else 0), "status": res.status,
    })
    study.tables["starts.csv"] = starts_table(res.starts)
    study.readme["starts.csv"] = ("one row per start: the objective it reached, feasibility, largest constraint "
                                  "violation, KKT polish, status")
    from ._plots import landscape, sensitivity_bars

    study.figures["sensitivity.png"] = lambda path: sensitivity_bars(elas, path)
    study.readme["sensitivity.png"] = "elasticities (θ/F*) dF*/dθ of the optimum w.r.t. parameters, limits and bounds"
    if grid_arrays is not None:
        study.figures["landscape.png"] = lambda path: landscape(grid_arrays, res, path)
        study.readme["landscape.png"] = "objective over the 2-variable box, infeasible region hatched, gradient optimum"
    study.data.update(problem=problem, result=res, grid=grid_arrays)
    lines = [objective_line(problem.objective, unit, res.status, res.objective_initial, res.objective)]
    lines += [f"  {v:32s} = {x:.6g}" for v, x in res.design.items()]
    lines += [f"  {c:32s} {e['value']:.6g} (limit {e['limit']:.6g} {e['unit']}){'  ACTIVE' if e['active'] else ''}"
              for c, e in constraints.items() if not c.startswith("bound:")]
    if grid and grid["best_feasible"] is not None:
        lines.append(f"  grid check {grid['points']} points: best feasible {grid['best_feasible']:.6g}, margin "
                     f"{grid['relative_margin']:+.2e} -> optimum is best: {grid['gradient_optimum_is_best']}")
    elif grid:
        lines.append(f"  grid check {grid['points']} points: no feasible grid point")
    if check:
        lines.append(f"  sensitivities vs central differences: max rel. error {check['max_rel_error']:.1e} over {check['checked']} entries")
    return lines


def objective_line(objective: str, unit: str, status: str, initial: float, optimum: float) -> str:
    """The headline's first line: the objective from the config's design to the optimum, or, for a failed
    design, its status and the last iterate (never headlined as an improvement)."""
    if status == "ok":
        return f"objective {objective}: {initial:.6g} (config design) -> {optimum:.6g} {unit}  [{status}]"
    return (f"objective {objective}: {status}: no design (last iterate {optimum:.6g} {unit}; the config design "
            f"{initial:.6g} {unit})")


def _sweep(cfg: DesignConfig, study: Study, out) -> tuple[list[str], int]:
    from ..actuator import stack
    from ..chunks import run_chunked
    from ..config import config_hash
    from ..status import Status, count_status, status_names

    sw = cfg.sweep
    free = "drive.frequency" in (set(sw["grid"]) | set(sw["zip"]) | set(sw["random"]))
    wings = [cfg.wing_index()] if cfg.design["wing"] is not None else list(range(len(cfg.problem.names)))
    base = [cfg.bench(i, lock_frequency=not free) for i in wings]
    paths0 = tuple(sw["grid"]) + tuple(sw["zip"]) + tuple(sw["random"])
    paths, X = expand(sw, {p: float(get_values(base[0], (p,))[0]) for p in paths0})
    W, D = len(wings), X.shape[0]
    wing_idx, XX = np.repeat(np.arange(W), D), np.tile(X, (W, 1))
    info(f"flapjax design sweep: {D} designs x {W} wing(s) = {W * D} evaluations over {', '.join(paths)}")
    benches = stack(base)
    method = cfg.design["method"]
    ch = run_chunked(None if out is None else Path(out) / "chunks", W * D, sw["chunk_size"],
                     lambda a, b: evaluate_designs(benches, paths, XX[a:b], wing_idx[a:b], method=method),
                     key=config_hash(cfg.config.values), desc="designs")
    r = ch.arrays
    cons = dict(cfg.design["constraints"], current_max=cfg.current_max())
    feas = feasible_mask(r, cons, cfg.problem.actuator.drive)
    front = pareto_mask(r["lift_mean_N"], r["power_electrical_W"], feas)
    cols = {"design": np.tile(np.arange(D), W), "wing": [cfg.problem.names[wings[i]] for i in wing_idx]}
    cols.update({p: XX[:, j] for j, p in enumerate(paths)})
    cols.update({k: r[k] for k in _SWEPT})
    for j, p in enumerate(paths):
        cols[f"elasticity_lift:{p}"] = r["elasticity_lift"][:, j]
        cols[f"elasticity_power:{p}"] = r["elasticity_power"][:, j]
    cols.update(feasible=feas, pareto=front, status=status_names(r["status"]))
    study.tables["designs.csv"] = cols
    study.readme["designs.csv"] = "one row per (design, wing): swept parameters (SI), metrics (SI), elasticities, feasible, pareto, status"
    if out is not None:
        study.readme["chunks/"] = "the sweep's saved chunks (resume an interrupted run with the same --out)"
    from ._plots import pareto, sweep_sensitivity

    ok = r["status"] == Status.OK
    study.figures["pareto.png"] = lambda path: pareto(r["lift_mean_N"], r["power_electrical_W"], feas, front, path)
    study.figures["sweep_sensitivity.png"] = lambda path: sweep_sensitivity(list(paths), r["elasticity_lift"], r["elasticity_power"], ok, path)
    study.readme["pareto.png"] = "mean lift against electrical power: all designs, feasible ones, Pareto front"
    study.readme["sweep_sensitivity.png"] = "median (IQR) elasticities of lift and power w.r.t. each swept parameter"
    best = int(np.argmax(np.where(feas, r["lift_mean_N"], -np.inf))) if feas.any() else None
    study.summary["sweep"] = {
        "paths": list(paths), "designs": D, "wings": [cfg.problem.names[i] for i in wings], "evaluations": W * D,
        "status_counts": count_status(r["status"]),
        "feasible": int(feas.sum()), "pareto": int(front.sum()),
        "best_feasible_lift": None if best is None else {
            "lift_mean_N": float(r["lift_mean_N"][best]), "power_electrical_W": float(r["power_electrical_W"][best]),
            "design": {p: float(XX[best, j]) for j, p in enumerate(paths)}, "wing": cfg.problem.names[wings[wing_idx[best]]]},
        "chunks": {"total": ch.total, "computed": ch.computed, "reused": ch.reused, "chunk_size": sw["chunk_size"]},
    }
    study.data["sweep"] = dict(r, paths=paths, X=XX, feasible=feas, pareto=front)
    line = (f"sweep: {W * D} designs ({ch.computed} chunks computed, {ch.reused} reused): {int(ok.sum())} ok, "
            f"{int(feas.sum())} feasible, {int(front.sum())} on the Pareto front")
    return [line], int((~ok).sum())


def design_kind(config) -> str:
    """The design kind of a config (:data:`STUDIES`): a :class:`~flapjax.config.Config`'s own, a
    :class:`DesignConfig`'s ``"design"``, and for a path or a raw dict the kind its tables name among the
    design kinds (:func:`flapjax.config.detect_kind`), the resonant actuator's ``"design"`` wherever its schema
    knows every key (``None`` and ``{}`` too)."""
    from .. import config as C

    if isinstance(config, C.Config):
        return config.kind
    if config is None or isinstance(config, DesignConfig) or (isinstance(config, dict) and not config):
        return "design"
    raw, file = (config, "<dict>") if isinstance(config, dict) else (C.load_toml(config), config)
    own = C.get_kind("design")
    if raw and set(raw) <= set(own.tables) and not C._unknown(raw, own.get_schema()):
        return "design"  # tables and keys that the resonant actuator's design knows (others may too): its own kind
    return C.detect_kind(raw, file, among=tuple(STUDIES), hint=DESIGN_HINT)


def run(config=None, *, out=None) -> Study:
    """Run a design config of any design kind (as ``flapjax design`` does): the resonant actuator's
    ``[design]`` and ``[sweep]`` (:func:`_run_actuator`), the vehicle co-design
    (:func:`~flapjax.design.run_vehicle_design`), the linkage or the LQR-weight design.

    Arguments:
        config: a :class:`flapjax.config.Config` of a design kind, a path, a raw dict (its kind told
            by its tables: :func:`design_kind`), or ``None`` (the shipped ``configs/design.toml``).
        out: the output folder, where a sweep keeps its resumable chunks (``None``: in memory).

    Returns:
        A :class:`flapjax.study.Study`.
    """
    import importlib

    from .. import config as C

    kind = design_kind(config)
    if kind == "design":
        return _run_actuator(config, out=out)
    module, name = STUDIES[kind]
    if not isinstance(config, C.Config):
        config = C.resolve(kind, config)
    study = getattr(importlib.import_module(module), name)
    return study(config, out=out) if getattr(study, "takes_out", False) else study(config)


run.takes_out = True


def _run_actuator(config=None, *, out=None) -> Study:
    """Run a resonant-actuator design config: the ``[design]`` optimum and checks, and/or the ``[sweep]`` designs.

    Arguments:
        config: a :class:`flapjax.config.Config` of kind ``"design"``, a path, a raw dict, or
            ``None`` (the shipped ``configs/design.toml``).
        out: the output folder, where a sweep keeps its resumable chunks (``None``: in memory).

    Returns:
        A :class:`flapjax.study.Study`; its summary holds the standard design keys
        (problem, objective, design, constraints, sensitivities, evaluations, wall_s,
        status) and ``grid_check``, ``sensitivity_check``, ``sweep``.
    """
    t0 = time.perf_counter()
    cfg = design_config(config)
    if not cfg.design["variables"] and cfg.sweep is None:
        raise ConfigError(cfg.source, "design.variables", "nothing to do: give [design.variables] to optimise or [sweep] entries to evaluate")
    study = Study(kind="design", title=f"flapjax design: {cfg.source}", summary={"problem": None}, config=cfg.config)
    study.readme["summary.json"] = "objective, design, constraints, sensitivities, grid check, evaluations, status, provenance"
    lines, statuses = [], []
    if cfg.design["variables"]:
        lines += _optimise(cfg, study)
        statuses.append(study.summary["status"])
    if cfg.sweep is not None:
        more, bad = _sweep(cfg, study, out)
        lines += more
        statuses.append("ok" if bad == 0 else "failed_elements")
        if study.summary["problem"] is None:
            study.summary["problem"] = {"kind": "sweep"}
    study.status = study.summary["status"] = next((s for s in statuses if s != "ok"), "ok")
    study.summary["wall_s"] = time.perf_counter() - t0
    study.headline = "\n".join(lines)
    return study


_run_actuator.takes_out = True
