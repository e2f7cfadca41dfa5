"""Per-wingbeat motor voltage waveforms: the six control inputs u of the vehicle.

``"cosine"`` (direct drive): u = [A_L, bias_L, sigma_L, A_R, bias_R, sigma_R] and
V(t) = bias + A w(t / T), with the split-cycle cosine

    w(tau) = -cos(pi tau / sigma)                     on [0, sigma),
    w(tau) =  cos(pi (tau - sigma) / (1 - sigma))     on [sigma, 1),

which rises from -1 to 1 over the fraction sigma of the period (the downstroke in the
quasi-static limit, where the stroke follows the torque) and falls back over the rest;
C^1 at the joins, and -cos(2 pi t / T) at sigma = 1/2. Amplitude, bias and split-cycle
are the lift, pitch and yaw inputs of motor-driven hummingbird robots (seeds README).

``"levels"`` (four-bar): u = [V_d,L, V_u,L, sigma_L, V_d,R, V_u,R, sigma_R]: the voltage
is V_d on [0, sigma T) and V_u on [sigma T, T), switched by tanh ramps of width
``level_width`` T (periodic, smooth).

The period T is given (free frequency is a shooting unknown of the caller).
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["split_cosine", "voltage_cosine", "voltage_levels", "voltage"]


def split_cosine(tau, sigma):
    """The split-cycle cosine w(tau) in [-1, 1], tau = t / T taken modulo 1 (module docstring)."""
    tau = jnp.mod(tau, 1.0)
    return jnp.where(tau < sigma, -jnp.cos(jnp.pi * tau / sigma), jnp.cos(jnp.pi * (tau - sigma) / (1.0 - sigma)))


def voltage_cosine(t, u, T):
    """Motor voltages (left, right) [V] of the ``"cosine"`` waveform at time t [s]; u [6], T [s]."""
    u = jnp.reshape(u, (2, 3))
    return u[:, 1] + u[:, 0] * split_cosine(t / T, u[:, 2])


def voltage_levels(t, u, T, width):
    """Motor voltages (left, right) [V] of the ``"levels"`` waveform at time t [s].

    Arguments:
        t: time [s]; u: [V_d, V_u, sigma] per motor [6]; T: period [s]; width: tanh
            width as a fraction of T.
    """
    u = jnp.reshape(u, (2, 3))
    tau = jnp.mod(t / T, 1.0)
    box = sum(0.5 * (jnp.tanh((tau - k) / width) - jnp.tanh((tau - u[:, 2] - k) / width)) for k in (-1.0, 0.0, 1.0))
    return u[:, 1] + (u[:, 0] - u[:, 1]) * box


def voltage(p, t, u, T):
    """The voltages of ``p.waveform`` (a :class:`VehicleParams`) at time t [V] (left, right)."""
    if p.waveform == "cosine":
        return voltage_cosine(t, u, T)
    return voltage_levels(t, u, T, p.level_width)
