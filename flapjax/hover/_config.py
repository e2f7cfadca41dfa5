"""Config kind ``hover``: the schema of the hover model (``configs/vejdani2022.toml``), its checks, and
config -> :class:`HoverParams`.

Every default is written in its key's config unit (``unit``), as a value in a file would be.
"""

from __future__ import annotations

import numpy as np

from pathlib import Path

import math

from ..config import Config, ConfigError, Field, Kind, load
from ..flight._aero import LAWS, MovingCentreOfPressure, QuarterChord, RotationalDamping, TableError, validate_table
from ..flight._body import HoverParams
from ..flight._planform import PLANFORMS, PlanformError, validate_chord_table

__all__ = ["SCHEMA", "HINGE_TABLES", "hover_schema", "KIND", "check_config", "check_wing_and_law", "load_config",
           "params_from_config", "model_from_config", "hinge_from_config", "lift_law_from_config",
           "planform_from_config"]

SCHEMA = {
    "body": {
        "mass": Field(float, 8.7e-3, unit="kg", positive=True, doc="body mass m_b (Table 1)"),
        "inertia": Field(list, [20e-6, 5e-6, 20e-6], unit="kg*m**2", positive=True,
                         doc="principal inertia about body x, y, z (Table 1)"),
    },
    "wing": {
        "length": Field(float, 0.075, unit="m", positive=True, doc="wing length S (Table 1)"),
        "chord": Field(float, 0.03, unit="m", positive=True, doc="wing chord c (Table 1); the mean chord, area / length, of a non-rectangular `wing.planform`"),
        "stroke_amplitude": Field(float, 1.2217304763960306, unit="rad", positive=True, max=1.5707963267948966,
                                  doc="phi0, half the flapping range (Table 1: 70 deg)"),
        "pitch": Field(float, 0.7853981633974483, unit="rad", positive=True, max=1.5707963267948966,
                       doc="passive pitch |theta_w| (Sec. 3: 45 deg)"),
        "mass": Field(float, 0.2e-3, unit="kg", nonnegative=True, doc="mass of one wing (rod along the span)"),
        "hinge_offset": Field(float, 0.005, unit="m", nonnegative=True, doc="lateral hinge offset"),
        "hinge_height": Field(float, 0.010, unit="m", doc="hinge height above the body CoM"),
        "pitch_smoothing": Field(float, 0.0, unit="s", nonnegative=True, doc="tanh width of pitch reversal"),
        "planform": Field(str, "rectangle", choices=tuple(PLANFORMS),
                          doc="chord along the span, scaled to the mean chord `wing.chord`: rectangle, beta "
                              "(Ellington's beta-distribution, `wing.beta`) or table (`wing.table`)"),
        "beta": {
            "r2": Field(float, None, min=0.4, max=0.7,
                        doc="beta planform: r̂2, radius of the second moment of area / span (Ellington 1984); "
                            "required with `wing.planform = \"beta\"`"),
        },
        "table": {
            "radius": Field(list, None, min=0.0, max=1.0,
                            doc="table planform: radii / span of the rows, increasing from 0 (hinge) to 1 (tip)"),
            "chord": Field(list, None, nonnegative=True,
                           doc="table planform: relative chords at those radii (linear between; scaled to the "
                               "mean `wing.chord`)"),
        },
    },
    "aero": {
        "air_density": Field(float, 1.2, unit="kg/m**3", positive=True, doc="rho (Table 1)"),
        "n_segments": Field(int, 10, positive=True, max=200, doc="blade elements per wing (Sec. 3.1)"),
        "gravity": Field(float, 9.81, unit="m/s**2", nonnegative=True, doc="gravitational acceleration"),
        "lift_law": Field(str, "vejdani", choices=tuple(LAWS),
                          doc="blade-element coefficient law, its constants in the table of its name"),
        "vejdani": {
            "amplitude": Field(float, 1.75, positive=True, doc="vejdani: A of C_L = A sin 2a, C_D = A (1 - cos 2a) "
                                                               "(Sec. 3.1)"),
        },
        "dickinson1999": {
            "lift_offset": Field(float, 0.225, doc="dickinson1999: l0 of C_L = l0 + l1 sin(k_L a - phi_L)"),
            "lift_amplitude": Field(float, 1.58, doc="dickinson1999: l1"),
            "lift_rate": Field(float, 2.13, positive=True, doc="dickinson1999: k_L"),
            "lift_phase": Field(float, 7.20, unit="deg", si="rad", min=-math.pi, max=math.pi,
                                doc="dickinson1999: phi_L, within [-180, 180] deg"),
            "drag_offset": Field(float, 1.92, doc="dickinson1999: d0 of C_D = d0 - d1 cos(k_D a - phi_D)"),
            "drag_amplitude": Field(float, 1.55, doc="dickinson1999: d1"),
            "drag_rate": Field(float, 2.04, positive=True, doc="dickinson1999: k_D"),
            "drag_phase": Field(float, 9.82, unit="deg", si="rad", min=-math.pi, max=math.pi,
                                doc="dickinson1999: phi_D, within [-180, 180] deg"),
        },
        "sin2a": {
            "lift_amplitude": Field(float, 1.2, doc="sin2a: A_L of C_L = A_L sin 2a (Wang, Birch & Dickinson 2004)"),
            "drag_offset": Field(float, 0.4, nonnegative=True, doc="sin2a: C_D0 of C_D = C_D0 + A_D (1 - cos 2a)"),
            "drag_amplitude": Field(float, 1.0, nonnegative=True, doc="sin2a: A_D"),
        },
        "centre_of_pressure": Field(str, "quarter_chord", choices=("quarter_chord", "moving"),
                                    doc="with pitch hinges: where each element's force acts, the quarter chord or "
                                        "Dickinson et al. 1999's moving centre of pressure (`aero.moving`)"),
        "moving": {
            "offset": Field(float, 0.05, min=0.0, max=1.0,
                            doc="moving centre of pressure: x_cp / c = offset + slope alpha / pi behind the leading edge"),
            "slope": Field(float, 0.82, min=0.0, max=2.0, doc="moving centre of pressure: slope"),
            "width": Field(float, 0.05, unit="rad", positive=True, max=0.5,
                           doc="moving centre of pressure: tanh blend width around alpha = 90 deg"),
        },
        "rotational_damping": Field(float, 0.0, nonnegative=True, max=100.0,
                                    doc="with pitch hinges: C_rd of the plate's rotational damping (Whitney & Wood "
                                        "2010 use 5; 0: none)"),
        "table": {
            "alpha": Field(list, None, unit="deg", si="rad", min=0.0, max=math.pi,
                           doc="table law: angles of attack of the rows, increasing from 0 to 90 or 180 deg"),
            "lift": Field(list, None, doc="table law: C_L at those angles (natural cubic spline between)"),
            "drag": Field(list, None, doc="table law: C_D at those angles (natural cubic spline between)"),
        },
    },
    "limit_cycle": {
        "objective": Field(str, "feasibility", choices=("feasibility", "min_power", "min_frequency"),
                           doc="limit-cycle objective"),
        "period_guess": Field(float, 0.0547, unit="s", positive=True, doc="initial wingbeat period"),
        "downstroke_fraction": Field(float, 0.5, min=0.05, max=0.95, doc="t_D / T (held or optimised)"),
        "upstroke_bias": Field(float, 0.5, min=0.05, max=0.95, doc="t_3 / (t_3 + t_4) (held or optimised)"),
        "downstroke_bias_guess": Field(float, 0.5, min=0.05, max=0.95, doc="t_1 / (t_1 + t_2), initial"),
        "fraction_bounds": Field(list, [0.35, 0.65], min=0.05, max=0.95, doc="box for optimised fractions"),
        "segments_per_interval": Field(int, 1, positive=True, max=100, doc="shooting segments per sub-interval (M = 6 k)"),
        "steps": Field(int, 12, positive=True, max=2000, doc="Tsit5 steps per shooting segment"),
        "max_iterations": Field(int, 40, positive=True, max=1000, doc="Newton iterations"),
        "outer_iterations": Field(int, 8, nonnegative=True, max=10_000,
                                  doc="L-BFGS iterations of min_power / min_frequency (flapjax.optimize)"),
    },
    "output": {
        "points_per_interval": Field(int, 40, positive=True, max=10_000, doc="plot samples per kinematic sub-interval"),
    },
}
"""The tables of ``configs/vejdani2022.toml`` (Vejdani et al. Table 1); the ``hover`` kind's schema adds the
pitch hinges' (:func:`hover_schema`). The control kind takes these tables alone (it flies the prescribed pitch)."""

