"""Non-smooth, multimodal minimisation on the design-problem core: screened multi-start, BFGS with a
weak Wolfe line search, gradient sampling.

Made for objectives such as the closed-loop spectral radius max |eig(A - B K(θ))|: continuous,
differentiable almost everywhere, not differentiable at its minimisers (there eigenvalue moduli
tie: a non-smooth optimum usually has an active set of several moduli), and multimodal. Four
phases, each one compiled program over its points:

1. **Screen**: the merit (below) at ``screen`` random points of the box and the base design, one
   batch of value-only evaluations; the ``starts`` best (finite) points go on.
2. **BFGS with a weak Wolfe line search** from each of them (Lewis & Overton, "Nonsmooth
   optimization via quasi-Newton methods", Math. Program. 141, 2013; the BFGS phase of HANSO and
   HIFOO). On non-smooth functions BFGS builds an ill-conditioned inverse Hessian whose large
   eigenvalues follow the smooth directions (the "U-space") and whose small ones the kinks, and
   converges, typically R-linearly, to a non-smooth minimiser. What makes it work there is the
   line search: the *weak* Wolfe conditions

       f(z + t d) < f(z) + c1 t gᵀd   and   g(z + t d)ᵀd > c2 gᵀd,

   found by doubling and bisection of a bracket (never interpolation, which assumes smoothness);
   they always hold on an interval when f is bounded below, and they keep sᵀy > 0. The strong
   Wolfe conditions (|g(z + t d)ᵀd| <= c2 |gᵀd|) may hold nowhere near a kink. A run stops after
   ``max_iter`` iterations, when the line search finds no acceptable step (the usual end on a
   non-smooth function: the last Armijo point is taken), when d is no descent direction, or when
   the shortest convex combination of the gradients of its last ``n + 1`` iterates within
   ``eval_dist`` of the current one is below ``norm_tol`` (HANSO's non-smooth stationarity test).
3. **Gradient sampling** (Burke, Lewis & Overton, SIAM J. Optim. 15, 2005; Kiwiel, SIAM J. Optim. 18,
   2007) from the best ``sampling_starts`` BFGS ends: at each iteration the gradients at the point
   and at ``samples`` points uniform in the ball of radius ε around it; d = −(the shortest vector of
   their convex hull, a small QP on the simplex); an Armijo backtracking step along d, or, when
   ``|d| <= norm_tol`` or no step is found, ε ← ε / 10 (down to ``radius_min``).
4. **Stationarity check** at the best point: the gradients at it and at ``2 n`` points uniform in
   balls of radii ``check_radii``; the length of the shortest convex combination over the largest
   gradient length (in [0, 1]) is reported per radius. Near 0: 0 lies in the sampled
   ε-subdifferential, as at a non-smooth minimiser (where the gradients on the different sides of
   the kink cancel); near 1: the gradients agree, the point is not stationary at that radius.

The merit is the problem's minimised objective (``Evaluation.objective``, divided by ``scale``)
plus ``penalty`` times the ℓ1 violation Σ max(g, 0) + Σ|h|: an exact penalty (for a large enough
``penalty``, its minimisers are the constrained ones), which keeps the problem non-smooth but
unconstrained, as the method wants, and is the merit of the derivative-free baseline
(:func:`flapjax.optimize.nelder_mead`). An evaluation whose status is not OK, or is not finite, is
+inf (a line search steps back from it; the screen drops it). The box is kept exactly by the sine
transform u = (1 + sin z) / 2 of box coordinates, as in the baseline.

Why our own code: optimistix's BFGS takes a backtracking Armijo search (no curvature condition,
so sᵀy > 0 is not kept) or a trust region, and optax's L-BFGS a backtracking or a zoom line search
(the *strong* Wolfe conditions with cubic interpolation); neither has a weak Wolfe bracketing search,
gradient sampling or a non-smooth stationarity test, and none screens starts.

Evaluations: every evaluation of the model is counted, the screen's (value only), every line-search
trial, every sampled gradient and the check's (value and gradient counted once).

The points of each phase run one after another on the CPU (:func:`flapjax.linalg.mapped`: batched
LAPACK kernels, the DARE's solves and ``eig``, can wedge XLA:CPU's thread pool) and vmapped elsewhere
(where a lane that has stopped is computed and discarded while others run: in the wall time, not in
the count).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import program, timings
from ..linalg import mapped
from ..status import Status, status_names
from ._problem import AbstractProblem

__all__ = ["NonsmoothOptions", "NonsmoothResult", "minimize_nonsmooth", "min_norm_convex", "project_simplex",
           "weak_wolfe_bfgs", "gradient_sampling", "STOP_REASONS"]

STOP_REASONS = ("max_iter", "stationary", "line_search", "not_descent", "not_finite")
"""Why a BFGS run stopped (index = its code): the iteration cap; the non-smooth stationarity test
(or a vanishing gradient); the line search found no weak Wolfe step (the last Armijo point is taken);
the direction was not one of descent; the start's merit was not finite."""


