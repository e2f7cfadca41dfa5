"""Design variables and differentiable steady-state metrics of the resonant actuator.

:class:`DesignVariables` holds the quantities a designer tunes (K_s, N_g, R_w,
c̄, V); :func:`evaluate` maps them, on top of a base wing and actuator, to mean
lift, efficiency and amplitude, either by the analytic theory (eqs. (31), (38),
(42)-(44)) or by simulating eq. (11). Both paths are differentiable with
``jax.grad``; the drive frequency is either given or locked to ω_n (which then
moves with the design, as Zhang & Deng recommend).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .. import actuator as rz
from ..actuator import Actuator, Aero, SimOptions, Spring, Wing, lump, simulate

__all__ = ["DesignVariables", "Metrics", "apply", "evaluate"]


class DesignVariables(eqx.Module):
    """Tunable parameters (SI): spring stiffness, gear ratio, wing span and chord, drive amplitude."""

    stiffness_N_m_rad: Float[Array, ""]
    gear_ratio: Float[Array, ""]
    span_m: Float[Array, ""]
    chord_m: Float[Array, ""]
    amplitude: Float[Array, ""]

    @classmethod
    def from_base(cls, wing: Wing, actuator: Actuator, amplitude) -> "DesignVariables":
        """The five variables (K_s, N_g, R_w, c̄, drive amplitude) of a wing and actuator."""
        return cls(*(jnp.asarray(a, jnp.float64) for a in (actuator.spring.stiffness_N_m_rad, actuator.gear.ratio, wing.span_m, wing.chord_m, amplitude)))


class Metrics(eqx.Module):
    """Steady-state metrics at the evaluated drive frequency (SI)."""

    lift_mean_N: Float[Array, "..."]
    efficiency: Float[Array, "..."]
    amplitude_rad: Float[Array, "..."]
    velocity_amplitude_rad_s: Float[Array, "..."]
    power_electrical_W: Float[Array, "..."]
    frequency_hz: Float[Array, "..."]
    status: Array


def apply(x: DesignVariables, wing: Wing, actuator: Actuator) -> tuple[Wing, Actuator]:
    """Put the design variables into a base wing and actuator.

    The wing keeps its areal density and non-dimensional moments, so J_w, B_s2
    and the lift gain scale with R_w and c̄ (eqs. (1), (3)). A wire spring is
    replaced by an equivalent :class:`~flapjax.actuator.Spring` of stiffness K_s.
    """
    wing = eqx.tree_at(lambda w: (w.span_m, w.chord_m), wing, (x.span_m, x.chord_m))
    actuator = eqx.tree_at(lambda a: (a.gear.ratio, a.spring), actuator, (x.gear_ratio, Spring(x.stiffness_N_m_rad)))
    return wing, actuator


def evaluate(
    x: DesignVariables,
    wing: Wing,
    actuator: Actuator,
    aero: Aero | None = None,
    *,
    frequency_hz=None,
    method: str = "analytic",
    opts: SimOptions = SimOptions(),
) -> Metrics:
    """Steady-state metrics of a design.

    Arguments:
        x: the design variables.
        wing, actuator, aero: the base parameters the design modifies (``aero=None``:
            :class:`~flapjax.actuator.Aero`'s defaults).
        frequency_hz: drive frequency; ``None`` locks it to ω_n of the design.
        method: ``"analytic"`` (eq. (31) amplitude, eqs. (42)-(44) energetics) or
            ``"simulated"`` (eq. (11) integrated with diffrax).
        opts: simulation options for the simulated path.

    Returns:
        :class:`Metrics` (jit/vmap/grad-able).
    """
    w, a = apply(x, wing, actuator)
    s = lump(w, a, Aero() if aero is None else aero)
    V = x.amplitude
    Omega = rz.natural_frequency(s) if frequency_hz is None else 2 * jnp.pi * jnp.asarray(frequency_hz, dtype=jnp.float64)
    if method == "analytic":
        A, st = rz.amplitude(Omega, s, V, return_status=True)
        return Metrics(
            lift_mean_N=rz.lift_mean(A, Omega, s),
            efficiency=rz.efficiency(A, Omega, s, V),
            amplitude_rad=A,
            velocity_amplitude_rad_s=A * Omega,
            power_electrical_W=rz.power_electrical_mean(A, Omega, s, V),
            frequency_hz=Omega / (2 * jnp.pi),
            status=st,
        )
    if method != "simulated":
        raise ValueError(f"method must be 'analytic' or 'simulated', got {method!r}")
    r = simulate(s, V, Omega, opts)
    return Metrics(
        lift_mean_N=r.lift_mean_N,
        efficiency=r.efficiency,
        amplitude_rad=r.amplitude_rad,
        velocity_amplitude_rad_s=r.velocity_amplitude_rad_s,
        power_electrical_W=r.power_electrical_W,
        frequency_hz=Omega / (2 * jnp.pi),
        status=r.status,
    )
