"""LQR weights tuned on the nonlinear recoveries (:mod:`flapjax.control._recovery`), on a linear wingbeat map
whose closed loop is the recursion y_{k+1} = (A - B K) y_k: the objective against that recursion with SciPy's
DARE gain, the exact counts against the periodic-orbit core's own closed loop and recovery metrics, the tuning
against its start; the vehicle's offset groups partition its weights; the core's Nelder-Mead first simplex."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from scipy.special import expit

from flapjax import orbit
from flapjax.control._recovery import RecoveryWeights, tune_recovery_weights
from orbit_helpers import LinearMap, _system

GROUPS = {"q_a": (0, 1), "q_b": (2, 3), "r": (4, 5, 6)}


def _problem(A, B, Y0, theta0, n_beats=25):
    f = lambda a: jnp.asarray(a, jnp.float64)  # noqa: E731
    return RecoveryWeights(lower=f([-2.0] * 3), upper=f([2.0] * 3), A=f(A), B=f(B), sx=f(np.ones(4)), su=f(np.ones(3)),
                           theta0=f(theta0), y_star=f(np.zeros(4)), v_star=f(np.ones(3)), Y0=f(Y0),
                           wing_map=LinearMap(f(A), f(B)), groups=tuple(GROUPS.values()), names=tuple(GROUPS),
                           n_beats=n_beats)


def test_objective_is_the_linear_recursions_soft_settle_count():
    A, B = _system()
    Y0 = np.array([[1e-3, 0.0, -2e-3, 5e-4], [0.0, 1e-3, 0.0, 0.0]])
    theta0 = np.zeros(7)
    prob = _problem(A, B, Y0, theta0)
    x = np.array([0.3, -0.5, 0.8])
    th = theta0.copy()
    for j, idx in enumerate(GROUPS.values()):
        th[list(idx)] += x[j]
    Q, R = np.diag(np.exp(th[:4])), np.diag(np.exp(th[4:]))
    S = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    soft, beats = [], []
    for y in Y0:
        Z = [y]
        for _ in range(25):
            Z.append((A - B @ K) @ Z[-1])
        e = np.linalg.norm(np.asarray(Z), axis=1) / np.linalg.norm(y)
        soft.append(np.sum(expit((np.log(e) - np.log(0.01)) / 0.15)))
        beats.append(int(np.flatnonzero(e >= 0.01)[-1] + 1))
    ev = prob.evaluate(jnp.asarray(x))
    assert int(ev.status) == 0
    assert float(ev.objective) == pytest.approx(max(soft) + 0.1 * sum(soft), rel=1e-9)
    assert float(ev.report) == max(beats)
    # the counts are the core's own recovery metric on its closed loop at the same gain
    runs = orbit.closed_loop(LinearMap(jnp.asarray(A), jnp.asarray(B)), np.zeros(4), np.ones(3), K, Y0, 25)
    got = [orbit.recovery_metrics(r, np.zeros(4), np.ones(4))["wingbeats_to_1pct"] for r in runs]
    assert got == beats == np.asarray(prob.counts(jnp.asarray(x))[1]).tolist()


def test_tuning_lowers_the_settle_objective_and_reports_its_gain():
    A, B = _system()
    Y0 = np.array([[1e-3, 0.0, -2e-3, 5e-4], [0.0, 1e-3, 0.0, 0.0], [0.0, 0.0, 0.0, 1e-3]])
    theta0 = np.concatenate([np.zeros(4), np.full(3, 2.0)])  # heavy inputs: a slow start
    t = tune_recovery_weights(LinearMap(jnp.asarray(A), jnp.asarray(B)), A, B, np.ones(4), np.ones(3), theta0,
                              np.zeros(4), np.ones(3), Y0, GROUPS, evaluations=40, n_beats=25)
    assert t["status"] == "ok" and t["objective_after"] < t["objective_before"]
    assert max(t["beats_after"]) <= max(t["beats_before"])
    # the gain returned is the DARE gain of the tuned weights (SciPy), the weights theta0 moved by the offsets
    th = theta0.copy()
    for name, idx in GROUPS.items():
        th[list(idx)] += t["offsets"][name]
    np.testing.assert_allclose(t["theta"], th, rtol=1e-12, atol=1e-12)
    Q, R = np.diag(np.exp(th[:4])), np.diag(np.exp(th[4:]))
    S = solve_discrete_are(A, B, Q, R)
    np.testing.assert_allclose(t["K"], np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A), rtol=1e-8, atol=1e-10)
    assert all(abs(v) <= 2.0 for v in t["offsets"].values())


@pytest.mark.parametrize("n_states, period", [(16, False), (20, True)])
def test_recovery_groups_partition_the_weights(n_states, period):
    from flapjax.vehicle import recovery_groups, weight_groups

    g = recovery_groups(6, n_states, period)
    idx = sorted(i for v in g.values() for i in v)
    assert idx == list(range(n_states + 6 + period))
    assert set(weight_groups(6, n_states)) - {"lqr.q_rates"} <= set(g)


def test_nelder_mead_first_simplex_steps_in_box_coordinates():
    from flapjax.optimize._checks import _simplex

    u0 = np.array([0.5, 0.9, 0.1])
    z = _simplex(np.arcsin(2 * u0 - 1), 0.25)
    u = 0.5 * (1 + np.sin(z))
    np.testing.assert_allclose(u[0], u0, atol=1e-15)
    np.testing.assert_allclose(u[1:] - u0, np.diag([0.25, -0.25, 0.25]), atol=1e-12)
