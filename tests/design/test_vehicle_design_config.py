"""Vehicle co-design config (issue 14): the shipped file resolves in SI, and its user errors are one line with
exit code 2 before anything is computed. The co-design's numerical checks (hover at the optimum, constraints,
power against the sequential design, gradients against central differences) take ~10 min and run in
``experiments/vehicle_codesign_checks.py``."""

import jax
import numpy as np
import pytest

from flapjax import design
from flapjax.cli import main


def test_shipped_config_resolves_in_si():
    c = design.load_vehicle_design_config().values
    d = c["design"]
    assert c["drive"]["kind"] == "direct" and d["objective"] == "min_power"
    assert d["variables"]["wing_span"] == pytest.approx([0.065, 0.085], rel=1e-12)  # mm -> m
    assert d["variables"]["frequency"] is None and d["constraints"]["stroke_max"] is None  # defaults: given, stops


@pytest.mark.parametrize("text, key", [
    ("[design.variables]\ngear_ratio = [13.0, 8.0]\n", "design.variables.gear_ratio"),
    ('[design.variables]\nL2_L1 = [5.0, 7.0]\n', "design.variables.L2_L1"),  # link ratios on the direct drive
    ('[drive]\nkind = "fourbar"\nfree_frequency = true\n[design.variables]\nfrequency = [15.0, 25.0]\n',
     "design.variables.frequency"),
    ("[design.variables]\nwing_chord = []\n[sweep.grid]\nwing_chord = [28.0, 30.0]\n", "sweep.grid.wing_chord"),
    ("[sweep.grid]\nwing_spam = [70.0, 75.0]\n", "sweep.grid.wing_spam"),
    ("[design]\nstarts = 0\n", "design.starts"),
])
def test_user_errors_are_one_line(tmp_path, capsys, text, key):
    f = tmp_path / "bad.toml"
    f.write_text("[gear]\nratio = 10.0\n" + text)  # a vehicle table: the vehicle_design kind
    assert main(["design", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and "bad.toml" in err[0] and "parameter path" not in err[0], err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_quick_flag(tmp_path, capsys, monkeypatch):
    seen = {}

    def fake_study(cfg, out=None):
        seen["quick"] = cfg["design"]["quick"]
        raise SystemExit(0)  # stop before anything is computed

    fake_study.takes_out = True
    monkeypatch.setattr(design, "run_vehicle_design", fake_study)
    with pytest.raises(SystemExit):
        main(["design", "configs/vehicle_design.toml", "--quick", "--out", str(tmp_path / "a")])
    assert seen == {"quick": True}
    assert main(["design", "configs/design.toml", "--quick", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.toml" in err[0] and "--quick" in err[0], err
    assert not (tmp_path / "b").exists()


def test_sweep_and_fourbar_configs_resolve_in_si():
    sw = design.load_vehicle_design_config("configs/vehicle_sweep.toml").values["sweep"]
    assert not sw["co_design"] and sw["chunk_size"] == 100
    assert len(sw["grid"]["spring_stiffness"]) == len(sw["grid"]["gear_ratio"]) == len(sw["grid"]["wing_span"]) == 10
    assert sw["grid"]["wing_span"][0] == pytest.approx(0.065, rel=1e-12)  # mm -> m
    fb = design.load_vehicle_design_config("configs/vehicle_design_fourbar.toml").values
    assert fb["drive"]["kind"] == "fourbar" and fb["design"]["variables"]["spring_stiffness"] == []
    assert fb["design"]["constraints"]["transmission_angle_min"] == pytest.approx(np.radians(30.0), rel=1e-12)
    assert fb["design"]["polish"] and fb["design"]["polish_hessian"] == "central_damped"
    assert design.load_vehicle_design_config("configs/vehicle_design.toml").values["design"]["polish_hessian"] == "central"


def test_continuation_order_warm_starts_from_earlier_chunks():
    rng = np.random.default_rng(1)
    U = rng.random((57, 3))
    order, parent = design.continuation_order(U, np.full(3, 0.5), 8)
    assert sorted(order.tolist()) == list(range(57))
    pos = np.empty(57, int)
    pos[order] = np.arange(57)
    chunk = pos // 8
    first = order[:8]
    assert np.all(parent[first] == -1)  # the first chunk starts from the base
    d_base = np.linalg.norm(U - 0.5, axis=1)
    assert set(first) == set(np.argsort(d_base)[:8])  # ... and holds the designs nearest to it
    for i in range(57):
        j = parent[i]
        if j >= 0:
            assert chunk[j] < chunk[i]  # the warm start is solved before
            earlier = np.flatnonzero(chunk < chunk[i])
            best = np.min(np.linalg.norm(U[earlier] - U[i], axis=1))
            assert np.linalg.norm(U[j] - U[i]) == pytest.approx(best) and best < d_base[i]  # nearest solved one


@pytest.mark.slow
def test_newton_chord_steps_follow_the_last_newton_jacobian():
    """The sweep's hover iteration on a small nonlinear system: its iterates against a NumPy Newton/chord
    iteration written out by hand (the chord steps keep the last Newton step's Jacobian), its root against
    scipy's, and the chord steps' slower (linear) convergence against Newton's."""
    from scipy.optimize import fsolve

    def fun(z, xp=jax.numpy):
        return xp.stack([z[0] ** 2 + z[1] ** 2 - 4.0 + 0.1 * xp.sin(z[2]), xp.exp(z[0]) + z[1] - 1.0,
                         z[2] ** 3 + z[0] * z[2] - 0.5])

    def jac(z):
        return np.array([[2 * z[0], 2 * z[1], 0.1 * np.cos(z[2])], [np.exp(z[0]), 1.0, 0.0],
                         [z[2], 0.0, 3 * z[2] ** 2 + z[0]]])

    z0 = np.array([1.0, -1.5, 0.7])
    for newton, chord in [(1, 0), (2, 3), (3, 1)]:
        z, J = z0.copy(), None
        for k in range(newton + chord):
            J = jac(z) if k < newton else J
            z = z - np.linalg.solve(J, fun(z, np))
        got = np.asarray(jax.jit(design.newton_chord, static_argnums=(0, 2, 3))(fun, z0, newton, chord))
        np.testing.assert_allclose(got, z, rtol=1e-12, atol=1e-14)
    root = fsolve(lambda z: fun(z, np), z0, fprime=jac, xtol=1e-14)
    full = np.asarray(design.newton_chord(fun, z0, 8, 0))
    np.testing.assert_allclose(full, root, atol=1e-12)
    err = lambda n, c: np.max(np.abs(np.asarray(design.newton_chord(fun, z0, n, c)) - root))  # noqa: E731
    assert err(4, 2) < 1e-10 and err(3, 0) > err(3, 1) > err(4, 0) > 0  # a chord step helps, a Newton step more


def test_fourbar_design_vehicle_has_the_link_ratios():
    """The four-bar co-design's vehicle at a design: L2, L3, L4 = ratio x L1 on both wings (L1 held), the rest
    untouched; the closed-form transmission-angle range it is constrained by bounds a dense crank sweep."""
    import jax.numpy as jnp

    from flapjax import linkage, vehicle
    from flapjax.design.vehicle._problem import _Frozen, _Setup

    p = vehicle.vehicle_params_from_config(vehicle.load_config("configs/vehicle_fourbar.toml"))
    names = ("gear.ratio", "fourbar.L2_L1", "fourbar.L3_L1", "fourbar.L4_L1")
    setup = _Setup(base=_Frozen(p), cycle=_Frozen((np.zeros(16), np.zeros(6), 0.05)), physical=names, steps=10,
                   samples=4, free=(0, 1, 4, 6), newton_steps=1, tol=1e-9)
    fixed = jnp.asarray([p.body.body_mass, p.body.air_density, p.drive.motor.resistance_ohm[0],
                         p.drive.motor.torque_constant_N_m_A[0]])
    q, T = setup.vehicle(jnp.asarray([12.0, 5.5, 1.5, 6.5]), fixed)
    lk0, lk = p.drive.transmission.linkage, q.drive.transmission.linkage
    np.testing.assert_allclose(lk.L1, lk0.L1, rtol=0)
    np.testing.assert_allclose([lk.L2, lk.L3, lk.L4], [5.5 * lk0.L1, 1.5 * lk0.L1, 6.5 * lk0.L1], rtol=1e-15)
    np.testing.assert_allclose(q.drive.gear.ratio, [12.0, 12.0], rtol=0)
    assert T == pytest.approx(0.05) and float(q.body.wing_length) == float(p.body.wing_length)
    lo, hi = linkage.transmission_angle_range(lk)
    mu = np.asarray(jax.vmap(lambda b: linkage.transmission_angle(lk, b))(jnp.linspace(0, 2 * np.pi, 721)))
    np.testing.assert_allclose([mu.min(axis=0), mu.max(axis=0)], [lo, hi], atol=1e-4)


def test_sweep_chunk_key_ignores_only_the_solver_keys():
    from flapjax.design.vehicle._study import sweep_key

    base = design.load_vehicle_design_config("configs/vehicle_sweep.toml").values
    k0 = sweep_key(base)

    def changed(table, key, value):
        v = {t: (dict(x) if isinstance(x, dict) else x) for t, x in base.items()}
        v[table][key] = value
        return sweep_key(v)

    for key, value in [("check_parameters", "all"), ("polish", True), ("starts", 4), ("random_starts", 8),
                       ("derivative_free_evaluations", 0), ("kkt_tol", 1e-6), ("polish_hessian", "central_damped"),
                       ("weight_redesigns", 1), ("polish_active", 2e-2), ("polish_bound_active", 5e-2),
                       ("polish_multipliers", "least_squares")]:
        assert changed("design", key, value) == k0, key
    assert changed("sweep", "co_design", True) == k0
    assert changed("output", "samples", 50) == k0
    for table, key, value in [("design", "quick", True), ("design", "blade_elements", 5), ("design", "steps", 80),
                              ("design", "log_weight_bound", 2.0), ("sweep", "newton_steps", 6),
                              ("sweep", "lqr_candidates", 8)]:
        assert changed(table, key, value) != k0, key
