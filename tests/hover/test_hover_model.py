"""Hover model: multibody Lagrangian, blade-element aerodynamics, split-cycle kinematics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flapjax  # noqa: F401  (float64)
from flapjax.hover import (
    HoverParams,
    bias_forces,
    blade_element,
    dynamics,
    evaluate,
    generalized_aero,
    kinetic_energy,
    mass_and_bias,
    mass_matrix,
    momentum_global,
    piece_state,
    potential_energy,
    segment_geometry,
    segment_lift_drag,
    segment_times,
    subintervals,
    wing_kinematics,
)

P = HoverParams()
T0 = 0.055
U_SYM = jnp.array([T0 / 4] * 6)
U_ASYM = jnp.array([0.30, 0.22, 0.26, 0.22, 0.27, 0.24]) * T0


def _random_states(key, n):
    k1, k2 = jax.random.split(key)
    q = jax.random.uniform(k1, (n, 8), minval=-1.2, maxval=1.2)
    qd = jax.random.normal(k2, (n, 8))
    return q, qd


@pytest.mark.slow
def test_mass_matrix_symmetric_positive_definite():
    q, _ = _random_states(jax.random.PRNGKey(0), 32)
    D = np.asarray(jax.jit(jax.vmap(lambda q_: mass_matrix(P, q_)))(q))
    asym = np.max(np.abs(D - np.swapaxes(D, 1, 2))) / np.max(np.abs(D))
    assert asym < 1e-14
    eig = np.linalg.eigvalsh(D)
    assert np.all(eig > 0), eig.min()
    # the quadratic form reproduces the kinetic energy
    _, qd = _random_states(jax.random.PRNGKey(1), 32)
    T = jax.vmap(lambda a, b: kinetic_energy(P, a, b))(q, qd)
    quad = 0.5 * jnp.einsum("ni,nij,nj->n", qd, D, qd)
    np.testing.assert_allclose(quad, T, rtol=1e-13)


@pytest.mark.slow
def test_kane_form_equals_the_lagrangian():
    """mass_and_bias (partial velocities, used by the dynamics) equals the second derivatives of T and V."""
    q, qd = _random_states(jax.random.PRNGKey(2), 4)
    p = HoverParams(hinge_offset=0.007, wing_mass=0.5e-3)
    both = jax.jit(jax.vmap(lambda a, b: (mass_and_bias(p, a, b), (mass_matrix(p, a), bias_forces(p, a, b)))))
    (D, h), (D0, h0) = both(q, qd)
    np.testing.assert_allclose(D, D0, rtol=1e-12, atol=1e-14 * float(jnp.max(jnp.abs(D0))))
    np.testing.assert_allclose(h, h0, rtol=1e-12, atol=1e-13 * float(jnp.max(jnp.abs(h0))))


def test_free_wings_conserve_energy_and_momentum():
    """No aero, no gravity, unactuated wings: T, linear and angular momentum are invariants.

    Integrated with scipy's DOP853 (an independent integrator) over 10 wingbeats.
    """
    p = HoverParams(hinge_offset=0.007, hinge_height=0.012, wing_mass=0.5e-3)
    q0 = jnp.array([0.01, -0.02, 0.03, 0.2, -0.3, 0.4, -0.5, 0.7])
    qd0 = jnp.array([0.1, -0.05, 0.2, 1.0, -2.0, 0.5, 40.0, -25.0])

    @jax.jit
    def rhs(y):
        q, qd = y[:8], y[8:]
        return jnp.concatenate([qd, jnp.linalg.solve(mass_matrix(p, q), -bias_forces(p, q, qd, gravity_on=False))])

    Tend = 10 * T0
    sol = solve_ivp(lambda t, y: np.asarray(rhs(y)), (0.0, Tend), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-13, atol=1e-13, t_eval=np.linspace(0.0, Tend, 11))
    assert sol.success
    ys = jnp.asarray(sol.y.T)
    inv = jax.jit(jax.vmap(lambda y: (kinetic_energy(p, y[:8], y[8:]),) + momentum_global(p, y[:8], y[8:])))
    E, lin, ang = inv(ys)
    assert float(jnp.max(jnp.abs(E - E[0])) / E[0]) < 1e-8
    assert float(jnp.max(jnp.linalg.norm(lin - lin[0], axis=1)) / jnp.linalg.norm(lin[0])) < 1e-8
    assert float(jnp.max(jnp.linalg.norm(ang - ang[0], axis=1)) / jnp.linalg.norm(ang[0])) < 1e-8
    # the wings really moved relative to the body
    assert float(jnp.max(jnp.abs(ys[:, 6] - ys[0, 6]))) > 1.0


@pytest.mark.slow
def test_locked_wings_free_fall():
    """Gravity only, wings locked: the whole rigid system's centre of mass falls with -g."""
    q0 = jnp.array([0.0, 0.0, 1.0, 0.3, -0.2, 0.1, 0.4, -0.6])
    qd0 = jnp.array([0.2, 0.1, 1.5, 3.0, -4.0, 2.0, 0.0, 0.0])
    lock = lambda y: (jnp.concatenate([y[:6], q0[6:]]), jnp.concatenate([y[6:], jnp.zeros(2)]))
    z2 = jnp.zeros(2)
    acc = jax.jit(lambda y: dynamics(P, *lock(y), z2, z2, z2, aero=False)[0])
    # at zero angular velocity the body itself accelerates at exactly -g
    q, qd = _random_states(jax.random.PRNGKey(2), 8)
    for i in range(8):
        y = jnp.concatenate([q[i, :6], qd[i, :3], jnp.zeros(3)])
        np.testing.assert_allclose(acc(y), [0, 0, -P.gravity, 0, 0, 0], atol=1e-12)
    # tumbling: integrate with scipy; the system centre of mass follows v0 - g t
    sol = solve_ivp(lambda t, y: np.concatenate([y[6:], np.asarray(acc(jnp.asarray(y)))]), (0.0, 0.2),
                    np.concatenate([q0[:6], qd0[:6]]), method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0, 0.2, 5))
    assert sol.success
    v = jax.jit(jax.vmap(lambda y: momentum_global(P, *lock(y))[0] / P.total_mass))(jnp.asarray(sol.y.T))
    np.testing.assert_allclose(v[:, 2], v[0, 2] - P.gravity * sol.t, atol=1e-10)
    np.testing.assert_allclose(v[:, :2], jnp.broadcast_to(v[0, :2], (5, 2)), atol=1e-10)
    assert float(jnp.max(jnp.abs(sol.y[3:6, -1] - sol.y[3:6, 0]))) > 0.1  # it did tumble


