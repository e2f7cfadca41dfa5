"""Tests of the differentiable DARE / discrete LQR and the smooth spectral radius.

References: scipy.linalg.solve_discrete_are, central finite differences, and the
Riccati residual / closed-loop invariants.
"""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

import flapjax  # noqa: F401  (float64)
from flapjax import control as C
from flapjax.status import Status


def _systems(N=12, n=5, m=2, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(N, n, n)) * 0.6  # several open-loop unstable
    B = rng.normal(size=(N, n, m))
    Qh = rng.normal(size=(N, n, n))
    Q = np.einsum("bij,bkj->bik", Qh, Qh) + 0.1 * np.eye(n)
    Rh = rng.normal(size=(N, m, m))
    R = np.einsum("bij,bkj->bik", Rh, Rh) + 0.5 * np.eye(m)
    return A, B, Q, R


def test_dare_matches_scipy_vmapped():
    A, B, Q, R = _systems()
    assert np.max(np.abs(np.linalg.eigvals(A)), axis=1).max() > 1.0  # some open-loop unstable
    r = jax.jit(C.dlqr)(A, B, Q, R)
    assert np.all(np.asarray(r.status) == Status.OK)
    for i in range(A.shape[0]):
        S_ref = scipy.linalg.solve_discrete_are(A[i], B[i], Q[i], R[i])
        assert np.linalg.norm(np.asarray(r.S[i]) - S_ref) / np.linalg.norm(S_ref) < 1e-9
        K_ref = np.linalg.solve(R[i] + B[i].T @ S_ref @ B[i], B[i].T @ S_ref @ A[i])
        assert np.linalg.norm(np.asarray(r.K[i]) - K_ref) / np.linalg.norm(K_ref) < 1e-9
    assert float(jnp.max(r.residual)) < 1e-10 and float(jnp.max(r.spectral_radius)) < 1.0


def test_dare_gradient_matches_central_fd():
    A, B, Q, R = (jnp.asarray(X[3]) for X in _systems(seed=1))
    n = A.shape[0]
    W = jnp.sin(jnp.arange(n * n, dtype=jnp.float64)).reshape(n, n)

    @jax.jit
    def f(a, b, q, r):
        out = C.dlqr(a, b, q, r)
        return jnp.sum(W * out.S) + jnp.sum(out.K**2)

    grads = jax.jit(jax.grad(f, argnums=(0, 1, 2, 3)))(A, B, Q, R)
    rng = np.random.default_rng(2)
    args = [A, B, Q, R]
    for i, g in enumerate(grads):
        D = rng.normal(size=args[i].shape)
        if i >= 2:
            D = D + D.T  # symmetric perturbations of Q and R
        h = 1e-6
        ap, am = list(args), list(args)
        ap[i] = args[i] + h * D
        am[i] = args[i] - h * D
        fd = (float(f(*ap)) - float(f(*am))) / (2 * h)
        ad = float(jnp.sum(g * D))
        assert abs(ad - fd) <= 1e-6 * max(1.0, abs(fd)), (i, ad, fd)
    # forward mode agrees with reverse mode
    D = jnp.asarray(rng.normal(size=A.shape))
    _, jv = jax.jvp(lambda a: f(a, B, Q, R), (A,), (D,))
    assert abs(float(jv) - float(jnp.sum(grads[0] * D))) < 1e-9 * max(1.0, abs(float(jv)))


def test_unstabilisable_system_gets_status_not_garbage():
    # the unstable mode (1.5) is not reachable from u
    A = jnp.diag(jnp.array([1.5, 0.5]))
    B = jnp.array([[0.0], [1.0]])
    dlqr = jax.jit(C.dlqr)
    r = dlqr(A, B, jnp.eye(2), jnp.eye(1))
    assert int(r.status) == Status.UNSTABLE
    assert bool(jnp.all(jnp.isfinite(r.S))) and bool(jnp.all(jnp.isfinite(r.K)))
    # a stabilisable one (uncontrollable mode stable) is fine, and matches scipy
    A2 = jnp.diag(jnp.array([0.5, 1.5]))
    r2 = dlqr(A2, B, jnp.eye(2), jnp.eye(1))
    assert int(r2.status) == Status.OK
    S_ref = scipy.linalg.solve_discrete_are(np.asarray(A2), np.asarray(B), np.eye(2), np.eye(1))
    assert np.linalg.norm(np.asarray(r2.S) - S_ref) / np.linalg.norm(S_ref) < 1e-9
    # mixed batch: statuses per element
    rb = dlqr(jnp.stack([A, A2]), jnp.stack([B, B]), jnp.stack([jnp.eye(2)] * 2), jnp.stack([jnp.eye(1)] * 2))
    assert list(np.asarray(rb.status)) == [Status.UNSTABLE, Status.OK]