class NonsmoothOptions(eqx.Module):
    """Static options of :func:`minimize_nonsmooth`.

    Fields:
        screen: random points screened (value only; the base design is screened too).
        spread: ``None``: screened points uniform in the box; a number: Gaussian around the base
            design with this standard deviation in box coordinates, clipped to the box.
        starts: best screened points BFGS runs from.
        max_iter: BFGS iterations per start; max_line_search: trials per line search.
        c1, c2: the weak Wolfe constants (0 < c1 < c2 < 1).
        norm_tol, eval_dist: the stationarity test (BFGS and gradient sampling).
        sampling_starts: best BFGS ends polished by gradient sampling (0: none).
        sampling_iter: gradient-sampling iterations; samples: sampled gradients per iteration
            (``None``: 2 n); radius, radius_min: the first and the smallest sampling radius (z).
        penalty: the exact-penalty weight of the constraints.
        scale: the objective is divided by it in the merit.
        seed: seed of the screen and the samples.
        feasibility_tol: the violation (max(g⁺, |h|)) up to which a point counts as feasible.
        check_radii: the radii (z) of the final stationarity check (empty: none).
    """

    screen: int = eqx.field(static=True, default=1024)
    spread: float | None = eqx.field(static=True, default=None)
    starts: int = eqx.field(static=True, default=8)
    max_iter: int = eqx.field(static=True, default=100)
    max_line_search: int = eqx.field(static=True, default=30)
    c1: float = eqx.field(static=True, default=1e-4)
    c2: float = eqx.field(static=True, default=0.5)
    norm_tol: float = eqx.field(static=True, default=1e-8)
    eval_dist: float = eqx.field(static=True, default=1e-4)
    sampling_starts: int = eqx.field(static=True, default=1)
    sampling_iter: int = eqx.field(static=True, default=10)
    samples: int | None = eqx.field(static=True, default=None)
    radius: float = eqx.field(static=True, default=1e-3)
    radius_min: float = eqx.field(static=True, default=1e-6)
    penalty: float = eqx.field(static=True, default=100.0)
    scale: float = eqx.field(static=True, default=1.0)
    seed: int = eqx.field(static=True, default=0)
    feasibility_tol: float = eqx.field(static=True, default=1e-6)
    check_radii: tuple = eqx.field(static=True, default=(1e-4, 1e-6))

    def __check_init__(self):
        if not 0.0 < self.c1 < self.c2 < 1.0:
            raise ValueError(f"weak Wolfe constants need 0 < c1 < c2 < 1, got c1={self.c1}, c2={self.c2}")
        if self.starts < 1 or self.screen < 0 or self.max_iter < 0:
            raise ValueError("starts >= 1, screen >= 0 and max_iter >= 0 are needed")


# ----------------------------------------------------------------------------- convex-hull QP


