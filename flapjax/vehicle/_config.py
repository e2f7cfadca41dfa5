"""Config kind ``vehicle``: the hover body tables (``configs/vejdani2022.toml``) plus the drive train,
motor, gear, spring, stops, linkage, waveform, limit-cycle, control and recovery tables
(``configs/vehicle_direct.toml``; ``configs/vehicle_fourbar.toml`` is merged over it).

Every default is written in its key's config unit (``unit``); values are SI inside.
"""

from __future__ import annotations

import dataclasses
import math

from ..config import Config, ConfigError, Field, Kind, deep_merge, load
from ..control._config import _TABLES as _CONTROL
from ..linkage._config import SCHEMA as _LINKAGE

__all__ = ["VEHICLE_SCHEMA", "KIND", "load_config", "vehicle_params_from_config"]


MAX_STEPS_PER_PERIOD = 4000
"""The most Tsit5 steps per period a config may ask for (25 times the shipped 160; a wingbeat's cost grows
linearly with them, and each Newton iteration integrates 17 wingbeats)."""


def _reuse(table: dict, **defaults) -> dict:
    """The fields ``defaults`` names from another kind's ``table``, with these defaults (same unit, checks, doc)."""
    return {k: dataclasses.replace(table[k], default=v) for k, v in defaults.items()}


def _hover_tables():
    from ..hover import SCHEMA

    out = {t: dict(SCHEMA[t]) for t in ("body", "wing", "aero")}
    out["aero"]["model"] = Field(str, "blade", choices=("blade", "lumped"),
                                 doc="blade: Vejdani's blade elements; lumped: Zhang & Deng's quadratic damping "
                                     "and lift (eqs. (3), (5)) of the equivalent rectangular wing")
    out["aero"]["angle_of_attack"] = Field(float, 45.0, unit="deg",
                                           doc="lumped: the constant angle of attack (Zhang & Deng: 45 deg)")
    return out


