"""The ``design`` config kind: a resonant-actuator config (``configs/zhang2017.toml`` keys)
plus a ``[design]`` table (the problem) and/or a ``[sweep]`` table (a batch of designs).

Loaded by the one loader, ``flapjax.config.load("design", path)``: merged over the
shipped ``zhang2017.toml`` by the actuator kind's rule (unless ``meta.inherit = false``;
its checks apply too), validated and converted to
SI, defaults included (``amplitude_min = 15`` deg reads 0.2618 rad). Bounds, limits and
swept values may be bare numbers in the documented unit or strings with units
(``"47 mm"``); the tables of parameter paths convert each path in its own unit
(:data:`~flapjax.design.PARAMETERS`). :func:`design_config` adds the resonant-actuator
:class:`~flapjax.actuator.Problem` and :func:`build_problem` the
:class:`~flapjax.design.DesignProblem`.
"""

from __future__ import annotations

import dataclasses
import difflib

import jax
import jax.numpy as jnp
import numpy as np

from .. import actuator as act
from .. import config as C
from ..config import ConfigError, Field, to_si
from ._problem import OBJECTIVES, DesignProblem
from ._bench import PARAMETERS, ActuatorBench, parameter_names

__all__ = ["DESIGN_SCHEMA", "SWEEP_SCHEMA", "KIND", "DesignConfig", "design_config", "load_design_config",
           "design_config_from_dict", "build_problem", "parameter_value"]

def parameter_value(path: str, value, file, key, units: dict | None = None) -> float:
    """Convert one config value of a parameter path to SI (bare numbers in the documented unit).

    ``units``: {path: (unit, si)} of another set of paths (default: :data:`~flapjax.design.PARAMETERS`)."""
    unit, si = units[path] if units is not None else (PARAMETERS[path].unit, PARAMETERS[path].si)
    return to_si(value, unit, si, file=file, key=key)


def _path(section, path, file, units=None):
    known = list(PARAMETERS if units is None else units)
    if path not in known:
        near = difflib.get_close_matches(path, known, n=1, cutoff=0.5)
        hint = f"; did you mean {near[0]!r}?" if near else f"; known: {', '.join(known)}"
        what = "parameter path" if units is None else "design variable"
        raise ConfigError(file, f"{section}.{path}", f"unknown {what}{hint}")
    return path


def _check_values(path, vals, file, key):
    for v in vals:
        if not np.isfinite(v):
            raise ConfigError(file, key, f"non-finite value {v!r}")
        if path != "aero.angle_of_attack" and not v > 0:
            raise ConfigError(file, key, f"must be positive, got {v:g}")


def _pair(path, b, file, key, what=("lower", "upper"), units=None):
    if not isinstance(b, list) or len(b) != 2:
        raise ConfigError(file, key, f"expected [{what[0]}, {what[1]}], got {b!r}")
    lo, hi = (parameter_value(path, v, file, key, units) for v in b)
    if not hi > lo:
        raise ConfigError(file, key, f"{what[1]} ({hi:g}) must exceed {what[0]} ({lo:g})")
    return [lo, hi]


