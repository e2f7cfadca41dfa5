"""Config kind ``vehicle_design``: a vehicle config (``configs/vehicle_direct.toml`` tables, merged over it)
plus a ``[design]`` table: the vehicle co-design of :class:`~flapjax.design.VehicleDesignProblem`
(direct drive, or ``drive.kind = "fourbar"`` with the link ratios), and/or a ``[sweep]`` of designs.

``flapjax design configs/vehicle_design.toml`` detects this kind by its vehicle tables ([motor],
[gear], [spring], ...) among the design kinds. Bounds are ``[lower, upper]`` in the key's unit;
a variable left out or given as ``[]`` (or the frequency, by default) stays at the vehicle's value.
"""

from __future__ import annotations

import numpy as np

from ...config import ConfigError, Field, Kind, load
from ...vehicle._config import MAX_STEPS_PER_PERIOD
from .._config import PathTable, _check_sweep, sweep_is_active

__all__ = ["VEHICLE_DESIGN_SCHEMA", "VEHICLE_SWEEP_SCHEMA", "KIND", "load_vehicle_design_config"]

VEHICLE_DESIGN_SCHEMA = {
    "objective": Field(str, "min_power", choices=("min_power",), doc="total electrical hover power of both motors"),
    "quick": Field(bool, False, doc="test settings: 4 blade elements, 40 steps, 1 start, 2 x 4 L-BFGS iterations, "
                                    "no random starts, derivative-free baseline of 3 evaluations (a smoke test), no polish or "
                                    "sensitivity check"),
    "starts": Field(int, 1, min=1, max=64, doc="multi-start count (start 0: the sequential design)"),
    "max_step": Field(float, None, positive=True, max=10.0,
                      doc="cap on each L-BFGS step's length in the solver's sine-transformed box coordinates "
                          "(default: none): keeps its trial designs near the last one, whose hover cycle starts "
                          "their Newton (a jump across the box can take minutes to fail)"),
    "seed": Field(int, 0, min=0, doc="seed of the random starts"),
    "start_spread": Field(float, 0.15, positive=True, doc="std of the starts around the base (box coordinates)"),
    "outer": Field(int, 3, min=1, max=100, doc="augmented-Lagrangian multiplier updates"),
    "inner": Field(int, 8, min=1, max=1000, doc="L-BFGS iterations per update"),
    "steps": Field(int, 100, positive=True, max=MAX_STEPS_PER_PERIOD, doc="Tsit5 steps per period of the design model (its base cycle is solved on it too)"),
    "samples": Field(int, 48, min=4, max=100_000, doc="samples per cycle for the stroke and current peaks"),
    "blade_elements": Field(int, 4, min=1, max=200, doc="blade elements per wing of the design model (replaces aero.n_segments)"),
    "random_starts": Field(int, 0, min=0, max=1024, doc="the 'no better start' check: solves from this many random starts"),
    "derivative_free_evaluations": Field(int, 30, min=0, max=100_000,
                                         doc="Nelder-Mead evaluation cap (0: the co-design's wall time / evaluation time)"),
    "check_sensitivities": Field(bool, False, doc="central differences of the re-solved optimum for the sensitivities "
                                                  "of check_parameters (needs a verified polish)"),
    "check_parameters": Field(str, "body_mass", choices=("body_mass", "fixed", "all"),
                              doc="the sensitivities checked: body_mass; fixed (body mass, air density, R_a, K_a); all "
                                  "(every fixed parameter, limit and bound with |elasticity| >= 1e-6; the others are "
                                  "zero by complementarity); ~100 s each"),
    "polish": Field(bool, False, doc="KKT polish of the optimum: Newton on central differences of the exact "
                                     "gradients (polish_hessian; 2n gradient evaluations, then a few per round); an "
                                     "optimum it does not verify makes the co-design not_converged"),
    "polish_hessian": Field(str, "central", choices=("central", "central_damped"),
                            doc="the polish's Newton: central (a chord Newton on the Lagrangian's Hessian and the "
                                "constraint Jacobian by central differences at the AL point, from zero multipliers) or "
                                "central_damped (each function's Hessian by central differences, weighted by the "
                                "current multipliers; exact first derivatives every step; steps damped by a line "
                                "search on the KKT residual)"),
    "polish_steps": Field(int, 12, min=1, max=200, doc="Newton steps per active-set round of the polish"),
    "kkt_tol": Field(float, 1e-9, positive=True, doc="KKT residual the polish must reach to verify (scaled units)"),
    "polish_active": Field(float, 5e-2, positive=True, max=1.0,
                           doc="the polish's first active-set guess: each constraint with a positive multiplier or "
                               "within this of its limit (normalised)"),
    "polish_multipliers": Field(str, "given", choices=("given", "least_squares"),
                                doc="central_damped: each polish round starts from the given multipliers (the AL's) or "
                                    "from the least-squares estimate at its start (for a guessed-active constraint the "
                                    "AL left at a zero multiplier, whose curvature the held Hessian would leave out)"),
    "polish_bound_active": Field(float, 1e-2, positive=True, max=0.5,
                                 doc="the polish's first active-set guess also takes each bound within this (box "
                                     "coordinates) that a diagonally scaled gradient step reaches"),
    "log_weight_bound": Field(float, 3.0, positive=True, doc="box |log w| <= this for the LQR weight groups"),
    "weights": Field(bool, True, doc="the LQR weight groups are variables (false: identity weights)"),
    "weight_redesigns": Field(int, 0, min=0, max=10,
                              doc="after the augmented Lagrangian, re-design the LQR weight groups at its optimum's "
                                  "physical design (the smooth spectral radius minimised over the weight box with the "
                                  "per-wingbeat map held: the LQR alone, multi-start L-BFGS-B) and solve again from "
                                  "there, this many times (fewer where a re-design no longer lowers the radius); with "
                                  "the polish, once more before it (its start). The power does not depend on the "
                                  "weights, so the AL leaves them near their start (flapjax.design.vehicle._redesign); "
                                  "needs weights = true"),
    "variables": {
        "spring_stiffness": Field(list, [4.5e-3, 7.5e-3], unit="N*m/rad", positive=True, allow_empty=True, doc="K_s bounds"),
        "gear_ratio": Field(list, [8.0, 13.0], positive=True, allow_empty=True, doc="N_g bounds"),
        "wing_span": Field(list, [65.0, 85.0], unit="mm", si="m", positive=True, allow_empty=True, doc="wing span bounds"),
        "wing_chord": Field(list, [26.0, 34.0], unit="mm", si="m", positive=True, allow_empty=True, doc="wing chord bounds"),
        "frequency": Field(list, None, unit="Hz", positive=True, allow_empty=True, doc="drive frequency bounds (direct drive; default: given)"),
        "L2_L1": Field(list, None, positive=True, allow_empty=True, doc="four-bar coupler-to-crank ratio bounds (L1 held)"),
        "L3_L1": Field(list, None, positive=True, allow_empty=True, doc="four-bar rocker-to-crank ratio bounds"),
        "L4_L1": Field(list, None, positive=True, allow_empty=True, doc="four-bar ground-to-crank ratio bounds"),
        "hinge_stiffness": Field(list, None, unit="N*m/rad", positive=True, allow_empty=True,
                                 doc="pitch-hinge stiffness bounds ([hinge] enabled)"),
        "hinge_rest_angle": Field(list, None, unit="deg", si="rad", allow_empty=True,
                                  doc="pitch-hinge rest-angle bounds, from the vertical plate ([hinge] enabled; linear)"),
        "hinge_stop_angle": Field(list, None, unit="deg", si="rad", positive=True, allow_empty=True,
                                  doc="pitch-stop angle bounds, from the vertical plate ([hinge] enabled)"),
        "wing_r2": Field(list, None, positive=True, allow_empty=True,
                         doc="r2 bounds of the beta-distribution planform (wing.planform = 'beta'; within [0.4, 0.7])"),
    },
    "constraints": {
        "spectral_radius_max": Field(float, 0.8, positive=True, max=1.0, doc="closed-loop per-wingbeat spectral radius"),
        "stroke_max": Field(float, None, unit="deg", si="rad", positive=True, doc="max |phi| (default: stops.angle)"),
        "voltage_max": Field(float, None, unit="V", positive=True, doc="peak |V| (default: motor.voltage_max)"),
        "current_max": Field(float, None, unit="A", positive=True, doc="peak |i| (default: motor.current_max)"),
        "transmission_angle_min": Field(float, 30.0, unit="deg", si="rad", positive=True, max=89.0,
                                        doc="four-bar: transmission angle in [mu_min, 180 deg - mu_min]"),
        "pitch_margin_min": Field(float, None, unit="deg", si="rad", nonnegative=True, max=45.0,
                                  doc="pitch hinges: max |pitch from the vertical| <= stop angle - this margin over "
                                      "the cycle (default: no such constraint)"),
    },
}
"""The ``[design]`` table of a vehicle co-design."""

