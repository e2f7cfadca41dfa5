"""Tests of the four-bar flapping linkage (Vejdani et al. 2022, Sec. 2).

References are independent: the closed form eq. (2), dense sampling, law-of-cosines
geometry, scipy quadrature with brentq root-finding, central finite differences.
"""

import copy
import dataclasses
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

import flapjax  # noqa: F401  (float64)
from flapjax import config as C
from flapjax import linkage as L
from flapjax import optimize as O
from flapjax.config import ConfigError, Field
from flapjax.status import Status
from flapjax.compilation import timings
from cli_helpers import snapshot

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


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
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


@pytest.mark.slow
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


def test_max_feasible_stroke_closed_form_matches_stroke():
    """The numpy toggle-position swing used by the config check agrees with :func:`stroke`."""
    for lk in [LK] + _designs(10, seed=2):
        L1 = float(lk.L1)
        r2, r3, r4 = (float(getattr(lk, k)) / L1 for k in ("L2", "L3", "L4"))
        box = L.make_design(L1, 1.0, 0.01, float(lk.gear_ratio), 1.01, 10.0)
        prob = L.LinkageDesign(jnp.asarray([r2, r4]), jnp.asarray([r2, r4]), box.L1, box.stroke, box.mu_min,
                               box.gear_ratio, jnp.asarray(r3), jnp.asarray(r3))
        assert abs(L.max_feasible_stroke(prob, n_grid=1 + 1) - float(L.stroke(lk).stroke)) < 1e-9


def _small_design(free_gear=False, n_nodes=32):
    ref = L.make_linkage(1.0, 4.0, 1.6, 4.2, 1.5)
    return L.make_design(1.0, math.radians(140), math.radians(30), 1.5, 1.2, 6.0, free_gear=free_gear,
                         n_nodes=n_nodes, reference=ref)


@pytest.mark.slow
def test_design_problem_completion_and_constraints():
    """complete() solves the stroke equality; evaluate() reports the constraints of eqs. (1)-(2)."""
    prob = _small_design()
    opts = L.solver_options(starts=4, seed=1)
    U = O.start_points(prob, opts)
    X = np.asarray(L.complete_starts(prob, U))
    for x in X:
        lk = prob.linkage(jnp.asarray(x))
        assert abs(math.degrees(float(L.stroke(lk).stroke)) - 140) < 1e-7
        mu = np.asarray(L.transmission_angle(lk, BETA))
        assert mu.min() > math.radians(30) and mu.max() < math.radians(150)  # feasible starts
        assert 1.2 <= x[1] <= 6.0 and x[3] == 1.5
    ev = prob.evaluate(prob.to_x(U[0]))
    assert ev.inequality.shape == (4,) and abs(float(ev.equality[0])) < 1e-12
    assert abs(float(ev.objective) * prob.j_ref - float(L.j_design(prob.linkage(jnp.asarray(X[0])), 32))) < 1e-14


