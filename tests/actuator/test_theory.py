"""Analytic theory of Sec. III checked against independent numerics (scipy, quadrature)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, optimize

from flapjax.actuator import _theory as rz

from zd_fixtures import TABLE1_FN_HZ, system, table1

V = 6.0


def test_table1_natural_frequencies_within_0p01_hz():
    s = table1().systems()
    fn = np.asarray(jax.vmap(rz.natural_frequency)(s)) / (2 * np.pi)
    assert np.max(np.abs(fn - TABLE1_FN_HZ)) < 0.01


@pytest.mark.parametrize("i", [0, 5, 9])
@pytest.mark.parametrize("drive", ["voltage", "current"])
def test_An_closed_form_forms_agree(i, drive):
    s = system(i, drive)
    Vin = V if drive == "voltage" else 0.3
    wn = float(rz.natural_frequency(s))
    An = float(rz.amplitude_natural(s, Vin))
    # eq. (19) form
    B2, Bs1, Ku = float(s.B_2), float(s.B_s1), float(s.K_u)
    An19 = (np.sqrt(Bs1**2 + 4 * B2 * Vin * Ku) - Bs1) / (2 * B2) / wn
    assert An == pytest.approx(An19, rel=1e-12)
    # eq. (18): multiple-scales root of the frequency-response equation (17) at σ = 0
    eps, mu, k = (float(v) for v in rz.perturbation_parameters(s, Vin))
    An18 = (-mu + np.sqrt(mu**2 + 8 * k / (3 * np.pi))) / (8 / (3 * np.pi) * wn)
    assert An == pytest.approx(An18, rel=1e-12)
    # eq. (31) at Ω = ω_n
    assert float(rz.amplitude(wn, s, Vin)) == pytest.approx(An, rel=1e-12)
    assert abs(float(rz.frequency_response_residual(An, wn, s, Vin))) < 1e-10 * (k / (2 * wn)) ** 2


@pytest.mark.parametrize("i", [0, 4, 9])
def test_amplitude_solves_eq31_polynomial(i):
    s = system(i)
    A_of = jax.jit(lambda w: rz.amplitude(w, s, V))
    for f in [15.0, 25.0, 40.0, 60.0]:
        W = 2 * np.pi * f
        A = float(A_of(W))
        # independent: numpy roots of the quartic eq. (31)
        B2, Bs1, Js, Ks, Ku = (float(v) for v in (s.B_2, s.B_s1, s.J_s, s.K_s, s.K_u))
        coeffs = [B2**2 * W**4, 2 * Bs1 * B2 * W**3, Ks**2 + Js**2 * W**4 + (Bs1**2 - 2 * Js * Ks) * W**2, 0.0, -(Ku * V) ** 2]
        roots = np.roots(coeffs)
        pos = [r.real for r in roots if abs(r.imag) < 1e-9 * abs(r) and r.real > 0]
        assert len(pos) == 1
        assert A == pytest.approx(pos[0], rel=1e-10)
        assert abs(float(rz.amplitude_residual(A, W, s, V))) < 1e-10


@pytest.mark.parametrize("i", range(10))
def test_corrected_peak_is_maximiser_of_A(i):
    s = system(i)
    wp, Ap = (float(v) for v in rz.peak(s, V))
    wn = float(rz.natural_frequency(s))
    A_of = jax.jit(lambda w: rz.amplitude(w, s, V))
    res = optimize.minimize_scalar(lambda w: -float(A_of(w)), bounds=(0.3 * wn, 1.2 * wn), method="bounded", options={"xatol": 1e-10})
    assert wp == pytest.approx(res.x, rel=1e-6)
    assert Ap == pytest.approx(-res.fun, rel=1e-10)
    assert wp < wn


def test_linear_peak_and_damped_frequency_formulae():
    s = system(3)
    xi = float(rz.damping_ratio(s, V))
    wn = float(rz.natural_frequency(s))
    An = float(rz.amplitude_natural(s, V))
    assert xi == pytest.approx((float(s.B_s1) + float(s.B_2) * wn * An) / (2 * np.sqrt(float(s.J_s * s.K_s))), rel=1e-12)
    assert float(rz.peak_linear(s, V)) == pytest.approx(wn * np.sqrt(1 - 2 * xi**2), rel=1e-12)
    wd = float(rz.damped_frequency(s, V))
    assert wd == pytest.approx(wn * np.sqrt(1 - xi**2), rel=1e-12)
    # eq. (40): A_d solves eq. (31) at ω_d
    Ad = float(rz.amplitude(wd, s, V))
    assert abs(float(rz.amplitude_residual(Ad, wd, s, V))) < 1e-10


def test_slow_flow_fixed_point_satisfies_frequency_response():
    s = system(2)
    wn = float(rz.natural_frequency(s))
    eps = float(s.B_s2 / s.J_s)
    for dW in [-5.0, 0.0, 3.0]:
        sigma = dW / eps
        flow = jax.jit(lambda a, g: jnp.stack(rz.slow_flow(a, g, sigma, s, V)))
        sol = optimize.fsolve(lambda y: np.asarray(flow(y[0], y[1])), [float(rz.amplitude_natural(s, V)), 1.5], xtol=1e-13)
        A = sol[0]
        r = float(rz.frequency_response_residual(A, wn + dW, s, V))
        _, mu, k = rz.perturbation_parameters(s, V)
        assert abs(r) < 1e-9 * float(k / (2 * wn)) ** 2
        assert A == pytest.approx(float(rz.amplitude_multiple_scales(wn + dW, s, V)), rel=1e-8)


def test_energetics_against_quadrature():
    s = system(5)
    A, W = 1.2, 2 * np.pi * 30.0
    Bs2 = float(s.B_s2)
    T = 2 * np.pi / W
    pd = integrate.quad(lambda t: Bs2 * abs(A * W * np.cos(W * t)) ** 3, 0, T, limit=200)[0] / T
    assert float(rz.power_aero_mean(A, W, s)) == pytest.approx(pd, rel=1e-9)
    lift = integrate.quad(lambda t: float(s.lift_gain) * (A * W * np.cos(W * t)) ** 2, 0, T)[0] / T
    assert float(rz.lift_mean(A, W, s)) == pytest.approx(lift, rel=1e-10)
    # electrical power, voltage drive, φ̇ in phase with u (eq. (43)): mean of u (u - K_a N φ̇)/R_a
    Ra, Ka, N = float(s.R_a), float(s.K_a), float(s.N_g)
    pe = integrate.quad(lambda t: V * np.cos(W * t) * (V * np.cos(W * t) - Ka * N * A * W * np.cos(W * t)) / Ra, 0, T)[0] / T
    assert float(rz.power_electrical_mean(A, W, s, V, velocity_phase=0.0)) == pytest.approx(pe, rel=1e-10)
    assert float(rz.efficiency(A, W, s, V, velocity_phase=0.0)) == pytest.approx(pd / pe, rel=1e-9)


def test_linearisation_error_eq23_24():
    s = system(1)
    A, W = 1.1, 2 * np.pi * 33.0
    Bs2 = float(s.B_s2)
    T = 2 * np.pi / W

    def err_quad(B1):
        f = lambda t: (B1 * (-A * W * np.sin(W * t)) - Bs2 * (-A * W * np.sin(W * t)) * abs(A * W * np.sin(W * t))) ** 2
        return integrate.quad(f, 0, T, limit=200)[0] / T

    for B1 in [0.0, 1e-5, 3e-5]:
        assert float(rz.linearisation_error(A, W, B1, s)) == pytest.approx(err_quad(B1), rel=1e-8)
    res = optimize.minimize_scalar(err_quad, bounds=(0, 1e-3), method="bounded", options={"xatol": 1e-14})
    assert res.x == pytest.approx(float(rz.equivalent_damping(A, W, s)), rel=1e-5)
    assert float(rz.linearisation_error_min(A, W, s)) == pytest.approx(res.fun, rel=1e-8)


def test_predict_is_vmappable_and_ok():
    s = table1().systems()
    p = jax.jit(jax.vmap(lambda s_: rz.predict(s_, V)))(s)
    assert p.omega_n.shape == (10,)
    assert np.all(np.asarray(p.status) == 0)
    assert np.all(np.asarray(p.omega_p) < np.asarray(p.omega_n))