def project_simplex(v, mask=None):
    """Euclidean projection of ``v`` [k] onto the simplex {λ >= 0, Σλ = 1} (sort-based; Duchi et al. 2008);
    entries where ``mask`` is False are held at 0 (the simplex of the others)."""
    k = v.shape[-1]
    if mask is not None:
        v = jnp.where(mask, v, -1e30)
    s = jnp.sort(v)[::-1]
    css = jnp.cumsum(s) - 1.0
    idx = jnp.arange(1, k + 1, dtype=v.dtype)
    cond = s - css / idx > 0
    r = jnp.max(jnp.where(cond, jnp.arange(k), -1))
    tau = css[r] / (r.astype(v.dtype) + 1.0)
    return jnp.maximum(v - tau, 0.0)


def min_norm_convex(G, mask=None, iters: int = 300):
    """The shortest vector of the convex hull of the rows of ``G`` [k, n] (rows with ``mask`` False left
    out; at least one must be in): ``(λ [k], d = Gᵀλ)``, min |Gᵀλ|² over the simplex by accelerated
    projected gradient (FISTA, step 1 / |G Gᵀ|₂, ``iters`` steps, on rows scaled by the largest norm)."""
    k = G.shape[0]
    mask = jnp.ones((k,), bool) if mask is None else mask
    sc = jnp.maximum(jnp.max(jnp.where(mask, jnp.linalg.norm(G, axis=1), 0.0)), 1e-300)
    Gs = jnp.where(mask[:, None], G / sc, 0.0)
    M = Gs @ Gs.T
    # the largest eigenvalue of M by power iteration (plain jnp: no LAPACK kernel to wedge a batch,
    # flapjax.linalg), 5 % over it; the trace bounds it from above
    count = jnp.maximum(jnp.sum(mask).astype(G.dtype), 1.0)
    v = jax.lax.fori_loop(0, 30, lambda i, v: (M @ v) / jnp.maximum(jnp.linalg.norm(M @ v), 1e-300),
                          jnp.where(mask, 1.0, 0.0) / jnp.sqrt(count))
    L = jnp.maximum(jnp.minimum(1.05 * jnp.dot(v, M @ v), jnp.trace(M)), 1e-300)
    lam0 = jnp.where(mask, 1.0, 0.0) / count

    def step(c, _):
        lam, y, t = c
        lam1 = project_simplex(y - M @ y / L, mask)
        t1 = 0.5 * (1.0 + jnp.sqrt(1.0 + 4.0 * t * t))
        y1 = lam1 + (t - 1.0) / t1 * (lam1 - lam)
        return (lam1, y1, t1), None

    (lam, _, _), _ = jax.lax.scan(step, (lam0, lam0, jnp.asarray(1.0, G.dtype)), None, length=iters)
    return lam, G.T @ lam


# ----------------------------------------------------------------------------- BFGS (weak Wolfe)


def _weak_wolfe(vg, z, f, g, d, opts: NonsmoothOptions):
    """Weak Wolfe bracketing line search from z along d (Lewis & Overton 2013, Sec. 4.2).

    Returns ``(t, f_t, g_t, ok, trials)``: ``ok`` if both conditions hold at t; otherwise t is the
    last step that satisfied the Armijo condition (0 if none) with its value and gradient.
    """
    gd = jnp.dot(g, d)

    def cond(c):
        return (c[6] < opts.max_line_search) & ~c[7]

    def body(c):
        lo, hi, t, fa, ga, _, k, _ = c
        ft, gt = vg(z + t * d)
        finite = jnp.isfinite(ft) & jnp.all(jnp.isfinite(gt))
        armijo = finite & (ft < f + opts.c1 * t * gd)
        curv = jnp.dot(gt, d) > opts.c2 * gd
        done = armijo & curv
        lo1 = jnp.where(armijo & ~curv, t, lo)
        fa1 = jnp.where(armijo, ft, fa)
        ga1 = jnp.where(armijo, gt, ga)
        lo1 = jnp.where(done, t, lo1)
        hi1 = jnp.where(armijo, hi, t)
        t1 = jnp.where(jnp.isfinite(hi1), 0.5 * (lo1 + hi1), 2.0 * lo1)
        t_next = jnp.where(done, t, t1)
        return lo1, hi1, t_next, fa1, ga1, done, k + 1, done

    inf = jnp.asarray(jnp.inf, z.dtype)
    c0 = (jnp.zeros_like(f), inf, jnp.ones_like(f), f, g, jnp.asarray(False), jnp.asarray(0, jnp.int32),
          jnp.asarray(False))
    lo, _, t, fa, ga, ok, k, _ = jax.lax.while_loop(cond, body, c0)
    t_out = jnp.where(ok, t, lo)
    return t_out, fa, ga, ok, k


