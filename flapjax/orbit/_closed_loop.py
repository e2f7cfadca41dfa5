"""The nonlinear per-wingbeat closed loop on a wingbeat map, its recoveries and its basin (Vejdani et al. Sec. 5.2).

Each wingbeat starts at the section, where the inputs ``v_k = clip(v* - K (y_k - y*))`` are set and
held for the wingbeat (the paper's eq. (5) ``u_k = u* + K dx_k``, the sign folded into K here); the
map's :meth:`~flapjax.orbit.AbstractWingbeatMap.clip` keeps them within the input limits. A batch of
initial states runs in one compiled program (a ``lax.scan`` over the wingbeats, vmapped over the
states); each run is cut after its first failed wingbeat.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import program
from ..status import Status, cut_runs
from ._map import AbstractWingbeatMap

__all__ = ["closed_loop", "closed_loop_trace", "recovery_metrics", "scaled_error", "linear_prediction_error", "basin",
           "random_directions", "RECOVERY_STATUSES"]

RECOVERY_STATUSES = ("ok", "saturated", "not_recovered")
"""A recovery's own statuses (besides a failed wingbeat's :class:`~flapjax.status.Status` name): ``ok`` (the
error fell below the fraction within the run), ``saturated`` (the inputs sat at a limit on every wingbeat
of the run and it did not recover) and ``not_recovered`` (it did not fall below the fraction within the run)."""


@program(what="the closed loop over the wingbeats")
def _scan(m: AbstractWingbeatMap, y_star, v_star, K, Y0, n_beats: int):
    T_star = m.period(v_star)

    def one(y0):
        def beat(carry, _):
            y, st = carry
            vr = v_star - K @ (y - y_star)
            v, sat = m.clip(vr, v_star)
            y1, s = m.step(y, v)
            s = jnp.where(jnp.all(jnp.isfinite(y1)), s, jnp.int32(Status.UNSTABLE))
            live = st == Status.OK  # after a failed wingbeat the state is held (the run is cut there)
            y2 = jnp.where(live, y1, y)
            st1 = jnp.where(live, jnp.maximum(st, s), st).astype(jnp.int32)
            return (y2, st1), (y2, v, vr, m.period(v) / T_star - 1.0, sat, st1)

        _, (ys, vs, vrs, dTs, sats, sts) = jax.lax.scan(beat, (y0, jnp.int32(Status.OK)), None, length=n_beats)
        return jnp.concatenate([y0[None], ys]), vs, vrs, dTs, sats, sts

    return jax.vmap(one)(Y0)


def closed_loop_trace(m: AbstractWingbeatMap, y_star, v_star, K, Y0, n_beats: int):
    """The closed loop of :func:`closed_loop` as a traceable function, for use inside another trace (an objective
    over the gain K, e.g. :class:`flapjax.control.RecoveryWeights`): the same wingbeats, uncut and on arrays.

    Returns:
        (ys [b, N+1, n], v [b, N, m] applied, v_raw [b, N, m], period change [b, N], saturated [b, N], statuses
        [b, N]: each wingbeat's, held after a failed one).
    """
    return _scan.__wrapped__(m, y_star, v_star, K, Y0, int(n_beats))


def closed_loop(m: AbstractWingbeatMap, y_star, v_star, K, Y0, n_beats: int, *, parts: int | None = 1) -> list[dict]:
    """The nonlinear per-wingbeat closed loop from a batch of initial states, in one program.

    Arguments:
        m: the wingbeat map (its input limits included); y_star, v_star: the limit cycle's state [n] and
            per-wingbeat inputs [m]; K: the gain [m, n] on the full state; Y0: initial states [b, n];
        n_beats: wingbeats;
        parts: row chunks run at once in host threads (:func:`flapjax.sharding.map_row_chunks`; ``None``:
            one per core on a single device).

    Returns:
        a list (one per row of Y0) of dicts ``y`` [N+1, n] (the map's shift removed), ``u`` [N, m] (applied),
        ``u_raw`` [N, m] (before the limits), ``period_change`` [N] (T_k / T* - 1), ``saturated`` [N] and
        ``status`` (of the last wingbeat kept: a run stops at its first failed wingbeat).
    """
    from ..sharding import map_row_chunks

    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    shared = (m, f(y_star), f(v_star), f(K))
    out = map_row_chunks(lambda X: _scan(*shared, f(X), int(n_beats)), np.asarray(Y0, float), parts,
                         prepare=lambda X: _scan.output_shapes(*shared, f(X), int(n_beats)))
    ys, us, urs, dTs, sats, sts = out
    return cut_runs(sts, {"y": ys}, {"u": us, "u_raw": urs, "period_change": dTs,
                                     "saturated": np.asarray(sats).astype(bool)}, int(n_beats))


def scaled_error(ys, y_star, scale, P=None):
    """``|P (y - y*) / scale|_2`` per row (P: a projection onto the regulated coordinates; default all)."""
    d = np.asarray(ys) - np.asarray(y_star)
    if P is not None:
        d = d @ np.asarray(P).T
    return np.linalg.norm(d / np.asarray(scale), axis=-1)


def recovery_metrics(run: dict, y_star, scale, *, P=None, fraction: float = 0.01) -> dict:
    """The recovery of one closed-loop run (:func:`closed_loop`).

    Arguments:
        run: one run; y_star: the cycle's state; scale: the scale of the regulated coordinates;
        P: projection onto them (:func:`flapjax.control.reduction`; default the full state);
        fraction: the error level that counts as recovered, relative to the initial error.

    Returns:
        dict ``status`` (:data:`RECOVERY_STATUSES`, or the failed wingbeat's status name),
        ``wingbeats_to_1pct`` (wingbeats until the scaled error stays below ``fraction`` of the initial;
        ``None`` when it does not within the run), ``max_period_change`` (max |T_k / T* - 1|),
        ``saturated`` (on any wingbeat), ``saturated_beats``, ``final_error`` (relative), ``errors`` [N+1].
    """
    rel = scaled_error(run["y"], y_star, scale, P)
    rel = rel / rel[0]
    above = np.flatnonzero(rel >= fraction)
    k = int(above[-1] + 1) if above.size else 0
    sat = np.asarray(run["saturated"], bool)
    dT = np.asarray(run["period_change"])
    if run["status"] != Status.OK:
        status = Status(run["status"]).name.lower()
    elif k < len(rel):
        status = "ok"
    else:
        status = "saturated" if sat.size and bool(np.all(sat)) else "not_recovered"
    return dict(status=status, wingbeats_to_1pct=k if status == "ok" else None,
                max_period_change=float(np.max(np.abs(dT))) if dT.size else 0.0, saturated=bool(np.any(sat)),
                saturated_beats=int(np.sum(sat)), final_error=float(rel[-1]), errors=rel)


def linear_prediction_error(Acl, run: dict, y_star, scale, *, P=None, beats: int = 5) -> dict:
    """Compare the nonlinear trajectory with its linear prediction ``z_{k+1} = A_cl z_k``, z = P (y - y*).

    Returns:
        dict ``max_error_rel`` = max over the first ``beats`` wingbeats of ``|z_nl - z_lin|_scaled / |z_0|_scaled``,
        ``errors`` (per wingbeat) and ``beats``.
    """
    Z = np.asarray(run["y"]) - np.asarray(y_star)
    if P is not None:
        Z = Z @ np.asarray(P).T
    sc = np.asarray(scale)
    z, errs, n0 = Z[0].copy(), [], np.linalg.norm(Z[0] / sc)
    for k in range(1, min(beats, len(Z) - 1) + 1):
        z = np.asarray(Acl) @ z
        errs.append(float(np.linalg.norm((Z[k] - z) / sc) / n0))
    return dict(max_error_rel=float(max(errs)) if errs else None, errors=errs, beats=len(errs))


def basin(m: AbstractWingbeatMap, y_star, v_star, K, scale, directions, sizes, n_beats: int, *, P=None,
          fraction: float = 0.01) -> list[dict]:
    """Fraction of perturbations ``y0 = y* + size * direction`` recovered, per size (one :func:`closed_loop` batch).

    A sample is recovered when every wingbeat succeeds and its scaled error after ``n_beats`` is below
    ``fraction`` of the initial one (``scale``, ``P``: as :func:`scaled_error`).
    """
    D = np.asarray(directions)
    sizes = [float(s) for s in sizes]
    Y0 = np.concatenate([np.asarray(y_star)[None] + s * D for s in sizes])
    runs = closed_loop(m, y_star, v_star, K, Y0, n_beats, parts=None)
    out = []
    for j, s in enumerate(sizes):
        ok = []
        for r in runs[j * len(D):(j + 1) * len(D)]:
            yn = r["y"][-1]
            good = r["status"] == Status.OK and len(r["y"]) == int(n_beats) + 1 and bool(np.all(np.isfinite(yn)))
            ok.append(good and float(scaled_error(yn[None], y_star, scale, P)[0]) / s < fraction)
        out.append(dict(size=s, samples=len(D), recovered_fraction=float(np.mean(ok))))
    return out


def random_directions(n: int, free, scale, dim: int, seed: int = 0):
    """``n`` random directions in the coordinates ``free`` of a ``dim``-state, with unit scaled norm."""
    rng = np.random.default_rng(seed)
    D = rng.normal(size=(n, len(free)))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    out = np.zeros((n, dim))
    out[:, np.asarray(free)] = D * np.asarray(scale)[None]
    return out
