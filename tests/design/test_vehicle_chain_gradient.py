"""The vehicle co-design's hover chain (flapjax.design._vehicle_chain): its derivatives on a small model.

The chain solves each design's hovering cycle by Newton on the host over one compiled wingbeat, and hands
back the implicit-function-theorem derivative of everything at the root through a ``jax.custom_jvp``
(and the second derivatives of the Jacobians A, B through a second program). Checked here, on a small model
(2 blade elements, 24 steps per period) so that it runs in the fast lane:

- its value of the cycle's power equals that of the periodic-orbit core's in-graph solve
  (:func:`flapjax.vehicle.hover_power`, optimistix Newton), an independent solver of the same equations;
- its derivatives of the power, the stroke samples and A, B in the spring stiffness and the gear ratio
  equal central differences of the in-graph solve (power) and of re-solved chain values (A, B, stroke).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flapjax  # noqa: F401  (float64)
from flapjax import hover
from flapjax import vehicle as vh
from flapjax.design import vehicle_design_problem
from flapjax.design._vehicle_chain import _hover_chain

STEPS = 24


@pytest.fixture(scope="module")
def small():
    p = vh.VehicleParams(body=hover.HoverParams(n_segments=2), drive=vh.Drive(spring_N_m_rad=5.83e-3))
    lc = vh.find_vehicle_limit_cycle(p, jnp.array([6.0, 0.0, 0.5] * 2), 1 / 18.0, steps=STEPS, settle=10,
                                     voltage_max=8.0, samples=16)
    assert lc.status == 0 and lc.periodicity_residual <= 1e-9, lc.status
    limits = {"spectral_radius": 0.95, "stroke": 1.4, "voltage": 8.0, "current": 1.0}
    prob = vehicle_design_problem(p, (lc.y_star, lc.u_star, lc.period_s), steps=STEPS, samples=16, limits=limits,
                                  variables={"spring.stiffness": (3e-3, 9e-3), "gear.ratio": (6.0, 14.0)})
    return p, lc, prob


def _with(p, Ks, Ng):
    d = dataclasses.replace(p.drive, spring_N_m_rad=jnp.full(2, Ks),
                            gear=dataclasses.replace(p.drive.gear, ratio=jnp.full(2, Ng)))
    return dataclasses.replace(p, drive=d)


@pytest.mark.slow
def test_chain_power_and_its_gradient_match_the_in_graph_solve(small):
    p, lc, prob = small
    s = prob.setup
    xp0 = jnp.asarray([float(p.drive.spring_N_m_rad[0]), float(p.drive.gear.ratio[0])])
    fixed = prob.fixed()
    chain = lambda xp: _hover_chain(s, xp, fixed)  # noqa: E731

    def core_power(Ks, Ng):  # the periodic-orbit core's solve (optimistix Newton), not the host Newton
        return float(vh.hover_power(_with(p, Ks, Ng), lc.y_star, lc.u_star, lc.period_s, steps=STEPS)[0])

    out = chain(xp0)
    assert int(out["status"]) == 0
    assert float(out["power"]) == pytest.approx(core_power(*map(float, xp0)), rel=1e-9)

    J = jax.jacfwd(chain)(xp0)
    rel = (1e-4, 1e-4)
    for j in range(2):
        h = rel[j] * float(xp0[j])
        lo, hi = [float(v) for v in xp0], [float(v) for v in xp0]
        lo[j] -= h
        hi[j] += h
        fd_power = (core_power(*hi) - core_power(*lo)) / (2 * h)
        np.testing.assert_allclose(float(J["power"][j]), fd_power, rtol=1e-5)
        o_hi, o_lo = chain(jnp.asarray(hi)), chain(jnp.asarray(lo))
        for key in ("A", "B", "phi"):
            fd = (np.asarray(o_hi[key]) - np.asarray(o_lo[key])) / (2 * h)
            scale = max(np.max(np.abs(fd)), 1e-12)
            np.testing.assert_allclose(np.asarray(J[key][..., j]), fd, atol=1e-5 * scale, err_msg=key)
