"""Free dynamics against MuJoCo (issue 35): no aerodynamics, no motor torque, body and wings moving.

MuJoCo integrates its own multibody equations (recursive Newton-Euler on the exported bodies, joints,
springs and armature, RK4 at a small step); flapjax integrates the Lagrangian ones
(:func:`flapjax.vehicle.evaluate`, scipy DOP853 at rtol 1e-12). The states are mapped by the test's own
scipy rotations (``_mapping``). One wingbeat (1/18 s)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo checks need the `mujoco` extra (pip install flapjax[mujoco])")

import flapjax  # noqa: E402,F401  (float64)
from flapjax import hover  # noqa: E402
from flapjax import vehicle as vh  # noqa: E402

from _mapping import euler_rate_matrix, from_mujoco, to_mujoco  # noqa: E402

T = 1 / 18.0
STEPS = 2000  # MuJoCo RK4 steps over the wingbeat
SAMPLES = 20
Y0 = np.array([0.01, -0.02, 0.03, 0.1, -0.2, 0.3, 0.6, -0.4,  # pose, wing angles
               0.3, -0.2, 0.5, 2.0, -3.0, 1.5, 60.0, -80.0])  # CoM velocity, Euler rates, wing rates


def _params(torque_constant=0.0, damping=0.0):
    """The shipped direct-drive vehicle's numbers with no air, a spring rest angle of 0.1 rad (its sign is
    checked) and, by default, a motor without back-EMF and damping (conservative)."""
    motor = flapjax.actuator.Motor(8.8, torque_constant, 9.5e-10, damping)
    drive = vh.Drive(motor=motor, spring_N_m_rad=5.83e-3, spring_rest_rad=0.1, stop_angle_rad=np.deg2rad(85.0),
                     stop_stiffness_N_m_rad=0.05, stop_width_rad=np.deg2rad(1.0))
    return vh.VehicleParams(body=hover.HoverParams(air_density=0.0, n_segments=4), drive=drive)


def _flapjax_rollout(p, ts):
    f = jax.jit(lambda y: vh.evaluate(p, y, jnp.zeros(2))["dy"])
    sol = solve_ivp(lambda t, y: np.asarray(f(jnp.asarray(y))), (0.0, ts[-1]), Y0, method="DOP853", t_eval=ts,
                    rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y.T


def _mujoco_rollout(model, ts):
    d = mujoco.MjData(model)
    jq = [model.jnt_qposadr[model.joint(f"stroke_{s}").id] for s in ("left", "right")]
    jv = [model.jnt_dofadr[model.joint(f"stroke_{s}").id] for s in ("left", "right")]
    d.qpos[:], d.qvel[:] = to_mujoco(Y0, jq, jv)
    mujoco.mj_forward(model, d)
    out, energy, k = [], [], 0
    for i in range(STEPS + 1):
        if k < len(ts) and np.isclose(i * model.opt.timestep, ts[k], rtol=0, atol=1e-12):
            mujoco.mj_forward(model, d)
            out.append(from_mujoco(d.qpos.copy(), d.qvel.copy(), jq, jv))
            energy.append(d.energy.sum())
            k += 1
        if i < STEPS:
            mujoco.mj_step(model, d)
    assert k == len(ts)
    return np.array(out), np.array(energy)


def _scaled_error(a, b):
    """max |a - b| per block (CoM position, attitude, wing angles and their rates), over the block's
    largest magnitude along the trajectory."""
    blocks = [slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 11), slice(11, 14), slice(14, 16)]
    return max(np.max(np.abs(a[:, s] - b[:, s])) / np.max(np.abs(b[:, s])) for s in blocks)


def test_mapping_angular_velocity():
    """The test's ZYX map: omega_body = E(roll, pitch) rates equals R^T dR/dt by central differences of
    scipy's rotation, and the state round trip through MuJoCo's layout is the identity."""
    a, r = np.array([0.3, -0.4, 1.1]), np.array([1.0, -2.0, 0.7])
    R = lambda x: Rotation.from_euler("ZYX", x[::-1]).as_matrix()  # noqa: E731
    h = 1e-6
    dR = (R(a + h * r) - R(a - h * r)) / (2 * h)
    W = R(a).T @ dR
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], euler_rate_matrix(a[0], a[1]) @ r, atol=1e-8)
    # flapjax's rotation is scipy's ZYX
    np.testing.assert_allclose(np.asarray(hover.rotation_zyx(jnp.asarray(a))), R(a), atol=1e-15)
    qpos, qvel = to_mujoco(Y0, [7, 8], [6, 7])
    np.testing.assert_allclose(from_mujoco(qpos, qvel, [7, 8], [6, 7]), Y0, rtol=1e-13, atol=1e-15)


def _check(p):
    model = mujoco.MjModel.from_xml_string(vh.to_mjcf(p, timestep=T / STEPS))
    ts = np.linspace(0.0, T, SAMPLES + 1)
    y_fj = _flapjax_rollout(p, ts)
    y_mj, e_mj = _mujoco_rollout(model, ts)
    e_fj = np.array([float(vh.energy(p, jnp.asarray(y))) for y in y_fj])
    return y_fj, y_mj, e_fj, e_mj


def test_free_dynamics_match_mujoco():
    """One wingbeat with body and wings moving, springs and armature, gravity: every state (CoM,
    attitude, wing angles, their rates) agrees to 1e-6 of its block's scale; both conserve energy
    (1e-9 relative), and MuJoCo's energy of the same state equals flapjax's (the masses, inertias,
    spring and armature), at the start and along the rollout."""
    p = _params()
    y_fj, y_mj, e_fj, e_mj = _check(p)
    err = _scaled_error(y_mj, y_fj)
    print(f"free dynamics: max scaled state error {err:.2e}")
    assert err < 1e-6
    # the motion is not trivial: the body turns and the wings sweep through most of a stroke
    assert np.ptp(y_fj[:, 6]) > 1.0 and np.max(np.abs(y_fj[:, 3:6] - Y0[3:6])) > 0.05
    E0 = e_fj[0]
    assert np.max(np.abs(e_fj - E0)) < 1e-9 * abs(E0)
    assert np.max(np.abs(e_mj - e_mj[0])) < 1e-9 * abs(E0)
    np.testing.assert_allclose(e_mj, e_fj, rtol=1e-9)


def test_shorted_motor_damping_matches_mujoco():
    """The same wingbeat with the motors' back-EMF and damping at zero volts (i = -K_a N_g phi_dot / R_a):
    the exported joint damping eta N^2 (K_a^2 / R_a + B_m) gives the same decaying motion (1e-6 scaled)
    and the energy both lose is the same (1e-6 of the loss)."""
    p = _params(torque_constant=1.09e-3, damping=9.74e-9)
    y_fj, y_mj, e_fj, e_mj = _check(p)
    err = _scaled_error(y_mj, y_fj)
    loss = e_fj[0] - e_fj[-1]
    print(f"shorted motors: max scaled state error {err:.2e}, energy lost {loss:.3e} J")
    assert err < 1e-6
    assert loss > 0.1 * e_fj[0]  # the damping takes a visible share of the energy
    np.testing.assert_allclose(e_mj[0] - e_mj[-1], loss, rtol=1e-6)
