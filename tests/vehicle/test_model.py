"""Vehicle (issue 13, phase 1): reductions to the actuator and hover models, energy balance,
four-bar kinematics, gradients and tracing."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flapjax  # noqa: F401  (float64)
from flapjax import hover, linkage
from flapjax import vehicle as vh
from flapjax.actuator import HarmonicOptions, reconstruct, solve_harmonics, steady_state_harmonic
from zd_fixtures import system, table1, wing

LINKAGE = linkage.make_linkage(5e-3, 20e-3, 6.91e-3, 21e-3, 1.5)  # configs/linkage.toml's initial design


# --------------------------------------------------------------------------- clamped, lumped = eq. (11)


def _bench_vehicle():
    """Clamped body, lumped aero, direct drive, Table I wing 1: the rod wing has J_w = m S^2 / 3."""
    w, a = wing(0), table1().actuator
    S = w.span_m
    body = hover.HoverParams(wing_length=S, wing_mass=3.0 * w.inertia_kg_m2 / S**2)
    return vh.VehicleParams(body=body, drive=vh.Drive(a.motor, a.gear, spring_N_m_rad=a.spring.stiffness),
                            lumped_wing=w, lumped_air=table1().aero, aero="lumped", clamped=True)


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
def test_clamped_lumped_reduces_to_eq11():
    """Periodic steady state under V = 6 cos(Omega t), started on the harmonic-balance state:
    stroke amplitude and mean lift equal harmonic balance and scipy DOP853 (rtol 1e-12) on eq. (11)
    to 1e-6, at three frequencies around f_n = 35.98 Hz; the inertia is Table I's J_s."""
    s, p, V0, H = system(0), _bench_vehicle(), 6.0, 16
    M = jax.jit(vh.mass_matrix)(p, jnp.zeros(8))
    np.testing.assert_allclose(M[6:, 6:], float(s.J_s) * np.eye(2), rtol=1e-14, atol=0)
    opts = HarmonicOptions(harmonics=H, quadrature=48, newton_steps=8)

    @jax.jit
    def harmonic(Om):
        c, _, _ = solve_harmonics(s, V0, Om, opts)
        return steady_state_harmonic(s, V0, Om, opts), reconstruct(c, jnp.zeros(1), H)

    for f in (30.0, 36.0, 42.0):
        Om, T = 2 * np.pi * f, 1.0 / f
        hb, (phi, dphi, _) = harmonic(Om)
        assert int(hb["status"]) == 0
        phi, dphi = float(phi[0]), float(dphi[0])
        J_s, B1, B2, K, Ku = (float(x) for x in (s.J_s, s.B_s1, s.B_s2, s.K_s, s.K_u))
        ref = solve_ivp(lambda t, z: [z[1], (Ku * V0 * np.cos(Om * t) - B1 * z[1] - B2 * abs(z[1]) * z[1] - K * z[0])
                                      / J_s, z[1] ** 2], (0.0, T), [phi, Om * dphi, 0.0], method="DOP853",
                        rtol=1e-12, atol=1e-14, events=lambda t, z: z[1], dense_output=True)
        t_rev = ref.t_events[0]  # stroke reversals
        A_ref = np.max(np.abs(ref.sol(t_rev)[0]))
        L_ref = float(s.lift_gain) * ref.y[2, -1] / T
        y0 = jnp.zeros(16).at[6:8].set(phi).at[14:16].set(Om * dphi)
        tr, st = vh.trajectory(p, y0, jnp.array([-V0, 0.0, 0.5] * 2), T, jnp.append(t_rev, T), 300)
        assert int(st) == 0
        A = np.max(np.abs(np.asarray(tr["phi"][:-1])), axis=0)  # phi_dot = 0 there: the extremum
        L = float(tr["int_force"][-1, 2]) / T / 2  # per wing
        print(f"{f} Hz: amplitude vs DOP853: HB {float(hb['amplitude_rad']) / A_ref - 1:.1e}, vehicle "
              f"{np.max(np.abs(A / A_ref - 1)):.1e}; lift: HB {float(hb['lift_mean_N']) / L_ref - 1:.1e}, "
              f"vehicle {L / L_ref - 1:.1e}")
        for got in (float(hb["amplitude_rad"]), *A):
            assert abs(got / A_ref - 1) < 1e-6, (f, got, A_ref)
        for got in (float(hb["lift_mean_N"]), L):
            assert abs(got / L_ref - 1) < 1e-6, (f, got, L_ref)
        np.testing.assert_allclose(tr["state"][-1], y0, rtol=0, atol=1e-6 * A_ref * Om)  # periodic


