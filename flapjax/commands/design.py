"""``flapjax design``: gradient-based co-design of the resonant actuator, and config-driven design sweeps.

A config with a ``[design]`` table is solved (multi-start augmented Lagrangian,
KKT polish, sensitivities, grid check for 2 variables, finite-difference check
of the sensitivities); a ``[sweep]`` table evaluates a batch of designs in
resumable chunks. Both may be present.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HELP = "co-design: optimise spring, gear, wing and drive (objective, limits, sensitivities), or sweep many designs"
EXAMPLE = "flapjax design configs/design.toml --out results/design"

# a design config is a resonant-actuator config plus [design] and/or [sweep]
CONFIG_TABLES = ("design", "sweep", "meta", "air", "aero", "drive", "actuator", "frequency", "simulation", "wings")


def resolve_config(path) -> dict:
    """The fully resolved design config (defaults merged, SI units)."""
    from ..design import load_design_config

    return load_design_config(path).resolved


def add_arguments(p):
    p.add_argument("config", nargs="?", default=None, help="TOML config with [design] and/or [sweep] (default: configs/design.toml)")
    p.add_argument("--out", default=None, help="output folder (default: a fresh folder under results/); a sweep resumes in the same --out")
    p.add_argument("--overwrite", action="store_true", help="start afresh in an --out that holds a finished run")
    p.add_argument("--allow-failures", action="store_true", help="exit 0 even if the optimum is not verified or some designs failed")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")


def _optimise(cfg, out, plots, files):
    from ..design import SolverOptions, build_problem, check_sensitivities, grid_check, optimize
    from ..io import write_csv
    from ..progress import info, progress

    d = cfg.design
    problem = build_problem(cfg)
    info(f"flapjax design: {d['objective']} over {', '.join(problem.variables)} for wing {cfg.problem.names[cfg.wing_index()]} "
         f"({d['starts']} starts, {d['method']} steady state)")
    with progress(total=1, desc="optimise", unit="run") as pb:
        res = optimize(problem, SolverOptions(starts=d["starts"], seed=d["seed"]))
        pb.update(1)
    grid, grid_arrays = None, None
    if problem.n == 2 and d["grid_points"] > 0:
        n = d["grid_points"] ** 2
        with progress(total=n, desc="grid check", unit="pt") as pb:
            grid, grid_arrays = grid_check(problem, res, d["grid_points"], progress=pb.update, return_grid=True)
    sens_check = check_sensitivities(problem, res) if d["check_sensitivities"] else None
    write_csv(out / "starts.csv", {
        "start": list(range(len(res.starts))),
        "objective": [s["objective"] if s["objective"] is not None else float("nan") for s in res.starts],
        "feasible": [s["feasible"] for s in res.starts],
        "polished": [s["polished"] for s in res.starts],
        "status": [s["status"] for s in res.starts],
    })
    files["starts.csv"] = "one row per start: the objective it reached, feasibility, KKT polish, status"
    if plots:
        from ..design._plots import landscape, sensitivity_bars

        sensitivity_bars(res.elasticities, out / "sensitivity.png")
        files["sensitivity.png"] = "elasticities (θ/F*) dF*/dθ of the optimum w.r.t. parameters, limits and bounds"
        if grid_arrays is not None:
            landscape(grid_arrays, res, out / "landscape.png")
            files["landscape.png"] = "objective over the 2-variable box, infeasible region hatched, gradient optimum"
    return problem, res, grid, sens_check


def _sweep(cfg, out, plots, files):
    import numpy as np

    import jax

    from ..chunks import run_chunked
    from ..config import config_hash
    from ..design import evaluate_designs, expand, feasible_mask, get_values, pareto_mask
    from ..design._config import DESIGN_SCHEMA
    from ..io import write_csv
    from ..progress import info
    from ..status import Status, status_names
    from ..actuator._wing import stack

    sw = cfg.sweep
    free = "drive.frequency" in (set(sw["grid"]) | set(sw["zip"]) | set(sw["random"]))
    wings = [cfg.wing_index()] if cfg.design else list(range(len(cfg.problem.names)))
    base = [cfg.vehicle(i, lock_frequency=not free) for i in wings]
    vehicles = stack(base)
    paths0 = tuple(sw["grid"]) + tuple(sw["zip"]) + tuple(sw["random"])
    base_vals = {p: float(get_values(base[0], (p,))[0]) for p in paths0}
    paths, X = expand(sw, base_vals)
    W, D = len(wings), X.shape[0]
    wing_idx = np.repeat(np.arange(W), D)
    XX = np.tile(X, (W, 1))
    method = cfg.design["method"] if cfg.design else "harmonic"
    info(f"flapjax design sweep: {D} designs x {W} wing(s) = {W * D} evaluations over {', '.join(paths)}")

    def compute(a, b):
        r = evaluate_designs(vehicles, paths, XX[a:b], wing_idx[a:b], method=method)
        return r

    ch = run_chunked(out / "chunks", W * D, sw["chunk_size"], compute, key=config_hash(cfg.resolved), desc="designs")
    r = ch.arrays
    cons = cfg.design["constraints"] if cfg.design else {
        k: f.default for k, f in DESIGN_SCHEMA["constraints"].items()
    }
    if cons.get("current_max") is None:
        cons = dict(cons, current_max=cons["voltage_max"] / float(cfg.problem.actuator.motor.resistance_ohm))
    if not cfg.design:  # degrees -> rad for the schema defaults
        cons = dict(cons, amplitude_min=np.radians(cons["amplitude_min"]), amplitude_max=np.radians(cons["amplitude_max"]))
    feas = feasible_mask(r, cons, cfg.problem.actuator.drive)
    front = pareto_mask(r["lift_mean_N"], r["power_electrical_W"], feas)
    cols = {"design": np.tile(np.arange(D), W), "wing": [cfg.problem.names[wings[i]] for i in wing_idx]}
    for j, p in enumerate(paths):
        cols[p] = XX[:, j]
    for k in ("lift_mean_N", "efficiency", "power_electrical_W", "power_aero_W", "amplitude_rad", "velocity_amplitude_rad_s", "current_peak_A", "frequency_hz", "natural_frequency_hz"):
        cols[k] = r[k]
    for j, p in enumerate(paths):
        cols[f"elasticity_lift:{p}"] = r["elasticity_lift"][:, j]
        cols[f"elasticity_power:{p}"] = r["elasticity_power"][:, j]
    cols["feasible"] = feas
    cols["pareto"] = front
    cols["status"] = status_names(r["status"])
    write_csv(out / "designs.csv", cols)
    files["designs.csv"] = "one row per (design, wing): swept parameters (SI), metrics (SI), elasticities, feasible, pareto, status"
    files["chunks/"] = "the sweep's saved chunks (resume an interrupted run with the same --out)"
    if plots:
        from ..design._plots import pareto, sweep_sensitivity

        pareto(r["lift_mean_N"], r["power_electrical_W"], feas, front, out / "pareto.png")
        sweep_sensitivity(list(paths), r["elasticity_lift"], r["elasticity_power"], r["status"] == Status.OK, out / "sweep_sensitivity.png")
        files["pareto.png"] = "mean lift against electrical power: all designs, feasible ones, Pareto front"
        files["sweep_sensitivity.png"] = "median (IQR) elasticities of lift and power w.r.t. each swept parameter"
    ok = r["status"] == Status.OK
    best = int(np.argmax(np.where(feas, r["lift_mean_N"], -np.inf))) if feas.any() else None
    info(f"chunks: {ch.total} total, {ch.computed} computed, {ch.reused} reused; {int(ok.sum())} ok, {int(feas.sum())} feasible, {int(front.sum())} on the Pareto front")
    return {
        "paths": list(paths),
        "designs": D,
        "wings": [cfg.problem.names[i] for i in wings],
        "evaluations": W * D,
        "status_counts": {s: int(n) for s, n in zip(*np.unique(status_names(r["status"]), return_counts=True))},
        "feasible": int(feas.sum()),
        "pareto": int(front.sum()),
        "best_feasible_lift": None if best is None else {"lift_mean_N": float(r["lift_mean_N"][best]), "power_electrical_W": float(r["power_electrical_W"][best]), "design": {p: float(XX[best, j]) for j, p in enumerate(paths)}, "wing": cfg.problem.names[wings[wing_idx[best]]]},
        "chunks": {"total": ch.total, "computed": ch.computed, "reused": ch.reused, "chunk_size": sw["chunk_size"]},
    }, int((~ok).sum())


def _other_problem(path):
    """'linkage' or 'control' when the config is one of those commands' configs, else None."""
    if path is None:
        return None
    from ..config import load_toml

    from ..design._config import DESIGN_SCHEMA
    from .linkage import SCHEMA as LINKAGE_SCHEMA

    raw = load_toml(path)
    if any(t in raw for t in ("linkage", "inverse", "plot")):
        return "linkage"
    if any(t in raw for t in ("control", "optimiser", "recovery")):
        return "control"
    d = raw.get("design")
    if isinstance(d, dict):  # a [design] table with the linkage problem's keys
        keys = set(d) - set(DESIGN_SCHEMA) - {"variables"}
        if keys and keys <= set(LINKAGE_SCHEMA.get("design", {})):
            return "linkage"
    return None


