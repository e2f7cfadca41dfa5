"""The ``linkage`` config kind: schema, combination checks, and config -> parameters.

Keys hold the unit their name says; angles are given in degrees and held in radians
(``unit="deg", si="rad"``), lengths in mm and held in metres.
"""

from __future__ import annotations

import math

from ..config import Config, ConfigError, Field, Kind, load
from ._design import LinkageDesign, make_design, max_feasible_stroke
from ._kinematics import Linkage, check_linkage, make_linkage

__all__ = ["SCHEMA", "KIND", "load_config", "initial_linkage", "design_problem"]

SCHEMA = {
    "linkage": {
        "L1": Field(float, 5.0, unit="mm", si="m", positive=True, doc="crank length"),
        "L2": Field(float, 20.0, unit="mm", si="m", positive=True, doc="coupler length"),
        "L3": Field(float, 6.91, unit="mm", si="m", positive=True, doc="rocker / wing gear arm"),
        "L4": Field(float, 21.0, unit="mm", si="m", positive=True, doc="ground link"),
        "gear_ratio": Field(float, 1.5, positive=True, doc="wing angle per rocker angle"),
    },
    "design": {
        "stroke": Field(float, 140.0, unit="deg", si="rad", positive=True, max=2 * math.pi,
                        doc="wing stroke 2 phi0 (equality)"),
        "transmission_min": Field(float, 30.0, unit="deg", si="rad", positive=True, max=math.pi / 2,
                                  doc="smallest transmission angle mu_min"),
        "ratio_min": Field(float, 1.2, positive=True, doc="lower bound on L2/L1, L3/L1, L4/L1 (> 1)"),
        "ratio_max": Field(float, 6.0, positive=True, doc="upper bound on L2/L1, L3/L1, L4/L1"),
        "free_gear_ratio": Field(bool, False, doc="gear ratio is a design variable"),
        "gear_ratio_min": Field(float, 1.0, positive=True, doc="lower bound on a free gear ratio"),
        "gear_ratio_max": Field(float, 3.0, positive=True, doc="upper bound on a free gear ratio"),
        "starts": Field(int, 8, min=1, max=1024, doc="multi-start count"),
        "seed": Field(int, 0, nonnegative=True, doc="seed of the starting points"),
        "quadrature_nodes": Field(int, 64, min=8, max=1024, doc="Gauss-Legendre nodes of J_design"),
        "outer_iterations": Field(int, 8, min=1, max=100, doc="augmented-Lagrangian updates"),
        "inner_iterations": Field(int, 40, min=1, max=1000, doc="L-BFGS iterations per update"),
        "baseline": Field(bool, True, doc="run the Nelder-Mead baseline"),
        "baseline_maxfev": Field(int, 4000, min=10, max=10_000_000, doc="baseline evaluations per start (at most)"),
    },
    "plot": {
        "motor_speeds_hz": Field(list, [10.0, 15.0, 20.0], unit="Hz", positive=True,
                                 doc="crank speeds for the Fig. 3 plot"),
        "crank_angles": Field(list, [0.0, 60.0, 120.0, 180.0, 240.0, 300.0], unit="deg", si="rad",
                              doc="crank angles of the mechanism drawings"),
    },
    "inverse": {
        "frequency": Field(float, 20.0, unit="Hz", positive=True, doc="wingbeat frequency"),
        "segments": Field(list, [0.25, 0.25, 0.25, 0.25], positive=True, doc="t1..t4 / T (Fig. 7)"),
        "samples": Field(int, 401, min=8, max=100000, doc="time samples of the motor profile"),
        "wing_inertia": Field(float, 3.75e-7, unit="kg*m^2", nonnegative=True, doc="wing inertia about the hinge"),
        "aero_damping": Field(float, 2.5e-7, unit="N*m*s^2", nonnegative=True, doc="quadratic aero damping"),
        "rotor_inertia": Field(float, 0.0, unit="kg*m^2", nonnegative=True, doc="motor rotor + crank inertia"),
    },
}
"""The ``linkage`` kind's schema: the tables of ``configs/linkage.toml``."""


def initial_linkage(values: dict) -> Linkage:
    """The configured (initial) linkage of a resolved config's values (SI)."""
    return make_linkage(*(values["linkage"][k] for k in ("L1", "L2", "L3", "L4", "gear_ratio")))


def design_problem(values: dict, *, reference: bool = True) -> LinkageDesign:
    """The :class:`LinkageDesign` of a resolved config's values (J_ref = J_design of the initial linkage)."""
    d, lk = values["design"], values["linkage"]
    return make_design(lk["L1"], d["stroke"], d["transmission_min"], lk["gear_ratio"], d["ratio_min"],
                       d["ratio_max"], free_gear=d["free_gear_ratio"], gear_min=d["gear_ratio_min"],
                       gear_max=d["gear_ratio_max"], n_nodes=d["quadrature_nodes"],
                       reference=initial_linkage(values) if reference else None)


def check(values: dict, file) -> None:
    """Combination rules: four time fractions, consistent bounds, an initial linkage that
    assembles (Grashof crank-rocker, |asin argument of eq. (1)| <= 1), a reachable stroke."""
    d = values["design"]
    if len(values["inverse"]["segments"]) != 4:
        raise ConfigError(file, "inverse.segments",
                          f"needs four time fractions t1..t4 / T, got {len(values['inverse']['segments'])}")
    if d["ratio_min"] <= 1.0:
        raise ConfigError(file, "design.ratio_min", "must be > 1 so that the crank L1 is the shortest link (Grashof)")
    if d["ratio_max"] <= d["ratio_min"]:
        raise ConfigError(file, "design.ratio_max", "must exceed design.ratio_min")
    if d["free_gear_ratio"] and d["gear_ratio_max"] <= d["gear_ratio_min"]:
        raise ConfigError(file, "design.gear_ratio_max", "must exceed design.gear_ratio_min")
    problems = check_linkage(initial_linkage(values))
    if problems:
        raise ConfigError(file, "linkage", "linkage cannot assemble: " + "; ".join(problems))
    best = max_feasible_stroke(design_problem(values, reference=False))
    if best < d["stroke"]:
        gear = (f"gear ratio <= {d['gear_ratio_max']:g}" if d["free_gear_ratio"]
                else f"gear ratio {values['linkage']['gear_ratio']:g}")
        mu = math.degrees(d["transmission_min"])
        raise ConfigError(
            file, "design.stroke",
            f"stroke {math.degrees(d['stroke']):.2f} deg unreachable: with {gear}, link ratios in "
            f"[{d['ratio_min']:g}, {d['ratio_max']:g}] and transmission angle in [{mu:g}, {180 - mu:g}] deg "
            f"the largest wing stroke is about {math.degrees(best):.2f} deg (raise the gear ratio or relax the limits)")


KIND = Kind("linkage", SCHEMA, defaults=("linkage",), tables=tuple(SCHEMA), check=check, design=True)
"""The ``linkage`` config kind (a design kind: ``flapjax design`` runs it too)."""


def load_config(path=None) -> Config:
    """Load a linkage config: the shipped configs/linkage.toml, merged with ``path``, validated (SI), checked.

    Raises:
        ConfigError: naming the violated condition: the initial linkage does not assemble,
            the ratio bounds are inconsistent, or the stroke is unreachable within the bounds
            and the transmission-angle limit.
    """
    return load("linkage", path)