# --------------------------------------------------------------------------- ideal drive = hover


@pytest.mark.parametrize("kind", ["direct", pytest.param("fourbar", marks=pytest.mark.slow)])
def test_ideal_drive_reduces_to_hover(kind):
    """Drive coordinates placed on hover's split-cycle kinematics (smoothed pitch, so beta_dot != 0)
    and the motor voltages set so that the drive delivers exactly hover's wing torques (plus the
    drive's own inertia, spring, stops, friction): the vehicle's accelerations are hover's body
    accelerations and the prescribed stroke accelerations, and its aero force and moment are
    hover's, pointwise at 23 times of a wingbeat (away from reversals for the four-bar: s_dot = 0/0)."""
    st = linkage.stroke(LINKAGE)
    pb = hover.HoverParams(pitch_smoothing=0.002, stroke_amplitude=0.45 * st.stroke)
    tr = vh.Direct() if kind == "direct" else vh.FourBar(LINKAGE)
    d = vh.Drive(transmission=tr, spring_rest_rad=0.1, friction_N_m=2e-5, stop_angle_rad=0.6,
                 stop_stiffness_N_m_rad=0.05, stop_width_rad=0.05)
    p = vh.VehicleParams(body=pb, drive=d)
    u = jnp.array([0.27, 0.23, 0.26, 0.24, 0.255, 0.245]) * 0.0547
    T = hover.period(u)
    tw = hover.segment_times(u)
    x = jnp.array([0.001, -0.002, 0.003, 0.05, -0.04, 0.03, 0.10, -0.05, 0.02, 0.5, -0.3, 0.4])

    def compare(t, pieces):
        e = hover.evaluate(pb, t, x, pieces, u)
        beta_dot = hover.pitch_angle(t, pieces, tw[1, 0] + tw[1, 1], T, pb.wing_pitch, pb.pitch_smoothing)[1]
        phi, dphi, ddphi = e["q"][6:], e["qd"][6:], e["phi_ddot"]
        if kind == "direct":
            s, sd, sdd = phi, dphi, ddphi
        else:
            s = linkage.half_stroke_beta(LINKAGE, st, phi, dphi > 0)  # crank angle on the stroke's branch
            _, _, g1, g2 = jax.vmap(vh.stroke_map)(p.drive, s, jnp.zeros(2))
            sd = dphi / g1
            sdd = (ddphi - g2 * sd**2) / g1
        _, _, g1, _ = jax.vmap(vh.stroke_map)(p.drive, s, sd)
        dV = jax.vmap(jax.grad(vh.drive_potential, argnums=1))(p.drive, phi)
        load = g1 * (e["tau"] + dV) + vh.reflected_inertia(p.drive) * sdd  # generalised force needed on s
        m, g = p.drive.motor, p.drive.gear
        wm = g.ratio * sd
        tau_m = (load / (g.efficiency * g.ratio) + m.damping_N_m_s_rad * wm
                 + p.drive.friction_N_m * jnp.tanh(wm / p.drive.friction_speed_rad_s))
        V = m.resistance_ohm * tau_m / m.torque_constant_N_m_A + m.torque_constant_N_m_A * wm
        ev = vh.evaluate(p, jnp.concatenate([x[:6], s, x[6:], sd]), V, pitch=(e["beta"], beta_dot))
        qdd_ref = jnp.concatenate([e["qdd_body"], sdd])
        return (jnp.max(jnp.abs(ev["q_ddot"] - qdd_ref)) / jnp.max(jnp.abs(qdd_ref)),
                jnp.stack([ev["force"], ev["moment"]]), jnp.stack([e["force"], e["moment"]]), jnp.min(jnp.abs(dphi)))

    bounds, pieces = hover.subintervals(u)
    t = jnp.linspace(0.03, 0.97, 23) * T
    k = jnp.searchsorted(bounds, t, side="right") - 1
    err, fm, fm_ref, speed = jax.jit(jax.vmap(compare))(t, pieces[k])
    keep = np.asarray(speed) > 5.0 if kind == "fourbar" else np.ones(23, bool)
    assert keep.sum() > 10
    print(f"ideal drive ({kind}): max relative acceleration error {float(jnp.max(err[keep])):.1e}")
    assert float(jnp.max(err[keep])) < 1e-10, err
    scale = np.max(np.abs(np.asarray(fm_ref)), axis=0, keepdims=True)
    np.testing.assert_allclose(fm[keep] / scale, fm_ref[keep] / scale, rtol=0, atol=1e-11)


