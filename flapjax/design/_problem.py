"""Design problems over the resonant actuator: variables, objective, constraints.

A :class:`DesignProblem` names the design variables (dotted paths of
:data:`~flapjax.design.PARAMETERS`) with their bounds, one objective and the
enabled constraints with their limits. The optimiser works in box coordinates
u ∈ [0, 1]ⁿ (log-spaced between the bounds for positive variables), on a
scaled objective f̃ (to be minimised) and constraints g̃ ≤ 0 normalised by their
limits; :meth:`DesignProblem.physical` maps everything back to SI.

Objectives (Zhang & Deng 2017, Secs. III-B, III-C): ``max_lift`` (mean lift,
Sec. III-B obs. 2), ``max_efficiency`` (aerodynamic over electrical power,
eq. (44)), ``min_power`` (mean electrical power at a required lift).
Constraints: ``voltage_max`` (V ≤ V_max), ``current_max`` (peak |I_a| ≤ I_max),
``amplitude_min`` / ``amplitude_max`` (stroke half-amplitude within the stopper
and passive-rotation limits) and ``lift_min`` (mean lift ≥ target).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..actuator._periodic import HarmonicOptions
from ._vehicle import Vehicle, VehicleMetrics, set_values, vehicle_metrics

__all__ = ["OBJECTIVES", "CONSTRAINTS", "DesignProblem"]

#: objective name -> (metric field, +1 to maximise / -1 to minimise, SI unit)
OBJECTIVES = {
    "max_lift": ("lift_mean_N", 1.0, "N"),
    "max_efficiency": ("efficiency", 1.0, "-"),
    "min_power": ("power_electrical_W", -1.0, "W"),
    # maximise weights · (lift [N], efficiency, −power [W]): a scalarisation of the three, and
    # a way to batch problems with different objectives in one compiled program
    "weighted": (None, 1.0, "-"),
}

#: constraint name -> (metric field, "upper" or "lower" limit, SI unit)
CONSTRAINTS = {
    "voltage_max": ("drive_amplitude", "upper", "V"),
    "current_max": ("current_peak_A", "upper", "A"),
    "amplitude_min": ("amplitude_rad", "lower", "rad"),
    "amplitude_max": ("amplitude_rad", "upper", "rad"),
    "lift_min": ("lift_mean_N", "lower", "N"),
}


class DesignProblem(eqx.Module):
    """A bounded, constrained design problem over a :class:`~flapjax.design.Vehicle`.

    Fields:
        base: the vehicle whose other parameters stay fixed.
        variables: dotted paths of the design variables (static).
        lower, upper: SI bounds of the variables, shape (n,).
        log_scale: per variable, whether u maps log-uniformly between the bounds (static).
        objective: a key of :data:`OBJECTIVES` (static).
        constraint_names: the enabled keys of :data:`CONSTRAINTS` (static).
        limits: their SI limits, shape (m,).
        weights: for ``objective = "weighted"``: w in w·(lift, efficiency, −power).
        method: ``"harmonic"`` or ``"analytic"`` metrics (static).
        harmonics: harmonic-balance options (plain-jnp linear solves by default, see
            :class:`~flapjax.actuator._periodic.HarmonicOptions`).
    """

    base: Vehicle
    lower: Float[Array, " n"]
    upper: Float[Array, " n"]
    limits: Float[Array, " m"]
    variables: tuple[str, ...] = eqx.field(static=True)
    log_scale: tuple[bool, ...] = eqx.field(static=True)
    objective: str = eqx.field(static=True)
    constraint_names: tuple[str, ...] = eqx.field(static=True)
    method: str = eqx.field(static=True, default="harmonic")
    harmonics: HarmonicOptions = HarmonicOptions(lapack=False)
    weights: Float[Array, "3"] = eqx.field(default_factory=lambda: jnp.zeros(3))

    def __check_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {self.objective!r}")
        for c in self.constraint_names:
            if c not in CONSTRAINTS:
                raise ValueError(f"unknown constraint {c!r}; known: {list(CONSTRAINTS)}")

    @property
    def n(self) -> int:
        return len(self.variables)

    @property
    def m(self) -> int:
        return len(self.constraint_names)

    def to_x(self, u):
        """Box coordinates u ∈ [0, 1]ⁿ → SI design variables x."""
        log = jnp.asarray(self.log_scale)
        lo, hi = self.lower, self.upper
        safe_lo = jnp.where(log, lo, 1.0)
        safe_hi = jnp.where(log, hi, 1.0)
        x_log = safe_lo * (safe_hi / safe_lo) ** u
        return jnp.where(log, x_log, lo + u * (hi - lo))

    def to_u(self, x):
        """SI design variables → box coordinates (inverse of :meth:`to_x`)."""
        log = jnp.asarray(self.log_scale)
        lo, hi = self.lower, self.upper
        safe = lambda a: jnp.where(log, a, 1.0)
        u_log = jnp.log(safe(x) / safe(lo)) / jnp.log(safe(hi) / safe(lo))
        return jnp.where(log, u_log, (x - lo) / (hi - lo))

    def vehicle(self, u) -> Vehicle:
        """The base vehicle with the design variables at u."""
        return set_values(self.base, self.variables, self.to_x(u))

    def metrics(self, u) -> VehicleMetrics:
        """Steady-state metrics of the design at u."""
        return vehicle_metrics(self.vehicle(u), self.method, self.harmonics)

    def objective_value(self, m: VehicleMetrics):
        """The physical objective (N, -, W, or the weighted sum)."""
        if self.objective == "weighted":
            return jnp.dot(self.weights, jnp.stack([m.lift_mean_N, m.efficiency, -m.power_electrical_W]))
        return getattr(m, OBJECTIVES[self.objective][0])

    def constraint_values(self, m: VehicleMetrics):
        """The physical constrained quantities, shape (m,)."""
        return jnp.stack([getattr(m, CONSTRAINTS[c][0]) for c in self.constraint_names]) if self.m else jnp.zeros((0,))

    def normalised_constraints(self, m: VehicleMetrics):
        """g̃ ≤ 0: value/limit − 1 for upper limits, 1 − value/limit for lower limits."""
        if not self.m:
            return jnp.zeros((0,))
        upper = jnp.asarray([CONSTRAINTS[c][1] == "upper" for c in self.constraint_names])
        r = self.constraint_values(m) / self.limits
        return jnp.where(upper, r - 1.0, 1.0 - r)

    def scaled(self, u, scale):
        """(f̃, g̃, metrics) at u: f̃ = −sense · objective / scale (minimised)."""
        m = self.metrics(u)
        sense = OBJECTIVES[self.objective][1]
        return -sense * self.objective_value(m) / scale, self.normalised_constraints(m), m
