"""Constrained gradient-based design: augmented Lagrangian + projection, KKT polish, sensitivities.

The method, per start (all starts vmapped in one compiled program):

1. **Augmented Lagrangian** (Powell-Hestenes-Rockafellar form for inequalities):
   minimise  L_ρ(u, λ) = f̃(u) + Σᵢ [max(0, λᵢ + ρ g̃ᵢ(u))² − λᵢ²] / (2ρ)
   over the box u ∈ [0, 1]ⁿ with optax Adam and projection onto the box after every
   step (bounds are never penalised); then λ ← max(0, λ + ρ g̃), and ρ grows only
   while the violation does not shrink fast enough. Fixed trip counts (no
   data-dependent loops), so starts batch under ``vmap``.
2. **KKT polish**: with the active set read off the AL solution (λᵢ > 0 or g̃ᵢ ≈ 0;
   bounds where the projection holds u on a face), Newton's method on the KKT
   equations ∇f̃ + Jᵀλ = 0 (free variables), g̃_A = 0, u_B = bound; the result is
   accepted only if it verifies (residual, feasibility, λ ≥ 0, bound multipliers of
   the right sign). This gives constraints to machine precision and exact
   multipliers.
3. **Sensitivities** by the envelope theorem: dF*/dθ = ∂L/∂θ at (u*, λ*), for every
   fixed model parameter, every constraint limit and every bound, in one ``grad``.
"""

from __future__ import annotations

import dataclasses
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..linalg import gauss_solve as _gauss_solve
from ..sharding import batched_map
from ..status import Status, status_names
from ._problem import CONSTRAINTS, OBJECTIVES, DesignProblem
from ._vehicle import PARAMETERS, parameter_names

__all__ = ["SolverOptions", "DesignResult", "optimize", "polish", "optimum_value", "grid_check", "start_points", "check_sensitivities", "optimize_many"]


class SolverOptions(eqx.Module):
    """Static options of :func:`optimize`.

    Fields:
        starts: number of starts (the base design plus seeded random points in the box).
        seed: random seed of the starts.
        outer: augmented-Lagrangian multiplier updates. inner: Adam steps per update.
        lr, lr_final: Adam step size, decayed exponentially from lr to lr_final.
        rho, rho_growth, rho_max: penalty parameter, its growth factor and cap.
        polish_steps: KKT Newton steps.
        kkt_tol: accepted KKT residual (scaled units).
        feasibility_tol: accepted normalised constraint violation.
    """

    starts: int = eqx.field(static=True, default=8)
    seed: int = eqx.field(static=True, default=0)
    outer: int = eqx.field(static=True, default=12)
    inner: int = eqx.field(static=True, default=150)
    lr: float = eqx.field(static=True, default=0.05)
    lr_final: float = eqx.field(static=True, default=2e-4)
    rho: float = eqx.field(static=True, default=10.0)
    rho_growth: float = eqx.field(static=True, default=5.0)
    rho_max: float = eqx.field(static=True, default=1e6)
    polish_steps: int = eqx.field(static=True, default=10)
    kkt_tol: float = eqx.field(static=True, default=1e-9)
    feasibility_tol: float = eqx.field(static=True, default=1e-9)


def start_points(problem: DesignProblem, opts: SolverOptions):
    """(starts, n) box coordinates: the base design (clipped into the box) and seeded uniform points."""
    from ._vehicle import get_values

    u_base = jnp.clip(problem.to_u(get_values(problem.base, problem.variables)), 0.0, 1.0)
    rest = jax.random.uniform(jax.random.PRNGKey(opts.seed), (max(opts.starts - 1, 0), problem.n), dtype=jnp.float64)
    return jnp.concatenate([u_base[None], rest])[: max(opts.starts, 1)]


def _f_g(problem, u, scale):
    f, g, _ = problem.scaled(u, scale)
    return f, g


def _augmented(problem, u, lam, rho, scale):
    f, g = _f_g(problem, u, scale)
    return f + jnp.sum(jnp.maximum(0.0, lam + rho * g) ** 2 - lam**2) / (2 * rho)