HINGE_TABLES = ("hinge", "wing_inertia")
"""The pitch hinges' tables of the ``hover`` kind: the ``vehicle`` kind's ``[hinge]`` and ``[wing_inertia]``."""


def hover_schema() -> dict:
    """The ``hover`` kind's schema: :data:`SCHEMA` with the pitch hinges' tables after ``[aero]``.

    ``[hinge]`` (enabled, stiffness, damping, rest_angle, stop_angle, stop_stiffness, stop_width) and
    ``[wing_inertia]`` (center_of_mass, inertia) are the ``vehicle`` kind's fields (one definition,
    :mod:`flapjax.vehicle._config`, with their units and checks); only the doc of ``hinge.enabled`` names the
    hover's prescribed pitch. ``enabled = false`` (the default) keeps the prescribed pitch.
    """
    import dataclasses

    from ..vehicle._config import _TABLES

    hinge = dict(_TABLES["hinge"])
    hinge["enabled"] = dataclasses.replace(
        hinge["enabled"], doc="the wings pitch on compliant hinges, the stroke still prescribed (else the prescribed "
                              "pitch wing.pitch, switched at the stroke reversals)")
    out = {}
    for name, table in SCHEMA.items():
        out[name] = table
        if name == "aero":
            out.update(hinge=hinge, wing_inertia=_TABLES["wing_inertia"])
    return out


