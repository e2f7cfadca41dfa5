"""Small dense linear algebra in plain jnp ops, shared by the solvers.

LAPACK's ``getrf`` inside large vmapped loops has deadlocked XLA:CPU (with forced
host devices, and inside the design optimiser's nested loops on one device), so the
solvers that run there use this elimination instead.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["lu_factor", "lu_solve", "gauss_solve", "linear_solve"]


def lu_factor(A):
    """LU factorisation with partial pivoting in plain jnp ops: (packed L\\U, row permutation)."""
    n = A.shape[0]
    rows = jnp.arange(n)

    def eliminate(k, carry):
        M, perm = carry
        p = jnp.argmax(jnp.where(rows >= k, jnp.abs(M[:, k]), -1.0))
        M = M.at[k].set(M[p]).at[p].set(M[k])
        perm = perm.at[k].set(perm[p]).at[p].set(perm[k])
        f = jnp.where(rows > k, M[:, k] / M[k, k], 0.0)
        cols = jnp.arange(n) > k
        M = M - f[:, None] * jnp.where(cols, M[k], 0.0)[None, :]
        return M.at[:, k].set(jnp.where(rows > k, f, M[:, k])), perm

    return jax.lax.fori_loop(0, n, eliminate, (A, rows))


def lu_solve(LU, perm, b):
    """Solve with a :func:`lu_factor` factorisation; linear in ``b`` (so it transposes for reverse mode)."""
    n = LU.shape[0]
    rows = jnp.arange(n)
    y = jax.lax.fori_loop(0, n, lambda k, y: y - jnp.where(rows > k, LU[:, k], 0.0) * y[k], b[perm])

    def substitute(i, x):
        k = n - 1 - i
        return x.at[k].set((y[k] - jnp.dot(jnp.where(rows > k, LU[k], 0.0), x)) / LU[k, k])

    return jax.lax.fori_loop(0, n, substitute, jnp.zeros_like(y))


def gauss_solve(A, b):
    """Solve A x = b by Gaussian elimination with partial pivoting, in plain jnp ops.

    Used instead of LAPACK when a batch is split over several devices (LAPACK's getrf
    inside the Newton loop deadlocked XLA:CPU with forced host devices) and inside the
    design optimiser's nested loops (same deadlock on one device).
    """
    return lu_solve(*lu_factor(A), b)


def linear_solve(A, b, lapack: bool = True):
    """``jnp.linalg.solve`` on one device, else :func:`gauss_solve` (see :func:`gauss_solve`)."""
    return jnp.linalg.solve(A, b) if (lapack and jax.device_count() == 1) else gauss_solve(A, b)