def _run_other(kind, args) -> int:
    """Run the linkage (Vejdani et al. Sec. 2) or LQR-weight design by its own command and add the
    common design keys to its summary.json."""
    import importlib
    import json

    from ..io import write_json

    from ..io import fresh_run_dir

    mod = importlib.import_module(f"flapjax.commands.{kind}")
    if args.out is None:
        args.out = str(fresh_run_dir("design"))
    rc = mod.run(args)
    out = Path(args.out)
    if not (out / "summary.json").exists():
        return rc
    s = json.loads((out / "summary.json").read_text())
    if kind == "linkage":
        lc = s.get("local_check") or {}
        design = {k: s[k] for k in ("L1", "L2", "L3", "L4", "gear_ratio") if k in s}
        s.update({
            "problem": {"kind": "linkage", "variables": list(design)},
            "objective": {"name": "J_design (minimise)", "initial": s.get("J_design_initial"), "optimum": s.get("J_design")},
            "design": design,
            "constraints": {"stroke_deg": {"value": s.get("stroke_deg"), "limit": s.get("stroke_deg"), "active": True, "satisfied": (s.get("violation") or 0.0) <= 1e-6},
                            "transmission_deg": {"value": [s.get("min_transmission_deg"), s.get("max_transmission_deg")], "limit": None, "active": None, "satisfied": s.get("status") == "ok"}},
            "sensitivities": {},
            "grid_check": {"points": lc.get("feasible"), "best_feasible": lc.get("J"), "gradient_optimum_is_best": lc.get("better") == 0, "kind": "local neighbourhood check (5 variables: no dense grid)"},
        })
    else:
        s.update({
            "problem": {"kind": "lqr_weights", "variables": ["q", "r"]},
            "objective": {"name": "closed-loop spectral radius (minimise)", "initial": s.get("spectral_radius_initial"), "optimum": s.get("spectral_radius")},
            "design": {"q": s.get("q"), "r": s.get("r")},
            "constraints": {"log_weight_bound": {"value": None, "limit": s.get("log_weight_bound"), "active": None, "satisfied": True}},
            "sensitivities": {},
            "grid_check": None,
        })
    write_json(out / "summary.json", s)
    return rc