def weak_wolfe_bfgs(vg, z0, opts: NonsmoothOptions):
    """BFGS with the weak Wolfe line search from one start (traceable; map it over starts).

    Arguments:
        vg: ``z -> (f, ∇f)``; z0: the start [n]; opts: :class:`NonsmoothOptions`.

    Returns:
        dict ``z``, ``f``, ``g`` (at the end), ``iterations``, ``evaluations``, ``stop``
        (index into :data:`STOP_REASONS`) and ``stationarity`` (the last test's shortest convex
        combination of recent gradients).
    """
    n = z0.shape[0]
    nb = n + 1  # gradients kept for the stationarity test
    f0, g0 = vg(z0)
    finite0 = jnp.isfinite(f0) & jnp.all(jnp.isfinite(g0))
    g0 = jnp.where(jnp.isfinite(g0), g0, 0.0)
    eye = jnp.eye(n, dtype=z0.dtype)

    def cond(c):
        return (c["k"] < opts.max_iter) & (c["stop"] < 0)

    def body(c):
        z, f, g, H = c["z"], c["f"], c["g"], c["H"]
        d = -H @ g
        gd = jnp.dot(g, d)
        descent = gd < 0
        t, ft, gt, ok, trials = _weak_wolfe(vg, z, f, g, jnp.where(descent, d, 0.0), opts)
        moved = descent & (t > 0)
        s = jnp.where(moved, t * d, 0.0)
        z1 = z + s
        f1 = jnp.where(moved, ft, f)
        g1 = jnp.where(moved, gt, g)
        y = g1 - g
        sy = jnp.dot(s, y)
        upd = moved & ok & (sy > 0)
        # the first update scales H0 = (sᵀy / yᵀy) I (Nocedal & Wright eq. (6.20))
        Hs = jnp.where(~c["scaled"] & upd, eye * sy / jnp.maximum(jnp.dot(y, y), 1e-300), H)
        r = 1.0 / jnp.where(upd, sy, 1.0)
        V = eye - r * jnp.outer(s, y)
        H1 = jnp.where(upd, V @ Hs @ V.T + r * jnp.outer(s, s), H)
        # the stationarity test on the recent gradients within eval_dist of z1
        i = c["k"] % nb
        Zb = c["Zb"].at[i].set(z1)
        Gb = c["Gb"].at[i].set(g1)
        fill = c["fill"].at[i].set(True)
        near = fill & (jnp.max(jnp.abs(Zb - z1[None]), axis=1) <= opts.eval_dist)
        _, dmin = min_norm_convex(Gb, near)
        dn = jnp.linalg.norm(dmin)
        stop = jnp.where(~descent, 3, jnp.where(~ok, 2, jnp.where(dn <= opts.norm_tol, 1, -1)))
        return dict(z=z1, f=f1, g=g1, H=H1, k=c["k"] + 1, evals=c["evals"] + trials, stop=stop.astype(jnp.int32),
                    Zb=Zb, Gb=Gb, fill=fill, dn=dn, scaled=c["scaled"] | upd)

    c0 = dict(z=z0, f=f0, g=g0, H=eye, k=jnp.asarray(0, jnp.int32), evals=jnp.asarray(1, jnp.int32),
              stop=jnp.where(finite0, -1, 4).astype(jnp.int32),
              Zb=jnp.zeros((nb, n), z0.dtype).at[0].set(z0), Gb=jnp.zeros((nb, n), z0.dtype).at[0].set(g0),
              fill=jnp.zeros((nb,), bool).at[0].set(True), dn=jnp.linalg.norm(g0), scaled=jnp.asarray(False))
    c0["stop"] = jnp.where(finite0 & (c0["dn"] <= opts.norm_tol), 1, c0["stop"]).astype(jnp.int32)
    c = jax.lax.while_loop(cond, body, c0)
    stop = jnp.where(c["stop"] < 0, 0, c["stop"])
    return dict(z=c["z"], f=c["f"], g=c["g"], iterations=c["k"], evaluations=c["evals"], stop=stop,
                stationarity=c["dn"])