_TABLES = {
    "drive": {
        "kind": Field(str, "direct", choices=("direct", "fourbar"),
                      doc="drive train: direct (phi = theta_m / N_g, cosine waveform) or fourbar (crank, levels)"),
        "frequency": Field(float, 18.0, unit="Hz", positive=True,
                           doc="drive frequency (given), or the initial guess when free_frequency"),
        "free_frequency": Field(bool, False, doc="solve for the frequency (four-bar: required)"),
    },
    "motor": {
        "resistance": Field(float, 8.8, unit="ohm", positive=True, doc="armature resistance R_a (0620B)"),
        "torque_constant": Field(float, 1.09e-3, unit="N*m/A", positive=True, doc="K_a = back-EMF constant"),
        "inertia": Field(float, 9.5e-10, unit="kg*m**2", nonnegative=True, doc="rotor inertia J_m"),
        "damping": Field(float, 9.74e-9, unit="N*m*s/rad", nonnegative=True, doc="viscous damping B_m"),
        "voltage_max": Field(float, 6.0, unit="V", positive=True,
                             doc="voltage limit: hover above it is cannot_hover; the controller clips to it"),
        "current_max": Field(float, 1.0, unit="A", positive=True, doc="current rating (reported against)"),
        "friction": Field(float, 0.0, unit="N*m", nonnegative=True, doc="Coulomb friction torque on the shaft"),
        "friction_speed": Field(float, 10.0, unit="rad/s", positive=True, doc="tanh smoothing speed of friction"),
        "inductance": Field(float, 0.0, unit="H", nonnegative=True,
                            doc="armature inductance (must be 0: the limit cycle is without it)"),
    },
    "gear": {
        "ratio": Field(float, 10.0, positive=True, doc="N_g, motor turns per output turn (Zhang & Deng)"),
        "inertia": Field(float, 5e-9, unit="kg*m**2", nonnegative=True, doc="gear inertia J_g"),
        "efficiency": Field(float, 0.8, positive=True, max=1.0, doc="gear efficiency eta_g"),
    },
    "spring": {
        "stiffness": Field(float, 5.83e-3, unit="N*m/rad", nonnegative=True, doc="torsion spring K_s on the stroke"),
        "rest_angle": Field(float, 0.0, unit="deg", si="rad", min=-math.pi, max=math.pi,
                            doc="spring rest stroke angle, within [-180, 180] deg"),
    },
    "stops": {
        "angle": Field(float, 85.0, unit="deg", si="rad", positive=True, below=math.pi,
                       doc="stroke stops at +-angle, within (0, 180) deg"),
        "stiffness": Field(float, 0.05, unit="N*m/rad", nonnegative=True, doc="contact stiffness (0: none)"),
        "width": Field(float, 1.0, unit="deg", si="rad", positive=True, below=math.pi,
                       doc="smoothing width of the contact"),
    },
    "fourbar": _reuse(_LINKAGE["linkage"], L1=5.0, L2=29.479, L3=6.8775, L4=30.0, gear_ratio=1.5),  # optimised, mm
    "waveform": {
        "amplitude": Field(float, 6.0, unit="V", doc="cosine: voltage amplitude A (initial, or held with free frequency)"),
        "bias": Field(float, 0.0, unit="V", doc="cosine: voltage bias (initial guess)"),
        "split_cycle": Field(float, 0.5, min=0.1, max=0.9, doc="split-cycle sigma (held mean)"),
        "level_mean": Field(float, 3.5, unit="V", doc="levels: mean level (V_d + V_u) / 2 (initial guess)"),
        "level_split": Field(float, 1.0, unit="V", doc="levels: V_d - V_u (held)"),
        "level_width": Field(float, 0.02, positive=True, max=0.5, doc="levels: tanh switch width / period"),
        "level_count": Field(int, 2, choices=(2, 4, 6, 8, 10, 12),
                             doc="levels: voltage levels per motor and wingbeat (half per stroke; hover uses one per half)"),
        "pitch_width": Field(float, 20.0, unit="rad/s", positive=True,
                             doc="passive pitch switch width w in tanh(phi_dot / w) (~0.14 of the peak stroke rate)"),
        "steps": Field(int, 160, positive=True, max=MAX_STEPS_PER_PERIOD,
                       doc="Tsit5 steps per period (a run's time grows with it)"),
        "settle": Field(int, 30, positive=True, max=1000, doc="clamped periods for the initial guess"),
    },
    "limit_cycle": {
        "max_iterations": Field(int, 40, positive=True, max=1000, doc="Newton iterations"),
        "tolerance": Field(float, 1e-11, positive=True, doc="Newton rtol = atol on the scaled residual"),
    },
    "lqr": {
        "design": Field(bool, True, doc="optimise the LQR weights (else identity weights)"),
        **_reuse(_CONTROL["optimiser"], method="adam", screen=256, max_iterations=100, starts=4, steps=100, rounds=5,
                 learning_rate=0.1, seed=0),
        "log_weight_bound": Field(float, 3.0, positive=True, doc="box |log q|, |log r| <= this"),
        "period_input": Field(bool, False, doc="the waveform period is one more per-wingbeat input (T_k = T - K_T dy)"),
        "period_change_max": Field(float, 0.2, positive=True, max=0.5,
                                   doc="|T_k / T - 1| <= this in the closed loop (with period_input)"),
        "log_weights": Field(list, [], allow_empty=True,
                             doc="given log-weights of the scaled system, log q (one per state) then log r (one per "
                                 "input, the period last with period_input): their gain, no design ([]: designed)"),
        "tune_evaluations": Field(int, 0, nonnegative=True, max=100_000,
                                  doc="Nelder-Mead evaluations tuning the weights on the nonlinear recoveries' settle "
                                      "time, from the designed or given ones (0: no tuning; each one closed-loop run)"),
        "tune_bound": Field(float, 2.0, positive=True, doc="the tuning's box on each group's log-weight offset"),
        "tune_wingbeats": Field(int, 30, positive=True, max=10_000, doc="wingbeats per tuning run"),
    },
    "recovery": {
        "wingbeats": Field(int, 40, positive=True, max=10_000, doc="closed-loop wingbeats per perturbation"),
        "pitch": Field(float, 5.0, unit="deg", si="rad", min=-math.pi / 2, max=math.pi / 2,
                       doc="nose-down pitch perturbation, within [-90, 90] deg"),
        "roll": Field(float, 5.0, unit="deg", si="rad", min=-math.pi / 2, max=math.pi / 2,
                      doc="roll perturbation, within [-90, 90] deg"),
        "altitude": Field(float, 10.0, unit="mm", si="m", min=-1.0, max=1.0, doc="altitude offset, within +-1 m"),
    },
    "output": {
        "samples": Field(int, 400, positive=True, max=100_000, doc="plot samples per wingbeat"),
    },
    "hinge": {
        "enabled": Field(bool, False, doc="the wings pitch on compliant hinges (else the prescribed passive pitch "
                                          "law of waveform.pitch_width)"),
        "stiffness": Field(float, 1.0e-3, unit="N*m/rad", positive=True,
                           doc="torsional stiffness k on the pitch from the vertical plate"),
        "damping": Field(float, 1.0e-7, unit="N*m*s/rad", nonnegative=True, doc="viscous damping of the hinge"),
        "rest_angle": Field(float, 0.0, unit="deg", si="rad", min=-math.pi / 2, max=math.pi / 2,
                            doc="the spring's rest pitch from the vertical plate, within [-90, 90] deg"),
        "stop_angle": Field(float, 70.0, unit="deg", si="rad", positive=True, below=math.pi / 2,
                            doc="pitch stops at +-stop_angle from the vertical plate, within (0, 90) deg"),
        "stop_stiffness": Field(float, 0.2, unit="N*m/rad", nonnegative=True, doc="contact stiffness (0: none)"),
        "stop_width": Field(float, 2.0, unit="deg", si="rad", positive=True, below=math.pi / 2,
                            doc="smoothing width of the contact"),
    },
    "wing_inertia": {
        "center_of_mass": Field(list, [], unit="mm", si="m", nonnegative=True, allow_empty=True,
                                doc="with a hinge: [r_c, x_c], the wing's centre of mass along the span from the "
                                    "stroke hinge and behind the pitch axis ([]: a uniform plate of wing.mass)"),
        "inertia": Field(list, [], unit="g*mm**2", si="kg*m**2", allow_empty=True,
                         doc="with a hinge: [I_xx, I_yy, I_zz, I_xy, I_xz, I_yz] about the centre of mass, plate "
                             "frame (x to the leading edge, y along the span, z normal; []: the uniform plate)"),
    },
}


