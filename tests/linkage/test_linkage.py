"""Tests of the four-bar flapping linkage (Vejdani et al. 2022, Sec. 2).

References are independent: the closed form eq. (2), dense sampling, law-of-cosines
geometry, scipy quadrature with brentq root-finding, central finite differences.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

import flapjax  # noqa: F401  (float64)
from flapjax import linkage as L
from flapjax.config import ConfigError
from flapjax.status import Status

LK = L.make_linkage(1.0, 4.0, 1.6, 4.2, 1.5)
BETA = jnp.linspace(0.0, 2 * jnp.pi, 2001)


def _designs(n=20, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        r = rng.uniform(1.1, 7.0, 3)
        lk = L.make_linkage(1.0, *r, rng.uniform(1.0, 2.0))
        lo, hi = L.transmission_angle_range(lk)
        if np.min(np.asarray(L.assembly_margins(lk))) > 0 and float(lo) > 0.3 and float(hi) < np.pi - 0.3:
            out.append(lk)
    return out


def test_autodiff_G_matches_eq2():
    err = 0.0
    for lk in [LK] + _designs(10):
        err = max(err, float(jnp.max(jnp.abs(L.transmission(lk, BETA) - L.transmission_eq2(lk, BETA)))))
    assert err < 1e-10


def test_geometry_closes_and_transmission_angle():
    # rocker tip D from eq. (1) is at coupler distance L2 from the crank tip
    lk = LK
    C = jnp.stack([lk.L1 * jnp.cos(BETA), lk.L1 * jnp.sin(BETA)])
    phi = L.rocker_angle(lk, BETA)
    D = jnp.stack([lk.L3 * jnp.cos(phi), lk.L4 + lk.L3 * jnp.sin(phi)])
    assert float(jnp.max(jnp.abs(jnp.linalg.norm(D - C, axis=0) - lk.L2))) < 1e-12
    # transmission angle = angle between coupler (D->C) and rocker (D->R)
    u, v = C - D, jnp.stack([0.0 * BETA, lk.L4 + 0.0 * BETA]) - D
    mu = jnp.arccos(jnp.sum(u * v, axis=0) / (jnp.linalg.norm(u, axis=0) * jnp.linalg.norm(v, axis=0)))
    assert float(jnp.max(jnp.abs(mu - L.transmission_angle(lk, BETA)))) < 1e-10
    lo, hi = L.transmission_angle_range(lk)
    assert abs(float(lo) - float(mu.min())) < 1e-6 and abs(float(hi) - float(mu.max())) < 1e-6


def test_stroke_extremes_against_dense_sampling():
    b = jnp.linspace(0.0, 2 * jnp.pi, 200001)
    for lk in [LK] + _designs(10, seed=1):
        st = L.stroke(lk)
        p = np.asarray(L.rocker_angle(lk, b))
        assert abs(p.max() - float(st.phi_hi)) < 1e-8 and abs(p.min() - float(st.phi_lo)) < 1e-8
        assert abs(float(st.stroke) - float(lk.gear_ratio) * (p.max() - p.min())) < 1e-7
        # downstroke: phi increases on [beta_lo, beta_hi]
        bd = jnp.linspace(st.beta_lo + 1e-3, st.beta_hi - 1e-3, 101)
        bu = jnp.linspace(st.beta_hi + 1e-3, st.beta_lo + 2 * jnp.pi - 1e-3, 101)
        assert bool(jnp.all(L.transmission(lk, bd) > 0)) and bool(jnp.all(L.transmission(lk, bu) < 0))
        assert int(st.status) == Status.OK


def test_assembly_and_grashof_messages():
    assert L.check_linkage(LK) == [] and L.grashof(LK) == "crank-rocker"
    bad = L.make_linkage(1.0, 2.0, 1.5, 4.2, 1.0)  # coupler + rocker too short: L2 + L3 < L4 + L1
    msgs = L.check_linkage(bad)
    assert any("Grashof" in m for m in msgs) and any("asin argument" in m for m in msgs)
    st = L.stroke(bad)
    assert int(st.status) == Status.INFEASIBLE and np.isfinite(float(st.stroke))
    assert np.all(np.isfinite(np.asarray(L.rocker_angle(bad, BETA))))
    assert "double-crank" == L.grashof(L.make_linkage(3.0, 3.5, 4.0, 1.0))


def _j_reference(lk):
    """J_design by scipy: brentq on each branch, adaptive quad in phi."""
    st = L.stroke(lk)
    phi_j = jax.jit(lambda b: L.rocker_angle(lk, b))
    G_j = jax.jit(lambda b: L.transmission(lk, b))
    f = lambda b: float(phi_j(b))  # noqa: E731
    n = float(lk.gear_ratio)
    blo, bhi = float(st.beta_lo), float(st.beta_hi)

    def integrand(p):  # p: rocker angle
        bd = scipy.optimize.brentq(lambda b: f(b) - p, blo, bhi, xtol=1e-15)
        bu = scipy.optimize.brentq(lambda b: f(b) - p, bhi, blo + 2 * np.pi, xtol=1e-15)
        g = float(G_j(bd)) + float(G_j(bu))
        return (n * g) ** 2 * n

    val, _ = scipy.integrate.quad(integrand, float(st.phi_lo), float(st.phi_hi), epsabs=1e-13, epsrel=1e-11, limit=200)
    return val


def test_j_design_against_scipy_and_quadrature_convergence():
    ref = _j_reference(LK)
    j64 = float(L.j_design(LK, 64))
    assert abs(j64 - ref) / ref < 1e-8
    # spectral convergence in theta: 32 vs 64 nodes agree to 1e-12
    assert abs(float(L.j_design(LK, 32)) - j64) / j64 < 1e-12


def test_j_design_gradient_matches_fd():
    Lv = jnp.array([1.0, 4.0, 1.6, 4.2])
    f = jax.jit(lambda v: L.j_design(L.make_linkage(v[0], v[1], v[2], v[3], 1.5)))
    g = np.asarray(jax.grad(f)(Lv))
    h = 1e-5
    fd = np.array([(float(f(Lv.at[i].add(h))) - float(f(Lv.at[i].add(-h)))) / (2 * h) for i in range(4)])
    assert np.max(np.abs(g - fd)) / np.max(np.abs(fd)) < 1e-5
    # scale invariance: J depends on ratios only, so sum L_i dJ/dL_i = 0
    assert abs(float(np.dot(g, np.asarray(Lv)))) < 1e-10 * np.max(np.abs(g))


def test_wing_kinematics_for_a_motor_profile():
    # beta(t) = w t + a sin(t): compare phi_dot, phi_ddot with FD in time
    w, a = 50.0, 0.3
    beta = lambda t: w * t + a * jnp.sin(20 * t)  # noqa: E731
    t = jnp.linspace(0.0, 0.2, 41)
    bd = w + 20 * a * jnp.cos(20 * t)
    bdd = -400 * a * jnp.sin(20 * t)
    phi, pd, pdd = L.wing_kinematics(LK, beta(t), bd, bdd)
    h = 1e-6
    p = lambda tt: L.wing_angle(LK, beta(tt))  # noqa: E731
    fd1 = (p(t + h) - p(t - h)) / (2 * h)
    fd2 = (p(t + h) - 2 * p(t) + p(t - h)) / h**2
    assert float(jnp.max(jnp.abs(pd - fd1))) < 1e-6 * float(jnp.max(jnp.abs(pd)))
    assert float(jnp.max(jnp.abs(pdd - fd2))) < 1e-3 * float(jnp.max(jnp.abs(pdd)))


def test_inverse_kinematics_forward_roundtrip():
    lk = L.make_linkage(1.0, 5.9, 1.3755, 6.0, 1.5)
    st = L.stroke(lk)
    T = 0.05
    tseg = (0.3 * T, 0.2 * T, 0.25 * T, 0.25 * T)
    chk = L.forward_check(lk, tseg, st.stroke)
    assert chk["rel_error"] < 1e-8 and chk["phi_error"] < 1e-8
    t = jnp.linspace(0.0, T, 201)
    phi, pd, pdd, ds = L.split_cycle_profile(t, tseg, st.stroke)
    inv = jax.jit(L.inverse_kinematics, static_argnames=())
    mp = inv(lk, phi, pd, pdd, ds, wing_inertia=3.75e-7, aero_damping=2.5e-7)
    assert int(mp.status.max()) == Status.OK and bool(jnp.all(mp.beta_dot > 0))
    # power balance through the ideal linkage: tau_m beta_dot = tau_w phi_dot
    assert float(jnp.max(jnp.abs(mp.motor_torque * mp.beta_dot - mp.wing_torque * pd))) < 1e-10
    # the split-cycle profile integrates to the requested stroke (area of Fig. 7(b))
    assert abs(float(phi.max() - phi.min()) - float(st.stroke)) < 1e-12
    # a wing angle beyond the stroke is flagged, not garbage
    bad = inv(lk, phi * 1.1, pd, pdd, ds)
    assert int(bad.status.max()) == Status.INFEASIBLE and bool(jnp.all(jnp.isfinite(bad.beta_dot)))


def test_design_baseline_local_check_and_constraints():
    ref = L.make_linkage(1.0, 4.0, 1.6, 4.2, 1.5)
    prob = L.make_problem(1.0, math.radians(140), math.radians(30), 1.5, 1.2, 6.0, n_nodes=32, reference=ref)
    x0 = L.sample_starts(prob, 1, 0)
    base = L.baseline_nelder_mead(prob, x0)
    xb = base["x"][base["best"]]
    h, g = L.design_constraints(prob, jnp.asarray(xb))
    assert abs(float(h[0])) < 1e-8 and float(jnp.max(g)) <= 1e-9
    lk = prob.linkage(jnp.asarray(xb))
    assert abs(math.degrees(float(L.stroke(lk).stroke)) - 140) < 0.01
    mlo, mhi = L.transmission_angle_range(lk)
    # transmission-angle limits checked by dense sampling too
    mu = L.transmission_angle(lk, BETA)
    assert float(mu.min()) >= math.radians(30) - 1e-9 and float(mu.max()) <= math.radians(150) + 1e-9
    chk = L.local_check(prob, xb, n_dirs=40)
    assert chk["feasible"] > 20 and chk["better"] == 0


def test_config_errors(tmp_path):
    from flapjax.commands.linkage import load_config

    p = tmp_path / "bad.toml"
    p.write_text("[linkage]\nL2 = 8.0\nL3 = 6.0\n")  # mm: too short to span L4 + L1
    with pytest.raises(ConfigError) as e:
        load_config(str(p))
    assert "assemble" in str(e.value) and "Grashof" in str(e.value)
    p.write_text("[linkage]\ngear_ratio = 1.0\n[design]\nstroke_deg = 170\n")
    with pytest.raises(ConfigError) as e:
        load_config(str(p))
    assert "unreachable" in str(e.value) and e.value.key == "design.stroke_deg"
    cfg = load_config(None)
    assert abs(cfg["design"]["stroke_deg"] - math.radians(140)) < 1e-15 and cfg["linkage"]["L1"] == 0.005
