"""LQR weights tuned on the nonlinear recoveries: the closed loop's settle time as the objective.

The weight designs of :mod:`flapjax.control._weights` minimise the closed loop's spectral radius ρ of the
linearised map. How many wingbeats a perturbation takes to fall to 1 % of its initial size is a different
quantity: a gain that moves the inputs hard makes the wings' own states (stroke and pitch angles and
rates at the section) jump to many times the initial error on the first wingbeat, and that peak, not ρ,
then sets the count; and at the 1 % level the nonlinear closed loop parts from its linear prediction
(the quadratic terms of a 5° = 0.087 rad perturbation, ~0.087² ≈ 0.008, are nine times its 1 %).
:class:`RecoveryWeights` therefore takes as its objective the nonlinear closed loop itself
(:func:`flapjax.orbit.closed_loop`'s program, in the same trace): for log-weight offsets x on groups of states and inputs, θ = θ₀ + expand(x), the DARE gain
(:func:`flapjax.control.dlqr`) on the scaled map, the recoveries from the given initial states, and per
run the soft count of wingbeats whose scaled error e_k / e_0 lies at or above the fraction f,

    c = Σ_k σ((ln(e_k / e_0) − ln f) / τ) + (saturated wingbeats),

minimised as max over the runs + 0.1 Σ over the runs. The count is an integer-valued quantity smoothed, and
input saturation makes the loop non-smooth, so it is solved derivative-free (:func:`tune_recovery_weights`:
the optimisation core's Nelder–Mead on a handful of group offsets, each evaluation one batched closed-loop
program): with ~10 offsets a simplex step costs one evaluation, where a forward-mode gradient through
the wingbeats would cost ~10.
"""

from __future__ import annotations

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..optimize import AbstractProblem, Evaluation
from ..status import Status

__all__ = ["RecoveryWeights", "tune_recovery_weights"]


class RecoveryWeights(AbstractProblem):
    """Soft settle time of the nonlinear recoveries over LQR log-weight offsets on groups (module docstring).

    Fields:
        lower, upper: the box of the group offsets [g] (added to ``theta0``'s log-weights).
        A, B: the scaled per-wingbeat map [n, n], [n, m]; sx, su: the state and input scales (SI = scaled x scale).
        theta0: the log-weights (log q [n], log r [m]) the offsets move; y_star [n], v_star [m]: the cycle.
        Y0: initial states of the runs [b, n] (SI); wing_map: the :class:`~flapjax.orbit.AbstractWingbeatMap`.
        groups: the index tuples into theta of each offset (static); names: their names (static).
        n_beats, fraction, tau: wingbeats per run, the error level that counts as recovered, the smoothing (static).
    """

    lower: jax.Array
    upper: jax.Array
    A: jax.Array
    B: jax.Array
    sx: jax.Array
    su: jax.Array
    theta0: jax.Array
    y_star: jax.Array
    v_star: jax.Array
    Y0: jax.Array
    wing_map: eqx.Module
    groups: tuple = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    n_beats: int = eqx.field(static=True, default=30)
    fraction: float = eqx.field(static=True, default=0.01)
    tau: float = eqx.field(static=True, default=0.15)

    @property
    def variables(self):
        return tuple(self.names)

    @property
    def log_scale(self):
        return (False,) * len(self.names)

    def initial(self):
        """No offset: ``theta0``'s weights."""
        return jnp.zeros((len(self.names),))

    def theta(self, x):
        """The log-weights at the offsets ``x``."""
        th = self.theta0
        for j, idx in enumerate(self.groups):
            th = th.at[jnp.asarray(idx)].add(x[j])
        return th

    def gain(self, x):
        """(the SI gain K [m, n] at the offsets ``x``, the DARE's status)."""
        from ._lqr import dlqr

        th, n = self.theta(x), self.A.shape[0]
        res = dlqr(self.A, self.B, jnp.diag(jnp.exp(th[:n])), jnp.diag(jnp.exp(th[n:])))
        return self.su[:, None] * res.K / self.sx[None, :], res.status

    def runs(self, x):
        """The closed loop at ``x``: (ys [b, N+1, n], saturated [b, N], statuses [b, N], DARE status)."""
        from ..orbit import closed_loop_trace

        K, st = self.gain(x)
        if K.shape[0] < self.v_star.shape[0]:  # inputs the gain does not move (e.g. a held period): zero rows
            K = jnp.vstack([K, jnp.zeros((self.v_star.shape[0] - K.shape[0], K.shape[1]))])
        ys, _, _, _, sats, sts = closed_loop_trace(self.wing_map, self.y_star, self.v_star, K, self.Y0, self.n_beats)
        return ys, sats, sts, st

    def counts(self, x):
        """Per run: (the soft count c, the wingbeats until the error stays below the fraction) and the status."""
        ys, sats, sts, st = self.runs(x)
        e = jnp.linalg.norm((ys - self.y_star) / self.sx, axis=-1)
        rel = e / e[:, :1]
        soft = jnp.sum(jax.nn.sigmoid((jnp.log(jnp.maximum(rel, 1e-300)) - jnp.log(self.fraction)) / self.tau), axis=1)
        soft = soft + jnp.sum(sats.astype(jnp.float64), axis=1)
        k = jnp.arange(rel.shape[1])
        beats = jnp.max(jnp.where(rel >= self.fraction, k + 1, 0), axis=1)
        status = jnp.maximum(jnp.max(sts), st.astype(jnp.int32))
        return soft, beats, status

    def evaluate(self, x) -> Evaluation:
        """max over the runs of the soft count + 0.1 x their sum; report: the largest exact count."""
        soft, beats, status = self.counts(x)
        val = jnp.max(soft) + 0.1 * jnp.sum(soft)
        return Evaluation(objective=val, inequality=jnp.zeros((0,)), equality=jnp.zeros((0,)),
                          status=status.astype(jnp.int32), report=jnp.max(beats).astype(jnp.float64))