# ----------------------------------------------------------------------------- gradient sampling


def gradient_sampling(vg, z0, key, opts: NonsmoothOptions):
    """Gradient sampling from one point (traceable; map it over points).

    Arguments:
        vg: ``z -> (f, ∇f)``; z0: the start [n]; key: a PRNG key; opts: :class:`NonsmoothOptions`.

    Returns:
        dict ``z``, ``f``, ``iterations``, ``evaluations``, ``radius`` (the last ε) and
        ``stationarity`` (|d| at it).
    """
    n = z0.shape[0]
    m = opts.samples if opts.samples is not None else 2 * n
    f0, g0 = vg(z0)
    g0 = jnp.where(jnp.isfinite(g0), g0, 0.0)
    vgs = lambda Z: mapped(vg, Z)  # noqa: E731

    def ball(key, eps):
        k1, k2 = jax.random.split(key)
        v = jax.random.normal(k1, (m, n), z0.dtype)
        v = v / jnp.linalg.norm(v, axis=1, keepdims=True)
        r = jax.random.uniform(k2, (m, 1), z0.dtype) ** (1.0 / n)
        return eps * r * v

    def cond(c):
        return (c["k"] < opts.sampling_iter) & ~c["done"]

    def body(c):
        z, f, g, eps = c["z"], c["f"], c["g"], c["eps"]
        key, sub = jax.random.split(c["key"])
        fs, Gs = vgs(z[None] + ball(sub, eps))
        good = jnp.isfinite(fs) & jnp.all(jnp.isfinite(Gs), axis=1)
        G = jnp.concatenate([g[None], jnp.where(good[:, None], Gs, 0.0)])
        _, dvec = min_norm_convex(G, jnp.concatenate([jnp.asarray([True]), good]))
        dn = jnp.linalg.norm(dvec)
        small = dn <= opts.norm_tol
        d = -dvec

        def ls_cond(s):
            return (s[1] < opts.max_line_search) & ~s[2]

        def ls_body(s):  # Armijo backtracking along d (Burke, Lewis & Overton 2005, step 3)
            t, k, _, ft, gt = s
            f1, g1 = vg(z + t * d)
            ok = jnp.isfinite(f1) & jnp.all(jnp.isfinite(g1)) & (f1 < f - opts.c1 * t * dn * dn)
            return jnp.where(ok, t, 0.5 * t), k + 1, ok, jnp.where(ok, f1, ft), jnp.where(ok, g1, gt)

        t, trials, found, ft, gt = jax.lax.while_loop(
            ls_cond, ls_body, (jnp.ones_like(f), jnp.asarray(0, jnp.int32), small, f, g))
        take = ~small & found
        eps1 = jnp.where(take, eps, eps * 0.1)
        done = eps1 < opts.radius_min
        return dict(z=jnp.where(take, z + t * d, z), f=jnp.where(take, ft, f), g=jnp.where(take, gt, g),
                    eps=jnp.where(done, eps, eps1), key=key, k=c["k"] + 1, evals=c["evals"] + m + trials, dn=dn,
                    done=done)

    c0 = dict(z=z0, f=f0, g=g0, eps=jnp.asarray(opts.radius, z0.dtype), key=key, k=jnp.asarray(0, jnp.int32),
              evals=jnp.asarray(1, jnp.int32), dn=jnp.linalg.norm(g0), done=~jnp.isfinite(f0))
    c = jax.lax.while_loop(cond, body, c0)
    return dict(z=c["z"], f=c["f"], iterations=c["k"], evaluations=c["evals"], radius=c["eps"], stationarity=c["dn"])


