"""Steady states of the resonant actuator (Zhang & Deng eqs. (11), (39)).

By default the periodic steady state is solved directly by harmonic balance
(:mod:`flapjax.actuator._periodic`); ``SimOptions(method="transient")`` integrates in time
with diffrax instead, as described below, and is the reference it is tested against.

The ODE is integrated in the drive phase τ = Ωt, so every drive frequency uses
the same interval [0, 2π n_cycles] and vmapped batches stay in lock-step. The
state carries running cycle-means of φ̇², the electrical power, the aerodynamic
power and the mechanical input power, so mean lift and energetics over the last
cycle are exact to the solver tolerance. Stroke and velocity amplitudes are the
maxima of the steady-state response over the last cycle (Sec. IV-D), found by
cubic Hermite interpolation between dense samples.

A response whose last two cycles differ by more than ``settle_tol`` is flagged
``not_converged``; solver failure is ``max_steps``; non-finite output is
``unstable``. Nothing is reported as a steady state unless ``status == ok``.
"""

from __future__ import annotations

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from . import _theory as rz
from ._model import System
from .._choices import check_choice
from ..status import Status

__all__ = ["SimOptions", "SteadyState", "simulate", "trajectory", "vector_field", "linear_damping_39"]


class SimOptions(eqx.Module):
    """Static simulation options.

    Fields:
        method: ``"harmonic"`` (default: the periodic steady state of eq. (11) solved
            directly by harmonic balance, :mod:`flapjax.actuator._periodic`) or ``"transient"``
            (integrate ``cycles`` drive cycles with diffrax and read the last one — the
            reference the harmonic balance is tested against). The linear model (39)
            always uses the transient path.
        harmonics, quadrature: harmonic-balance resolution (odd harmonics kept, Gauss nodes).
        model: ``"nonlinear"`` (eq. (11)) or ``"linear"`` (eq. (39), B_l fixed at
            its ω_n value unless ``linear_damping`` is given per call).
        cycles: number of drive cycles integrated.
        samples_per_cycle: dense samples over the last cycle for the maxima.
        rtol, atol: PID step-size controller tolerances.
        max_steps: diffrax step limit (exceeding it gives status ``max_steps``).
        settle_tol: relative change between the last two cycles allowed for ``ok``.
        initial: ``"analytic"`` (start on the eq. (31) prediction) or ``"rest"``.
        adjoint: ``"checkpoint"`` (reverse mode) or ``"forward"`` (forward mode).
        stepping: ``"fixed"`` (``steps_per_cycle`` Tsit5 steps per cycle: every batch
            element takes identical steps, so vmapped batches waste no work and
            gradients are smooth) or ``"adaptive"`` (PID control with rtol/atol).
        steps_per_cycle: step count per drive cycle for fixed stepping.
    """

    method: str = eqx.field(static=True, default="harmonic")
    model: str = eqx.field(static=True, default="nonlinear")
    cycles: int = eqx.field(static=True, default=16)
    samples_per_cycle: int = eqx.field(static=True, default=256)
    rtol: float = eqx.field(static=True, default=1e-10)
    atol: float = eqx.field(static=True, default=1e-10)
    max_steps: int = eqx.field(static=True, default=100_000)
    settle_tol: float = eqx.field(static=True, default=1e-6)
    initial: str = eqx.field(static=True, default="analytic")
    adjoint: str = eqx.field(static=True, default="checkpoint")
    stepping: str = eqx.field(static=True, default="fixed")
    steps_per_cycle: int = eqx.field(static=True, default=256)
    harmonics: int = eqx.field(static=True, default=10)
    quadrature: int = eqx.field(static=True, default=24)

    def __check_init__(self):
        for name, allowed in _SIM_CHOICES.items():
            check_choice("SimOptions", name, getattr(self, name), allowed)


_SIM_CHOICES = {"method": ("harmonic", "transient"), "model": ("nonlinear", "linear"), "initial": ("analytic", "rest"),
                "adjoint": ("checkpoint", "forward"), "stepping": ("fixed", "adaptive")}


class SteadyState(eqx.Module):
    """Steady-state metrics of one (or a batch of) simulation(s).

    Fields (SI): amplitude_rad (max φ over the last cycle), velocity_amplitude_rad_s
    (max φ̇), phase_rad (phase of φ's fundamental relative to u = V cos Ωt),
    lift_mean_N, power_electrical_W, power_aero_W, power_mechanical_W (K_u u φ̇ −
    B_s1 φ̇², the power delivered to the wing), efficiency (aero/electrical),
    settle (transient: relative change of the cycle means between the last two
    cycles; harmonic balance: the relative Galerkin residual),
    status (:class:`~flapjax.status.Status` code).
    """

    amplitude_rad: Float[Array, "..."]
    velocity_amplitude_rad_s: Float[Array, "..."]
    phase_rad: Float[Array, "..."]
    lift_mean_N: Float[Array, "..."]
    power_electrical_W: Float[Array, "..."]
    power_aero_W: Float[Array, "..."]
    power_mechanical_W: Float[Array, "..."]
    efficiency: Float[Array, "..."]
    settle: Float[Array, "..."]
    status: Int[Array, "..."]


