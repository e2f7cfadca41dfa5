"""The test's own map between flapjax's vehicle state and MuJoCo's qpos/qvel (scipy rotations and the
closed-form ZYX angular velocity): independent of flapjax.mujoco's conversions, which are checked against it."""

import numpy as np
from scipy.spatial.transform import Rotation


def euler_rate_matrix(roll, pitch):
    """E with omega_body = E [roll_dot, pitch_dot, yaw_dot] for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def to_mujoco(y, joint_qpos, joint_dof):
    """flapjax y [16] (direct drive: s = phi) -> (qpos [9], qvel [8]) with the stroke joints at these addresses."""
    y = np.asarray(y, float)
    roll, pitch, yaw = y[3:6]
    x, y_, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()  # scalar last
    qpos = np.zeros(9)
    qpos[:3], qpos[3:7] = y[:3], [w, x, y_, z]
    qvel = np.zeros(8)
    qvel[:3], qvel[3:6] = y[8:11], euler_rate_matrix(roll, pitch) @ y[11:14]
    qpos[joint_qpos], qvel[joint_dof] = y[6:8], y[14:16]
    return qpos, qvel


def from_mujoco(qpos, qvel, joint_qpos, joint_dof):
    """Inverse of :func:`to_mujoco` (pitch within +-90 deg)."""
    w, x, y_, z = qpos[3:7]
    yaw, pitch, roll = Rotation.from_quat([x, y_, z, w]).as_euler("ZYX")
    rates = np.linalg.solve(euler_rate_matrix(roll, pitch), qvel[3:6])
    return np.concatenate([qpos[:3], [roll, pitch, yaw], qpos[joint_qpos], qvel[:3], rates, qvel[joint_dof]])
