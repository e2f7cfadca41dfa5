"""Four-bar flapping linkage: kinematics, transmission, symmetry design, inverse kinematics.

Vejdani et al. 2022, Sec. 2 (Figs. 1-4). Crank ``L1`` (driven by the motor at angle
``beta``), coupler ``L2``, rocker / wing gear ``L3`` and ground ``L4``. Coordinates:
the crank pivot ``O`` is at the origin, the rocker pivot ``R`` at ``(0, L4)``, the crank
tip at ``L1 (cos beta, sin beta)``. With these, eq. (1)

    phi = -asin((-L2^2 + W^2 + L3^2) / (2 W L3)) + gamma,
    W = sqrt(L1^2 + L4^2 - 2 L4 L1 sin beta),  gamma = atan(L1 cos beta / (L4 - L1 sin beta)),

is the polar angle of the rocker ``R -> D`` (``D`` = rocker tip). A gear stage of ratio
``gear_ratio`` (wing angle per rocker angle, Fig. 2) maps the rocker to the wing; the
wing angle is measured from mid-stroke, so it spans ``[-phi0, phi0]``.

Conventions: the motor turns with ``beta_dot > 0``; the *downstroke* is the half-cycle
on which the wing angle increases (from ``-phi0`` to ``+phi0``; Vejdani Sec. 5.1, where
the downstroke velocity ``phi_dot_0`` is positive), the *upstroke* the other one. All
angles are in radians, lengths in the unit of ``L1`` (SI metres from configs).

Everything is pure JAX, float64, jittable and vmappable over designs. Designs that do
not assemble give finite (clipped) kinematics and a :class:`flapjax.status.Status` of
``INFEASIBLE``; :func:`check_linkage` names the violated condition in words.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Float, Int

from ..status import Status

__all__ = [
    "Linkage",
    "make_linkage",
    "diagonal",
    "gamma",
    "asin_argument",
    "rocker_angle",
    "transmission",
    "transmission_eq2",
    "transmission_angle",
    "transmission_angle_range",
    "assembly_margins",
    "grashof",
    "check_linkage",
    "Stroke",
    "stroke",
    "wing_angle",
    "wing_kinematics",
    "half_stroke_beta",
    "j_design",
    "j_design_curves",
    "DesignProblem",
    "DesignResult",
    "design_constraints",
    "optimise_design",
    "baseline_nelder_mead",
    "local_check",
    "sample_starts",
    "split_cycle_profile",
    "MotorProfile",
    "inverse_kinematics",
    "integrate_crank",
    "forward_check",
    "max_feasible_stroke",
    "make_problem",
]

_EPS_ASIN = 1e-12


# --------------------------------------------------------------------------- kinematics


class Linkage(eqx.Module):
    """A four-bar linkage with a rocker-to-wing gear stage.

    Fields (scalars, or batched leading axes under ``vmap``):
        L1: crank length (m). L2: coupler (m). L3: rocker / wing gear arm (m).
        L4: ground link (m). gear_ratio: wing angle per rocker angle (-).
    """

    L1: Float[Array, "*b"]
    L2: Float[Array, "*b"]
    L3: Float[Array, "*b"]
    L4: Float[Array, "*b"]
    gear_ratio: Float[Array, "*b"]


def make_linkage(L1, L2, L3, L4, gear_ratio=1.0) -> Linkage:
    """Build a :class:`Linkage` from numbers (cast to float64 arrays)."""
    f = lambda v: jnp.asarray(v, dtype=jnp.float64)  # noqa: E731
    return Linkage(f(L1), f(L2), f(L3), f(L4), f(gear_ratio))


def diagonal(lk: Linkage, beta) -> Array:
    """W(beta): distance rocker pivot -> crank tip, ``sqrt(L1^2 + L4^2 - 2 L4 L1 sin beta)``
    (Vejdani et al., text after eq. (1))."""
    return jnp.sqrt(lk.L1**2 + lk.L4**2 - 2.0 * lk.L4 * lk.L1 * jnp.sin(beta))


def gamma(lk: Linkage, beta) -> Array:
    """gamma(beta) = atan(L1 cos beta / (L4 - L1 sin beta)) (Vejdani et al., Sec. 2);
    evaluated with ``atan2`` (identical while ``L4 > L1``)."""
    return jnp.arctan2(lk.L1 * jnp.cos(beta), lk.L4 - lk.L1 * jnp.sin(beta))


def asin_argument(lk: Linkage, beta) -> Array:
    """The argument ``(-L2^2 + W^2 + L3^2) / (2 W L3)`` of the asin in eq. (1);
    the linkage assembles at ``beta`` iff its modulus is <= 1."""
    W = diagonal(lk, beta)
    return (-(lk.L2**2) + W**2 + lk.L3**2) / (2.0 * W * lk.L3)


def rocker_angle(lk: Linkage, beta) -> Array:
    """Rocker (wing gear) angle phi(beta), Vejdani et al. eq. (1), in rad.

    The asin argument is clipped to ``[-1 + 1e-12, 1 - 1e-12]`` so that a design that
    does not assemble stays finite; such designs are flagged by :func:`assembly_margins`.
    """
    u = jnp.clip(asin_argument(lk, beta), -1.0 + _EPS_ASIN, 1.0 - _EPS_ASIN)
    return -jnp.arcsin(u) + gamma(lk, beta)


def transmission(lk: Linkage, beta) -> Array:
    """G(beta) = d phi / d beta of the rocker by forward-mode autodiff of eq. (1)."""
    beta = jnp.asarray(beta, dtype=jnp.float64)
    _, g = jax.jvp(lambda b: rocker_angle(lk, b), (beta,), (jnp.ones_like(beta),))
    return g


def _transmission_prime(lk: Linkage, beta) -> Array:
    """dG/dbeta (rocker), by forward-mode autodiff of the closed form eq. (2)."""
    beta = jnp.asarray(beta, dtype=jnp.float64)
    _, g = jax.jvp(lambda b: transmission_eq2(lk, b), (beta,), (jnp.ones_like(beta),))
    return g


def transmission_eq2(lk: Linkage, beta) -> Array:
    """G(beta) from the closed form of Vejdani et al. eq. (2), with G1 = gamma', G2 = W'."""
    L1, L2, L3, L4 = lk.L1, lk.L2, lk.L3, lk.L4
    W = diagonal(lk, beta)
    g = gamma(lk, beta)
    G1 = jnp.cos(g) ** 2 * (L1**2 - L1 * L4 * jnp.sin(beta)) / (L4 - L1 * jnp.sin(beta)) ** 2
    G2 = -L4 * L1 * jnp.cos(beta) / W
    phi = rocker_angle(lk, beta)
    num = -4.0 * W**2 * L3 * G2 + 2.0 * L3 * G2 * (-(L2**2) + L3**2 + W**2)
    return num / (4.0 * W**2 * L3**2 * jnp.cos(g - phi)) + G1


def transmission_angle(lk: Linkage, beta) -> Array:
    """Transmission angle mu(beta) between coupler and rocker (rad), by the law of
    cosines ``cos mu = (L2^2 + L3^2 - W^2) / (2 L2 L3)`` (clipped if it does not assemble)."""
    W = diagonal(lk, beta)
    c = (lk.L2**2 + lk.L3**2 - W**2) / (2.0 * lk.L2 * lk.L3)
    return jnp.arccos(jnp.clip(c, -1.0 + _EPS_ASIN, 1.0 - _EPS_ASIN))


def transmission_angle_range(lk: Linkage) -> tuple[Array, Array]:
    """(mu_min, mu_max) over the whole cycle in closed form (rad).

    mu is increasing in W, and W spans ``[L4 - L1, L4 + L1]`` (at ``beta = pi/2, 3pi/2``).
    """
    f = lambda W: jnp.arccos(  # noqa: E731
        jnp.clip((lk.L2**2 + lk.L3**2 - W**2) / (2.0 * lk.L2 * lk.L3), -1.0 + _EPS_ASIN, 1.0 - _EPS_ASIN)
    )
    return f(lk.L4 - lk.L1), f(lk.L4 + lk.L1)


def assembly_margins(lk: Linkage) -> Array:
    """Margins (m) that are all >= 0 iff the linkage assembles over the whole cycle,
    i.e. ``|asin argument of eq. (1)| <= 1`` for every beta with the crank turning fully:

        [L2 + L3 - (L4 + L1),  (L4 - L1) - |L2 - L3|,  L4 - L1].

    Together these are the Grashof crank-rocker condition with the crank shortest.
    Returns an array with a trailing axis of 3.
    """
    return jnp.stack(
        [lk.L2 + lk.L3 - lk.L4 - lk.L1, lk.L4 - lk.L1 - jnp.abs(lk.L2 - lk.L3), lk.L4 - lk.L1], axis=-1
    )


def grashof(lk: Linkage) -> str:
    """Grashof classification of a single (unbatched) linkage, as a string:
    ``"crank-rocker"`` (crank L1 shortest, s + l <= p + q: what a flapper needs),
    ``"double-crank"``, ``"rocker-crank"``, ``"double-rocker"`` or ``"non-Grashof"``."""
    L = [float(lk.L1), float(lk.L2), float(lk.L3), float(lk.L4)]
    s, l = min(L), max(L)
    if s + l > sum(L) - s - l + 1e-15:
        return "non-Grashof"
    i = int(np.argmin(L))
    return {0: "crank-rocker", 3: "double-crank", 1: "double-rocker", 2: "rocker-crank"}[i]


def check_linkage(lk: Linkage) -> list[str]:
    """Human-readable list of violated assembly conditions of one linkage ([] if it assembles).

    Each message names the condition: link lengths positive, the Grashof crank-rocker
    condition (crank shortest, s + l <= p + q) and ``|asin argument of eq. (1)| <= 1`` over
    the cycle, with the crank angle where it fails worst.
    """
    msgs = []
    L = {k: float(getattr(lk, k)) for k in ("L1", "L2", "L3", "L4")}
    if any(not np.isfinite(v) or v <= 0 for v in L.values()):
        return ["link lengths must be positive and finite"]
    if float(lk.gear_ratio) <= 0:
        msgs.append("gear_ratio must be positive")
    kind = grashof(lk)
    if kind != "crank-rocker":
        msgs.append(
            f"not a Grashof crank-rocker (it is {kind}): the crank L1 must be the shortest link "
            f"and s + l <= p + q, so that the motor can turn the crank fully"
        )
    beta = jnp.linspace(0.0, 2.0 * jnp.pi, 3601)
    if L["L4"] > L["L1"]:
        u = np.asarray(asin_argument(lk, beta))
        k = int(np.argmax(np.abs(u)))
        if abs(u[k]) > 1.0:
            msgs.append(
                f"|asin argument of eq. (1)| = {abs(u[k]):.4g} > 1 at beta = {np.degrees(float(beta[k])):.1f} deg: "
                f"the coupler cannot reach (needs |L2 - L3| <= L4 - L1 and L4 + L1 <= L2 + L3)"
            )
    return msgs


# --------------------------------------------------------------------------- stroke


class Stroke(eqx.Module):
    """Stroke extremes of a linkage (rocker angles, rad; crank angles, rad).

    Fields:
        beta_lo, beta_hi: crank angles at the bottom (phi min) and top (phi max) of the
            stroke, ``beta_lo in [0, 2pi)``, ``beta_hi in (beta_lo, beta_lo + 2pi)``.
            Downstroke: ``beta in [beta_lo, beta_hi]``; upstroke: ``[beta_hi, beta_lo + 2pi]``.
        phi_lo, phi_hi: rocker angles there (eq. (1)).
        stroke: wing stroke ``gear_ratio (phi_hi - phi_lo)`` = 2 phi0 (rad).
        downstroke_fraction: share of the crank revolution spent in the downstroke.
        status: ``Status.OK`` or ``Status.INFEASIBLE`` (does not assemble).
    """

    beta_lo: Float[Array, "*b"]
    beta_hi: Float[Array, "*b"]
    phi_lo: Float[Array, "*b"]
    phi_hi: Float[Array, "*b"]
    stroke: Float[Array, "*b"]
    downstroke_fraction: Float[Array, "*b"]
    status: Int[Array, "*b"]


def _toggle(lk: Linkage, d):
    """Crank angle of a toggle position (crank and coupler collinear, |OD| = d) on the
    branch of eq. (1), in closed form.

    The rocker tip D is where the circles |OD| = d and |RD| = L3 meet; of the two mirror
    points (x_D = +-...), the one on the branch of eq. (1) is the one with G(beta) = 0.
    """
    yD = (d**2 - lk.L3**2 + lk.L4**2) / (2.0 * lk.L4)
    xD = jnp.sqrt(jnp.maximum(d**2 - yD**2, 0.0))
    ext = d > 0.0  # extended (d = L2 + L1): crank along OD; folded (d = L2 - L1 < 0): opposite
    cand = []
    for sx in (1.0, -1.0):
        ang = jnp.arctan2(yD, sx * xD)
        cand.append(jnp.mod(jnp.where(ext, ang, ang + jnp.pi), 2.0 * jnp.pi))
    g0 = jnp.abs(transmission_eq2(lk, cand[0]))
    g1 = jnp.abs(transmission_eq2(lk, cand[1]))
    return jnp.where(g0 <= g1, cand[0], cand[1])


def _stroke_single(lk: Linkage) -> Stroke:
    # toggle positions: |OD| = L2 + L1 (extended) and |L2 - L1| (folded, sign marks it)
    b_a = jax.lax.stop_gradient(_toggle(lk, lk.L2 + lk.L1))
    b_b = jax.lax.stop_gradient(_toggle(lk, -(lk.L2 - lk.L1)))
    p_a, p_b = rocker_angle(lk, b_a), rocker_angle(lk, b_b)
    a_lo = p_a < p_b
    b_lo = jnp.where(a_lo, b_a, b_b)
    b_hi = jnp.where(a_lo, b_b, b_a)
    b_hi = b_lo + jnp.mod(b_hi - b_lo, 2.0 * jnp.pi)
    # envelope theorem: G = 0 at the extremes, so stop_gradient on beta is exact
    p_lo, p_hi = rocker_angle(lk, b_lo), rocker_angle(lk, b_hi)
    ok = jnp.all(assembly_margins(lk) > 0.0) & (p_hi > p_lo)
    st = jnp.where(ok, Status.OK, Status.INFEASIBLE).astype(jnp.int32)
    return Stroke(b_lo, b_hi, p_lo, p_hi, lk.gear_ratio * (p_hi - p_lo), (b_hi - b_lo) / (2.0 * jnp.pi), st)


def stroke(lk: Linkage) -> Stroke:
    """Stroke range and the downstroke/upstroke crank intervals of a linkage.

    The extremes are the toggle positions (crank and coupler collinear, G(beta) = 0 in
    eq. (2)), in closed form. Differentiable in the link lengths (envelope theorem).
    Batched linkages are handled by ``vmap`` over leading axes.
    """
    nb = jnp.ndim(lk.L1)
    f = _stroke_single
    for _ in range(nb):
        f = jax.vmap(f)
    return f(lk)


def wing_angle(lk: Linkage, beta, st: Stroke | None = None) -> Array:
    """Wing angle from mid-stroke, ``gear_ratio (phi(beta) - (phi_lo + phi_hi)/2)`` (rad)."""
    st = stroke(lk) if st is None else st
    return lk.gear_ratio * (rocker_angle(lk, beta) - 0.5 * (st.phi_lo + st.phi_hi))


def wing_kinematics(lk: Linkage, beta, beta_dot, beta_ddot, st: Stroke | None = None):
    """Wing angle, angular velocity and acceleration for a motor profile beta(t).

    ``phi_dot = n G(beta) beta_dot``, ``phi_ddot = n (G'(beta) beta_dot^2 + G(beta) beta_ddot)``
    with n the gear ratio (Vejdani et al. eq. (2) and its time derivative).

    Returns:
        (phi, phi_dot, phi_ddot) of the wing, rad, rad/s, rad/s^2.
    """
    G = transmission(lk, beta)
    Gp = _transmission_prime(lk, beta)
    n = lk.gear_ratio
    return wing_angle(lk, beta, st), n * G * beta_dot, n * (Gp * beta_dot**2 + G * beta_ddot)


def half_stroke_beta(lk: Linkage, st: Stroke, phi_wing, downstroke) -> Array:
    """Crank angle at which the wing is at ``phi_wing`` on the down- or upstroke.

    Inverts eq. (1) on one monotone branch by bracketed Newton (bisection fallback),
    starting from a linear interpolation of the branch. The result is differentiable in
    ``phi_wing`` and the link lengths by the implicit function theorem (one Newton step
    on the converged, stop-gradient root), valid away from the stroke reversals.

    Arguments:
        lk, st: the linkage and its :func:`stroke`.
        phi_wing: wing angle(s) from mid-stroke in ``[-stroke/2, stroke/2]`` (rad).
        downstroke: bool (array), True for the downstroke branch.

    Returns:
        beta (rad), in ``[beta_lo, beta_hi]`` (downstroke) or ``[beta_hi, beta_lo + 2pi]``.
    """
    phi_wing = jnp.asarray(phi_wing, dtype=jnp.float64)
    mid = 0.5 * (st.phi_lo + st.phi_hi)
    target = mid + phi_wing / lk.gear_ratio
    a = jnp.where(downstroke, st.beta_lo, st.beta_hi)
    c = jnp.where(downstroke, st.beta_hi, st.beta_lo + 2.0 * jnp.pi)
    s = (target - st.phi_lo) / (st.phi_hi - st.phi_lo)  # 0 at the bottom, 1 at the top
    s = jnp.clip(s, 0.0, 1.0)
    b0 = jnp.where(downstroke, a + s * (c - a), a + (1.0 - s) * (c - a))
    sign = jnp.where(downstroke, 1.0, -1.0)  # d phi/d beta sign on the branch

    tgt = jax.lax.stop_gradient(target)
    lks = jax.lax.stop_gradient(lk)

    def body(_, carry):
        b, lo, hi = carry
        r = rocker_angle(lks, b) - tgt
        g = transmission_eq2(lks, b)
        # r * sign > 0 means b is past the root
        past = r * sign > 0.0
        hi = jnp.where(past, b, hi)
        lo = jnp.where(past, lo, b)
        bn = b - r / jnp.where(g == 0.0, 1.0, g)
        inside = (bn >= lo) & (bn <= hi) & (g != 0.0)
        b = jnp.where(inside, bn, 0.5 * (lo + hi))
        return b, lo, hi

    shape = jnp.broadcast_shapes(jnp.shape(b0), jnp.shape(a), jnp.shape(c))
    a_ = jnp.broadcast_to(jax.lax.stop_gradient(a), shape)
    c_ = jnp.broadcast_to(jax.lax.stop_gradient(c), shape)
    b0 = jnp.broadcast_to(b0, shape)
    b, _, _ = jax.lax.fori_loop(0, 16, body, (jax.lax.stop_gradient(b0), a_, c_))
    b = jax.lax.stop_gradient(b)
    # one differentiable Newton step: exact first derivatives (implicit function theorem)
    g = transmission(lks, b)
    g = jnp.where(jnp.abs(g) < 1e-300, 1e-300, g)
    return b - (rocker_angle(lk, b) - target) / g


# --------------------------------------------------------------------------- design objective


def _gauss_legendre_theta(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    theta = 0.5 * np.pi * (x + 1.0)
    return jnp.asarray(theta), jnp.asarray(0.5 * np.pi * w)


def j_design_curves(lk: Linkage, n_nodes: int = 64, st: Stroke | None = None):
    """Downstroke and upstroke wing velocities at equal wing angle (constant beta_dot = 1 rad/s).

    The wing angle is parameterised as ``phi = -(stroke/2) cos theta``, ``theta in (0, pi)``
    at the Gauss-Legendre nodes; in theta both branches are analytic up to the stroke
    reversals (where ``phi_dot ~ sqrt(phi0 - |phi|)``), so the quadrature converges spectrally.

    Returns:
        (theta, weights, phi, phi_dot_DS, phi_dot_US), each of shape (n_nodes,)
        (phi_dot per unit beta_dot, i.e. n G(beta)).
    """
    st = stroke(lk) if st is None else st
    theta, w = _gauss_legendre_theta(n_nodes)
    phi = -0.5 * st.stroke * jnp.cos(theta)
    b_ds = half_stroke_beta(lk, st, phi, True)
    b_us = half_stroke_beta(lk, st, phi, False)
    n = lk.gear_ratio
    return theta, w, phi, n * transmission(lk, b_ds), n * transmission(lk, b_us)


def j_design(lk: Linkage, n_nodes: int = 64) -> Array:
    """Design objective J_design = int (phi_dot_US(phi) + phi_dot_DS(phi))^2 d phi at
    constant beta_dot = 1 rad/s (Vejdani et al., Sec. 2), in wing coordinates (rad^3).

    Down- and upstroke velocities are matched at equal wing angle by inverting eq. (1)
    on each branch; Gauss-Legendre quadrature in ``theta`` with ``phi = -phi0 cos theta``
    (``d phi = phi0 sin theta d theta``). Differentiable in the link lengths and gear ratio.
    The measured quadrature error is below 1e-12 relative at 64 nodes (tests/test_linkage.py).
    """
    st = stroke(lk)
    theta, w, _, gd, gu = j_design_curves(lk, n_nodes, st)
    return jnp.sum(w * (gd + gu) ** 2 * 0.5 * st.stroke * jnp.sin(theta))


# --------------------------------------------------------------------------- design problem


class DesignProblem(eqx.Module):
    """Link-length design (Vejdani et al., Sec. 2) with constraints.

    Full design vector ``x = (L2/L1, L3/L1, L4/L1, gear_ratio)``. Constraints: the wing
    stroke equals ``stroke`` (equality), the transmission angle stays within
    ``[mu_min, pi - mu_min]`` over the cycle (which implies assembly), and the box
    ``lo <= x <= hi``. The equality is eliminated: the optimiser moves the reduced vector
    ``y`` (``(L2/L1, L4/L1)`` with a fixed gear ratio, ``(L2/L1, L3/L1, L4/L1)`` with a free
    one) and :meth:`complete` solves the stroke equation for ``L3/L1`` (fixed gear, bracketed
    Newton) or the gear ratio (free gear, explicitly). ``y`` stays in its box exactly by a
    sine transform; the remaining inequalities go to an augmented Lagrangian.

    Fields:
        L1: crank length (m), fixes the scale. stroke: target wing stroke 2 phi0 (rad).
        mu_min: smallest transmission angle (rad). lo, hi: bounds on x, shape (4,) (the
        gear entries equal the fixed ratio when not free). j_ref: objective scale.
        free_gear, n_nodes: static.
    """

    L1: Float[Array, ""]
    stroke: Float[Array, ""]
    mu_min: Float[Array, ""]
    lo: Float[Array, " 4"]
    hi: Float[Array, " 4"]
    j_ref: Float[Array, ""]
    free_gear: bool = eqx.field(static=True, default=False)
    n_nodes: int = eqx.field(static=True, default=64)

    @property
    def reduced_index(self) -> tuple:
        return (0, 1, 2) if self.free_gear else (0, 2)

    def linkage(self, x) -> Linkage:
        """The linkage of full design vector(s) x (..., 4)."""
        return Linkage(jnp.broadcast_to(self.L1, x[..., 0].shape), self.L1 * x[..., 0], self.L1 * x[..., 1],
                       self.L1 * x[..., 2], x[..., 3])

    def x_of(self, lk: Linkage):
        """Full design vector of a linkage."""
        return jnp.stack([lk.L2 / lk.L1, lk.L3 / lk.L1, lk.L4 / lk.L1, lk.gear_ratio], axis=-1)

    def y_of(self, x):
        return jnp.stack([x[..., i] for i in self.reduced_index], axis=-1)

    def y_lo(self):
        return self.lo[jnp.asarray(self.reduced_index)]

    def y_hi(self):
        return self.hi[jnp.asarray(self.reduced_index)]

    def to_y(self, z):
        lo, hi = self.y_lo(), self.y_hi()
        return lo + (hi - lo) * 0.5 * (1.0 + jnp.sin(z))

    def to_z(self, y):
        lo, hi = self.y_lo(), self.y_hi()
        return jnp.arcsin(jnp.clip(2.0 * (y - lo) / (hi - lo) - 1.0, -1.0, 1.0))

    def complete(self, y):
        """Full design vector from a reduced one, solving the stroke equality."""
        if self.free_gear:
            x = jnp.concatenate([y, jnp.ones(1)])
            sw = stroke(self.linkage(x)).stroke  # rocker swing at gear ratio 1
            return x.at[3].set(self.stroke / jnp.where(sw > 0.0, sw, 1.0))
        n = self.lo[3]
        r2, r4 = y[0], y[1]

        def h(r3):
            return stroke(self.linkage(jnp.stack([r2, r3, r4, n]))).stroke - self.stroke

        # r3 interval on which the linkage assembles (crank-rocker), within the box
        a = jnp.maximum(self.lo[1], jnp.maximum(r4 + 1.0 - r2, r2 - r4 + 1.0)) + 1e-9
        c = jnp.minimum(self.hi[1], r2 + r4 - 1.0) - 1e-9
        a_, c_ = jax.lax.stop_gradient(a), jax.lax.stop_gradient(c)

        def body(_, carry):
            r, lo_, hi_ = carry
            v, dv = jax.jvp(h, (r,), (jnp.ones_like(r),))
            past = v < 0.0  # the swing decreases with the rocker length
            hi_ = jnp.where(past, r, hi_)
            lo_ = jnp.where(past, lo_, r)
            rn = r - v / jnp.where(dv == 0.0, 1.0, dv)
            inside = (rn >= lo_) & (rn <= hi_) & (dv < 0.0)
            return jnp.where(inside, rn, 0.5 * (lo_ + hi_)), lo_, hi_

        r0 = 0.5 * (a_ + c_)
        r3, _, _ = jax.lax.fori_loop(0, 30, body, (jax.lax.stop_gradient(r0), a_, c_))
        r3 = jax.lax.stop_gradient(jnp.clip(r3, a_, c_))
        # one differentiable Newton step (implicit function theorem) where solved
        res, dv = jax.jvp(h, (r3,), (jnp.ones_like(r3),))
        dv = jax.lax.stop_gradient(dv)
        solved = jnp.abs(jax.lax.stop_gradient(res)) < 1e-8
        r3 = jnp.where(solved, r3 - res / jnp.where(dv == 0.0, -1.0, dv), r3)
        return jnp.stack([r2, r3, r4, n])


def make_problem(L1, stroke_rad, mu_min_rad, gear_ratio, ratio_lo, ratio_hi, *, free_gear=False,
                 gear_lo=1.0, gear_hi=3.0, n_nodes=64, reference: Linkage | None = None) -> DesignProblem:
    """Build a :class:`DesignProblem` (ratio bounds as scalars or 3-vectors; SI units).

    ``reference`` (e.g. the initial design) sets the objective scale ``j_ref``.
    """
    lo = list(np.broadcast_to(np.asarray(ratio_lo, float), (3,))) + [float(gear_lo if free_gear else gear_ratio)]
    hi = list(np.broadcast_to(np.asarray(ratio_hi, float), (3,))) + [float(gear_hi if free_gear else gear_ratio)]
    p = DesignProblem(jnp.asarray(L1, jnp.float64), jnp.asarray(stroke_rad, jnp.float64),
                      jnp.asarray(mu_min_rad, jnp.float64), jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(1.0),
                      free_gear=bool(free_gear), n_nodes=int(n_nodes))
    if reference is not None:
        jr = float(j_design(reference, n_nodes))
        p = eqx.tree_at(lambda q: q.j_ref, p, jnp.asarray(jr if jr > 0 else 1.0))
    return p


def design_constraints(problem: DesignProblem, x):
    """Constraint values of a full design vector x.

    Returns:
        (h, g): ``h = [stroke(x) - stroke_target]`` (rad, equality) and
        ``g = [mu_min - mu_lo, mu_hi - (pi - mu_min), lo - x (4), x - hi (4)]`` (<= 0
        feasible; rad for the transmission angle, ratios for the box), with (mu_lo, mu_hi)
        the transmission-angle range of :func:`transmission_angle_range`.
    """
    lk = problem.linkage(x)
    st = stroke(lk)
    mlo, mhi = transmission_angle_range(lk)
    h = jnp.stack([st.stroke - problem.stroke])
    # outside assembly the clipped angles saturate: add the raw margins so that the
    # constraint keeps pointing back to the feasible set
    m = jnp.maximum(-jnp.min(assembly_margins(lk)) / problem.L1, 0.0)
    g = jnp.concatenate([jnp.stack([problem.mu_min - mlo + m, mhi - (jnp.pi - problem.mu_min) + m]),
                         problem.lo - x, x - problem.hi])
    return h, g


def _violation(problem, x):
    h, g = design_constraints(problem, x)
    return jnp.maximum(jnp.max(jnp.abs(h)), jnp.max(jnp.maximum(g, 0.0)))


def _objective(problem, x):
    return j_design(problem.linkage(x), problem.n_nodes) / problem.j_ref


class DesignResult(eqx.Module):
    """Result of :func:`optimise_design`, batched over starts (leading axis S).

    Fields:
        x: full design vectors (S, 4) = (L2/L1, L3/L1, L4/L1, gear ratio). J: J_design
        (S,). violation: max constraint violation (S,). evaluations: objective
        (value-and-gradient) evaluations per start (S,). status: Status codes (S,).
        best: index of the best feasible start. history_J, history_violation,
        history_evals: per L-BFGS iteration (S, K), padded with the last value.
        wall_s: wall time of the whole vmapped multi-start run (excluding compilation).
        compile_s: approximate compilation time (first call minus a timed run).
    """

    x: Float[Array, "S 4"]
    J: Float[Array, " S"]
    violation: Float[Array, " S"]
    evaluations: Int[Array, " S"]
    status: Int[Array, " S"]
    best: Int[Array, ""]
    history_J: Float[Array, "S K"]
    history_violation: Float[Array, "S K"]
    history_evals: Int[Array, "S K"]
    wall_s: float = eqx.field(static=True, default=0.0)
    compile_s: float = eqx.field(static=True, default=0.0)


class _Inner(NamedTuple):
    z: Array
    value: Array
    grad: Array
    state: object
    k: Array
    evals: Array
    gnorm: Array
    df: Array
    hZ: Array
    hE: Array
    pos: Array


def _alm_single(problem: DesignProblem, z0, n_outer: int, max_inner: int, tol: float, feas_tol: float):
    """Augmented-Lagrangian method with an optax L-BFGS inner solver, for one start.

    Merit (Nocedal & Wright, eq. 17.65): ``J/J_ref + lam h + rho/2 h^2
    + sum (max(0, nu + rho g)^2 - nu^2) / (2 rho)``, as a function of the sine-transformed
    reduced variables. Inner L-BFGS stops at ``|grad| <= tol``, a relative decrease below
    1e-13, or ``max_inner`` iterations; then the multipliers are updated, and rho grows 10x
    when the violation did not fall 4x. Stops once the violation is below ``feas_tol``.
    """
    K = n_outer * max_inner
    ng = 10

    def merit(z, lam, nu, rho):
        x = problem.complete(problem.to_y(z))
        J = _objective(problem, x)
        h, g = design_constraints(problem, x)
        pen = jnp.sum(lam * h) + 0.5 * rho * jnp.sum(h**2)
        pen = pen + jnp.sum(jnp.maximum(0.0, nu + rho * g) ** 2 - nu**2) / (2.0 * rho)
        return J + pen

    opt = optax.lbfgs(linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=20, store_grad=True))

    def outer_cond(carry):
        return (carry[5] < n_outer) & (carry[4] > feas_tol)

    def outer(carry):
        z, lam, nu, rho, prev_v, j, evals, hZ, hE, pos = carry
        fun = lambda zz: merit(zz, lam, nu, rho)  # noqa: E731
        # one value-and-gradient here; afterwards the line search (store_grad=True) returns
        # them at the accepted point, so every objective evaluation is a line-search trial
        v0, g0 = jax.value_and_grad(fun)(z)

        def cond(c: _Inner):
            return (c.k < max_inner) & (c.gnorm > tol) & (c.df > 1e-13)

        def body(c: _Inner):
            upd, state2 = opt.update(c.grad, c.state, c.z, value=c.value, grad=c.grad, value_fn=fun)
            z2 = optax.apply_updates(c.z, upd)
            ev = c.evals + jnp.asarray(optax.tree_utils.tree_get(state2, "num_linesearch_steps"), jnp.int32)
            g2 = optax.tree_utils.tree_get(state2, "grad")
            v2 = optax.tree_utils.tree_get(state2, "value")
            df = jnp.abs(c.value - v2) / (1.0 + jnp.abs(c.value))
            return _Inner(z2, v2, g2, state2, c.k + 1, ev, jnp.linalg.norm(g2), df, c.hZ.at[c.pos].set(z2),
                          c.hE.at[c.pos].set(ev), jnp.minimum(c.pos + 1, K - 1))

        c0 = _Inner(z, v0, g0, opt.init(z), jnp.asarray(0), evals + 1, jnp.linalg.norm(g0), jnp.asarray(jnp.inf),
                    hZ, hE, pos)
        c = jax.lax.while_loop(cond, body, c0)
        x = problem.complete(problem.to_y(c.z))
        h, g = design_constraints(problem, x)
        v = jnp.maximum(jnp.max(jnp.abs(h)), jnp.max(jnp.maximum(g, 0.0)))
        lam = lam + rho * h
        nu = jnp.maximum(0.0, nu + rho * g)
        rho = jnp.where((v > 0.25 * prev_v) & (v > feas_tol), jnp.minimum(rho * 10.0, 1e9), rho)
        return (c.z, lam, nu, rho, v, j + 1, c.evals, c.hZ, c.hE, c.pos)

    hZ = jnp.broadcast_to(z0, (K,) + z0.shape)
    hE = jnp.zeros((K,), jnp.int32)
    init = (z0, jnp.zeros(1), jnp.zeros(ng), jnp.asarray(100.0), jnp.asarray(jnp.inf), jnp.asarray(0),
            jnp.asarray(0, jnp.int32), hZ, hE, jnp.asarray(0))
    z, lam, nu, rho, v, j, evals, hZ, hE, pos = jax.lax.while_loop(outer_cond, outer, init)
    idx = jnp.arange(K)
    last = jnp.maximum(pos - 1, 0)
    hZ = jnp.where((idx < pos)[:, None], hZ, hZ[last])
    hE = jnp.where(idx < pos, hE, hE[last])
    return z, evals, hZ, hE


def optimise_design(problem: DesignProblem, x0, *, n_outer: int = 8, max_inner: int = 40,
                    tol: float = 1e-7, feas_tol: float = 1e-9) -> DesignResult:
    """Gradient-based multi-start design of L1..L4 (and the gear ratio if free).

    Stroke equality eliminated (:meth:`DesignProblem.complete`), box bounds by a sine
    transform, transmission-angle (and gear-ratio) inequalities by an augmented
    Lagrangian, inner problems by optax L-BFGS (zoom line search); vmapped over starts.

    Arguments:
        problem: the :class:`DesignProblem`.
        x0: starting full design vectors, shape (S, 4) (see :func:`sample_starts`).
        n_outer, max_inner: multiplier updates and L-BFGS iterations per update.
        tol: gradient-norm tolerance of the inner problems; feas_tol: target violation.

    Returns:
        A :class:`DesignResult`; ``status`` is ``INFEASIBLE`` where a start ends with a
        violation > 1e-6, ``NOT_CONVERGED`` if the objective is not finite.
    """
    x0 = jnp.asarray(x0, jnp.float64)
    z0 = problem.to_z(problem.y_of(x0))
    # optax's L-BFGS mixes int32/int64 internally: trace it under standard promotion
    with jax.numpy_dtype_promotion("standard"):
        tc = time.perf_counter()
        jax.block_until_ready(_optimise_jit(problem, z0, n_outer, max_inner, tol, feas_tol))  # compile + warm-up
        compile_s = time.perf_counter() - tc
        t0 = time.perf_counter()
        z, evals, hZ, hE = jax.block_until_ready(_optimise_jit(problem, z0, n_outer, max_inner, tol, feas_tol))
        wall = time.perf_counter() - t0
    S, K = hE.shape
    x, J, viol, hJ, hV = _post_jit(problem, z, hZ)
    status = jnp.where(~jnp.isfinite(J), Status.NOT_CONVERGED, jnp.where(viol > 1e-6, Status.INFEASIBLE, Status.OK))
    status = status.astype(jnp.int32)
    score = jnp.where(status == Status.OK, J, jnp.inf)
    best = jnp.where(jnp.any(status == Status.OK), jnp.argmin(score), jnp.argmin(viol))
    return DesignResult(x, J, viol, evals, status, best, hJ, hV, hE, wall_s=wall, compile_s=compile_s - wall)


@eqx.filter_jit
def _post_jit(problem, z, hZ):
    S, K = hZ.shape[:2]
    allz = jnp.concatenate([z, hZ.reshape(S * K, -1)])
    allx = jax.vmap(lambda zz: problem.complete(problem.to_y(zz)))(allz)
    J = jax.vmap(lambda xx: j_design(problem.linkage(xx), problem.n_nodes))(allx)
    V = jax.vmap(lambda xx: _violation(problem, xx))(allx)
    return allx[:S], J[:S], V[:S], J[S:].reshape(S, K), V[S:].reshape(S, K)


@eqx.filter_jit
def _optimise_jit(problem, z0, n_outer, max_inner, tol, feas_tol):
    f = lambda z: _alm_single(problem, z, n_outer, max_inner, tol, feas_tol)  # noqa: E731
    return jax.vmap(f)(z0)


def sample_starts(problem: DesignProblem, n: int, seed: int = 0) -> np.ndarray:
    """``n`` starting full design vectors (S, 4): uniform reduced vectors in the box whose
    completed design (stroke equality solved) is feasible with 1e-3 rad margin on the
    transmission angle (rejection sampling, deterministic in ``seed``)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(problem.y_lo()), np.asarray(problem.y_hi())
    comp = jax.jit(jax.vmap(problem.complete))
    out = []
    for _ in range(50):
        y = rng.uniform(lo, hi, size=(max(8 * n, 64), lo.size))
        x = comp(jnp.asarray(y))
        h, g = jax.vmap(lambda xx: design_constraints(problem, xx))(x)
        ok = (np.abs(np.asarray(h[:, 0])) < 1e-9) & np.all(np.asarray(g[:, :2]) < -1e-3, axis=1) \
            & np.all(np.asarray(g[:, 2:]) <= 0.0, axis=1)
        out.extend(np.asarray(x)[ok])
        if len(out) >= n:
            break
    if len(out) < n:
        raise ValueError("could not sample feasible starting designs within the bounds")
    return np.asarray(out[:n])


def baseline_nelder_mead(problem: DesignProblem, x0, *, penalty: float = 100.0, xatol: float = 1e-10,
                         fatol: float = 1e-14, maxfev: int = 4000, eliminate: bool = True) -> dict:
    """Derivative-free baseline on the same problem: scipy Nelder-Mead over the same
    sine-transformed reduced variables (same elimination of the stroke equality), with the
    constraints as an exact penalty ``J/J_ref + penalty (|h| + sum max(g, 0))``, from each
    start in ``x0`` (S, 4). With ``eliminate=False`` it moves all of L2/L1, L3/L1, L4/L1
    (and a free gear ratio) and the stroke equality is penalised too.

    Returns:
        dict with ``x`` (S, 4), ``J`` (S,), ``violation`` (S,), ``evaluations`` (S,),
        ``wall_s`` (total, excluding compilation), ``best`` (index) and ``history_merit``
        (merit per evaluation of the best run).
    """
    import scipy.optimize

    idx = jnp.asarray((0, 1, 2, 3) if problem.free_gear else (0, 1, 2))
    lo, hi = problem.lo[idx], problem.hi[idx]

    def to_x(z):
        if eliminate:
            return problem.complete(problem.to_y(z))
        v = lo + (hi - lo) * 0.5 * (1.0 + jnp.sin(z))
        return v if problem.free_gear else jnp.concatenate([v, problem.lo[3:]])

    @jax.jit
    def f_all(z):
        x = to_x(z)
        h, g = design_constraints(problem, x)
        J = _objective(problem, x)
        viol = jnp.maximum(jnp.max(jnp.abs(h)), jnp.max(jnp.maximum(g, 0.0)))
        return J + penalty * (jnp.sum(jnp.abs(h)) + jnp.sum(jnp.maximum(g, 0.0))), x, J * problem.j_ref, viol

    if eliminate:
        z0s = np.asarray(problem.to_z(problem.y_of(jnp.asarray(x0))))
    else:
        z0s = np.asarray(jnp.arcsin(jnp.clip(2.0 * (jnp.asarray(x0)[:, idx] - lo) / (hi - lo) - 1.0, -1.0, 1.0)))
    f_all(jnp.asarray(z0s[0]))  # compile outside the timing
    xs, Js, vs, evs, hists = [], [], [], [], []
    t0 = time.perf_counter()
    for z0 in z0s:
        hist = []

        def f(z):
            v = float(f_all(jnp.asarray(z))[0])
            hist.append(v)
            return v

        r = scipy.optimize.minimize(f, z0, method="Nelder-Mead",
                                    options=dict(xatol=xatol, fatol=fatol, maxfev=maxfev, maxiter=maxfev))
        _, xb, Jb, vb = f_all(jnp.asarray(r.x))
        xs.append(np.asarray(xb))
        Js.append(float(Jb))
        vs.append(float(vb))
        evs.append(int(r.nfev))
        hists.append(hist)
    wall = time.perf_counter() - t0
    Js_a, vs_a = np.asarray(Js), np.asarray(vs)
    score = np.where(vs_a <= 1e-6, Js_a, np.inf)
    best = int(np.argmin(score)) if np.isfinite(score).any() else int(np.argmin(vs_a))
    return dict(x=np.asarray(xs), J=Js_a, violation=vs_a, evaluations=np.asarray(evs), wall_s=wall, best=best,
                history_merit=np.asarray(hists[best]))


@eqx.filter_jit
def _eval_x(problem, X):
    """J_design and constraint violation of a batch of full design vectors."""
    J = jax.vmap(lambda xx: j_design(problem.linkage(xx), problem.n_nodes))(X)
    return J, jax.vmap(lambda xx: _violation(problem, xx))(X)


@eqx.filter_jit
def _eval_y(problem, Y):
    """J_design and violation of a batch of reduced vectors, completed onto the stroke equality."""
    return _eval_x(problem, jax.vmap(problem.complete)(Y))


def local_check(problem: DesignProblem, x, *, n_dirs: int = 200, radii=(1e-2, 1e-3, 1e-4), seed: int = 0) -> dict:
    """Probe feasible neighbours of a design for a lower J_design.

    Random unit directions in the reduced variables, scaled by each radius (relative to
    the box size), completed onto the stroke equality (:meth:`DesignProblem.complete`),
    and kept if they meet every constraint (violation <= 1e-9).

    Returns:
        dict with ``feasible`` (number of feasible neighbours), ``better`` (how many have a
        lower J by more than 1e-12 relative), ``min_rel_change`` (min (J_n - J)/J), ``J``.
    """
    x = jnp.asarray(x, jnp.float64)
    y = np.asarray(problem.y_of(x))
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_dirs, y.size))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    span = np.asarray(problem.y_hi() - problem.y_lo())
    cand = jnp.asarray(np.concatenate([y[None, :]] + [y + r * span * d for r in radii]))
    Jn, viol = (np.asarray(v) for v in _eval_y(problem, cand))
    J0, Jn, viol = float(Jn[0]), Jn[1:], viol[1:]
    feas = (viol <= 1e-9) & np.isfinite(Jn)
    rel = (Jn[feas] - J0) / J0
    return dict(feasible=int(feas.sum()), better=int((rel < -1e-12).sum()),
                min_rel_change=float(rel.min()) if rel.size else float("nan"), J=J0)