# --------------------------------------------------------------------------- Lagrangian, four-bar


@pytest.mark.slow
def test_lagrangian_pullback_equals_autodiff_of_vehicle_energy():
    """M and h from the pulled-back hover terms equal autodiff of the vehicle's own T and V
    (four-bar drive, so phi'' != 0): M = d2T/dqd2, h = d/dt dT/dqd - dT/dq + dV/dq."""
    p = vh.VehicleParams(drive=vh.Drive(transmission=vh.FourBar(LINKAGE), stop_angle_rad=0.5,
                                        stop_stiffness_N_m_rad=0.05, stop_width_rad=0.05))
    q = jnp.array([0.01, -0.02, 0.03, 0.2, -0.3, 0.4, 1.1, 4.0])
    qd = jnp.array([0.1, -0.05, 0.2, 1.0, -2.0, 0.5, 140.0, 90.0])
    @jax.jit
    def terms(q, qd):
        mom = lambda q_, qd_: jax.grad(vh.kinetic_energy, argnums=2)(p, q_, qd_)
        M_ref = jax.jacfwd(mom, argnums=1)(q, qd)
        h_ref = (jax.jvp(lambda q_: mom(q_, qd), (q,), (qd,))[1] - jax.grad(vh.kinetic_energy, argnums=1)(p, q, qd)
                 + jax.grad(vh.potential_energy, argnums=1)(p, q))
        return vh.mass_matrix(p, q), vh.bias_forces(p, q, qd), M_ref, h_ref

    M, h, M_ref, h_ref = terms(q, qd)
    np.testing.assert_allclose(M, M_ref, rtol=1e-12, atol=1e-14 * float(jnp.max(M_ref)))
    np.testing.assert_allclose(h, h_ref, rtol=1e-11, atol=1e-12 * float(jnp.max(jnp.abs(h_ref))))


