"""Hovering limit cycles by multiple shooting, and their Floquet multipliers (Vejdani et al. 2022, Sec. 4).

Controls are handled in shape coordinates s = (T, delta, bd, bu, dbd, dbu):
period, downstroke fraction t_D / T, mean downstroke bias t_1 / (t_1 + t_2) and
upstroke bias t_3 / (t_3 + t_4), and their right-minus-left differences. This
is a bijection onto u = [t_R1, t_R2, t_R3, t_R4, t_L1, t_L3] (:func:`shape_to_u`).

Multiple shooting. The wingbeat is cut at the six kinematic sub-interval
boundaries and each sub-interval into ``k`` equal parts: M = 6 k segments. The
unknowns are the 12 body states at each node, with the gauge of the neutral
coordinates fixed at the first node (x = y = z = yaw = 0 at the start of the
downstroke), and the free shape coordinates. The residuals are the continuity
of the state across nodes and hover periodicity (all 12 states, positions
included, return after one period), scaled by :func:`state_scale`.

With 12 M residuals and 12 M - 4 node unknowns, four shape coordinates are
solved for (``free``, default T, bd, dbd, dbu: lift, pitch, roll/lateral and yaw
balance) and two are held (default delta and bu). The objective selects those
two: ``"feasibility"`` keeps them at their given values; ``"min_frequency"`` and
``"min_power"`` minimise 1/T or the cycle-mean mechanical power over them, within
bounds, by projected gradient descent with implicit derivatives of the inner
solve.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from ..status import Status
from ._kinematics import period
from ._model import HoverParams
from ._poincare import (DEFAULT_STEPS, I_MOTOR_WORK, N_INTEGRALS, _f64, _segments, _wingbeat_jit, flow,
                        poincare_jacobians, state_scale)

__all__ = ["shape_to_u", "u_to_shape", "LimitCycle", "find_limit_cycle", "floquet",
           "NEUTRAL_STATES", "SHAPE_NAMES", "neutral_directions"]

SHAPE_NAMES = ("T", "delta", "bd", "bu", "dbd", "dbu")
NEUTRAL_STATES = (0, 1, 2, 5)  # x, y, z, yaw


def shape_to_u(s):
    """Shape coordinates (T, delta, bd, bu, dbd, dbu) -> u = [t_R1, t_R2, t_R3, t_R4, t_L1, t_L3]."""
    T, d, bd, bu, dbd, dbu = (s[i] for i in range(6))
    bdR, bdL = bd + 0.5 * dbd, bd - 0.5 * dbd
    buR, buL = bu + 0.5 * dbu, bu - 0.5 * dbu
    tD, tU = T * d, T * (1 - d)
    return jnp.stack([tD * bdR, tD * (1 - bdR), tU * buR, tU * (1 - buR), tD * bdL, tU * buL])


def u_to_shape(u):
    """Inverse of :func:`shape_to_u`."""
    tR1, tR2, tR3, tR4, tL1, tL3 = (u[i] for i in range(6))
    tD, tU = tR1 + tR2, tR3 + tR4
    T = tD + tU
    bdR, bdL, buR, buL = tR1 / tD, tL1 / tD, tR3 / tU, tL3 / tU
    return jnp.stack([T, tD / T, 0.5 * (bdR + bdL), 0.5 * (buR + buL), bdR - bdL, buR - buL])


def _free_node_mask():
    m = np.ones(12, bool)
    m[list(NEUTRAL_STATES)] = False
    return m


class _Problem(eqx.Module):
    p: HoverParams
    k: int = eqx.field(static=True)
    steps: int = eqx.field(static=True)
    free: tuple = eqx.field(static=True)

    def unpack(self, z, s_fixed):
        """z -> (nodes [M, 12] in SI, shape [6])."""
        M = 6 * self.k
        nf = len(self.free)
        s = s_fixed
        for i, j in enumerate(self.free):
            s = s.at[j].set(z[12 * M - 4 + i])
        u = shape_to_u(s)
        sc = state_scale(self.p, u)
        node0 = jnp.zeros(12).at[jnp.asarray(np.flatnonzero(_free_node_mask()))].set(z[:8])
        rest = z[8:12 * M - 4].reshape(M - 1, 12)
        nodes = jnp.concatenate([node0[None], rest]) * sc
        del nf
        return nodes, s

    def pack(self, nodes, s):
        u = shape_to_u(s)
        sc = state_scale(self.p, u)
        n = nodes / sc
        return jnp.concatenate([n[0][_free_node_mask()], n[1:].reshape(-1), s[jnp.asarray(self.free)]])

    def residual(self, z, s_fixed):
        nodes, s = self.unpack(z, s_fixed)
        u = shape_to_u(s)
        ta, tb, pc = _segments(u, self.k)
        ends, st = jax.vmap(lambda y, a, b, c: flow(self.p, y, a, b, c, u, steps=self.steps))(nodes, ta, tb, pc)
        target = jnp.concatenate([nodes[1:], nodes[:1]])
        r = (ends - target) / state_scale(self.p, u)
        return r.reshape(-1), jnp.max(st)

    def mean_power(self, z, s_fixed):
        nodes, s = self.unpack(z, s_fixed)
        u = shape_to_u(s)
        ta, tb, pc = _segments(u, self.k)
        y0 = jnp.concatenate([nodes, jnp.zeros((nodes.shape[0], N_INTEGRALS))], axis=1)
        ends, _ = jax.vmap(lambda y, a, b, c: flow(self.p, y, a, b, c, u, steps=self.steps, integrals=True))(
            y0, ta, tb, pc)
        return jnp.sum(ends[:, 12 + I_MOTOR_WORK]) / period(u)


@dataclasses.dataclass
class LimitCycle:
    """A hovering limit cycle (host-side results).

    Attributes:
        x_star: body state at the start of the downstroke [12]; u_star: controls [6] [s];
        shape: (T, delta, bd, bu, dbd, dbu); nodes: multiple-shooting states [M, 12];
        periodicity_residual: max |P(x*, u*) - x*| / scale; shooting_residual: max
        scaled distance between the shooting nodes and one pass of P through them; status: a :class:`Status`;
        iterations: inner solver steps; objective: name; objective_value.
    """

    x_star: np.ndarray
    u_star: np.ndarray
    shape: np.ndarray
    nodes: np.ndarray
    periodicity_residual: float
    shooting_residual: float
    status: int
    iterations: int
    objective: str
    objective_value: float


@eqx.filter_jit
def _solve(prob: _Problem, z0, s_fixed, rtol, atol, max_steps):
    fn = lambda z, a: prob.residual(z, a)[0]
    sol = optx.root_find(fn, optx.Newton(rtol=rtol, atol=atol, linear_solver=lx.LU()), z0, args=s_fixed,
                         max_steps=max_steps, throw=False, adjoint=optx.ImplicitAdjoint())
    return sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"]


@eqx.filter_jit
def _objective_and_grad(prob: _Problem, z, s_fixed, which: str):
    """Objective and its total derivative wrt the held shape coordinates (implicit function theorem)."""
    def J(z_, s_):
        if which == "min_power":
            return prob.mean_power(z_, s_)
        nodes, s = prob.unpack(z_, s_)
        return 1.0 / s[0]

    Jz, Js = jax.jacfwd(J, argnums=(0, 1))(z, s_fixed)
    Rz, Rs = jax.jacfwd(lambda z_, s_: prob.residual(z_, s_)[0], argnums=(0, 1))(z, s_fixed)
    lam = jnp.linalg.solve(Rz.T, Jz)
    return J(z, s_fixed), Js - Rs.T @ lam


def find_limit_cycle(p: HoverParams, shape0, *, objective: str = "feasibility", k: int = 1,
                     steps: int = DEFAULT_STEPS, free=(0, 2, 4, 5), bounds=((0.35, 0.65), (0.35, 0.65)),
                     rtol: float = 1e-12, atol: float = 1e-12, max_steps: int = 40, outer_iters: int = 8,
                     callback=None) -> LimitCycle:
    """Find a hovering limit cycle by multiple shooting (Vejdani et al. Sec. 4).

    Arguments:
        p: parameters; shape0: initial shape coordinates (T, delta, bd, bu, dbd, dbu).
        objective: ``"feasibility"``, ``"min_power"`` or ``"min_frequency"``.
        k: shooting segments per kinematic sub-interval (M = 6 k per wingbeat).
        steps: Tsit5 steps per shooting segment.
        free: indices of the four shape coordinates solved for.
        bounds: box for the two held coordinates when optimising.
        callback: called with (iteration, objective value) in the outer loop.

    Returns:
        a :class:`LimitCycle`.
    """
    if objective not in ("feasibility", "min_power", "min_frequency"):
        raise ValueError(f"unknown objective {objective!r}")
    free = tuple(int(i) for i in free)
    held = [i for i in range(6) if i not in free]
    prob = _Problem(p, k, steps, free)
    s = jnp.asarray(shape0, dtype=jnp.float64)
    _, _, nodes, _ = _wingbeat_jit(p, jnp.zeros(12), _f64(shape_to_u(s)), int(steps), int(k))
    z = prob.pack(nodes, s)
    z, ok, nit = _solve(prob, z, s, rtol, atol, max_steps)
    iters = int(nit)
    value = float("nan")
    if objective != "feasibility" and bool(ok):
        lo = jnp.array([b[0] for b in bounds])
        hi = jnp.array([b[1] for b in bounds])
        J, g = _objective_and_grad(prob, z, s, objective)
        step = 0.02
        for it in range(outer_iters):
            gh = g[jnp.asarray(held)]
            if float(jnp.max(jnp.abs(gh))) == 0.0:
                break
            d = -gh / jnp.max(jnp.abs(gh)) * step
            trial_h = jnp.clip(s[jnp.asarray(held)] + d, lo, hi)
            if float(jnp.max(jnp.abs(trial_h - s[jnp.asarray(held)]))) < 1e-6:
                break
            s_try = s.at[jnp.asarray(held)].set(trial_h)
            z_try, ok_t, nit_t = _solve(prob, z, s_try, rtol, atol, max_steps)
            iters += int(nit_t)
            if not bool(ok_t):
                step *= 0.5
                continue
            J_try, g_try = _objective_and_grad(prob, z_try, s_try, objective)
            if float(J_try) < float(J):
                s, z, J, g, ok = s_try, z_try, J_try, g_try, ok_t
            else:
                step *= 0.5
            if callback is not None:
                callback(it, float(J))
        value = float(J)
    nodes, s_full = prob.unpack(z, s)
    u = shape_to_u(s_full)
    x1, _, beat_nodes, st = _wingbeat_jit(p, _f64(nodes[0]), _f64(u), int(steps), int(k))
    per = float(jnp.max(jnp.abs((x1 - nodes[0]) / state_scale(p, u))))
    # single-shooting pass through the same segments: its nodes vs the shooting nodes
    shoot = float(jnp.max(jnp.abs((beat_nodes - nodes) / state_scale(p, u))))
    status = Status.OK if (bool(ok) and int(st) == 0 and per <= 1e-9) else (
        Status.MAX_STEPS if int(st) != 0 else Status.NOT_CONVERGED)
    if objective == "feasibility":
        value = 0.0
    return LimitCycle(np.asarray(nodes[0]), np.asarray(u), np.asarray(s_full), np.asarray(nodes), per,
                      max(shoot, per), int(status), iters, objective, value)


def neutral_directions(x_star):
    """Generators of the hover symmetries at x*: translations in x, y, z and yaw about the global z axis.

    Returns:
        [4, 12] unit-free directions; each is an eigenvector of dP/dx with multiplier 1.
    """
    x = np.asarray(x_star)
    V = np.zeros((4, 12))
    V[0, 0] = V[1, 1] = V[2, 2] = 1.0
    V[3, [0, 1, 5, 6, 7]] = [-x[1], x[0], 1.0, -x[7], x[6]]
    return V


def floquet(p: HoverParams, x_star, u_star, *, steps: int = DEFAULT_STEPS, k: int = 1):
    """Floquet multipliers: eigenvalues of the monodromy matrix dP/dx at (x*, u*).

    The Poincare map uses the same discretisation as a limit cycle found with k
    segments of ``steps`` steps per kinematic sub-interval.

    Returns:
        dict: ``multipliers`` [12] complex, by decreasing modulus; ``neutral`` [12]
        bool, the four multipliers nearest 1 that belong to the neutral coordinates
        (x, y, z, yaw); ``neutral_residual``: max |A v - v| over the four symmetry
        generators v of :func:`neutral_directions`; ``A``, ``B``: dP/dx, dP/du.
    """
    _, A, B, _ = poincare_jacobians(p, x_star, u_star, steps, k)
    A = np.asarray(A)
    lam = np.linalg.eigvals(A)
    order = np.argsort(-np.abs(lam), kind="stable")
    lam = lam[order]
    neutral = np.zeros(12, bool)
    neutral[np.argsort(np.abs(lam - 1.0), kind="stable")[:4]] = True
    V = neutral_directions(x_star)
    res = float(np.max(np.abs(V @ A.T - V)))
    return dict(multipliers=lam, neutral=neutral, neutral_residual=res, A=A, B=np.asarray(B))