def tune_recovery_weights(wing_map, A, B, sx, su, theta0, y_star, v_star, Y0, groups: dict, *, evaluations: int = 60,
                          bound: float = 2.0, step: float = 1.0, n_beats: int = 30, fraction: float = 0.01) -> dict:
    """Tune the group offsets of the LQR log-weights ``theta0`` on the nonlinear recoveries from ``Y0``.

    Arguments:
        wing_map: the wingbeat map (its input limits included); A, B: the scaled map; sx, su: the scales;
        theta0: the log-weights to start from (e.g. the ρ design's); y_star, v_star: the cycle; Y0: the runs'
            initial states [b, n] (SI);
        groups: {name: indices into theta}; evaluations: the Nelder–Mead budget;
        bound: the box |offset| <= bound; step: the initial simplex's edge (an offset of ``step`` on each group);
        n_beats, fraction: the runs' length and the recovered level.

    Returns:
        dict ``theta`` (the tuned log-weights), ``K`` (SI gain), ``offsets`` {name: offset}, ``beats_before`` /
        ``beats_after`` (per run, wingbeats to the fraction; 0 where below it from the first), ``objective_before`` /
        ``objective_after``, ``evaluations``, ``wall_s``, ``status`` (``"ok"``, or why the tuned gain is not used:
        then ``theta`` is ``theta0``).
    """
    from ..optimize import nelder_mead

    f = lambda a: jnp.asarray(a, jnp.float64)  # noqa: E731
    names = tuple(groups)
    g = len(names)
    prob = RecoveryWeights(lower=f(np.full(g, -bound)), upper=f(np.full(g, bound)), A=f(A), B=f(B), sx=f(sx), su=f(su),
                           theta0=f(theta0), y_star=f(y_star), v_star=f(v_star), Y0=f(Y0), wing_map=wing_map,
                           groups=tuple(tuple(int(i) for i in groups[n]) for n in names), names=names,
                           n_beats=int(n_beats), fraction=float(fraction))
    counts = jax.jit(lambda pr, x: pr.counts(x))  # the problem a pytree argument (not hashed as static)
    t0 = time.perf_counter()
    soft0, beats0, st0 = (np.asarray(v) for v in counts(prob, prob.initial()))
    nm = nelder_mead(prob, np.full((1, g), 0.5), max_evaluations=int(evaluations), step=float(step) / (2.0 * bound),
                     progress="recovery weights")
    x = np.asarray(prob.to_x(jnp.asarray(nm["u"])))
    soft1, beats1, st1 = (np.asarray(v) for v in counts(prob, f(x)))
    obj = lambda s: float(np.max(s) + 0.1 * np.sum(s))  # noqa: E731
    ok = int(st1) == Status.OK and obj(soft1) < obj(soft0)
    K = np.asarray(prob.gain(f(x if ok else np.zeros(g)))[0])
    return {"theta": np.asarray(prob.theta(f(x if ok else np.zeros(g)))), "K": K,
            "offsets": {n: float(v) for n, v in zip(names, x)}, "beats_before": beats0.tolist(),
            "beats_after": beats1.tolist(), "objective_before": obj(soft0), "objective_after": obj(soft1),
            "evaluations": int(nm["evaluations"]) + 2, "wall_s": time.perf_counter() - t0,
            "status": "ok" if ok else ("not_improved" if int(st1) == Status.OK else Status(int(st1)).name.lower())}