# --------------------------------------------------------------------------- inverse kinematics


def split_cycle_profile(t, t_seg, stroke_rad):
    """Split-cycle wing kinematics of Vejdani et al. Sec. 5.1 / Fig. 7 (one wing).

    The velocity is piecewise linear: 0 -> phi_dot_0 over t1, -> 0 over t2 (downstroke,
    phi from -phi0 to +phi0), -> phi_dot_1 over t3, -> 0 over t4 (upstroke), with
    ``2 phi0 = 0.5 (t1 + t2) phi_dot_0 = -0.5 (t3 + t4) phi_dot_1``; periodic in t.

    Arguments:
        t: times (s). t_seg: (t1, t2, t3, t4) (s). stroke_rad: 2 phi0 (rad).

    Returns:
        (phi, phi_dot, phi_ddot, downstroke) arrays; phi from mid-stroke; ``phi_ddot`` is
        the one-sided (forward) acceleration at a segment boundary.
    """
    t1, t2, t3, t4 = [jnp.asarray(v, jnp.float64) for v in t_seg]
    T = t1 + t2 + t3 + t4
    S = jnp.asarray(stroke_rad, jnp.float64)
    v0 = 2.0 * S / (t1 + t2)
    v1 = -2.0 * S / (t3 + t4)
    tau = jnp.mod(jnp.asarray(t, jnp.float64), T)
    a1, a2, a3, a4 = v0 / t1, -v0 / t2, v1 / t3, -v1 / t4
    e1, e2, e3 = t1, t1 + t2, t1 + t2 + t3
    s1 = tau
    s2 = tau - e1
    s3 = tau - e2
    s4 = tau - e3
    p1 = -0.5 * S + 0.5 * a1 * s1**2
    pe1 = -0.5 * S + 0.5 * a1 * t1**2
    p2 = pe1 + v0 * s2 + 0.5 * a2 * s2**2
    p3 = 0.5 * S + 0.5 * a3 * s3**2
    pe3 = 0.5 * S + 0.5 * a3 * t3**2
    p4 = pe3 + v1 * s4 + 0.5 * a4 * s4**2
    seg = jnp.where(tau < e1, 0, jnp.where(tau < e2, 1, jnp.where(tau < e3, 2, 3)))
    phi = jnp.select([seg == 0, seg == 1, seg == 2], [p1, p2, p3], p4)
    pd = jnp.select([seg == 0, seg == 1, seg == 2], [a1 * s1, v0 + a2 * s2, a3 * s3], v1 + a4 * s4)
    pdd = jnp.select([seg == 0, seg == 1, seg == 2], [a1 + 0.0 * tau, a2 + 0.0 * tau, a3 + 0.0 * tau], a4 + 0.0 * tau)
    return phi, pd, pdd, seg < 2


