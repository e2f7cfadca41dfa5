"""Four-bar flapping linkage: kinematics (eqs. (1)-(2)), transmission, stroke and J_design.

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

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ..status import Status

__all__ = ["Linkage", "make_linkage", "diagonal", "gamma", "asin_argument", "rocker_angle", "transmission",
           "transmission_prime", "transmission_eq2", "transmission_angle", "transmission_angle_range",
           "assembly_margins", "grashof", "check_linkage", "Stroke", "stroke", "wing_angle", "wing_kinematics",
           "half_stroke_beta", "j_design", "j_design_curves"]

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
    return Linkage(*(jnp.asarray(v, jnp.float64) for v in (L1, L2, L3, L4, gear_ratio)))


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


def transmission_prime(lk: Linkage, beta) -> Array:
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
    Gp = transmission_prime(lk, beta)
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
    Spectral convergence: 32 and 64 nodes agree to 1e-12 relative, and 64 nodes match scipy's adaptive
    quadrature to 1e-8 (``tests/linkage/test_linkage.py::test_j_design_against_scipy_and_quadrature_convergence``).
    """
    st = stroke(lk)
    theta, w, _, gd, gu = j_design_curves(lk, n_nodes, st)
    return jnp.sum(w * (gd + gu) ** 2 * 0.5 * st.stroke * jnp.sin(theta))
