"""Config-driven design sweeps: many designs, evaluated as sharded batches in resumable chunks.

A ``[sweep]`` table varies any :data:`~flapjax.design.PARAMETERS` path as a
product grid (``[sweep.grid]``), a zipped list (``[sweep.zip]``, one axis of the
product) and/or seeded random samples (``[sweep.random]`` ranges). Every design
is evaluated on every selected wing by one vmapped, sharded program per chunk
(:func:`flapjax.sharding.batched_map`), with the elasticities of mean lift and
electrical power with respect to each swept parameter (forward-mode ``jacfwd``).
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from ..sharding import batched_map
from ..status import Status
from ._bench import METRIC_NAMES, ActuatorBench, set_values, bench_metrics

__all__ = ["expand", "evaluate_designs", "pareto_mask", "feasible_mask"]


def expand(sweep: dict, base_values: dict[str, float]) -> tuple[tuple[str, ...], np.ndarray]:
    """The designs of a ``[sweep]`` table as rows.

    Grid axes and the zipped axis form a product; random designs (uniform, or
    log-uniform for positive ranges when ``log_uniform``) are appended. Paths a
    row does not vary keep their base value.

    Returns:
        ``(paths, X)`` with X of shape (designs, len(paths)), SI.
    """
    grid, zipped, rnd = sweep["grid"], sweep["zip"], sweep["random"]
    paths = tuple(grid) + tuple(zipped) + tuple(rnd)
    rows = []
    axes = [[(p, v) for v in vals] for p, vals in grid.items()]
    if zipped:
        n = len(next(iter(zipped.values())))
        axes.append([tuple((p, zipped[p][i]) for p in zipped) for i in range(n)])
    if axes:
        for combo in itertools.product(*axes):
            d = dict(base_values)
            for item in combo:
                for p, v in (item if isinstance(item[0], tuple) else (item,)):
                    d[p] = v
            rows.append([d[p] for p in paths])
    X = np.asarray(rows, dtype=np.float64).reshape(-1, len(paths))
    if rnd and sweep["random_samples"]:
        rng = np.random.default_rng(sweep["seed"])
        R = np.empty((sweep["random_samples"], len(paths)))
        for j, p in enumerate(paths):
            if p in rnd:
                lo, hi = rnd[p]
                t = rng.random(sweep["random_samples"])
                R[:, j] = lo * (hi / lo) ** t if (sweep["log_uniform"] and lo > 0) else lo + t * (hi - lo)
            else:
                R[:, j] = base_values[p]
        X = np.concatenate([X, R])
    return paths, X


def _point(benches, element, *, paths, method):
    i, x = element
    v = jax.tree.map(lambda a: a[i], benches)

    def metrics(x_):
        return bench_metrics(set_values(v, paths, x_), method)

    m = metrics(x)
    jac = jax.jacfwd(lambda x_: (lambda mm: jnp.stack([mm.lift_mean_N, mm.power_electrical_W]))(metrics(x_)))(x)
    el = jac * x[None, :] / jnp.stack([m.lift_mean_N, m.power_electrical_W])[:, None]
    return m, el


def evaluate_designs(benches: ActuatorBench, paths: tuple[str, ...], X: np.ndarray, wing_index: np.ndarray, *, method: str = "harmonic", chunk: int = 4096, progress=None) -> dict:
    """Metrics and elasticities of designs ``X`` on wings ``wing_index`` (one row each).

    Arguments:
        benches: base benches stacked along a leading wing axis.
        paths: the swept parameter paths (columns of X). X: (n, k) SI values.
        wing_index: (n,) which base bench each row modifies.
        method: ``"harmonic"`` or ``"analytic"``. chunk: elements per compiled call.

    Returns:
        ``{metric: (n,), "status": (n,), "elasticity_lift": (n, k), "elasticity_power": (n, k)}``
        as numpy arrays.
    """
    fn = functools.partial(_point, paths=tuple(paths), method=method)
    m, el = batched_map(fn, benches, (np.asarray(wing_index, dtype=np.int32), np.asarray(X, dtype=np.float64)), chunk=chunk, progress=progress)
    out = {k: np.asarray(getattr(m, k)) for k in METRIC_NAMES}
    out["status"] = np.asarray(m.status)
    out["elasticity_lift"] = np.asarray(el[:, 0, :])
    out["elasticity_power"] = np.asarray(el[:, 1, :])
    return out


def feasible_mask(res: dict, constraints: dict, drive: str = "voltage") -> np.ndarray:
    """Designs meeting the ``[design.constraints]`` limits (SI) with an ``ok`` steady state."""
    ok = res["status"] == Status.OK
    if drive == "voltage":
        ok &= res["drive_amplitude"] <= constraints["voltage_max"] * (1 + 1e-12)
        ok &= res["current_peak_A"] <= constraints["current_max"]
    ok &= res["amplitude_rad"] >= constraints["amplitude_min"]
    ok &= res["amplitude_rad"] <= constraints["amplitude_max"]
    ok &= res["lift_mean_N"] >= constraints["lift_min"]
    return ok


def pareto_mask(lift: np.ndarray, power: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Non-dominated designs among ``candidates`` for (maximum lift, minimum power).

    Sort by power (ascending); a design is on the front when its lift exceeds every
    lift of the designs needing less power. O(n log n).
    """
    idx = np.flatnonzero(candidates)
    mask = np.zeros(lift.shape, dtype=bool)
    if idx.size == 0:
        return mask
    order = idx[np.lexsort((-lift[idx], power[idx]))]
    ls = lift[order]
    before = np.maximum.accumulate(np.concatenate([[-np.inf], ls[:-1]]))
    mask[order[ls > before]] = True
    return mask