def check_wing_and_law(values: dict, file=None) -> None:
    """The planform's and the coefficient law's keys of a validated config (``[wing]``, ``[aero]``): each
    sub-table given only with its choice, the choice's required keys given, the tables consistent
    (raises :class:`ConfigError` naming the key)."""
    w, a = values["wing"], values["aero"]
    if w["planform"] == "beta" and w["beta"]["r2"] is None:
        raise ConfigError(file, "wing.beta.r2", 'required with wing.planform = "beta"')
    if w["planform"] != "beta" and w["beta"]["r2"] is not None:
        raise ConfigError(file, "wing.beta.r2", f'used only with wing.planform = "beta", not {w["planform"]!r}')
    _check_table(w["table"], ("radius", "chord"), w["planform"] == "table", "wing.table", 'wing.planform = "table"',
                 validate_chord_table, PlanformError, file)
    _check_table(a["table"], ("alpha", "lift", "drag"), a["lift_law"] == "table", "aero.table",
                 'aero.lift_law = "table"', validate_table, TableError, file)
    hinged = bool(values.get("hinge", {}).get("enabled", False))
    for key in ("centre_of_pressure", "rotational_damping"):
        if a[key] != SCHEMA["aero"][key].default and not hinged:
            raise ConfigError(file, f"aero.{key}", "applies to wings on pitch hinges: set [hinge] enabled = true")
    changed = [k for k, v in a["moving"].items() if v != SCHEMA["aero"]["moving"][k].default]
    if a["centre_of_pressure"] != "moving" and changed:
        raise ConfigError(file, f"aero.moving.{changed[0]}", 'used only with aero.centre_of_pressure = "moving"')


def _check_table(table, keys, chosen, prefix, choice, validate, error, file):
    given = [k for k in keys if table[k] is not None]
    if not chosen:
        if given:
            raise ConfigError(file, f"{prefix}.{given[0]}", f"used only with {choice}")
        return
    for k in keys:
        if table[k] is None:
            raise ConfigError(file, f"{prefix}.{k}", f"required with {choice}")
    try:
        validate(*(table[k] for k in keys))
    except error as e:
        raise ConfigError(file, f"{prefix}.{e.field}", e.problem)


def hinge_from_config(values: dict):
    """The pitch hinge and the wing plate of a resolved config's ``[hinge]``, ``[wing_inertia]`` and
    ``[wing]`` tables (SI).

    Returns:
        ``(None, None)`` with the hinge disabled; else ``(Hinge, WingInertia or None)``, ``None`` where
        ``[wing_inertia]`` is empty: the flight model then takes the uniform plate of ``wing.mass``, length
        and chord (:attr:`flapjax.flight.VehicleParams.plate`).
    """
    from ..flight._hinge import Hinge, WingInertia
    from ..vehicle._config import _inertia_tensor

    h, wi = values["hinge"], values["wing_inertia"]
    if not h["enabled"]:
        return None, None
    hinge = Hinge(h["stiffness"], h["damping"], h["rest_angle"], h["stop_angle"], h["stop_stiffness"], h["stop_width"])
    plate = None
    if wi["center_of_mass"]:
        plate = WingInertia(values["wing"]["mass"], tuple(wi["center_of_mass"]), _inertia_tensor(wi["inertia"]))
    return hinge, plate


def _check_hinge(values: dict, file) -> None:
    """The vehicle kind's checks of ``[hinge]`` and ``[wing_inertia]`` (:mod:`flapjax.vehicle._config`: the wing's
    mass properties a rigid body on the wing, centre of mass and inertia given together), on the hover's
    blade elements along its prescribed stroke (no drive train: the vehicle's drive-train rules hold trivially)."""
    from ..vehicle._config import _check_hinge as vehicle_check

    vehicle_check(dict(values, aero=dict(values["aero"], model="blade"), drive={"kind": "direct"}), file)


