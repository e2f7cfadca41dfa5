"""Batched frequency sweeps and characteristic frequencies (Zhang & Deng 2017, Secs. IV-D, IV-E).

:func:`sweep` takes a batch of lumped systems (one per wing, with batched or
shared actuators and voltages) and a frequency grid, and returns every
steady-state metric as arrays shaped ``(wing, frequency)``: one jitted,
vmapped call per fixed-size chunk of the flattened batch, sharded over all
local devices, with no Python loop over wings or frequencies.

:func:`characteristic_frequencies` then finds each wing's peak-amplitude,
max-velocity, max-lift and max-efficiency frequencies below the grid spacing by
successive parabolic interpolation on the simulated model itself (vmapped over
wings and metrics), starting from the grid maximum, or from the analytic
prediction where the grid maximum sits on the grid's edge.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from . import _theory as rz
from ._model import System
from ..sharding import batched_map
from ._simulate import SimOptions, SteadyState, simulate
from ..status import Status

__all__ = ["SweepResult", "Characteristics", "sweep", "characteristic_frequencies", "analytic_curves", "batch_simulate"]

_TWO_PI = 2 * np.pi


def _simulate_element(opts: SimOptions, element) -> SteadyState:
    """One (system, drive, frequency) element; ``opts`` is the shared (static-only) pytree."""
    s, V, Omega = element
    return simulate(s, V, Omega, opts)


def batch_simulate(s: System, V, Omega, opts: SimOptions = SimOptions(), *, chunk: int = 8192, progress=None) -> SteadyState:
    """Simulate a flat batch of (system, drive, frequency) elements with :func:`flapjax.sharding.batched_map`.

    The batch is split into chunks of a fixed size (n rounded up to 256, capped at
    ``chunk``, a multiple of the device count; the last one padded), so one compilation
    serves every chunk and every call of the same size; each chunk is sharded over the
    local devices. ``opts`` has static fields only, so it travels as the shared pytree
    and a new but equal ``SimOptions`` reuses the compiled program.

    Arguments:
        s: batched :class:`System` with leading axis n. V, Omega: shape (n,).
        opts: simulation options. chunk: elements per call.
        progress: optional callable ``progress(k_done)`` called after each chunk.

    Returns:
        A :class:`SteadyState` with leading axis n.
    """
    out = batched_map(_simulate_element, opts, (s, V, Omega), chunk=chunk, progress=progress)
    return jax.tree.map(jnp.asarray, out)


class SweepResult(eqx.Module):
    """A (wing, frequency) sweep: simulated steady states and analytic curves.

    Fields:
        frequency_hz: (F,) drive frequencies.
        sim: :class:`SteadyState` with arrays (W, F).
        theory_amplitude_rad: (W, F) A(Ω) from eq. (31).
        theory_velocity_rad_s: (W, F) AΩ.
        theory_lift_N: (W, F) mean lift from AΩ.
        theory_efficiency: (W, F) efficiency (eqs. (42)-(44), phase-aware).
    """

    frequency_hz: Float[Array, " F"]
    sim: SteadyState
    theory_amplitude_rad: Float[Array, "W F"]
    theory_velocity_rad_s: Float[Array, "W F"]
    theory_lift_N: Float[Array, "W F"]
    theory_efficiency: Float[Array, "W F"]


@jax.jit
def analytic_curves(s: System, V, Omega):
    """Analytic A, AΩ, lift and efficiency on a grid, vmapped: s and V batched (W,), Omega (F,)."""

    def one(s_, v_, w_):
        A = rz.amplitude_seed(w_, s_, v_)  # eq. (31) to machine precision, fixed Newton steps
        return A, A * w_, rz.lift_mean(A, w_, s_), rz.efficiency(A, w_, s_, v_)

    return jax.vmap(lambda s_, v_: jax.vmap(lambda w_: one(s_, v_, w_))(Omega))(s, V)


def sweep(s: System, V, frequency_hz, opts: SimOptions = SimOptions(), *, chunk: int = 8192, progress=None) -> SweepResult:
    """Frequency sweep of a batch of systems.

    Arguments:
        s: :class:`System` batched over wings (leading axis W).
        V: drive amplitude, scalar or (W,).
        frequency_hz: (F,) grid.
        opts: simulation options. chunk, progress: see :func:`batch_simulate`.

    Returns:
        :class:`SweepResult` with (W, F) arrays.
    """
    W = int(jnp.shape(s.J_s)[0])
    f = jnp.asarray(frequency_hz, dtype=jnp.float64)
    F = int(f.shape[0])
    V = jnp.broadcast_to(jnp.asarray(V, dtype=jnp.float64), (W,))
    Omega = _TWO_PI * f
    flat_s = jax.tree.map(lambda x: jnp.repeat(x, F, axis=0), s)
    flat_V = jnp.repeat(V, F)
    flat_W = jnp.tile(Omega, W)
    out = batch_simulate(flat_s, flat_V, flat_W, opts, chunk=chunk, progress=progress)
    out = jax.tree.map(lambda x: x.reshape(W, F), out)
    A, Av, L, E = analytic_curves(s, V, Omega)
    return SweepResult(f, out, A, Av, L, E)


METRICS = ("amplitude_rad", "velocity_amplitude_rad_s", "lift_mean_N", "efficiency")


class Characteristics(eqx.Module):
    """Characteristic frequencies per wing, simulated (refined) and predicted.

    Frequencies in Hz. ``f_sim`` is (W, 4) in the order of ``METRICS``: peak
    amplitude, max velocity, max lift, max efficiency. ``value_sim`` holds each
    metric's maximum (SI), ``at_natural`` the simulated steady state at ω_n and
    ``at_peak``, ``at_max_velocity``, ``at_max_lift`` at those
    simulated frequencies.
    """

    f_sim: Float[Array, "W 4"]
    value_sim: Float[Array, "W 4"]
    refine_status: Int[Array, "W 4"]
    at_natural: SteadyState
    at_peak: SteadyState
    at_max_velocity: SteadyState
    at_max_lift: SteadyState
    prediction: rz.Prediction


def _parabola_vertex(xm, x0, xp, fm, f0, fp):
    # vertex of the parabola through three equally spaced points
    h = x0 - xm
    denom = fm - 2 * f0 + fp
    step = jnp.where(denom < 0, 0.5 * h * (fm - fp) / jnp.where(denom < 0, denom, -1.0), 0.0)
    return x0 + jnp.clip(step, -1.5 * h, 1.5 * h), denom < 0


def _grid_start(values, f, fallback):
    """Parabolic estimate from a grid maximum; ``fallback`` where the max is on the edge."""
    k = jnp.argmax(values, axis=-1)
    F = values.shape[-1]
    kk = jnp.clip(k, 1, F - 2)
    g = lambda arr: jnp.take_along_axis(arr, kk[..., None], axis=-1)[..., 0]
    vm = jnp.take_along_axis(values, (kk - 1)[..., None], axis=-1)[..., 0]
    v0 = g(values)
    vp = jnp.take_along_axis(values, (kk + 1)[..., None], axis=-1)[..., 0]
    x, ok = _parabola_vertex(f[kk - 1], f[kk], f[kk + 1], vm, v0, vp)
    edge = (k == 0) | (k == F - 1)
    return jnp.where(edge | ~ok, fallback, x)


_predict_batch = jax.jit(jax.vmap(rz.predict))  # one program (eagerly, the vmapped theory is ~100 small ones)


def characteristic_frequencies(
    s: System, V, result: SweepResult, opts: SimOptions = SimOptions(), *, iterations: int = 5, shrink: float = 4.0
) -> Characteristics:
    """Refine each wing's characteristic frequencies below the grid spacing.

    Successive parabolic interpolation on the simulated metric, vmapped over wings
    and the four metrics; step ``h`` starts at the grid spacing and shrinks by
    ``shrink`` per iteration (final spacing = grid/4⁵ ≈ 1e-4 Hz for a 0.1 Hz grid).

    Arguments:
        s, V: the systems and drives of the sweep. result: the :class:`SweepResult`.
        opts: simulation options (the same as the sweep's).

    Returns:
        :class:`Characteristics`.
    """
    W = int(jnp.shape(s.J_s)[0])
    V = jnp.broadcast_to(jnp.asarray(V, dtype=jnp.float64), (W,))
    pred = _predict_batch(s, V)
    f = result.frequency_hz
    fn = pred.omega_n / _TWO_PI
    fp = pred.omega_p / _TWO_PI
    vals = [getattr(result.sim, m) for m in METRICS]
    fallbacks = [fp, fn, fn, fn]
    x = jnp.stack([_grid_start(v, f, fb) for v, fb in zip(vals, fallbacks)], axis=1)  # (W, 4)
    h = jnp.full_like(x, float(f[1] - f[0]) if f.shape[0] > 1 else 0.1)
    ok = jnp.ones(x.shape, dtype=bool)
    sW = jax.tree.map(lambda a: jnp.repeat(a, 12, axis=0), s)
    VW = jnp.repeat(V, 12)
    sel = jnp.tile(jnp.repeat(jnp.arange(4), 3), W)
    for _ in range(iterations):
        pts = jnp.stack([x - h, x, x + h], axis=-1)  # (W, 4, 3)
        out = batch_simulate(sW, VW, _TWO_PI * pts.reshape(-1), opts)
        metric = jnp.stack([getattr(out, m) for m in METRICS], axis=-1)  # (W*12, 4)
        y = jnp.take_along_axis(metric, sel[:, None], axis=1)[:, 0].reshape(W, 4, 3)
        x, ok_i = _parabola_vertex(pts[..., 0], pts[..., 1], pts[..., 2], y[..., 0], y[..., 1], y[..., 2])
        ok = ok & ok_i & (out.status.reshape(W, 4, 3) == Status.OK).all(-1)
        h = h / shrink
    # final evaluations: at ω_n, and at the four refined frequencies
    # (padded to 12 per wing so that it reuses the refinement's compiled shape)
    fin = jnp.concatenate([fn[:, None], x, jnp.broadcast_to(fn[:, None], (W, 7))], axis=1)  # (W, 12)
    out = batch_simulate(sW, VW, _TWO_PI * fin.reshape(-1), opts)
    out = jax.tree.map(lambda a: a.reshape(W, 12)[:, :5], out)
    values = jnp.stack([getattr(out, m)[:, 1 + i] for i, m in enumerate(METRICS)], axis=1)
    status = jnp.where(ok, jnp.stack([out.status[:, 1 + i] for i in range(4)], axis=1), Status.NOT_CONVERGED).astype(jnp.int32)
    take = lambda j: jax.tree.map(lambda a: a[:, j], out)
    return Characteristics(
        f_sim=x,
        value_sim=values,
        refine_status=status,
        at_natural=take(0),
        at_peak=take(1),
        at_max_velocity=take(2),
        at_max_lift=take(3),
        prediction=pred,
    )