def _al(problem: DesignProblem, u0, scale, opts: SolverOptions):
    """Augmented-Lagrangian solve from one start; returns (u, λ, ρ).

    Each multiplier update starts a fresh Adam (its second-moment estimate would
    otherwise remember the large penalty gradients of earlier rounds and stall the
    steps along flat directions); within a round the step decays exponentially from
    lr·0.6^k to lr_final.
    """
    grad = jax.grad(_augmented, argnums=1)

    def outer(carry, k):
        u, lam, rho, viol = carry
        lr0 = jnp.maximum(opts.lr * 0.6**k, 10 * opts.lr_final)
        decay = (opts.lr_final / lr0) ** (1.0 / opts.inner)
        tx = optax.adam(lambda i: lr0 * decay ** jnp.asarray(i, jnp.float64), b2=0.99)

        def inner(c, _):
            u, state = c
            gr = grad(problem, u, lam, rho, scale)
            gr = jnp.where(jnp.isfinite(gr), gr, 0.0)  # a failed steady state gives no direction
            upd, state = tx.update(gr, state, u)
            return (jnp.clip(optax.apply_updates(u, upd), 0.0, 1.0), state), None

        (u, _), _ = jax.lax.scan(inner, (u, tx.init(u)), None, length=opts.inner)
        _, g = _f_g(problem, u, scale)
        g = jnp.where(jnp.isfinite(g), g, 1.0)
        lam = jnp.maximum(0.0, lam + rho * g)
        v = jnp.max(jnp.maximum(g, 0.0), initial=0.0)
        rho = jnp.where(v > 0.25 * viol, jnp.minimum(rho * opts.rho_growth, opts.rho_max), rho)
        return (u, lam, rho, v), None

    init = (u0, jnp.zeros((problem.m,)), jnp.asarray(opts.rho), jnp.asarray(jnp.inf))
    with jax.numpy_dtype_promotion("standard"):  # optax's bias correction mixes int32 counts and floats
        (u, lam, rho, _), _ = jax.lax.scan(outer, init, jnp.arange(opts.outer, dtype=jnp.float64))
    return u, lam, rho


def _kkt_residual(z, problem, scale, at_lo, at_hi, active):
    n = problem.n
    u, lam = z[:n], z[n:]
    lag = lambda u_: (lambda fg: fg[0] + jnp.dot(lam, fg[1]))(_f_g(problem, u_, scale))
    gl = jax.grad(lag)(u)
    _, g = _f_g(problem, u, scale)
    bound = jnp.where(at_lo, u, u - 1.0)
    r_u = jnp.where(at_lo | at_hi, bound, gl)
    r_l = jnp.where(active, g, lam)
    return jnp.concatenate([r_u, r_l])


def _lagrangian_grad(problem, u, lam, scale):
    lag = lambda u_: (lambda fg: fg[0] + jnp.dot(lam, fg[1]))(_f_g(problem, u_, scale))
    return jax.grad(lag)(u)


def _active_set(problem, u, lam, scale):
    """Generous first guess of the active set at the AL solution (pruned by :func:`_refine`)."""
    gl = _lagrangian_grad(problem, u, lam, scale)
    _, g = _f_g(problem, u, scale)
    at_lo = (u <= 1e-4) & (gl > 0)
    at_hi = (u >= 1 - 1e-4) & (gl < 0)
    active = (lam > 0) | (g > -5e-2)
    return at_lo, at_hi, active


def polish(problem: DesignProblem, u, lam, scale, sets, steps: int):
    """Newton on the KKT equations with a fixed active set ``sets = (at_lo, at_hi, active)``.

    Returns:
        ``(u, λ, residual)`` (residual = max |KKT residual|).
    """
    at_lo, at_hi, active = sets
    n = problem.n
    F = lambda z: _kkt_residual(z, problem, scale, at_lo, at_hi, active)

    def step(z, _):
        r, J = F(z), jax.jacfwd(F)(z)
        # regularised Gauss-Newton step (JᵀJ + μI) dz = Jᵀr: the Newton step for a regular
        # KKT matrix, a least-squares step for a singular one (e.g. a flat direction). Plain
        # jnp elimination, no LAPACK: LAPACK calls inside large vmapped scans have
        # deadlocked XLA:CPU (see the README).
        JtJ = J.T @ J
        mu = 1e-13 * jnp.trace(JtJ) / JtJ.shape[0]
        dz = _gauss_solve(JtJ + mu * jnp.eye(JtJ.shape[0]), J.T @ r)
        z_new = z - dz
        return jnp.where(jnp.all(jnp.isfinite(z_new)), z_new, z), None

    z0 = jnp.concatenate([u, jnp.where(active, lam, 0.0)])
    z, _ = jax.lax.scan(step, z0, None, length=steps)
    return z[:n], z[n:], jnp.max(jnp.abs(F(z)), initial=0.0)


