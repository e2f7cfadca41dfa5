"""One augmented-Lagrangian solver with pluggable inner solvers, a KKT polish and multi-start.

Per start (all starts vmapped in one compiled program):

1. **Augmented Lagrangian** (Powell-Hestenes-Rockafellar; Nocedal & Wright eq. (17.65)):
   L_ρ(u, λ, ν) = f̃(u) + λᵀh + ρ/2 |h|² + Σᵢ [max(0, νᵢ + ρ gᵢ)² − νᵢ²] / (2ρ),
   minimised over the box by the inner solver: ``"adam"`` (optax Adam with projection
   onto the box after every step, fixed trip count) or ``"lbfgs"`` (optax L-BFGS with
   a backtracking line search on the sine transform u = (1 + sin z)/2, which keeps the
   box exactly). Then λ ← λ + ρh, ν ← max(0, ν + ρg), and ρ grows while the violation
   does not fall fast enough.
2. **KKT polish**: with the active set read off the AL point, Newton on ∇f̃ + Jᵀμ = 0
   (free variables), c_A = 0, u_B = bound, in active-set rounds; accepted only if it
   verifies (residual, feasibility, sign of the multipliers). Its Jacobian is either
   autodiff (forward over reverse, every step) or, for models that give first derivatives
   only (``polish_hessian="central"``), the Hessian of the Lagrangian and the constraint
   Jacobian by central differences of the exact gradients, formed once at the AL point
   (2n evaluations) and held fixed (a chord Newton; Nocedal & Wright Sec. 11.1). Each step
   solves the KKT matrix itself in the least-squares sense (lineax's SVD: the Newton step for
   a regular matrix, the minimum-norm step along a flat direction), never the normal equations.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optax

from .._choices import check_choice
from ..compilation import program
from ..linalg import mapped, one_at_a_time
from ..status import Status
from ._problem import AbstractProblem

__all__ = ["SolverOptions", "solve_starts", "polish", "kkt_step", "kkt_blocks_central", "lagrangian", "scaled"]


class SolverOptions(eqx.Module):
    """Static options of the solver (one shape for every design problem).

    Fields:
        starts, seed: multi-start count and seed (see :func:`~flapjax.optimize.start_points`).
        start_spread: ``None``: starts uniform in the box; a number: Gaussian around the
            base design with this standard deviation (box coordinates).
        feasible_starts: keep only sampled starts that satisfy every constraint.
        inner_solver: ``"adam"`` (projection) or ``"lbfgs"`` (sine transform; its backtracking line search
            takes an evaluation whose status is not OK as no value, +inf, and steps back from it).
        outer: multiplier updates (and continuation stages, see ``AbstractProblem.anneal``).
        inner: inner steps per update (Adam steps, or the L-BFGS iteration cap).
        lr, lr_final, lr_outer_decay: Adam step, decayed within a round from
            lr·lr_outer_decayᵏ to lr_final.
        inner_tol: L-BFGS gradient-norm tolerance.
        rho, rho_growth, rho_max, rho_shrink: penalty, its growth factor and cap; it grows
            when the violation did not fall below rho_shrink × the previous one.
        stop_when_feasible: stop the outer loop once the violation is below feasibility_tol.
        scale_objective: divide f by |f| at the base design.
        track_best: return the best feasible iterate (the start included) by
            ``Evaluation.report`` if the polish does not verify.
        polish, polish_steps, polish_rounds: KKT Newton polish (``polish_steps``: Newton steps per
            active-set round; ``polish_backtracks``: halvings of a ``"central_damped"`` step, which first
            shrinks to move no variable by more than ``polish_trust`` in box coordinates); ``polish_active``:
            the polish's first active-set guess takes each inequality constraint with a positive multiplier or
            within this of its limit (normalised: ``c > -polish_active``), and each bound within
            ``polish_bound_active`` (box coordinates) that a diagonally scaled gradient step reaches (as well as
            those within 1e-4 with an outward gradient); ``polish_multipliers``: where each round of the damped
            polish starts its multipliers: ``"given"`` (the AL's, or the previous round's) or ``"least_squares"``
            (:func:`least_squares_multipliers` at the round's start: for an AL that ends with a guessed-active
            constraint at a zero multiplier, whose curvature the held Hessian would otherwise leave out).
        polish_hessian: ``"autodiff"`` (Newton, Jacobian by forward over reverse every step),
            ``"central"`` (chord Newton on a Jacobian by central differences of the exact first
            derivatives, step ``polish_step`` in box coordinates; for models without curvature) or
            ``"central_damped"`` (:func:`polish_damped`: the objective's and each constraint's Hessian by
            central differences once, the exact first derivatives at every step, steps damped by a
            backtracking line search on the KKT residual; for models without curvature whose constraint
            curvature matters, e.g. a constraint active in variables the objective does not depend on).
        kkt_tol, feasibility_tol: accepted KKT residual and constraint violation.
        map_starts: run the starts one after another (``lax.map``) instead of vmapped: for models with
            LAPACK calls inside (the vehicle's LQR), whose batched kernels can wedge XLA:CPU's thread
            pool (:mod:`flapjax.linalg`; pass ``not flapjax.linalg.batched_lapack()``).
        progress: report the solve as it runs (a host callback, :func:`_report`): each L-BFGS iteration
            (Adam: each round) with the evaluations so far, the objective and the largest violation, and
            each step of the polish; through the innermost open :func:`flapjax.progress.stages` report (its
            bar's text on a terminal, a line otherwise), else as :func:`flapjax.progress.info` lines.
            For models whose evaluations take seconds.
    """

    starts: int = eqx.field(static=True, default=8)
    seed: int = eqx.field(static=True, default=0)
    start_spread: float | None = eqx.field(static=True, default=None)
    feasible_starts: bool = eqx.field(static=True, default=False)
    inner_solver: str = eqx.field(static=True, default="adam")
    outer: int = eqx.field(static=True, default=12)
    inner: int = eqx.field(static=True, default=150)
    lr: float = eqx.field(static=True, default=0.05)
    lr_final: float = eqx.field(static=True, default=2e-4)
    lr_outer_decay: float = eqx.field(static=True, default=0.6)
    inner_tol: float = eqx.field(static=True, default=1e-7)
    rho: float = eqx.field(static=True, default=10.0)
    rho_growth: float = eqx.field(static=True, default=5.0)
    rho_max: float = eqx.field(static=True, default=1e6)
    rho_shrink: float = eqx.field(static=True, default=0.25)
    stop_when_feasible: bool = eqx.field(static=True, default=False)
    scale_objective: bool = eqx.field(static=True, default=True)
    track_best: bool = eqx.field(static=True, default=False)
    polish: bool = eqx.field(static=True, default=True)
    polish_steps: int = eqx.field(static=True, default=10)
    polish_backtracks: int = eqx.field(static=True, default=4)
    polish_trust: float = eqx.field(static=True, default=0.1)
    polish_active: float = eqx.field(static=True, default=5e-2)
    polish_bound_active: float = eqx.field(static=True, default=1e-2)
    polish_multipliers: str = eqx.field(static=True, default="given")
    polish_rounds: int = eqx.field(static=True, default=4)
    polish_hessian: str = eqx.field(static=True, default="autodiff")
    polish_step: float = eqx.field(static=True, default=1e-4)
    kkt_tol: float = eqx.field(static=True, default=1e-9)
    feasibility_tol: float = eqx.field(static=True, default=1e-9)
    map_starts: bool = eqx.field(static=True, default=False)
    progress: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        check_choice("SolverOptions", "inner_solver", self.inner_solver, ("adam", "lbfgs"))
        check_choice("SolverOptions", "polish_hessian", self.polish_hessian, ("autodiff", "central", "central_damped"))
        check_choice("SolverOptions", "polish_multipliers", self.polish_multipliers, ("given", "least_squares"))


def scaled(problem: AbstractProblem, u, scale):
    """(f̃, c, evaluation): the minimised, scaled objective and c = (g, h) at box point u."""
    ev = problem.evaluate_u(u)
    sign = -1.0 if problem.maximize else 1.0
    c = jnp.concatenate([jnp.reshape(ev.inequality, (-1,)), jnp.reshape(ev.equality, (-1,))])
    return sign * ev.objective / scale, c, ev


def _is_eq(problem):
    return jnp.concatenate([jnp.zeros((problem.m,), bool), jnp.ones((problem.p,), bool)])


def violation(problem, c):
    """Largest violation of c = (g, h): max(g⁺, |h|)."""
    v = jnp.where(_is_eq(problem), jnp.abs(c), jnp.maximum(c, 0.0))
    return jnp.max(v, initial=0.0)


def lagrangian(problem, u, mult, scale):
    f, c, _ = scaled(problem, u, scale)
    return f + jnp.dot(mult, c)


def _merit(problem, u, mult, rho, scale):
    f, c, ev = scaled(problem, u, scale)
    eq = _is_eq(problem)
    pen_eq = jnp.sum(jnp.where(eq, mult * c + 0.5 * rho * c**2, 0.0))
    pen_in = jnp.sum(jnp.where(eq, 0.0, jnp.maximum(0.0, mult + rho * c) ** 2 - mult**2)) / (2 * rho)
    return f + pen_eq + pen_in, (c, ev)


def _to_u(z, opts):
    return 0.5 * (1.0 + jnp.sin(z)) if opts.inner_solver == "lbfgs" else z


def _from_u(u, opts):
    return jnp.arcsin(jnp.clip(2.0 * u - 1.0, -1.0, 1.0)) if opts.inner_solver == "lbfgs" else u


class _Best(eqx.Module):
    u: jax.Array
    report: jax.Array


def _consider(best, problem, u, c, ev, opts):
    ok = (violation(problem, c) <= opts.feasibility_tol) & (ev.status == Status.OK) & jnp.isfinite(ev.report)
    take = ok & (ev.report * (-1.0 if problem.maximize else 1.0) < best.report)
    return _Best(jnp.where(take, u, best.u), jnp.where(take, ev.report * (-1.0 if problem.maximize else 1.0), best.report))


def _track(best, problem, u, mult, rho, scale, opts):
    """``(best, 1, (c, evaluation))``: ``best`` updated with point ``u`` by :func:`_consider`, by one evaluation
    of its own (a line search's accepted point carries its value and gradient but not its constraints and
    status)."""
    _, (c, ev) = _merit(problem, u, mult, rho, scale)
    return _consider(best, problem, u, c, ev, opts), jnp.asarray(1, jnp.int32), (c, ev)


def _report_host(what, merit_name, k, outer, i, inner, evals, objective, viol, merit):
    from .. import progress

    k, outer, i, inner, evals = (int(a) for a in (k, outer, i, inner, evals))
    text = f"{what} {k}/{outer}" if outer else what
    text += (f", step {i}/{inner}" if inner else "") + f": {evals} evaluations"
    if np.isfinite(objective):
        text += f", objective {float(objective):.7g}, max violation {float(viol):.1e}"
    elif np.isfinite(merit):
        text += f", {merit_name} {float(merit):.7g}" if merit_name == "merit" else f", {merit_name} {float(merit):.2e}"
    stage = next((st for st in map(lambda r: r(), reversed(progress._STAGES)) if st is not None and not st.closed), None)
    if stage is not None:
        stage.say(text)
    else:
        progress.info(text)


def _report(opts, what, k, outer, i, inner, evals, objective=jnp.nan, viol=jnp.nan, merit=jnp.nan, merit_name="merit"):
    """Say where the solve is (``opts.progress``): ``"<what> k/outer, step i/inner: N evaluations, objective F,
    max violation V"`` (the merit where no objective is at hand) from a host callback."""
    if opts.progress:
        f = jnp.asarray
        jax.debug.callback(functools.partial(_report_host, what, merit_name), f(k), f(outer), f(i), f(inner), f(evals), f(objective),
                           f(viol), f(merit))


def _adam_round(problem, u, mult, rho, scale, k, best, opts):
    lr0 = jnp.maximum(opts.lr * opts.lr_outer_decay**k, 10 * opts.lr_final) if opts.lr_outer_decay != 1.0 else opts.lr
    decay = (opts.lr_final / lr0) ** (1.0 / opts.inner) if opts.lr_final != opts.lr else 1.0
    tx = optax.adam(lambda i: lr0 * decay ** jnp.asarray(i, jnp.float64), b2=0.99)
    vg = jax.value_and_grad(_merit, argnums=1, has_aux=True)

    def step(carry, _):
        u, state, best, evals = carry
        (_, (c, ev)), gr = vg(problem, u, mult, rho, scale)
        if opts.track_best:
            best = _consider(best, problem, u, c, ev, opts)
        gr = jnp.where(jnp.isfinite(gr), gr, 0.0)  # a failed model evaluation gives no direction
        upd, state = tx.update(gr, state, u)
        return (jnp.clip(optax.apply_updates(u, upd), 0.0, 1.0), state, best, evals + 1), None

    (u, _, best, evals), _ = jax.lax.scan(step, (u, tx.init(u), best, jnp.asarray(0)), None, length=opts.inner)
    return u, best, evals


def _lbfgs_round(problem, u, mult, rho, scale, best, opts, k_round=0, evals0=0):
    def fun(z):  # a failed evaluation has no value: the line search backtracks from it (as nelder_mead's rule)
        m, (_, ev) = _merit(problem, _to_u(z, opts), mult, rho, scale)
        return jnp.where(ev.status == Status.OK, m, jnp.inf)

    opt = optax.lbfgs(linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=20, store_grad=True))
    z = _from_u(u, opts)
    v0, g0 = jax.value_and_grad(fun)(z)

    def cond(c):
        z, v, g, state, k, evals, gnorm, df, best = c
        return (k < opts.inner) & (gnorm > opts.inner_tol) & (df > 1e-13)

    def body(c):
        z, v, g, state, k, evals, gnorm, df, best = c
        upd, state = opt.update(g, state, z, value=v, grad=g, value_fn=fun)
        z2 = optax.apply_updates(z, upd)
        ev = evals + jnp.asarray(optax.tree_utils.tree_get(state, "num_linesearch_steps"), jnp.int32)
        g2 = optax.tree_utils.tree_get(state, "grad")
        v2 = optax.tree_utils.tree_get(state, "value")
        if opts.track_best:  # every accepted iterate is a candidate (an AL round may end just infeasible)
            best, n, (c2, e2) = _track(best, problem, _to_u(z2, opts), mult, rho, scale, opts)
            ev = ev + n
            _report(opts, "augmented-Lagrangian round", k_round + 1, opts.outer, k + 1, opts.inner, evals0 + ev,
                    e2.objective, violation(problem, c2))
        else:
            _report(opts, "augmented-Lagrangian round", k_round + 1, opts.outer, k + 1, opts.inner, evals0 + ev, merit=v2)
        return z2, v2, g2, state, k + 1, ev, jnp.linalg.norm(g2), jnp.abs(v - v2) / (1.0 + jnp.abs(v)), best

    c0 = (z, v0, g0, opt.init(z), jnp.asarray(0), jnp.asarray(1, jnp.int32), jnp.linalg.norm(g0), jnp.asarray(jnp.inf),
          best)
    z, *_, evals, _, _, best = jax.lax.while_loop(cond, body, c0)
    return _to_u(z, opts), best, evals


def augmented_lagrangian(problem: AbstractProblem, u0, scale, opts: SolverOptions):
    """The AL solve from one start: returns (u, multipliers, ρ, best iterate, evaluations)."""
    nc = problem.m + problem.p

    def outer(carry):
        u, mult, rho, viol, k, best, evals = carry
        stage = problem.anneal(k / max(opts.outer - 1, 1))
        if opts.inner_solver == "adam":
            u, best, e = _adam_round(stage, u, mult, rho, scale, k, best, opts)
        else:
            u, best, e = _lbfgs_round(stage, u, mult, rho, scale, best, opts, k, evals)
        f, c, _ = scaled(stage, u, scale)  # the round's end point: one more evaluation
        if opts.inner_solver == "adam":
            _report(opts, "augmented-Lagrangian round", k + 1, opts.outer, 0, 0, evals + e + 1,
                    (-1.0 if problem.maximize else 1.0) * scale * f, violation(problem, c))
        c = jnp.where(jnp.isfinite(c), c, 1.0)
        eq = _is_eq(problem)
        mult = jnp.where(eq, mult + rho * c, jnp.maximum(0.0, mult + rho * c))
        v = violation(problem, c)
        grow = (v > opts.rho_shrink * viol) & (v > opts.feasibility_tol)
        rho = jnp.where(grow, jnp.minimum(rho * opts.rho_growth, opts.rho_max), rho)
        return u, mult, rho, v, k + 1, best, evals + e + 1

    def cond(carry):
        more = carry[4] < opts.outer
        return more & (carry[3] > opts.feasibility_tol) if opts.stop_when_feasible else more

    best0, evals0 = _Best(u0, jnp.asarray(jnp.inf)), jnp.asarray(0, jnp.int32)
    if opts.track_best:  # the start itself is a candidate: the result is never worse than it
        best0, evals0, _ = _track(best0, problem.anneal(1.0), u0, jnp.zeros((nc,)), opts.rho, scale, opts)
    init = (u0, jnp.zeros((nc,)), jnp.asarray(opts.rho), jnp.asarray(jnp.inf), jnp.asarray(0), best0, evals0)
    with jax.numpy_dtype_promotion("standard"):  # optax mixes int32 counts and floats
        u, mult, rho, _, _, best, evals = jax.lax.while_loop(cond, outer, init)
    return u, mult, rho, best, evals


# ---------------------------------------------------------------------------- KKT polish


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


def one_start(problem: AbstractProblem, u0, scale, opts: SolverOptions) -> dict:
    """AL + polish from one start; a dict of arrays (vmappable)."""
    u_al, m_al, _, best, evals = augmented_lagrangian(problem, u0, scale, opts)
    n, nc = problem.n, problem.m + problem.p
    blocks, hessians, polish_evals = polish_setup(problem, u_al, m_al, scale, opts) if opts.polish else (None, None, 0)
    if opts.polish:
        rf = refine(problem, u_al, m_al, scale, opts, blocks, hessians)
        u_p, m_p, res, sets, ok, rounds = (rf[k] for k in ("u", "mult", "residual", "sets", "verified", "rounds"))
        polish_evals = polish_evals + rf["evaluations"]
        blocks = final_blocks(problem, blocks, hessians, rf)
    else:
        u_p, m_p, res, ok, rounds = u_al, m_al, jnp.asarray(jnp.inf), jnp.asarray(False), jnp.asarray(0)
        sets = (jnp.zeros((n,), bool), jnp.zeros((n,), bool), jnp.zeros((nc,), bool))
    eq = _is_eq(problem)
    u = jnp.where(ok, jnp.clip(u_p, 0.0, 1.0), u_al)
    mult = jnp.where(ok, jnp.where(eq, m_p, jnp.maximum(m_p, 0.0)), m_al)
    if opts.track_best:
        use_best = ~ok & jnp.isfinite(best.report)
        u = jnp.where(use_best, best.u, u)
    f, c, ev = scaled(problem, u, scale)
    feasible = violation(problem, c) <= opts.feasibility_tol
    if opts.polish:
        status = jnp.where(ev.status != Status.OK, ev.status,
                           jnp.where(ok, Status.OK, jnp.where(feasible, Status.NOT_CONVERGED, Status.INFEASIBLE)))
    else:  # no KKT claim: a feasible, finite point is ok
        status = jnp.where(ev.status != Status.OK, ev.status,
                           jnp.where(feasible & jnp.isfinite(f), Status.OK, Status.INFEASIBLE))
    out = dict(u=u, mult=mult, f=f, c=c, report=ev.report, status=status.astype(jnp.int32), kkt_residual=res,
               polished=ok, at_lo=sets[0], at_hi=sets[1], active=sets[2], evaluations=evals + polish_evals + 1)
    if blocks is not None:
        out.update(hessian=blocks[0], constraint_jacobian=blocks[1])
    return out


@program
def solve_starts(problem: AbstractProblem, u0s, scale, opts: SolverOptions) -> dict:
    """All starts of one problem in one compiled program: vmapped, or mapped (``opts.map_starts``)."""
    one = lambda u0: one_start(problem, u0, scale, opts)  # noqa: E731
    return jax.lax.map(one, u0s) if opts.map_starts else jax.vmap(one)(u0s)
