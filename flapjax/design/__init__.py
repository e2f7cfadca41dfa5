"""Co-design of the resonant actuator: design variables, problems, studies, sweeps.

config -> :class:`DesignConfig` (:func:`design_config`) -> :class:`DesignProblem` (an
instance of :class:`flapjax.optimize.AbstractProblem`, :func:`build_problem`) ->
:func:`flapjax.optimize.solve` (multi-start augmented Lagrangian, KKT polish, envelope
sensitivities) -> :func:`run` (the study: optimum, grid check, sensitivity check,
design sweep) -> files.

- :class:`Vehicle`, :data:`PARAMETERS`, :func:`vehicle_metrics`: the vehicle as one pytree
  addressed by dotted config paths, and its steady-state metrics.
- :func:`named_sensitivities`, :func:`check_named_sensitivities`: the optimum's
  sensitivities by config name, and their central-difference check.
- :func:`evaluate_designs`, :func:`expand`, :func:`pareto_mask`: design sweeps.
- :class:`DesignVariables`, :func:`evaluate`: the original five-variable interface.
- :class:`VehicleDesignProblem`, :func:`vehicle_design_problem`, :func:`run_vehicle_design`: the
  motor-driven vehicle's co-design (spring, gear, wing, the four-bar's link ratios, LQR weights;
  config kind ``vehicle_design``).
- :func:`sweep_vehicle_designs`, :func:`continuation_order`, :func:`newton_chord`, :func:`weight_candidates`:
  the vehicle's design sweep (``[sweep]`` of a ``vehicle_design`` config: hover, power, spectral radius per design).
"""

from ._problem import CONSTRAINTS, OBJECTIVES, DesignProblem
from ._variables import DesignVariables, Metrics, apply, evaluate
from ._vehicle import (
    METRIC_NAMES,
    PARAMETERS,
    Parameter,
    Vehicle,
    VehicleMetrics,
    get_values,
    parameter,
    parameter_names,
    set_values,
    vehicle_metrics,
)
from ._config import (DESIGN_SCHEMA, KIND, SWEEP_SCHEMA, DesignConfig, build_problem, design_config,
                      design_config_from_dict, load_design_config, parameter_value)
from ._results import check_named_sensitivities, named_sensitivities, physical_constraints, sensitivity_keys
from ._sweep import evaluate_designs, expand, feasible_mask, pareto_mask
from ._study import run
from ._vehicle_design import (FIXED, PHYSICAL, VEHICLE_CONSTRAINTS, WEIGHT_GROUPS, VehicleDesignProblem,
                              expand_weights, sequential_weights, vehicle_design_problem, weight_groups)
from ._vehicle_chain import solve_base_cycle
from ._vehicle_config import VEHICLE_DESIGN_SCHEMA, VEHICLE_SWEEP_SCHEMA, load_vehicle_design_config
from ._vehicle_sweep import SWEEP_OUTPUTS, continuation_order, newton_chord, sweep_vehicle_designs, weight_candidates
from ._vehicle_study import build_vehicle_design, run_vehicle_design

__all__ = [
    "CONSTRAINTS", "OBJECTIVES", "DesignProblem", "DesignVariables", "Metrics", "apply", "evaluate", "METRIC_NAMES",
    "PARAMETERS", "Parameter", "Vehicle", "VehicleMetrics", "get_values", "parameter", "parameter_names", "set_values",
    "vehicle_metrics", "DESIGN_SCHEMA", "KIND", "SWEEP_SCHEMA", "DesignConfig", "build_problem", "design_config",
    "design_config_from_dict", "load_design_config", "parameter_value", "check_named_sensitivities",
    "named_sensitivities", "physical_constraints", "sensitivity_keys", "evaluate_designs", "expand", "feasible_mask",
    "pareto_mask", "run", "FIXED", "PHYSICAL", "VEHICLE_CONSTRAINTS", "WEIGHT_GROUPS", "VehicleDesignProblem",
    "expand_weights", "weight_groups", "sequential_weights", "vehicle_design_problem", "solve_base_cycle", "VEHICLE_DESIGN_SCHEMA",
    "load_vehicle_design_config", "run_vehicle_design", "build_vehicle_design", "VEHICLE_SWEEP_SCHEMA", "SWEEP_OUTPUTS",
    "continuation_order", "newton_chord", "sweep_vehicle_designs", "weight_candidates",
]
