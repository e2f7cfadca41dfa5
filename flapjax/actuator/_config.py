"""The resonant-actuator config kind ``"sweep"``: schema, merge rule, checks, and config -> parameters.

:data:`KIND` registers the kind with the one loader (:func:`flapjax.config.load`):
:data:`SCHEMA` documents every key, its config unit and default (defaults are written
in the key's config unit and converted like given values); a user file is deep-merged
over the shipped ``configs/zhang2017.toml`` unless ``meta.inherit = false``.
:func:`problem_from_config` builds the :class:`Problem` of wings, actuator, air and
drive (Zhang & Deng 2017, eqs. (10)-(11), (45)) from a resolved
:class:`~flapjax.config.Config`; :func:`load_problem` reads a file through the loader.
"""

from __future__ import annotations

import copy
import dataclasses
import os

import jax
import numpy as np

from ._model import Actuator, Gear, Motor, Spring, System, WireSpring, lump
from ._aero import Aero
from ..config import Config, ConfigError, Field, Kind, deep_merge, load, to_si
from ._simulate import SimOptions
from ._wing import PlanformWing, Wing, stack

__all__ = ["KIND", "SCHEMA", "CONFIG_TABLES", "Problem", "load_problem", "problem_from_config", "problem_from_dict", "config_from_dict"]

_opt = lambda unit, doc, si=None, **kw: Field(float, None, unit=unit, si=si, doc=doc, **kw)

WING_SCHEMA = {
    "name": Field(str, None, doc="label used in outputs", required=True),
    "form": Field(str, "table", choices=("table", "planform"), doc="'table': Table I summary; 'planform': beta-shaped c(r)"),
    "mass": _opt("mg", "wing mass m (table form; informative)", si="kg", positive=True),
    "span": _opt("mm", "wing length R_w", si="m", positive=True),
    "offset": _opt("mm", "wing offset d_w", si="m", nonnegative=True),
    "chord": _opt("mm", "mean chord c̄", si="m", positive=True),
    "r2": _opt(None, "non-dimensional radius of 2nd moment r̂2 (table form)", positive=True, max=1.0),
    "r3": _opt(None, "non-dimensional radius of 3rd moment r̂3 (table form)", positive=True, max=1.0),
    "r1": _opt(None, "non-dimensional radius of 1st moment r̂1 (table form, optional)", positive=True, max=1.0),
    "inertia": _opt("mg*mm^2", "wing inertia J_w about the stroke axis (table form)", si="kg*m^2", positive=True),
    "shape_p": _opt(None, "planform exponent p of c ∝ ξ^(p-1)(1-ξ)^(q-1)", positive=True),
    "shape_q": _opt(None, "planform exponent q", positive=True),
    "areal_density": _opt("g/m^2", "membrane areal density ρ_w (planform form)", si="kg/m^2", positive=True),
}

