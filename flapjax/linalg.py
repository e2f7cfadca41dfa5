"""Small dense linear algebra shared by the solvers, the implicit derivative of their roots, and the one
switch for XLA:CPU's LAPACK wedge.

**Solver trouble inside a program is a NaN, never an exception.** :class:`ImplicitAdjoint` is
optimistix's adjoint of the same name without lineax's checked solves: a singular or non-finite
implicit derivative gives NaN tangents (which every flapjax status test catches) instead of an equinox
runtime error raised through a host callback (which would also keep the program out of the compilation
cache). Every forward solve passes ``throw=False``. So flapjax sets no ``EQX_ON_ERROR`` and leaves
equinox's mode to its user.

**The wedge.** On the CPU, jaxlib runs a *batched* LAPACK kernel (LU, QR, SVD, eig, eigh, ...: what a
``jnp.linalg`` call becomes under ``vmap``) by splitting the batch over XLA's intra-op thread pool
(``ParallelBatchMap``) whenever the batch is worth more than about 2e5 flop, and the pool worker that
issued the kernel blocks until every piece is done. When every worker of the pool issues such a kernel
at once (two host devices, ``--xla_force_host_platform_device_count=2``, each running its shard of a
vmapped batch; or independent kernels scheduled side by side in one program), no worker is left to run
the pieces: every thread waits, the result is never ready, and the process hangs with its CPU idle. A
2-core machine has a 2-thread pool, so two concurrent kernels suffice. ``--xla_cpu_multi_thread_eigen=false``
does not help (jaxlib 0.10.2); a batch run one matrix at a time never waits. Reproducer, with native
stacks of the wedged threads: ``experiments/xla_cpu_lapack_hang.py``.

**The switch.** :func:`batched_lapack` says whether flapjax lets LAPACK kernels batch inside its
vmapped programs. It is off on the CPU (the workaround: plain-jnp elimination, :func:`gauss_solve`,
or one element after another, :func:`one_at_a_time`, :func:`mapped`) and on elsewhere;
``FLAPJAX_BATCHED_LAPACK=1`` (or ``0``) decides instead, read when a program is traced. Every solver
that runs LAPACK inside a batch asks it: the harmonic balance's Newton solves (:func:`linear_solve`),
the optimiser's starts and KKT polish (:mod:`flapjax.optimize`), the vehicle sweep.
"""

from __future__ import annotations

import functools
import os

import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import optimistix as optx

__all__ = ["ENV_BATCHED_LAPACK", "batched_lapack", "one_at_a_time", "mapped", "lu_factor", "lu_solve",
           "gauss_solve", "linear_solve", "ImplicitAdjoint"]

ENV_BATCHED_LAPACK = "FLAPJAX_BATCHED_LAPACK"
"""Environment variable: ``1`` lets LAPACK kernels batch inside vmapped programs (fast, but it can wedge
XLA:CPU, see the module docstring), ``0`` keeps them one matrix at a time; unset: off on the CPU only."""


def batched_lapack() -> bool:
    """Whether LAPACK kernels may run batched inside flapjax's vmapped programs (the module docstring).

    ``FLAPJAX_BATCHED_LAPACK`` (``1``/``0``) if set, else ``True`` off the CPU and ``False`` on it.
    Read at trace time (it is part of what a traced program is; the default backend's platform is
    looked up, which initialises JAX's backend on first use).

    Raises:
        ValueError: ``FLAPJAX_BATCHED_LAPACK`` is set to something other than 0/1/true/false/on/off.
    """
    raw = os.environ.get(ENV_BATCHED_LAPACK, "").strip().lower()
    if raw in ("1", "true", "on", "yes"):
        return True
    if raw in ("0", "false", "off", "no"):
        return False
    if raw:
        raise ValueError(f"{ENV_BATCHED_LAPACK}={raw!r}: expected 1 or 0")
    return jax.default_backend() != "cpu"


def one_at_a_time(fn):
    """``fn`` whose batches (under ``vmap``) run one element after another (``lax.map``) unless
    :func:`batched_lapack`: the LAPACK kernels inside then see one matrix per call and never wait on
    the thread pool. Not differentiable in reverse mode when off (``jax.custom_batching.sequential_vmap``):
    for solver steps outside any derivative (the KKT polish), not for code under ``grad``."""
    seq = jax.custom_batching.sequential_vmap(fn)

    def wrapped(*args):
        return fn(*args) if batched_lapack() else seq(*args)

    return wrapped