def test_fourbar_stroke_map_equals_linkage():
    """phi, phi_dot and d2phi/ds2 of the four-bar drive equal flapjax.linkage's wing angle, wing
    velocity n G(beta) beta_dot and n G'(beta) (eq. (2) closed form) at 97 crank angles; the stroke is centred
    (phi = -+stroke/2 at the toggle positions)."""
    d = vh.Drive(transmission=vh.FourBar(LINKAGE))
    beta = jnp.linspace(0.0, 2 * jnp.pi, 97)
    st = linkage.stroke(LINKAGE)
    beta = jnp.concatenate([beta, jnp.stack([st.beta_lo, st.beta_hi])])
    phi, phid, g1, g2 = jax.jit(jax.vmap(lambda b: vh.stroke_map(d, b, 7.0 * jnp.ones(()))))(beta)
    ref_phi, ref_phid, _ = linkage.wing_kinematics(LINKAGE, beta, 7.0, 0.0)
    np.testing.assert_allclose(phi, ref_phi, rtol=0, atol=1e-14)
    np.testing.assert_allclose(phid, ref_phid, rtol=0, atol=1e-12)
    np.testing.assert_allclose(g1, LINKAGE.gear_ratio * linkage.transmission_eq2(LINKAGE, beta), rtol=0, atol=1e-12)
    np.testing.assert_allclose(g2, LINKAGE.gear_ratio * linkage.transmission_prime(LINKAGE, beta), rtol=0, atol=1e-11)
    np.testing.assert_allclose(phi[-2:], jnp.stack([-0.5, 0.5]) * st.stroke, rtol=1e-13)  # centred stroke
    np.testing.assert_allclose(g1[-2:], 0.0, atol=1e-10)


