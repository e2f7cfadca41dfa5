"""Per-wingbeat motor voltage waveforms: the control inputs u of the vehicle.

``"cosine"`` (direct drive): u = [A_L, bias_L, sigma_L, A_R, bias_R, sigma_R] and
V(t) = bias + A w(t / T), with the split-cycle cosine

    w(tau) = -cos(pi tau / sigma)                     on [0, sigma),
    w(tau) =  cos(pi (tau - sigma) / (1 - sigma))     on [sigma, 1),

which rises from -1 to 1 over the fraction sigma of the period (the downstroke in the
quasi-static limit, where the stroke follows the torque) and falls back over the rest;
C^1 at the joins, and -cos(2 pi t / T) at sigma = 1/2. Amplitude, bias and split-cycle
are the lift, pitch and yaw inputs of motor-driven hummingbird robots (seeds README).

``"levels"`` (four-bar): per motor n levels and the split-cycle, u = [V_1..V_n, sigma]
(left, then right; n = ``level_count``, even): the downstroke fraction [0, sigma T) is cut
into n / 2 equal slots with V_1..V_{n/2}, the upstroke [sigma T, T) into n / 2 with the rest,
switched by tanh ramps of width ``level_width`` T (periodic, smooth). n = 2 is
[V_d, V_u, sigma]: V_d on the downstroke fraction and V_u on the upstroke. More levels give the
controller a say in how the crank's speed varies within each stroke (the four-bar's
attitude authority); the hover itself keeps one level per half (:func:`flapjax.vehicle.controls_to_u`).

The period T is given (free frequency is a shooting unknown of the caller).
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["split_cosine", "voltage_cosine", "voltage_levels", "voltage", "input_names"]


def split_cosine(tau, sigma):
    """The split-cycle cosine w(tau) in [-1, 1], tau = t / T taken modulo 1 (module docstring)."""
    tau = jnp.mod(tau, 1.0)
    return jnp.where(tau < sigma, -jnp.cos(jnp.pi * tau / sigma), jnp.cos(jnp.pi * (tau - sigma) / (1.0 - sigma)))


def voltage_cosine(t, u, T):
    """Motor voltages (left, right) [V] of the ``"cosine"`` waveform at time t [s]; u [6], T [s]."""
    u = jnp.reshape(u, (2, 3))
    return u[:, 1] + u[:, 0] * split_cosine(t / T, u[:, 2])


def _box(tau, a, b, width):
    """Smooth periodic indicator of [a, b) in tau (mod 1): tanh ramps of the given width."""
    return sum(0.5 * (jnp.tanh((tau - a - k) / width) - jnp.tanh((tau - b - k) / width)) for k in (-1.0, 0.0, 1.0))


def voltage_levels(t, u, T, width):
    """Motor voltages (left, right) [V] of the ``"levels"`` waveform at time t [s].

    Arguments:
        t: time [s]; u: [V_1..V_n, sigma] per motor [2 (n + 1)], n even (module docstring);
            T: period [s]; width: tanh width as a fraction of T.
    """
    u = jnp.reshape(u, (2, -1))
    n, sig = u.shape[1] - 1, u[:, -1]
    tau = jnp.mod(t / T, 1.0)
    if n == 2:  # V_u + (V_d - V_u) 1[0, sigma)
        return u[:, 1] + (u[:, 0] - u[:, 1]) * _box(tau, 0.0, sig, width)
    h = n // 2
    edges = [sig * j / h for j in range(h)] + [sig + (1.0 - sig) * j / h for j in range(h + 1)]
    return sum(u[:, j] * _box(tau, edges[j], edges[j + 1], width) for j in range(n))


def input_names(p) -> list[str]:
    """Names of the inputs u of ``p.waveform`` (left, then right), as in the vehicle's summary.json."""
    if p.waveform == "cosine":
        per = ["A", "bias", "sigma"]
    elif p.level_count == 2:
        per = ["V_d", "V_u", "sigma"]
    else:
        h = p.level_count // 2
        per = [f"V_d{j + 1}" for j in range(h)] + [f"V_u{j + 1}" for j in range(h)] + ["sigma"]
    return [f"{n}_{side}" for side in "LR" for n in per]


def voltage(p, t, u, T):
    """The voltages of ``p.waveform`` (a :class:`VehicleParams`) at time t [V] (left, right)."""
    if p.waveform == "cosine":
        return voltage_cosine(t, u, T)
    return voltage_levels(t, u, T, p.level_width)