_UNITS = (("spring_stiffness", "N*m/rad", None), ("gear_ratio", None, None), ("wing_span", "mm", "m"),
          ("wing_chord", "mm", "m"), ("frequency", "Hz", None), ("hinge_stiffness", "N*m/rad", None),
          ("hinge_rest_angle", "deg", "rad"), ("hinge_stop_angle", "deg", "rad"), ("wing_r2", None, None))

VEHICLE_SWEEP_SCHEMA = {
    "co_design": Field(bool, False, doc="also run the co-design of [design] (false: only the sweep)"),
    "chunk_size": Field(int, 100, min=1, max=100_000, doc="designs per chunk (one file each, sharded over the devices)"),
    "newton_steps": Field(int, 4, min=1, max=50, doc="plain Newton steps per design from its warm start (the nearest "
                                                     "design of an earlier chunk)"),
    "chord_steps": Field(int, 2, min=0, max=50, doc="then Newton steps on the last Newton step's Jacobian (one wingbeat "
                                                    "each; a Newton step costs 17)"),
    "lqr_candidates": Field(int, 16, min=1, max=4096, doc="LQR weight sets tried per design (identity, the sequential "
                                                          "design's, seeded random in the log-weight box); the smallest "
                                                          "spectral radius is reported"),
    "random_samples": Field(int, 0, min=0, max=10_000_000, doc="random designs drawn from [sweep.random] ranges"),
    "seed": Field(int, 0, min=0, doc="seed of the random designs and of the LQR weight candidates"),
    "log_uniform": Field(bool, True, doc="draw the random ranges log-uniformly"),
    "grid": PathTable(default={}, units=_UNITS, doc="product grid: variable = [values] or {start, stop, num, log} "
                                                    "([design.variables] names and units)"),
    "zip": PathTable(default={}, units=_UNITS, doc="one zipped axis of the product: variable = [values]"),
    "random": PathTable(default={}, shape="range", units=_UNITS, doc="random designs: variable = [low, high]"),
}
"""The ``[sweep]`` table of a vehicle design sweep (``designs.csv``: hover power, voltage, rho, feasibility)."""