@pytest.mark.slow
def test_waveforms():
    """Split-cycle cosine: -cos(2 pi t / T) at sigma = 1/2, rises -1 -> 1 over sigma T, C^1 at the joins
    and periodic; levels: V_d inside the downstroke window, V_u outside, periodic."""
    T = 0.05
    t = jnp.linspace(0.0, T, 201)
    V = jax.vmap(lambda t_: vh.voltage_cosine(t_, jnp.array([2.0, 0.5, 0.5, 3.0, -1.0, 0.3]), T))(t)
    np.testing.assert_allclose(V[:, 0], 0.5 - 2.0 * jnp.cos(2 * jnp.pi * t / T), atol=1e-13)
    w = lambda tau: vh.split_cosine(tau, jnp.asarray(0.3))
    dw = jax.vmap(jax.grad(w))
    for join in (0.3, 1.0):
        np.testing.assert_allclose(dw(jnp.array([join - 1e-9, join + 1e-9])), 0.0, atol=1e-6)
    np.testing.assert_allclose(jnp.stack([w(0.0), w(0.3), w(1.0)]), [-1.0, 1.0, -1.0], atol=1e-14)
    lv = lambda t_: vh.voltage_levels(t_, jnp.array([5.0, -2.0, 0.4, 4.0, 1.0, 0.6]), T, 0.01)
    np.testing.assert_allclose(lv(0.2 * T), [5.0, 4.0], atol=1e-12)
    np.testing.assert_allclose(lv(0.8 * T), [-2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(lv(0.0), lv(T), atol=1e-14)


def test_multi_level_waveform():
    """level_count = 4: each level holds at its slot's centre (downstroke [0, sigma T) in two slots, the
    upstroke in two); equal levels per half reduce to the two-level waveform; the hover coordinates map to
    V_d on the downstroke's levels and V_u on the upstroke's, and back."""
    T, sig = 0.05, 0.4
    u4 = jnp.array([5.0, 3.0, -2.0, 1.0, sig, 4.0, 4.5, 0.5, 1.5, 0.6])
    lv = lambda t_: vh.voltage_levels(t_, u4, T, 0.001)  # noqa: E731
    # left slots [0, .2), [.2, .4), [.4, .7), [.7, 1); right [0, .3), [.3, .6), [.6, .8), [.8, 1)
    for tau, want in ((0.1, [5.0, 4.0]), (0.35, [3.0, 4.5]), (0.65, [-2.0, 0.5]), (0.9, [1.0, 1.5])):
        np.testing.assert_allclose(lv(tau * T), want, atol=1e-12)
    np.testing.assert_allclose(lv(0.0), lv(T), atol=1e-14)
    t = jnp.linspace(0.0, T, 301)
    two = jax.vmap(lambda t_: vh.voltage_levels(t_, jnp.array([5.0, -2.0, sig, 4.0, 1.0, 0.6]), T, 0.01))(t)
    four = jax.vmap(lambda t_: vh.voltage_levels(t_, jnp.array([5.0, 5.0, -2.0, -2.0, sig, 4.0, 4.0, 1.0, 1.0, 0.6]),
                                                 T, 0.01))(t)
    np.testing.assert_allclose(four, two, atol=1e-12)
    p8 = vh.VehicleParams(waveform="levels", level_count=8)
    assert p8.n_inputs == 18 and len(vh.input_names(p8)) == 18 and vh.input_names(p8)[4] == "V_u1_L"
    k = jnp.array([T, 3.5, 1.0, 0.5, 0.2, -0.1, 0.02])  # V_m, V_s, sigma and their right-minus-left
    u8, T8 = vh.controls_to_u(p8, k)
    L, R = np.asarray(u8).reshape(2, 9)
    np.testing.assert_allclose(L, [3.4 + 0.5 * 1.05] * 4 + [3.4 - 0.5 * 1.05] * 4 + [0.49], atol=1e-14)
    np.testing.assert_allclose(R, [3.6 + 0.5 * 0.95] * 4 + [3.6 - 0.5 * 0.95] * 4 + [0.51], atol=1e-14)
    np.testing.assert_allclose(vh.u_to_controls(p8, u8, T8), k, atol=1e-14)
    np.testing.assert_allclose(vh.peak_voltage(p8, u8), [3.4 + 0.525, 3.6 + 0.475], atol=1e-14)
    clipped, sat = vh.clip_inputs(p8, jnp.asarray(u8).at[2].set(9.0).at[17].set(0.95), 8.0)
    assert bool(sat) and float(clipped[2]) == 8.0 and float(clipped[17]) == 0.8
    np.testing.assert_array_equal(vh.input_scale(p8), [1.0] * 8 + [0.05] + [1.0] * 8 + [0.05])
    with pytest.raises(ValueError, match="level_count"):
        vh.VehicleParams(waveform="levels", level_count=3)


@pytest.mark.study  # (25 s: the plain run's budget; the study lane runs it)
def test_multi_level_map_reduces_to_two_levels():
    """The four-bar's Poincare map with 8 levels at V_d, ..., V_u equals the 2-level one, and by the chain
    rule the 2-level map's derivative in V_d (central differences) is the sum of dP/dV_d1..d4 (8 levels,
    forward mode), likewise V_u and sigma; each level moves the map."""
    body = hover.HoverParams(n_segments=4)  # the waveform's levels do not depend on the blade elements
    p2 = vh.VehicleParams(body=body, drive=vh.Drive(transmission=vh.FourBar(LINKAGE), spring_N_m_rad=0.0),
                          waveform="levels")
    p8 = vh.VehicleParams(body=body, drive=p2.drive, waveform="levels", level_count=8)
    T = 0.05
    k = jnp.array([T, 3.6, 1.0, 0.5, 0.1, 0.0, 0.0])
    y0 = jnp.zeros(16).at[14:16].set(2 * jnp.pi / T)
    f2 = jax.jit(lambda u: vh.wingbeat(p2, y0, u, T, steps=60)[0])

    @jax.jit
    def f8_and_jacobian(u):  # one program: the map and its 18 forward tangents
        f8 = lambda u_: vh.wingbeat(p8, y0, u_, T, steps=60)[0]  # noqa: E731
        return jax.vmap(lambda v: jax.jvp(f8, (u,), (v,)), in_axes=1, out_axes=(None, -1))(jnp.eye(18))

    u2, u8 = vh.controls_to_u(p2, k)[0], vh.controls_to_u(p8, k)[0]
    P8, B8 = (np.asarray(a) for a in f8_and_jacobian(u8))
    np.testing.assert_allclose(P8, f2(u2), rtol=1e-11, atol=1e-11)
    h = 1e-5  # truncation error ~4e-9 of the largest entry (it falls as h^2 down to here)
    for side in (0, 1):
        for j, cols in ((0, range(0, 4)), (1, range(4, 8)), (2, [8])):  # V_d, V_u, sigma
            e = jnp.zeros(6).at[3 * side + j].set(h)
            fd = (np.asarray(f2(u2 + e)) - np.asarray(f2(u2 - e))) / (2 * h)
            ad = B8[:, [9 * side + c for c in cols]].sum(1)
            np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(fd)))
    assert np.min(np.linalg.norm(B8[:, [j for j in range(18) if j % 9 != 8]], axis=0)) > 1e-6


