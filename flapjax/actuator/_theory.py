"""Analytic resonance theory (Zhang & Deng 2017, Sec. III).

All functions take the lumped :class:`~flapjax.actuator._model.System` of eq. (11) and
the drive amplitude ``V`` (volts for voltage drive, amperes for current drive),
work in SI units and rad/s, and are pure, jittable, vmappable and
differentiable. Printed misprints corrected (see the seeds README): 8/(3π) in
eqs. (18) and (42); the inner root of eq. (33); the peak equations are (31) with
(34) solved together (eqs. (36)-(37) as printed are dimensionally inconsistent).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, Float

from ._model import System
from ..linalg import ImplicitAdjoint
from ..status import Status

__all__ = [
    "natural_frequency",
    "perturbation_parameters",
    "slow_flow",
    "frequency_response_residual",
    "amplitude_multiple_scales",
    "amplitude_natural",
    "equivalent_damping",
    "total_linear_damping",
    "damping_ratio",
    "damped_frequency",
    "amplitude",
    "amplitude_residual",
    "amplitude_seed",
    "phase",
    "peak",
    "peak_linear",
    "power_aero_mean",
    "power_electrical_mean",
    "efficiency",
    "lift_mean",
    "linearisation_error",
    "linearisation_error_min",
    "Prediction",
    "predict",
]

_FOUR_3PI = 4.0 / (3.0 * jnp.pi)


def natural_frequency(s: System):
    """ω_n = √(K_s/J_s) in rad/s (Sec. III-A)."""
    return jnp.sqrt(s.K_s / s.J_s)


def perturbation_parameters(s: System, V):
    """(ε, μ, k) of eq. (13): ε = B_s2/J_s, μ = B_s1/(2 J_s ε), k = K_u V/(J_s ε)."""
    eps = s.B_s2 / s.J_s
    mu = s.B_s1 / (2.0 * s.J_s * eps)
    k = s.K_u * V / (s.J_s * eps)
    return eps, mu, k


def slow_flow(A, gamma, sigma, s: System, V):
    """Slow-flow equations (16): (dA/dT₁, dγ/dT₁) with T₁ = εt.

    dA/dT₁ = −μA − (4/3π) A|A| ω_n + k/(2ω_n) sin γ,
    A dγ/dT₁ = Aσ − k/(2ω_n) cos γ.
    """
    _, mu, k = perturbation_parameters(s, V)
    wn = natural_frequency(s)
    dA = -mu * A - _FOUR_3PI * A * jnp.abs(A) * wn + k / (2 * wn) * jnp.sin(gamma)
    dg = sigma - k / (2 * wn) * jnp.cos(gamma) / A
    return dA, dg


def frequency_response_residual(A, Omega, s: System, V):
    """Residual of the frequency-response equation (17), with σ = (Ω − ω_n)/ε.

    A² [(μ + (4/3π) A ω_n)² + σ²] − k²/(4ω_n²).
    """
    eps, mu, k = perturbation_parameters(s, V)
    wn = natural_frequency(s)
    sigma = (Omega - wn) / eps
    return A**2 * ((mu + _FOUR_3PI * A * wn) ** 2 + sigma**2) - k**2 / (4 * wn**2)


def amplitude_natural(s: System, V):
    """A_n, the closed-form amplitude at Ω = ω_n, eq. (38):

    A_n ω_n = 2 V K_u / (B_s1 + √(B_s1² + 4 B_2 V K_u)).
    """
    wn = natural_frequency(s)
    return 2 * V * s.K_u / (s.B_s1 + jnp.sqrt(s.B_s1**2 + 4 * s.B_2 * V * s.K_u)) / wn


def equivalent_damping(A, Omega, s: System):
    """B_1 = (8/3π) B_s2 Ω A = B_2 Ω A (equal mean power, Sec. III-B)."""
    return s.B_2 * Omega * A


def total_linear_damping(A, Omega, s: System):
    """B_l = B_s1 + B_2 Ω A, the damping of the linear model (25)."""
    return s.B_s1 + equivalent_damping(A, Omega, s)


def damping_ratio(s: System, V, A=None, Omega=None):
    """ξ = B_l/(2√(J_s K_s)), eq. (26); by default at ω_n with A = A_n."""
    if Omega is None:
        Omega = natural_frequency(s)
    if A is None:
        A = amplitude_natural(s, V)
    return total_linear_damping(A, Omega, s) / (2 * jnp.sqrt(s.J_s * s.K_s))


def damped_frequency(s: System, V):
    """ω_d = ω_n √(1 − ξ²) with ξ at ω_n (Sec. III-B-2)."""
    return natural_frequency(s) * jnp.sqrt(1 - damping_ratio(s, V) ** 2)


def _log_gain_residual(logA, Omega, s: System, V):
    # log of eq. (30): log A + ½ log[(K_s − J_sΩ²)² + B_l²Ω²] − log(K_u V) = 0.
    A = jnp.exp(logA)
    D = (s.K_s - s.J_s * Omega**2) ** 2 + (total_linear_damping(A, Omega, s) * Omega) ** 2
    return logA + 0.5 * jnp.log(D) - jnp.log(s.K_u * V)


def amplitude_residual(A, Omega, s: System, V):
    """Residual of the amplitude equation (31), scaled by (K_u V)²:

    [B_2²Ω⁴A⁴ + 2B_s1B_2Ω³A³ + (K_s² + J_s²Ω⁴)A² + (B_s1² − 2J_sK_s)Ω²A²] / (K_u V)² − 1.
    """
    B2 = s.B_2
    lhs = (
        B2**2 * Omega**4 * A**4
        + 2 * s.B_s1 * B2 * Omega**3 * A**3
        + (s.K_s**2 + s.J_s**2 * Omega**4) * A**2
        + (s.B_s1**2 - 2 * s.J_s * s.K_s) * Omega**2 * A**2
    )
    return lhs / (s.K_u * V) ** 2 - 1.0


_NEWTON = optx.Newton(rtol=1e-13, atol=1e-13)
_IFT = ImplicitAdjoint()  # the implicit derivative without lineax's checked solves (no host callback)


def amplitude(Omega, s: System, V, *, return_status: bool = False):
    """Steady amplitude A(Ω) of the equivalent-linear model, root of eq. (31).

    Solved in log A with optimistix Newton (the residual is strictly monotone in
    log A, so the root is unique); differentiable by the implicit function theorem.

    Arguments:
        Omega: drive frequency, rad/s.
        s: lumped system. V: drive amplitude.
        return_status: also return a :class:`~flapjax.status.Status` code.

    Returns:
        A in rad (and the status if asked).
    """
    Omega = jnp.asarray(Omega, dtype=jnp.float64)
    # Start from the smaller of the two asymptotes (spring/inertia and quadratic damping).
    a1 = s.K_u * V / jnp.sqrt((s.K_s - s.J_s * Omega**2) ** 2 + (s.B_s1 * Omega) ** 2)
    a2 = jnp.sqrt(s.K_u * V / s.B_2) / Omega
    y0 = jnp.log(jnp.minimum(a1, a2))
    sol = optx.root_find(
        lambda y, args: _log_gain_residual(y, *args), _NEWTON, y0, args=(Omega, s, V), throw=False, max_steps=200,
        adjoint=_IFT,
    )
    A = jnp.exp(sol.value)
    if return_status:
        ok = (sol.result == optx.RESULTS.successful) & jnp.isfinite(A)
        return A, jnp.where(ok, Status.OK, Status.NOT_CONVERGED).astype(jnp.int32)
    return A


def amplitude_seed(Omega, s: System, V, iterations: int = 12):
    """A(Ω) of eq. (31) by a fixed number of Newton steps in log A (no data-dependent loop).

    Used to seed the steady-state solvers: inside a sharded batch a fixed trip count needs
    no cross-device communication. Monotone convergence from the smaller asymptote;
    12 steps reach machine precision for the Table I systems. Not differentiated
    (callers stop gradients through the seed).
    """
    Omega = jnp.asarray(Omega, dtype=jnp.float64)
    a1 = s.K_u * V / jnp.sqrt((s.K_s - s.J_s * Omega**2) ** 2 + (s.B_s1 * Omega) ** 2)
    a2 = jnp.sqrt(s.K_u * V / s.B_2) / Omega
    y0 = jnp.log(jnp.minimum(a1, a2))
    f = lambda y: _log_gain_residual(y, Omega, s, V)

    def step(y, _):
        r, dr = jax.jvp(f, (y,), (jnp.ones_like(y),))
        return y - r / dr, None

    y, _ = jax.lax.scan(step, y0, None, length=iterations)
    return jnp.exp(y)


def amplitude_multiple_scales(Omega, s: System, V):
    """Amplitude from the frequency-response equation (17) (valid near ω_n), by Newton in log A."""
    A0 = amplitude_natural(s, V)

    def res(y, args):
        A = jnp.exp(y)
        eps, mu, k = perturbation_parameters(s, V)
        wn = natural_frequency(s)
        sigma = (Omega - wn) / eps
        return y + 0.5 * jnp.log((mu + _FOUR_3PI * A * wn) ** 2 + sigma**2) - jnp.log(k / (2 * wn))

    sol = optx.root_find(res, _NEWTON, jnp.log(A0), throw=False, max_steps=200, adjoint=_IFT)
    return jnp.exp(sol.value)


def phase(A, Omega, s: System):
    """∠G(jΩ) of the linear model (26) with B_l(A, Ω): φ = A cos(Ωt + ∠G) for u = V cos Ωt."""
    return -jnp.arctan2(total_linear_damping(A, Omega, s) * Omega, s.K_s - s.J_s * Omega**2)


def peak(s: System, V, *, return_status: bool = False):
    """The corrected peak (ω_p, A_p): eqs. (31) and (34) solved together.

    Eq. (34) is ∂/∂Ω of eq. (31) at dA/dΩ = 0:
    2(B_2²A² + J_s²)Ω² + 3B_s1B_2AΩ + (B_s1² − 2J_sK_s) = 0.
    Solved with optimistix Newton from (ω_n, A_n), in log variables.

    Returns:
        (ω_p in rad/s, A_p in rad) and optionally the status.
    """
    wn = natural_frequency(s)
    An = amplitude_natural(s, V)

    def res(y, args):
        lw, la = y
        W, A = wn * jnp.exp(lw), jnp.exp(la)
        r1 = _log_gain_residual(la, W, s, V)
        r2 = (2 * (s.B_2**2 * A**2 + s.J_s**2) * W**2 + 3 * s.B_s1 * s.B_2 * A * W + (s.B_s1**2 - 2 * s.J_s * s.K_s)) / (
            s.J_s * s.K_s
        )
        return jnp.stack([r1, r2])

    sol = optx.root_find(res, _NEWTON, jnp.stack([jnp.zeros(()), jnp.log(An)]), throw=False, max_steps=200,
                         adjoint=_IFT)
    Wp, Ap = wn * jnp.exp(sol.value[0]), jnp.exp(sol.value[1])
    if return_status:
        ok = (sol.result == optx.RESULTS.successful) & jnp.isfinite(Wp) & jnp.isfinite(Ap)
        return Wp, Ap, jnp.where(ok, Status.OK, Status.NOT_CONVERGED).astype(jnp.int32)
    return Wp, Ap


def peak_linear(s: System, V):
    """The linear-theory peak ω_n √(1 − 2ξ²), ξ at ω_n (Sec. III-B-2)."""
    return natural_frequency(s) * jnp.sqrt(1 - 2 * damping_ratio(s, V) ** 2)


def power_aero_mean(A, Omega, s: System):
    """Stroke-averaged aerodynamic power (4/3π) B_s2 (AΩ)³, eq. (42) (corrected)."""
    return _FOUR_3PI * s.B_s2 * (A * Omega) ** 3


def power_electrical_mean(A, Omega, s: System, V, velocity_phase=None):
    """Mean electrical input power for a sinusoidal response.

    Voltage drive: V²/(2R_a) − (N_g K_a/R_a)(V AΩ/2) cos θ_v; at ω_n, θ_v = 0 and
    this is eq. (43). Current drive: R_a I²/2 + N_g K_a (I AΩ/2) cos θ_v.
    θ_v is the phase of φ̇ relative to u (∠G + π/2; default from the linear model).
    """
    if velocity_phase is None:
        velocity_phase = phase(A, Omega, s) + jnp.pi / 2
    c = jnp.cos(velocity_phase)
    if s.drive == "voltage":
        return 0.5 * (V / s.R_a - s.N_g * s.K_a / s.R_a * Omega * A * c) * V
    return 0.5 * s.R_a * V**2 + 0.5 * s.N_g * s.K_a * V * Omega * A * c


def efficiency(A, Omega, s: System, V, velocity_phase=None):
    """Mean efficiency P̄_d/P̄_total, eq. (44) (aerodynamic over electrical power)."""
    return power_aero_mean(A, Omega, s) / power_electrical_mean(A, Omega, s, V, velocity_phase)


def lift_mean(A, Omega, s: System):
    """F̄_L = ¼ ρ_a C̄_L R_w³ c̄ r̂2² (AΩ)² (Sec. III-B, observation 2), in N."""
    return 0.5 * s.lift_gain * (A * Omega) ** 2


def linearisation_error(A, Omega, B_1, s: System):
    """Err of eq. (23): mean squared damping-torque error of B_1 φ̇ against B_s2 φ̇|φ̇|."""
    v = A * Omega
    return v**2 / 2 * (B_1**2 + 0.75 * s.B_s2**2 * v**2 - 16 / (3 * jnp.pi) * B_1 * s.B_s2 * v)


def linearisation_error_min(A, Omega, s: System):
    """Err_min = (3/4 − (8/3π)²)(B_s2 Ω A)², eq. (24), at B_1 = B_2 Ω A.

    (Eq. (24) as printed drops the factor ½ from eq. (23); we keep it, so this
    equals :func:`linearisation_error` at B_1 = B_2ΩA exactly.)
    """
    return 0.5 * (0.75 - (8 / (3 * jnp.pi)) ** 2) * (s.B_s2 * Omega * A) ** 2 * (A * Omega) ** 2


class Prediction(eqx.Module):
    """Analytic characteristic frequencies and amplitudes of one system (Sec. III-B-3).

    Frequencies in rad/s, amplitudes in rad, lift in N.
    """

    omega_n: Float[Array, "..."]
    omega_d: Float[Array, "..."]
    omega_p: Float[Array, "..."]
    omega_p_linear: Float[Array, "..."]
    damping_ratio: Float[Array, "..."]
    A_n: Float[Array, "..."]
    A_d: Float[Array, "..."]
    A_p: Float[Array, "..."]
    epsilon: Float[Array, "..."]
    lift_n: Float[Array, "..."]
    efficiency_n: Float[Array, "..."]
    status: Array


def predict(s: System, V) -> Prediction:
    """All analytic predictions of Sec. III-B-3 for one system (vmap for a batch)."""
    wn = natural_frequency(s)
    An = amplitude_natural(s, V)
    wd = damped_frequency(s, V)
    Ad, st1 = amplitude(wd, s, V, return_status=True)
    wp, Ap, st2 = peak(s, V, return_status=True)
    return Prediction(
        omega_n=wn,
        omega_d=wd,
        omega_p=wp,
        omega_p_linear=peak_linear(s, V),
        damping_ratio=damping_ratio(s, V),
        A_n=An,
        A_d=Ad,
        A_p=Ap,
        epsilon=s.B_s2 / s.J_s,
        lift_n=lift_mean(An, wn, s),
        efficiency_n=efficiency(An, wn, s, V, velocity_phase=jnp.zeros(())),
        status=jnp.maximum(st1, st2),
    )
