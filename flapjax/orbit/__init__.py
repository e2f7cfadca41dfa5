"""The periodic-orbit core: everything a hovering flapping flyer needs once its wingbeat is a map.

A flying model (the prescribed-kinematics hover body of :mod:`flapjax.hover`, the motor-driven
:mod:`flapjax.vehicle`) describes one wingbeat as an :class:`AbstractWingbeatMap`; this package holds,
once for all of them:

* the hovering limit cycle by shooting (:class:`Shooting`, :func:`newton`: optimistix Newton, globalised
  by a line search where asked, with the implicit-function-theorem derivative);
* the Floquet multipliers and the symmetry generators (:func:`floquet_multipliers`,
  :func:`neutral_directions`, :data:`NEUTRAL_STATES`);
* the nonlinear per-wingbeat closed loop with input limits, the recovery metrics with their own
  statuses and the basin of attraction (:func:`closed_loop`, :func:`recovery_metrics`, :func:`basin`).

The per-wingbeat LQR (the DARE and the weight design for the smallest closed-loop spectral radius) is
:mod:`flapjax.control`'s :func:`~flapjax.control.dlqr` and :func:`~flapjax.control.design_weights`.
"""

from ._map import NEUTRAL_STATES, AbstractWingbeatMap
from ._shooting import LineSearchNewton, Shooting, newton, solve_shooting
from ._floquet import floquet_multipliers, neutral_directions
from ._closed_loop import (RECOVERY_STATUSES, basin, closed_loop, closed_loop_trace, linear_prediction_error,
                           random_directions, recovery_metrics, scaled_error)

__all__ = ["AbstractWingbeatMap", "NEUTRAL_STATES", "Shooting", "LineSearchNewton", "newton", "solve_shooting",
           "floquet_multipliers", "neutral_directions", "closed_loop", "closed_loop_trace", "recovery_metrics", "scaled_error",
           "linear_prediction_error", "basin", "random_directions", "RECOVERY_STATUSES"]