@pytest.mark.slow
def test_period_input_jacobian_and_closed_loop():
    """lqr.period_input: dP/dT of vehicle_jacobians equals a central difference of the map in T; a gain row on
    the period sets T_k = T - K_T (y - y*) (clipped to period_change_max), and the first beat is the map at that
    period; a zero period row gives the run of the gain without it, bit for bit."""
    p = vh.VehicleParams(body=hover.HoverParams(n_segments=4), drive=vh.Drive(spring_N_m_rad=5.83e-3))
    T, steps = 1.0 / 18.0, 60
    u = jnp.array([6.0, 0.0, 0.5] * 2)
    y = jnp.zeros(16).at[14:16].set(-144.0)
    _, _, _, BT, st = vh.vehicle_jacobians(p, y, u, T, steps)
    assert int(st) == 0
    h = 1e-6 * T
    P = lambda T_: np.asarray(vh.vehicle_map(p, y, u, T_, steps)[0])  # noqa: E731
    fd = (P(T + h) - P(T - h)) / (2 * h)
    np.testing.assert_allclose(BT, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd)))
    K = np.zeros((7, 16))
    K[6, 2] = -5.0 * T  # T_k = T (1 + 5 dz): +5 % at dz = 1 cm
    Y0 = np.stack([y, y.at[2].add(0.01)])
    runs = vh.vehicle_closed_loop(p, y, u, T, K, Y0, 1, 8.0, steps=steps)
    np.testing.assert_allclose([r["period_change"][0] for r in runs], [0.0, 0.05], atol=1e-15)
    np.testing.assert_allclose(runs[1]["y"][1], vh.vehicle_map(p, Y0[1], u, 1.05 * T, steps)[0], rtol=1e-12, atol=1e-12)
    assert not runs[1]["saturated"][0]
    clipped = vh.vehicle_closed_loop(p, y, u, T, K, Y0, 1, 8.0, steps=steps, period_change_max=0.02)
    assert clipped[1]["period_change"][0] == pytest.approx(0.02, abs=1e-15) and clipped[1]["saturated"][0]
    m = vh.vehicle_recovery_metrics(runs[1], y, u, np.ones(16), vh.input_scale(p))
    assert m["max_period_change"] == pytest.approx(0.05, abs=1e-15)
    K[6, 2] = 0.0
    with_row = vh.vehicle_closed_loop(p, y, u, T, K, Y0, 1, 8.0, steps=steps)
    without = vh.vehicle_closed_loop(p, y, u, T, K[:6], Y0, 1, 8.0, steps=steps)
    for a, b in zip(with_row, without):
        np.testing.assert_array_equal(a["y"], b["y"])
    np.testing.assert_allclose(vh.input_scale(p, T), [1.0, 1.0, 0.05] * 2 + [0.05 * T])


# --------------------------------------------------------------------------- free flight: energy, gradients, jit

FREE = vh.VehicleParams(drive=vh.Drive(friction_N_m=2e-5, inductance_H=2e-3, stop_angle_rad=1.1,
                                       stop_stiffness_N_m_rad=0.02, stop_width_rad=0.05), inductance=True)