def _verify(problem, u, lam, scale, sets, res, opts: SolverOptions):
    at_lo, at_hi, active = sets
    gl = _lagrangian_grad(problem, u, lam, scale)
    _, g = _f_g(problem, u, scale)
    ok = res <= opts.kkt_tol
    ok &= jnp.all((u >= -1e-12) & (u <= 1 + 1e-12))
    ok &= jnp.all(g <= opts.feasibility_tol)
    ok &= jnp.all(lam >= -1e-12)
    ok &= jnp.all(jnp.where(at_lo, gl >= -1e-9, True)) & jnp.all(jnp.where(at_hi, gl <= 1e-9, True))
    return ok


def _refine(problem, u_al, lam_al, scale, opts: SolverOptions, rounds: int = 4):
    """Active-set rounds of the KKT polish from the AL solution.

    Each round polishes with the current guess; if the result does not verify, constraints
    with a negative multiplier and bounds whose multiplier has the wrong sign are released,
    and constraints violated / bounds crossed by the Newton point are added.
    """
    sets0 = _active_set(problem, u_al, lam_al, scale)

    def rnd(carry, _):
        sets, best, done = carry
        u_p, lam_p, res = polish(problem, u_al, lam_al, scale, sets, opts.polish_steps)
        ok = _verify(problem, u_p, lam_p, scale, sets, res, opts) & jnp.all(jnp.isfinite(u_p))
        at_lo, at_hi, active = sets
        gl = _lagrangian_grad(problem, u_p, lam_p, scale)
        # the blocking point: the first of 16 points on the segment AL -> Newton point that
        # leaves the box or violates a constraint (as in a primal active-set step)
        ts = jnp.linspace(0.0, 1.0, 17)[1:]
        U = u_al[None] + ts[:, None] * (u_p - u_al)[None]
        G = jax.vmap(lambda uu: _f_g(problem, uu, scale)[1])(U)
        bad = jnp.any(G > opts.feasibility_tol, axis=1) | jnp.any((U < 0) | (U > 1), axis=1) | ~jnp.all(jnp.isfinite(G), axis=1)
        ub, gb = U[jnp.argmax(bad)], G[jnp.argmax(bad)]
        new = (
            (at_lo & (gl >= 0)) | (ub < 0),
            (at_hi & (gl <= 0)) | (ub > 1),
            (active & (lam_p >= 0)) | (gb > opts.feasibility_tol),
        )
        take = ok & ~done
        best = jax.tree.map(lambda b, c: jnp.where(take, c, b), best, (u_p, lam_p, res, sets[0], sets[1], sets[2]))
        sets = jax.tree.map(lambda a, b: jnp.where(done | ok, a, b), sets, new)
        return (sets, best, done | ok), None

    best0 = (u_al, lam_al, jnp.asarray(jnp.inf), *sets0)
    (_, best, done), _ = jax.lax.scan(rnd, (sets0, best0, jnp.asarray(False)), None, length=rounds)
    u, lam, res, at_lo, at_hi, active = best
    return u, lam, res, (at_lo, at_hi, active), done


def _one_start(problem: DesignProblem, u0, scale, opts: SolverOptions):
    u_al, lam_al, _ = _al(problem, u0, scale, opts)
    u_p, lam_p, res, sets, ok = _refine(problem, u_al, lam_al, scale, opts)
    u = jnp.where(ok, jnp.clip(u_p, 0.0, 1.0), u_al)
    lam = jnp.where(ok, jnp.maximum(lam_p, 0.0), lam_al)
    f, g, m = problem.scaled(u, scale)
    feasible = jnp.all(g <= opts.feasibility_tol)
    status = jnp.where(
        m.status != Status.OK, m.status, jnp.where(ok, Status.OK, jnp.where(feasible, Status.NOT_CONVERGED, Status.INFEASIBLE))
    ).astype(jnp.int32)
    return dict(u=u, lam=lam, f=f, g=g, status=status, kkt_residual=res, polished=ok, at_lo=sets[0], at_hi=sets[1], active=sets[2])


