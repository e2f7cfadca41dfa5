"""Hover: Poincare map against scipy, Jacobians against finite differences, on a small model (4 blade
elements: the same equations as the paper's 10, at less cost, so that these reference checks sit in the fast
lane). The limit cycle and its Floquet multipliers are checked through `flapjax hover`
(tests/hover/test_hover_cli.py); the warm timing of the map with its Jacobian is `flapjax bench`'s."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flapjax  # noqa: F401
from flapjax.hover import (
    HoverParams,
    cycle_means,
    evaluate,
    poincare_jacobians,
    poincare_map,
    state_scale,
    subintervals,
)

P = HoverParams(n_segments=4)
T0 = 0.0547
U_ASYM = jnp.array([0.27, 0.23, 0.26, 0.24, 0.255, 0.245]) * T0
X_ASYM = jnp.array([0.001, -0.002, 0.003, 0.05, -0.04, 0.03, 0.10, -0.05, 0.02, 0.5, -0.3, 0.4])


def _scipy_wingbeat(p, x, u):
    """Reference: scipy DOP853 (rtol 1e-12) on each sub-interval of the same equations."""
    bounds, pieces = subintervals(u)
    f = jax.jit(lambda t, y, pc: jnp.concatenate([y[6:12], evaluate(p, t, y, pc, u)["qdd_body"]]))
    y = np.asarray(x, dtype=float)
    for k in range(6):
        a, b = float(bounds[k]), float(bounds[k + 1])
        if b <= a:
            continue
        pc = pieces[k]
        sol = solve_ivp(lambda t, y_: np.asarray(f(t, y_, pc)), (a, b), y, method="DOP853", rtol=1e-11,
                        atol=1e-13)
        assert sol.success
        y = sol.y[:, -1]
    return y


def test_poincare_map_matches_scipy():
    y, st = poincare_map(P, X_ASYM, U_ASYM)
    assert int(st) == 0
    ref = _scipy_wingbeat(P, X_ASYM, U_ASYM)
    err = float(jnp.max(jnp.abs((y - ref) / state_scale(P, U_ASYM))))
    print(f"P vs scipy DOP853: {err:.2e} (scaled)")
    assert err < 1e-6, err  # 12 warped Tsit5 steps per sub-interval
    assert float(jnp.max(jnp.abs((y - X_ASYM) / state_scale(P, U_ASYM)))) > 1e-2  # it moved


def _fd_jacobians(x, u):
    f = lambda x_, u_: np.asarray(poincare_map(P, x_, u_)[0])
    sc = np.asarray(state_scale(P, u))
    A = np.stack([(f(x.at[i].add(1e-6 * sc[i]), u) - f(x.at[i].add(-1e-6 * sc[i]), u)) / (2e-6 * sc[i])
                  for i in range(12)], axis=1)
    h = 1e-7 * float(jnp.sum(u[:4]))
    B = np.stack([(f(x, u.at[i].add(h)) - f(x, u.at[i].add(-h))) / (2 * h) for i in range(6)], axis=1)
    return A, B


def _rel(J, Jfd):
    """Largest column-wise error relative to that column's largest entry."""
    return float(np.max(np.max(np.abs(J - Jfd), axis=0) / np.max(np.abs(Jfd), axis=0)))


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
def test_jacobians_match_central_differences():
    y, A, B, st = poincare_jacobians(P, X_ASYM, U_ASYM)
    assert int(st) == 0 and A.shape == (12, 12) and B.shape == (12, 6)
    np.testing.assert_allclose(y, poincare_map(P, X_ASYM, U_ASYM)[0], rtol=1e-13, atol=1e-15)
    Afd, Bfd = _fd_jacobians(X_ASYM, U_ASYM)
    print(f"generic: A {_rel(np.asarray(A), Afd):.1e}  B {_rel(np.asarray(B), Bfd):.1e}")
    assert _rel(np.asarray(A), Afd) < 1e-5
    assert _rel(np.asarray(B), Bfd) < 1e-5
    # symmetric kinematics (tied kinks t_R1 = t_L1, t_R3 = t_L3), near the hover cycle
    xs = jnp.zeros(12).at[4].set(-3.2e-3).at[6].set(0.113).at[8].set(-5.7e-4).at[10].set(-0.335)
    us = jnp.full(6, T0 / 4)
    _, As, Bs, _ = poincare_jacobians(P, xs, us)
    Afd, Bfd = _fd_jacobians(xs, us)
    print(f"tie: A {_rel(np.asarray(As), Afd):.1e}  B {_rel(np.asarray(Bs), Bfd):.1e}")
    assert _rel(np.asarray(As), Afd) < 1e-5
    assert _rel(np.asarray(Bs), Bfd) < 1e-5
    # neutral coordinates: x, y, z columns are exact unit vectors
    np.testing.assert_allclose(np.asarray(A)[:, :3], np.eye(12)[:, :3], atol=1e-12)


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
def test_work_energy_theorem():
    """Motor work + aerodynamic work = change of mechanical energy over one wingbeat."""
    from flapjax.hover import kinetic_energy, potential_energy

    cm = cycle_means(P, X_ASYM, U_ASYM)
    phi0 = float(P.stroke_amplitude)

    def energy(x):
        q = jnp.concatenate([x[:6], jnp.array([-phi0, -phi0])])
        qd = jnp.concatenate([x[6:], jnp.zeros(2)])  # wings at rest at the start of a downstroke
        return kinetic_energy(P, q, qd) + potential_energy(P, q)

    dE = float(energy(cm["x_next"]) - energy(X_ASYM))
    W = float(cm["work_J"])
    assert W > 0 and float(cm["aero_work_J"]) < 0
    assert abs(W + float(cm["aero_work_J"]) - dE) < 1e-7 * W


def test_no_retrace_across_values():
    from flapjax.hover._poincare import _wingbeat_counted

    poincare_map(P, X_ASYM, U_ASYM)
    n = eqx.debug.get_num_traces(_wingbeat_counted)
    for s in (1.0, 1.01, 0.99):
        poincare_map(P, X_ASYM * s, U_ASYM * s)
        cycle_means(P, X_ASYM * s, U_ASYM * s)
        poincare_map(HoverParams(n_segments=P.n_segments, body_mass=8.8e-3), X_ASYM, U_ASYM)  # new values, same structure
        poincare_map(P, jnp.full(12, 1e-3 * s), jnp.full(6, T0 / 4 * s))  # weakly typed inputs
    assert eqx.debug.get_num_traces(_wingbeat_counted) == n

