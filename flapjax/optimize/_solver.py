"""One augmented-Lagrangian solver with pluggable inner solvers, a KKT polish and multi-start.

Per start (all starts vmapped in one compiled program):

1. **Augmented Lagrangian** (Powell-Hestenes-Rockafellar; Nocedal & Wright eq. (17.65)):
   L_ρ(u, λ, ν) = f̃(u) + λᵀh + ρ/2 |h|² + Σᵢ [max(0, νᵢ + ρ gᵢ)² − νᵢ²] / (2ρ),
   minimised over the box by the inner solver: ``"adam"`` (optax Adam with projection
   onto the box after every step, fixed trip count) or ``"lbfgs"`` (optax L-BFGS with
   a backtracking line search on the sine transform u = (1 + sin z)/2, which keeps the
   box exactly). Then λ ← λ + ρh, ν ← max(0, ν + ρg), and ρ grows while the violation
   does not fall fast enough.
2. **KKT polish** (:mod:`._kkt`): with the active set read off the AL point, Newton on ∇f̃ + Jᵀμ = 0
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

import equinox as eqx
import jax
import jax.numpy as jnp
import optax

from .._choices import check_choice
from ..compilation import program
from ..status import Status
from ._base import _is_eq, _report, lagrangian, scaled, violation
from ._kkt import final_blocks, kkt_blocks_central, kkt_step, polish, polish_setup, refine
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
        inner_max_step: the L-BFGS step's largest length (Euclidean, in the sine-transformed coordinates,
            before its line search; ``None``: uncapped): a trust cap for models whose evaluations far from
            the last point are slow or fail (a hover Newton from a distant cycle).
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
    inner_max_step: float | None = eqx.field(static=True, default=None)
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

    search = optax.scale_by_backtracking_linesearch(max_backtracking_steps=20, store_grad=True)
    if opts.inner_max_step is None:
        opt = optax.lbfgs(linesearch=search)
    else:  # optax.lbfgs's chain with the step capped before its line search
        opt = optax.chain(optax.scale_by_lbfgs(), optax.scale(-1.0), optax.clip_by_global_norm(opts.inner_max_step),
                          search)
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
