"""The one constrained design problem every optimisation in flapjax is an instance of."""

from __future__ import annotations

import abc
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

__all__ = ["AbstractProblem", "Evaluation"]


class Evaluation(NamedTuple):
    """One evaluation of a design problem at a design ``x``.

    Fields:
        objective: the physical objective value (maximised if the problem says so).
        inequality: normalised inequality constraints, feasible where ``<= 0``, shape (m,).
        equality: normalised equality constraints, feasible where ``== 0``, shape (p,).
        status: the model's :class:`~flapjax.status.Status` code at ``x`` (``0``: ok).
        report: the value used to rank iterates and starts (default: the objective);
            e.g. the exact spectral radius behind a smoothed one.
    """

    objective: Float[Array, ""]
    inequality: Float[Array, " m"]
    equality: Float[Array, " p"]
    status: Int[Array, ""]
    report: Float[Array, ""]


class AbstractProblem(eqx.Module):
    """A constrained design problem (AeroSandbox's ``Opti``, in one pytree).

        minimise (or maximise) f(x)  subject to  g(x) <= 0,  h(x) = 0,  lower <= x <= upper.

    The solvers of :mod:`flapjax.optimize` move box coordinates ``u ∈ [0, 1]ⁿ``,
    ``x = lower + u (upper − lower)`` (log-spaced where ``log_scale``). Every array
    field of a problem is a differentiable parameter: the sensitivities of the optimum
    (envelope theorem) are taken with respect to all of them, bounds included.

    Subclasses define the fields ``lower``, ``upper`` (SI, shape (n,)), the static
    ``variables`` (names), ``log_scale``, ``maximize``, ``inequality_names`` and
    ``equality_names``, and :meth:`evaluate`.
    """

    lower: eqx.AbstractVar[Float[Array, " n"]]
    upper: eqx.AbstractVar[Float[Array, " n"]]
    # static attributes every subclass sets (fields, class attributes or properties):
    # variables: tuple[str, ...]; log_scale: tuple[bool, ...]; maximize: bool;
    # inequality_names: tuple[str, ...]; equality_names: tuple[str, ...]
    log_scale = ()
    maximize = False
    inequality_names = ()
    equality_names = ()

    @abc.abstractmethod
    def evaluate(self, x: Float[Array, " n"]) -> Evaluation:
        """The objective, constraints and model status at the design ``x`` (SI)."""

    def initial(self) -> Float[Array, " n"]:
        """The base design (default: the middle of the box). Used as start 0."""
        return self.to_x(jnp.full((self.n,), 0.5))

    def anneal(self, t: Float[Array, ""]) -> "AbstractProblem":
        """The problem at continuation stage ``t ∈ [0, 1]`` (outer iteration / outer count).

        Default: the problem itself. Override for a homotopy, e.g. the sharpness of a
        smooth max growing from stage to stage.
        """
        return self

    def info(self, x) -> dict:
        """Host-side quantities worth reporting at a design (default: none)."""
        return {}

    # ------------------------------------------------------------------ box coordinates

    @property
    def n(self) -> int:
        return len(self.variables)

    @property
    def m(self) -> int:
        return len(self.inequality_names)

    @property
    def p(self) -> int:
        return len(self.equality_names)

    def _logs(self):
        logs = tuple(self.log_scale) or (False,) * self.n
        return jnp.asarray(logs, dtype=bool) if self.n else jnp.zeros((0,), bool)

    def to_x(self, u: Float[Array, " n"]) -> Float[Array, " n"]:
        """Box coordinates -> design (log-spaced between the bounds where ``log_scale``)."""
        lo, hi = self.lower, self.upper
        lin = lo + u * (hi - lo)
        safe = lambda a: jnp.where(self._logs(), a, 1.0)  # noqa: E731
        log = jnp.exp(jnp.log(safe(lo)) + u * (jnp.log(safe(hi)) - jnp.log(safe(lo))))
        return jnp.where(self._logs(), log, lin)

    def to_u(self, x: Float[Array, " n"]) -> Float[Array, " n"]:
        """Design -> box coordinates (inverse of :meth:`to_x`)."""
        lo, hi = self.lower, self.upper
        safe = lambda a: jnp.where(self._logs(), a, 1.0)  # noqa: E731
        lin = (x - lo) / (hi - lo)
        log = (jnp.log(safe(x)) - jnp.log(safe(lo))) / (jnp.log(safe(hi)) - jnp.log(safe(lo)))
        return jnp.where(self._logs(), log, lin)

    def evaluate_u(self, u) -> Evaluation:
        """``evaluate`` at box coordinates ``u`` (mapped to ``x`` by :meth:`to_x`).

        A nested jit: the solvers call it many times in one program (merit, line search, best iterate,
        polish), and JAX traces a jitted function once per input structure and reuses its jaxpr (and
        its derivatives) for every other call; XLA inlines it, so the compiled code is the same.
        """
        return _evaluate_u(self, u)


@eqx.filter_jit
def _evaluate_u(problem: AbstractProblem, u) -> Evaluation:
    return problem.evaluate(problem.to_x(u))


def stack_problems(problems):
    """Stack same-shaped problems (same static structure) along a leading axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *problems)
