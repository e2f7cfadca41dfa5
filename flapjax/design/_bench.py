"""The resonant actuator's bench as one pytree, addressed by config-style dotted paths.

An :class:`ActuatorBench` is one wing on the actuator: it bundles a wing (Table I summary
or planform), the actuator (motor, gear, spring), the air and the drive. Every scalar a designer may vary is named by the dotted
path of its config key (``"actuator.gear.ratio"``, ``"wings.span"``, ...):
:data:`PARAMETERS` maps each path to its leaf, its config unit and its SI unit,
so that config values convert at the boundary and :func:`set_values` /
:func:`get_values` work under ``jit``, ``vmap`` and ``grad``.

:func:`bench_metrics` gives the steady-state performance of a bench: by
harmonic balance of eq. (11) (default) or by the analytic theory (eq. (31) and
eqs. (42)-(44)), at ω_n (Zhang & Deng's recommendation) or at a given drive
frequency.
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import Callable

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .. import actuator as rz
from ..actuator import Actuator, Aero, HarmonicOptions, PlanformWing, Spring, Wing, WireSpring, lump, steady_state_harmonic
from ..status import Status

__all__ = ["ActuatorBench", "Parameter", "PARAMETERS", "parameter", "parameter_names", "set_values", "get_values", "BenchMetrics", "bench_metrics"]

class ActuatorBench(eqx.Module):
    """One wing on the resonant actuator: wing + actuator + air + drive (SI).

    Fields:
        wing: :class:`~flapjax.actuator.Wing` (Table I form) or :class:`~flapjax.actuator.PlanformWing`.
        actuator: motor, gear, spring (stiffness or wire geometry, eq. (45)) and drive kind.
        aero: air density and angle of attack.
        drive_amplitude: V (voltage drive, volts) or I (current drive, amperes).
        frequency_hz: drive frequency, used only when ``lock_frequency`` is false.
        lock_frequency: drive at ω_n of the current design (static).
    """

    wing: Wing | PlanformWing
    actuator: Actuator
    aero: Aero
    drive_amplitude: Float[Array, ""]
    frequency_hz: Float[Array, ""]
    lock_frequency: bool = eqx.field(static=True, default=True)

    def __init__(self, wing, actuator, aero=None, drive_amplitude=6.0, frequency_hz=30.0, lock_frequency=True):
        self.wing, self.actuator, self.aero = wing, actuator, Aero() if aero is None else aero  # (no array at import)
        self.drive_amplitude, self.frequency_hz = jnp.asarray(drive_amplitude, jnp.float64), jnp.asarray(frequency_hz, jnp.float64)
        self.lock_frequency = bool(lock_frequency)

    def summary_wing(self) -> Wing:
        """The offset-corrected summary wing the lumped model uses."""
        return self.wing.to_wing() if isinstance(self.wing, PlanformWing) else self.wing


@dataclasses.dataclass(frozen=True)
class Parameter:
    """A named scalar of a :class:`ActuatorBench`.

    Attributes:
        path: the dotted config path. where: leaf accessor. unit: unit of a bare
        config number. si: internal unit. applies: whether the bench has this leaf.
        doc: what it is.
    """

    path: str
    where: Callable
    unit: str | None
    si: str | None
    applies: Callable
    doc: str


_any = lambda v: True
_spring = lambda v: isinstance(v.actuator.spring, Spring)
_wire = lambda v: isinstance(v.actuator.spring, WireSpring)
_table = lambda v: isinstance(v.wing, Wing)
_planform = lambda v: isinstance(v.wing, PlanformWing)
_free = lambda v: not v.lock_frequency

PARAMETERS: dict[str, Parameter] = {
    p.path: p
    for p in [
        Parameter("actuator.spring.stiffness", lambda v: v.actuator.spring.stiffness, "N*m/rad", None, _spring, "torsion stiffness K_s"),
        Parameter("actuator.spring.youngs_modulus", lambda v: v.actuator.spring.youngs_modulus_Pa, "GPa", "Pa", _wire, "wire Young's modulus E (eq. (45))"),
        Parameter("actuator.spring.wire_diameter", lambda v: v.actuator.spring.wire_diameter_m, "mm", "m", _wire, "wire diameter d (eq. (45))"),
        Parameter("actuator.spring.coil_diameter", lambda v: v.actuator.spring.coil_diameter_m, "mm", "m", _wire, "coil diameter D (eq. (45))"),
        Parameter("actuator.spring.turns", lambda v: v.actuator.spring.turns, None, None, _wire, "number of turns n (eq. (45))"),
        Parameter("actuator.gear.ratio", lambda v: v.actuator.gear.ratio, None, None, _any, "gear ratio N_g"),
        Parameter("actuator.gear.inertia", lambda v: v.actuator.gear.inertia_kg_m2, "kg*m^2", None, _any, "gear inertia J_g"),
        Parameter("actuator.gear.efficiency", lambda v: v.actuator.gear.efficiency, None, None, _any, "gear efficiency η_g"),
        Parameter("actuator.motor.resistance", lambda v: v.actuator.motor.resistance_ohm, "ohm", None, _any, "armature resistance R_a"),
        Parameter("actuator.motor.torque_constant", lambda v: v.actuator.motor.torque_constant_N_m_A, "N*m/A", None, _any, "torque constant K_a"),
        Parameter("actuator.motor.inertia", lambda v: v.actuator.motor.inertia_kg_m2, "kg*m^2", None, _any, "rotor inertia J_m"),
        Parameter("actuator.motor.damping", lambda v: v.actuator.motor.damping_N_m_s_rad, "N*m*s/rad", None, _any, "shaft damping B_m"),
        Parameter("wings.span", lambda v: v.wing.span_m, "mm", "m", _any, "wing length R_w"),
        Parameter("wings.chord", lambda v: v.wing.chord_m, "mm", "m", _any, "mean chord c̄"),
        Parameter("wings.areal_density", lambda v: v.wing.areal_density_kg_m2, "g/m^2", "kg/m^2", _any, "areal density ρ_w carrying J_w (eq. (1))"),
        Parameter("wings.r2", lambda v: v.wing.r2_hat, None, None, _table, "r̂2 (Table I form)"),
        Parameter("wings.r3", lambda v: v.wing.r3_hat, None, None, _table, "r̂3 (Table I form)"),
        Parameter("wings.shape_p", lambda v: v.wing.p, None, None, _planform, "planform exponent p"),
        Parameter("wings.shape_q", lambda v: v.wing.q, None, None, _planform, "planform exponent q"),
        Parameter("wings.offset", lambda v: v.wing.offset_m, "mm", "m", _planform, "wing offset d_w (planform form)"),
        Parameter("drive.amplitude", lambda v: v.drive_amplitude, None, None, _any, "drive amplitude V (or I for current drive)"),
        Parameter("drive.frequency", lambda v: v.frequency_hz, "Hz", None, _free, "drive frequency (when not locked to ω_n)"),
        Parameter("air.density", lambda v: v.aero.air_density_kg_m3, "kg/m^3", None, _any, "air density ρ_a"),
        Parameter("aero.angle_of_attack", lambda v: v.aero.alpha_deg, "deg", None, _any, "angle of attack α (kept in degrees)"),
    ]
}
"""Every designable or sweepable parameter by its dotted config path (unit, getter, setter, meaning)."""


def parameter(path: str) -> Parameter:
    """Look a parameter up by dotted path; ``KeyError`` with a did-you-mean hint otherwise."""
    if path not in PARAMETERS:
        near = difflib.get_close_matches(path, list(PARAMETERS), n=1, cutoff=0.5)
        hint = f" (did you mean {near[0]!r}?)" if near else f" (known: {', '.join(PARAMETERS)})"
        raise KeyError(f"unknown parameter {path!r}{hint}")
    return PARAMETERS[path]


def parameter_names(v: ActuatorBench) -> tuple[str, ...]:
    """The paths that exist on this bench (its spring, wing form and frequency mode)."""
    return tuple(p for p, spec in PARAMETERS.items() if spec.applies(v))


def set_values(v: ActuatorBench, names: tuple[str, ...], values) -> ActuatorBench:
    """Return ``v`` with the named leaves replaced by ``values`` (sequence or array, SI)."""
    if not names:
        return v
    wheres = [PARAMETERS[n].where for n in names]
    vals = tuple(jnp.asarray(values[i], jnp.float64) for i in range(len(names)))
    return eqx.tree_at(lambda t: tuple(w(t) for w in wheres), v, vals)


def get_values(v: ActuatorBench, names: tuple[str, ...]) -> Float[Array, " n"]:
    """The named leaves of ``v`` as a vector (SI)."""
    return jnp.stack([jnp.asarray(PARAMETERS[n].where(v), jnp.float64) for n in names]) if names else jnp.zeros((0,))


class BenchMetrics(eqx.Module):
    """Steady-state performance of a bench (SI; broadcast over any batch axes).

    Fields: lift_mean_N, efficiency (aerodynamic / electrical power, eq. (44)),
    power_electrical_W, power_aero_W, amplitude_rad (stroke half-amplitude),
    velocity_amplitude_rad_s, current_peak_A (max |I_a| over the cycle),
    frequency_hz (the drive frequency used), natural_frequency_hz, drive_amplitude,
    status (:class:`~flapjax.status.Status`).
    """

    lift_mean_N: Float[Array, "..."]
    efficiency: Float[Array, "..."]
    power_electrical_W: Float[Array, "..."]
    power_aero_W: Float[Array, "..."]
    amplitude_rad: Float[Array, "..."]
    velocity_amplitude_rad_s: Float[Array, "..."]
    current_peak_A: Float[Array, "..."]
    frequency_hz: Float[Array, "..."]
    natural_frequency_hz: Float[Array, "..."]
    drive_amplitude: Float[Array, "..."]
    status: Int[Array, "..."]


METRIC_NAMES = tuple(f.name for f in dataclasses.fields(BenchMetrics) if f.name != "status")
"""Fields of :class:`BenchMetrics` (less ``status``): the steady-state metrics of a bench."""


def _analytic(s, V, Omega):
    """Eq. (31) amplitude (fixed Newton steps, differentiable) and eqs. (42)-(44)."""
    A = rz.amplitude_seed(Omega, s, V, iterations=16)
    thv = rz.phase(A, Omega, s) + jnp.pi / 2  # phase of φ̇ relative to u
    if s.drive == "voltage":
        kv = s.K_a * s.N_g * A * Omega
        # I_a R_a = V cos θ − K_a N_g φ̇, φ̇ = AΩ cos(θ − θ_v)
        i_peak = jnp.sqrt(jnp.maximum(V**2 + kv**2 - 2 * V * kv * jnp.cos(thv), 0.0)) / s.R_a
    else:
        i_peak = jnp.abs(V)
    p_el = rz.power_electrical_mean(A, Omega, s, V, thv)
    p_aero = rz.power_aero_mean(A, Omega, s)
    ok = jnp.isfinite(A) & (rz.amplitude_residual(A, Omega, s, V) ** 2 < 1e-20)
    return dict(
        lift_mean_N=rz.lift_mean(A, Omega, s),
        efficiency=p_aero / p_el,
        power_electrical_W=p_el,
        power_aero_W=p_aero,
        amplitude_rad=A,
        velocity_amplitude_rad_s=A * Omega,
        current_peak_A=i_peak,
        status=jnp.where(ok, Status.OK, Status.NOT_CONVERGED).astype(jnp.int32),
    )


def bench_metrics(v: ActuatorBench, method: str = "harmonic", harmonics: HarmonicOptions = HarmonicOptions()) -> BenchMetrics:
    """Steady-state metrics of one bench (vmap for batches).

    Arguments:
        v: the bench.
        method: ``"harmonic"`` (periodic steady state of eq. (11) by harmonic balance,
            :func:`flapjax.actuator.steady_state_harmonic`) or ``"analytic"`` (eq. (31) + eqs. (42)-(44)).
        harmonics: harmonic-balance resolution.

    Returns:
        :class:`BenchMetrics`; jit/vmap/grad-able (``grad`` through the harmonic
        balance uses the implicit function theorem).
    """
    s = lump(v.summary_wing(), v.actuator, v.aero)
    wn = rz.natural_frequency(s)
    Omega = wn if v.lock_frequency else 2 * jnp.pi * v.frequency_hz
    V = v.drive_amplitude
    if method == "harmonic":
        r = steady_state_harmonic(s, V, Omega, harmonics)
        r = {k: r[k] for k in ("lift_mean_N", "efficiency", "power_electrical_W", "power_aero_W", "amplitude_rad", "velocity_amplitude_rad_s", "current_peak_A", "status")}
    elif method == "analytic":
        r = _analytic(s, V, Omega)
    else:
        raise ValueError(f"method must be 'harmonic' or 'analytic', got {method!r}")
    vals = jnp.stack([r[k] for k in r if k != "status"])
    status = jnp.where(jnp.all(jnp.isfinite(vals)), r["status"], Status.UNSTABLE).astype(jnp.int32)
    return BenchMetrics(
        frequency_hz=Omega / (2 * jnp.pi),
        natural_frequency_hz=wn / (2 * jnp.pi),
        drive_amplitude=V * jnp.ones_like(Omega),
        **{k: r[k] for k in r if k != "status"},
        status=status,
    )
