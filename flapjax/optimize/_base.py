"""What the augmented Lagrangian (:mod:`._solver`) and the KKT polish (:mod:`._kkt`) share: the scaled
objective, the constraint vector and the Lagrangian of a problem at a box point, and the progress line."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._problem import AbstractProblem

__all__ = ["scaled", "violation", "lagrangian"]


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
