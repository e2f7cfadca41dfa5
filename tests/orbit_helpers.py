"""A linear wingbeat map for the periodic-orbit core's tests (its closed loop is a known recursion)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from flapjax import orbit


class LinearMap(orbit.AbstractWingbeatMap):
    """y_{k+1} = A y_k + B (v_k - v*), inputs within [lo, hi] x v* (v* = 1), the period the sum of v."""

    A: jax.Array
    B: jax.Array
    lo: float = eqx.field(static=True, default=0.0)
    hi: float = eqx.field(static=True, default=np.inf)

    @property
    def n_states(self):
        return self.A.shape[0]

    def state_scale(self, c):
        return jnp.ones(self.n_states)

    def flow(self, y, segment, c):
        return self.A @ y + self.B @ (c - 1.0), jnp.int32(0)

    def step(self, y, v):
        return self.A @ y + self.B @ (v - 1.0), jnp.int32(0)

    def clip(self, v, v_star):
        c = jnp.clip(v, self.lo * v_star, self.hi * v_star)
        return c, jnp.any(c != v)

    def period(self, v):
        return jnp.sum(v)


def _system(n=4, m=3, seed=3):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 0.5 + np.diag(np.linspace(1.2, 0.3, n))
    B = rng.normal(size=(n, m))
    assert np.max(np.abs(np.linalg.eigvals(A))) > 1.0
    return A, B
