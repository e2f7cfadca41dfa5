"""Independent checks of an optimum: a dense grid (2 variables), a local neighbourhood,
central differences of the sensitivities, and one derivative-free baseline."""

from __future__ import annotations

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import program
from ..sharding import batched_map
from ..status import Status
from ._problem import AbstractProblem
from ._solve import Result, parameter_values, reoptimized_value

__all__ = ["optimality_check", "grid_check", "local_check", "check_sensitivities", "nelder_mead"]


def _grid_point(problem, u):
    ev = problem.evaluate_u(u)
    return ev.objective, ev.inequality, ev.equality, ev.status


def _feasible(g, h, st, F, tol):
    ok = np.all(g <= 0.0, axis=1) if g.shape[1] else np.ones(len(F), bool)
    if h.shape[1]:
        ok &= np.all(np.abs(h) <= tol, axis=1)
    return ok & (st == Status.OK) & np.isfinite(F)


def grid_check(problem: AbstractProblem, result: Result, points: int = 200, *, progress=None, return_grid=False):
    """Dense points × points grid over the box of a 2-variable problem (log-spaced where log-scaled).

    Returns:
        ``{"kind": "grid", "points", "feasible", "best_feasible", "best_design", "optimum",
        "relative_margin", "gradient_optimum_is_best"}``: the margin is (best grid value −
        optimum)/|optimum| in the objective's sense (positive: a grid point beats the
        optimum); "is best" means a margin ≤ 1e-3.
    """
    if problem.n != 2:
        raise ValueError("grid_check needs a 2-variable problem")
    t = np.linspace(0.0, 1.0, points)
    U = np.stack(np.meshgrid(t, t, indexing="ij"), axis=-1).reshape(-1, 2)
    F, g, h, st = (np.asarray(a) for a in batched_map(_grid_point, problem, U, chunk=8192, progress=progress))
    g, h = g.reshape(len(U), -1), h.reshape(len(U), -1)
    feas = _feasible(g, h, st, F, 1e-9)
    sense = 1.0 if problem.maximize else -1.0
    out = {"kind": "grid", "points": int(len(U)), "feasible": int(feas.sum()), "optimum": result.objective}
    if not feas.any():
        out.update(best_feasible=None, best_design=None, relative_margin=None,
                   gradient_optimum_is_best=None if result.status == "infeasible" else True)
        return (out, None) if return_grid else out
    k = int(np.argmax(np.where(feas, sense * F, -np.inf)))
    margin = sense * (F[k] - result.objective) / abs(result.objective)
    x = np.asarray(problem.to_x(jnp.asarray(U[k])))
    out.update(best_feasible=float(F[k]), best_design={v: float(x[j]) for j, v in enumerate(problem.variables)},
               relative_margin=float(margin), gradient_optimum_is_best=bool(margin <= 1e-3))
    if return_grid:
        X = np.asarray(jax.vmap(problem.to_x)(jnp.asarray(U)))
        grid = {"x": X.reshape(points, points, 2), "objective": F.reshape(points, points),
                "feasible": feas.reshape(points, points)}
        return out, grid
    return out


@program
def _eval_many(problem, U):
    return jax.vmap(lambda u: _grid_point(problem, u))(U)


def local_check(problem: AbstractProblem, result: Result, *, n_dirs: int = 200, radii=(1e-2, 1e-3, 1e-4),
                seed: int = 0, tol: float = 1e-9) -> dict:
    """Probe feasible neighbours of the optimum for a better objective.

    Random unit directions in box coordinates, scaled by each radius, clipped to the box
    and kept where every constraint holds (equalities to ``tol``).

    Returns:
        ``{"kind": "local", "probed", "feasible", "better", "best_rel_change", "gradient_optimum_is_best"}``
        (``better``: neighbours better by more than 1e-12 relative).
    """
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_dirs, problem.n))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    U = np.clip(np.concatenate([result.u[None] + r * d for r in radii]), 0.0, 1.0)
    F, g, h, st = (np.asarray(a) for a in _eval_many(problem, jnp.asarray(U)))
    feas = _feasible(g.reshape(len(U), -1), h.reshape(len(U), -1), st, F, tol)
    sense = 1.0 if problem.maximize else -1.0
    rel = sense * (F[feas] - result.objective) / abs(result.objective)
    better = int((rel > 1e-12).sum())
    return {"kind": "local", "probed": int(len(U)), "feasible": int(feas.sum()), "better": better,
            "best_rel_change": float(rel.max()) if rel.size else None, "gradient_optimum_is_best": better == 0}


def optimality_check(problem: AbstractProblem, result: Result, *, grid_points: int = 200, progress=None) -> dict:
    """A dense grid for 2 variables (``grid_points`` > 0), a local neighbourhood otherwise."""
    if problem.n == 2 and grid_points > 0 and problem.p == 0:
        return grid_check(problem, result, grid_points, progress=progress)
    return local_check(problem, result)