@eqx.filter_jit
def _solve_starts(problem, u0s, scale, opts):
    return jax.vmap(lambda u0: _one_start(problem, u0, scale, opts))(u0s)


@eqx.filter_jit
def _metrics(problem: DesignProblem, u):
    """Metrics at u, compiled (the host-side reads of optimize would otherwise run op by op)."""
    return problem.metrics(u)


def _scale(problem: DesignProblem, u):
    m = _metrics(problem, u)
    v = float(jnp.abs(problem.objective_value(m)))
    return v if np.isfinite(v) and v > 0 else 1.0


@eqx.filter_jit
def _sensitivities(problem: DesignProblem, u, lam, scale):
    def lag(p):
        f, g, _ = p.scaled(u, scale)
        return f + jnp.dot(lam, g)

    def obj(x):
        from ._vehicle import set_values, vehicle_metrics

        v = set_values(problem.base, problem.variables, x)
        return problem.objective_value(vehicle_metrics(v, problem.method, problem.harmonics))

    return jax.grad(lag)(problem), jax.grad(obj)(problem.to_x(u))


@dataclasses.dataclass
class DesignResult:
    """The optimum of a :class:`DesignProblem` and everything reported about it.

    Attributes:
        problem: the problem. u, x: optimum in box coordinates and SI.
        multipliers: λ of the normalised constraints. objective_initial / objective_optimum:
        physical objective at the base design and at the optimum. metrics: host dict at
        the optimum. constraints: {name: {value, limit, active, satisfied}}. sensitivities:
        {name: dF*/dθ (SI)}. elasticities: {name: (θ/F*) dF*/dθ}. status: ``ok`` or why not.
        starts: per-start objective and status. evaluations: model evaluations (value +
        gradient counted once; the polish Jacobians counted per column). wall_s: seconds.
        scale: the objective scale. sets: (at_lo, at_hi, active) masks of the optimum.
    """

    problem: DesignProblem
    u: np.ndarray
    x: dict
    multipliers: np.ndarray
    objective_initial: float
    objective_optimum: float
    metrics: dict
    constraints: dict
    sensitivities: dict
    elasticities: dict
    status: str
    starts: list
    evaluations: int
    wall_s: float
    scale: float
    sets: tuple


def _physical_constraints(problem: DesignProblem, u, m, sets, feas_tol):
    at_lo, at_hi, active = (np.asarray(s) for s in sets)
    g = np.asarray(problem.normalised_constraints(m))
    vals = np.asarray(problem.constraint_values(m))
    out = {}
    for i, c in enumerate(problem.constraint_names):
        out[c] = {
            "value": float(vals[i]),
            "limit": float(problem.limits[i]),
            "unit": CONSTRAINTS[c][2],
            "active": bool(active[i] and abs(g[i]) <= 1e-7),
            "satisfied": bool(g[i] <= feas_tol),
        }
    x = np.asarray(problem.to_x(u))
    for j, v in enumerate(problem.variables):
        lo, hi = float(problem.lower[j]), float(problem.upper[j])
        out[f"bound:{v}"] = {
            "value": float(x[j]),
            "limit": [lo, hi],
            "unit": PARAMETERS[v].si or PARAMETERS[v].unit or "-",
            "active": "lower" if at_lo[j] else ("upper" if at_hi[j] else False),
            "satisfied": bool(lo * (1 - 1e-12) <= x[j] <= hi * (1 + 1e-12)),
        }
    return out


def _pick(r, sense, scale, opts):
    """Best start: the best verified feasible one, else the best feasible, else the least infeasible."""
    F = -sense * scale * r["f"]
    m = r["g"].shape[-1]
    feasible = (np.all(r["g"] <= opts.feasibility_tol, axis=1) if m else np.ones(F.shape, bool)) & np.isfinite(F)
    ok = (r["status"] == Status.OK) & feasible
    pool = ok if ok.any() else feasible
    if pool.any():
        return F, feasible, int(np.argmax(np.where(pool, sense * F, -np.inf))), ("ok" if ok.any() else "not_converged")
    viol = np.where(np.isfinite(r["g"]).all(axis=1), np.max(r["g"], axis=1, initial=0.0), np.inf)
    return F, feasible, int(np.argmin(viol)), "infeasible"


