"""Step an exported vehicle in MuJoCo with flapjax's aerodynamics and motor electrics.

Each MuJoCo RK4 stage (the control callback ``mjcb_control`` runs at every stage, at the stage's time and
state) evaluates, from MuJoCo's qpos, qvel and time, with flapjax's functions:

* the motor voltages of the waveform (:func:`flapjax.vehicle.voltage`, the wingbeat's inputs u_k and
  period T_k) -> ``ctrl`` = eta_g K_a V / R_a of the exported ``<motor>`` (gear N_g; the back-EMF
  and motor damping are the joints' ``damping``, the reflected inertia their ``armature``);
* the aerodynamic generalised forces Q_h (:func:`flapjax.vehicle.aero_loads`, passive pitch of
  :func:`flapjax.vehicle.passive_pitch`) on flapjax's coordinates q_h = [x, roll/pitch/yaw, phi], mapped
  to MuJoCo's velocities v = [CoM velocity (G), angular velocity (B), phi_dot] by the power identity
  Q_h . q_h_dot = Q . v, i.e. Q = B^T Q_h with q_h_dot = B v (B = diag(1, E^-1, 1), omega_B = E
  [roll_dot, pitch_dot, yaw_dot]) -> ``qfrc_applied``;
* the stroke stops' smooth contact torque -dV_stop/dphi (:func:`flapjax.vehicle.drive_potential`; the
  model is exported with ``stops="force"``) and the drive's Coulomb friction -eta_g N_g tau_c
  tanh(N_g phi_dot / omega_c) -> ``qfrc_applied``.

Held for the stage, these are the forces of flapjax's :func:`flapjax.vehicle.evaluate` at that state, so
MuJoCo's RK4 integrates the same equations to its own order. The aerodynamic force and moment are
integrated with the RK4 weights (1/6, 1/3, 1/3, 1/6) of the stages: the wingbeat means to the
integration's order.

Direct drive only: the four-bar's phi = G(crank) is not a MuJoCo joint relation (:func:`flapjax.vehicle.to_mjcf`).
The Euler-angle map has the ZYX singularity at pitch = +-90 deg (hover is far from it).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..status import Status
from ..vehicle import (Direct, VehicleParams, aero_loads, clip_inputs, drive_potential, passive_pitch, to_mjcf,
                       voltage)
from ..vehicle._mjcf import DEFAULT_TIMESTEP

__all__ = ["load_model", "to_mujoco_state", "from_mujoco_state", "Forcing", "simulate", "lqr_controller"]


def _require_mujoco():
    try:
        import mujoco
    except ModuleNotFoundError:  # pragma: no cover - exercised where mujoco is absent
        raise ModuleNotFoundError("flapjax.mujoco needs the `mujoco` package: pip install 'flapjax[mujoco]'") from None
    return mujoco


def _check_direct(params: VehicleParams):
    if not isinstance(params.drive.transmission, Direct):
        raise ValueError("flapjax.mujoco runs direct-drive vehicles only: the four-bar's crank-to-stroke map "
                         "is not a MuJoCo joint (see flapjax.vehicle.to_mjcf)")
    if params.clamped:
        raise ValueError("flapjax.mujoco runs free-flying vehicles (clamped=False)")


def load_model(params: VehicleParams, timestep: float = DEFAULT_TIMESTEP):
    """The exported vehicle (``stops="force"``: the runtime applies flapjax's stop contact) as a ``mujoco.MjModel``."""
    _check_direct(params)
    return _require_mujoco().MjModel.from_xml_string(to_mjcf(params, stops="force", timestep=timestep))


def _euler_rate_matrix(a):
    cr, sr, cp, sp = jnp.cos(a[0]), jnp.sin(a[0]), jnp.cos(a[1]), jnp.sin(a[1])
    z, o = jnp.zeros_like(cr), jnp.ones_like(cr)
    return jnp.stack([o, z, -sp, z, cr, sr * cp, z, -sr, cr * cp]).reshape(3, 3)


def to_mujoco_state(params: VehicleParams, y):
    """flapjax state y [16] -> MuJoCo (qpos [9], qvel [8]) of :func:`load_model`'s model.

    qpos = [x, y, z, quaternion (w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll), phi_L, phi_R]; qvel = [CoM
    velocity, body angular velocity omega_B = E(roll, pitch) [roll_dot, pitch_dot, yaw_dot], phi_dot_L,
    phi_dot_R].
    """
    y = jnp.asarray(y, jnp.float64)
    c, s = jnp.cos(y[3:6] / 2), jnp.sin(y[3:6] / 2)
    (cr, cp, cy), (sr, sp, sy) = c, s
    quat = jnp.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                      cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
    qpos = jnp.concatenate([y[0:3], quat, y[6:8]])
    qvel = jnp.concatenate([y[8:11], _euler_rate_matrix(y[3:6]) @ y[11:14], y[14:16]])
    return qpos, qvel


def from_mujoco_state(params: VehicleParams, qpos, qvel):
    """MuJoCo (qpos [9], qvel [8]) -> flapjax state y [16] (inverse of :func:`to_mujoco_state`; pitch in
    (-90, 90) deg)."""
    qpos, qvel = jnp.asarray(qpos, jnp.float64), jnp.asarray(qvel, jnp.float64)
    w, x, y_, z = qpos[3:7] / jnp.linalg.norm(qpos[3:7])
    roll = jnp.arctan2(2 * (w * x + y_ * z), 1 - 2 * (x * x + y_ * y_))
    pitch = jnp.arcsin(jnp.clip(2 * (w * y_ - z * x), -1.0, 1.0))
    yaw = jnp.arctan2(2 * (w * z + x * y_), 1 - 2 * (y_ * y_ + z * z))
    a = jnp.stack([roll, pitch, yaw])
    rates = jnp.linalg.solve(_euler_rate_matrix(a), qvel[3:6])
    return jnp.concatenate([qpos[0:3], a, qpos[7:9], qvel[0:3], rates, qvel[6:8]])


_from_mujoco_jit = jax.jit(from_mujoco_state)


def _stop_potential(d, phi):
    """The stroke stops' share of :func:`flapjax.vehicle.drive_potential` (the spring is the joint's)."""
    return drive_potential(eqx.tree_at(lambda d_: d_.spring_N_m_rad, d, jnp.zeros_like(d.spring_N_m_rad)), phi)


@functools.partial(jax.jit, static_argnames=("aero", "motors"))
def _forcing(params, t, qpos, qvel, u, T, aero, motors):
    """The stage's ctrl [2], qfrc_applied [8], the state y [16] and the aerodynamic force and moment (global,
    about the body CoM) [3] each."""
    y = from_mujoco_state(params, qpos, qvel)
    q, qd = y[:8], y[8:]
    d = params.drive
    m, g = d.motor, d.gear
    V = voltage(params, t, u, T) if motors else jnp.zeros(2)
    ctrl = g.efficiency * m.torque_constant_N_m_A * V / m.resistance_ohm
    stops = -jax.vmap(jax.grad(_stop_potential, argnums=1))(d, q[6:8])
    friction = -g.efficiency * g.ratio * d.friction_N_m * jnp.tanh(g.ratio * qd[6:8] / d.friction_speed_rad_s)
    if aero:
        ad = aero_loads(params, q, qd, passive_pitch(params, qd[6:8]), jnp.zeros(2))
        Qh, force, moment = ad["Q"], ad["force"], ad["moment"]
    else:
        Qh, force, moment = jnp.zeros(8), jnp.zeros(3), jnp.zeros(3)
    # Q . v = Q_h . q_h_dot with q_h_dot[3:6] = E^-1 omega_B: Q[3:6] = E^-T Q_h[3:6]
    rot = jnp.linalg.solve(_euler_rate_matrix(q[3:6]).T, Qh[3:6])
    qfrc = jnp.concatenate([Qh[0:3], rot, Qh[6:8] + stops + friction])
    return ctrl, qfrc, y, force, moment


class Forcing:
    """The control callback: plays the wingbeat's inputs, applies the stage's forces and integrates the
    aerodynamic loads with the RK4 stage weights while ``recording``."""

    _WEIGHTS = (1 / 6, 1 / 3, 1 / 3, 1 / 6)

    def __init__(self, params, u, T, aero=True, motors=True):
        self.params, self.aero, self.motors = params, bool(aero), bool(motors)

        # one jitted call per stage on one flat array (the parameters are the program's constants: no pytree
        # flattening per call): [t, qpos (9), qvel (8), u, T] -> [ctrl (2), qfrc (8), force (3), moment (3)]
        def flat(z):
            ctrl, qfrc, _, f, m = _forcing(params, z[0], z[1:10], z[10:18], z[18:-1], z[-1], aero=self.aero,
                                           motors=self.motors)
            return jnp.concatenate([ctrl, qfrc, f, m])

        self._flat = jax.jit(flat)
        self.set_inputs(u, T, 0.0)
        self.recording, self.stage = False, 0
        self.impulse, self.angular_impulse = np.zeros(3), np.zeros(3)

    def set_inputs(self, u, T, t_start):
        """Play the waveform u with period T from time t_start [s]."""
        self.u, self.T, self.t0 = np.asarray(u, float).ravel(), float(T), float(t_start)

    def __call__(self, model, data):
        z = np.concatenate([[data.time - self.t0], data.qpos, data.qvel, self.u, [self.T]])
        r = np.asarray(self._flat(z))
        data.ctrl[:] = r[0:2]
        data.qfrc_applied[:] = r[2:10]
        if self.recording:
            w = self._WEIGHTS[self.stage % 4] * model.opt.timestep
            self.impulse += w * r[10:13]
            self.angular_impulse += w * r[13:16]
            self.stage += 1


def simulate(params: VehicleParams, y0, u, T, *, wingbeats: int = 1, steps: int = 2000, aero: bool = True,
             motors: bool = True, controller=None, save_every: int = 0) -> dict:
    """Fly the vehicle in MuJoCo from flapjax's state y0 for whole wingbeats of the waveform (u, T).

    Arguments:
        params: a direct-drive, free-flying vehicle; y0: its state [16] at a waveform start;
            u: waveform inputs [6]; T: period [s]. wingbeats: how many; steps: RK4 steps per
            wingbeat (the time step is T / steps). aero, motors: switch the blade-element loads and
            the voltage off. controller: optional ``(k, y_k) -> u_k`` or ``-> (u_k, T_k)`` at each
            wingbeat's start (e.g. the per-wingbeat LQR); None plays (u, T) throughout.
            save_every: also keep every n-th step's state (0: the wingbeat starts only).

    Returns:
        dict ``y`` [wingbeats + 1, 16] (flapjax states at the wingbeat starts), ``u`` [wingbeats, 6],
        ``T`` [wingbeats], ``mean_force_N`` and ``mean_moment_Nm`` [wingbeats, 3] (aerodynamic, global,
        about the body CoM; RK4-stage quadrature), ``t``/``y_saved`` (with ``save_every``), ``model``
        (the MjModel) and ``status`` (``Status.UNSTABLE`` if the state left the finite numbers).

    MuJoCo's control callback is process-global: it is set for the run and restored after it (one
    simulation at a time per process).
    """
    mujoco = _require_mujoco()
    _check_direct(params)
    T = float(T)
    model = load_model(params, timestep=T / steps)
    data = mujoco.MjData(model)
    qpos, qvel = to_mujoco_state(params, y0)
    data.qpos[:], data.qvel[:] = np.asarray(qpos), np.asarray(qvel)
    forcing = Forcing(params, u, T, aero=aero, motors=motors)
    ys, us, Ts, F, M, ts, saved = [np.asarray(y0, float)], [], [], [], [], [], []
    status = Status.OK
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(forcing)
    try:
        for k in range(int(wingbeats)):
            uk, Tk = np.asarray(u, float), T
            if controller is not None:
                out = controller(k, ys[-1])
                uk, Tk = (out if isinstance(out, tuple) else (out, T))
                uk, Tk = np.asarray(uk, float), float(Tk)
            model.opt.timestep = Tk / steps
            forcing.set_inputs(uk, Tk, data.time)
            forcing.impulse[:], forcing.angular_impulse[:], forcing.stage = 0.0, 0.0, 0
            forcing.recording = True
            for i in range(steps):
                if save_every and i % save_every == 0:
                    ts.append(data.time)
                    saved.append(np.asarray(_from_mujoco_jit(params, data.qpos, data.qvel)))
                mujoco.mj_step(model, data)
            forcing.recording = False
            if forcing.stage != 4 * steps:  # the quadrature assumes RK4's four stages per step
                raise RuntimeError(f"expected {4 * steps} RK4 stages in the wingbeat, the callback saw {forcing.stage}")
            y = np.asarray(_from_mujoco_jit(params, data.qpos, data.qvel))
            ys.append(y), us.append(uk), Ts.append(Tk)
            F.append(forcing.impulse / Tk), M.append(forcing.angular_impulse / Tk)
            if not np.all(np.isfinite(y)):
                status = Status.UNSTABLE
                break
    finally:
        mujoco.set_mjcb_control(previous)
    if save_every:
        ts.append(data.time)
        saved.append(ys[-1])
    out = dict(y=np.array(ys), u=np.array(us), T=np.array(Ts), mean_force_N=np.array(F), mean_moment_Nm=np.array(M),
               model=model, status=int(status))
    if save_every:
        out.update(t=np.array(ts), y_saved=np.array(saved))
    return out


def lqr_controller(params: VehicleParams, y_star, u_star, T, K, voltage_max: float, period_change_max: float = 0.2):
    """The per-wingbeat LQR of :func:`flapjax.vehicle.vehicle_closed_loop` as a :func:`simulate` controller.

    u_k = clip(u* - K (y_k - y*)) (:func:`flapjax.vehicle.clip_inputs` at ``voltage_max``), and with a
    gain of m + 1 rows (``lqr.period_input``) T_k = T - K_T (y_k - y*) within T (1 +- ``period_change_max``).

    Returns:
        ``controller(k, y_k) -> (u_k, T_k)``; its ``saturated`` list records, per wingbeat, whether a limit acted.
    """
    y_star, u_star, K = np.asarray(y_star, float), np.asarray(u_star, float), np.asarray(K, float)
    m, T = len(u_star), float(T)

    def controller(k, y):
        v = np.append(u_star, T) - (K if K.shape[0] == m + 1 else np.vstack([K, np.zeros(len(y_star))])) @ (
            np.asarray(y, float) - y_star)
        u, sat = clip_inputs(params, jnp.asarray(v[:m]), voltage_max)
        Tk = float(np.clip(v[m], T * (1 - period_change_max), T * (1 + period_change_max)))
        controller.saturated.append(bool(sat) or abs(Tk - v[m]) > 1e-15 * T)
        return np.asarray(u), Tk

    controller.saturated = []
    return controller
