"""flapjax.mujoco (issue 35): the exported vehicle stepped by MuJoCo with flapjax's aerodynamics and motor
voltage applied at every RK4 stage, against flapjax's own equations (:func:`flapjax.vehicle.evaluate`,
scipy DOP853 at rtol 1e-12) from the same state; the state maps against the test's scipy ones."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo checks need the `mujoco` extra (pip install flapjax[mujoco])")

import flapjax  # noqa: E402,F401  (float64)
import flapjax.mujoco as fm  # noqa: E402
from flapjax import hover  # noqa: E402
from flapjax import vehicle as vh  # noqa: E402

from _mapping import from_mujoco, to_mujoco  # noqa: E402

T = 1 / 18.0
U = np.array([6.0, 0.3, 0.5, 5.5, -0.2, 0.45])  # cosine waveform (A, bias, sigma) left, right: not symmetric
Y0 = np.array([0.0, 0.0, 0.0, 0.05, -0.1, 0.02, -1.0, -0.9,
               0.05, -0.02, 0.1, 0.5, -0.3, 0.2, 5.0, 8.0])  # near the waveform's start: wings aft


def _params(friction=0.0):
    body = hover.HoverParams(n_segments=4)
    drive = vh.Drive(spring_N_m_rad=5.83e-3, stop_angle_rad=np.deg2rad(85.0), stop_stiffness_N_m_rad=0.05,
                     stop_width_rad=np.deg2rad(1.0), friction_N_m=friction, friction_speed_rad_s=10.0)
    return vh.VehicleParams(body=body, drive=drive)


def _flapjax(p, t_end, ts):
    """flapjax's state at ts and the aerodynamic impulse (global) over [0, t_end]."""
    u = jnp.asarray(U)

    @jax.jit
    def rhs(t, z):
        e = vh.evaluate(p, z[:16], vh.voltage(p, t, u, jnp.asarray(T)))
        return jnp.concatenate([e["dy"], e["force"]])

    sol = solve_ivp(lambda t, z: np.asarray(rhs(jnp.asarray(t), jnp.asarray(z))), (0.0, t_end),
                    np.concatenate([Y0, np.zeros(3)]), method="DOP853", t_eval=ts, rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y.T[:, :16], sol.y[16:, -1]


def test_state_maps_match_scipy():
    """to_mujoco_state / from_mujoco_state equal the test's scipy maps, and round-trip to 1e-14."""
    p = _params()
    qpos, qvel = fm.to_mujoco_state(p, Y0)
    ref = to_mujoco(Y0, [7, 8], [6, 7])
    np.testing.assert_allclose(np.asarray(qpos), ref[0], atol=1e-15)
    np.testing.assert_allclose(np.asarray(qvel), ref[1], rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(np.asarray(fm.from_mujoco_state(p, *ref)), from_mujoco(*ref, [7, 8], [6, 7]),
                               rtol=1e-13, atol=1e-15)


@pytest.mark.slow  # (the fast lane's 3-minute budget; tests/mujoco/test_free_dynamics.py holds MuJoCo there)
@pytest.mark.parametrize("friction", [0.0, 2e-5])
def test_driven_and_loaded_matches_flapjax(friction):
    """Motors on (an asymmetric cosine waveform), blade-element aerodynamics with passive pitch, stops,
    (and Coulomb friction): one wingbeat in MuJoCo (RK4, T / 2000) equals flapjax's integration of its
    equations to 1e-6 scaled (state per block), and the mean aerodynamic force to 1e-6 of the weight."""
    p = _params(friction)
    ts = np.array([0.25, 0.5, 0.75, 1.0]) * T
    y_fj, impulse = _flapjax(p, T, ts)
    sim = fm.simulate(p, Y0, U, T, wingbeats=1, steps=2000, save_every=500)
    assert sim["status"] == 0
    y_mj = sim["y_saved"][1:]
    np.testing.assert_allclose(sim["t"][1:], ts, rtol=1e-12)
    blocks = [slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 11), slice(11, 14), slice(14, 16)]
    err = max(np.max(np.abs(y_mj[:, s] - y_fj[:, s])) / np.max(np.abs(y_fj[:, s])) for s in blocks)
    W = float(p.body.weight)
    ferr = np.max(np.abs(sim["mean_force_N"][0] - impulse / T)) / W
    print(f"driven and loaded (friction {friction}): max scaled state error {err:.2e}, mean force error {ferr:.2e} W")
    assert err < 1e-6
    assert ferr < 1e-6
    # the run is not trivial: the wings sweep a full stroke and the lift is of the order of the weight
    assert np.ptp(y_fj[:, 6]) > 1.0 and sim["mean_force_N"][0, 2] > 0.3 * W
