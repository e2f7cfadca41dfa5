"""Wing geometry (eqs. (1), (2), (5)), coefficients (eq. (4)) and the spring (eq. (45))."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

from flapjax.actuator._model import spring_stiffness_from_wire
from flapjax.actuator._aero import Aero, drag_coefficient, lift_coefficient
from flapjax.actuator._wing import PlanformWing, offset_correction


def test_dickinson_coefficients_at_45deg():
    # Seeds README / Dickinson et al. (1999): C_L(45°) ≈ 1.80, C_D(45°) ≈ 1.70.
    assert float(lift_coefficient(45.0)) == pytest.approx(1.80, abs=0.01)
    assert float(drag_coefficient(45.0)) == pytest.approx(1.70, abs=0.01)
    # independent evaluation with numpy, degrees
    a = 30.0
    assert float(lift_coefficient(a)) == pytest.approx(0.225 + 1.58 * np.sin(np.radians(2.13 * a - 7.2)), rel=1e-14)


def _chord(pw, r):
    p, q, R, c = (float(v) for v in (pw.p, pw.q, pw.span_m, pw.chord_m))
    shape = lambda x: (x / R) ** (p - 1) * (1 - x / R) ** (q - 1)
    norm = integrate.quad(shape, 0, R, epsabs=0, epsrel=1e-13, limit=200)[0] / R
    return c * shape(r) / norm


@pytest.mark.parametrize("p,q", [(1.0, 1.0), (2.0, 1.5), (3.0, 2.0)])
def test_planform_moments_against_quad(p, q):
    pw = PlanformWing(0.05, 0.01, p, q, areal_density_kg_m2=0.1)
    R = 0.05
    c = lambda r: _chord(pw, r)
    S = integrate.quad(c, 0, R, epsabs=0, epsrel=1e-13, limit=200)[0]
    assert S / R == pytest.approx(0.01, rel=1e-10)  # mean chord
    m = [integrate.quad(lambda r: c(r) * r**k, 0, R, epsabs=0, epsrel=1e-13, limit=200)[0] for k in (1, 2, 3)]
    r1, r2, r3 = pw.moments()
    assert float(r1) == pytest.approx(m[0] / (0.01 * R**2), rel=1e-9)
    assert float(r2) ** 2 == pytest.approx(m[1] / (0.01 * R**3), rel=1e-9)
    assert float(r3) ** 3 == pytest.approx(m[2] / (0.01 * R**4), rel=1e-9)
    w = pw.to_wing()
    # eq. (1): J_w = ∫ ρ_w c(r) r² dr ; eq. (5): r_cp = ∫ c r³ / ∫ c r²
    assert float(w.inertia_kg_m2) == pytest.approx(0.1 * m[1], rel=1e-9)
    assert float(w.center_of_pressure_m) == pytest.approx(m[2] / m[1], rel=1e-9)


def test_offset_correction_equals_integration_about_the_stroke_axis():
    # eq. (2) must equal the moments of the same planform measured from the stroke axis O'.
    R, d, cbar = 0.05, 0.008, 0.012
    pw = PlanformWing(R, cbar, 2.0, 1.5, 0.1, offset_m=d)
    c = lambda r: _chord(PlanformWing(R, cbar, 2.0, 1.5, 0.1), r)
    Rp = R + d
    S = integrate.quad(c, 0, R, epsabs=0, epsrel=1e-13, limit=200)[0]
    cp = S / Rp  # c̄' = R c̄ / R'
    mom = [integrate.quad(lambda r: c(r) * (r + d) ** k, 0, R, epsabs=0, epsrel=1e-13, limit=200)[0] for k in (1, 2, 3)]
    w = pw.to_wing()
    assert float(w.span_m) == pytest.approx(Rp, rel=1e-14)
    assert float(w.chord_m) == pytest.approx(cp, rel=1e-12)
    assert float(w.r1_hat) == pytest.approx(mom[0] / (cp * Rp**2), rel=1e-9)
    assert float(w.second_moment) == pytest.approx(mom[1] / (cp * Rp**3), rel=1e-9)
    assert float(w.third_moment) == pytest.approx(mom[2] / (cp * Rp**4), rel=1e-9)
    # and J_w about O' is ρ_w ∫ c(r)(r + d)² dr
    assert float(w.inertia_kg_m2) == pytest.approx(0.1 * mom[1], rel=1e-9)


def test_planform_moments_are_differentiable():
    def f(theta):
        p, q = theta
        w = PlanformWing(0.05, 0.01, p, q, 0.1, offset_m=0.005).to_wing()
        return w.inertia_kg_m2 * 1e8 + w.third_moment

    x = jnp.array([2.0, 1.5])
    g = jax.grad(f)(x)
    h = 1e-6
    for i in range(2):
        e = jnp.zeros(2).at[i].set(h)
        fd = (f(x + e) - f(x - e)) / (2 * h)
        assert float(g[i]) == pytest.approx(float(fd), rel=1e-6)


def test_wire_spring_eq45_paper_example():
    # Sec. IV-B: d = 0.3 mm, D = 2.67 mm, E = 193 GPa, n = 4.25 -> "theoretical K_s = 0.002" (1 s.f.);
    # measured 0.0019.
    k = float(spring_stiffness_from_wire(193e9, 0.3e-3, 2.67e-3, 4.25))
    assert k == pytest.approx(193e9 * 0.3e-3**4 / (64 * 2.67e-3 * 4.25), rel=1e-14)
    assert round(k, 3) == 0.002


def test_offset_correction_zero_offset_is_identity():
    out = offset_correction(0.05, 0.01, 0.45, 0.55, 0.6, 0.0)
    np.testing.assert_allclose([float(v) for v in out], [0.05, 0.01, 0.45, 0.55, 0.6], rtol=1e-14)


def test_aero_module_defaults():
    a = Aero()
    assert float(a.air_density_kg_m3) == 1.225 and float(a.alpha_deg) == 45.0