class MotorProfile(eqx.Module):
    """Motor command implied by a wing profile (:func:`inverse_kinematics`).

    Fields (arrays over time): beta (rad, unwrapped), beta_dot (rad/s), beta_ddot
    (rad/s^2), wing_torque (N m, load at the wing), motor_torque (N m), power (W),
    status (Status per sample).
    """

    beta: Float[Array, " N"]
    beta_dot: Float[Array, " N"]
    beta_ddot: Float[Array, " N"]
    wing_torque: Float[Array, " N"]
    motor_torque: Float[Array, " N"]
    power: Float[Array, " N"]
    status: Int[Array, " N"]


def _beta_dot_from(lk, st, beta, phi_dot, phi_ddot, g_tol):
    n = lk.gear_ratio
    G = transmission(lk, beta)
    Gp = _transmission_prime(lk, beta)
    safeG = jnp.where(jnp.abs(G) > g_tol, G, 1.0)
    regular = phi_dot / (n * safeG)
    # at a stroke reversal G = phi_dot = 0: phi_ddot = n G' beta_dot^2 (l'Hopital)
    ratio = phi_ddot / (n * jnp.where(Gp == 0.0, 1.0, Gp))
    at_rev = jnp.sqrt(jnp.maximum(ratio, 0.0))
    return jnp.where(jnp.abs(G) > g_tol, regular, at_rev), G, Gp