@pytest.mark.slow
def test_symmetric_flapping_has_no_lateral_loads():
    """Mirror-symmetric wings on a body at rest: F_y, roll and yaw moments vanish."""
    bounds, pieces = subintervals(U_SYM)
    ts = []
    ev = jax.jit(lambda t, pc: evaluate(P, t, jnp.zeros(12), pc, U_SYM))
    for k in (0, 2, 3, 5):  # sub-intervals 1 and 4 have zero length for symmetric u
        for f in (0.0, 0.1, 0.5, 0.9, 1.0):
            ts.append((bounds[k] + f * (bounds[k + 1] - bounds[k]), k))
    for t, k in ts:
        e = ev(t, pieces[k])
        for key in ("force", "force_body"):
            assert abs(float(e[key][1])) < 1e-12
        for key in ("moment", "moment_body"):
            assert abs(float(e[key][0])) < 1e-12 and abs(float(e[key][2])) < 1e-12
        assert abs(float(e["qdd_body"][1])) < 1e-12
        assert abs(float(e["tau"][0] - e["tau"][1])) < 1e-12 * max(1.0, abs(float(e["tau"][0])))
    # the vertical force is not trivially zero
    assert float(ev(bounds[1] * 0.5, pieces[0])["force"][2]) > 0.01