T_FREE = 1.0 / 18.0  # omega_n of the 0620B + 10:1 + K_s = 0.00588 with the 0.2 g hover wing
U_FREE = jnp.array([6.0, 0.3, 0.45, 5.5, -0.2, 0.55])
Y_FREE = jnp.zeros(18).at[3:8].set(jnp.array([0.05, -0.04, 0.03, -0.9, -0.8])).at[11:16].set(
    jnp.array([0.5, -0.3, 0.4, 10.0, 20.0]))
STEPS = 1200


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
def test_energy_balance_over_a_cycle():
    """Blade aero, free body, inductance, friction, gear loss and stops: int V i = copper + motor
    losses + gear loss - aero work + change of T + V + L i^2/2, per motor and in total, to 1e-8."""
    y1, I, st = vh.cycle(FREE, Y_FREE, U_FREE, T_FREE, STEPS)
    assert int(st) == 0
    el = I["electrical"]
    magnetic = 0.5 * FREE.drive.inductance_H * (y1[16:18] ** 2 - Y_FREE[16:18] ** 2)
    per_motor = el - (I["copper"] + I["motor_loss"] + I["gear_loss"] + I["mechanical"] + magnetic)
    assert float(jnp.max(jnp.abs(per_motor))) < 1e-8 * float(jnp.max(el)), per_motor / el
    E = jax.jit(jax.vmap(vh.energy, in_axes=(None, 0)))(FREE, jnp.stack([Y_FREE, y1]))
    dE = float(E[1] - E[0])
    resid = float(jnp.sum(el - I["copper"] - I["motor_loss"] - I["gear_loss"]) + I["aero_work"]) - dE
    print(f"energy balance residual {resid / float(jnp.sum(el)):.1e} of the electrical energy")
    assert abs(resid) < 1e-8 * float(jnp.sum(el)), resid / float(jnp.sum(el))
    assert float(I["aero_work"]) < 0 and float(jnp.min(I["motor_loss"])) > 0 and abs(dE) > 1e-3 * float(jnp.sum(el))
    assert float(jnp.max(jnp.abs(y1[16:18]))) > 0.05  # currents of the order of the 0620B's stall current


@pytest.mark.slow
def test_gradient_of_electrical_power_matches_central_differences():
    """d(mean electrical power over one wingbeat)/d(K_s, N_g, wing span) by forward-mode
    autodiff through the integration equals central differences (relative step 1e-4) of the same
    discrete map (100 fixed steps: the derivative of the discretisation, so no accuracy is needed)."""

    def power(theta):
        return jnp.sum(vh.wingbeat(vh.scale_design(FREE, *theta), Y_FREE, U_FREE, T_FREE, steps=100)[1]["electrical"]) / T_FREE

    one, h, E = jnp.ones(3), 1e-4, jnp.eye(3)
    jvp = jax.jit(lambda t, v: jax.jvp(power, (t,), (v,)))  # one program: the values and the tangents
    g = jnp.stack([jvp(one, E[i])[1] for i in range(3)])
    fd = jnp.stack([(jvp(one + h * E[i], E[i])[0] - jvp(one - h * E[i], E[i])[0]) / (2 * h) for i in range(3)])
    P0 = float(jvp(one, E[0])[0])
    print("gradient vs central differences:", np.asarray(g) / np.asarray(fd) - 1)
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    assert np.all(np.abs(np.asarray(g)) > 1e-3 * P0)  # each parameter matters


@pytest.mark.slow
def test_vehicle_map_does_not_retrace():
    """A second call with new values (parameters, state, inputs, period; weakly typed Python
    numbers) reuses the traced program of the first."""
    from flapjax.vehicle._wingbeat import _cycle_counted

    y, st = vh.vehicle_map(FREE, Y_FREE, U_FREE, T_FREE, STEPS)
    n = eqx.debug.get_num_traces(_cycle_counted)
    p = eqx.tree_at(lambda p_: (p_.body.body_mass, p_.drive.spring_N_m_rad), FREE,
                    (FREE.body.body_mass * 1.01, FREE.drive.spring_N_m_rad * 0.99))
    y2, st2 = vh.vehicle_map(p, [float(x) * 1.01 for x in Y_FREE], [float(x) for x in U_FREE], 1.0 / 18.5, STEPS)
    assert eqx.debug.get_num_traces(_cycle_counted) == n
    assert int(st) == int(st2) == 0 and float(jnp.max(jnp.abs(y2 - y))) > 1e-6


