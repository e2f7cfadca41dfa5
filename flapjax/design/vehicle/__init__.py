"""Co-design of the motor-driven 6-DoF vehicle (:mod:`flapjax.vehicle`): spring, gear, wing, the
drive frequency or the four-bar's link ratios, and the LQR weights in one problem (config kind
``vehicle_design``).

config -> :func:`load_vehicle_design_config` -> :func:`build_vehicle_design` (the base hovering limit
cycle, :func:`solve_base_cycle`, and the :class:`VehicleDesignProblem`, an instance of
:class:`flapjax.optimize.AbstractProblem`) -> :func:`flapjax.optimize.solve` -> :func:`run_vehicle_design`
(the study: the co-design against the sequential and derivative-free baselines, its checks, the design
sweep) -> files.

- :class:`VehicleDesignProblem`, :func:`vehicle_design_problem`, :data:`PHYSICAL`, :data:`FIXED`,
  :data:`VEHICLE_CONSTRAINTS`, :data:`WEIGHT_GROUPS`: the problem, its physical variables, fixed
  parameters, constraints and LQR weight groups.
- :func:`sweep_vehicle_designs`, :func:`continuation_order`, :func:`newton_chord`, :func:`weight_candidates`:
  the design sweep (``[sweep]`` of a ``vehicle_design`` config: hover, power, spectral radius per design).

Every name is also exported by :mod:`flapjax.design`, whose :func:`flapjax.design.run` runs this study
for a ``vehicle_design`` config.
"""

from ._problem import (FIXED, PHYSICAL, VEHICLE_CONSTRAINTS, WEIGHT_GROUPS, VehicleDesignProblem, expand_weights,
                       sequential_weights, vehicle_design_problem, weight_groups)
from ._chain import solve_base_cycle
from ._config import VEHICLE_DESIGN_SCHEMA, VEHICLE_SWEEP_SCHEMA, load_vehicle_design_config
from ._sweep import SWEEP_OUTPUTS, continuation_order, newton_chord, sweep_vehicle_designs, weight_candidates
from ._study import build_vehicle_design, run_vehicle_design

__all__ = [
    "FIXED", "PHYSICAL", "VEHICLE_CONSTRAINTS", "WEIGHT_GROUPS", "VehicleDesignProblem", "expand_weights",
    "sequential_weights", "vehicle_design_problem", "weight_groups", "solve_base_cycle", "VEHICLE_DESIGN_SCHEMA",
    "VEHICLE_SWEEP_SCHEMA", "load_vehicle_design_config", "SWEEP_OUTPUTS", "continuation_order", "newton_chord",
    "sweep_vehicle_designs", "weight_candidates", "build_vehicle_design", "run_vehicle_design",
]