# ----------------------------------------------------------------------------- on a design problem


def _merit(problem: AbstractProblem, z, opts: NonsmoothOptions):
    u = 0.5 * (1.0 + jnp.sin(z))
    ev = problem.evaluate_u(u)
    sign = -1.0 if problem.maximize else 1.0
    viol = jnp.sum(jnp.abs(ev.equality)) + jnp.sum(jnp.maximum(ev.inequality, 0.0))
    m = sign * ev.objective / opts.scale + opts.penalty * viol
    return jnp.where(jnp.isfinite(m) & (ev.status == Status.OK), m, jnp.inf)


def _vg(problem, opts):
    return lambda z: jax.value_and_grad(lambda v: _merit(problem, v, opts))(z)


# every phase maps its points with flapjax.linalg.mapped: vmapped off the CPU, one after another on it, where
# batched LAPACK kernels (the DARE's solves, eig) can wedge XLA's thread pool (flapjax.linalg)


@program(what="the non-smooth screen")
def _screen(problem, Z, opts):
    return mapped(lambda z: _merit(problem, z, opts), Z)


@program(what="the non-smooth BFGS runs")
def _bfgs(problem, Z0, opts):
    return mapped(lambda z: weak_wolfe_bfgs(_vg(problem, opts), z, opts), Z0)


@program(what="the gradient sampling")
def _sampling(problem, Z0, keys, opts):
    return mapped(lambda zk: gradient_sampling(_vg(problem, opts), zk[0], zk[1], opts), (Z0, keys))


@program(what="the stationarity check")
def _check(problem, z, key, opts):
    n = z.shape[0]
    vg = _vg(problem, opts)
    out = []
    for j, r in enumerate(opts.check_radii):
        k1, k2 = jax.random.split(jax.random.fold_in(key, j))
        v = jax.random.normal(k1, (2 * n, n), z.dtype)
        v = v / jnp.linalg.norm(v, axis=1, keepdims=True) * (jax.random.uniform(k2, (2 * n, 1), z.dtype) ** (1.0 / n))
        _, G = mapped(vg, jnp.concatenate([z[None], z[None] + r * v]))
        good = jnp.all(jnp.isfinite(G), axis=1)
        _, d = min_norm_convex(jnp.where(good[:, None], G, 0.0), good)
        out.append(jnp.linalg.norm(d) / jnp.maximum(jnp.max(jnp.where(good, jnp.linalg.norm(G, axis=1), 0.0)), 1e-300))
    return jnp.stack(out) if out else jnp.zeros((0,))


@program(what="the evaluation at the non-smooth optimum")
def _final(problem, u):
    ev = problem.evaluate_u(u)
    return ev


def _z_of(u):
    return np.arcsin(np.clip(2.0 * np.asarray(u, np.float64) - 1.0, -1.0, 1.0))


def _u_of(z):
    return 0.5 * (1.0 + np.sin(np.asarray(z, np.float64)))


def _timed(fn, *args):
    with timings() as log:
        out = fn(*args)
    run = sum(t.run_s for t in log)
    comp = sum(t.trace_s + t.compile_s for t in log)
    return jax.tree.map(np.asarray, out), run, comp


