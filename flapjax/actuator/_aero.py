"""Quasi-steady aerodynamics for the 1-DoF resonant wing (Zhang & Deng 2017, Sec. II-B).

Coefficients from Dickinson, Lehmann & Sane (1999), eq. (4) with the sign
restored (see the seeds README): C_L = 0.225 + 1.58 sin(2.13α − 7.20),
C_D = 1.92 − 1.55 cos(2.04α − 9.82), α and the offsets in degrees.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._wing import Wing

__all__ = ["Aero", "lift_coefficient", "drag_coefficient", "damping_coefficient", "lift_instantaneous", "lift_mean_sinusoidal"]


def lift_coefficient(alpha_deg):
    """C_L(α), Zhang & Deng eq. (4) (sign fixed), α in degrees."""
    return 0.225 + 1.58 * jnp.sin(jnp.deg2rad(2.13 * alpha_deg - 7.20))


def drag_coefficient(alpha_deg):
    """C_D(α), Zhang & Deng eq. (4), α in degrees."""
    return 1.92 - 1.55 * jnp.cos(jnp.deg2rad(2.04 * alpha_deg - 9.82))


class Aero(eqx.Module):
    """Air and angle-of-attack parameters.

    Fields:
        air_density_kg_m3: ρ_a (Zhang & Deng do not state it; 1.225 sea level).
        alpha_deg: the constant angle of attack held by the stopper (45°).
    """

    air_density_kg_m3: Float[Array, ""]
    alpha_deg: Float[Array, ""]

    def __init__(self, air_density_kg_m3=1.225, alpha_deg=45.0):
        self.air_density_kg_m3 = jnp.asarray(air_density_kg_m3, dtype=jnp.float64)
        self.alpha_deg = jnp.asarray(alpha_deg, dtype=jnp.float64)

    @property
    def cl(self):
        return lift_coefficient(self.alpha_deg)

    @property
    def cd(self):
        return drag_coefficient(self.alpha_deg)


def damping_coefficient(wing: Wing, aero: Aero):
    """B_s2 = ½ ρ_a C̄_D R_w⁴ c̄ r̂3³ (N m s²/rad²), Zhang & Deng eq. (3)."""
    return 0.5 * aero.air_density_kg_m3 * aero.cd * wing.drag_area_moment_m5


def lift_gain(wing: Wing, aero: Aero):
    """½ ρ_a C̄_L R_w³ c̄ r̂2² (N s²/rad²): F_L = lift_gain · φ̇², eq. (3)."""
    return 0.5 * aero.air_density_kg_m3 * aero.cl * wing.lift_area_moment_m4


def lift_instantaneous(wing: Wing, aero: Aero, phi_dot):
    """Instantaneous lift F_L(t) = ½ ρ_a C̄_L R_w³ c̄ r̂2² φ̇², eq. (3), in N."""
    return lift_gain(wing, aero) * phi_dot**2


def lift_mean_sinusoidal(wing: Wing, aero: Aero, velocity_amplitude):
    """Stroke-averaged lift for φ̇ = AΩ cos(·): ¼ ρ_a C̄_L R_w³ c̄ r̂2² (AΩ)² (Sec. III-B obs. 2)."""
    return 0.5 * lift_gain(wing, aero) * velocity_amplitude**2