def vehicle_schema() -> dict:
    """The hover body tables plus the vehicle tables."""
    s = _hover_tables()
    s.update(_TABLES)
    return s


VEHICLE_SCHEMA = vehicle_schema
"""The ``vehicle`` kind's schema (a callable: the hover tables are imported on first use)."""


def _prepare(defaults: dict, user: dict, file) -> dict:
    """vejdani2022 and vehicle_direct with the hover-only keys of the shipped files dropped (vejdani2022's
    [limit_cycle] and [output] are the hover study's), then the user file (validated in full)."""
    schema = vehicle_schema()
    shipped = {t: {k: v for k, v in tab.items() if k in schema[t]} for t, tab in defaults.items() if t in schema}
    return deep_merge(shipped, user)


def _check(values: dict, file) -> None:
    from ..hover._config import check_wing_and_law

    check_wing_and_law(values, file)
    if values["aero"]["model"] == "lumped" and values["aero"]["lift_law"] != "vejdani":
        raise ConfigError(file, "aero.lift_law", 'applies to aero.model = "blade"; the lumped model has Zhang & '
                                                 "Deng's coefficients (aero.angle_of_attack)")
    if len(values["body"]["inertia"]) != 3:
        raise ConfigError(file, "body.inertia", f"expected 3 values, got {len(values['body']['inertia'])}")
    if values["drive"]["kind"] == "fourbar" and not values["drive"]["free_frequency"]:
        raise ConfigError(file, "drive.free_frequency", "the four-bar's lift is set by its frequency: must be true")
    if values["motor"]["inductance"] != 0.0:
        raise ConfigError(file, "motor.inductance", "the hovering limit cycle is implemented without inductance: use 0")
    _check_hinge(values, file)
    lw = values["lqr"]["log_weights"]
    if lw:
        wf = values["waveform"]
        n_u = 2 * (int(wf["level_count"]) + 1) if values["drive"]["kind"] == "fourbar" else 6
        n = (20 if values["hinge"]["enabled"] else 16) + n_u + (1 if values["lqr"]["period_input"] else 0)
        if len(lw) != n or not all(isinstance(v, (int, float)) and abs(v) < 50 for v in lw):
            raise ConfigError(file, "lqr.log_weights", f"expected {n} numbers within +-50 (one per state, then one per "
                                                      f"input), got {len(lw)}")


