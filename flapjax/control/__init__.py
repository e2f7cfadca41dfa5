"""Per-wingbeat discrete LQR of the hover model (Vejdani et al. 2022, Sec. 5.2): DARE, weights, closed loop."""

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
    reduction,
    reduce_system,
    scale_system,
    unscale_gain,
    weights_from_theta,
    lqr_gain,
    lqr_objective,
    WeightResult,
    optimise_weights,
    nelder_mead_baseline,
    clip_controls,
    closed_loop,
    recovery_metrics,
    linear_prediction_error,
    basin,
    PERTURBATIONS,
    INFEASIBLE_PENALTY,
)
