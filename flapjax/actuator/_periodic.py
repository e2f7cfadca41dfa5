"""Periodic steady states of eq. (11) by harmonic balance, differentiated implicitly.

Under u = V cos(Ωt) the steady response of Zhang & Deng eq. (11) is periodic in
τ = Ωt and, because |φ̇|φ̇ is odd and the forcing has only the first harmonic,
contains only odd harmonics (φ(τ + π) = −φ(τ)):

    φ(τ) = Σ_{k = 1, 3, 5, ...} a_k cos kτ + b_k sin kτ.

The coefficients solve the Galerkin residual of eq. (11) on the retained
harmonics: linear terms exactly, the quadratic damping by Gauss-Legendre
quadrature between the zeros of φ̇ (where it is smooth). Newton's method starts from the analytic first-harmonic
estimate of eq. (31) with the linear-model phase, so there is no transient at
all; derivatives of the solution come from the implicit function theorem
(``jax.lax.custom_root``), not from unrolling the iterations.

Mean lift and the mean powers follow exactly from the harmonics (Parseval);
the stroke and velocity amplitudes are the maxima of the cycle (Sec. IV-D),
located by Newton on the series.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _theory as rz
from ._model import System
from ..linalg import linear_solve
from ..status import Status

__all__ = ["HarmonicOptions", "solve_harmonics", "reconstruct", "steady_state_harmonic", "current_peak"]


class HarmonicOptions(eqx.Module):
    """Static options of the harmonic-balance solver.

    Fields:
        harmonics: number of odd harmonics kept (1, 3, ..., 2H−1).
        quadrature: Gauss-Legendre nodes on the half cycle between zero crossings of φ̇.
        newton_steps: Newton steps taken (quadratic convergence: 4–5 suffice from the
            analytic start for the Table I systems).
        residual_tol: relative residual above which a solution is ``not_converged``.
        lapack: use LAPACK for the Newton solves (:func:`flapjax.linalg.linear_solve`: on one
            device, or everywhere when :func:`flapjax.linalg.batched_lapack`; plain-jnp Gaussian
            elimination otherwise). The design optimiser turns it off: batched LAPACK kernels
            inside its nested vmapped loops wedged XLA:CPU's thread pool (:mod:`flapjax.linalg`).
    """

    harmonics: int = eqx.field(static=True, default=10)
    quadrature: int = eqx.field(static=True, default=24)
    newton_steps: int = eqx.field(static=True, default=5)
    residual_tol: float = eqx.field(static=True, default=1e-9)
    lapack: bool = eqx.field(static=True, default=True)


def _odd(H: int):
    return 2.0 * jnp.arange(H, dtype=jnp.float64) + 1.0


def _deriv(c, t, H: int, order: int):
    """d^order φ/dτ^order at phase t (scalar), from the coefficients."""
    k = _odd(H)
    a, b = c[:H], c[H:]
    # d^n/dτ^n of cos kτ = k^n cos(kτ + nπ/2); of sin kτ = k^n sin(kτ + nπ/2)
    shift = order * jnp.pi / 2
    return jnp.sum(k**order * (a * jnp.cos(k * t + shift) + b * jnp.sin(k * t + shift)))


def _zero_of_derivative(c, H: int, order: int, t0):
    """A zero of d^order φ/dτ^order near ``t0``, by Newton (5 iterations: quadratic
    convergence from the first-harmonic guess)."""

    def step(t, _):
        f = _deriv(c, t, H, order)
        df = _deriv(c, t, H, order + 1)
        return t - f / jnp.where(df != 0, df, 1.0), None

    t, _ = jax.lax.scan(step, t0, None, length=5)
    return t


def _velocity_zero(c, H: int):
    """A zero of dφ/dτ (a stroke reversal), from the first-harmonic guess b₁ cos τ − a₁ sin τ = 0."""
    return _zero_of_derivative(c, H, 1, jnp.arctan2(c[H], c[0]))


def _acceleration_zero(c, H: int):
    """A zero of d²φ/dτ² (mid-stroke), from the first-harmonic guess a₁ cos τ + b₁ sin τ = 0."""
    return _zero_of_derivative(c, H, 2, jnp.arctan2(-c[0], c[H]))


@functools.lru_cache(maxsize=None)
def _sample_basis(H: int, n: int):
    tau = 2 * np.pi * np.arange(n) / n
    k = 2.0 * np.arange(H) + 1.0
    return np.cos(np.outer(tau, k)), np.sin(np.outer(tau, k)), k


def _sign_changes(c, H: int, order: int, n: int = 64):
    """Number of sign changes of d^order φ/dτ^order over one cycle (n samples)."""
    C, S, k = (jnp.asarray(x) for x in _sample_basis(H, n))
    a, b = c[:H], c[H:]
    if order == 1:
        d = C @ (k * b) - S @ (k * a)
    else:
        d = -(C @ (k**2 * a) + S @ (k**2 * b))
    return jnp.sum(jnp.sign(d) != jnp.sign(jnp.roll(d, 1)))


@functools.lru_cache(maxsize=None)
def _gauss_half(H: int, Q: int):
    """Constant Gauss-Legendre nodes x on [0, π], weights, and cos(kx), sin(kx) for odd k."""
    x, w = np.polynomial.legendre.leggauss(Q)
    x = 0.5 * np.pi * (x + 1.0)
    k = 2.0 * np.arange(H) + 1.0
    return x, 0.5 * np.pi * w, np.cos(np.outer(x, k)), np.sin(np.outer(x, k))


def _rotate(c, t, H: int):
    """Coefficients of φ(t + x) as a series in x (rotate harmonic k by kt)."""
    k = _odd(H)
    a, b = c[:H], c[H:]
    ct, st = jnp.cos(k * t), jnp.sin(k * t)
    return a * ct + b * st, b * ct - a * st


def _half_cycle_velocity(c, Omega, H: int, Q: int):
    """φ̇ at the Gauss nodes of the half cycle [τ_z, τ_z + π] between zeros of φ̇, with the nodes.

    The boundary terms of d/dc vanish (the integrands are ∝ φ̇² there), so τ_z is
    treated as a constant for differentiation.
    """
    tz = jax.lax.stop_gradient(_velocity_zero(c, H))
    x, w, Cx, Sx = _gauss_half(H, Q)
    ar, br = _rotate(c, tz, H)
    k = _odd(H)
    v = Omega * (jnp.asarray(Cx) @ (k * br) - jnp.asarray(Sx) @ (k * ar))
    return v, tz, jnp.asarray(w), jnp.asarray(Cx), jnp.asarray(Sx)


def _residual(c, args):
    """Galerkin residual of eq. (11) on the odd harmonics, scaled by K_u V (dimensionless).

    Linear terms are projected exactly; the quadratic damping B_s2|φ̇|φ̇ by
    Gauss-Legendre quadrature on a half cycle between zeros of φ̇ (the integrand is
    smooth there, so the quadrature converges exponentially; the half-wave
    symmetry φ(τ+π) = −φ(τ) gives the other half). The quadrature runs in the
    shifted variable x = τ − τ_z with constant node matrices, and the projections
    are rotated back.
    """
    s, V, Omega, H, Q = args
    k = _odd(H)
    a, b = c[:H], c[H:]
    stiff = s.K_s - s.J_s * Omega**2 * k**2
    lin_a = stiff * a + s.B_s1 * Omega * k * b
    lin_b = stiff * b - s.B_s1 * Omega * k * a
    lin_a = lin_a.at[0].add(-s.K_u * V)
    v, tz, w, Cx, Sx = _half_cycle_velocity(c, Omega, H, Q)
    f = (2 / jnp.pi) * w * s.B_s2 * jnp.abs(v) * v
    pa, pb = f @ Cx, f @ Sx  # projections on cos kx, sin kx
    ct, st = jnp.cos(k * tz), jnp.sin(k * tz)
    # cos k(x + t) = cos kx cos kt − sin kx sin kt ; sin k(x + t) = sin kx cos kt + cos kx sin kt
    nl_a = pa * ct - pb * st
    nl_b = pb * ct + pa * st
    return jnp.concatenate([lin_a + nl_a, lin_b + nl_b]) / (s.K_u * V)


def initial_coefficients(s: System, V, Omega, H: int):
    """First-harmonic start from eq. (31) and the linear-model phase: φ = A cos(τ + ∠G)."""
    A = rz.amplitude_seed(Omega, s, V)
    ph = rz.phase(A, Omega, s)
    a = jnp.zeros(H).at[0].set(A * jnp.cos(ph))
    b = jnp.zeros(H).at[0].set(-A * jnp.sin(ph))
    return jnp.concatenate([a, b])


def _residual_and_jacobian(c, args):
    """The residual of :func:`_residual` and its Jacobian ∂R/∂c in closed form.

    With τ_z held fixed (as in the residual), ∂v/∂c is a constant-node matrix times the
    per-harmonic rotation, and ∂(B_s2|v|v)/∂v = 2B_s2|v|, so the Jacobian costs one
    (2H × Q)(Q × 2H) product instead of 2H Jacobian-vector products.
    """
    s, V, Omega, H, Q = args
    k = _odd(H)
    a, b = c[:H], c[H:]
    stiff = s.K_s - s.J_s * Omega**2 * k**2
    damp = s.B_s1 * Omega * k
    v, tz, w, Cx, Sx = _half_cycle_velocity(c, Omega, H, Q)
    ct, st = jnp.cos(k * tz), jnp.sin(k * tz)
    f = (2 / jnp.pi) * w * s.B_s2 * jnp.abs(v) * v
    pa, pb = f @ Cx, f @ Sx
    lin_a = (stiff * a + damp * b).at[0].add(-s.K_u * V)
    lin_b = stiff * b - damp * a
    R = jnp.concatenate([lin_a + pa * ct - pb * st, lin_b + pb * ct + pa * st])
    # ∂v/∂a, ∂v/∂b (Q × H) and the projections' Jacobians (H × 2H)
    dv = Omega * jnp.concatenate([-Cx * (k * st) - Sx * (k * ct), Cx * (k * ct) - Sx * (k * st)], axis=1)
    g = ((2 / jnp.pi) * w * s.B_s2 * 2 * jnp.abs(v))[:, None] * dv
    dpa, dpb = Cx.T @ g, Sx.T @ g
    Jnl = jnp.concatenate([ct[:, None] * dpa - st[:, None] * dpb, ct[:, None] * dpb + st[:, None] * dpa], axis=0)
    Jlin = jnp.block([[jnp.diag(stiff), jnp.diag(damp)], [jnp.diag(-damp), jnp.diag(stiff)]])
    scale = 1.0 / (s.K_u * V)
    return R * scale, (Jlin + Jnl) * scale


def solve_harmonics(s: System, V, Omega, opts: HarmonicOptions = HarmonicOptions()):
    """Harmonic-balance coefficients (a_1, a_3, ..., b_1, b_3, ...) of the steady state.

    Newton's method with a fixed number of steps (``opts.newton_steps``) from the
    analytic first-harmonic estimate; convergence is then judged per element by the
    relative residual. The solution is differentiated by the implicit function
    theorem (``jax.lax.custom_root``: dc/dθ = −(∂R/∂c)⁻¹ ∂R/∂θ), never through the
    iterations. (A fixed trip count instead of a tolerance-driven while-loop keeps a
    sharded batch free of cross-device communication; see the README.)

    Returns:
        ``(coefficients, status, relative_residual)``.
    """
    Omega = jnp.asarray(Omega, dtype=jnp.float64)
    V = jnp.asarray(V, dtype=jnp.float64)
    H, Q = opts.harmonics, opts.quadrature
    args = (s, V, Omega, H, Q)
    c0 = jax.lax.stop_gradient(initial_coefficients(s, V, Omega, H))
    f = lambda c: _residual(c, args)

    def newton(f_, c_init):
        def step(c, _):
            r, J = _residual_and_jacobian(c, args)
            return c - linear_solve(J, r, opts.lapack), None

        c, _ = jax.lax.scan(step, c_init, None, length=opts.newton_steps)
        return c

    def tangent_solve(g, y):
        return linear_solve(jax.jacfwd(g)(y), y, opts.lapack)

    c = jax.lax.custom_root(f, c0, newton, tangent_solve)
    cs = jax.lax.stop_gradient(c)
    res = jnp.max(jnp.abs(f(cs)))
    # the half-cycle quadrature and the extrema assume one stroke reversal and one
    # mid-stroke per half cycle: φ̇ and φ̈ each change sign exactly twice per cycle
    simple = (_sign_changes(cs, H, 1) == 2) & (_sign_changes(cs, H, 2) == 2)
    finite = jnp.all(jnp.isfinite(cs))
    ok = simple & finite & (res < opts.residual_tol)
    bad = jnp.where(finite, Status.NOT_CONVERGED, Status.UNSTABLE)
    return c, jnp.where(ok, Status.OK, bad).astype(jnp.int32), res


def reconstruct(c, tau, H: int):
    """φ, dφ/dτ, d²φ/dτ² at phases ``tau`` from the coefficients."""
    k = 2.0 * jnp.arange(H, dtype=jnp.float64) + 1.0
    a, b = c[:H], c[H:]
    ck, sk = jnp.cos(jnp.outer(tau, k)), jnp.sin(jnp.outer(tau, k))
    phi = ck @ a + sk @ b
    d1 = ck @ (k * b) - sk @ (k * a)
    d2 = -(ck @ (k**2 * a) + sk @ (k**2 * b))
    return phi, d1, d2


def current_peak(c, s: System, V, Omega, H: int):
    """Peak motor current max_τ |I_a(τ)| of the steady state (A).

    Voltage drive: I_a = (V cos τ − K_a N_g Ω dφ/dτ)/R_a (eq. (8) with L_a = 0), itself an
    odd-harmonic series; its extremum is located on 64 samples and refined by Newton
    (the location is stationary, so its sensitivity drops out). Current drive: I_a = V cos τ.
    """
    if s.drive != "voltage":
        return jnp.abs(V) * jnp.ones_like(c[0])
    k = _odd(H)
    a, b = c[:H], c[H:]
    g = s.K_a * s.N_g * Omega / s.R_a
    aI = jnp.where(k == 1.0, V / s.R_a, 0.0) - g * k * b
    bI = g * k * a
    cI = jnp.concatenate([aI, bI])
    C, S, _ = (jnp.asarray(x) for x in _sample_basis(H, 64))
    samples = C @ aI + S @ bI
    t0 = 2 * jnp.pi * jnp.argmax(jnp.abs(samples)).astype(jnp.float64) / 64
    t = jax.lax.stop_gradient(_zero_of_derivative(cI, H, 1, jax.lax.stop_gradient(t0)))
    return jnp.abs(_deriv(cI, t, H, 0))


def steady_state_harmonic(s: System, V, Omega, opts: HarmonicOptions = HarmonicOptions()):
    """Steady-state metrics from the harmonic-balance solution (same fields as the transient path).

    The stroke amplitude is |φ| at the stroke reversal (φ̇ = 0) and the velocity
    amplitude |φ̇| at mid-stroke (φ̈ = 0), both located by Newton on the series;
    by the half-wave symmetry these are the maxima over the cycle (Sec. IV-D).

    Returns:
        ``dict`` with amplitude_rad, velocity_amplitude_rad_s, phase_rad, lift_mean_N,
        power_electrical_W, power_aero_W, power_mechanical_W, efficiency, current_peak_A,
        residual, status.
    """
    H = opts.harmonics
    c, status, res = solve_harmonics(s, V, Omega, opts)
    a, b = c[:H], c[H:]
    k = _odd(H)
    t_rev = jax.lax.stop_gradient(_velocity_zero(c, H))
    t_mid = jax.lax.stop_gradient(_acceleration_zero(c, H))
    # (the extremum locations are stationary points: their sensitivities drop out)
    A = jnp.abs(_deriv(c, t_rev, H, 0))
    Av = Omega * jnp.abs(_deriv(c, t_mid, H, 1))
    v2 = Omega**2 * jnp.sum(k**2 * (a**2 + b**2)) / 2  # mean φ̇² (Parseval)
    u_v = V * Omega * b[0] / 2  # mean u φ̇
    if s.drive == "voltage":
        p_el = V**2 / (2 * s.R_a) - s.K_a * s.N_g * u_v / s.R_a
    else:
        p_el = s.R_a * V**2 / 2 + s.K_a * s.N_g * u_v
    p_mech = s.K_u * u_v - s.B_s1 * v2
    vq, _, wq, _, _ = _half_cycle_velocity(c, Omega, H, opts.quadrature)
    p_aero = s.B_s2 * jnp.sum(wq * jnp.abs(vq) ** 3) / jnp.pi  # mean |φ̇|³ over a half cycle
    return dict(
        amplitude_rad=A,
        velocity_amplitude_rad_s=Av,
        phase_rad=jnp.arctan2(-b[0], a[0]),
        lift_mean_N=s.lift_gain * v2,
        power_electrical_W=p_el,
        power_aero_W=p_aero,
        power_mechanical_W=p_mech,
        efficiency=p_aero / p_el,
        current_peak_A=current_peak(c, s, V, Omega, H),
        residual=res,
        status=status,
    )
