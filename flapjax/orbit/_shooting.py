"""Hovering limit cycles by shooting on a wingbeat map, solved by optimistix with the implicit derivative.

Unknowns z: the state at each of the M shooting nodes, scaled by the map's state scale, with the gauge
of the hover symmetries fixed at the first node (x = y = z = yaw = 0, :data:`NEUTRAL_STATES`), followed
by the free control coordinates. Residuals: the continuity of the state across the nodes and the
periodicity of the whole state after one wingbeat (less the map's :meth:`shift`, a crank's 2 pi turn),
scaled alike. With n states there are n M residuals and n M - 4 + len(free) unknowns, so the system is
square with four free control coordinates (lift, pitch, roll and yaw balance). M = 1 is single shooting.

Solver (:func:`newton`): optionally a globalised phase first, Newton steps (LU) with a backtracking Armijo
line search on 0.5 |r|^2 (``optimistix.least_squares`` with :class:`LineSearchNewton`, no derivative
through its iterations), then a plain Newton ``optimistix.root_find`` from its result (one step when
converged) whose implicit-function-theorem adjoint (:class:`flapjax.linalg.ImplicitAdjoint`: optimistix's, with the
implicit derivative solved densely and no checked solve, so no host callback under any equinox error mode) carries
the derivative of the root with respect to the map's parameters: never an unrolled loop.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from ..compilation import program
from ..linalg import ImplicitAdjoint
from ._map import NEUTRAL_STATES, AbstractWingbeatMap

__all__ = ["Shooting", "LineSearchNewton", "newton", "solve_shooting"]


class Shooting(eqx.Module):
    """The shooting system of a wingbeat map (module docstring).

    Fields:
        map: the :class:`AbstractWingbeatMap`.
        free: indices of the solved control coordinates (four of them).
    """

    map: AbstractWingbeatMap
    free: tuple = eqx.field(static=True)

    def __check_init__(self):
        if len(self.free) != len(NEUTRAL_STATES):
            raise ValueError(f"the hover system is square only with {len(NEUTRAL_STATES)} free control coordinates "
                             f"(one per neutral state); got {len(self.free)}: {self.free}")

    @property
    def _free_states(self):
        return np.array([i for i in range(self.map.n_states) if i not in NEUTRAL_STATES])

    @property
    def size(self) -> int:
        """Number of unknowns (and residuals)."""
        return self.map.n_states * self.map.n_segments

    def unpack(self, z, c_fixed):
        """z -> (nodes [M, n] in SI, control coordinates c)."""
        n, M, nf = self.map.n_states, self.map.n_segments, len(self.free)
        c = c_fixed.at[jnp.asarray(self.free)].set(z[n * M - nf:])
        node0 = jnp.zeros(n).at[jnp.asarray(self._free_states)].set(z[:n - nf])
        rest = z[n - nf:n * M - nf].reshape(M - 1, n)
        return jnp.concatenate([node0[None], rest]) * self.map.state_scale(c), c

    def start(self, z, c_fixed):
        """z -> (the state at the section, the first node [n] in SI; control coordinates c)."""
        nodes, c = self.unpack(z, c_fixed)
        return nodes[0], c

    def pack(self, nodes, c):
        """Inverse of :meth:`unpack` (nodes [M, n] or, for M = 1, the state [n])."""
        nodes = jnp.reshape(nodes, (self.map.n_segments, self.map.n_states)) / self.map.state_scale(c)
        return jnp.concatenate([nodes[0][self._free_states], nodes[1:].reshape(-1), c[jnp.asarray(self.free)]])

    def ends(self, nodes, c):
        """Each node integrated over its segment: (ends [M, n], status [M])."""
        seg = self.map.segments(c)
        if self.map.n_segments == 1:
            y1, st = self.map.flow(nodes[0], jax.tree.map(lambda a: a[0], seg), c)
            return y1[None], jnp.atleast_1d(st)
        return jax.vmap(lambda y, s: self.map.flow(y, s, c))(nodes, seg)

    def residual(self, z, c_fixed):
        """(scaled continuity and periodicity residuals [n M], worst integrator status)."""
        nodes, c = self.unpack(z, c_fixed)
        ends, st = self.ends(nodes, c)
        d = (ends - jnp.concatenate([nodes[1:], nodes[:1]])).at[-1].add(-self.map.shift())
        return (d / self.map.state_scale(c)).reshape(-1), jnp.max(st)


class LineSearchNewton(optx.AbstractGaussNewton):
    """Newton (the Gauss-Newton step of a square system, LU) with a backtracking Armijo line search on
    0.5 |r|^2: the globalisation a weakly locked system needs (the four-bar vehicle's two cranks)."""

    rtol: float
    atol: float
    norm: object = optx.max_norm
    descent: optx.NewtonDescent = optx.NewtonDescent(linear_solver=lx.LU())
    search: optx.BacktrackingArmijo = optx.BacktrackingArmijo(decrease_factor=0.5, slope=1e-4)
    verbose: object = eqx.field(static=True, default=lambda *a, **k: None)


def newton(prob: Shooting, z0, c_fixed, rtol, atol, max_steps, line_search=False):
    """Solve the shooting system from z0 (traceable; module docstring, "Solver").

    Returns:
        (z, converged bool, Newton steps, max |r|, worst integrator status).
    """
    fn = lambda z, a: prob.residual(z, a)[0]  # noqa: E731
    z1 = jax.lax.stop_gradient(z0)
    steps = 0
    if line_search:
        frozen = jax.tree.map(jax.lax.stop_gradient, prob)  # the parameters too: no tangent enters the first phase
        fn_ls = lambda z, a: frozen.residual(z, a)[0]  # noqa: E731
        ls = optx.least_squares(fn_ls, LineSearchNewton(rtol=rtol, atol=atol), z1,
                                args=jax.lax.stop_gradient(c_fixed), max_steps=4 * max_steps, throw=False)
        z1 = jax.lax.stop_gradient(jnp.where(jnp.all(jnp.isfinite(ls.value)), ls.value, z0))
        steps = ls.stats["num_steps"]
    sol = optx.root_find(fn, optx.Newton(rtol=rtol, atol=atol, linear_solver=lx.LU()), z1,
                         args=c_fixed, max_steps=max_steps, throw=False, adjoint=ImplicitAdjoint())
    r, st = prob.residual(sol.value, c_fixed)
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(sol.value))
    return sol.value, ok, steps + sol.stats["num_steps"], jnp.max(jnp.abs(r)), st


solve_shooting = program(newton, name="flapjax.orbit.newton", what="the limit cycle's shooting Newton")
""":func:`newton` as one compiled program (cached across runs)."""