def run(args) -> int:
    from ..config import ConfigError
    from ..design import load_design_config
    from ..io import provenance, write_json, write_readme
    from ..progress import info

    other = _other_problem(args.config)
    if other is not None:
        return _run_other(other, args)
    cfg = load_design_config(args.config)
    if cfg.design is not None and cfg.design["problem"] != "actuator":
        raise ConfigError(cfg.source, "design.problem", f"{cfg.design['problem']!r}: give the {cfg.design['problem']} config itself (configs/{'linkage' if cfg.design['problem'] == 'linkage' else 'control'}.toml)")
    from ..io import prepare_out

    out = prepare_out(args.out, "design", args.overwrite)
    t0 = time.perf_counter()
    files = {"summary.json": "objective, design, constraints, sensitivities, grid check, evaluations, status, provenance", "README.txt": "this file"}
    summary = {"problem": None}
    failures = 0
    if cfg.design is not None and cfg.design["variables"]:
        problem, res, grid, sens_check = _optimise(cfg, out, not args.no_plots, files)
        from ..design import OBJECTIVES

        summary.update({
            "problem": {
                "kind": "actuator",
                "wing": cfg.problem.names[cfg.wing_index()],
                "variables": {v: [float(problem.lower[j]), float(problem.upper[j])] for j, v in enumerate(problem.variables)},
                "frequency": cfg.design["frequency"],
                "method": cfg.design["method"],
                "starts": cfg.design["starts"],
            },
            "objective": {"name": res.problem.objective, "unit": OBJECTIVES[res.problem.objective][2], "initial": res.objective_initial, "optimum": res.objective_optimum},
            "design": res.x,
            "constraints": res.constraints,
            "sensitivities": res.sensitivities,
            "elasticities": res.elasticities,
            "sensitivity_check": None if sens_check is None else {k: v for k, v in sens_check.items()},
            "grid_check": grid,
            "metrics_at_optimum": res.metrics,
            "starts": res.starts,
            "evaluations": res.evaluations + (grid["points"] if grid else 0),
            "status": res.status,
        })
        failures += res.status != "ok"
        print(f"objective {res.problem.objective}: {res.objective_initial:.6g} (config design) -> {res.objective_optimum:.6g} {OBJECTIVES[res.problem.objective][2]}  [{res.status}]")
        for v, x in res.x.items():
            print(f"  {v:32s} = {x:.6g}")
        for c, e in res.constraints.items():
            if not c.startswith("bound:"):
                print(f"  {c:32s} {e['value']:.6g} (limit {e['limit']:.6g} {e['unit']}){'  ACTIVE' if e['active'] else ''}")
        if grid and grid["best_feasible"] is not None:
            print(f"  grid check {grid['points']} points: best feasible {grid['best_feasible']:.6g}, margin {grid['relative_margin']:+.2e} -> optimum is best: {grid['gradient_optimum_is_best']}")
        elif grid:
            print(f"  grid check {grid['points']} points: no feasible grid point")
        if sens_check:
            print(f"  sensitivities vs central differences: max rel. error {sens_check['max_rel_error']:.1e} over {sens_check['checked']} entries")
    if cfg.sweep is not None:
        sweep_summary, bad = _sweep(cfg, out, not args.no_plots, files)
        summary["sweep"] = sweep_summary
        summary.setdefault("status", "ok" if bad == 0 else "failed_elements")
        if summary["problem"] is None:
            summary["problem"] = {"kind": "sweep"}
        failures += bad
    summary["wall_s"] = time.perf_counter() - t0
    summary["provenance"] = provenance(cfg.resolved, config_file=cfg.source, include_config=True)
    write_json(out / "summary.json", summary)
    write_readme(out, files, f"flapjax design: {cfg.source}")
    info(f"wrote {out}/summary.json in {summary['wall_s']:.1f} s")
    sys.stdout.flush()
    if failures and not args.allow_failures:
        print("error: the optimum is not a verified KKT point or some designs failed (see status); use --allow-failures to exit 0", file=sys.stderr)
        return 1
    return 0
