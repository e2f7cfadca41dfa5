"""Co-design: the resonant actuator's (here) and the motor-driven vehicle's (:mod:`flapjax.design.vehicle`).

The resonant actuator's co-design (Zhang & Deng 2017; config kind ``design``): config ->
:class:`DesignConfig` (:func:`design_config`) -> :class:`DesignProblem` (an instance of
:class:`flapjax.optimize.AbstractProblem`, :func:`build_problem`) -> :func:`flapjax.optimize.solve`
(multi-start augmented Lagrangian, KKT polish, envelope sensitivities) -> the study (optimum, grid
check, sensitivity check, design sweep) -> files.

- :class:`ActuatorBench`, :data:`PARAMETERS`, :func:`bench_metrics`: one wing on the actuator as one
  pytree addressed by dotted config paths, and its steady-state metrics.
- :func:`named_sensitivities`, :func:`check_named_sensitivities`: the optimum's
  sensitivities by config name, and their central-difference check.
- :func:`evaluate_designs`, :func:`expand`, :func:`pareto_mask`: design sweeps.

The vehicle's co-design (spring, gear, wing, the four-bar's link ratios, LQR weights; config kind
``vehicle_design``) lives in :mod:`flapjax.design.vehicle`; its names (:class:`VehicleDesignProblem`,
:func:`run_vehicle_design`, :func:`sweep_vehicle_designs`, ...) are exported here too.

:func:`run` runs the study of a config's kind: ``design``, ``vehicle_design``, the linkage's or the
LQR-weight design's.
"""

from ._problem import CONSTRAINTS, OBJECTIVES, DesignProblem
from ._bench import (
    METRIC_NAMES,
    PARAMETERS,
    Parameter,
    ActuatorBench,
    BenchMetrics,
    get_values,
    parameter,
    parameter_names,
    set_values,
    bench_metrics,
)
from ._config import (DESIGN_SCHEMA, KIND, SWEEP_SCHEMA, DesignConfig, build_problem, design_config,
                      design_config_from_dict, load_design_config, parameter_value)
from ._results import check_named_sensitivities, named_sensitivities, physical_constraints, sensitivity_keys
from ._sweep import evaluate_designs, expand, feasible_mask, pareto_mask
from ._study import run
from .vehicle import (FIXED, PHYSICAL, SWEEP_OUTPUTS, VEHICLE_CONSTRAINTS, VEHICLE_DESIGN_SCHEMA, VEHICLE_SWEEP_SCHEMA,
                      WEIGHT_GROUPS, VehicleDesignProblem, build_vehicle_design, continuation_order, expand_weights,
                      load_vehicle_design_config, newton_chord, run_vehicle_design, sequential_weights, solve_base_cycle,
                      sweep_vehicle_designs, vehicle_design_problem, weight_candidates, weight_groups)

__all__ = [
    "CONSTRAINTS", "OBJECTIVES", "DesignProblem", "METRIC_NAMES",
    "PARAMETERS", "Parameter", "ActuatorBench", "BenchMetrics", "get_values", "parameter", "parameter_names", "set_values",
    "bench_metrics", "DESIGN_SCHEMA", "KIND", "SWEEP_SCHEMA", "DesignConfig", "build_problem", "design_config",
    "design_config_from_dict", "load_design_config", "parameter_value", "check_named_sensitivities",
    "named_sensitivities", "physical_constraints", "sensitivity_keys", "evaluate_designs", "expand", "feasible_mask",
    "pareto_mask", "run", "FIXED", "PHYSICAL", "VEHICLE_CONSTRAINTS", "WEIGHT_GROUPS", "VehicleDesignProblem",
    "expand_weights", "weight_groups", "sequential_weights", "vehicle_design_problem", "solve_base_cycle", "VEHICLE_DESIGN_SCHEMA",
    "load_vehicle_design_config", "run_vehicle_design", "build_vehicle_design", "VEHICLE_SWEEP_SCHEMA", "SWEEP_OUTPUTS",
    "continuation_order", "newton_chord", "sweep_vehicle_designs", "weight_candidates",
]