@dataclasses.dataclass
class NonsmoothResult:
    """The result of :func:`minimize_nonsmooth` (host-side).

    Attributes:
        problem: the problem; u, x, design: the best point (box coordinates, SI, by name).
        objective: the physical objective there; report: its ``Evaluation.report``; merit: the
            minimised merit (objective / scale + penalty × ℓ1 violation); violation: max(g⁺, |h|).
        objective_initial: the objective at the base design.
        status: ``"ok"`` (model status OK and feasible), ``"infeasible"`` or the model's status.
        stationarity: ``{radius: relative length}`` of the final check (the shortest convex combination
            of the gradients sampled within the radius (z), over the longest of them).
        starts: per BFGS start: the screened merit, the merit at its end, iterations, evaluations,
            why it stopped (:data:`STOP_REASONS`), its objective and status.
        evaluations: every model evaluation (screen + BFGS + sampling); evaluations_by_phase.
        wall_s, compile_s: run and compile seconds (all phases).
        info: the problem's :meth:`~flapjax.optimize.AbstractProblem.info` at the best point.
    """

    problem: AbstractProblem
    u: np.ndarray
    x: np.ndarray
    design: dict
    objective: float
    report: float
    merit: float
    violation: float
    objective_initial: float
    status: str
    stationarity: dict
    starts: list
    evaluations: int
    evaluations_by_phase: dict
    wall_s: float
    compile_s: float
    info: dict
    method: str = "screen + BFGS (weak Wolfe) + gradient sampling"

    @property
    def verified(self) -> bool:
        """Never: a non-smooth minimiser has no KKT system to verify (see ``stationarity``)."""
        return False

    @property
    def sensitivities(self) -> dict:
        """None: the optimal value is not differentiable at a non-smooth minimiser."""
        return {}

    def summary(self) -> dict:
        """The standard design keys of a summary.json."""
        return {"objective": self.objective, "objective_initial": self.objective_initial, "design": self.design,
                "constraints": {}, "sensitivities": {}, "evaluations": self.evaluations, "wall_s": self.wall_s,
                "compile_s": self.compile_s, "status": self.status, "verified": False, "starts": self.starts,
                "method": self.method, "stationarity": self.stationarity,
                "evaluations_by_phase": self.evaluations_by_phase}


