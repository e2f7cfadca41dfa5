"""The LQR weights of a vehicle co-design re-designed at a held physical design (``[design] weight_redesigns``).

Why. The hover power does not depend on the LQR weight groups; only the ``spectral_radius`` constraint does,
and weakly: at the four-bar's augmented-Lagrangian optimum (1.4037 W) the constraint's gradient in the four free
weight groups is 6e-4 to 0.11 (box coordinates) against 1.5 and 1.6 in L2/L1 and L4/L1, so the AL's L-BFGS
steps leave the weights where they started (the sequential design's, chosen for the base vehicle). There the
radius binds (0.9490 against the 0.95 limit: a simple real eigenvalue, the next modulus 0.898) although other
weights at the same physical design give 0.9006 (the smooth radius minimised over the weight box, A and B
held), and along three of the four free groups the radius is concave: no KKT point lies near, and the damped
KKT polish stalled (docs/development.md, "Why the four-bar polish stalled").

What. :func:`redesign_weights` minimises the smooth spectral radius of the constraint
(:meth:`~flapjax.design.VehicleDesignProblem.lqr_radius`, the same sharpness) over the problem's weight box at
the physical design of ``x``, with that design's scaled per-wingbeat map (A, B) held: the LQR alone (a DARE and
an eigenvalue problem per evaluation), no hover solve. Multi-start L-BFGS-B (scipy, bounds) from the current
weights, identity weights and seeded uniform draws in the box; the best end is taken where it lowers the
radius. The physical variables are untouched, so the power is too and a feasible design stays feasible.

Why SciPy's L-BFGS-B: this is a smooth problem in six to seven bounded variables with no constraints,
evaluated in milliseconds (a DARE and an eigenvalue problem); optimistix has no bounded quasi-Newton, and
the core's augmented Lagrangian (:func:`flapjax.optimize.solve`) would add its multiplier loop and
compile for nothing. The radius is the constraint's own, so what the polish then sees
is what was minimised.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["redesign_weights"]


@jax.jit
def _radius_and_gradient(problem, x, A, B):
    """The smooth radius at ``x`` on ``(A, B)``, its gradient in the weight entries of ``x``, and the exact radius."""
    k = len(problem.setup.physical)

    def f(w):
        val, (exact, _) = problem.lqr_radius(jnp.concatenate([x[:k], w]), A, B)
        return val, exact

    (val, exact), g = jax.value_and_grad(f, has_aux=True)(x[k:])
    return val, g, exact


def redesign_weights(problem, x, *, A=None, B=None, random_starts: int = 6, seed: int = 0, max_iter: int = 200):
    """The LQR weight groups of ``x`` re-optimised with its physical variables held (module docstring).

    Arguments:
        problem: a :class:`~flapjax.design.VehicleDesignProblem` with weight groups among its variables.
        x: a design (SI and log-weights, :attr:`~flapjax.design.VehicleDesignProblem.variables` order).
        A, B: the scaled per-wingbeat map at ``x``'s physical design (default: from its hover solve).
        random_starts, seed: the seeded uniform starts in the weight box (besides the current and identity weights).
        max_iter: L-BFGS-B iterations per start.

    Returns:
        ``(x_new, report)``: ``x`` with the best weights found (``x`` itself where none lowers the smooth radius),
        and a dict ``spectral_radius_smooth_before`` / ``_after``, ``spectral_radius_before`` / ``_after`` (exact),
        ``weights`` (name -> log-weight), ``starts``, ``lqr_evaluations``, ``model_evaluations`` (the hover solves
        for A and B: 1, or 0 where they were given), ``wall_s``.
    """
    from scipy.optimize import minimize

    from ._problem import _outputs_at

    t0 = time.perf_counter()
    x = np.asarray(x, np.float64)
    k = len(problem.setup.physical)
    lo, hi = np.asarray(problem.lower, np.float64)[k:], np.asarray(problem.upper, np.float64)[k:]
    solves = 0
    if A is None or B is None:
        o = _outputs_at(problem, jnp.asarray(x))
        A, B, solves = o["A"], o["B"], 1
    A, B = jnp.asarray(A, jnp.float64), jnp.asarray(B, jnp.float64)
    count = [0]

    def fun(w):
        count[0] += 1
        val, g, _ = _radius_and_gradient(problem, jnp.asarray(np.concatenate([x[:k], w])), A, B)
        return float(val), np.asarray(g, np.float64)

    def exact(w):
        return float(_radius_and_gradient(problem, jnp.asarray(np.concatenate([x[:k], w])), A, B)[2])

    rho0 = fun(x[k:])[0]
    best_w, best = x[k:].copy(), rho0
    rng = np.random.default_rng(seed)
    starts = [x[k:], np.zeros_like(lo)] + list(rng.uniform(lo, hi, (int(random_starts), lo.size)))
    for w0 in starts:
        r = minimize(fun, np.clip(w0, lo, hi), jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi)),
                     options=dict(maxiter=int(max_iter)))
        if np.isfinite(r.fun) and r.fun < best:
            best_w, best = np.clip(r.x, lo, hi), float(r.fun)
    report = {"spectral_radius_smooth_before": rho0, "spectral_radius_smooth_after": best,
              "spectral_radius_before": exact(x[k:]), "spectral_radius_after": exact(best_w),
              "weights": {n: float(v) for n, v in zip(problem.weight_names, best_w)}, "starts": len(starts),
              "lqr_evaluations": count[0], "model_evaluations": solves, "wall_s": time.perf_counter() - t0}
    return np.concatenate([x[:k], best_w]), report