def _check_hinge(values: dict, file) -> None:
    """The hinge applies to blade elements; the wing's mass properties are a physical rigid body."""
    wi, w = values["wing_inertia"], values["wing"]
    if not values["hinge"]["enabled"]:
        return
    if values["aero"]["model"] != "blade":
        raise ConfigError(file, "hinge.enabled", 'a pitch hinge needs aero.model = "blade"')
    if values["drive"]["kind"] != "direct":
        raise ConfigError(file, "hinge.enabled", 'a pitch hinge is modelled with drive.kind = "direct" so far')
    if (wi["center_of_mass"] == []) != (wi["inertia"] == []):
        raise ConfigError(file, "wing_inertia", "give center_of_mass and inertia together, or neither")
    if wi["center_of_mass"]:
        if len(wi["center_of_mass"]) != 2:
            raise ConfigError(file, "wing_inertia.center_of_mass", "expected [r_c, x_c]")
        r, x = wi["center_of_mass"]
        if not (0.0 < r < w["length"] and 0.0 <= x < w["chord"]):
            raise ConfigError(file, "wing_inertia.center_of_mass", "must lie on the wing: 0 < r_c < wing.length and "
                                                                   "0 <= x_c < wing.chord")
        if len(wi["inertia"]) != 6:
            raise ConfigError(file, "wing_inertia.inertia", "expected [I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]")
        import numpy as np

        I = _inertia_tensor(wi["inertia"])
        ev = np.linalg.eigvalsh(I)
        if ev[0] <= 0 or 2 * ev.max() > ev.sum() * (1 + 1e-12):
            raise ConfigError(file, "wing_inertia.inertia", "not a rigid body's inertia: the principal moments must be "
                                                            "positive and each at most the sum of the other two")


def _inertia_tensor(v):
    import numpy as np

    xx, yy, zz, xy, xz, yz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


KIND = Kind("vehicle", vehicle_schema, defaults=("vejdani2022", "vehicle_direct"),
            tables=tuple(_TABLES), check=_check, prepare=_prepare)
"""The ``vehicle`` config kind, registered with the one loader."""


def load_config(path=None) -> Config:
    """The resolved vehicle config: ``path`` over ``configs/vehicle_direct.toml`` over vejdani2022's body."""
    return load("vehicle", path)


def vehicle_params_from_config(cfg):
    """:class:`flapjax.vehicle.VehicleParams` of a resolved vehicle config (a Config or its values)."""
    from ..actuator import Aero, Gear, Motor
    from ..hover import params_from_config
    from ..hover._config import hinge_from_config
    from ..linkage import make_linkage
    from ..flight._drive import Direct, Drive, FourBar
    from ..flight._model import VehicleParams

    c = getattr(cfg, "values", cfg)
    body = params_from_config(Config("hover", c, "<vehicle>"))
    m, g, sp, st, lk, wf = c["motor"], c["gear"], c["spring"], c["stops"], c["fourbar"], c["waveform"]
    fourbar = c["drive"]["kind"] == "fourbar"
    tr = FourBar(make_linkage(lk["L1"], lk["L2"], lk["L3"], lk["L4"], lk["gear_ratio"])) if fourbar else Direct()
    drive = Drive(motor=Motor(m["resistance"], m["torque_constant"], m["inertia"], m["damping"]),
                  gear=Gear(g["ratio"], g["inertia"], g["efficiency"]), transmission=tr,
                  spring_N_m_rad=sp["stiffness"], spring_rest_rad=sp["rest_angle"], friction_N_m=m["friction"],
                  friction_speed_rad_s=m["friction_speed"], inductance_H=m["inductance"],
                  stop_angle_rad=st["angle"], stop_stiffness_N_m_rad=st["stiffness"], stop_width_rad=st["width"])
    lumped = c["aero"]["model"] == "lumped"
    hinge, plate = hinge_from_config(c)  # the hover kind's reading of the same tables
    return VehicleParams(body=body, drive=drive, hinge=hinge, wing_inertia=plate, pitch_width_rad_s=wf["pitch_width"], level_width=wf["level_width"],
                         waveform="levels" if fourbar else "cosine", level_count=wf["level_count"],
                         aero=c["aero"]["model"],
                         lumped_wing=lumped_wing(c["wing"]) if lumped else None,
                         lumped_air=Aero(c["aero"]["air_density"], c["aero"]["angle_of_attack"]))


def lumped_wing(wing: dict):
    """The Table-I-form wing of the hover body's rod wing (a resolved ``[wing]`` table, SI): r̂2 = 1/sqrt(3),
    r̂3 = (1/4)^(1/3) of a rectangle, areal density m / (S c), so J_w = m S^2 / 3 as the rod's. Another
    ``wing.planform`` gives its own radius moments (:func:`flapjax.flight.radius_moments`) to the
    aerodynamics, and the areal density m / (3 S c r̂2²) keeps the rod's J_w = m S^2 / 3."""
    from ..actuator import Wing

    S, c, m = wing["length"], wing["chord"], wing["mass"]
    if wing["planform"] == "rectangle":
        return Wing(S, c, 3.0 ** -0.5, 0.25 ** (1.0 / 3.0), m / (S * c), mass_kg=m)
    from ..hover._config import planform_from_config

    r1, r2, r3 = (float(x) for x in planform_from_config(wing).moments())
    return Wing(S, c, r2, r3, m / (3.0 * S * c * r2**2), r1_hat=r1, mass_kg=m)
