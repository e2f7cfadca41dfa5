"""Every exposed gradient against central finite differences (rel. 1e-4).

Metrics: mean lift, efficiency and amplitude of an :class:`~flapjax.design.ActuatorBench`;
variables: K_s, N_g, R_w, c̄, V by their config paths; paths: the analytic theory
(:func:`~flapjax.design.bench_metrics`, eq. (31)), the harmonic balance of eq. (11) (``bench_metrics``)
and the diffrax transient of eq. (11) (:func:`~flapjax.actuator.simulate` on the bench's lumped system),
with the drive frequency locked to ω_n (so it moves with the design) or fixed.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flapjax.actuator import SimOptions, lump, natural_frequency, simulate
from flapjax.design import ActuatorBench, bench_metrics, get_values, set_values

from zd_fixtures import table1, wing

PATHS = ("actuator.spring.stiffness", "actuator.gear.ratio", "wings.span", "wings.chord", "drive.amplitude")
K_S, V = 0, 4  # positions of K_s and the drive amplitude in PATHS
METRICS = ["lift_mean_N", "efficiency", "amplitude_rad"]


def _bench(i, fhz=None):
    p = table1()
    return ActuatorBench(wing(i), p.actuator, p.aero, p.amplitude, 30.0 if fhz is None else fhz, lock_frequency=fhz is None)


def _x0(i):
    return get_values(_bench(i), PATHS)


def _check(fun, x0, rel=1e-4):
    """fun: (5,) SI values of PATHS -> (3,) metrics. Reverse-mode Jacobian against central differences."""
    jac = np.asarray(jax.jit(jax.jacrev(fun))(x0))
    f = jax.jit(fun)
    f0 = np.asarray(f(x0))
    worst = 0.0
    for j, name in enumerate(PATHS):
        v = float(x0[j])
        h = 1e-5 * v
        fd = (np.asarray(f(x0.at[j].add(h))) - np.asarray(f(x0.at[j].add(-h)))) / (2 * h)
        g = jac[:, j]
        scale = np.maximum(np.abs(fd), 1e-3 * np.abs(f0) / v)  # guard a vanishing derivative
        err = np.abs(g - fd) / scale
        worst = max(worst, float(err.max()))
        assert np.all(err <= rel), (name, g, fd)
    return worst


def _metrics(fhz=None, method="analytic", opts=None):
    """(x, i) -> the METRICS of wing i's bench with PATHS at x: ``bench_metrics(method)``, or with ``opts``
    the steady state of eq. (11) by :func:`~flapjax.actuator.simulate` on the bench's lumped system."""

    def fun(x, i):
        v = set_values(_bench(i, fhz), PATHS, x)
        if opts is None:
            m = bench_metrics(v, method)
        else:
            s = lump(v.summary_wing(), v.actuator, v.aero)
            Omega = natural_frequency(s) if v.lock_frequency else 2 * jnp.pi * v.frequency_hz
            m = simulate(s, v.drive_amplitude, Omega, opts)
        return jnp.stack([getattr(m, k) for k in METRICS])

    return fun


@pytest.mark.parametrize("fhz", [None, 30.0])
def test_analytic_gradients(fhz):
    fun = _metrics(fhz)
    _check(lambda x: fun(x, 3), _x0(3))


@pytest.mark.parametrize(
    "fhz,method,opts",
    [
        (None, "harmonic", None),  # harmonic balance, implicit adjoint (the default)
        pytest.param(26.0, "harmonic", None, marks=pytest.mark.slow),
        pytest.param(None, None, SimOptions(method="transient", cycles=12), marks=pytest.mark.slow),  # diffrax, checkpointed reverse mode
    ],
    ids=["harmonic-locked", "harmonic-26Hz", "transient-locked"],
)
def test_simulated_gradients(fhz, method, opts):
    fun = _metrics(fhz, method, opts)
    _check(lambda x: fun(x, 6), _x0(6))


@pytest.mark.study  # (25 s: the plain run's budget; the gradients themselves are checked above)
def test_simulated_and_analytic_gradients_agree_at_natural_frequency():
    # Physics cross-check: at ω_n both paths give nearly the same sensitivities of lift.
    x0 = _x0(0)
    ga = jax.grad(lambda x: _metrics()(x, 0)[0])(x0)
    gs = jax.grad(lambda x: _metrics(method="harmonic")(x, 0)[0])(x0)
    assert float(gs[V]) == pytest.approx(float(ga[V]), rel=0.05)
    # Eq. (38): A_n ω_n, hence the lift at ω_n, does not depend on K_s at all; the nonlinear
    # model agrees to a small elasticity (d ln F / d ln K_s).
    lift = float(_metrics()(x0, 0)[0])
    k = float(x0[K_S])
    assert abs(float(ga[K_S])) * k / lift < 1e-12
    assert abs(float(gs[K_S])) * k / lift < 0.01


def test_gradient_of_summed_lift_over_a_batched_sweep():
    """d(Σ_wings Σ_freqs lift)/d(every wing's K_s, N_g, R_w, c̄), FD to 1e-5."""
    p = table1()
    idx = np.array([0, 4, 9])
    wings = jax.tree.map(lambda a: a[idx], p.wings)
    f = jnp.array([20.0, 26.5, 33.0, 41.0])
    paths = PATHS[:4] + ("drive.frequency",)
    bench = lambda w: ActuatorBench(w, p.actuator, p.aero, p.amplitude, lock_frequency=False)  # noqa: E731
    x0 = jax.vmap(lambda w: get_values(bench(w), PATHS[:4]))(wings)  # (wings, 4)

    def total(x):
        one = lambda x_, w_: jax.vmap(lambda f_: bench_metrics(set_values(bench(w_), paths, jnp.append(x_, f_))).lift_mean_N)(f)  # noqa: E731
        return jnp.sum(jax.vmap(one)(x, wings))

    g = jax.jit(jax.grad(total))(x0)
    F = jax.jit(total)
    for j, name in enumerate(PATHS[:4]):
        for i in range(3):
            h = 1e-5 * float(x0[i, j])
            fp = F(x0.at[i, j].add(h))
            fm = F(x0.at[i, j].add(-h))
            fd = (float(fp) - float(fm)) / (2 * h)
            assert float(g[i, j]) == pytest.approx(fd, rel=1e-5), (name, i)