SCHEMA = {
    "meta": {
        "name": Field(str, "custom", doc="run name"),
        "description": Field(str, "", doc="free text"),
        "inherit": Field(bool, True, doc="merge over the shipped zhang2017.toml defaults"),
    },
    "air": {"density": Field(float, 1.225, unit="kg/m^3", positive=True, doc="air density ρ_a")},
    "aero": {"angle_of_attack": Field(float, 45.0, unit="deg", min=0.0, max=90.0, doc="constant angle of attack α")},
    "drive": {
        "kind": Field(str, "voltage", choices=("voltage", "current"), doc="input u: motor voltage or regulated current"),
        "amplitude": Field(float, 6.0, unit="V or A", positive=True, doc="amplitude of u = amplitude·cos(Ωt)"),
    },
    "actuator": {
        "motor": {
            "resistance": Field(float, 8.8, unit="ohm", positive=True, doc="armature resistance R_a"),
            "torque_constant": Field(float, 1.09e-3, unit="N*m/A", positive=True, doc="torque constant K_a"),
            "inertia": Field(float, 9.5e-10, unit="kg*m^2", nonnegative=True, doc="rotor inertia J_m"),
            "damping": Field(float, 9.74e-9, unit="N*m*s/rad", nonnegative=True, doc="shaft damping B_m"),
        },
        "gear": {
            "ratio": Field(float, 10.0, positive=True, doc="gear ratio N_g"),
            "inertia": Field(float, 5e-9, unit="kg*m^2", nonnegative=True, doc="gear inertia J_g"),
            "efficiency": Field(float, 0.8, positive=True, max=1.0, doc="gear efficiency η_g"),
        },
        "spring": {
            "stiffness": Field(float, None, unit="N*m/rad", positive=True, doc="torsion stiffness K_s (or wire geometry)"),
            "youngs_modulus": Field(float, None, unit="GPa", si="Pa", positive=True, doc="wire Young's modulus E (eq. (45))"),
            "wire_diameter": Field(float, None, unit="mm", si="m", positive=True, doc="wire diameter d"),
            "coil_diameter": Field(float, None, unit="mm", si="m", positive=True, doc="coil diameter D"),
            "turns": Field(float, None, positive=True, doc="number of turns n"),
        },
    },
    "frequency": {
        "start": Field(float, 20.0, unit="Hz", positive=True, doc="first drive frequency"),
        "stop": Field(float, 45.0, unit="Hz", positive=True, doc="last drive frequency"),
        "step": Field(float, 0.1, unit="Hz", positive=True, doc="fine-grid spacing"),
        "paper_step": Field(float, 1.0, unit="Hz", positive=True, doc="coarse (paper) grid spacing"),
    },
    "simulation": {
        "method": Field(str, "harmonic", choices=("harmonic", "transient"), doc="periodic steady state by harmonic balance, or transient integration"),
        "harmonics": Field(int, 10, min=1, max=200, doc="odd harmonics kept by the harmonic balance"),
        "quadrature": Field(int, 24, min=4, max=1000, doc="Gauss nodes per half cycle (harmonic balance)"),
        "model": Field(str, "nonlinear", choices=("nonlinear", "linear"), doc="eq. (11) or eq. (39) (linear: transient only)"),
        "cycles": Field(int, 16, min=3, max=100000, doc="drive cycles per point"),
        "steps_per_cycle": Field(int, 256, min=16, max=100000, doc="Tsit5 steps per cycle (fixed stepping)"),
        "samples_per_cycle": Field(int, 256, min=16, max=100000, doc="dense samples of the last cycle"),
        "settle_tol": Field(float, 1e-6, positive=True, doc="steady-state tolerance between the last two cycles"),
        "initial": Field(str, "analytic", choices=("analytic", "rest"), doc="initial state"),
        "stepping": Field(str, "fixed", choices=("fixed", "adaptive"), doc="fixed or PID-adaptive steps"),
        "rtol": Field(float, 1e-10, positive=True, doc="adaptive stepping rtol"),
        "atol": Field(float, 1e-10, positive=True, doc="adaptive stepping atol"),
        "max_steps": Field(int, 100000, min=1, doc="solver step limit"),
    },
    "wings": [WING_SCHEMA],
}
"""The ``sweep`` kind's schema: the tables of ``configs/zhang2017.toml`` (units, bounds, defaults)."""

_TABLE_KEYS = ("span", "chord", "r2", "r3", "inertia")
_PLANFORM_KEYS = ("span", "chord", "shape_p", "shape_q", "areal_density")
_WIRE_KEYS = ("youngs_modulus", "wire_diameter", "coil_diameter", "turns")


@dataclasses.dataclass(frozen=True)
class Problem:
    """A resolved resonant-actuator problem (all SI).

    Attributes:
        names: wing labels, in config order.
        wings: batched :class:`~flapjax.actuator._wing.Wing` (leading axis W).
        actuator: :class:`~flapjax.actuator._model.Actuator`.
        aero: :class:`~flapjax.actuator._aero.Aero`.
        amplitude: drive amplitude (V or A).
        frequency_hz, paper_frequency_hz: the fine and paper grids.
        options: :class:`~flapjax.actuator._simulate.SimOptions`.
        resolved: the validated config (SI) for provenance.
        source: the config file.
    """

    names: tuple[str, ...]
    wings: Wing
    actuator: Actuator
    aero: Aero
    amplitude: float
    frequency_hz: np.ndarray
    paper_frequency_hz: np.ndarray
    options: SimOptions
    resolved: dict
    source: str

    def systems(self) -> System:
        """The lumped eq. (11) systems, batched over wings."""
        return jax.vmap(lambda w: lump(w, self.actuator, self.aero))(self.wings)


