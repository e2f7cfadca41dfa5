"""The KKT polish of an augmented-Lagrangian point (the second stage of :mod:`._solver`'s module docstring).

With the active set read off the AL point, Newton on the KKT equations of the free variables and the active
constraints, in active-set rounds (:func:`refine`), its Jacobian by autodiff (:func:`polish`), by central
differences of the exact first derivatives held fixed (a chord Newton: :func:`kkt_blocks_central`), or, for
``polish_hessian="central_damped"``, each function's Hessian weighted by the current multipliers with a
globalised step (:func:`polish_damped`). Each step solves the KKT matrix in the least-squares sense
(:func:`kkt_step`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import lineax as lx

from ..linalg import mapped, one_at_a_time
from ..status import Status
from ._base import _is_eq, _report, scaled, violation
from ._problem import AbstractProblem

if TYPE_CHECKING:
    from ._solver import SolverOptions

__all__ = ["polish", "kkt_step", "kkt_blocks_central", "kkt_hessians_central", "least_squares_multipliers",
           "polish_damped", "refine", "polish_setup", "final_blocks"]


def _first_order(problem, u, mult, scale):
    """``(∇_u L, c, evaluation)`` at ``(u, mult)`` from one pass of the model."""
    def lag(v):
        f, c, ev = scaled(problem, v, scale)
        return f + jnp.dot(mult, c), (c, ev)

    gl, (c, ev) = jax.grad(lag, has_aux=True)(u)
    return gl, c, ev


def _kkt_parts(z, problem, scale, at_lo, at_hi, active):
    """The KKT residual at ``z = (u, mult)`` and the ``(∇_u L, c, evaluation)`` it came from."""
    n = problem.n
    u, mult = z[:n], z[n:]
    gl, c, ev = _first_order(problem, u, mult, scale)
    r_u = jnp.where(at_lo | at_hi, jnp.where(at_lo, u, u - 1.0), gl)
    r_c = jnp.where(active, c, mult)
    return jnp.concatenate([r_u, r_c]), (gl, c, ev)


def _kkt_residual(z, problem, scale, at_lo, at_hi, active):
    return _kkt_parts(z, problem, scale, at_lo, at_hi, active)[0]


def _active_set(problem, u, mult, scale, H=None, margin=5e-2, bound_margin=1e-2):
    """Generous first guess of the active set at the AL point (pruned by the rounds): the equality constraints,
    each inequality constraint with a positive multiplier or within ``margin`` of its limit (``c > -margin``,
    ``SolverOptions.polish_active``), and the bounds below.

    With a Hessian ``H`` (the chord polish), a bound within ``bound_margin`` (``SolverOptions.polish_bound_active``)
    is also guessed active where
    the diagonally scaled gradient step ``u - g / H_jj`` (to the bound where ``H_jj <= 0``)
    reaches it: the projected-gradient identification of L-BFGS-B's Cauchy point (Byrd et al.
    1995), for AL points that stop short of a bound (the sine transform slows the approach).
    """
    gl, c, _ = _first_order(problem, u, mult, scale)
    at_lo = (u <= 1e-4) & (gl > 0)
    at_hi = (u >= 1 - 1e-4) & (gl < 0)
    if H is not None:  # within bound_margin of the bound (an epsilon-active set, Bertsekas 1982)
        d = jnp.diag(H)
        uc = u - jnp.where(d > 0, gl / jnp.where(d > 0, d, 1.0), 2.0 * jnp.sign(gl))
        at_lo |= (uc <= 0) & (gl > 0) & (u <= bound_margin)
        at_hi |= (uc >= 1) & (gl < 0) & (u >= 1 - bound_margin)
    active = _is_eq(problem) | (mult > 0) | (c > -margin)
    return at_lo, at_hi, active


def kkt_blocks_central(problem: AbstractProblem, u, mult, scale, h: float):
    """The KKT Jacobian's blocks by central differences of exact first derivatives.

    For models that give first derivatives but no curvature: ``H = ∂²L/∂u²`` [n, n]
    (symmetrised) and ``Jc = ∂c/∂u`` [m + p, n] at ``(u, mult)``, from ``2n`` evaluations
    of ``(∇_u L, c)`` at ``u ± h e_j`` (``h`` in box coordinates), one after another unless
    :func:`flapjax.linalg.batched_lapack` (:func:`flapjax.linalg.mapped`): a vmapped batch of the vehicle
    problem's LQR (batched LU and eigenvalue kernels side by side) wedged XLA:CPU's two-thread pool in
    its polish (every thread waiting, the result never ready; :mod:`flapjax.linalg`).

    Returns:
        ``(H, Jc)``.
    """
    n = problem.n
    D = h * jnp.eye(n)
    G, C = mapped(lambda uu: _first_order(problem, uu, mult, scale)[:2], jnp.concatenate([u[None] + D, u[None] - D]))
    H = (G[:n] - G[n:]) / (2 * h)
    Jc = ((C[:n] - C[n:]) / (2 * h)).T
    return 0.5 * (H + H.T), jnp.reshape(Jc, (problem.m + problem.p, n))


def _kkt_matrix(blocks, sets):
    """The Jacobian of :func:`_kkt_residual` assembled from ``blocks = (H, Jc)`` and the active set."""
    H, Jc = blocks
    at_lo, at_hi, active = sets
    n, nc = H.shape[0], Jc.shape[0]
    top = jnp.where((at_lo | at_hi)[:, None], jnp.concatenate([jnp.eye(n), jnp.zeros((n, nc))], 1),
                    jnp.concatenate([H, Jc.T], 1))
    bot = jnp.where(active[:, None], jnp.concatenate([Jc, jnp.zeros((nc, nc))], 1),
                    jnp.concatenate([jnp.zeros((nc, n)), jnp.eye(nc)], 1))
    return jnp.concatenate([top, bot])


def polish(problem: AbstractProblem, u, mult, scale, sets, steps: int, blocks=None):
    """Newton on the KKT equations with a fixed active set ``sets = (at_lo, at_hi, active)``.

    Each step is the minimum-norm least-squares solution of ``J dz = r`` (:func:`kkt_step`: the
    KKT matrix itself through lineax's SVD, singular values below ``1e-12 σ_max`` dropped): the
    Newton step for a regular KKT matrix, the least-squares step along a flat direction, with the
    accuracy of ``cond(J)``, not of ``cond(J)²`` as the normal equations would give. J is
    autodiff at every step, or with ``blocks = (H, Jc)`` (:func:`kkt_blocks_central`)
    assembled once and held (chord Newton).

    Returns:
        ``(u, multipliers, residual)`` (residual = max |KKT residual|).
    """
    u, mult, res, _ = _polish(problem, u, mult, scale, sets, steps, blocks)
    return u, mult, res


KKT_RCOND = 1e-12
"""Singular values of the KKT matrix below ``KKT_RCOND σ_max`` count as zero in a polish step (a flat
direction: no step along it)."""


def _kkt_step(J, r):
    sol = lx.linear_solve(lx.MatrixLinearOperator(J), r, lx.SVD(rcond=KKT_RCOND), throw=False)
    return sol.value


def kkt_step(J, r):
    """The minimum-norm least-squares solution ``dz`` of ``J dz = r`` (lineax's SVD of ``J``, singular
    values below :data:`KKT_RCOND` ``σ_max`` dropped; ``scipy.linalg.lstsq``'s answer). A vmapped batch
    of starts solves one matrix after another unless :func:`flapjax.linalg.batched_lapack` (the
    wedge of :mod:`flapjax.linalg`); not differentiable in reverse mode then (the polish is not)."""
    return one_at_a_time(_kkt_step)(J, r)


def _polish(problem, u, mult, scale, sets, steps, blocks):
    """:func:`polish`, and the final ``(∇_u L, c, evaluation)``."""
    at_lo, at_hi, active = sets
    n = problem.n
    F = lambda z: _kkt_residual(z, problem, scale, at_lo, at_hi, active)  # noqa: E731
    if blocks is None:
        jac = lambda z: jax.jacfwd(lambda z_: (lambda r_: (r_, r_))(F(z_)), has_aux=True)(z)  # noqa: E731
    else:
        J_fixed = _kkt_matrix(blocks, sets)
        jac = lambda z: (J_fixed, F(z))  # noqa: E731

    def step(z, _):
        J, r = jac(z)  # r: the same pass's primal
        z_new = z - kkt_step(J, r)
        return jnp.where(jnp.all(jnp.isfinite(z_new)), z_new, z), None

    z0 = jnp.concatenate([u, jnp.where(active, mult, 0.0)])
    z, _ = jax.lax.scan(step, z0, None, length=steps)
    r, parts = _kkt_parts(z, problem, scale, at_lo, at_hi, active)
    return z[:n], z[n:], jnp.max(jnp.abs(r), initial=0.0), parts


def _first_derivatives(problem, u, scale):
    """``(y = (f̃, c), G = ∂y/∂u [1 + nc, n], evaluation)`` at ``u`` from one forward-mode pass in every
    direction (the model's first derivatives: one evaluation of a model that gives them all at once)."""
    def fc(v):
        f, c, ev = scaled(problem, v, scale)
        y = jnp.concatenate([jnp.reshape(f, (1,)), c])
        return y, (y, ev)

    G, (y, ev) = jax.jacfwd(fc, has_aux=True)(u)
    return y, G, ev


def kkt_hessians_central(problem: AbstractProblem, u, scale, h: float):
    """The Hessians of the scaled objective and of each constraint [1 + m + p, n, n] (symmetrised) by central
    differences of the exact first derivatives (:func:`_first_derivatives`) at ``u ± h e_j``: 2n evaluations,
    one after another unless :func:`flapjax.linalg.batched_lapack` (:func:`kkt_blocks_central`)."""
    n = problem.n
    D = h * jnp.eye(n)
    G = mapped(lambda uu: _first_derivatives(problem, uu, scale)[1], jnp.concatenate([u[None] + D, u[None] - D]))
    T = jnp.moveaxis((G[:n] - G[n:]) / (2 * h), 0, -1)  # [1 + nc, n (gradient), n (direction)]
    return 0.5 * (T + jnp.swapaxes(T, -1, -2))


def _damped_system(u, mult, y, G, T, sets):
    """KKT residual, its Jacobian and ``∇_u L`` at ``(u, mult)`` from the first derivatives ``(y, G)`` and the
    held Hessians ``T`` weighted by ``mult``."""
    at_lo, at_hi, active = sets
    c, Jc = y[1:], G[1:]
    gl = G[0] + Jc.T @ mult
    r = jnp.concatenate([jnp.where(at_lo | at_hi, jnp.where(at_lo, u, u - 1.0), gl), jnp.where(active, c, mult)])
    H = T[0] + jnp.tensordot(mult, T[1:], axes=1)
    return r, _kkt_matrix((0.5 * (H + H.T), Jc), sets), gl


def least_squares_multipliers(G, sets):
    """The multipliers of the active constraints that minimise ``|∇f + Jcᵀ μ|`` on the rows of the variables off
    their bounds (the first-order estimate, Nocedal & Wright Sec. 18.3), from ``G = (∇f, Jc)`` [1 + nc, n]: the
    minimum-norm solution of the normal equations (:func:`kkt_step`); 0 for the inactive ones."""
    at_lo, at_hi, active = sets
    free = ~(at_lo | at_hi)
    A = jnp.where(free[:, None] & active[None, :], G[1:].T, 0.0)  # [n, nc]
    b = -jnp.where(free, G[0], 0.0)
    return jnp.where(active, kkt_step(A.T @ A, A.T @ b), 0.0)


def polish_damped(problem: AbstractProblem, u, mult, scale, sets, steps: int, T, opts, rnd=0):
    """Globalised Newton on the KKT equations with a fixed active set ``sets`` (``polish_hessian="central_damped"``).

    Every iterate evaluates the exact first derivatives (:func:`_first_derivatives`: the objective's gradient
    and the constraint Jacobian); the Hessian of the Lagrangian is ``T[0] + Σ μ_i T[i]`` with the held
    Hessians ``T`` (:func:`kkt_hessians_central`) weighted by the current multipliers, so that the curvature
    of an active constraint enters with its multiplier as the Newton finds it. The step is the KKT matrix's
    minimum-norm least-squares solution (:func:`kkt_step`), shortened to move no variable by more than
    ``opts.polish_trust`` (box coordinates: a near-singular KKT matrix's step can leave the box by far, where
    the model means nothing), then damped by backtracking (``t0, t0/2, ...``, ``opts.polish_backtracks``
    halvings; Nocedal & Wright Sec. 11.2) until ``|r|₂`` falls by the Armijo fraction ``1e-4 t``. After each accepted step every held Hessian gets the symmetric rank-one update of
    its function's exact gradients at the two points (SR1, Nocedal & Wright eq. (6.24), skipped where the
    denominator is small, eq. (6.26), or the step is shorter than ``opts.polish_step``, where the gradients'
    noise would outweigh it): the Hessians held from a rough AL point improve along the way. It stops at
    ``opts.kkt_tol``, after ``steps`` steps, or where no trial decreases ``|r|`` (a stall: the Hessian too
    far off, or the residual at the derivatives' noise floor).

    Returns:
        ``(u, multipliers, residual = max |r|, (∇_u L, c, evaluation), evaluations, G, T, u_newton)`` (``G``: the
        first derivatives at ``u``; ``T``: the updated Hessians; ``u_newton``: the last step's full Newton point,
        before the trust cap and the backtracking: :func:`refine`'s segment; ``u`` where no step was taken).
    """
    n = problem.n
    y0, G0, ev0 = _first_derivatives(problem, u, scale)
    m0 = jnp.where(sets[2], mult, 0.0)
    if opts.polish_multipliers == "least_squares":  # the first-order estimate at u (Nocedal & Wright Sec. 18.3)
        m0 = least_squares_multipliers(G0, sets)
    r0, _, gl0 = _damped_system(u, m0, y0, G0, T, sets)
    bad0 = ~jnp.all(jnp.isfinite(r0)) | (ev0.status != Status.OK)
    r0 = jnp.where(bad0, jnp.inf, r0)

    def cond(c):
        u, m, y, G, ev, r, T, k, evals, stalled, _ = c
        return (k < steps) & (jnp.max(jnp.abs(r)) > opts.kkt_tol) & ~stalled

    def body(c):
        u, m, y, G, ev, r, T, k, evals, stalled, _ = c
        _, J, _ = _damped_system(u, m, y, G, T, sets)
        dz = kkt_step(J, r)
        u_newton = jnp.where(jnp.all(jnp.isfinite(dz)), u - dz[:n], u)
        nr = jnp.linalg.norm(r)

        def trial(t):
            ut, mt = u - t * dz[:n], m - t * dz[n:]
            yt, Gt, evt = _first_derivatives(problem, ut, scale)
            rt, _, _ = _damped_system(ut, mt, yt, Gt, T, sets)
            fine = jnp.all(jnp.isfinite(rt)) & jnp.all(jnp.isfinite(ut)) & (evt.status == Status.OK)
            return ut, mt, yt, Gt, evt, jnp.where(fine, rt, jnp.inf)

        def ls_cond(s):
            t, j, acc, _ = s
            return ~acc & (j <= opts.polish_backtracks)

        def ls_body(s):
            t, j, _, _ = s
            out = trial(t)
            acc = jnp.linalg.norm(out[-1]) <= (1.0 - 1e-4 * t) * nr
            return jnp.where(acc, t, 0.5 * t), j + 1, acc, out

        t0 = jnp.minimum(1.0, opts.polish_trust / jnp.maximum(jnp.max(jnp.abs(dz[:n]), initial=0.0), 1e-300))
        start = (t0, jnp.asarray(0), jnp.asarray(False), (u, m, y, G, ev, r))
        t, j, acc, out = jax.lax.while_loop(ls_cond, ls_body, start)
        new = jax.tree.map(lambda a, b: jnp.where(acc, a, b), out, (u, m, y, G, ev, r))
        sk = new[0] - u  # SR1 of each function's Hessian from its exact gradients at both ends of the step
        V = (new[3] - G) - T @ sk  # [1 + nc, n]
        den = V @ sk
        upd = acc & (jnp.max(jnp.abs(sk)) >= opts.polish_step) & (jnp.abs(den) > 1e-8 * jnp.linalg.norm(sk)
                                                                  * jnp.linalg.norm(V, axis=1))  # (V = 0: none)
        T = T + jnp.where(upd[:, None, None], V[:, :, None] * V[:, None, :] / jnp.where(upd, den, 1.0)[:, None, None],
                          0.0)
        res = jnp.max(jnp.abs(new[-1]))
        _report(opts, "KKT polish round", rnd + 1, opts.polish_rounds, k + 1, steps, evals + j, merit=res,
                merit_name="KKT residual")
        return (*new, T, k + 1, evals + j, ~acc, u_newton)

    init = (u, m0, y0, G0, ev0, r0, T, jnp.asarray(0), jnp.asarray(1, jnp.int32), bad0, u)
    u, m, y, G, ev, r, T, _, evals, _, u_newton = jax.lax.while_loop(cond, body, init)
    _, _, gl = _damped_system(u, m, y, G, T, sets)
    return u, m, jnp.max(jnp.abs(r)), (gl, y[1:], ev), evals, G, T, u_newton


def _verify(problem, u, mult, sets, res, opts, parts):
    at_lo, at_hi, _ = sets
    gl, c, ev = parts
    ok = (res <= opts.kkt_tol) & jnp.all((u >= -1e-12) & (u <= 1 + 1e-12))
    ok &= violation(problem, c) <= opts.feasibility_tol
    ok &= jnp.all(jnp.where(_is_eq(problem), True, mult >= -1e-12))
    ok &= jnp.all(jnp.where(at_lo, gl >= -1e-9, True)) & jnp.all(jnp.where(at_hi, gl <= 1e-9, True))
    return ok & (ev.status == Status.OK)


def refine(problem, u_al, mult_al, scale, opts: SolverOptions, blocks=None, hessians=None):
    """Active-set rounds of the KKT polish from the AL point.

    A round that does not verify releases inequality constraints with a negative
    multiplier and bounds with a multiplier of the wrong sign, and adds those that the
    segment AL point -> Newton point violates first (a primal active-set step; for the damped polish the
    Newton point is the last step's full one, the segment cut where it leaves the box, and where no
    inactive constraint blocks it first the bounds it is cut at are added); the next round
    starts from the AL point again, or, where the active set stays the same, goes on from where
    the round ended. ``blocks``: the fixed Jacobian blocks of a chord polish (:func:`polish`);
    ``hessians``: the held Hessians of a damped polish (:func:`polish_damped`,
    :func:`kkt_hessians_central`), carried from round to round with their updates. The rounds stop
    at the first that verifies.

    Returns:
        dict ``u``, ``mult``, ``residual`` (of the verified round; inf where none verified), ``sets``,
        ``verified``, ``rounds``, ``evaluations`` (the model evaluations of the active-set guess and the
        rounds), ``last_residual`` (the last round's, verified or not), and for a damped polish
        ``jacobian`` (``(f̃, c)``'s first derivatives at the verified point) and ``hessians`` (the
        updated Hessians there).
    """
    n, nc = problem.n, problem.m + problem.p
    H0 = None if blocks is None else blocks[0]
    if hessians is not None:
        H0 = hessians[0] + jnp.tensordot(mult_al, hessians[1:], axes=1)
    sets0 = _active_set(problem, u_al, mult_al, scale, H0, opts.polish_active,
                        opts.polish_bound_active)  # one evaluation
    eq = _is_eq(problem)
    segment = 16 if H0 is None else 4  # points of the segment AL point -> Newton point (model evaluations)
    # model evaluations of a chord round (steps, the residual, the segment) or an autodiff one (a Jacobian of n + nc
    # columns per step, the residual, the segment); a damped round counts its own
    per_round = opts.polish_steps + 5 if blocks is not None else opts.polish_steps * (n + nc + 1) + 17
    T0 = hessians if hessians is not None else jnp.zeros((1 + nc, n, n))

    def rnd(carry):
        sets, best, done, k, evals, last, (u_s, m_s), T = carry
        at_lo, at_hi, active = sets
        if hessians is not None:
            u_p, m_p, res, parts, e, G, T, u_n = polish_damped(problem, u_s, m_s, scale, sets, opts.polish_steps, T,
                                                               opts, k)
            e = e + segment
            # the segment to the last full Newton point (the damped steps, trust-capped and backtracked, seldom leave
            # the box), cut where it leaves the box: a primal active-set step (Nocedal & Wright Sec. 16.5), whose
            # blocking bound is added unless an inactive constraint blocks first
            d = u_n - u_al
            t_out = jnp.where(d > 1e-9, (1.0 - u_al) / jnp.where(d > 1e-9, d, 1.0),
                              jnp.where(d < -1e-9, -u_al / jnp.where(d < -1e-9, d, 1.0), jnp.inf))
            t_cut = jnp.clip(jnp.min(t_out, initial=jnp.inf), 0.0, 1.0)
            u_end = jnp.where(jnp.all(jnp.isfinite(u_n)), u_al + t_cut * d, u_p)
        else:
            u_p, m_p, res, parts = _polish(problem, u_s, m_s, scale, sets, opts.polish_steps, blocks)
            e, G = jnp.asarray(per_round, jnp.int32), jnp.zeros((1 + nc, n))
            u_end = u_p
        ok = _verify(problem, u_p, m_p, sets, res, opts, parts) & jnp.all(jnp.isfinite(u_p))
        gl = parts[0]
        ts = jnp.linspace(0.0, 1.0, segment + 1)[1:]
        U = u_al[None] + ts[:, None] * (u_end - u_al)[None]
        C = jax.vmap(lambda uu: scaled(problem, uu, scale)[1])(U)
        viol = C > opts.feasibility_tol
        if hessians is not None:  # the active constraints are the round's equations: a chord may cross them
            viol &= ~active[None]
        out = 1e-12 if hessians is not None else 0.0  # (the damped segment: rounding at a bound is inside)
        bad = jnp.any(jnp.where(eq, False, viol), axis=1) | jnp.any((U < -out) | (U > 1 + out), axis=1)
        bad |= ~jnp.all(jnp.isfinite(C), axis=1)
        ub, cb = U[jnp.argmax(bad)], C[jnp.argmax(bad)]
        grow = cb > opts.feasibility_tol
        if hessians is not None:  # no point blocked: the bounds the cut reaches (moved to)
            hit = (t_out <= t_cut) & (t_cut < 1.0)
            ub = jnp.where(jnp.any(bad), ub, jnp.where(hit & (d < 0), -1.0, jnp.where(hit & (d > 0), 2.0, u_end)))
            grow &= ~active
        new = ((at_lo & (gl >= 0)) | (ub < -out), (at_hi & (gl <= 0)) | (ub > 1 + out),
               eq | (active & (m_p >= 0)) | grow)
        take = ok & ~done
        best = jax.tree.map(lambda b, c: jnp.where(take, c, b), best, (u_p, m_p, res, *sets, G, T))
        same = jnp.all(jnp.stack([jnp.all(a == b) for a, b in zip(sets, new)]))
        fine = jnp.all(jnp.isfinite(u_p)) & jnp.all(jnp.isfinite(m_p))
        start = jax.tree.map(lambda a, b: jnp.where(same & fine, a, b), (u_p, m_p), (u_al, mult_al))
        sets = jax.tree.map(lambda a, b: jnp.where(done | ok, a, b), sets, new)
        return sets, best, done | ok, k + 1, evals + e, res, start, T

    best0 = (u_al, mult_al, jnp.asarray(jnp.inf), *sets0, jnp.zeros((1 + nc, n)), T0)
    init = (sets0, best0, jnp.asarray(False), jnp.asarray(0), jnp.asarray(1, jnp.int32), jnp.asarray(jnp.inf),
            (u_al, mult_al), T0)
    out = jax.lax.while_loop(lambda c: (c[3] < opts.polish_rounds) & ~c[2], rnd, init)
    _, best, done, k, evals, last = out[:6]
    u, mult, res, at_lo, at_hi, active, G, T = best
    return dict(u=u, mult=mult, residual=res, sets=(at_lo, at_hi, active), verified=done, rounds=k, evaluations=evals,
                last_residual=last, jacobian=G, hessians=T)


def polish_setup(problem, u, mult, scale, opts):
    """``(blocks, hessians, evaluations)`` of the polish of ``opts`` at the AL point: the chord polish's
    :func:`kkt_blocks_central`, the damped polish's :func:`kkt_hessians_central` (2n evaluations either)."""
    if opts.polish_hessian == "central":
        return kkt_blocks_central(problem, u, mult, scale, opts.polish_step), None, 2 * problem.n
    if opts.polish_hessian == "central_damped":
        _report(opts, "KKT polish: Hessians by central differences", 0, 0, 0, 0, 2 * problem.n)
        return None, kkt_hessians_central(problem, u, scale, opts.polish_step), 2 * problem.n
    return None, None, 0


def final_blocks(problem, blocks, hessians, r):
    """The ``(H, Jc)`` a result keeps for :func:`reoptimized_value`: the chord polish's blocks, or the damped
    polish's Hessian of the Lagrangian at the verified multipliers and its exact constraint Jacobian."""
    if hessians is not None:
        T = r["hessians"]
        return T[0] + jnp.tensordot(r["mult"], T[1:], axes=1), r["jacobian"][1:]
    return blocks