def _perturb(problem, name, h):
    """The problem with the scalar leaf ``name`` (a :func:`parameter_values` key) moved by h."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(problem)
    leaves = []
    for path, val in flat:
        key = jax.tree_util.keystr(path).lstrip(".")
        if name == key:
            val = val + h
        elif name.startswith(key + "[") and eqx.is_inexact_array(val):
            idx = tuple(int(i) for i in name[len(key) + 1:-1].split(","))
            val = val.at[idx].add(h)
        leaves.append(val)
    return jax.tree_util.tree_unflatten(treedef, leaves)


SIGNIFICANT_ELASTICITY = 1e-6
"""|θ/F* dF*/dθ| below this: a sensitivity that does not matter (an inactive limit or bound, zero by
complementarity); :func:`check_sensitivities` reports no relative error for it."""


def elasticities(problem: AbstractProblem, result: Result) -> dict:
    """``{name: θ/F* dF*/dθ}`` of every sensitivity of ``result`` (the relative change of the optimum
    per relative change of θ)."""
    values = parameter_values(problem)
    return {name: ad * values[name] / result.objective for name, ad in result.sensitivities.items()}


def check_sensitivities(problem: AbstractProblem, result: Result, rel_step: float = 1e-4, names=None, *,
                        steps: int = 12, min_elasticity: float | None = None, progress=None) -> dict:
    """Central differences of the re-solved optimum F*(θ ± h) for each sensitivity.

    F*(θ ± h) comes from KKT Newton from the optimum with its active set
    (:func:`~flapjax.optimize.reoptimized_value`, ``steps`` Newton steps); h = ``rel_step``·|θ|.

    Arguments:
        names: the sensitivities to check (default: all of ``result.sensitivities``).
        min_elasticity: if given, entries with |θ/F* dF*/dθ| below it (an inactive limit or bound: zero by
            complementarity) are listed with ``finite_difference = None`` and not re-solved.
        progress: called with 1 after each entry (e.g. a progress bar's ``update``).

    Returns:
        ``{"entries": {name: {"autodiff", "finite_difference", "rel_error", "elasticity_error"}},
        "max_rel_error"`` (over entries with |elasticity| ≥ :data:`SIGNIFICANT_ELASTICITY`),
        ``"max_elasticity_error"``, ``"checked"`` (entries re-solved), ``"rel_step"``}.
    """
    values = parameter_values(problem)
    F0 = result.objective
    elastic = elasticities(problem, result)
    entries, rels, els = {}, [], []
    for name, ad in result.sensitivities.items():
        if names is not None and name not in names:
            continue
        theta = values[name]
        elasticity = elastic[name]
        if min_elasticity is not None and abs(elasticity) < min_elasticity:
            entries[name] = {"autodiff": ad, "finite_difference": None, "rel_error": None, "elasticity_error": None,
                             "elasticity": elasticity}
            continue
        h = rel_step * (abs(theta) if theta != 0 else 1.0)
        fp = reoptimized_value(_perturb(problem, name, h), result, steps)[0]
        fm = reoptimized_value(_perturb(problem, name, -h), result, steps)[0]
        fd = (fp - fm) / (2 * h)
        el_err = abs(fd - ad) * abs(theta) / abs(F0)
        significant = abs(elasticity) >= SIGNIFICANT_ELASTICITY
        rel = abs(fd - ad) / max(abs(ad), 1e-300)
        entries[name] = {"autodiff": ad, "finite_difference": fd, "rel_error": rel if significant else None,
                         "elasticity_error": el_err, "elasticity": elasticity}
        els.append(el_err)
        if significant:
            rels.append(rel)
        if progress is not None:
            progress(1)
    return {"entries": entries, "max_rel_error": max(rels) if rels else 0.0,
            "max_elasticity_error": max(els) if els else 0.0, "checked": len(els), "rel_step": rel_step}


def _simplex(z0, step: float):
    """The first simplex in z (u = (1 + sin z) / 2) with edges ``step`` in u along each axis (inward at the box)."""
    u0 = 0.5 * (1.0 + np.sin(z0))
    rows = [np.asarray(z0, np.float64)]
    for i in range(u0.size):
        u = u0.copy()
        u[i] = u0[i] + step if u0[i] + step <= 1.0 else u0[i] - step
        rows.append(np.arcsin(np.clip(2.0 * u - 1.0, -1.0, 1.0)))
    return np.stack(rows)


def nelder_mead(problem: AbstractProblem, u_starts, *, penalty: float = 100.0, max_evaluations: int = 4000,
                xatol: float = 1e-10, fatol: float = 1e-14, scale: float = 1.0, adaptive: bool = False,
                min_seconds: float = 0.0, step: float | None = None, progress: str | None = None) -> dict:
    """The derivative-free baseline: scipy Nelder-Mead on the same problem.

    It moves z with u = (1 + sin z)/2 (the box kept exactly) and minimises the exact
    penalty f̃ + penalty·(Σ|h| + Σ max(g, 0)), from each start in ``u_starts``.

    Budget. Each start gets ``max_evaluations``. With ``min_seconds > 0`` the run also gets at least that
    much wall time (all starts together): a simplex that converges or spends its evaluations before then
    is restarted from its best point (a fresh simplex around it) and continues, evaluations beyond
    ``max_evaluations`` included, until the time is spent. So a method compared with this baseline on
    "the same or less wall time and evaluations" gives it ``max_evaluations`` = its own count and
    ``min_seconds`` = its own wall time.

    Simplex. SciPy's default first simplex (5 % of each nonzero coordinate, 2.5e-4 where it is zero: the box's
    middle is z = 0) suits a start inside the box; ``step`` (box coordinates, a fraction of each variable's range)
    makes it ``u_0 + step e_i`` instead (``u_0 - step e_i`` where that leaves the box), for a search that must move
    far from its start.

    ``progress``: a description for a progress bar over the evaluations (default: none).

    Returns:
        ``{"objective", "design", "u", "violation", "evaluations", "wall_s", "best",
        "per_start", "history", "restarts"}`` (history: best merit after each evaluation of the best run;
        restarts: simplex restarts of all starts).
    """
    import scipy.optimize

    sign = -1.0 if problem.maximize else 1.0

    @jax.jit
    def merit(z):
        u = 0.5 * (1.0 + jnp.sin(z))
        ev = problem.evaluate_u(u)
        viol = jnp.sum(jnp.abs(ev.equality)) + jnp.sum(jnp.maximum(ev.inequality, 0.0))
        m = sign * ev.objective / scale + penalty * viol
        return jnp.where(jnp.isfinite(m) & (ev.status == Status.OK), m, 1e30), ev.objective, viol

    z0s = np.arcsin(np.clip(2.0 * np.asarray(u_starts) - 1.0, -1.0, 1.0))
    merit(jnp.asarray(z0s[0]))  # compile outside the timing
    runs, restarts = [], 0
    from ..progress import progress as _bar

    bar = _bar(total=int(max_evaluations) * len(z0s), desc=progress, unit="eval", disable=progress is None)
    t0 = time.perf_counter()
    for j, z0 in enumerate(z0s):
        hist, best_z = [], [np.asarray(z0, np.float64), np.inf]

        def fun(z):
            v = float(merit(np.asarray(z, np.float64))[0])  # a NumPy argument: no device_put op per call
            hist.append(v)
            bar.update(1)
            if v < best_z[1]:
                best_z[0], best_z[1] = np.array(z, np.float64), v
            return v

        def more_time():  # the last start runs on until min_seconds have passed
            return j == len(z0s) - 1 and time.perf_counter() - t0 < min_seconds

        z, nfev, message = np.asarray(z0, np.float64), 0, ""
        while True:
            left = int(max_evaluations) - nfev
            if left <= 0 and more_time():
                left = max(50, int(max_evaluations) // 10)
            elif left <= 0:
                break
            simplex = None if step is None or nfev else _simplex(z, float(step))
            sol = scipy.optimize.minimize(fun, z, method="Nelder-Mead",
                                          options=dict(xatol=xatol, fatol=fatol, maxfev=left, maxiter=left,
                                                       adaptive=adaptive, initial_simplex=simplex))
            nfev, message, z = nfev + int(sol.nfev), str(sol.message), best_z[0]
            if not more_time() and (sol.success or nfev >= int(max_evaluations)):
                break
            restarts += 1  # converged early, or its evaluations spent, with time left: a fresh simplex at its best
        _, F, viol = merit(jnp.asarray(z))
        runs.append(dict(u=0.5 * (1 + np.sin(z)), objective=float(F), violation=float(viol), evaluations=nfev,
                         history=np.minimum.accumulate(np.asarray(hist)), message=message))
    bar.close()
    wall = time.perf_counter() - t0
    viols = np.array([r["violation"] for r in runs])
    score = np.array([sign * r["objective"] if r["violation"] <= 1e-6 else np.inf for r in runs])
    best = int(np.argmin(score)) if np.isfinite(score).any() else int(np.argmin(viols))
    b = runs[best]
    x = np.asarray(problem.to_x(jnp.asarray(b["u"])))
    return {"objective": b["objective"], "design": {v: float(x[j]) for j, v in enumerate(problem.variables)},
            "u": b["u"], "violation": b["violation"], "evaluations": int(sum(r["evaluations"] for r in runs)),
            "wall_s": wall, "best": best, "message": b["message"], "history": b["history"], "restarts": restarts,
            "per_start": [{"objective": r["objective"], "violation": r["violation"], "evaluations": r["evaluations"]}
                          for r in runs]}
