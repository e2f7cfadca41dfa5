"""Every exposed gradient against central finite differences (rel. 1e-4).

Metrics: mean lift, efficiency and amplitude; variables: K_s, N_g, R_w, c̄, V;
paths: the analytic theory and the simulated nonlinear model, with the drive
frequency locked to ω_n (so it moves with the design) or fixed.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flapjax.design import DesignVariables, evaluate
from flapjax.actuator import SimOptions

from zd_fixtures import table1, wing

NAMES = ["stiffness_N_m_rad", "gear_ratio", "span_m", "chord_m", "amplitude"]
METRICS = ["lift_mean_N", "efficiency", "amplitude_rad"]


def _x0(i):
    p = table1()
    return DesignVariables.from_base(wing(i), p.actuator, p.amplitude)


def _check(fun, x0, rel=1e-4):
    """fun: DesignVariables -> (3,) metrics. Reverse-mode Jacobian against central differences."""
    jac = jax.jit(jax.jacrev(fun))(x0)
    f = jax.jit(fun)
    f0 = np.asarray(f(x0))
    worst = 0.0
    for name in NAMES:
        v = float(getattr(x0, name))
        h = 1e-5 * v
        xp = eqx.tree_at(lambda x: getattr(x, name), x0, jnp.asarray(v + h))
        xm = eqx.tree_at(lambda x: getattr(x, name), x0, jnp.asarray(v - h))
        fd = (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * h)
        g = np.asarray(getattr(jac, name))
        scale = np.maximum(np.abs(fd), 1e-3 * np.abs(f0) / v)  # guard a vanishing derivative
        err = np.abs(g - fd) / scale
        worst = max(worst, float(err.max()))
        assert np.all(err <= rel), (name, g, fd)
    return worst


def _metrics(**kw):
    p = table1()

    def fun(x, i):
        m = evaluate(x, wing(i), p.actuator, p.aero, **kw)
        return jnp.stack([getattr(m, k) for k in METRICS])

    return fun


@pytest.mark.parametrize("fhz", [None, 30.0])
def test_analytic_gradients(fhz):
    fun = _metrics(frequency_hz=fhz)
    _check(lambda x: fun(x, 3), _x0(3))


@pytest.mark.parametrize(
    "fhz,opts",
    [
        (None, SimOptions()),  # harmonic balance, implicit adjoint (the default)
        pytest.param(26.0, SimOptions(), marks=pytest.mark.slow),
        pytest.param(None, SimOptions(method="transient", cycles=12), marks=pytest.mark.slow),  # diffrax, checkpointed reverse mode
    ],
    ids=["harmonic-locked", "harmonic-26Hz", "transient-locked"],
)
def test_simulated_gradients(fhz, opts):
    fun = _metrics(frequency_hz=fhz, method="simulated", opts=opts)
    _check(lambda x: fun(x, 6), _x0(6))


@pytest.mark.slow
def test_simulated_and_analytic_gradients_agree_at_natural_frequency():
    # Physics cross-check: at ω_n both paths give nearly the same sensitivities of lift.
    x0 = _x0(0)
    ga = jax.grad(lambda x: _metrics()(x, 0)[0])(x0)
    gs = jax.grad(lambda x: _metrics(method="simulated")(x, 0)[0])(x0)
    assert float(gs.amplitude) == pytest.approx(float(ga.amplitude), rel=0.05)
    # Eq. (38): A_n ω_n, hence the lift at ω_n, does not depend on K_s at all; the nonlinear
    # model agrees to a small elasticity (d ln F / d ln K_s).
    lift = float(_metrics()(x0, 0)[0])
    k = float(x0.stiffness_N_m_rad)
    assert abs(float(ga.stiffness_N_m_rad)) * k / lift < 1e-12
    assert abs(float(gs.stiffness_N_m_rad)) * k / lift < 0.01


def test_gradient_of_summed_lift_over_a_batched_sweep():
    """Issue-3 style: d(Σ_wings Σ_freqs lift)/d(every wing's K_s, N_g, R_w, c̄), FD to 1e-5."""
    p = table1()
    idx = np.array([0, 4, 9])
    wings = jax.tree.map(lambda a: a[idx], p.wings)
    f = jnp.array([20.0, 26.5, 33.0, 41.0])
    x0 = jax.vmap(lambda w: DesignVariables.from_base(w, p.actuator, p.amplitude))(wings)

    def total(x):
        one = lambda x_, w_: jax.vmap(lambda f_: evaluate(x_, w_, p.actuator, p.aero, frequency_hz=f_, method="simulated").lift_mean_N)(f)
        return jnp.sum(jax.vmap(one)(x, wings))

    g = jax.jit(jax.grad(total))(x0)
    F = jax.jit(total)
    for name in NAMES[:4]:
        for i in range(3):
            v = getattr(x0, name)
            h = 1e-5 * float(v[i])
            fp = F(eqx.tree_at(lambda x: getattr(x, name), x0, v.at[i].add(h)))
            fm = F(eqx.tree_at(lambda x: getattr(x, name), x0, v.at[i].add(-h)))
            fd = (float(fp) - float(fm)) / (2 * h)
            assert float(getattr(g, name)[i]) == pytest.approx(fd, rel=1e-5), (name, i)