def mapped(fn, xs):
    """``jax.vmap(fn)(xs)`` if :func:`batched_lapack`, else ``jax.lax.map(fn, xs)`` (one element after
    another; differentiable either way)."""
    return jax.vmap(fn)(xs) if batched_lapack() else jax.lax.map(fn, xs)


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
    """Solve A x = b by Gaussian elimination with partial pivoting, in plain jnp ops: no LAPACK kernel,
    so nothing for a vmapped batch to wedge (the module docstring); vectorised and differentiable."""
    return lu_solve(*lu_factor(A), b)


def linear_solve(A, b, lapack: bool = True):
    """``jnp.linalg.solve`` (LAPACK) if ``lapack`` and either :func:`batched_lapack` or one device, else
    :func:`gauss_solve`. On one device a Newton loop that issues one batched solve at a time leaves the
    pool's other workers free to run its pieces; two devices issue two at once (the module docstring)."""
    use = lapack and (batched_lapack() or jax.device_count() == 1)
    return jnp.linalg.solve(A, b) if use else gauss_solve(A, b)


# ---------------------------------------------------------------------------- the implicit derivative


class ImplicitAdjoint(optx.AbstractAdjoint):
    """``optimistix.ImplicitAdjoint`` whose derivative never raises.

    The derivative of a root ``y(θ)`` of ``f(y, θ) = 0`` (or of a minimiser, where ``f`` is the
    gradient) by the implicit function theorem, ``dy = -(∂f/∂y)⁻¹ (∂f/∂θ) dθ``, never by unrolling
    the solver: forward mode by the rule below, reverse mode by JAX's transposition of it, higher
    orders by applying it again. optimistix's adjoint solves the tangent system with lineax, whose
    tangent and transposed solves always check their result with ``equinox.error_if``; under
    equinox's default error mode (``EQX_ON_ERROR=raise``) every differentiated program then holds a
    host callback and a singular ``∂f/∂y`` raises. This one forms ``∂f/∂y`` (``jax.jacfwd``, as
    lineax's LU does) and solves it with :func:`linear_solve`: a singular or non-finite system gives
    NaN tangents, whatever ``EQX_ON_ERROR`` says, and the program holds no callback. The residual
    (the solver's auxiliary state) carries no derivative. For square systems (root finds, and
    minimisers through their gradient): what optimistix's default ``AutoLinearSolver(well_posed=None)``
    solves with LU.
    """

    def apply(self, primal_fn, rewrite_fn, inputs, tags):
        """optimistix's adjoint interface: ``primal_fn(inputs) -> (root, residual)`` with the derivative of
        the root by the rule above, ``rewrite_fn(root, residual, inputs)`` the function whose zero it is
        (``tags``, lineax's structure hints, are not needed by a dense solve)."""
        del tags
        inputs = inputs + (functools.partial(eqxi.while_loop, kind="lax"),)
        return _implicit_solution(primal_fn, rewrite_fn, inputs)


def _implicit_solution(fn_primal, fn_rewrite, inputs):
    root, residual = _implicit(fn_primal, fn_rewrite, inputs)
    return root, jax.tree.map(jax.lax.stop_gradient, residual)


@eqx.filter_custom_jvp
def _implicit(fn_primal, fn_rewrite, inputs):
    del fn_rewrite
    return jax.tree.map(jnp.asarray, fn_primal(inputs))


@_implicit.def_jvp
def _implicit_jvp(primals, tangents):
    fn_primal, fn_rewrite, inputs = primals
    t_inputs = tangents[2]
    no_tangent = jax.tree.map(lambda t: t is None, t_inputs, is_leaf=lambda t: t is None)
    nondiff, diff = eqx.partition(inputs, no_tangent, is_leaf=lambda t: t is None)
    # the primal through the same rule again: higher derivatives see the root's dependence too
    root, residual = _implicit_solution(fn_primal, fn_rewrite, inputs)
    flat_root, unravel = jax.flatten_util.ravel_pytree(root)

    def f_of_root(y):
        return jax.flatten_util.ravel_pytree(fn_rewrite(unravel(y), residual, inputs))[0]

    def f_of_diff(d):
        return jax.flatten_util.ravel_pytree(fn_rewrite(root, residual, eqx.combine(d, nondiff)))[0]

    _, rhs = jax.jvp(f_of_diff, (diff,), (t_inputs,))
    t_root = unravel(-linear_solve(jax.jacfwd(f_of_root)(flat_root), rhs))
    return (root, residual), (t_root, jax.tree.map(_zero_tangent, residual))


def _zero_tangent(x):
    x = jnp.asarray(x)
    return jnp.zeros_like(x) if jnp.issubdtype(x.dtype, jnp.inexact) else np.zeros(x.shape, jax.dtypes.float0)