def test_smooth_spectral_radius_bounds_and_gradient():
    rng = np.random.default_rng(3)
    M = jnp.asarray(rng.normal(size=(6, 6)))
    rho = float(C.spectral_radius(M))
    for s in (5.0, 50.0):
        v = float(C.smooth_spectral_radius(M, s))
        assert rho <= v <= rho + np.log(6) / s + 1e-12
    f = jax.jit(lambda X: C.smooth_spectral_radius(X, 20.0))
    g = jax.grad(f)(M)
    for _ in range(2):
        D = jnp.asarray(rng.normal(size=(6, 6)))
        h = 1e-6
        fd = (float(f(M + h * D)) - float(f(M - h * D))) / (2 * h)
        assert abs(float(jnp.sum(g * D)) - fd) < 1e-6 * max(1.0, abs(fd))
    # closed-loop use: gradient of the smooth radius of A - B K through the DARE
    A, B, Q, R = (jnp.asarray(X[0]) for X in _systems(seed=4))

    @jax.jit
    def obj(logq):
        K = C.dlqr(A, B, jnp.diag(jnp.exp(logq)), R).K
        return C.smooth_spectral_radius(A - B @ K, 30.0)

    lq = jnp.zeros(A.shape[0])
    g = jax.grad(obj)(lq)
    D = jnp.asarray(rng.normal(size=lq.shape))
    fd = (float(obj(lq + 1e-6 * D)) - float(obj(lq - 1e-6 * D))) / 2e-6
    assert abs(float(jnp.sum(g * D)) - fd) < 1e-6 * max(1.0, abs(fd))


def test_one_doubling_run_gives_the_solution_and_its_status():
    """``max_iter`` and ``tol`` drive the one doubling run whose iterate is returned: cut short, the status,
    the iteration count and the residual all describe that iterate (not a second, converged solve)."""
    A, B, Q, R = (np.asarray(X[0]) for X in _systems(seed=5))
    text = str(jax.make_jaxpr(lambda *a: C.dlqr(*a))(A, B, Q, R))
    assert text.count("while[") == 1, "one doubling run per DARE"
    full = C.dlqr(A, B, Q, R)
    S_ref = scipy.linalg.solve_discrete_are(A, B, Q, R)
    assert int(full.status) == Status.OK and 1 < int(full.iterations) < 100
    assert np.linalg.norm(np.asarray(full.S) - S_ref) / np.linalg.norm(S_ref) < 1e-9
    short = C.dlqr(A, B, Q, R, max_iter=1)
    assert int(short.status) == Status.NOT_CONVERGED and int(short.iterations) == 1
    assert float(short.residual) > 1e-8  # the residual of the one-step iterate, not of a converged S
    assert not np.any(np.asarray(short.S)) and not np.any(np.asarray(short.K))  # zeros where not OK
    # one step fewer than the run needs reports non-convergence; the full count does not
    assert int(C.dlqr(A, B, Q, R, max_iter=int(full.iterations) - 1).status) == Status.NOT_CONVERGED
    again = C.dlqr(A, B, Q, R, max_iter=int(full.iterations))
    assert int(again.status) == Status.OK and np.array_equal(np.asarray(again.S), np.asarray(full.S))
    # a loose tolerance stops the run early: the returned S is that early iterate
    loose = C.dlqr(A, B, Q, R, tol=1e-3)
    assert int(loose.iterations) < int(full.iterations)
    assert float(loose.residual) > float(full.residual)


def test_dare_second_derivative_matches_central_fd_of_the_gradient():
    """The implicit derivative composes: the Hessian-vector product of a function of S equals central
    differences of its gradient (the co-design's polish differentiates the LQR twice)."""
    A, B, Q, R = (jnp.asarray(X[2]) for X in _systems(N=3, n=3, m=1, seed=6))

    def f(logq):
        return jnp.sum(C.dlqr(A, B, jnp.diag(jnp.exp(logq)), R).S ** 2)

    g = jax.jit(jax.grad(f))
    x = jnp.asarray([0.1, -0.2, 0.3])
    v = jnp.asarray([0.3, 0.5, -0.4])
    hv = jax.jit(lambda x: jax.jvp(jax.grad(f), (x,), (v,))[1])(x)
    h = 1e-5
    fd = (np.asarray(g(x + h * v)) - np.asarray(g(x - h * v))) / (2 * h)
    assert np.allclose(np.asarray(hv), fd, rtol=1e-6, atol=1e-8 * np.abs(fd).max()), (hv, fd)