def inverse_kinematics(lk: Linkage, phi, phi_dot, phi_ddot, downstroke, *, wing_inertia=0.0,
                       aero_damping=0.0, wing_torque=None, rotor_inertia=0.0, g_tol: float = 1e-7) -> MotorProfile:
    """Motor speed profile beta_dot(t) that produces a wing profile phi_dot(t), by
    inverting Vejdani et al. eq. (2): ``beta_dot = phi_dot / (n G(beta))`` with beta from
    eq. (1) on the right half-stroke; at the reversals (G = 0) the limit
    ``beta_dot = sqrt(phi_ddot / (n G'(beta)))``.

    The wing load torque is ``wing_torque`` if given, else
    ``wing_inertia phi_ddot + aero_damping phi_dot |phi_dot|`` (quadratic aerodynamic
    damping). The motor torque follows from power balance through the (massless, ideal)
    linkage, ``tau_m = n G(beta) tau_w + rotor_inertia beta_ddot``.

    Arguments:
        lk: the linkage. phi, phi_dot, phi_ddot: wing angle from mid-stroke (rad) and its
        derivatives, arrays over time. downstroke: bool array (which half-stroke).

    Returns:
        A :class:`MotorProfile`; ``beta_ddot = (phi_ddot/n - G' beta_dot^2)/G`` (0/0 at a
        reversal, where it is replaced by linear interpolation from the neighbours).
        ``status`` is ``INFEASIBLE`` where ``|phi|`` exceeds the linkage's half-stroke
        by more than 1e-9 rad or beta_dot is negative (the motor would reverse).
    """
    st = stroke(lk)
    phi = jnp.asarray(phi, jnp.float64)
    beta = half_stroke_beta(lk, st, jnp.clip(phi, -0.5 * st.stroke, 0.5 * st.stroke), downstroke)
    # exactly at a reversal the branch inverse is a double root: use the toggle angle
    at_lo = phi <= -0.5 * st.stroke + 1e-13
    at_hi = phi >= 0.5 * st.stroke - 1e-13
    beta = jnp.where(at_lo, jnp.where(downstroke, st.beta_lo, st.beta_lo + 2.0 * jnp.pi), beta)
    beta = jnp.where(at_hi, st.beta_hi, beta)
    bd, G, Gp = _beta_dot_from(lk, st, beta, phi_dot, phi_ddot, g_tol)
    n = lk.gear_ratio
    good = jnp.abs(G) > 1e-4
    bdd = jnp.where(good, (phi_ddot / n - Gp * bd**2) / jnp.where(good, G, 1.0), 0.0)
    idx = jnp.arange(bdd.shape[0], dtype=jnp.float64)
    bdd = jnp.where(good, bdd, jnp.interp(idx, jnp.where(good, idx, jnp.inf), bdd))
    tau_w = wing_inertia * phi_ddot + aero_damping * phi_dot * jnp.abs(phi_dot) if wing_torque is None else wing_torque
    tau_m = n * G * tau_w + rotor_inertia * bdd
    bad = (jnp.abs(phi) > 0.5 * st.stroke + 1e-9) | (bd < 0.0) | ~jnp.isfinite(bd) | (st.status != Status.OK)
    status = jnp.where(bad, Status.INFEASIBLE, Status.OK).astype(jnp.int32)
    # unwrap beta into a monotone sequence over time
    beta_u = jnp.mod(beta - st.beta_lo, 2.0 * jnp.pi)
    jumps = jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.where(jnp.diff(beta_u) < -jnp.pi, 2.0 * jnp.pi, 0.0))])
    beta_u = st.beta_lo + beta_u + jumps
    return MotorProfile(beta_u, bd, bdd, tau_w, tau_m, tau_m * bd, status)