def test_lumped_aero_from_config(tmp_path):
    """``[aero] model = "lumped"``: the equivalent rectangular wing of the rod wing, its inertia m S^2 / 3 and
    Zhang & Deng's quadratic damping B_s2 = rho C_D c S^4 / 8 (eq. (3) with the rectangle's r3^3 = 1/4)."""
    from flapjax.actuator import damping_coefficient, drag_coefficient

    f = tmp_path / "lumped.toml"
    f.write_text('[aero]\nmodel = "lumped"\nangle_of_attack = "40 deg"\n[wing]\nlength = "70 mm"\nchord = "25 mm"\n')
    cfg = vh.load_config(f)
    p = vh.vehicle_params_from_config(cfg)
    assert p.aero == "lumped" and vh.vehicle_params_from_config(vh.load_config()).aero == "blade"
    S, c, m, rho = 0.070, 0.025, cfg.values["wing"]["mass"], cfg.values["aero"]["air_density"]
    w = p.lumped_wing
    assert float(w.inertia_kg_m2) == pytest.approx(m * S**2 / 3, rel=1e-14)
    assert float(damping_coefficient(w, p.lumped_air)) == pytest.approx(
        rho * float(drag_coefficient(40.0)) * c * S**4 / 8, rel=1e-14)


def test_scale_design_multiplies_spring_gear_and_span_only():
    q = vh.scale_design(FREE, 2.0, 3.0, 0.5)
    np.testing.assert_array_equal(q.drive.spring_N_m_rad, 2.0 * np.asarray(FREE.drive.spring_N_m_rad))  # per wing
    np.testing.assert_array_equal(q.drive.gear.ratio, 3.0 * np.asarray(FREE.drive.gear.ratio))
    assert float(q.body.wing_length) == 0.5 * float(FREE.body.wing_length)
    same = eqx.tree_at(lambda t: (t.drive.spring_N_m_rad, t.drive.gear.ratio, t.body.wing_length), q,
                       (FREE.drive.spring_N_m_rad, FREE.drive.gear.ratio, FREE.body.wing_length))
    assert all(bool(jnp.all(a == b)) for a, b in zip(jax.tree.leaves(same), jax.tree.leaves(FREE)))


@pytest.mark.study  # (19 s: the plain run's budget; the study lane runs it)
def test_stroke_and_current_are_evaluates():
    """stroke_and_current (what the co-design samples) equals evaluate's phi and current, direct drive and
    four-bar, with and without inductance."""
    from flapjax.flight import Hinge

    rng = np.random.default_rng(3)
    body = hover.HoverParams(n_segments=2)
    cases = [dict(drive=d, inductance=ind) for d in (vh.Drive(), vh.Drive(transmission=vh.FourBar(LINKAGE)))
             for ind in (False, True)] + [dict(drive=vh.Drive(), hinge=Hinge())]  # and with pitch hinges
    for kw in cases:
        p = vh.VehicleParams(body=body, **kw)
        y = jnp.asarray(rng.normal(size=p.n_states) * 0.3)
        V = jnp.asarray([1.7, -0.4])
        e, (phi, i), i2 = jax.jit(lambda y_: (vh.evaluate(p, y_, V), vh.stroke_and_current(p, y_, V),
                                              vh.armature_current(p, y_, V)))(y)
        np.testing.assert_array_equal(phi, e["phi"])
        np.testing.assert_array_equal(i, e["current"])
        np.testing.assert_array_equal(i2, e["current"])