def _grid(start, stop, step, file, key):
    if not stop > start:
        raise ConfigError(file, key, f"empty frequency range: stop ({stop:g} Hz) must exceed start ({start:g} Hz)")
    if step > stop - start:
        raise ConfigError(file, key, f"step ({step:g} Hz) is larger than the range {start:g}-{stop:g} Hz")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n > MAX_FREQUENCIES:
        least = (stop - start) / (MAX_FREQUENCIES - 1)
        e = 10.0 ** (np.floor(np.log10(least)) - 2)
        least = round(float(np.ceil(least / e) * e), 15)  # three digits, rounded up: a step that fits
        raise ConfigError(file, key, f"step ({step:g} Hz) gives {n} frequencies over {start:g}-{stop:g} Hz; at most "
                          f"{MAX_FREQUENCIES} (a step of at least {least:g} Hz)")
    return np.round(start + step * np.arange(n), 12)


MAX_FREQUENCIES = 100_000
"""The most frequencies a sweep's grid may hold (the shipped fine grid: 251)."""


def _grids(fr: dict, file) -> tuple[np.ndarray, np.ndarray]:
    """The fine and the paper frequency grids (Hz) of a ``[frequency]`` table."""
    fine = _grid(fr["start"], fr["stop"], fr["step"], file, "frequency.step" if fr["stop"] > fr["start"] else "frequency.stop")
    return fine, _grid(fr["start"], fr["stop"], fr["paper_step"], file, "frequency.paper_step")


def _wing(w: dict) -> Wing:
    offset = w["offset"] or 0.0
    if w["form"] == "table":
        return Wing.from_table(
            w["mass"] if w["mass"] is not None else np.nan,
            w["span"],
            offset,
            w["chord"],
            w["r2"],
            w["r3"],
            w["inertia"],
            r1_hat=w["r1"] if w["r1"] is not None else 0.5,
        )
    return PlanformWing(w["span"], w["chord"], w["shape_p"], w["shape_q"], w["areal_density"], offset).to_wing()


def _prepare(defaults: dict, user: dict, file) -> dict:
    """The merge rule of the kind: ``user`` deep-merged over the shipped ``defaults``, unless
    ``meta.inherit = false`` (then ``user`` alone). A user's wire geometry replaces the shipped K_s.

    The drive amplitude's unit depends on the drive kind (V for voltage, A for current), so
    it is checked here, on the merged table, against ``drive.kind``.
    """
    if not isinstance(user, dict):
        raise ConfigError(file, None, "expected a table")
    meta = user.get("meta", {})
    inherit = meta.get("inherit", True) if isinstance(meta, dict) else True
    act = user.get("actuator", {})
    user_spring = act.get("spring", {}) if isinstance(act, dict) else {}
    user_spring = user_spring if isinstance(user_spring, dict) else {}
    raw = user
    if inherit is True:
        base = copy.deepcopy(defaults)
        if any(k in user_spring for k in _WIRE_KEYS) and "stiffness" not in user_spring:
            base.get("actuator", {}).get("spring", {}).pop("stiffness", None)  # the user's wire geometry replaces K_s
        raw = deep_merge(base, user)
    drive = raw.get("drive", {})
    if isinstance(drive, dict) and drive.get("kind", "voltage") in ("voltage", "current") and "amplitude" in drive:
        unit = "V" if drive.get("kind", "voltage") == "voltage" else "A"
        to_si(drive["amplitude"], unit, None, file=file, key="drive.amplitude")
    return raw


def _check(values: dict, file) -> None:
    """Combination rules of a validated sweep config (raises :class:`ConfigError`).

    The spring: either ``stiffness`` or the complete wire geometry of eq. (45) (whose K_s is
    then filled in); non-empty frequency grids; unique wing names; the keys each wing form needs.
    """
    sp = values["actuator"]["spring"]
    wire = [sp[k] is not None for k in _WIRE_KEYS]
    if sp["stiffness"] is not None and any(wire):
        raise ConfigError(file, "actuator.spring", "give either stiffness or the wire geometry, not both")
    if any(wire):
        if not all(wire):
            missing = [k for k, g in zip(_WIRE_KEYS, wire) if not g][0]
            raise ConfigError(file, f"actuator.spring.{missing}", "missing: the wire geometry needs youngs_modulus, wire_diameter, coil_diameter and turns")
        sp["stiffness"] = float(WireSpring(*(sp[k] for k in _WIRE_KEYS)).stiffness_N_m_rad)
    elif sp["stiffness"] is None:
        raise ConfigError(file, "actuator.spring.stiffness", "missing: give stiffness or the wire geometry")
    _grids(values["frequency"], file)
    names = [w["name"] for w in values["wings"]]
    if len(set(names)) != len(names):
        raise ConfigError(file, "wings", "wing names must be unique")
    for i, w in enumerate(values["wings"]):
        for k in _TABLE_KEYS if w["form"] == "table" else _PLANFORM_KEYS:
            if w[k] is None:
                raise ConfigError(file, f"wings[{i}].{k}", f"missing required key for a '{w['form']}' wing")