def test_lift_drag_form_equals_normal_form():
    """The explicit C_l/C_d decomposition equals the normal-force form used in the dynamics."""
    q, qd = _random_states(jax.random.PRNGKey(3), 4)
    beta = jnp.array([np.pi / 4, 3 * np.pi / 4])
    area = P.wing_chord * P.wing_length / P.n_segments

    @jax.jit
    def both(q_, qd_):
        _, f = blade_element(P, q_, qd_, beta, jnp.zeros(2))
        (_, e_s, e_c, e_n), (vel, *_) = jax.jvp(lambda a: segment_geometry(P, a, beta), (q_,), (qd_,))
        one = lambda v, s_, c_, n_: segment_lift_drag(v, s_, c_, n_, P.air_density, area)
        fx, alpha = jax.vmap(jax.vmap(one, (0, None, None, None)))(vel, e_s, e_c, e_n)
        return f, fx, alpha

    for i in range(4):
        f, fx, alpha = both(q[i], qd[i])
        np.testing.assert_allclose(fx, f, rtol=1e-10, atol=1e-14)
        assert float(jnp.min(alpha)) >= 0 and float(jnp.max(alpha)) <= np.pi / 2


def test_blade_element_velocity_includes_body_motion():
    """Galilean check: flying the body through still air at V with locked wings gives the
    same loads as the analytic flat-plate result, dF = -1.75 rho c dr |U_perp| (U.n) n."""
    V = jnp.array([1.3, 0.0, -0.4])
    q = jnp.zeros(8)
    qd = jnp.concatenate([V, jnp.zeros(5)])
    beta = jnp.array([np.pi / 4, np.pi / 4])
    ad = jax.jit(generalized_aero)(P, q, qd, beta, jnp.zeros(2))
    n = jnp.array([-np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])  # both wings at phi = 0
    expect = -1.75 * P.air_density * P.wing_chord * P.wing_length * 2 * jnp.linalg.norm(V) * jnp.dot(V, n) * n
    np.testing.assert_allclose(ad["force"], expect, rtol=1e-12)
    np.testing.assert_allclose(ad["Q"][:3], ad["force"], rtol=1e-12)


def test_blade_element_converges_with_n():
    """Body at rest: U_perp = phi_dot r exactly, so the midpoint rule gives F_N = F (1 - 1/(4 N^2))."""
    t = 0.3 * T0
    phi, dphi, _ = wing_kinematics(jnp.asarray(t), U_ASYM, P.stroke_amplitude)
    q = jnp.zeros(8).at[6:].set(phi)
    qd = jnp.zeros(8).at[6:].set(dphi)
    beta = jnp.array([np.pi / 4, np.pi / 4])
    F = {}
    for N in (10, 20, 40, 200):
        p = HoverParams(n_segments=N)
        F[N] = jax.jit(lambda p_: jnp.sum(blade_element(p_, q, qd, beta, jnp.zeros(2))[1], axis=(0, 1)))(p)
    for N in (10, 20, 40):
        ratio = (1 - 1 / (4 * N**2)) / (1 - 1 / (4 * 200**2))
        np.testing.assert_allclose(F[N], F[200] * ratio, rtol=1e-12, atol=1e-15)
    rel = float(jnp.linalg.norm(F[10] - F[200]) / jnp.linalg.norm(F[200]))
    assert 2e-3 < rel < 3e-3  # 1/400 - 1/160000


def test_split_cycle_constraints_exact():
    phi0 = P.stroke_amplitude
    for u in (U_SYM, U_ASYM):
        tw = segment_times(u)
        assert float(jnp.abs(tw[0, 0] + tw[0, 1] - tw[1, 0] - tw[1, 1])) < 1e-15
        assert float(jnp.abs(jnp.sum(tw[0]) - jnp.sum(tw[1]))) < 1e-15
        T = float(jnp.sum(tw[1]))
        tD = float(tw[1, 0] + tw[1, 1])
        for t, want in ((0.0, -phi0), (tD, phi0), (T, -phi0)):
            phi, dphi, _ = wing_kinematics(jnp.asarray(t), u, phi0)
            np.testing.assert_allclose(phi, [want, want], atol=1e-14)
            np.testing.assert_allclose(dphi, [0.0, 0.0], atol=1e-12)
        # C1 at every kink: pieces agree in phi and phi_dot
        for w in range(2):
            c = np.cumsum(np.asarray(tw[w]))
            for j in range(3):
                a = piece_state(c[j], j, tw[w], phi0)
                b = piece_state(c[j], j + 1, tw[w], phi0)
                assert abs(float(a[0] - b[0])) < 1e-13 and abs(float(a[1] - b[1])) < 1e-10
        # phi_dot, phi_ddot are the time derivatives of phi (central differences)
        t = jnp.asarray(0.37 * T)
        h = 1e-7
        f = lambda s: wing_kinematics(s, u, phi0)
        np.testing.assert_allclose((f(t + h)[0] - f(t - h)[0]) / (2 * h), f(t)[1], rtol=1e-7)
        np.testing.assert_allclose((f(t + h)[1] - f(t - h)[1]) / (2 * h), f(t)[2], rtol=1e-6)


