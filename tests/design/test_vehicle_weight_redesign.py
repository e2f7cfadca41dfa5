"""The vehicle co-design's LQR weight re-design (``[design] weight_redesigns``, issue 36): at a held physical
design it minimises the constraint's own smooth spectral radius over the weight box (the LQR alone), leaves the
physical variables alone, and reports the exact radius of the closed loop it designs. On a random 16-state,
6-input map (no hover solve), against SciPy's DARE and NumPy's eigenvalues of A - B K."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from flapjax.design.vehicle._problem import expand_weights, vehicle_design_problem
from flapjax.design.vehicle._redesign import _radius_and_gradient, redesign_weights


@pytest.fixture(scope="module")
def problem():
    from flapjax import vehicle

    p = vehicle.vehicle_params_from_config(vehicle.load_config("configs/vehicle_direct.toml"))
    limits = {"spectral_radius": 0.9, "stroke": 1.4, "voltage": 8.0, "current": 1.0}
    # a guess of the cycle: building the problem solves nothing (the map is given to the re-design below)
    return vehicle_design_problem(p, (np.zeros(16), np.asarray([3.0, 0.5, 0.0, 3.0, 0.5, 0.0]), 0.05), steps=10,
                                  samples=4, limits=limits, variables={"gear.ratio": (8.0, 13.0)})


def _map(seed=3):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(16, 16)) / np.sqrt(16)
    A *= 1.1 / np.max(np.abs(np.linalg.eigvals(A)))  # open loop unstable
    return A, rng.normal(size=(16, 6))


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
def test_redesign_lowers_the_smooth_radius_at_a_held_physical_design(problem):
    A, B = _map()
    k = len(problem.setup.physical)
    x = np.concatenate([[10.0], np.zeros(len(problem.weight_names))])
    x_new, rep = redesign_weights(problem, x, A=A, B=B, random_starts=1, seed=1, max_iter=2)
    assert x_new[:k] == pytest.approx(x[:k], abs=0)  # the physical design (hence the power) untouched
    lo, hi = np.asarray(problem.lower)[k:], np.asarray(problem.upper)[k:]
    assert np.all((x_new[k:] >= lo) & (x_new[k:] <= hi))
    assert rep["spectral_radius_smooth_after"] < rep["spectral_radius_smooth_before"]
    assert rep["starts"] == 3 and rep["lqr_evaluations"] > 3
    assert rep["model_evaluations"] == 0  # A and B given: no hover solve (one where it solves for them)
    # the value is the constraint's own: the smooth radius the problem's outputs use, at the new weights
    val, _, exact = _radius_and_gradient(problem, jnp.asarray(x_new), jnp.asarray(A), jnp.asarray(B))
    assert float(val) == pytest.approx(rep["spectral_radius_smooth_after"], rel=1e-12)
    # the exact radius reported is that of A - B K at the new weights (SciPy's DARE, NumPy's eigenvalues)
    w = np.exp(np.asarray(expand_weights(problem._weights(jnp.asarray(x_new)), 6)))
    Q, R = np.diag(w[:16]), np.diag(w[16:])
    S = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    rho = float(np.max(np.abs(np.linalg.eigvals(A - B @ K))))
    assert rep["spectral_radius_after"] == pytest.approx(rho, rel=1e-10) == pytest.approx(float(exact), rel=1e-12)
    assert rho <= rep["spectral_radius_smooth_after"] <= rho + np.log(16) / problem.rho_sharpness
    # a second re-design from there is the study's last (it lowers the radius by less than 1e-6 or not at all)
    # only where its starts find nothing better: from the end alone, it keeps the weights
    x2, rep2 = redesign_weights(problem, x_new, A=A, B=B, random_starts=0, max_iter=1)
    assert rep2["spectral_radius_smooth_after"] <= rep2["spectral_radius_smooth_before"] == pytest.approx(
        rep["spectral_radius_smooth_after"], rel=1e-12)


def test_config_keys(tmp_path, capsys):
    from flapjax import design
    from flapjax.cli import main

    d = design.load_vehicle_design_config().values["design"]  # the direct drive: the core's defaults, no re-design
    assert (d["weight_redesigns"], d["polish_active"], d["polish_bound_active"]) == (0, 5e-2, 1e-2)
    fb = design.load_vehicle_design_config("configs/vehicle_design_fourbar.toml").values["design"]
    assert (fb["weight_redesigns"], fb["polish_active"], fb["polish_bound_active"]) == (1, 2e-2, 5e-2)
    assert (d["polish_multipliers"], fb["polish_multipliers"]) == ("given", "least_squares")
    f = tmp_path / "bad.toml"
    f.write_text("[gear]\nratio = 10.0\n[design]\nweights = false\nweight_redesigns = 1\n")
    assert main(["design", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.weight_redesigns" in err[0] and "bad.toml" in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.study
def test_fourbar_codesign_ends_at_a_verified_kkt_point(tmp_path):
    """``flapjax design configs/vehicle_design_fourbar.toml`` end to end (8 min on 2 cores): the AL, the weights
    re-designed, the AL again, the weights re-designed for the polish's start, and the damped polish verifies the
    vertex that SLSQP finds with the weights re-optimised at every design (1.36255790 W: N_g, span, chord, L3/L1 and
    L4/L1 at their bounds, the transmission angle at its 30 deg limit, the spectral radius inside its limit)."""
    from flapjax.design.vehicle import run_vehicle_design

    study = run_vehicle_design("configs/vehicle_design_fourbar.toml", out=tmp_path)
    s = study.summary
    assert s["status"] == "ok" and s["verified"], s["cause"]
    assert s["optimum"]["polish"]["kkt_residual"] <= 1e-9
    assert s["objective"]["optimum"] == pytest.approx(1.36255790, rel=1e-6)
    assert s["objective"]["optimum"] <= 1.695
    assert s["optimum"]["spectral_radius"] < 0.95 and not s["constraints"]["spectral_radius"]["active"]
    assert s["constraints"]["transmission"]["active"]
    for name, side in (("gear.ratio", "upper"), ("wing.span", "lower"), ("wing.chord", "upper"),
                       ("fourbar.L3_L1", "upper"), ("fourbar.L4_L1", "upper")):
        assert s["constraints"][f"bound:{name}"]["active"] == side, name
    assert len(s["optimum"]["weight_redesigns"]) == 2