def test_config_errors_and_units(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[linkage]\nL2 = 8.0\nL3 = 6.0\n")  # mm: too short to span L4 + L1
    with pytest.raises(ConfigError) as e:
        L.load_config(str(p))
    assert "assemble" in str(e.value) and "Grashof" in str(e.value)
    p.write_text("[linkage]\ngear_ratio = 1.0\n[design]\nstroke = 170\n")
    with pytest.raises(ConfigError) as e:
        L.load_config(str(p))
    assert "unreachable" in str(e.value) and e.value.key == "design.stroke"
    p.write_text("[design]\nstroke_deg = 140\n")  # the old key names a unit it did not hold
    with pytest.raises(ConfigError) as e:
        L.load_config(str(p))
    assert e.value.key == "design.stroke_deg" and "did you mean 'stroke'" in str(e.value)
    cfg = L.load_config(None)
    d = cfg["design"]
    assert abs(d["stroke"] - math.radians(140)) < 1e-15 and abs(d["transmission_min"] - math.radians(30)) < 1e-15
    assert cfg["linkage"]["L1"] == 0.005 and abs(cfg["plot"]["crank_angles"][1] - math.radians(60)) < 1e-15
    p.write_text('[design]\nstroke = "2.3 rad"\n')
    assert L.load_config(str(p))["design"]["stroke"] == 2.3


def _field_defaults(schema):
    return {k: (copy.deepcopy(f.default) if isinstance(f, Field) else _field_defaults(f)) for k, f in schema.items()}


def test_all_defaults_written_out_resolve_like_an_empty_config(tmp_path):
    """Every schema default written in its config unit (degrees, mm) resolves like an empty config."""
    import tomli_w

    full = tmp_path / "full.toml"
    full.write_bytes(tomli_w.dumps(_field_defaults(L.SCHEMA)).encode())
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    a, b = C.load("linkage", full).values, C.load("linkage", empty).values
    assert a == b
    # the schema defaults are those of the shipped file (the shipped file changes nothing)
    assert C.load("linkage", None).values == b
    assert abs(b["design"]["transmission_min"] - math.radians(30)) < 1e-15


def _small_config(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text("[design]\nstarts = 2\nquadrature_nodes = 32\nbaseline_maxfev = 1500\n[inverse]\nsamples = 64\n"
                 "[plot]\nmotor_speeds_hz = [20.0]\ncrank_angles = [0.0, 90.0]\n")
    return p


@pytest.mark.cli
def test_study_optimum_baseline_checks_and_cli(tmp_path, capsys):
    """One small linkage study (the programs compile once for the API run and the CLI runs):

    the gradient design reaches the README optimum (J_design 0.0221253 at these bounds: it is
    scale-free), no worse than the derivative-free baseline from the same starts; no feasible
    neighbour is better; the envelope sensitivities match central differences of the re-solved
    optimum; the study writes its files, then ``flapjax linkage`` refuses the finished --out and overwrites."""
    import json
    
    from flapjax.cli import main

    cfg, out = _small_config(tmp_path), tmp_path / "out"
    study = L.run(str(cfg))
    prob, res, base = study.data["problem"], study.data["result"], study.data["baseline"]
    J = res.objective * prob.j_ref
    assert res.status == "ok" and J <= 0.0221253 * (1 + 1e-6)
    lk = study.data["linkage"]
    assert abs(math.degrees(float(L.stroke(lk).stroke)) - 140) < 1e-7
    mu = L.transmission_angle(lk, BETA)  # transmission-angle limits by dense sampling too
    assert float(mu.min()) >= math.radians(30) - 1e-9 and float(mu.max()) <= math.radians(150) + 1e-9
    assert base["violation"] <= 1e-6 and J <= base["objective"] * prob.j_ref * (1 + 1e-9)
    chk = study.data["local_check"]
    assert chk["feasible"] > 20 and chk["better"] == 0
    # sensitivities: the active set read off the AL point (the polish is off); the re-solves are chord
    # Newton on central differences of the exact gradients (the nested root solves carry first derivatives)
    u, mult = np.asarray(res.u), np.asarray(res.multipliers)
    sets = (u <= 1e-9, u >= 1 - 1e-9, np.r_[mult[:prob.m] > 0, np.ones(prob.p, bool)])
    chk = O.check_sensitivities(prob, O.with_central_blocks(prob, dataclasses.replace(res, sets=sets)))
    assert chk["checked"] == len(res.sensitivities) >= 10
    assert abs(res.sensitivities["upper[1]"]) > 1e-3  # L4/L1 sits at its upper bound
    assert chk["max_rel_error"] < 1e-5, chk

    study.save(out)  # what `flapjax linkage` writes after its run; the CLI itself runs below (refuse, overwrite)
    s = json.loads((out / "summary.json").read_text())
    for k in ("problem", "objective", "design", "constraints", "sensitivities", "evaluations", "wall_s", "status",
              "J_design", "J_design_initial", "min_transmission_deg", "max_transmission_deg", "grashof", "baseline",
              "local_check", "inverse_kinematics", "provenance"):
        assert k in s, k
    assert s["status"] == "ok" and s["J_design"] == pytest.approx(J, rel=1e-12) and s["grashof"] == "crank-rocker"
    assert abs(s["stroke_deg"] - 140) < 1e-6 and s["min_transmission_deg"] >= 30 - 1e-7
    assert set(s["design"]) == {"L2/L1", "L4/L1"} and "stroke" in s["sensitivities"]
    for f in ("motor_profile.csv", "kinematics.csv", "starts.csv", "README.txt", "fig3_phidot_vs_phi.png",
              "mechanism.png", "optimisation_history.png", "motor_profile.png", "phi_G_vs_beta.png"):
        assert (out / f).exists(), f
    before = snapshot(out)
    capsys.readouterr()
    with timings() as log:  # refused before anything is compiled or run
        assert main(["linkage", str(cfg), "--out", str(out)]) == 2
    assert log == []
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--overwrite" in err[0]
    assert snapshot(out) == before
    assert main(["linkage", str(cfg), "--out", str(out), "--overwrite", "--no-plots"]) == 0
    assert (out / "summary.json").stat().st_mtime_ns > before["summary.json"][0]


def test_experiment_uses_only_public_api():
    from pathlib import Path

    src = (Path(__file__).resolve().parents[2] / "experiments" / "linkage_design.py").read_text()
    assert "flapjax.commands" not in src
    assert not re.search(r"(from flapjax[\w.]* import [^\n]*\b_[a-z]|\b[LOC]\._[a-z]|flapjax\.[\w.]*\._)", src)