def integrate_crank(lk: Linkage, beta0, beta_dot_fn, t_edges, n_gl: int = 24):
    """Integrate a crank speed ``beta_dot_fn(t)`` forward in time (the forward check of
    :func:`inverse_kinematics`): composite Gauss-Legendre quadrature on the intervals
    ``t_edges`` (where beta_dot is smooth), then the wing motion by eqs. (1)-(2).

    Returns:
        (beta, phi_dot) at ``t_edges``: beta (rad) and ``n G(beta) beta_dot`` (rad/s).
    """
    x, w = np.polynomial.legendre.leggauss(n_gl)
    t_edges = jnp.asarray(t_edges, jnp.float64)
    a, b = t_edges[:-1], t_edges[1:]
    tn = 0.5 * (b - a)[:, None] * (jnp.asarray(x)[None, :] + 1.0) + a[:, None]
    vals = beta_dot_fn(tn.ravel()).reshape(tn.shape)
    inc = jnp.sum(vals * jnp.asarray(w)[None, :], axis=1) * 0.5 * (b - a)
    beta = beta0 + jnp.concatenate([jnp.zeros(1), jnp.cumsum(inc)])
    return beta, lk.gear_ratio * transmission(lk, beta) * beta_dot_fn(t_edges)


def forward_check(lk: Linkage, t_seg, stroke_rad, *, n_sub: int = 8, n_gl: int = 24) -> dict:
    """Forward check of :func:`inverse_kinematics` on split-cycle kinematics.

    The motor speed beta_dot(t) from the inverse is integrated in time from the bottom of
    the stroke (Gauss-Legendre on ``n_sub`` sub-intervals of each of the four segments,
    where beta_dot is smooth), and the wing motion it produces by eqs. (1)-(2) is
    compared with the requested one at the interval edges.

    Returns:
        dict with ``rel_error`` (max |phi_dot - requested| / max |requested|),
        ``phi_error`` (max |phi - requested|, rad) and ``samples``.
    """
    t1, t2, t3, t4 = [float(v) for v in t_seg]
    bounds = np.cumsum([0.0, t1, t2, t3, t4])
    edges = np.concatenate([np.linspace(bounds[i], bounds[i + 1], n_sub + 1)[:-1] for i in range(4)] + [bounds[-1:]])
    pd_fwd, pd_req, phi_fwd, phi_req = _forward_core(lk, jnp.asarray(t_seg, jnp.float64), jnp.asarray(stroke_rad),
                                                     jnp.asarray(edges), n_gl)
    rel = float(jnp.max(jnp.abs(pd_fwd - pd_req)) / jnp.max(jnp.abs(pd_req)))
    return dict(rel_error=rel, phi_error=float(jnp.max(jnp.abs(phi_fwd - phi_req))), samples=int(edges.size))


