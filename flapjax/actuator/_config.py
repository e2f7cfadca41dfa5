"""The resonant-actuator problem as a config describes it: config -> parameter pytrees.

:data:`SCHEMA` documents every key, its unit and default; :func:`load_problem`
reads a TOML file (deep-merged over the shipped ``configs/zhang2017.toml``
unless ``meta.inherit = false``), validates it, converts it to SI and builds the
:class:`Problem` of wings, actuator, air and drive.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ._model import Actuator, Gear, Motor, Spring, System, WireSpring, lump
from ._aero import Aero
from ..config import ConfigError, Field, deep_merge, default_config_path, load_toml, to_si, validate
from ._simulate import SimOptions
from ._wing import PlanformWing, Wing, stack

__all__ = ["SCHEMA", "Problem", "load_problem", "problem_from_dict"]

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
    return np.round(start + step * np.arange(n), 12)


def _wing(w: dict, file, i) -> Wing:
    key = f"wings[{i}]"
    need = _TABLE_KEYS if w["form"] == "table" else _PLANFORM_KEYS
    for k in need:
        if w[k] is None:
            raise ConfigError(file, f"{key}.{k}", f"missing required key for a '{w['form']}' wing")
    offset = w["offset"] or 0.0
    if w["form"] == "table":
        wing = Wing.from_table(
            w["mass"] if w["mass"] is not None else np.nan,
            w["span"],
            offset,
            w["chord"],
            w["r2"],
            w["r3"],
            w["inertia"],
            r1_hat=w["r1"] if w["r1"] is not None else 0.5,
        )
        return wing
    return PlanformWing(w["span"], w["chord"], w["shape_p"], w["shape_q"], w["areal_density"], offset).to_wing()


def problem_from_dict(raw: dict, file: str | os.PathLike = "<config>") -> Problem:
    """Validate a raw config table (defaults merged unless ``meta.inherit = false``) and build it."""
    file = str(file)
    if not isinstance(raw, dict):
        raise ConfigError(file, None, "expected a table")
    meta = raw.get("meta", {})
    inherit = meta.get("inherit", True) if isinstance(meta, dict) else True
    user_spring = raw.get("actuator", {}).get("spring", {}) if isinstance(raw.get("actuator", {}), dict) else {}
    user_spring = user_spring if isinstance(user_spring, dict) else {}
    if inherit is True:
        base = load_toml(default_config_path("zhang2017"))
        if any(k in user_spring for k in _WIRE_KEYS) and "stiffness" not in user_spring:
            base["actuator"]["spring"].pop("stiffness", None)  # the user's wire geometry replaces K_s
        raw = deep_merge(base, raw)
    cfg = validate(raw, SCHEMA, file=file)
    # drive amplitude: the unit depends on the drive kind
    kind = cfg["drive"]["kind"]
    amp_raw = raw.get("drive", {}).get("amplitude", 6.0)
    amplitude = to_si(amp_raw, "V" if kind == "voltage" else "A", None, file=file, key="drive.amplitude")
    cfg["drive"]["amplitude"] = amplitude
    sp = cfg["actuator"]["spring"]
    wire = [sp[k] is not None for k in _WIRE_KEYS]
    if sp["stiffness"] is not None and any(wire):
        raise ConfigError(file, "actuator.spring", "give either stiffness or the wire geometry, not both")
    if any(wire):
        if not all(wire):
            missing = [k for k, g in zip(_WIRE_KEYS, wire) if not g][0]
            raise ConfigError(file, f"actuator.spring.{missing}", "missing: the wire geometry needs youngs_modulus, wire_diameter, coil_diameter and turns")
        spring = WireSpring(*(sp[k] for k in _WIRE_KEYS))
        sp["stiffness"] = float(spring.stiffness_N_m_rad)
    elif sp["stiffness"] is None:
        raise ConfigError(file, "actuator.spring.stiffness", "missing: give stiffness or the wire geometry")
    else:
        spring = Spring(sp["stiffness"])
    m, g = cfg["actuator"]["motor"], cfg["actuator"]["gear"]
    actuator = Actuator(
        Motor(m["resistance"], m["torque_constant"], m["inertia"], m["damping"]),
        Gear(g["ratio"], g["inertia"], g["efficiency"]),
        spring,
        drive=kind,
    )
    fr = cfg["frequency"]
    fine = _grid(fr["start"], fr["stop"], fr["step"], file, "frequency.step" if fr["stop"] > fr["start"] else "frequency.stop")
    paper = _grid(fr["start"], fr["stop"], fr["paper_step"], file, "frequency.paper_step")
    names = [w["name"] for w in cfg["wings"]]
    if len(set(names)) != len(names):
        raise ConfigError(file, "wings", "wing names must be unique")
    wings = stack([_wing(w, file, i) for i, w in enumerate(cfg["wings"])])
    sim = cfg["simulation"]
    opts = SimOptions(
        method=sim["method"],
        harmonics=sim["harmonics"],
        quadrature=sim["quadrature"],
        model=sim["model"],
        cycles=sim["cycles"],
        samples_per_cycle=sim["samples_per_cycle"],
        rtol=sim["rtol"],
        atol=sim["atol"],
        max_steps=sim["max_steps"],
        settle_tol=sim["settle_tol"],
        initial=sim["initial"],
        stepping=sim["stepping"],
        steps_per_cycle=sim["steps_per_cycle"],
    )
    return Problem(
        names=tuple(names),
        wings=wings,
        actuator=actuator,
        aero=Aero(cfg["air"]["density"], cfg["aero"]["angle_of_attack"]),
        amplitude=amplitude,
        frequency_hz=fine,
        paper_frequency_hz=paper,
        options=opts,
        resolved=cfg,
        source=file,
    )


def load_problem(path: str | os.PathLike | None = None) -> Problem:
    """Load a resonant-actuator config (default: the shipped ``configs/zhang2017.toml``).

    Raises:
        ConfigError: one line naming the file, the dotted key and the problem.
    """
    path = Path(path) if path is not None else default_config_path("zhang2017")
    return problem_from_dict(load_toml(path), file=path)