# top-level tables that identify a sweep config (``flapjax config show``, ``detect_kind``)
CONFIG_TABLES = ("wings", "actuator", "drive", "frequency", "air", "aero", "simulation", "meta")
"""Top-level tables that identify a sweep config (``flapjax config show``, :func:`flapjax.config.detect_kind`)."""

KIND = Kind("sweep", SCHEMA, defaults=("zhang2017",), tables=CONFIG_TABLES, check=_check, prepare=_prepare)
"""The ``sweep`` config kind, registered with the one loader (:func:`flapjax.config.load`)."""


def problem_from_config(config: Config) -> Problem:
    """Build the :class:`Problem` of a resolved ``"sweep"`` :class:`~flapjax.config.Config`.

    Arguments:
        config: from :func:`flapjax.config.load` (``"sweep"``), SI units, checked.

    Returns:
        A :class:`Problem`: the wings of Table I (or planforms), the actuator of eqs.
        (10)-(11) with K_s given or from the wire of eq. (45), the aero of eqs. (1)-(3).
    """
    cfg, file = config.values, config.file
    kind = cfg["drive"]["kind"]
    sp = cfg["actuator"]["spring"]
    wire = all(sp[k] is not None for k in _WIRE_KEYS)
    spring = WireSpring(*(sp[k] for k in _WIRE_KEYS)) if wire else Spring(sp["stiffness"])
    m, g = cfg["actuator"]["motor"], cfg["actuator"]["gear"]
    actuator = Actuator(
        Motor(m["resistance"], m["torque_constant"], m["inertia"], m["damping"]),
        Gear(g["ratio"], g["inertia"], g["efficiency"]),
        spring,
        drive=kind,
    )
    fine, paper = _grids(cfg["frequency"], file)
    sim = cfg["simulation"]
    opts = SimOptions(**{k: sim[k] for k in _SIM_KEYS})
    return Problem(
        names=tuple(w["name"] for w in cfg["wings"]),
        wings=stack([_wing(w) for w in cfg["wings"]]),
        actuator=actuator,
        aero=Aero(cfg["air"]["density"], cfg["aero"]["angle_of_attack"]),
        amplitude=cfg["drive"]["amplitude"],
        frequency_hz=fine,
        paper_frequency_hz=paper,
        options=opts,
        resolved=cfg,
        source=file,
    )


_SIM_KEYS = ("method", "harmonics", "quadrature", "model", "cycles", "samples_per_cycle", "rtol", "atol",
             "max_steps", "settle_tol", "initial", "stepping", "steps_per_cycle")


def config_from_dict(raw: dict, file: str | os.PathLike = "<config>") -> Config:
    """A ``"sweep"`` :class:`~flapjax.config.Config` from a raw table taken as the user's file
    (merged over the shipped defaults by the kind's rule, validated, checked)."""
    return load("sweep", table=raw, source=str(file))


def problem_from_dict(raw: dict, file: str | os.PathLike = "<config>") -> Problem:
    """Validate a raw config table (defaults merged unless ``meta.inherit = false``) and build it."""
    return problem_from_config(config_from_dict(raw, file))


def load_problem(path: str | os.PathLike | None = None) -> Problem:
    """Load a resonant-actuator config through :func:`flapjax.config.load` (``"sweep"``;
    default: the shipped ``configs/zhang2017.toml``) and build its :class:`Problem`.

    Raises:
        ConfigError: one line naming the file, the dotted key and the problem.
    """
    return problem_from_config(load("sweep", path))
