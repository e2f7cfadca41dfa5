"""Per-wingbeat discrete LQR of the hover model (Vejdani et al. 2022, Sec. 5.2).

The chain: the hover limit cycle and its Poincare Jacobians (:mod:`flapjax.hover`) ->
the reduced, scaled system (:func:`reduction`, :func:`scale_system`) -> the LQR-weight
design problem on the optimisation core (:class:`LQRWeights`, DARE in :func:`dlqr`; the flight spec
:class:`FlightSpec`; the non-smooth method :func:`nonsmooth_options`) ->
the nonlinear closed loop on the hover map (:func:`flapjax.orbit.closed_loop`, :func:`flapjax.orbit.basin`
with :class:`flapjax.hover.HoverMap`) -> the study
(:func:`run`, ``flapjax control``).
"""

from ._lqr import (
    LQRResult,
    dare,
    dlqr,
    riccati_residual,
    stein_solve,
    smooth_max,
    smooth_spectral_radius,
    spectral_radius,
)
from ._weights import (
    INFEASIBLE_PENALTY,
    UNBOUNDED_BOX,
    WEIGHT_FORMS,
    FlightSpec,
    LQRWeights,
    WeightDesign,
    design_weights,
    flight_spec,
    n_weights,
    nonsmooth_options,
    top_multiplicity,
    lqr_gain,
    lqr_objective,
    reduce_system,
    reduction,
    scale_system,
    unscale_gain,
    weight_baseline,
    weight_options,
    weight_problem,
    weights_from_theta,
)
from ._recovery import RecoveryWeights, tune_recovery_weights
from ._config import CONTROL_TABLES, KIND, control_schema, load_config
from ._study import PERTURBATIONS, README_FILES, STATE_NAMES, U_NAMES, limit_cycle, run

__all__ = ["LQRResult", "dare", "dlqr", "riccati_residual", "stein_solve", "smooth_max", "smooth_spectral_radius",
           "spectral_radius", "INFEASIBLE_PENALTY", "UNBOUNDED_BOX", "WEIGHT_FORMS", "FlightSpec", "flight_spec",
           "n_weights", "nonsmooth_options", "top_multiplicity", "LQRWeights", "WeightDesign", "design_weights",
           "lqr_gain", "lqr_objective", "reduce_system", "reduction", "scale_system", "unscale_gain",
           "weight_baseline", "weight_options", "weight_problem", "weights_from_theta", "RecoveryWeights",
           "tune_recovery_weights", "PERTURBATIONS",
           "CONTROL_TABLES", "KIND", "control_schema", "load_config",
           "README_FILES", "STATE_NAMES", "U_NAMES", "limit_cycle", "run"]