@eqx.filter_jit
def _forward_core(lk, t_seg, stroke_rad, edges, n_gl):
    st = stroke(lk)
    t_seg = tuple(t_seg[i] for i in range(4))

    def bdot(tt):
        phi, pd, pdd, ds = split_cycle_profile(tt, t_seg, stroke_rad)
        return inverse_kinematics(lk, phi, pd, pdd, ds).beta_dot

    beta, _ = integrate_crank(lk, st.beta_lo, bdot, edges, n_gl)
    phi_req, pd_req, _, _ = split_cycle_profile(edges, t_seg, stroke_rad)
    # the wing motion produced: eq. (1) and n G(beta) beta_dot (eq. (2)) along the integrated beta
    pd_fwd = lk.gear_ratio * transmission(lk, beta) * bdot(edges)
    return pd_fwd, pd_req, wing_angle(lk, beta, st), phi_req


def max_feasible_stroke(problem: DesignProblem, n_grid: int = 24) -> float:
    """Largest wing stroke (rad) over a grid of the box that meets the transmission-angle
    limits (the free gear ratio at its upper bound): used to reject unreachable strokes."""
    lo, hi = np.asarray(problem.lo), np.asarray(problem.hi)
    g = [np.linspace(lo[i], hi[i], n_grid) for i in range(3)]
    R2, R3, R4 = np.meshgrid(*g, indexing="ij")
    x = np.stack([R2.ravel(), R3.ravel(), R4.ravel(), np.full(R2.size, hi[3])], axis=1)
    lk = problem.linkage(jnp.asarray(x))
    st = stroke(lk)
    mlo, mhi = transmission_angle_range(lk)
    ok = (np.asarray(jnp.min(assembly_margins(lk), axis=-1)) > 0) & (np.asarray(mlo) >= float(problem.mu_min)) \
        & (np.asarray(mhi) <= np.pi - float(problem.mu_min))
    s = np.asarray(st.stroke)[ok]
    return float(s.max()) if s.size else 0.0
