"""DC motor + gear + torsion spring actuator (Zhang & Deng 2017, Secs. II-C, II-D, IV-B).

The lumped single-DoF model is eq. (11),

    J_s φ̈ + B_s1 φ̇ + B_s2 |φ̇| φ̇ + K_s φ = K_u u,

with, for voltage drive (u = V, eq. (10)),

    J_s = η_g N_g² J_m + J_w + J_g,  B_s1 = η_g N_g² (B_m + K_a²/R_a),  K_u = η_g N_g K_a / R_a,

and for current drive (u = I_a, Sec. II-D last paragraph) B_s1 = η_g N_g² B_m and
K_u = η_g N_g K_a. Eqs. (10) and (11) disagree on whether the reflected motor
inertia carries η_g; Table I's f_n column is reproduced to 0.01 Hz only with
η_g N_g² J_m (``tests/actuator/test_theory.py::test_table1_natural_frequencies_within_0p01_hz``), so that
is what we use.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._aero import Aero, damping_coefficient, lift_gain
from ._wing import Wing
from .._choices import check_choice

__all__ = ["Motor", "Gear", "Spring", "WireSpring", "Actuator", "System", "lump", "spring_stiffness_from_wire"]

_f = lambda x: jnp.asarray(x, dtype=jnp.float64)


class Motor(eqx.Module):
    """DC motor (eq. (8)). Defaults: FAULHABER 0620B (Sec. IV-A).

    Fields:
        resistance_ohm: R_a. torque_constant_N_m_A: K_a (= back-EMF constant, V s/rad).
        inertia_kg_m2: J_m. damping_N_m_s_rad: B_m.
    """

    resistance_ohm: Float[Array, ""]
    torque_constant_N_m_A: Float[Array, ""]
    inertia_kg_m2: Float[Array, ""]
    damping_N_m_s_rad: Float[Array, ""]

    def __init__(self, resistance_ohm=8.8, torque_constant_N_m_A=1.09e-3, inertia_kg_m2=9.5e-10, damping_N_m_s_rad=9.74e-9):
        self.resistance_ohm = _f(resistance_ohm)
        self.torque_constant_N_m_A = _f(torque_constant_N_m_A)
        self.inertia_kg_m2 = _f(inertia_kg_m2)
        self.damping_N_m_s_rad = _f(damping_N_m_s_rad)


class Gear(eqx.Module):
    """Gear stage φ_m = N_g φ_l, η_g N_g T_m = T_l (Sec. II-D). Defaults from Sec. IV-A."""

    ratio: Float[Array, ""]
    inertia_kg_m2: Float[Array, ""]
    efficiency: Float[Array, ""]

    def __init__(self, ratio=10.0, inertia_kg_m2=5e-9, efficiency=0.8):
        self.ratio, self.inertia_kg_m2, self.efficiency = _f(ratio), _f(inertia_kg_m2), _f(efficiency)


def spring_stiffness_from_wire(youngs_modulus_Pa, wire_diameter_m, coil_diameter_m, turns):
    """Torsion-spring stiffness K_s = E d⁴ / (64 D n), Zhang & Deng eq. (45), in N m/rad."""
    return youngs_modulus_Pa * wire_diameter_m**4 / (64.0 * coil_diameter_m * turns)


class Spring(eqx.Module):
    """A linear torsion spring given by its stiffness K_s (N m/rad)."""

    stiffness: Float[Array, ""]

    def __init__(self, stiffness=0.00588):
        self.stiffness = _f(stiffness)

    @property
    def stiffness_N_m_rad(self):
        return self.stiffness


class WireSpring(eqx.Module):
    """A torsion spring from wire geometry, eq. (45): E (Pa), wire d (m), coil D (m), n turns."""

    youngs_modulus_Pa: Float[Array, ""]
    wire_diameter_m: Float[Array, ""]
    coil_diameter_m: Float[Array, ""]
    turns: Float[Array, ""]

    def __init__(self, youngs_modulus_Pa, wire_diameter_m, coil_diameter_m, turns):
        self.youngs_modulus_Pa, self.wire_diameter_m = _f(youngs_modulus_Pa), _f(wire_diameter_m)
        self.coil_diameter_m, self.turns = _f(coil_diameter_m), _f(turns)

    @property
    def stiffness_N_m_rad(self):
        return spring_stiffness_from_wire(self.youngs_modulus_Pa, self.wire_diameter_m, self.coil_diameter_m, self.turns)


class Actuator(eqx.Module):
    """Motor + gear + spring, voltage or current drive (static)."""

    motor: Motor
    gear: Gear
    spring: Spring | WireSpring
    drive: str = eqx.field(static=True, default="voltage")

    def __check_init__(self):
        check_choice("Actuator", "drive", self.drive, ("voltage", "current"))


class System(eqx.Module):
    """The lumped coefficients of eq. (11) plus what energetics and lift need.

    Fields (SI): J_s (kg m²), B_s1 (N m s/rad), B_s2 (N m s²/rad²), K_s (N m/rad),
    K_u (N m per unit input: per V for voltage drive, per A for current drive),
    lift_gain (N s²/rad²; F_L = lift_gain φ̇²), R_a, K_a, N_g, and the drive kind.
    """

    J_s: Float[Array, ""]
    B_s1: Float[Array, ""]
    B_s2: Float[Array, ""]
    K_s: Float[Array, ""]
    K_u: Float[Array, ""]
    lift_gain: Float[Array, ""]
    R_a: Float[Array, ""]
    K_a: Float[Array, ""]
    N_g: Float[Array, ""]
    drive: str = eqx.field(static=True, default="voltage")

    def __check_init__(self):
        check_choice("System", "drive", self.drive, ("voltage", "current"))

    @property
    def B_2(self):
        """B_2 = (8/3π) B_s2, the lumped coefficient of eq. (19)."""
        return 8.0 / (3.0 * jnp.pi) * self.B_s2

    @property
    def omega_n(self):
        """ω_n = √(K_s/J_s), rad/s."""
        return jnp.sqrt(self.K_s / self.J_s)


def lump(wing: Wing, actuator: Actuator, aero: Aero) -> System:
    """Lumped coefficients of eq. (11) from the wing, actuator and air.

    Arguments:
        wing: the (offset-corrected) wing.
        actuator: motor, gear, spring and drive kind.
        aero: air density and angle of attack.

    Returns:
        The :class:`System` of eq. (11) (eq. (10) for the reflected motor terms).
    """
    m, g = actuator.motor, actuator.gear
    eta, N = g.efficiency, g.ratio
    J_s = eta * N**2 * m.inertia_kg_m2 + wing.inertia_kg_m2 + g.inertia_kg_m2
    if actuator.drive == "voltage":
        B_s1 = eta * N**2 * (m.damping_N_m_s_rad + m.torque_constant_N_m_A**2 / m.resistance_ohm)
        K_u = eta * N * m.torque_constant_N_m_A / m.resistance_ohm
    else:
        B_s1 = eta * N**2 * m.damping_N_m_s_rad
        K_u = eta * N * m.torque_constant_N_m_A
    return System(
        J_s=J_s,
        B_s1=B_s1,
        B_s2=damping_coefficient(wing, aero),
        K_s=actuator.spring.stiffness_N_m_rad,
        K_u=K_u,
        lift_gain=lift_gain(wing, aero),
        R_a=m.resistance_ohm,
        K_a=m.torque_constant_N_m_A,
        N_g=N,
        drive=actuator.drive,
    )
