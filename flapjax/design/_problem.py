"""Design problems over the resonant actuator: variables, objective, constraints.

A :class:`DesignProblem` is an instance of the one optimisation core
(:class:`flapjax.optimize.AbstractProblem`): it names the design variables (dotted
paths of :data:`~flapjax.design.PARAMETERS`) with their SI bounds, one objective and
the enabled constraints with their limits, and evaluates them from the steady-state
:func:`~flapjax.design.bench_metrics`. The solver works in box coordinates
u ∈ [0, 1]ⁿ (log-spaced between the bounds for positive variables) on the
constraints g̃ ≤ 0 normalised by their limits.

Objectives (Zhang & Deng 2017, Secs. III-B, III-C): ``max_lift`` (mean lift,
Sec. III-B obs. 2), ``max_efficiency`` (aerodynamic over electrical power,
eq. (44)), ``min_power`` (mean electrical power at a required lift).
Constraints: ``voltage_max`` (V ≤ V_max), ``current_max`` (peak |I_a| ≤ I_max),
``amplitude_min`` / ``amplitude_max`` (stroke half-amplitude within the stopper
and passive-rotation limits) and ``lift_min`` (mean lift ≥ target).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._choices import check_choice
from ..compilation import program
from ..actuator import HarmonicOptions
from ..optimize import AbstractProblem, Evaluation
from ._bench import ActuatorBench, BenchMetrics, get_values, set_values, bench_metrics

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
"""Objective name -> (metric field, +1 to maximise / -1 to minimise, SI unit)."""

#: constraint name -> (metric field, "upper" or "lower" limit, SI unit)
CONSTRAINTS = {
    "voltage_max": ("drive_amplitude", "upper", "V"),
    "current_max": ("current_peak_A", "upper", "A"),
    "amplitude_min": ("amplitude_rad", "lower", "rad"),
    "amplitude_max": ("amplitude_rad", "upper", "rad"),
    "lift_min": ("lift_mean_N", "lower", "N"),
}
"""Constraint name -> (metric field, ``"upper"`` or ``"lower"`` limit, SI unit)."""


def _arrays(tree):
    """Every float leaf as a float64 array (so that the core's sensitivities see it)."""
    return jax.tree.map(lambda a: jnp.asarray(a, jnp.float64) if isinstance(a, float) else a, tree)


class DesignProblem(AbstractProblem):
    """A bounded, constrained design problem over a :class:`~flapjax.design.ActuatorBench`.

    Fields:
        base: the bench whose other parameters stay fixed (start 0 of the solver).
        lower, upper: SI bounds of the variables, shape (n,).
        limits: SI limits of the enabled constraints, shape (m,).
        variables: dotted paths of the design variables (static).
        log_scale: per variable, whether u maps log-uniformly between the bounds (static).
        objective: a key of :data:`OBJECTIVES` (static).
        constraint_names: the enabled keys of :data:`CONSTRAINTS` (static).
        method: ``"harmonic"`` or ``"analytic"`` metrics (static).
        harmonics: harmonic-balance options (plain-jnp linear solves by default, see
            :class:`~flapjax.actuator.HarmonicOptions`).
        weights: for ``objective = "weighted"``: w in w·(lift, efficiency, −power).
    """

    base: ActuatorBench = eqx.field(converter=_arrays)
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
        check_choice("DesignProblem", "method", self.method, ("harmonic", "analytic"))

    # ------------------------------------------------------------ the core's interface

    @property
    def maximize(self) -> bool:
        return OBJECTIVES[self.objective][1] > 0

    @property
    def inequality_names(self) -> tuple[str, ...]:
        return self.constraint_names

    equality_names = ()

    def initial(self):
        """The base bench's values of the variables (start 0)."""
        return get_values(self.base, self.variables)

    def evaluate(self, x) -> Evaluation:
        """Objective, normalised constraints and status of the design ``x`` (SI)."""
        m = bench_metrics(set_values(self.base, self.variables, x), self.method, self.harmonics)
        f = self.objective_value(m)
        return Evaluation(f, self.normalised_constraints(m), jnp.zeros((0,)), m.status, f)

    def info(self, x) -> dict:
        """The steady-state metrics at ``x`` (host floats, and the status name)."""
        from ..status import status_names

        m = _metrics_at(self, jnp.asarray(x, jnp.float64))
        out = {f: float(getattr(m, f)) for f in m.__dataclass_fields__ if f != "status"}
        out["status"] = status_names(jnp.reshape(m.status, (1,)))[0]
        return out

    # ------------------------------------------------------------ physical quantities

    def bench(self, u) -> ActuatorBench:
        """The base bench with the design variables at box coordinates u."""
        return set_values(self.base, self.variables, self.to_x(u))

    def metrics(self, u) -> BenchMetrics:
        """Steady-state metrics of the design at box coordinates u."""
        return bench_metrics(self.bench(u), self.method, self.harmonics)

    def objective_value(self, m: BenchMetrics):
        """The physical objective (N, -, W, or the weighted sum)."""
        if self.objective == "weighted":
            return jnp.dot(self.weights, jnp.stack([m.lift_mean_N, m.efficiency, -m.power_electrical_W]))
        return getattr(m, OBJECTIVES[self.objective][0])

    def constraint_values(self, m: BenchMetrics):
        """The physical constrained quantities, shape (m,)."""
        return jnp.stack([getattr(m, CONSTRAINTS[c][0]) for c in self.constraint_names]) if self.m else jnp.zeros((0,))

    def normalised_constraints(self, m: BenchMetrics):
        """g̃ ≤ 0: value/limit − 1 for upper limits, 1 − value/limit for lower limits."""
        if not self.m:
            return jnp.zeros((0,))
        upper = jnp.asarray([CONSTRAINTS[c][1] == "upper" for c in self.constraint_names])
        r = self.constraint_values(m) / self.limits
        return jnp.where(upper, r - 1.0, 1.0 - r)


@program
def _metrics_at(problem: DesignProblem, x):
    return bench_metrics(set_values(problem.base, problem.variables, x), problem.method, problem.harmonics)
