"""The damped KKT polish's active-set options (issue 36): the least-squares multiplier estimate against NumPy's
least squares on the free rows, and the option checks. The four-bar co-design, which needs them (the margins, the
multipliers and the segment to the last full Newton point cut at the box), runs end to end in
``tests/design/test_vehicle_weight_redesign.py`` (study lane)."""

import jax.numpy as jnp
import numpy as np
import pytest

import flapjax  # noqa: F401  (float64)
from flapjax.optimize import SolverOptions
from flapjax.optimize._kkt import least_squares_multipliers


def test_least_squares_multipliers_fit_the_free_rows_of_the_active_constraints():
    rng = np.random.default_rng(0)
    n, nc = 7, 4
    G = rng.normal(size=(1 + nc, n))
    at_lo = np.array([1, 0, 0, 0, 0, 0, 0], bool)
    at_hi = np.array([0, 0, 0, 0, 0, 1, 0], bool)
    active = np.array([1, 0, 1, 0], bool)
    mu = np.asarray(least_squares_multipliers(jnp.asarray(G), (jnp.asarray(at_lo), jnp.asarray(at_hi),
                                                                 jnp.asarray(active))))
    free = ~(at_lo | at_hi)
    ref = np.linalg.lstsq(G[1:][active][:, free].T, -G[0][free], rcond=None)[0]
    np.testing.assert_allclose(mu[active], ref, rtol=1e-10, atol=1e-12)
    assert np.all(mu[~active] == 0.0)
    # consistent data: the estimate is exact (the gradient a combination of the active constraints' on the free rows)
    G2 = G.copy()
    G2[0] = -(2.0 * G[1] - 0.5 * G[3]) + np.where(free, 0.0, 3.0)
    mu2 = np.asarray(least_squares_multipliers(jnp.asarray(G2), (jnp.asarray(at_lo), jnp.asarray(at_hi),
                                                                   jnp.asarray(active))))
    np.testing.assert_allclose(mu2, [2.0, 0.0, -0.5, 0.0], atol=1e-12)


def test_polish_options_defaults_and_checks():
    o = SolverOptions()
    assert (o.polish_active, o.polish_bound_active, o.polish_multipliers) == (5e-2, 1e-2, "given")
    assert SolverOptions(polish_multipliers="least_squares").polish_multipliers == "least_squares"
    with pytest.raises(ValueError) as e:
        SolverOptions(polish_multipliers="lsq")
    msg = str(e.value)
    assert "\n" not in msg and "SolverOptions.polish_multipliers" in msg and "'least_squares'" in msg, msg