def optimize_many(problems: list[DesignProblem], opts: SolverOptions = SolverOptions()) -> list[dict]:
    """Solve many same-shaped problems (e.g. one per wing) in one vmapped program.

    The problems must share their static structure (variables, objective, constraints,
    method); their parameters, bounds and limits may differ. Sensitivities are not
    computed (use :func:`optimize` on one problem for those).

    Returns:
        Per problem ``{"x", "objective", "status", "metrics"}`` (SI).
    """
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *problems)
    u0s = jnp.stack([start_points(p, opts) for p in problems])
    scales = _scales(stacked, u0s[:, 0])
    r = jax.tree.map(np.asarray, _solve_many(stacked, u0s, scales, opts))
    sense = OBJECTIVES[problems[0].objective][1]
    out, best = [], []
    for i, p in enumerate(problems):
        ri = jax.tree.map(lambda a: a[i], r)
        F, _, k, status = _pick(ri, sense, float(scales[i]), opts)
        best.append(ri["u"][k])
        out.append({"objective": float(F[k]), "status": status, "u": ri["u"][k]})
    mets = jax.tree.map(np.asarray, _metrics_many(stacked, jnp.asarray(np.stack(best))))
    for i, (p, o) in enumerate(zip(problems, out)):
        x = np.asarray(p.to_x(jnp.asarray(o.pop("u"))))
        o["x"] = {v: float(x[j]) for j, v in enumerate(p.variables)}
        o["metrics"] = {f: float(getattr(mets, f)[i]) for f in mets.__dataclass_fields__ if f != "status"}
    return out


@eqx.filter_jit
def _scales(stacked, u):
    v = jax.vmap(lambda p, uu: jnp.abs(p.objective_value(p.metrics(uu))))(stacked, u)
    return jnp.where(jnp.isfinite(v) & (v > 0), v, 1.0)


@eqx.filter_jit
def _solve_many(stacked, u0s, scales, opts):
    # one flat vmap over (problem, start) pairs: the problem is gathered per element
    P, S = u0s.shape[:2]
    idx = jnp.repeat(jnp.arange(P), S)

    def one(i, u0):
        p = jax.tree.map(lambda a: a[i], stacked)
        return _one_start(p, u0, scales[i], opts)

    r = jax.vmap(one)(idx, u0s.reshape(P * S, -1))
    return jax.tree.map(lambda a: a.reshape(P, S, *a.shape[1:]), r)


@eqx.filter_jit
def _metrics_many(stacked, u):
    return jax.vmap(lambda p, uu: p.metrics(uu))(stacked, u)