def minimize_nonsmooth(problem: AbstractProblem, opts: NonsmoothOptions = NonsmoothOptions(), *, x0=None,
                       u_starts=None) -> NonsmoothResult:
    """Minimise a non-smooth, multimodal design problem: screen, BFGS (weak Wolfe), gradient sampling.

    Arguments:
        problem: any :class:`~flapjax.optimize.AbstractProblem` (constraints by the exact penalty).
        opts: :class:`NonsmoothOptions`.
        x0: the base design (default ``problem.initial()``), always screened.
        u_starts: optional box-coordinate points [k, n] screened instead of the random ones (the
            base design is added).

    Returns:
        :class:`NonsmoothResult`; the best point by merit over every BFGS end and sampling end.
    """
    x0 = problem.initial() if x0 is None else jnp.asarray(x0, jnp.float64)
    u_base = np.clip(np.asarray(problem.to_u(x0)), 0.0, 1.0)
    n = problem.n
    key = jax.random.PRNGKey(opts.seed)
    k_screen, k_samp, k_check = jax.random.split(key, 3)
    if u_starts is not None:
        U = np.asarray(u_starts, np.float64).reshape(-1, n)
    elif opts.spread is None:
        U = np.asarray(jax.random.uniform(k_screen, (opts.screen, n), dtype=jnp.float64))
    else:
        U = np.clip(u_base + opts.spread * np.asarray(jax.random.normal(k_screen, (opts.screen, n), jnp.float64)),
                    0.0, 1.0)
    U = np.concatenate([u_base[None], U])
    Z = _z_of(U)
    fs, t_screen, c_screen = _timed(_screen, problem, jnp.asarray(Z), opts)
    fs = np.where(np.isfinite(fs), fs, np.inf)
    order = np.argsort(fs, kind="stable")
    k = min(opts.starts, len(order))
    pick = order[:k]
    if k < opts.starts:  # a fixed batch (one program per option set): repeat the best
        pick = np.concatenate([pick, np.repeat(pick[:1], opts.starts - k)])
    runs, t_bfgs, c_bfgs = _timed(_bfgs, problem, jnp.asarray(Z[pick]), opts)
    f_end = np.where(np.isfinite(runs["f"]), runs["f"], np.inf)
    cand_z, cand_f = list(runs["z"]), list(f_end)
    ev_samp, t_samp, c_samp = 0, 0.0, 0.0
    ns = min(opts.sampling_starts, opts.starts)
    if ns > 0 and opts.sampling_iter > 0:
        best = np.argsort(f_end, kind="stable")[:ns]
        keys = jax.random.split(k_samp, ns)
        gs, t_samp, c_samp = _timed(_sampling, problem, jnp.asarray(runs["z"][best]), keys, opts)
        ev_samp = int(np.sum(gs["evaluations"]))
        for j, b in enumerate(best):
            fj = float(gs["f"][j]) if np.isfinite(gs["f"][j]) else np.inf
            cand_z.append(gs["z"][j])
            cand_f.append(fj)
    i = int(np.argmin(cand_f))
    u = np.clip(_u_of(cand_z[i]), 0.0, 1.0)
    ev, t_fin, c_fin = _timed(_final, problem, jnp.asarray(u))
    stat, t_chk, c_chk = _timed(_check, problem, jnp.asarray(_z_of(u)), k_check, opts)
    ev0 = _final(problem, jnp.asarray(u_base))
    g, h = np.asarray(ev.inequality).ravel(), np.asarray(ev.equality).ravel()
    viol = float(max(np.max(np.maximum(g, 0.0), initial=0.0), np.max(np.abs(h), initial=0.0)))
    st = int(ev.status)
    status = (status_names(np.asarray([st]))[0] if st != Status.OK else
              ("ok" if viol <= opts.feasibility_tol and np.isfinite(float(ev.objective)) else "infeasible"))
    x = np.asarray(problem.to_x(jnp.asarray(u)))
    starts = []
    for j in range(opts.starts):
        uj = np.clip(_u_of(runs["z"][j]), 0.0, 1.0)
        starts.append({"screened_merit": float(fs[pick[j]]) if np.isfinite(fs[pick[j]]) else None,
                       "merit": float(f_end[j]) if np.isfinite(f_end[j]) else None,
                       "iterations": int(runs["iterations"][j]), "evaluations": int(runs["evaluations"][j]),
                       "stop": STOP_REASONS[int(runs["stop"][j])], "stationarity": float(runs["stationarity"][j]),
                       "status": "ok" if np.isfinite(f_end[j]) else "failed", "u": uj.tolist()})
    by_phase = {"screen": int(len(U)), "bfgs": int(np.sum(runs["evaluations"])), "sampling": ev_samp,
                "check": len(opts.check_radii) * (2 * n + 1) + 2}  # + the evaluations at the optimum and the base
    return NonsmoothResult(problem=problem, u=u, x=x, design={v: float(x[j]) for j, v in enumerate(problem.variables)},
                           objective=float(ev.objective), report=float(ev.report), merit=float(cand_f[i]),
                           violation=viol, objective_initial=float(ev0.objective), status=status,
                           stationarity={f"{r:g}": float(v) for r, v in zip(opts.check_radii, np.asarray(stat))},
                           starts=starts, evaluations=int(sum(by_phase.values())), evaluations_by_phase=by_phase,
                           wall_s=t_screen + t_bfgs + t_samp + t_fin + t_chk,
                           compile_s=c_screen + c_bfgs + c_samp + c_fin + c_chk, info=problem.info(x))