def linear_damping_39(s: System, V):
    """B_l of the linear model (39): ½(B_s1 + √(B_s1² + 4 B_2 V K_u))."""
    return 0.5 * (s.B_s1 + jnp.sqrt(s.B_s1**2 + 4 * s.B_2 * V * s.K_u))


def _powers(phi_dot, u, s: System, B_aero):
    """(electrical, aerodynamic, mechanical) instantaneous powers."""
    if s.drive == "voltage":
        current = (u - s.K_a * s.N_g * phi_dot) / s.R_a
        p_el = u * current
    else:
        p_el = u * (s.R_a * u + s.K_a * s.N_g * phi_dot)
    p_aero = B_aero(phi_dot) * phi_dot**2
    p_mech = s.K_u * u * phi_dot - s.B_s1 * phi_dot**2
    return p_el, p_aero, p_mech


def vector_field(tau, y, args):
    """dy/dτ for y = (φ, φ̇, c̄(φ̇²), c̄(P_el), c̄(P_aero), c̄(P_mech)), τ = Ωt.

    The last four entries accumulate (1/2π)∫(·)dτ, so their change over one
    cycle is that cycle's mean.
    """
    s, V, Omega, B_l, model = args
    phi, phi_dot = y[0], y[1]
    u = V * jnp.cos(tau)
    if model == "nonlinear":
        B_aero = lambda v: s.B_s2 * jnp.abs(v)
        damping = s.B_s1 * phi_dot + s.B_s2 * jnp.abs(phi_dot) * phi_dot
    else:
        B_aero = lambda v: (B_l - s.B_s1) * jnp.ones_like(v)
        damping = B_l * phi_dot
    phi_ddot = (s.K_u * u - damping - s.K_s * phi) / s.J_s
    p_el, p_aero, p_mech = _powers(phi_dot, u, s, B_aero)
    inv = 1.0 / (2 * jnp.pi)
    return jnp.stack([phi_dot / Omega, phi_ddot / Omega, inv * phi_dot**2, inv * p_el, inv * p_aero, inv * p_mech])


def _initial_state(s, V, Omega, opts):
    if opts.initial == "rest":
        return jnp.zeros(6)
    A = jax.lax.stop_gradient(rz.amplitude_seed(Omega, s, V))
    ph = jax.lax.stop_gradient(rz.phase(A, Omega, s))
    return jnp.concatenate([jnp.stack([A * jnp.cos(ph), -A * Omega * jnp.sin(ph)]), jnp.zeros(4)])


def _hermite_max(f, df, h):
    """Maximum of periodic samples f (with derivative df per unit sample spacing h), refined by a cubic
    Hermite interpolant on the two intervals next to the largest sample."""
    n = f.shape[0]
    k = jnp.argmax(f)

    def interval_max(i0):
        i1 = (i0 + 1) % n
        f0, f1, d0, d1 = f[i0], f[i1], df[i0] * h, df[i1] * h
        # p(t) = a t³ + b t² + c t + f0 on t ∈ [0, 1]
        a = 2 * f0 - 2 * f1 + d0 + d1
        b = -3 * f0 + 3 * f1 - 2 * d0 - d1
        c = d0
        disc = jnp.maximum(b**2 - 3 * a * c, 0.0)
        sq = jnp.sqrt(disc)
        # stationary points of p: t = (−b ± √disc)/(3a); fall back to linear when a ≈ 0
        safe_a = jnp.where(jnp.abs(a) > 1e-300, a, 1.0)
        t1 = jnp.where(jnp.abs(a) > 1e-14 * (jnp.abs(b) + jnp.abs(c) + 1e-300), (-b + sq) / (3 * safe_a), -c / jnp.where(b != 0, 2 * b, 1.0))
        t2 = jnp.where(jnp.abs(a) > 1e-14 * (jnp.abs(b) + jnp.abs(c) + 1e-300), (-b - sq) / (3 * safe_a), -c / jnp.where(b != 0, 2 * b, 1.0))
        p = lambda t: ((a * t + b) * t + c) * t + f0
        cand = jnp.stack([f0, f1, jnp.where((t1 >= 0) & (t1 <= 1), p(t1), f0), jnp.where((t2 >= 0) & (t2 <= 1), p(t2), f0)])
        return jnp.max(cand)

    return jnp.maximum(interval_max((k - 1) % n), interval_max(k))


def _controller(opts: SimOptions):
    if opts.stepping == "fixed":
        return dfx.ConstantStepSize()
    return dfx.PIDController(rtol=opts.rtol, atol=opts.atol)