def optimize(problem: DesignProblem, opts: SolverOptions = SolverOptions(), *, u_starts=None) -> DesignResult:
    """Solve a design problem: multi-start AL (vmapped), KKT polish, sensitivities.

    Arguments:
        problem: the :class:`DesignProblem`.
        opts: :class:`SolverOptions`.
        u_starts: optional (k, n) box-coordinate starts (default :func:`start_points`).

    Returns:
        A :class:`DesignResult`; ``status`` is ``ok`` only for a verified KKT point
        (``not_converged``: feasible but not verified; ``infeasible``: no start feasible).
    """
    t0 = time.perf_counter()
    u0s = start_points(problem, opts) if u_starts is None else jnp.asarray(u_starts, dtype=jnp.float64)
    u_base = u0s[0]
    scale = _scale(problem, u_base)
    r = jax.tree.map(np.asarray, _solve_starts(problem, u0s, jnp.asarray(scale), opts))
    sense = OBJECTIVES[problem.objective][1]
    F, feasible, k, status = _pick(r, sense, scale, opts)
    u, lam = jnp.asarray(r["u"][k]), jnp.asarray(r["lam"][k])
    sets = (r["at_lo"][k], r["at_hi"][k], r["active"][k])
    m = _metrics(problem, u)
    m0 = _metrics(problem, u_base)
    mets = {f: float(getattr(m, f)) for f in m.__dataclass_fields__ if f != "status"}
    mets["status"] = status_names(np.asarray(m.status)[None])[0]
    gP, gx = _sensitivities(problem, u, lam, jnp.asarray(scale))
    fac = -sense * scale
    opt_val = float(F[k])
    sens, elas = {}, {}
    for j, v in enumerate(problem.variables):
        x_j = float(problem.to_x(u)[j])
        sens[f"design:{v}"] = float(gx[j])
        elas[f"design:{v}"] = float(gx[j]) * x_j / opt_val
    for p in parameter_names(problem.base):
        if p in problem.variables:
            continue
        d = fac * float(PARAMETERS[p].where(gP.base))
        val = float(PARAMETERS[p].where(problem.base))
        sens[p] = d
        elas[p] = d * val / opt_val
    for i, c in enumerate(problem.constraint_names):
        d = fac * float(gP.limits[i])
        sens[f"limit:{c}"] = d
        elas[f"limit:{c}"] = d * float(problem.limits[i]) / opt_val
    for j, v in enumerate(problem.variables):
        for side, arr, g in (("lower", problem.lower, gP.lower), ("upper", problem.upper, gP.upper)):
            d = fac * float(g[j])
            sens[f"bound:{v}:{side}"] = d
            elas[f"bound:{v}:{side}"] = d * float(arr[j]) / opt_val
    x = np.asarray(problem.to_x(u))
    n_eval = len(u0s) * (opts.outer * (opts.inner + 1) + 4 * (opts.polish_steps * (problem.n + problem.m + 1) + 2))
    starts = [{"objective": float(F[i]) if np.isfinite(F[i]) else None, "status": status_names(r["status"][i : i + 1])[0], "feasible": bool(feasible[i]), "polished": bool(r["polished"][i])} for i in range(len(F))]
    return DesignResult(
        problem=problem,
        u=np.asarray(u),
        x={v: float(x[j]) for j, v in enumerate(problem.variables)},
        multipliers=np.asarray(lam),
        objective_initial=float(problem.objective_value(m0)),
        objective_optimum=opt_val,
        metrics=mets,
        constraints=_physical_constraints(problem, u, m, sets, opts.feasibility_tol),
        sensitivities=sens,
        elasticities=elas,
        status=status,
        starts=starts,
        evaluations=int(n_eval),
        wall_s=time.perf_counter() - t0,
        scale=scale,
        sets=sets,
    )


@eqx.filter_jit
def _polished_value(problem, u, lam, scale, sets, steps):
    u2, lam2, res = polish(problem, u, lam, scale, sets, steps)
    m = problem.metrics(u2)
    return problem.objective_value(m), res


def optimum_value(problem: DesignProblem, result: DesignResult, steps: int = 12):
    """F* of a (perturbed) problem by KKT Newton from ``result``'s optimum and active set.

    Used for finite-difference checks of the sensitivities: for a small change of a
    parameter or a limit the active set stays the same and Newton converges to the
    perturbed KKT point. Returns ``(F*, KKT residual)``.
    """
    sets = tuple(jnp.asarray(s) for s in result.sets)
    F, res = _polished_value(problem, jnp.asarray(result.u), jnp.asarray(result.multipliers), jnp.asarray(result.scale), sets, steps)
    return float(F), float(res)


def _grid_point(problem, u):
    f, g, m = problem.scaled(u, 1.0)
    return f, g, m.status


def grid_check(problem: DesignProblem, result: DesignResult, points: int = 200, *, progress=None, return_grid: bool = False):
    """Dense feasible grid search over the same box (2-variable problems).

    A points × points grid in box coordinates (log-spaced between the bounds for
    log-scaled variables). A grid point is feasible when every normalised
    constraint is ≤ 0 and its steady state is ``ok``.

    Returns:
        ``{"points", "feasible", "best_feasible", "best_design", "optimum",
        "relative_margin", "gradient_optimum_is_best"}``: the margin is
        (best grid objective − optimum)/|optimum| in the objective's sense (positive
        when a grid point beats the optimum); "is best" means margin ≤ 1e-3 (0.1 %).
    """
    if problem.n != 2:
        raise ValueError("grid_check needs a 2-variable problem")
    t = np.linspace(0.0, 1.0, points)
    U = np.stack(np.meshgrid(t, t, indexing="ij"), axis=-1).reshape(-1, 2)
    f, g, st = batched_map(_grid_point, problem, U, chunk=8192, progress=progress)
    sense = OBJECTIVES[problem.objective][1]
    F = -sense * f
    feas = np.all(g <= 0.0, axis=1) & (st == Status.OK) & np.isfinite(F)
    opt = result.objective_optimum
    if not feas.any():
        out = {"points": int(U.shape[0]), "feasible": 0, "best_feasible": None, "best_design": None, "optimum": opt, "relative_margin": None, "gradient_optimum_is_best": None if result.status == "infeasible" else True}
        return (out, None) if return_grid else out
    k = int(np.argmax(np.where(feas, sense * F, -np.inf)))
    margin = sense * (F[k] - opt) / abs(opt)
    x = np.asarray(problem.to_x(jnp.asarray(U[k])))
    out = {
        "points": int(U.shape[0]),
        "feasible": int(feas.sum()),
        "best_feasible": float(F[k]),
        "best_design": {v: float(x[j]) for j, v in enumerate(problem.variables)},
        "optimum": opt,
        "relative_margin": float(margin),
        "gradient_optimum_is_best": bool(margin <= 1e-3),
    }
    if return_grid:
        X = np.asarray(jax.vmap(problem.to_x)(jnp.asarray(U)))
        return out, {"x": X.reshape(points, points, 2), "objective": F.reshape(points, points), "feasible": feas.reshape(points, points)}
    return out


