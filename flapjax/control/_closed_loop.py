"""The per-wingbeat feedback of the hover model and its recovery metrics (Vejdani et al. 2022, Secs. 5.2, 6).

Each wingbeat starts at the Poincare section, where the six time segments
``u_k = clip(u* - K P_r (x_k - x*))`` are set and held for the wingbeat (eq. (5) of the
paper, ``u_k = u* + K dx_k`` with the sign folded into K here). :func:`clip_controls`
keeps all eight segments within relative limits; :func:`closed_loop` runs one
perturbation on any map (host loop, the reference), :func:`hover_closed_loop` a batch of
perturbations on the hover model in one compiled program (``lax.scan`` over the wingbeats,
vmapped over the initial states), :func:`basin` the recovered fraction of random
perturbations on it; :func:`recovery_metrics` and
:func:`linear_prediction_error` read off the recovery and the linear prediction.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import program
from ..status import Status, cut_runs

__all__ = ["PERTURBATIONS", "clip_controls", "feedback", "closed_loop", "hover_closed_loop", "scaled_error",
           "recovery_metrics", "linear_prediction_error", "basin", "random_directions"]

# name -> (state index, label); yaw, lateral, vertical and forward act on rates/velocities
# because yaw, x, y, z positions are neutral (not regulated in the reduced state).
PERTURBATIONS = {
    "pitch": (4, "nose-down pitch angle (+pitch: Ry turns body x toward -z)"),
    "roll": (3, "roll angle"),
    "yaw_rate": (11, "yaw rate"),
    "lateral_velocity": (7, "lateral velocity y_dot"),
    "vertical_velocity": (8, "vertical velocity z_dot"),
    "forward_velocity": (6, "forward velocity x_dot"),
}
"""Perturbation name -> (state index, label) of the recovery tests (yaw, x, y, z act on rates: their positions are neutral)."""


def clip_controls(u, u_star, lo: float, hi: float):
    """Clip the six time segments to ``[lo, hi] x`` their reference values.

    The derived left segments ``t_L2 = t_D - t_L1`` and ``t_L4 = t_U - t_L3`` (t_D, t_U
    from the right wing) are kept within the same relative limits too, so every one of
    the eight segments stays positive.

    Returns:
        (clipped u [6], saturated: bool, whether any limit was active).
    """
    u = jnp.asarray(u, jnp.float64)
    us = jnp.asarray(u_star, jnp.float64)
    c = jnp.clip(u, lo * us, hi * us)
    tD, tU = c[0] + c[1], c[2] + c[3]
    tL2s, tL4s = us[0] + us[1] - us[4], us[2] + us[3] - us[5]
    tL1 = jnp.clip(c[4], jnp.maximum(lo * us[4], tD - hi * tL2s), jnp.minimum(hi * us[4], tD - lo * tL2s))
    tL3 = jnp.clip(c[5], jnp.maximum(lo * us[5], tU - hi * tL4s), jnp.minimum(hi * us[5], tU - lo * tL4s))
    c = c.at[4].set(tL1).at[5].set(tL3)
    sat = jnp.any(jnp.abs(c - u) > 1e-15 * jnp.max(us))
    return c, sat


def feedback(x, x_star, u_star, K, P):
    """``u = u* - K P (x - x*)`` (before clipping)."""
    return jnp.asarray(u_star) - jnp.asarray(K) @ (jnp.asarray(P) @ (jnp.asarray(x) - jnp.asarray(x_star)))


def closed_loop(step: Callable, x_star, u_star, K, P, x0, n_beats: int, lo: float, hi: float) -> dict:
    """Per-wingbeat feedback on a map ``step(x, u) -> (x_next, status)`` (host loop).

    Each wingbeat starts at the Poincare section, where ``u_k = clip(u* - K P (x_k - x*))``
    is set and held for the wingbeat.

    Returns:
        dict ``x`` [N+1, 12], ``u`` [N, 6] (applied), ``u_raw`` [N, 6], ``saturated`` [N]
        bool, ``status`` (worst over the beats).
    """
    xs, us, raw, sats = [np.asarray(x0, dtype=np.float64)], [], [], []
    st = int(Status.OK)
    x = jnp.asarray(x0, jnp.float64)
    for _ in range(int(n_beats)):
        ur = feedback(x, x_star, u_star, K, P)
        u, sat = clip_controls(ur, u_star, lo, hi)
        x, s = step(x, u)
        st = max(st, int(s))
        xs.append(np.asarray(x))
        us.append(np.asarray(u))
        raw.append(np.asarray(ur))
        sats.append(bool(sat))
        if st != Status.OK or not np.all(np.isfinite(xs[-1])):
            break
    return dict(x=np.asarray(xs), u=np.asarray(us), u_raw=np.asarray(raw), saturated=np.asarray(sats), status=st)


def scaled_error(xs, x_star, P, scale_r):
    """``|P (x - x*) / scale_r|_2`` per row (scale_r: the state scale of the reduced coordinates)."""
    d = (np.asarray(xs) - np.asarray(x_star)) @ np.asarray(P).T
    return np.linalg.norm(d / np.asarray(scale_r), axis=-1)


def recovery_metrics(sim: dict, x_star, u_star, P, scale_r, *, fraction: float = 0.01) -> dict:
    """Wingbeats until the scaled reduced-state error stays below ``fraction`` of the initial one,
    and the largest period change ``max_k |T_k - T_ref| / T_ref`` (T_k: sum of the right segments).

    Returns:
        dict ``wingbeats_to_1pct`` (None if not reached within the run), ``max_period_change``,
        ``saturated`` (any beat), ``saturated_beats``, ``errors`` [N+1] (relative to the initial).
    """
    e = scaled_error(sim["x"], x_star, P, scale_r)
    rel = e / e[0]
    above = np.flatnonzero(rel >= fraction)
    k = int(above[-1] + 1) if above.size else 0
    reached = k < len(rel) and sim["status"] == Status.OK
    us = np.asarray(u_star)
    Tref = float(np.sum(us[:4]))
    T = np.sum(np.asarray(sim["u"])[:, :4], axis=1)
    return dict(wingbeats_to_1pct=k if reached else None,
                max_period_change=float(np.max(np.abs(T - Tref)) / Tref) if T.size else 0.0,
                saturated=bool(np.any(sim["saturated"])), saturated_beats=int(np.sum(sim["saturated"])),
                errors=rel)


def linear_prediction_error(Acl, sim: dict, x_star, P, scale_r, beats: int = 5) -> dict:
    """Compare the nonlinear reduced-state trajectory with ``z_{k+1} = (A_r - B_r K) z_k``.

    Returns:
        dict ``max_error_rel`` = max over the first ``beats`` beats of
        ``|z_nl - z_lin|_scaled / |z_0|_scaled``, and the per-beat errors.
    """
    Z = (np.asarray(sim["x"]) - np.asarray(x_star)) @ np.asarray(P).T
    sc = np.asarray(scale_r)
    z = Z[0].copy()
    errs = []
    n0 = np.linalg.norm(Z[0] / sc)
    for k in range(1, min(beats, len(Z) - 1) + 1):
        z = np.asarray(Acl) @ z
        errs.append(float(np.linalg.norm((Z[k] - z) / sc) / n0))
    return dict(max_error_rel=float(max(errs)) if errs else None, errors=errs, beats=len(errs))


@program
def _hover_scan(p, x_star, u_star, K, P, X0, n_beats: int, lo: float, hi: float, steps: int, k: int):
    from ..hover import wingbeat

    Kp = K @ P

    def one(x0):
        def beat(carry, _):
            x, st = carry
            ur = u_star - Kp @ (x - x_star)
            u, sat = clip_controls(ur, u_star, lo, hi)
            y, _, _, s = wingbeat(p, x, u, steps=steps, k=k)
            s = jnp.where(jnp.all(jnp.isfinite(y)), s, jnp.int32(Status.UNSTABLE))
            live = st == Status.OK  # after a failed wingbeat the state is held (the host loop stops there)
            x1 = jnp.where(live, y, x)
            st1 = jnp.where(live, jnp.maximum(st, s), st).astype(jnp.int32)
            return (x1, st1), (x1, u, ur, sat, st1)

        _, (xs, us, urs, sats, sts) = jax.lax.scan(beat, (x0, jnp.int32(Status.OK)), None, length=n_beats)
        return jnp.concatenate([x0[None], xs]), us, urs, sats, sts

    return jax.vmap(one)(X0)


def hover_closed_loop(p, x_star, u_star, K, P, X0, n_beats: int, lo: float, hi: float, *, steps: int, k: int = 1,
                      parts: int | None = 1):
    """:func:`closed_loop` on the hover Poincare map for a batch of initial states, in one program.

    The wingbeats are a ``lax.scan`` (one compiled wingbeat, not ``n_beats``), vmapped over
    the initial states; each run is cut after its first failed wingbeat, as the host loop.

    Arguments:
        p: :class:`flapjax.hover.HoverParams`; x_star, u_star: the limit cycle; K: gain
            [6, r] on the reduced state ``P (x - x*)``; X0: initial states [b, 12];
        n_beats: wingbeats; lo, hi: relative segment limits (:func:`clip_controls`);
        steps, k: the limit cycle's discretisation;
        parts: row chunks run at once in host threads (:func:`flapjax.sharding.map_row_chunks`;
            ``None``: one per core on a single device).

    Returns:
        a list of b dicts as :func:`closed_loop` returns.
    """
    from ..sharding import map_row_chunks

    f = jnp.float64
    shared = (p, jnp.asarray(x_star, f), jnp.asarray(u_star, f), jnp.asarray(K, f), jnp.asarray(P, f))
    static = (int(n_beats), float(lo), float(hi), int(steps), int(k))
    out = map_row_chunks(lambda X: _hover_scan(*shared, jnp.asarray(X, f), *static), np.asarray(X0, float), parts,
                         prepare=lambda X: _hover_scan.output_shapes(*shared, jnp.asarray(X, f), *static))
    xs, us, urs, sats, sts = out
    return cut_runs(sts, {"x": xs}, {"u": us, "u_raw": urs, "saturated": sats.astype(bool)}, int(n_beats))


def basin(p, x_star, u_star, K, P, scale_r, directions, sizes, n_beats: int, lo: float, hi: float, *,
          steps: int, k: int = 1, fraction: float = 0.01) -> list[dict]:
    """Fraction of random perturbations recovered, per size (one :func:`hover_closed_loop` batch).

    Arguments:
        p, x_star, u_star, K, P, lo, hi, steps, k: as :func:`hover_closed_loop`.
        scale_r: the state scale of the reduced coordinates.
        directions: [b, 12] perturbation directions of unit scaled norm in reduced coordinates
            (``x0 = x* + size * direction``).
        sizes: perturbation sizes (scaled norm).
        n_beats: wingbeats.

    A sample is recovered when its status stays OK and its scaled reduced error after
    ``n_beats`` is below ``fraction`` of the initial one.
    """
    D = np.asarray(directions)
    sizes = [float(s) for s in sizes]
    X0 = np.concatenate([np.asarray(x_star)[None] + s * D for s in sizes])
    runs = hover_closed_loop(p, x_star, u_star, K, P, X0, n_beats, lo, hi, steps=steps, k=k, parts=None)
    out = []
    for j, s in enumerate(sizes):
        ok = []
        for r in runs[j * len(D):(j + 1) * len(D)]:
            xn = r["x"][-1]
            good = r["status"] == Status.OK and len(r["x"]) == int(n_beats) + 1 and bool(np.all(np.isfinite(xn)))
            ok.append(good and float(scaled_error(xn[None], x_star, P, scale_r)[0]) / s < fraction)
        out.append(dict(size=s, samples=len(D), recovered_fraction=float(np.mean(ok))))
    return out


def random_directions(n: int, free, scale_r, seed: int = 0, dim: int = 12):
    """``n`` random directions in the free coordinates with unit scaled norm."""
    rng = np.random.default_rng(seed)
    D = rng.normal(size=(n, len(free)))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    out = np.zeros((n, dim))
    out[:, np.asarray(free)] = D * np.asarray(scale_r)[None]
    return out