def test_kinematics_differentiable_in_u():
    phi0 = P.stroke_amplitude
    t = jnp.asarray(0.61 * T0)
    f = jax.jit(lambda u: jnp.concatenate(wing_kinematics(t, u, phi0)))
    J = jax.jit(jax.jacfwd(f))(U_ASYM)
    h = 1e-8
    Jfd = jnp.stack([(f(U_ASYM.at[i].add(h)) - f(U_ASYM.at[i].add(-h))) / (2 * h) for i in range(6)], axis=1)
    np.testing.assert_allclose(J, Jfd, rtol=1e-5, atol=1e-6 * float(jnp.max(jnp.abs(J))))
    assert float(jnp.max(jnp.abs(J))) > 0


@pytest.mark.slow
def test_potential_energy_gradient_is_weight():
    q = jnp.array([0.1, 0.2, 0.3, 0.4, -0.5, 0.6, 0.3, -0.2])
    g = jax.grad(lambda a: potential_energy(P, a))(q)
    np.testing.assert_allclose(g[:3], [0.0, 0.0, P.weight], rtol=1e-14, atol=1e-18)


@pytest.mark.slow
def test_poses_and_element_geometry_match_an_independent_formula():
    """body_poses and segment_geometry (the two wings vmapped, the rotation written out) against scipy's
    ZYX Euler rotation and the wing frames R Rz(-phi_L), R Rz(phi_R) in numpy; the generalised aerodynamic
    force sum J_i^T F_i (a reverse-mode product through the points) against the points' forward Jacobian."""
    from scipy.spatial.transform import Rotation

    from flapjax.hover import body_poses

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])

    q, qd = _random_states(jax.random.PRNGKey(7), 3)
    beta = jnp.array([0.7, 2.1])
    N = P.n_segments
    r = (np.arange(N) + 0.5) / N * P.wing_length
    for i in range(3):
        qi = np.asarray(q[i])
        R = Rotation.from_euler("ZYX", qi[[5, 4, 3]]).as_matrix()
        c, Rs = body_poses(P, q[i])
        np.testing.assert_allclose(Rs[0], R, rtol=0, atol=1e-15)
        pts, e_s, e_c, e_n = segment_geometry(P, q[i], beta)
        for w, (phi, sgn) in enumerate(((-qi[6], 1.0), (qi[7], -1.0))):
            Rw = R @ rz(phi)
            hinge = R @ np.array([0.0, sgn * P.hinge_offset, P.hinge_height])
            np.testing.assert_allclose(Rs[1 + w], Rw, rtol=0, atol=1e-15)
            np.testing.assert_allclose(c[1 + w], qi[:3] + hinge + Rw @ [0.0, sgn * P.wing_length / 2, 0.0], rtol=0, atol=1e-15)
            chord = np.array([-np.cos(beta[w]), 0.0, -np.sin(beta[w])])
            local = r[:, None] * np.array([0.0, sgn, 0.0]) + 0.25 * P.wing_chord * chord
            np.testing.assert_allclose(pts[w], qi[:3] + hinge + local @ Rw.T, rtol=0, atol=1e-15)
            np.testing.assert_allclose(e_s[w], Rw @ [0.0, sgn, 0.0], rtol=0, atol=1e-15)
            np.testing.assert_allclose(e_c[w], Rw @ chord, rtol=0, atol=1e-15)
        _, f = blade_element(P, q[i], qd[i], beta, jnp.zeros(2))
        J = jax.jacfwd(lambda a: segment_geometry(P, a, beta)[0])(q[i])  # [2, N, 3, 8]
        np.testing.assert_allclose(generalized_aero(P, q[i], qd[i], beta, jnp.zeros(2))["Q"],
                                   np.einsum("wnim,wni->m", J, f), rtol=1e-12, atol=1e-15)
