"""Discrete LQR in JAX: a differentiable DARE solver and a smooth spectral radius.

Standalone (no hover model): used for the per-wingbeat LQR of Vejdani et al. 2022,
Sec. 5.2 (eq. (5)): ``S = Ric(A, B, Q, R)`` solves the discrete algebraic Riccati equation

    S = A^T S A - A^T S B (R + B^T S B)^{-1} B^T S A + Q,

and ``K = (R + B^T S B)^{-1} B^T S A`` is the gain of ``u_k = -K x_k`` (the paper writes
``K`` with the minus sign folded in). The closed loop is ``A - B K``.

Forward solve: structured doubling algorithm (SDA; Chu, Fan, Lin, Wang 2004), quadratic
convergence for stabilisable/detectable data. Derivatives: implicit function theorem on
the Riccati residual (``jax.custom_jvp``; reverse mode by transposition), never by
unrolling the iterations. Every result carries a :class:`flapjax.status.Status`.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .._x64 import require_x64
from ..status import Status

__all__ = ["LQRResult", "dare", "dlqr", "riccati_residual", "stein_solve", "smooth_max", "smooth_spectral_radius",
           "spectral_radius"]


class LQRResult(eqx.Module):
    """Solution of the DARE and the discrete LQR gain.

    Fields:
        S: stabilising solution (n, n), symmetric; zeros where ``status != OK``.
        K: gain (m, n); zeros where ``status != OK``.
        residual: relative Riccati residual ``|F(S)| / max(1, |S|)`` (Frobenius).
        spectral_radius: largest |eigenvalue| of ``A - B K``.
        iterations: SDA iterations used.
        status: ``OK``; ``UNSTABLE`` if (A, B) is not stabilisable (the iteration diverged /
            went non-finite, or its converged S does not make the closed loop Schur or is not
            positive semi-definite); ``NOT_CONVERGED`` if the run stopped (``max_iter``) with its
            last step above ``max(tol, 1e-10)`` or the residual of its S above 1e-8.
    """

    S: Float[Array, "*b n n"]
    K: Float[Array, "*b m n"]
    residual: Float[Array, "*b"]
    spectral_radius: Float[Array, "*b"]
    iterations: Int[Array, "*b"]
    status: Int[Array, "*b"]


def riccati_residual(S, A, B, Q, R):
    """F(S) = A^T S A - A^T S B (R + B^T S B)^{-1} B^T S A + Q - S."""
    M = R + B.T @ S @ B
    BSA = B.T @ S @ A
    return A.T @ S @ A - BSA.T @ jnp.linalg.solve(M, BSA) + Q - S


def _sym(X):
    return 0.5 * (X + X.T)


def _sda(A, B, Q, R, max_iter, tol):
    """Structured doubling: A_k, G_k, H_k with H_k -> S (fixed-point of the DARE)."""
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    G0 = _sym(B @ jnp.linalg.solve(R, B.T))

    def cond(c):
        Ak, Gk, Hk, k, delta = c
        return (k < max_iter) & (delta > tol)  # a NaN delta also stops

    def body(c):
        Ak, Gk, Hk, k, _ = c
        W = eye + Gk @ Hk
        WA = jnp.linalg.solve(W, Ak)  # (I + G H)^{-1} A
        WG = jnp.linalg.solve(W, Gk)  # (I + G H)^{-1} G
        A1 = Ak @ WA
        G1 = _sym(Gk + Ak @ WG @ Ak.T)
        H1 = _sym(Hk + Ak.T @ Hk @ WA)
        delta = jnp.linalg.norm(H1 - Hk) / jnp.maximum(1.0, jnp.linalg.norm(H1))
        return A1, G1, H1, k + 1, delta

    init = (A, G0, _sym(Q), jnp.asarray(0, jnp.int32), jnp.asarray(1.0, A.dtype))
    _, _, H, k, delta = jax.lax.while_loop(cond, body, init)
    return H, k, delta


def stein_solve(Ac, C):
    """X with ``X - Ac^T X Ac = C`` (discrete Lyapunov / Stein), by a Kronecker solve.

    O(n^6) work; fine for the n <= ~30 systems of per-wingbeat LQR.
    """
    n = Ac.shape[0]
    eye = jnp.eye(n * n, dtype=Ac.dtype)
    # vec(Ac^T X Ac) = (Ac^T kron Ac^T) vec(X) for row-major vec
    M = eye - jnp.kron(Ac.T, Ac.T)
    return jnp.linalg.solve(M, C.reshape(-1)).reshape(n, n)


@jax.custom_jvp
def _implicit_S(S, A, B, Q, R):
    """``S`` (the doubling's solution of the DARE at ``(A, B, Q, R)``), carrying the derivative of the
    stabilising solution by the implicit function theorem; the tangent of ``S`` itself is ignored (the
    caller passes the iteration's result with its gradient stopped)."""
    return S


@_implicit_S.defjvp
def _implicit_S_jvp(primals, tangents):
    """Implicit function theorem on F(S) = 0: with the optimal K held fixed (envelope:
    dF/dK = 0 at the optimum), dS solves the Stein equation
    ``dS - Ac^T dS Ac = dQ + K^T dR K + dAc^T S Ac + Ac^T S dAc``, ``dAc = dA - dB K``.
    ``S`` is passed through :func:`_implicit_S` again, so that higher derivatives see its
    implicit dependence on ``(A, B, Q, R)`` too."""
    S, A, B, Q, R = primals
    _, dA, dB, dQ, dR = tangents
    S = _implicit_S(S, A, B, Q, R)
    K = jnp.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    Ac = A - B @ K
    dAc = dA - dB @ K
    C = _sym(dQ) + K.T @ _sym(dR) @ K + dAc.T @ S @ Ac + Ac.T @ S @ dAc
    dS = _sym(stein_solve(Ac, C))
    return S, dS


def spectral_radius(M) -> Array:
    """Largest eigenvalue modulus of a square (real) matrix."""
    return jnp.max(jnp.abs(jnp.linalg.eigvals(M)))


def _dlqr_single(A, B, Q, R, max_iter, tol):
    A, B, Q, R = (jnp.asarray(X, jnp.float64) for X in (A, B, Q, R))
    # one doubling run, driven by max_iter and tol: its iterate is the returned S, and its last step
    # (k, delta) and the residual of that S decide the status
    H, k, delta = _sda(*(jax.lax.stop_gradient(X) for X in (A, B, Q, R)), max_iter, tol)
    S = _implicit_S(H, A, B, Q, R)
    M = R + B.T @ S @ B
    K = jnp.linalg.solve(M, B.T @ S @ A)
    Sd = jax.lax.stop_gradient(S)
    Kd = jax.lax.stop_gradient(K)
    res = jnp.linalg.norm(riccati_residual(Sd, A, B, Q, R)) / jnp.maximum(1.0, jnp.linalg.norm(Sd))
    rho = spectral_radius(jax.lax.stop_gradient(A) - jax.lax.stop_gradient(B) @ Kd)
    finite = jnp.all(jnp.isfinite(Sd)) & jnp.all(jnp.isfinite(Kd)) & jnp.isfinite(rho)
    psd = jnp.min(jnp.linalg.eigvalsh(jnp.where(finite, Sd, 0.0))) >= -1e-8 * jnp.maximum(1.0, jnp.linalg.norm(Sd))
    finite = finite & jnp.isfinite(delta)
    converged = (delta <= jnp.maximum(tol, 1e-10)) & (res <= 1e-8)
    stable = (rho < 1.0) & psd
    # non-finite: diverged (not stabilisable); cut short: not converged (an early iterate need not
    # stabilise); converged but not stabilising: unstable
    status = jnp.where(~finite, Status.UNSTABLE,
                       jnp.where(~converged, Status.NOT_CONVERGED, jnp.where(stable, Status.OK, Status.UNSTABLE)))
    status = status.astype(jnp.int32)
    ok = status == Status.OK
    S = jnp.where(ok, S, 0.0)
    K = jnp.where(ok, K, 0.0)
    return LQRResult(S, K, jnp.where(finite, res, jnp.inf), jnp.where(finite, rho, jnp.inf), k, status)


def dlqr(A, B, Q, R, *, max_iter: int = 100, tol: float = 1e-15) -> LQRResult:
    """Stabilising DARE solution and discrete LQR gain, ``K = (R + B^T S B)^{-1} B^T S A``
    (Vejdani et al. eq. (5)). Jittable, differentiable (implicit function theorem) and
    batched: leading axes of A, B, Q, R are vmapped over (all four must share them).

    Arguments:
        A: (..., n, n).
        B: (..., n, m).
        Q: (..., n, n), symmetric positive semi-definite.
        R: (..., m, m), symmetric positive definite.
        max_iter, tol: the doubling's iteration limit and its tolerance on the relative step
            ``|H_k+1 - H_k| / max(1, |H_k+1|)``. One doubling run gives S, ``iterations`` and the
            status: ``OK`` needs its last step ``<= max(tol, 1e-10)`` and the relative Riccati
            residual of that S ``<= 1e-8``; else ``NOT_CONVERGED`` (``UNSTABLE`` before both, see
            :class:`LQRResult`).

    Returns:
        :class:`LQRResult`; S and K are zeros (never NaN) where ``status != OK``.
    """
    require_x64()
    return _dlqr(*(jnp.asarray(X, jnp.float64) for X in (A, B, Q, R)), int(max_iter), float(tol))


@functools.partial(jax.jit, static_argnums=(4, 5))  # one program (inlined when traced), not op-by-op
def _dlqr(A, B, Q, R, max_iter, tol):
    f = lambda a, b, q, r: _dlqr_single(a, b, q, r, max_iter, tol)  # noqa: E731
    for _ in range(A.ndim - 2):
        f = jax.vmap(f)
    return f(A, B, Q, R)


def dare(A, B, Q, R, **kw):
    """S = Ric(A, B, Q, R) and its status: ``(S, status)`` (see :func:`dlqr`)."""
    r = dlqr(A, B, Q, R, **kw)
    return r.S, r.status


def smooth_max(x, sharpness):
    """Log-sum-exp smooth maximum ``(1/s) log sum exp(s x)`` over the last axis.

    Bounds: ``max(x) <= smooth_max <= max(x) + log(N)/s``; tends to max(x) as s -> inf,
    and spreads the gradient over near-ties (softmax weights) instead of picking one.
    """
    x = jnp.asarray(x)
    m = jax.lax.stop_gradient(jnp.max(x, axis=-1, keepdims=True))
    return (m + jnp.log(jnp.sum(jnp.exp(sharpness * (x - m)), axis=-1, keepdims=True)) / sharpness)[..., 0]


def smooth_spectral_radius(M, sharpness):
    """Smooth maximum of the eigenvalue moduli of M (e.g. the closed loop ``A - B K``),
    the objective of Vejdani et al. Sec. 5.2 made differentiable across ties.

    Gradients flow through ``jnp.linalg.eigvals`` (distinct eigenvalues needed; a
    complex-conjugate pair has equal moduli and is handled by the smooth max).
    """
    lam = jnp.linalg.eigvals(M)
    mod = jnp.sqrt(jnp.real(lam) ** 2 + jnp.imag(lam) ** 2)
    return smooth_max(mod, sharpness)