def _values(path, raw, file, key, units=None):
    if isinstance(raw, dict):
        extra = set(raw) - {"start", "stop", "num", "log"}
        if extra or not {"start", "stop", "num"} <= set(raw):
            raise ConfigError(file, key, "expected a list of values or a table {start, stop, num, log = false}")
        a = parameter_value(path, raw["start"], file, key + ".start", units)
        b = parameter_value(path, raw["stop"], file, key + ".stop", units)
        n = raw["num"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(file, key + ".num", f"must be a positive integer, got {n!r}")
        if n > 10_000_000:
            raise ConfigError(file, key + ".num", f"must be <= 10000000 (as sweep.random_samples), got {n}")
        log = raw.get("log", False)
        if log and not (a > 0 and b > 0):
            raise ConfigError(file, key, "log spacing needs positive start and stop")
        vals = [float(v) for v in (np.geomspace(a, b, n) if log else np.linspace(a, b, n))]
    elif not isinstance(raw, list) or not raw:
        raise ConfigError(file, key, "expected a non-empty list of values")
    else:
        vals = [parameter_value(path, v, file, f"{key}[{i}]", units) for i, v in enumerate(raw)]
    _check_values(path, vals, file, key)
    return vals


@dataclasses.dataclass(frozen=True)
class PathTable(Field):
    """A table of parameter paths (:data:`~flapjax.design.PARAMETERS`), each value in its path's unit.

    ``shape``: ``"bounds"`` (path = [lower, upper], positive), ``"range"`` (path = [low, high])
    or ``"values"`` (path = [v, ...] or {start, stop, num, log}). ``units``: ((path, unit, si), ...) of
    another set of paths (default: :data:`~flapjax.design.PARAMETERS`).
    """

    kind: type = dict
    shape: str = "values"
    units: tuple = ()

    def parse(self, value, *, file, key):
        if not isinstance(value, dict):
            raise ConfigError(file, key, "expected a table of path = values")
        out = {}
        units = {p: (u, si) for p, u, si in self.units} or None
        for path, v in value.items():
            k = f"{key}.{_path(key, path, file, units)}"
            if self.shape == "values":
                out[path] = _values(path, v, file, k, units)
            else:
                out[path] = _pair(path, v, file, k, ("lower", "upper") if self.shape == "bounds" else ("low", "high"),
                                  units)
                if self.shape == "bounds":
                    _check_values(path, out[path], file, k)
        return out


DESIGN_SCHEMA = {
    "wing": Field(str, None, doc="name of the [[wings]] entry to design (default: the first; a sweep: every wing)"),
    "objective": Field(str, "max_lift", choices=tuple(k for k in OBJECTIVES if k != "weighted"), doc="objective"),
    "frequency": Field(str, "natural", choices=("natural", "free"), doc="drive at ω_n of each design, or make drive.frequency a variable"),
    "method": Field(str, "harmonic", choices=("harmonic", "analytic"), doc="steady state by harmonic balance or by eq. (31)"),
    "starts": Field(int, 8, min=1, max=4096, doc="multi-start count (vmapped)"),
    "seed": Field(int, 0, min=0, doc="seed of the random starts"),
    "grid_points": Field(int, 128, min=0, max=2000, doc="points per axis of the grid check (2-variable problems; 0: off)"),
    "check_sensitivities": Field(bool, True, doc="check every sensitivity against central differences of the re-solved optimum"),
    "variables": PathTable(default={}, shape="bounds", doc="design variables: dotted path = [lower, upper] (the path's unit)"),
    "constraints": {
        "voltage_max": Field(float, 6.0, unit="V", positive=True, doc="V ≤ V_max (FAULHABER 0620B: 6 V)"),
        "current_max": Field(float, None, unit="A", positive=True, doc="peak |I_a| ≤ I_max (default: the stall current V_max/R_a)"),
        "amplitude_min": Field(float, 15.0, unit="deg", si="rad", nonnegative=True, doc="stroke half-amplitude ≥ A_min (0: off)"),
        "amplitude_max": Field(float, 60.0, unit="deg", si="rad", positive=True, doc="stroke half-amplitude ≤ A_max (stopper / passive rotation)"),
        "lift_min": Field(float, 0.0, unit="N", nonnegative=True, doc="mean lift ≥ target (0: off; required for min_power)"),
    },
}
"""The ``[design]`` table: objective, variables with bounds, constraints, multi-start and checks."""

SWEEP_SCHEMA = {
    "chunk_size": Field(int, 2048, min=1, max=1_000_000, doc="designs per chunk (one file each)"),
    "random_samples": Field(int, 0, min=0, max=10_000_000, doc="random designs drawn from [sweep.random] ranges"),
    "seed": Field(int, 0, min=0, doc="seed of the random designs"),
    "log_uniform": Field(bool, True, doc="draw positive random ranges log-uniformly"),
    "grid": PathTable(default={}, doc="product grid: path = [values] or {start, stop, num, log}"),
    "zip": PathTable(default={}, doc="one zipped axis of the product: path = [values] (equal lengths)"),
    "random": PathTable(default={}, shape="range", doc="random designs: path = [low, high]"),
}
"""The ``[sweep]`` table: product grid, zipped axis and random designs of parameter paths."""


def _schema():
    return {**act.SCHEMA, "design": DESIGN_SCHEMA, "sweep": SWEEP_SCHEMA}


def _actuator(values) -> dict:
    """The resonant-actuator tables of a design config's values (the same dicts, not copies)."""
    return {k: values[k] for k in act.SCHEMA}


def sweep_is_active(s: dict) -> bool:
    """Whether a validated ``[sweep]`` table sweeps anything (a grid, zip or random range)."""
    return bool(s["grid"] or s["zip"] or s["random"])


def _check_sweep(s, file):
    grid, zipped, rnd = s["grid"], s["zip"], s["random"]
    if len({len(v) for v in zipped.values()}) > 1:
        raise ConfigError(file, "sweep.zip", "zipped lists must have equal lengths: " + ", ".join(f"{p}: {len(v)}" for p, v in zipped.items()))
    both = (set(grid) & set(zipped)) | ((set(grid) | set(zipped)) & set(rnd))
    if both:
        raise ConfigError(file, "sweep", f"a path may appear in only one of grid, zip and random: {sorted(both)}")
    if rnd and s["random_samples"] == 0:
        raise ConfigError(file, "sweep.random_samples", "give the number of random designs for the [sweep.random] ranges")
    if s["random_samples"] and not rnd:
        raise ConfigError(file, "sweep.random", "random_samples > 0 needs ranges in [sweep.random]")


def _check(values, file):
    """Combination rules of a validated design config: the actuator kind's, then the design's."""
    act.KIND.check(_actuator(values), file)
    _check_sweep(values["sweep"], file)
    d = values["design"]
    _wing_index(d["wing"], [w["name"] for w in values["wings"]], file)
    bounds, c = d["variables"], d["constraints"]
    amplitude = values["drive"]["amplitude"]
    if "drive.amplitude" not in bounds and values["drive"]["kind"] == "voltage" and amplitude > c["voltage_max"] * (1 + 1e-12):
        raise ConfigError(file, "drive.amplitude", f"{amplitude:g} V exceeds design.constraints.voltage_max ({c['voltage_max']:g} V)")
    if c["amplitude_min"] >= c["amplitude_max"]:
        raise ConfigError(file, "design.constraints.amplitude_min", "must be below amplitude_max")
    if not bounds:
        return
    if d["objective"] == "min_power" and not c["lift_min"] > 0:
        raise ConfigError(file, "design.constraints.lift_min", "min_power needs a required lift (lift_min > 0)")
    if d["frequency"] == "free" and "drive.frequency" not in bounds:
        raise ConfigError(file, "design.variables", "frequency = 'free' needs bounds for 'drive.frequency'")
    if d["frequency"] == "natural" and "drive.frequency" in bounds:
        raise ConfigError(file, "design.variables.drive.frequency", "the frequency is locked to ω_n (design.frequency = 'natural'); set frequency = 'free'")


def _wing_index(name, names, file) -> int:
    if name is None:
        return 0
    if name not in names:
        near = difflib.get_close_matches(name, names, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else f" (wings: {', '.join(names)})"
        raise ConfigError(file, "design.wing", f"no wing named {name!r}{hint}")
    return names.index(name)


KIND = C.Kind(
    "design",
    _schema,
    defaults=("zhang2017",),
    tables=("design", "sweep", "meta", "air", "aero", "drive", "actuator", "frequency", "simulation", "wings"),
    check=_check,
    prepare=act.KIND.prepare,
    design=True,
)
"""The ``design`` config kind: a resonant-actuator config plus ``[design]`` and ``[sweep]``."""


@dataclasses.dataclass
class DesignConfig:
    """A resolved design config and the resonant-actuator problem it describes.

    Attributes:
        config: the :class:`flapjax.config.Config` (kind ``"design"``, SI values).
        problem: the :class:`~flapjax.actuator.Problem` (wings, actuator, air, drive).
    """

    config: C.Config
    problem: act.Problem

    @property
    def design(self) -> dict:
        """The validated ``[design]`` table (SI)."""
        return self.config.values["design"]

    @property
    def sweep(self) -> dict | None:
        """The validated ``[sweep]`` table (SI), or ``None`` when nothing is swept."""
        s = self.config.values["sweep"]
        return s if sweep_is_active(s) else None

    @property
    def source(self) -> str:
        return self.config.file

    def wing_index(self) -> int:
        """Index of the ``[design]`` wing among the config's wings (the first when none is named)."""
        return _wing_index(self.design["wing"], self.problem.names, self.source)

    def current_max(self) -> float:
        """The current limit (default: the stall current V_max / R_a)."""
        c = self.design["constraints"]
        return c["current_max"] if c["current_max"] is not None else c["voltage_max"] / float(self.problem.actuator.motor.resistance_ohm)

    def bench(self, i: int | None = None, *, lock_frequency=True, frequency_hz=30.0) -> ActuatorBench:
        """The base :class:`ActuatorBench` of wing ``i`` (default: ``design.wing``)."""
        i = self.wing_index() if i is None else i
        p = self.problem
        wc = self.config.values["wings"][i]
        if wc["form"] == "planform":  # keep the planform so its shape parameters stay variables
            w = act.PlanformWing(wc["span"], wc["chord"], wc["shape_p"], wc["shape_q"], wc["areal_density"], wc["offset"] or 0.0)
        else:
            w = jax.tree.map(lambda x: x[i], p.wings)
        return ActuatorBench(w, p.actuator, p.aero, p.amplitude, frequency_hz, lock_frequency)


def design_config(config=None) -> DesignConfig:
    """A :class:`DesignConfig` from a Config, a path, a raw dict (taken as the user's file), or
    ``None`` (the shipped ``configs/design.toml``)."""
    if config is None:
        config = C.default_config_path("design")
    if isinstance(config, dict):
        return design_config_from_dict(config)
    cfg = C.resolve("design", config)
    return DesignConfig(cfg, act.problem_from_config(C.Config("sweep", _actuator(cfg.values), cfg.file)))


def load_design_config(path=None) -> DesignConfig:
    """:func:`design_config` of a file (default: the shipped ``configs/design.toml``)."""
    return design_config(path)


def design_config_from_dict(raw: dict, file="<config>") -> DesignConfig:
    """:func:`design_config` of a raw table, taken as the user's file (merged over the shipped
    zhang2017 tables by the actuator kind's rule, validated, checked)."""
    return design_config(C.load("design", table=raw, source=str(file)))


def build_problem(cfg: DesignConfig, *, wing: str | None = None) -> DesignProblem:
    """The :class:`DesignProblem` of a config's ``[design]`` table (optionally for another wing)."""
    d = cfg.design
    bounds = d["variables"]
    if not bounds:
        raise ConfigError(cfg.source, "design.variables", "missing: give at least one variable as path = [lower, upper]")
    free = d["frequency"] == "free"
    f0 = float(np.sqrt(np.prod(bounds["drive.frequency"]))) if free else 30.0
    i = cfg.wing_index() if wing is None else _wing_index(wing, cfg.problem.names, cfg.source)
    base = cfg.bench(i, lock_frequency=not free, frequency_hz=f0)
    names = tuple(bounds)
    have = parameter_names(base)
    for n in names:
        if n not in have:
            raise ConfigError(cfg.source, f"design.variables.{n}", "does not apply to this wing/spring (e.g. wire geometry on a stiffness spring, planform shape on a Table I wing)")
    c = dict(d["constraints"], current_max=cfg.current_max())
    voltage = base.actuator.drive == "voltage"
    cons = (["voltage_max"] if "drive.amplitude" in names and voltage else []) + (["current_max"] if voltage else [])
    cons += (["amplitude_min"] if c["amplitude_min"] > 0 else []) + ["amplitude_max"] + (["lift_min"] if c["lift_min"] > 0 else [])
    return DesignProblem(
        base=base,
        lower=jnp.asarray([bounds[n][0] for n in names], jnp.float64),
        upper=jnp.asarray([bounds[n][1] for n in names], jnp.float64),
        limits=jnp.asarray([c[k] for k in cons], jnp.float64),
        variables=names,
        log_scale=tuple(bool(bounds[n][0] > 0) for n in names),
        objective=d["objective"],
        constraint_names=tuple(cons),
        method=d["method"],
    )
