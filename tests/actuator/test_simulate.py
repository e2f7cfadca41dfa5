"""The diffrax simulation of eqs. (11)/(39) against scipy.integrate.solve_ivp and conservation laws."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, optimize

from flapjax.actuator import _theory as rz
from flapjax.actuator._simulate import SimOptions, linear_damping_39, simulate
from flapjax.status import Status

from zd_fixtures import system

OPTS = SimOptions(method="transient")
sim = jax.jit(simulate, static_argnames=("opts",))


def _scipy_steady(s, V, Omega, cycles, drive):
    """Independent numpy/scipy implementation of eq. (11) from the same analytic start."""
    Js, Bs1, Bs2, Ks, Ku = (float(v) for v in (s.J_s, s.B_s1, s.B_s2, s.K_s, s.K_u))
    Ra, Ka, N = float(s.R_a), float(s.K_a), float(s.N_g)
    # start: the positive root of the quartic eq. (31) and the linear-model phase
    B2 = 8 / (3 * np.pi) * Bs2
    W = Omega
    roots = np.roots([B2**2 * W**4, 2 * Bs1 * B2 * W**3, (Ks - Js * W**2) ** 2 + Bs1**2 * W**2, 0.0, -(Ku * V) ** 2])
    A0 = max(r.real for r in roots if abs(r.imag) < 1e-9 * abs(r))
    ph = -np.arctan2((Bs1 + B2 * W * A0) * W, Ks - Js * W**2)

    def rhs(t, y):
        phi, v = y[0], y[1]
        u = V * np.cos(W * t)
        acc = (Ku * u - Bs1 * v - Bs2 * abs(v) * v - Ks * phi) / Js
        if drive == "voltage":
            pel = u * (u - Ka * N * v) / Ra
        else:
            pel = u * (Ra * u + Ka * N * v)
        return [v, acc, v * v, pel, Bs2 * abs(v) ** 3]

    T = 2 * np.pi / W
    sol = integrate.solve_ivp(rhs, (0, cycles * T), [A0 * np.cos(ph), -A0 * W * np.sin(ph), 0, 0, 0], method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
    t0, t1 = (cycles - 1) * T, cycles * T
    ts = np.linspace(t0, t1, 4097)
    y = sol.sol(ts)
    k = int(np.argmax(y[0]))
    amp = -optimize.minimize_scalar(lambda t: -sol.sol(t)[0], bounds=(ts[max(k - 1, 0)], ts[min(k + 1, 4096)]), method="bounded", options={"xatol": 1e-14}).fun
    kv = int(np.argmax(y[1]))
    vamp = -optimize.minimize_scalar(lambda t: -sol.sol(t)[1], bounds=(ts[max(kv - 1, 0)], ts[min(kv + 1, 4096)]), method="bounded", options={"xatol": 1e-14}).fun
    y0, y1 = sol.sol(t0), sol.sol(t1)
    means = (y1[2:] - y0[2:]) / T
    return amp, vamp, float(s.lift_gain) * means[0], means[1], means[2]


@pytest.mark.parametrize("i,f_hz", [(0, 20.0), (0, None), (9, None), (9, 45.0), (5, 28.0)])
@pytest.mark.parametrize("drive", ["voltage", "current"])
def test_steady_state_matches_solve_ivp(i, f_hz, drive):
    s = system(i, drive)
    V = 6.0 if drive == "voltage" else 0.6
    W = float(rz.natural_frequency(s)) if f_hz is None else 2 * np.pi * f_hz
    # current drive has almost no electrical damping (B_s1 = η N² B_m): it settles more slowly
    opts = OPTS if drive == "voltage" else SimOptions(method="transient", cycles=48)
    r = sim(s, V, W, opts)
    amp, vamp, lift, pel, paero = _scipy_steady(s, V, W, opts.cycles, drive)
    assert int(r.status) == Status.OK
    assert float(r.amplitude_rad) == pytest.approx(amp, rel=1e-6)
    assert float(r.velocity_amplitude_rad_s) == pytest.approx(vamp, rel=1e-6)
    assert float(r.lift_mean_N) == pytest.approx(lift, rel=1e-6)
    assert float(r.power_electrical_W) == pytest.approx(pel, rel=1e-6)
    assert float(r.power_aero_W) == pytest.approx(paero, rel=1e-6)


@pytest.mark.parametrize("i", [1, 7])
def test_energy_balance_over_a_steady_cycle(i):
    # Over a periodic cycle the mean of d/dt(kinetic + spring energy) vanishes:
    # mean(K_u u φ̇ - B_s1 φ̇²) = mean(B_s2 |φ̇|³).
    s = system(i)
    for f in [22.0, 31.0, 44.0]:
        r = sim(s, 6.0, 2 * np.pi * f, OPTS)
        assert float(r.power_mechanical_W) == pytest.approx(float(r.power_aero_W), rel=1e-8)


@pytest.mark.parametrize("i", [0, 6])
def test_linear_model_39_at_natural_frequency_is_exact(i):
    # With B_l from eq. (39) the linear model's steady amplitude at ω_n is exactly A_n of eq. (38),
    # in quadrature with the input (∠G = −π/2), and its velocity amplitude is A_n ω_n.
    s = system(i)
    W = float(rz.natural_frequency(s))
    r = sim(s, 6.0, W, SimOptions(method="transient", model="linear", cycles=30))
    An = float(rz.amplitude_natural(s, 6.0))
    assert int(r.status) == Status.OK
    assert float(r.amplitude_rad) == pytest.approx(An, rel=1e-8)
    assert float(r.velocity_amplitude_rad_s) == pytest.approx(An * W, rel=1e-8)
    assert float(r.phase_rad) == pytest.approx(-np.pi / 2, abs=1e-8)


def test_linear_model_off_resonance_matches_transfer_function():
    s = system(3)
    W = 2 * np.pi * 25.0
    Bl = float(linear_damping_39(s, 6.0))
    r = sim(s, 6.0, W, SimOptions(method="transient", model="linear", cycles=30))
    G = float(s.K_u) / abs(float(s.K_s) - float(s.J_s) * W**2 + 1j * Bl * W)
    assert float(r.amplitude_rad) == pytest.approx(6.0 * G, rel=1e-8)


def test_unsettled_response_is_flagged():
    s = system(4)
    r = sim(s, 6.0, 2 * np.pi * 30.0, SimOptions(method="transient", cycles=3, initial="rest"))
    assert int(r.status) == Status.NOT_CONVERGED
    assert float(r.settle) > 1e-6


def test_solver_failure_is_flagged_not_nan():
    s = system(4)
    r = sim(s, 6.0, 2 * np.pi * 30.0, SimOptions(method="transient", stepping="adaptive", max_steps=20))
    assert int(r.status) == Status.MAX_STEPS


def test_adaptive_and_fixed_stepping_agree():
    s = system(2)
    W = 2 * np.pi * 29.0
    a = sim(s, 6.0, W, SimOptions(method="transient", stepping="adaptive", rtol=1e-11, atol=1e-11))
    b = sim(s, 6.0, W, OPTS)
    assert float(a.amplitude_rad) == pytest.approx(float(b.amplitude_rad), rel=1e-7)
    assert float(a.lift_mean_N) == pytest.approx(float(b.lift_mean_N), rel=1e-7)


def test_amplitude_at_natural_frequency_within_2pct_of_eq38_all_wings():
    from zd_fixtures import table1

    s = table1().systems()
    r = jax.jit(jax.vmap(lambda s_: simulate(s_, 6.0, rz.natural_frequency(s_))))(s)
    An = jax.vmap(lambda s_: rz.amplitude_natural(s_, 6.0))(s)
    assert np.all(np.asarray(r.status) == Status.OK)
    assert np.max(np.abs(np.asarray(r.amplitude_rad / An) - 1)) < 0.02


@pytest.mark.parametrize("i,f_hz", [(0, 20.0), (0, None), (9, None), (9, 45.0), (5, 28.0)])
@pytest.mark.parametrize("drive", ["voltage", "current"])
def test_harmonic_balance_matches_solve_ivp(i, f_hz, drive):
    # The default steady-state solver (harmonic balance) against the independent scipy transient,
    # run long enough to settle.
    s = system(i, drive)
    V = 6.0 if drive == "voltage" else 0.6
    W = float(rz.natural_frequency(s)) if f_hz is None else 2 * np.pi * f_hz
    r = sim(s, V, W, SimOptions())
    amp, vamp, lift, pel, paero = _scipy_steady(s, V, W, 48, drive)
    assert int(r.status) == Status.OK
    assert float(r.amplitude_rad) == pytest.approx(amp, rel=1e-6)
    assert float(r.lift_mean_N) == pytest.approx(lift, rel=1e-6)
    assert float(r.power_electrical_W) == pytest.approx(pel, rel=1e-6)
    assert float(r.power_aero_W) == pytest.approx(paero, rel=1e-6)
    assert float(r.velocity_amplitude_rad_s) == pytest.approx(vamp, rel=1e-5)
    # the Galerkin solution conserves energy exactly: input power = aerodynamic dissipation
    assert float(r.power_mechanical_W) == pytest.approx(float(r.power_aero_W), rel=1e-9)


@pytest.mark.study
def test_harmonic_balance_matches_transient_on_the_paper_grid():
    from zd_fixtures import table1

    p = table1()
    s = p.systems()
    f = jnp.asarray(p.paper_frequency_hz)
    run = lambda o: jax.jit(jax.vmap(lambda s_: jax.vmap(lambda f_: simulate(s_, 6.0, 2 * jnp.pi * f_, o))(f)))(s)
    hb, tr = run(SimOptions()), run(SimOptions(method="transient", cycles=24, steps_per_cycle=512))
    assert np.all(np.asarray(hb.status) == Status.OK) and np.all(np.asarray(tr.status) == Status.OK)
    for m in ["amplitude_rad", "velocity_amplitude_rad_s", "lift_mean_N"]:
        assert np.max(np.abs(np.asarray(getattr(hb, m)) / np.asarray(getattr(tr, m)) - 1)) < 1e-5, m


def test_harmonic_balance_flags_a_non_converged_solve():
    from flapjax.actuator._periodic import HarmonicOptions, solve_harmonics

    s = system(3)
    _, st, _ = jax.jit(lambda: solve_harmonics(s, 6.0, 2 * np.pi * 30.0, HarmonicOptions(newton_steps=1)))()
    assert int(st) == Status.NOT_CONVERGED
