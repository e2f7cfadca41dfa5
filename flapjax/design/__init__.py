"""Co-design of the resonant actuator: design variables, problems, optimisation, sweeps.

- :class:`Vehicle`, :data:`PARAMETERS`, :func:`vehicle_metrics`: the vehicle as one pytree
  addressed by dotted config paths, and its steady-state metrics.
- :class:`DesignProblem`, :func:`optimize`: constrained gradient-based design
  (augmented Lagrangian + box projection with optax, multi-start vmapped, KKT polish,
  sensitivities by the envelope theorem), :func:`grid_check`.
- :class:`DesignVariables`, :func:`evaluate`: the original five-variable interface.
"""

from ._optimize import DesignResult, SolverOptions, check_sensitivities, grid_check, optimize, optimize_many, optimum_value, polish, start_points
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
from ._config import DESIGN_SCHEMA, DesignConfig, build_problem, design_config_from_dict, load_design_config
from ._sweep import evaluate_designs, expand, feasible_mask, pareto_mask
