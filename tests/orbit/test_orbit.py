"""The periodic-orbit core (flapjax.orbit) on maps whose answers are known independently.

- the closed loop on a linear map against the linear recursion it must reproduce;
- the recovery statuses (saturated / not recovered / a failed wingbeat) that must never read ``ok``;
- the symmetry generators against a finite difference of the yaw symmetry itself, for both state layouts;
- the hover body's segment clip keeps all eight segments within their limits.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import flapjax  # noqa: F401
from flapjax import orbit
from flapjax.control import dlqr
from flapjax.hover import clip_controls
from flapjax.status import Status
from orbit_helpers import LinearMap, _system


def test_closed_loop_on_a_linear_map_is_the_linear_recursion():
    A, B = _system()
    K = np.asarray(dlqr(A, B, np.eye(4), np.eye(3)).K)
    Acl = A - B @ K
    y0 = np.array([[1e-3, 0.0, -2e-3, 5e-4], [0.0, 1e-3, 0.0, 0.0]])
    runs = orbit.closed_loop(LinearMap(jnp.asarray(A), jnp.asarray(B)), np.zeros(4), np.ones(3), K, y0, 30)
    for r, y in zip(runs, y0):
        expect = [y]
        for _ in range(30):
            expect.append(Acl @ expect[-1])
        np.testing.assert_allclose(r["y"], np.asarray(expect), rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(r["u"], 1.0 - np.asarray(expect[:-1]) @ K.T, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(r["period_change"], (r["u"].sum(axis=1) - 3.0) / 3.0, rtol=1e-10, atol=1e-14)
        met = orbit.recovery_metrics(r, np.zeros(4), np.ones(4))
        # the first wingbeat from which |A_cl^k y0| stays below 1 % of |y0|, by the recursion itself
        e = np.linalg.norm(np.asarray(expect), axis=1) / np.linalg.norm(y)
        k = int(np.flatnonzero(e >= 0.01)[-1] + 1)
        assert met["status"] == "ok" and met["wingbeats_to_1pct"] == k and not met["saturated"]
        lin = orbit.linear_prediction_error(Acl, r, np.zeros(4), np.ones(4), beats=5)
        assert lin["max_error_rel"] < 1e-12


def test_recoveries_that_saturate_or_never_recover_or_fail_are_not_ok():
    A, B = _system()
    K = np.asarray(dlqr(A, B, np.eye(4), np.eye(3)).K)
    tight = LinearMap(jnp.asarray(A), jnp.asarray(B), 0.99999, 1.00001)
    r = orbit.closed_loop(tight, np.zeros(4), np.ones(3), K, np.array([[1e-1, 0, 0, 0]]), 20)[0]
    assert np.all(r["saturated"]) and np.all(np.abs(r["u"] - 1.0) <= 1e-5 + 1e-12)
    met = orbit.recovery_metrics(r, np.zeros(4), np.ones(4))
    assert met["status"] == "saturated" and met["wingbeats_to_1pct"] is None
    # too few wingbeats to get to 1 %: not recovered, not ok
    short = orbit.closed_loop(LinearMap(jnp.asarray(A), jnp.asarray(B)), np.zeros(4), np.ones(3), K,
                              np.array([[1e-3, 0, 0, 0]]), 2)[0]
    met = orbit.recovery_metrics(short, np.zeros(4), np.ones(4))
    assert met["status"] == "not_recovered" and met["wingbeats_to_1pct"] is None
    failed = dict(short, status=int(Status.MAX_STEPS))
    assert orbit.recovery_metrics(failed, np.zeros(4), np.ones(4))["status"] == "max_steps"


def _yaw(y, psi):
    """The yaw symmetry itself: turn positions and velocities about the vertical by psi, add psi to yaw."""
    n = y.shape[0] // 2
    c, s = np.cos(psi), np.sin(psi)
    out = y.copy()
    out[0], out[1] = c * y[0] - s * y[1], s * y[0] + c * y[1]
    out[n], out[n + 1] = c * y[n] - s * y[n + 1], s * y[n] + c * y[n + 1]
    out[5] += psi
    return out


@pytest.mark.parametrize("n", [12, 16])
def test_neutral_directions_are_the_symmetry_generators(n):
    y = np.random.default_rng(n).normal(size=n)
    V = orbit.neutral_directions(y)
    h = 1e-6
    np.testing.assert_allclose(V[3], (_yaw(y, h) - _yaw(y, -h)) / (2 * h), atol=1e-9)
    np.testing.assert_array_equal(V[:3], np.eye(n)[:3])


def test_floquet_multipliers_sorted_with_the_neutral_four_nearest_one():
    rng = np.random.default_rng(0)
    lam = np.array([1.8, -1.2, 1.0 + 1e-12, 1.0, 1.0 - 1e-12, 1.0, 0.5, 0.1, -0.3, 0.05, 0.7, 0.2])
    Q = np.linalg.qr(rng.normal(size=(12, 12)))[0]
    fl = orbit.floquet_multipliers(Q @ np.diag(lam) @ Q.T, np.zeros(12))
    np.testing.assert_allclose(np.abs(fl["multipliers"]), np.sort(np.abs(lam))[::-1], rtol=1e-9)
    np.testing.assert_allclose(np.sort(fl["multipliers"][fl["neutral"]].real), [1 - 1e-12, 1, 1, 1 + 1e-12], atol=1e-9)


def test_clip_controls_limits_and_saturation():
    us = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    u, sat = clip_controls(us * 1.01, us, 0.5, 1.5)
    assert not bool(sat) and np.allclose(u, us * 1.01)
    u, sat = clip_controls(np.array([2.0, 0.1, 1.0, 1.0, 1.9, 1.0]), us, 0.5, 1.5)
    u = np.asarray(u)
    assert bool(sat)
    assert np.all(u >= 0.5 - 1e-12) and np.all(u <= 1.5 + 1e-12)
    tL2, tL4 = u[0] + u[1] - u[4], u[2] + u[3] - u[5]
    assert 0.5 - 1e-12 <= tL2 <= 1.5 + 1e-12 and 0.5 - 1e-12 <= tL4 <= 1.5 + 1e-12


def test_shooting_needs_four_free_coordinates():
    A, B = _system(n=6, m=6)
    with pytest.raises(ValueError, match="4 free control coordinates"):
        orbit.Shooting(LinearMap(jnp.asarray(A), jnp.asarray(B)), (0, 1, 2))


def test_shooting_solves_a_linear_map_to_its_fixed_point():
    """Single shooting on y+ = A y + B (c - 1): the root is the fixed point with the gauge (y0, y1, y2, y5) = 0,
    found by one linear solve independently here; Newton on a linear system takes one step."""
    A, B = _system(n=6, m=6, seed=7)
    prob = orbit.Shooting(LinearMap(jnp.asarray(A), jnp.asarray(B)), (0, 1, 3, 4))
    c_fixed = jnp.asarray([1.0, 1.0, 1.2, 1.0, 1.0, 0.9])
    z, ok, nit, r, st = orbit.newton(prob, jnp.zeros(6), c_fixed, 1e-12, 1e-12, 10)
    y, c = prob.start(z, c_fixed)
    # independent: unknowns (y3, y4, c0, c1, c3, c4); (A - I) y + B (c - 1) = 0 with y0 = y1 = y2 = y5 = 0
    M = np.hstack([(A - np.eye(6))[:, [3, 4]], B[:, [0, 1, 3, 4]]])
    rhs = -B[:, [2, 5]] @ (np.asarray(c_fixed)[[2, 5]] - 1.0)
    x = np.linalg.solve(M, rhs + B[:, [0, 1, 3, 4]] @ np.ones(4))
    assert bool(ok) and float(r) < 1e-13
    np.testing.assert_allclose(np.asarray(y)[[3, 4]], x[:2], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(np.asarray(c)[[0, 1, 3, 4]], x[2:], rtol=1e-10)
    np.testing.assert_array_equal(np.asarray(y)[[0, 1, 2, 5]], 0.0)


def test_one_four_bar_predicate_for_the_crank_shift_and_the_co_design():
    """"Is it a four-bar?" is the transmission's answer everywhere, whatever the voltage waveform: the crank's 2 pi
    shift of the shooting and the co-design's link-ratio variables both follow VehicleParams.fourbar."""
    from flapjax import linkage
    from flapjax import vehicle as vh
    from flapjax.design.vehicle._chain import _base_values

    LINKAGE = linkage.make_linkage(5e-3, 20e-3, 6.91e-3, 21e-3, 1.5)  # configs/linkage.toml's initial design
    for waveform in ("cosine", "levels"):
        p = vh.VehicleParams(drive=vh.Drive(transmission=vh.FourBar(LINKAGE)), waveform=waveform)
        assert p.fourbar
        assert float(vh.VehicleMap(p).shift()[6]) == pytest.approx(2 * np.pi)
        assert {"fourbar.L2_L1", "fourbar.L3_L1", "fourbar.L4_L1"} <= set(_base_values(p, 0.05))
    q = vh.VehicleParams(waveform="levels")
    assert not q.fourbar and float(vh.VehicleMap(q).shift()[6]) == 0.0
    assert not any(k.startswith("fourbar.") for k in _base_values(q, 0.05))