def check_sensitivities(problem: DesignProblem, result: DesignResult, rel_step: float = 1e-4) -> dict:
    """Central finite differences of every reported sensitivity.

    ``design:<v>`` entries (∂F/∂x at the optimum) difference the objective itself;
    parameter, ``limit:`` and ``bound:`` entries difference the *re-solved* optimum
    F*(θ ± h) (:func:`optimum_value`, KKT Newton from the optimum), so they test the
    envelope-theorem values. h = ``rel_step``·|θ|.

    Returns:
        ``{"entries": {name: {"autodiff", "finite_difference", "rel_error", "elasticity_error"}},
        "max_rel_error"`` (over entries with |elasticity| ≥ 1e-6), ``"max_elasticity_error"``,
        ``"checked"``}.
    """
    from ._vehicle import set_values, vehicle_metrics

    F0 = result.objective_optimum
    x_opt = jnp.asarray([result.x[v] for v in problem.variables])

    @eqx.filter_jit
    def objective_at(p, x):
        return p.objective_value(vehicle_metrics(set_values(p.base, p.variables, x), p.method, p.harmonics))

    def perturbed(name, h):
        if name.startswith("design:"):
            j = problem.variables.index(name[len("design:"):])
            return float(objective_at(problem, x_opt.at[j].add(h)))
        if name.startswith("limit:"):
            i = problem.constraint_names.index(name[len("limit:"):])
            p = eqx.tree_at(lambda q: q.limits, problem, problem.limits.at[i].add(h))
        elif name.startswith("bound:"):
            v, side = name[len("bound:"):].rsplit(":", 1)
            j = problem.variables.index(v)
            arr = problem.lower if side == "lower" else problem.upper
            p = eqx.tree_at(lambda q: q.lower if side == "lower" else q.upper, problem, arr.at[j].add(h))
        else:
            val = float(PARAMETERS[name].where(problem.base))
            p = eqx.tree_at(lambda q: q.base, problem, set_values(problem.base, (name,), [val + h]))
        return optimum_value(p, result)[0]

    def value_of(name):
        if name.startswith("design:"):
            return result.x[name[len("design:"):]]
        if name.startswith("limit:"):
            return float(problem.limits[problem.constraint_names.index(name[len("limit:"):])])
        if name.startswith("bound:"):
            v, side = name[len("bound:"):].rsplit(":", 1)
            j = problem.variables.index(v)
            return float((problem.lower if side == "lower" else problem.upper)[j])
        return float(PARAMETERS[name].where(problem.base))

    entries, rels, els = {}, [], []
    for name, ad in result.sensitivities.items():
        theta = value_of(name)
        h = rel_step * (abs(theta) if theta != 0 else 1.0)
        fd = (perturbed(name, h) - perturbed(name, -h)) / (2 * h)
        el_err = abs(fd - ad) * abs(theta) / abs(F0)
        rel = abs(fd - ad) / max(abs(ad), 1e-300)
        significant = abs(ad * theta / F0) >= 1e-6
        entries[name] = {"autodiff": ad, "finite_difference": fd, "rel_error": rel if significant else None, "elasticity_error": el_err}
        els.append(el_err)
        if significant:
            rels.append(rel)
    return {"entries": entries, "max_rel_error": max(rels) if rels else 0.0, "max_elasticity_error": max(els) if els else 0.0, "checked": len(entries), "rel_step": rel_step}
