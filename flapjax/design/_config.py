"""Design configs: a resonant-actuator config (``configs/zhang2017.toml`` keys) plus a
``[design]`` table (the problem) and/or a ``[sweep]`` table (a batch of designs).

This is the unit boundary: bounds, limits and swept values may be bare numbers in
the documented unit or strings with units (``"47 mm"``); everything below is SI.
"""

from __future__ import annotations

import difflib
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..config import ConfigError, Field, default_config_path, load_toml, to_si, validate
from ..actuator._config import Problem, problem_from_dict
from ._problem import CONSTRAINTS, OBJECTIVES, DesignProblem
from ..actuator._wing import PlanformWing
from ._vehicle import PARAMETERS, Vehicle, parameter_names

__all__ = ["DESIGN_SCHEMA", "DesignConfig", "load_design_config", "design_config_from_dict", "build_problem", "parameter_value"]

DESIGN_SCHEMA = {
    "problem": Field(str, "actuator", choices=("actuator", "linkage", "lqr"), doc="which design problem"),
    "wing": Field(str, None, doc="name of the [[wings]] entry to design (default: the first)"),
    "objective": Field(str, "max_lift", choices=tuple(k for k in OBJECTIVES if k != "weighted"), doc="objective"),
    "frequency": Field(str, "natural", choices=("natural", "free"), doc="drive at ω_n of each design, or make drive.frequency a variable"),
    "method": Field(str, "harmonic", choices=("harmonic", "analytic"), doc="steady state by harmonic balance or by eq. (31)"),
    "starts": Field(int, 8, min=1, max=4096, doc="multi-start count (vmapped)"),
    "seed": Field(int, 0, min=0, doc="seed of the random starts"),
    "grid_points": Field(int, 200, min=0, max=2000, doc="points per axis of the grid check (2-variable problems; 0: off)"),
    "check_sensitivities": Field(bool, True, doc="check every sensitivity against central differences of the re-solved optimum"),
    "constraints": {
        "voltage_max": Field(float, 6.0, unit="V", positive=True, doc="V ≤ V_max (FAULHABER 0620B: 6 V)"),
        "current_max": Field(float, None, unit="A", positive=True, doc="peak |I_a| ≤ I_max (default: the stall current V_max/R_a)"),
        "amplitude_min": Field(float, 15.0, unit="deg", si="rad", nonnegative=True, doc="stroke half-amplitude ≥ A_min (0: off)"),
        "amplitude_max": Field(float, 60.0, unit="deg", si="rad", positive=True, doc="stroke half-amplitude ≤ A_max (stopper / passive rotation)"),
        "lift_min": Field(float, 0.0, unit="N", nonnegative=True, doc="mean lift ≥ target (0: off; required for min_power)"),
    },
}

SWEEP_SCHEMA = {
    "chunk_size": Field(int, 2048, min=1, max=1_000_000, doc="designs per chunk (one file each)"),
    "random_samples": Field(int, 0, min=0, max=10_000_000, doc="random designs drawn from [sweep.random] ranges"),
    "seed": Field(int, 0, min=0, doc="seed of the random designs"),
    "log_uniform": Field(bool, True, doc="draw positive random ranges log-uniformly"),
}


