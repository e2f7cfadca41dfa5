"""Inverse kinematics of the four-bar linkage: the motor profile for split-cycle wing kinematics.

Vejdani et al. 2022, Sec. 5.1 / Fig. 7: the wing velocity is piecewise linear in time
(:func:`split_cycle_profile`); inverting eq. (2) gives the crank speed that produces it
(:func:`inverse_kinematics`), checked by integrating it forward (:func:`forward_check`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ..compilation import program
from ..status import Status
from ._kinematics import Linkage, half_stroke_beta, stroke, transmission, transmission_prime, wing_angle

__all__ = ["split_cycle_profile", "MotorProfile", "inverse_kinematics", "integrate_crank", "forward_check"]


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
    Gp = transmission_prime(lk, beta)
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


@program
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