def _solve(s: System, V, Omega, opts: SimOptions, B_l=None, save_dense: bool = False, y0=None):
    if B_l is None:
        B_l = linear_damping_39(s, V)
    if y0 is None:
        y0 = _initial_state(s, V, Omega, opts)
    two_pi = 2 * jnp.pi
    T_end = two_pi * opts.cycles
    n = opts.samples_per_cycle
    ts_last = T_end - two_pi + two_pi * jnp.arange(n + 1, dtype=jnp.float64) / n  # last cycle, both ends
    ts = jnp.concatenate([jnp.array([T_end - 2 * two_pi]), ts_last])
    adjoint = dfx.ForwardMode() if opts.adjoint == "forward" else dfx.RecursiveCheckpointAdjoint()
    sol = dfx.diffeqsolve(
        dfx.ODETerm(vector_field),
        dfx.Tsit5(),
        t0=0.0,
        t1=T_end,
        dt0=two_pi / (opts.steps_per_cycle if opts.stepping == "fixed" else 64),
        y0=y0,
        args=(s, V, Omega, B_l, opts.model),
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=_controller(opts),
        max_steps=opts.max_steps,
        throw=False,
        adjoint=adjoint,
    )
    return sol, ts, B_l


def simulate(s: System, V, Omega, opts: SimOptions = SimOptions(), B_l=None) -> SteadyState:
    """Simulate eq. (11) (or (39)) under u = V cos(Ωt) and extract the steady state.

    Arguments:
        s: lumped system (eq. (11)). V: drive amplitude (V or A). Omega: rad/s.
        opts: :class:`SimOptions` (static). B_l: linear-model damping (defaults to eq. (39)).

    Returns:
        A :class:`SteadyState`. Vmap over any argument for batches.
    """
    Omega = jnp.asarray(Omega, dtype=jnp.float64)
    if opts.method == "harmonic" and opts.model == "nonlinear":
        from ._periodic import HarmonicOptions, steady_state_harmonic

        r = steady_state_harmonic(s, V, Omega, HarmonicOptions(harmonics=opts.harmonics, quadrature=opts.quadrature))
        r["settle"] = r.pop("residual")
        r.pop("current_peak_A")
        return SteadyState(**r)
    sol, ts, B_l = _solve(s, V, Omega, opts, B_l)
    ys = sol.ys  # (n + 2, 6): [start of penultimate cycle, last cycle samples...]
    y_prev, y_a, y_b = ys[0], ys[1], ys[-1]
    means_last = y_b[2:] - y_a[2:]
    means_prev = y_a[2:] - y_prev[2:]
    phi_dot2, p_el, p_aero, p_mech = means_last
    samples = ys[1:-1]  # n samples over exactly one cycle
    phi, phi_dot = samples[:, 0], samples[:, 1]
    taus = ts[1:-1]
    f = jax.vmap(lambda t, y: vector_field(t, y, (s, V, Omega, B_l, opts.model)))(taus, samples)
    h = 2 * jnp.pi / opts.samples_per_cycle
    A = _hermite_max(phi, f[:, 0], h)
    Av = _hermite_max(phi_dot, f[:, 1], h)
    # phase of the fundamental: φ ≈ |c₁| cos(τ + arg c₁)
    ph = jnp.arctan2(-jnp.mean(phi * jnp.sin(taus)), jnp.mean(phi * jnp.cos(taus)))
    settle = jnp.max(jnp.abs(means_last - means_prev) / (jnp.abs(means_last) + 1e-300))
    lift = s.lift_gain * phi_dot2
    out = jnp.stack([A, Av, ph, lift, p_el, p_aero, p_mech])
    finite = jnp.all(jnp.isfinite(out))
    st = jnp.where(
        sol.result != dfx.RESULTS.successful,
        Status.MAX_STEPS,
        jnp.where(~finite, Status.UNSTABLE, jnp.where(settle > opts.settle_tol, Status.NOT_CONVERGED, Status.OK)),
    ).astype(jnp.int32)
    return SteadyState(
        amplitude_rad=A,
        velocity_amplitude_rad_s=Av,
        phase_rad=ph,
        lift_mean_N=lift,
        power_electrical_W=p_el,
        power_aero_W=p_aero,
        power_mechanical_W=p_mech,
        efficiency=p_aero / p_el,
        settle=settle,
        status=st,
    )


def trajectory(s: System, V, Omega, duration_s, n_samples: int = 2000, opts: SimOptions = SimOptions(initial="rest"), B_l=None):
    """Time history φ(t), φ̇(t) over ``duration_s`` (for plots like Fig. 7(a)).

    Returns:
        ``(t_s, phi_rad, phi_dot_rad_s, status)``.
    """
    if B_l is None:
        B_l = linear_damping_39(s, V)
    y0 = _initial_state(s, V, Omega, opts)
    t = jnp.linspace(0.0, duration_s, n_samples)
    sol = dfx.diffeqsolve(
        dfx.ODETerm(vector_field),
        dfx.Tsit5(),
        t0=0.0,
        t1=Omega * duration_s,
        dt0=2 * jnp.pi / 64,
        y0=y0,
        args=(s, V, Omega, B_l, opts.model),
        saveat=dfx.SaveAt(ts=Omega * t),
        stepsize_controller=dfx.PIDController(rtol=opts.rtol, atol=opts.atol),
        max_steps=opts.max_steps,
        throw=False,
    )
    st = jnp.where(sol.result == dfx.RESULTS.successful, Status.OK, Status.MAX_STEPS).astype(jnp.int32)
    return t, sol.ys[:, 0], sol.ys[:, 1], st