class DesignConfig:
    """A loaded design config.

    Attributes:
        problem: the resonant-actuator :class:`~flapjax.actuator._config.Problem` (wings, actuator, ...).
        design: the validated ``[design]`` table (SI), or ``None``.
        sweep: ``{"grid": {path: values}, "zip": {path: values}, "random": {path: (lo, hi)},
            "chunk_size", "random_samples", "seed", "log_uniform"}`` (SI), or ``None``.
        resolved: the whole resolved config, for provenance.
        source: the file.
    """

    def __init__(self, problem: Problem, design, sweep, resolved, source):
        self.problem, self.design, self.sweep, self.resolved, self.source = problem, design, sweep, resolved, source

    def wing_index(self) -> int:
        name = self.design["wing"] if self.design else None
        if name is None:
            return 0
        if name not in self.problem.names:
            near = difflib.get_close_matches(name, self.problem.names, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else f" (wings: {', '.join(self.problem.names)})"
            raise ConfigError(self.source, "design.wing", f"no wing named {name!r}{hint}")
        return self.problem.names.index(name)

    def vehicle(self, i: int | None = None, *, lock_frequency=True, frequency_hz=30.0) -> Vehicle:
        """The base :class:`Vehicle` of wing ``i`` (default: ``design.wing``)."""
        i = self.wing_index() if i is None else i
        p = self.problem
        wc = p.resolved["wings"][i]
        if wc["form"] == "planform":  # keep the planform so its shape parameters stay variables
            w = PlanformWing(wc["span"], wc["chord"], wc["shape_p"], wc["shape_q"], wc["areal_density"], wc["offset"] or 0.0)
        else:
            w = jax.tree.map(lambda x: x[i], p.wings)
        return Vehicle(w, p.actuator, p.aero, p.amplitude, frequency_hz, lock_frequency)


def _path_key(section: str, path: str, file) -> str:
    if path not in PARAMETERS:
        near = difflib.get_close_matches(path, list(PARAMETERS), n=1, cutoff=0.5)
        hint = f"; did you mean {near[0]!r}?" if near else f"; known: {', '.join(PARAMETERS)}"
        raise ConfigError(file, f"{section}.{path}", f"unknown parameter path{hint}")
    return path


def parameter_value(path: str, value, file, key) -> float:
    """Convert one config value of a parameter path to SI (bare numbers in the documented unit)."""
    p = PARAMETERS[path]
    return to_si(value, p.unit, p.si, file=file, key=key)


def _values(section, path, raw, file):
    key = f"{section}.{path}"
    if isinstance(raw, dict):
        extra = set(raw) - {"start", "stop", "num", "log"}
        if extra or not {"start", "stop", "num"} <= set(raw):
            raise ConfigError(file, key, "expected a list of values or a table {start, stop, num, log = false}")
        a, b = parameter_value(path, raw["start"], file, key + ".start"), parameter_value(path, raw["stop"], file, key + ".stop")
        n = raw["num"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(file, key + ".num", f"must be a positive integer, got {n!r}")
        log = raw.get("log", False)
        if log and not (a > 0 and b > 0):
            raise ConfigError(file, key, "log spacing needs positive start and stop")
        return list(np.geomspace(a, b, n) if log else np.linspace(a, b, n))
    if not isinstance(raw, list) or not raw:
        raise ConfigError(file, key, "expected a non-empty list of values")
    return [parameter_value(path, v, file, f"{key}[{i}]") for i, v in enumerate(raw)]


def _check_positive(path, vals, file, key):
    for v in vals:
        if not np.isfinite(v):
            raise ConfigError(file, key, f"non-finite value {v!r}")
        if path != "aero.angle_of_attack" and not v > 0:
            raise ConfigError(file, key, f"must be positive, got {v:g}")


def design_config_from_dict(raw: dict, file="<config>") -> DesignConfig:
    """Validate a design config (``[design]`` and/or ``[sweep]`` over a resonant-actuator config)."""
    file = str(file)
    if not isinstance(raw, dict):
        raise ConfigError(file, None, "expected a table")
    for table, cmd in (("linkage", "linkage"), ("body", "hover"), ("control", "control")):
        if table in raw:
            raise ConfigError(file, table, f"this is a {cmd} config: run `flapjax design` (or `flapjax {cmd}`) on it")
    raw = dict(raw)
    d_raw, s_raw = raw.pop("design", None), raw.pop("sweep", None)
    if d_raw is None and s_raw is None:
        raise ConfigError(file, "design", "missing: a design config needs a [design] or a [sweep] table")
    problem = problem_from_dict(raw, file=file)
    design = sweep = None
    resolved = dict(problem.resolved)
    if d_raw is not None:
        if not isinstance(d_raw, dict):
            raise ConfigError(file, "design", "expected a table")
        d_raw = dict(d_raw)
        variables = d_raw.pop("variables", None)
        design = validate(d_raw, DESIGN_SCHEMA, file=file, prefix="design.")
        if design["problem"] == "actuator":
            if variables is None and s_raw is not None:
                variables = {}  # a sweep-only config: [design] gives the wing, method and limits
            elif not isinstance(variables, dict) or not variables:
                raise ConfigError(file, "design.variables", "missing: give at least one variable as path = [lower, upper]")
            bounds = {}
            for path, b in variables.items():
                key = f"design.variables.{_path_key('design.variables', path, file)}"
                if not isinstance(b, list) or len(b) != 2:
                    raise ConfigError(file, key, f"expected [lower, upper], got {b!r}")
                lo, hi = (parameter_value(path, v, file, key) for v in b)
                _check_positive(path, (lo, hi), file, key)
                if not hi > lo:
                    raise ConfigError(file, key, f"upper bound ({hi:g}) must exceed lower bound ({lo:g})")
                bounds[path] = (lo, hi)
            design["variables"] = bounds
            c = design["constraints"]
            kind = problem.actuator.drive
            if "drive.amplitude" not in bounds and kind == "voltage" and problem.amplitude > c["voltage_max"] * (1 + 1e-12):
                raise ConfigError(file, "drive.amplitude", f"{problem.amplitude:g} V exceeds design.constraints.voltage_max ({c['voltage_max']:g} V)")
            if c["current_max"] is None:
                c["current_max"] = c["voltage_max"] / float(problem.actuator.motor.resistance_ohm)
            if c["amplitude_min"] >= c["amplitude_max"]:
                raise ConfigError(file, "design.constraints.amplitude_min", "must be below amplitude_max")
            if design["objective"] == "min_power" and not c["lift_min"] > 0:
                raise ConfigError(file, "design.constraints.lift_min", "min_power needs a required lift (lift_min > 0)")
            if design["frequency"] == "free" and "drive.frequency" not in bounds:
                raise ConfigError(file, "design.variables", "frequency = 'free' needs bounds for 'drive.frequency'")
            if design["frequency"] == "natural" and "drive.frequency" in bounds:
                raise ConfigError(file, "design.variables.drive.frequency", "the frequency is locked to ω_n (design.frequency = 'natural'); set frequency = 'free'")
        resolved["design"] = design
    if s_raw is not None:
        sweep = _sweep_config(s_raw, file)
        resolved["sweep"] = sweep
    cfg = DesignConfig(problem, design, sweep, resolved, file)
    if design is not None:
        cfg.wing_index()
    return cfg


def _sweep_config(s_raw, file):
    if not isinstance(s_raw, dict):
        raise ConfigError(file, "sweep", "expected a table")
    s_raw = dict(s_raw)
    parts = {k: s_raw.pop(k, {}) for k in ("grid", "zip", "random")}
    sweep = validate(s_raw, SWEEP_SCHEMA, file=file, prefix="sweep.")
    for k, tbl in parts.items():
        if not isinstance(tbl, dict):
            raise ConfigError(file, f"sweep.{k}", "expected a table of path = values")
    grid = {p: _values("sweep.grid", _path_key("sweep.grid", p, file), v, file) for p, v in parts["grid"].items()}
    zipped = {p: _values("sweep.zip", _path_key("sweep.zip", p, file), v, file) for p, v in parts["zip"].items()}
    if len({len(v) for v in zipped.values()}) > 1:
        raise ConfigError(file, "sweep.zip", "zipped lists must have equal lengths: " + ", ".join(f"{p}: {len(v)}" for p, v in zipped.items()))
    rnd = {}
    for p, b in parts["random"].items():
        key = f"sweep.random.{_path_key('sweep.random', p, file)}"
        if not isinstance(b, list) or len(b) != 2:
            raise ConfigError(file, key, f"expected [low, high], got {b!r}")
        lo, hi = (parameter_value(p, v, file, key) for v in b)
        if not hi > lo:
            raise ConfigError(file, key, f"high ({hi:g}) must exceed low ({lo:g})")
        rnd[p] = (lo, hi)
    both = (set(grid) | set(zipped)) & set(rnd)
    if set(grid) & set(zipped) or both:
        raise ConfigError(file, "sweep", f"a path may appear in only one of grid, zip and random: {sorted((set(grid) & set(zipped)) | both)}")
    if rnd and sweep["random_samples"] == 0:
        raise ConfigError(file, "sweep.random_samples", "give the number of random designs for the [sweep.random] ranges")
    if sweep["random_samples"] and not rnd:
        raise ConfigError(file, "sweep.random", "random_samples > 0 needs ranges in [sweep.random]")
    if not (grid or zipped or rnd):
        raise ConfigError(file, "sweep", "nothing to vary: add [sweep.grid], [sweep.zip] or [sweep.random] entries")
    for tbl, name in ((grid, "grid"), (zipped, "zip")):
        for p, vals in tbl.items():
            _check_positive(p, vals, file, f"sweep.{name}.{p}")
    sweep.update(grid=grid, zip=zipped, random=rnd)
    return sweep


def load_design_config(path: str | os.PathLike | None = None) -> DesignConfig:
    """Load a design config (default: the shipped ``configs/design.toml``)."""
    path = Path(path) if path is not None else default_config_path("design")
    return design_config_from_dict(load_toml(path), file=path)


def build_problem(cfg: DesignConfig) -> DesignProblem:
    """The :class:`DesignProblem` of a config's ``[design]`` table."""
    d = cfg.design
    if d is None:
        raise ConfigError(cfg.source, "design", "missing: this config has no [design] table")
    if d["problem"] != "actuator":
        raise ConfigError(cfg.source, "design.problem", f"{d['problem']!r} problems are run by their own loader")
    bounds = d["variables"]
    free = d["frequency"] == "free"
    f0 = float(np.sqrt(np.prod(bounds["drive.frequency"]))) if free else 30.0
    base = cfg.vehicle(lock_frequency=not free, frequency_hz=f0)
    names = tuple(bounds)
    have = parameter_names(base)
    for n in names:
        if n not in have:
            raise ConfigError(cfg.source, f"design.variables.{n}", "does not apply to this wing/spring (e.g. wire geometry on a stiffness spring, planform shape on a Table I wing)")
    c = d["constraints"]
    cons = []
    if "drive.amplitude" in names and base.actuator.drive == "voltage":
        cons.append("voltage_max")
    if base.actuator.drive == "voltage":
        cons.append("current_max")
    if c["amplitude_min"] > 0:
        cons.append("amplitude_min")
    cons.append("amplitude_max")
    if c["lift_min"] > 0:
        cons.append("lift_min")
    limits = jnp.asarray([c[k] for k in cons], dtype=jnp.float64)
    lo = jnp.asarray([bounds[n][0] for n in names], dtype=jnp.float64)
    hi = jnp.asarray([bounds[n][1] for n in names], dtype=jnp.float64)
    return DesignProblem(
        base=base,
        lower=lo,
        upper=hi,
        limits=limits,
        variables=names,
        log_scale=tuple(bool(bounds[n][0] > 0) for n in names),
        objective=d["objective"],
        constraint_names=tuple(cons),
        method=d["method"],
    )
