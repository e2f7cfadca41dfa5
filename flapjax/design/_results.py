"""What a design study reports about an optimum, in the names users see.

The optimisation core (:func:`flapjax.optimize.solve`) keys the envelope-theorem
sensitivities dF*/dθ by pytree paths of the problem (``base.actuator.motor.resistance_ohm``,
``limits[1]``, ``lower[0]``). A design study names them as the config does:
parameter paths (``actuator.motor.resistance``), ``limit:<constraint>``,
``bound:<variable>:<lower|upper>``, and ``design:<variable>`` (∂F/∂x at the optimum).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import program
from ..optimize import check_sensitivities as _core_check
from ._problem import CONSTRAINTS, DesignProblem
from ._bench import PARAMETERS, parameter_names

__all__ = ["sensitivity_keys", "named_sensitivities", "check_named_sensitivities", "physical_constraints"]


def sensitivity_keys(problem: DesignProblem) -> dict[str, str]:
    """``{user name: core leaf path}`` for every fixed parameter, constraint limit and bound."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(problem)
    keys = jax.tree_util.tree_unflatten(treedef, [jax.tree_util.keystr(p).lstrip(".") for p, _ in flat])
    out = {p: PARAMETERS[p].where(keys.base) for p in parameter_names(problem.base) if p not in problem.variables}
    out.update({f"limit:{c}": f"limits[{i}]" for i, c in enumerate(problem.constraint_names)})
    for j, v in enumerate(problem.variables):
        out.update({f"bound:{v}:lower": f"lower[{j}]", f"bound:{v}:upper": f"upper[{j}]"})
    return out


@program
def _objective(problem, x):
    return problem.evaluate(x).objective


@program
def _objective_grad(problem, x):
    return jax.grad(lambda x_: problem.evaluate(x_).objective)(x)


def _theta(problem, name):
    """The value θ of a named parameter, limit, bound or variable (SI)."""
    kind, _, rest = name.partition(":")
    if kind == "limit":
        return float(problem.limits[problem.constraint_names.index(rest)])
    if kind == "bound":
        v, side = rest.rsplit(":", 1)
        return float((problem.lower if side == "lower" else problem.upper)[problem.variables.index(v)])
    return float(PARAMETERS[name].where(problem.base))


def named_sensitivities(problem: DesignProblem, result) -> tuple[dict, dict]:
    """The sensitivities and elasticities (θ/F*) dF*/dθ of an optimum, by user name.

    Arguments:
        problem: the solved problem. result: its :class:`flapjax.optimize.Result`
            (solved with ``sensitivities=True``).

    Returns:
        ``(sensitivities, elasticities)``: dicts keyed ``design:<v>``, parameter paths,
        ``limit:<c>`` and ``bound:<v>:<side>``.
    """
    F = result.objective
    x = jnp.asarray(result.x)
    gx = np.asarray(_objective_grad(problem, x))
    sens = {f"design:{v}": float(gx[j]) for j, v in enumerate(problem.variables)}
    elas = {f"design:{v}": float(gx[j]) * float(result.x[j]) / F for j, v in enumerate(problem.variables)}
    for name, key in sensitivity_keys(problem).items():
        if key in result.sensitivities:
            sens[name] = float(result.sensitivities[key])
            elas[name] = sens[name] * _theta(problem, name) / F
    return sens, elas


def check_named_sensitivities(problem: DesignProblem, result, sensitivities: dict, rel_step: float = 1e-4) -> dict:
    """Central differences of every named sensitivity.

    Parameter, ``limit:`` and ``bound:`` entries difference the re-solved optimum
    (:func:`flapjax.optimize.check_sensitivities`: KKT Newton from the optimum), so they
    test the envelope-theorem values; ``design:<v>`` entries difference the objective.

    Returns:
        ``{"entries": {name: {"autodiff", "finite_difference", "rel_error", "elasticity_error"}},
        "max_rel_error"`` (over entries with |elasticity| ≥ 1e-6), ``"max_elasticity_error"``,
        ``"checked"``, ``"rel_step"``}.
    """
    keys = {k: v for k, v in sensitivity_keys(problem).items() if k in sensitivities}
    core = _core_check(problem, result, rel_step, names=set(keys.values()))["entries"]
    entries = {name: core[key] for name, key in keys.items()}
    F0 = result.objective
    x = np.asarray(result.x, dtype=np.float64)
    for j, v in enumerate(problem.variables):
        ad = sensitivities[f"design:{v}"]
        h = rel_step * (abs(x[j]) if x[j] != 0 else 1.0)
        fd = (float(_objective(problem, jnp.asarray(x).at[j].add(h))) - float(_objective(problem, jnp.asarray(x).at[j].add(-h)))) / (2 * h)
        significant = abs(ad * x[j] / F0) >= 1e-6
        entries[f"design:{v}"] = {"autodiff": ad, "finite_difference": fd,
                                  "rel_error": abs(fd - ad) / max(abs(ad), 1e-300) if significant else None,
                                  "elasticity_error": abs(fd - ad) * abs(x[j]) / abs(F0)}
    entries = {name: entries[name] for name in sensitivities if name in entries}
    rels = [e["rel_error"] for e in entries.values() if e["rel_error"] is not None]
    els = [e["elasticity_error"] for e in entries.values()]
    return {"entries": entries, "max_rel_error": max(rels, default=0.0), "max_elasticity_error": max(els, default=0.0),
            "checked": len(entries), "rel_step": rel_step}


def physical_constraints(problem: DesignProblem, result) -> dict:
    """``{name: {value, limit, unit, active, satisfied}}`` in SI, and ``bound:<v>`` entries."""
    m = result.info
    g = np.asarray([result.constraints[c]["value"] for c in problem.constraint_names])
    out = {}
    for i, c in enumerate(problem.constraint_names):
        out[c] = {"value": float(m[CONSTRAINTS[c][0]]), "limit": float(problem.limits[i]), "unit": CONSTRAINTS[c][2],
                  "active": bool(result.constraints[c]["active"]), "satisfied": bool(result.constraints[c]["satisfied"] and g[i] <= 1e-9)}
    for v in problem.variables:
        b = dict(result.constraints[f"bound:{v}"])
        b.pop("kind", None)
        out[f"bound:{v}"] = dict(b, unit=PARAMETERS[v].si or PARAMETERS[v].unit or "-")
    return out


def starts_table(starts: list) -> dict:
    """The ``starts.csv`` columns of a :class:`~flapjax.optimize.Result`'s ``starts``.

    Arguments:
        starts: ``Result.starts``.

    Returns:
        ``{column: list}``: start, objective (NaN where none), feasible, violation (the largest
        constraint violation; NaN where none), polished, status.
    """
    nan = float("nan")
    return {"start": list(range(len(starts))),
            "objective": [nan if s["objective"] is None else s["objective"] for s in starts],
            "feasible": [s["feasible"] for s in starts],
            "violation": [nan if s["violation"] is None else s["violation"] for s in starts],
            "polished": [s["polished"] for s in starts], "status": [s["status"] for s in starts]}