VARIABLE_NAMES = {"spring_stiffness": "spring.stiffness", "gear_ratio": "gear.ratio", "wing_span": "wing.span",
                  "wing_chord": "wing.chord", "frequency": "drive.frequency", "L2_L1": "fourbar.L2_L1",
                  "L3_L1": "fourbar.L3_L1", "L4_L1": "fourbar.L4_L1", "hinge_stiffness": "hinge.stiffness",
                  "hinge_rest_angle": "hinge.rest_angle", "hinge_stop_angle": "hinge.stop_angle", "wing_r2": "wing.r2"}
"""[design.variables] key -> :data:`flapjax.design.PHYSICAL` name."""


def _schema():
    from ...vehicle._config import vehicle_schema

    s = vehicle_schema()
    s["design"] = VEHICLE_DESIGN_SCHEMA
    s["sweep"] = VEHICLE_SWEEP_SCHEMA
    return s


def _check(values, file):
    from ...vehicle._config import KIND as VEHICLE

    VEHICLE.check(values, file)
    hinged = values["hinge"]["enabled"]
    fourbar = values["drive"]["kind"] == "fourbar"
    if not fourbar and values["drive"]["free_frequency"]:
        raise ConfigError(file, "drive.free_frequency", "the direct-drive co-design takes the frequency as given or as a "
                          "[design.variables] frequency bound; use false")
    for key, b in values["design"]["variables"].items():
        if b is not None and b != [] and (len(b) != 2 or not b[1] > b[0]):
            raise ConfigError(file, f"design.variables.{key}", f"expected [lower, upper] with upper > lower "
                              f"(or [] for not a variable), got {b}")
        if b and not fourbar and key.startswith("L"):
            raise ConfigError(file, f"design.variables.{key}", "link ratios are variables of the four-bar drive "
                              "(drive.kind = 'fourbar')")
        if b and fourbar and key == "frequency":
            raise ConfigError(file, "design.variables.frequency", "the four-bar's frequency is a hover unknown "
                              "(drive.free_frequency); remove the bound")
        if b and key.startswith("hinge_") and not hinged:
            raise ConfigError(file, f"design.variables.{key}", "a variable of the pitch hinge: set [hinge] enabled = "
                              "true (or remove the bound)")
        if b and key == "wing_r2" and values["wing"]["planform"] != "beta":
            raise ConfigError(file, "design.variables.wing_r2", "r2 is a variable of the beta-distribution planform: "
                              "set wing.planform = 'beta' (with wing.beta.r2)")
        if b and key == "wing_r2" and not (0.4 <= b[0] and b[1] <= 0.7):
            raise ConfigError(file, "design.variables.wing_r2", f"the beta planform takes r2 in [0.4, 0.7], got {b}")
        if b and key == "hinge_stop_angle" and not b[1] < np.pi / 2:
            raise ConfigError(file, "design.variables.hinge_stop_angle", "the stops must lie below 90 deg")
    if values["design"]["constraints"]["pitch_margin_min"] is not None and not hinged:
        raise ConfigError(file, "design.constraints.pitch_margin_min", "a margin of the pitch to its stops: set [hinge] "
                          "enabled = true, or remove the key")
    if hinged and sweep_is_active(values["sweep"]):
        raise ConfigError(file, "sweep", "the design sweep takes the prescribed pitch so far: remove [sweep] or set "
                          "[hinge] enabled = false")
    sw = values["sweep"]
    _check_sweep(sw, file)
    for table in ("grid", "zip", "random"):
        for key in sw[table]:
            if not values["design"]["variables"].get(key):
                raise ConfigError(file, f"sweep.{table}.{key}", f"give [design.variables] {key} bounds to sweep it "
                                  "(they set the sweep's box coordinates)")
    if values["design"]["weight_redesigns"] and not values["design"]["weights"]:
        raise ConfigError(file, "design.weight_redesigns", "re-designs the LQR weight groups, which are variables only "
                          "with weights = true; use 0")


def _prepare(defaults, user, file):
    from ...vehicle._config import KIND as VEHICLE

    return VEHICLE.prepare(defaults, user, file)


def _tables():
    from ...vehicle._config import _TABLES

    return tuple(_TABLES) + ("design", "sweep")


KIND = Kind("vehicle_design", _schema, defaults=("vejdani2022", "vehicle_direct"),
            tables=("body", "wing", "aero", "drive", "motor", "gear", "spring", "stops", "fourbar", "waveform",
                    "limit_cycle", "lqr", "recovery", "output", "hinge", "wing_inertia", "design", "sweep"),
            check=_check, prepare=_prepare, design=True)
"""The ``vehicle_design`` config kind (``flapjax design`` runs it)."""


def load_vehicle_design_config(path=None):
    """The resolved vehicle co-design config: ``path`` over ``configs/vehicle_direct.toml`` (SI)."""
    return load("vehicle_design", path)