def check_config(values: dict, file=None) -> None:
    """Combination checks of a validated hover config (raises :class:`ConfigError`)."""
    check_wing_and_law(values, file)
    if "hinge" in values:  # (the control kind takes the hover tables without the hinges')
        _check_hinge(values, file)
    if len(values["body"]["inertia"]) != 3:
        raise ConfigError(file, "body.inertia", f"expected 3 values, got {len(values['body']['inertia'])}")
    fb = values["limit_cycle"]["fraction_bounds"]
    if len(fb) != 2 or not fb[0] < fb[1]:
        raise ConfigError(file, "limit_cycle.fraction_bounds", f"expected [low, high] with low < high, got {fb}")


KIND = Kind("hover", hover_schema, defaults=("vejdani2022",), tables=tuple(SCHEMA) + HINGE_TABLES, check=check_config)
"""The ``hover`` config kind, registered with the one loader."""


def load_config(path: str | Path | None = None) -> Config:
    """The resolved hover config: ``path`` merged over the shipped ``vejdani2022.toml``, in SI.

    Arguments:
        path: a user TOML (``None``: the shipped defaults alone).

    Returns:
        a :class:`flapjax.config.Config` of kind ``"hover"``.
    """
    return load("hover", path)


def shape_guess(limit_cycle: dict) -> np.ndarray:
    """The initial shape (T, delta, bd, bu, dbd, dbu) of a resolved ``[limit_cycle]`` table
    (symmetric wings: no right-minus-left biases)."""
    lc = limit_cycle
    return np.array([lc["period_guess"], lc["downstroke_fraction"], lc["downstroke_bias_guess"], lc["upstroke_bias"],
                     0.0, 0.0])


def lift_law_from_config(aero: dict):
    """The coefficient law (:mod:`flapjax.flight` laws) of a resolved ``[aero]`` table: ``lift_law`` names
    it, the table of that name holds its constants (SI)."""
    name = aero["lift_law"]
    return LAWS[name](**aero[name])


def planform_from_config(wing: dict):
    """The planform (:mod:`flapjax.flight` planforms) of a resolved ``[wing]`` table."""
    name = wing["planform"]
    if name == "beta":
        return PLANFORMS[name](wing["beta"]["r2"])
    if name == "table":
        return PLANFORMS[name](wing["table"]["radius"], wing["table"]["chord"])
    return PLANFORMS[name]()


def params_from_config(cfg) -> HoverParams:
    """Build :class:`HoverParams` from a validated config (a :class:`Config` or its values dict), its
    coefficient law and planform included."""
    cfg = cfg.values if isinstance(cfg, Config) else cfg
    b, w, a = cfg["body"], cfg["wing"], cfg["aero"]
    return HoverParams(
        body_mass=b["mass"], body_inertia=tuple(b["inertia"]), wing_length=w["length"], wing_chord=w["chord"],
        wing_mass=w["mass"], hinge_offset=w["hinge_offset"], hinge_height=w["hinge_height"],
        stroke_amplitude=w["stroke_amplitude"], wing_pitch=w["pitch"], air_density=a["air_density"],
        gravity=a["gravity"], n_segments=int(a["n_segments"]), pitch_smoothing=float(w["pitch_smoothing"]),
        lift_law=lift_law_from_config(a), planform=planform_from_config(w),
        centre_of_pressure=(MovingCentreOfPressure(**a["moving"]) if a["centre_of_pressure"] == "moving"
                            else QuarterChord()),
        rotational_damping=RotationalDamping(a["rotational_damping"]) if a["rotational_damping"] > 0 else None,
    )


def model_from_config(cfg):
    """The hover model of a validated config: its :class:`HoverParams` (:func:`params_from_config`), the wings'
    pitch prescribed; with ``[hinge] enabled``, the flight model's kinematic drive with the wings pitching on
    their hinges, ``VehicleParams(body, Kinematic(), hinge, wing_inertia)`` (:func:`hinge_from_config`; the
    state grows from 12 to 16, :func:`flapjax.hover.n_states`)."""
    from ..flight._drive import Kinematic
    from ..flight._model import VehicleParams

    values = cfg.values if isinstance(cfg, Config) else cfg
    body = params_from_config(values)
    hinge, plate = hinge_from_config(values)
    if hinge is None:
        return body
    return VehicleParams(body=body, drive=Kinematic(), hinge=hinge, wing_inertia=plate)
