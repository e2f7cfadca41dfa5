"""Per-wingbeat LQR for the hover model: weight optimisation and the closed loop
(Vejdani et al. 2022, Secs. 5.2 and 6).

Pure functions, independent of the CLI:

* :func:`reduction` / :func:`reduce_system`: the Poincare map has four neutral
  directions (translations in x, y, z and yaw about the vertical, multipliers
  exactly 1; :func:`flapjax.hover.neutral_directions`). They are invariant under
  dP/dx, so the map passes to the 8-dimensional *quotient* state
  ``z = P_r x`` (``P_r V = 0`` for the neutral generators V). The LQR acts on z:
  ``A_r = P_r A E``, ``B_r = P_r B`` (exact, not a truncation; E lifts z back by
  zero-filling the neutral coordinates). Hover is then regulated in attitude and
  velocity; the position and heading drift is not fed back, which is what a
  hovering robot without position sensing can do. ``state = "full"`` keeps all 12
  states (the paper's q1..q12) when (A, B) is stabilisable.
* :func:`scale_system`: the weights act on the non-dimensional system (states over
  :func:`flapjax.hover.state_scale`, inputs ``(u - u*) / T_ref``); the eigenvalues are
  unchanged, only what "identity weights" and the weight box mean.
* :func:`lqr_objective`: smooth maximum of the closed-loop eigenvalue moduli of
  ``A - B K(q, r)``, with ``q = exp(theta[:n])``, ``r = exp(theta[n:])`` (log
  parameterisation keeps weights positive); gradients flow through
  ``jnp.linalg.eigvals`` and the implicit-function DARE of :mod:`flapjax.control._lqr`.
* :func:`optimise_weights`: optax Adam, multi-start, vmapped over starts, with a
  geometrically annealed smooth-max sharpness (ties between the moduli -- complex
  pairs, clusters that the optimiser pushes together -- get a shared gradient while
  the sharpness is low; the reported value is always the exact max) and an optional
  box ``|theta_i| <= bound`` (projection). The min-max-modulus optimum alone drives some
  modes nearly dead-beat with large gains that saturate the segments on the nonlinear
  model; the box keeps the gains moderate.
* :func:`nelder_mead_baseline`: scipy derivative-free baseline on the exact
  spectral radius from the identity weights.
* :func:`clip_controls`, :func:`closed_loop`, :func:`recovery_metrics`,
  :func:`linear_prediction_error`, :func:`basin`: the per-wingbeat feedback
  ``u_k = u* - K P_r (x_k - x*)``, held for the wingbeat and clipped to limits.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._lqr import dlqr, smooth_spectral_radius, spectral_radius
from ..status import Status

__all__ = [
    "reduction",
    "reduce_system",
    "scale_system",
    "unscale_gain",
    "weights_from_theta",
    "lqr_gain",
    "lqr_objective",
    "WeightResult",
    "optimise_weights",
    "nelder_mead_baseline",
    "clip_controls",
    "closed_loop",
    "recovery_metrics",
    "linear_prediction_error",
    "basin",
    "PERTURBATIONS",
    "INFEASIBLE_PENALTY",
]

INFEASIBLE_PENALTY = 10.0  # objective value where the DARE has no stabilising solution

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


# ----------------------------------------------------------------------------- reduction

def reduction(V, neutral_idx, n: int = 12):
    """Quotient by the neutral directions.

    Arguments:
        V: [4, n] neutral generators (rows), e.g. :func:`flapjax.hover.neutral_directions`.
        neutral_idx: the coordinates they are solved from (x, y, z, yaw: ``NEUTRAL_STATES``);
            ``V[:, neutral_idx]`` must be invertible.

    Returns:
        (P_r [n - 4, n], E [n, n - 4], free indices): ``P_r V^T = 0``, ``P_r E = I``.
        For ``x = V^T a + E b``, ``b = P_r x``.
    """
    V = np.asarray(V, dtype=np.float64)
    nidx = np.asarray(neutral_idx)
    free = np.setdiff1d(np.arange(n), nidx)
    Vc = V.T
    Vn, Vf = Vc[nidx], Vc[free]
    Sf = np.eye(n)[free]
    Sn = np.eye(n)[nidx]
    P = Sf - Vf @ np.linalg.solve(Vn, Sn)
    E = Sf.T
    return P, E, free


def scale_system(A, B, sx, su):
    """Non-dimensional system: ``x = sx * x~``, ``u - u* = su * u~``.

    Returns ``(A~, B~) = (diag(1/sx) A diag(sx), diag(1/sx) B diag(su))`` (same eigenvalues);
    a gain K~ of the scaled system is ``diag(su) K~ diag(1/sx)`` in SI (:func:`unscale_gain`).
    """
    sx, su = np.asarray(sx, np.float64), np.asarray(su, np.float64)
    return np.asarray(A) * sx[None, :] / sx[:, None], np.asarray(B) * su[None, :] / sx[:, None]


def unscale_gain(Kt, sx, su):
    """SI gain from the gain of the scaled system (see :func:`scale_system`)."""
    return np.asarray(su)[:, None] * np.asarray(Kt) / np.asarray(sx)[None, :]


def reduce_system(A, B, P, E):
    """``(P A E, P B)``: the map on the quotient state (exact when ``A V^T = V^T``)."""
    A, B, P, E = (np.asarray(X, dtype=np.float64) for X in (A, B, P, E))
    return P @ A @ E, P @ B


# ----------------------------------------------------------------------------- objective

def weights_from_theta(theta, n: int):
    """Log parameterisation: ``Q = diag(exp(theta[:n]))``, ``R = diag(exp(theta[n:]))``."""
    w = jnp.exp(theta)
    return jnp.diag(w[:n]), jnp.diag(w[n:])


def lqr_gain(theta, A, B):
    """LQR result (:class:`flapjax.control._lqr.LQRResult`) for the log weights ``theta``."""
    Q, R = weights_from_theta(theta, A.shape[0])
    return dlqr(A, B, Q, R)


def lqr_objective(theta, A, B, sharpness):
    """Smooth spectral radius of ``A - B K(theta)`` and, as aux, the exact one and the status.

    Where the DARE has no stabilising solution the value is ``INFEASIBLE_PENALTY``
    (never NaN). ``sharpness = inf`` is not supported; use the aux exact radius.
    """
    A = jnp.asarray(A, jnp.float64)
    B = jnp.asarray(B, jnp.float64)
    res = lqr_gain(theta, A, B)
    Ac = A - B @ res.K
    ok = res.status == Status.OK
    # distinct eigenvalues in the infeasible branch: eig's derivative stays finite there
    Ac_safe = jnp.where(ok, Ac, jnp.diag(jnp.linspace(0.1, 0.9, A.shape[0])))
    val = smooth_spectral_radius(Ac_safe, sharpness)
    exact = spectral_radius(jax.lax.stop_gradient(Ac_safe))
    val = jnp.where(ok, val, INFEASIBLE_PENALTY)
    exact = jnp.where(ok, exact, INFEASIBLE_PENALTY)
    return val, (exact, res.status)


@dataclasses.dataclass
class WeightResult:
    """Outcome of a weight optimisation (host-side).

    Attributes:
        theta: best log weights [n + m]; q, r: exp of them; K: gain [m, n];
        spectral_radius: exact max |eig(A - B K)| at theta; evaluations: objective
        (+gradient) evaluations in all; evaluations_to: callable -> evaluations needed
        to first reach a value (``None`` if never); wall_s; history: best exact radius
        so far after each step, [steps] (min over starts); per_start: final best per start;
        sharpness: the schedule [steps]; status.
    """

    theta: np.ndarray
    q: np.ndarray
    r: np.ndarray
    K: np.ndarray
    spectral_radius: float
    evaluations: int
    wall_s: float
    history: np.ndarray
    per_start: np.ndarray
    sharpness: np.ndarray
    starts: int
    status: int

    def evaluations_to(self, value: float):
        hit = np.flatnonzero(self.history <= value)
        return None if hit.size == 0 else int((hit[0] + 1) * self.starts)


def sharpness_schedule(steps: int, s0: float, s1: float):
    """Geometric annealing from s0 to s1 over ``steps`` steps."""
    f = jnp.arange(steps, dtype=jnp.float64) / max(steps - 1, 1)
    return s0 * (s1 / s0) ** f


def _run_starts(theta0, A, B, sched, lr, bound):
    opt = optax.adam(lr)
    vg = jax.value_and_grad(lqr_objective, has_aux=True)

    def one(th0):
        def step(c, s):
            th, st, best, best_th = c
            (v, (ex, status)), g = vg(th, A, B, s)
            g = jnp.where(jnp.isfinite(g), g, 0.0)
            better = ex < best
            best_th = jnp.where(better, th, best_th)
            best = jnp.where(better, ex, best)
            upd, st = opt.update(g, st)
            th = jnp.clip(optax.apply_updates(th, upd), -bound, bound)  # projected onto the weight box
            return (th, st, best, best_th), best

        init = (th0, opt.init(th0), jnp.asarray(jnp.inf, jnp.float64), th0)
        (th, _, best, best_th), hist = jax.lax.scan(step, init, sched)
        # the last iterate was never evaluated
        _, (ex, _) = lqr_objective(th, A, B, sched[-1])
        better = ex < best
        return jnp.where(better, th, best_th), jnp.where(better, ex, best), hist

    return jax.vmap(one)(theta0)


_run_starts_jit = jax.jit(_run_starts)


def optimise_weights(A, B, *, starts: int = 8, steps: int = 150, lr: float = 0.1,
                     sharpness: tuple[float, float] = (20.0, 2000.0), init_scale: float = 1.0,
                     seed: int = 0, bound: float | None = None) -> WeightResult:
    """Minimise the largest closed-loop eigenvalue modulus over LQR weights (Vejdani Sec. 5.2).

    Multi-start Adam, vmapped over ``starts`` initial log weights (start 0: identity
    weights; the others ``N(0, init_scale^2)``), with the smooth-max sharpness annealed
    geometrically from ``sharpness[0]`` to ``sharpness[1]``. The best exact spectral
    radius over all iterates and starts is returned. ``bound``: box ``|theta_i| <= bound`` on
    the log weights (projected after each step; ``None``: unbounded).
    """
    A = jnp.asarray(A, jnp.float64)
    B = jnp.asarray(B, jnp.float64)
    n, m = A.shape[0], B.shape[1]
    rng = np.random.default_rng(seed)
    th0 = rng.normal(scale=init_scale, size=(starts, n + m))
    th0[0] = 0.0
    b = np.inf if bound is None else float(bound)
    th0 = jnp.asarray(np.clip(th0, -b, b))
    sched = sharpness_schedule(steps, float(sharpness[0]), float(sharpness[1]))
    t0 = time.perf_counter()
    # optax's bias correction raises a float to an int32 step count: allowed only with
    # standard promotion (the library default; tests run with strict promotion)
    with jax.numpy_dtype_promotion("standard"):
        th, best, hist = _run_starts_jit(th0, A, B, sched, jnp.asarray(lr, jnp.float64),
                                          jnp.asarray(b, jnp.float64))
    best = np.asarray(jax.block_until_ready(best))
    wall = time.perf_counter() - t0
    i = int(np.argmin(best))
    theta = np.asarray(th[i])
    res = lqr_gain(jnp.asarray(theta), A, B)
    history = np.minimum.accumulate(np.min(np.asarray(hist), axis=0))
    return WeightResult(theta=theta, q=np.exp(theta[:n]), r=np.exp(theta[n:]), K=np.asarray(res.K),
                        spectral_radius=float(best[i]), evaluations=int(starts * (steps + 1)), wall_s=wall,
                        history=history, per_start=best, sharpness=np.asarray(sched), starts=int(starts),
                        status=int(res.status))


def exact_radius_fn(A, B):
    """Jitted ``theta -> exact spectral radius of A - B K(theta)`` (penalty if infeasible)."""
    A = jnp.asarray(A, jnp.float64)
    B = jnp.asarray(B, jnp.float64)
    return lambda th: _exact_radius_jit(jnp.asarray(th, jnp.float64), A, B)


_exact_radius_jit = jax.jit(lambda th, A, B: lqr_objective(th, A, B, 1.0)[1][0])  # one compile per shape


def nelder_mead_baseline(A, B, *, theta0=None, max_evaluations: int = 4000, tol: float = 1e-8,
                         bound: float | None = None) -> dict:
    """Derivative-free baseline: scipy Nelder-Mead (adaptive) on the exact spectral radius,
    in the same weight box as :func:`optimise_weights` (``bound``).

    Returns:
        dict ``spectral_radius``, ``evaluations``, ``wall_s``, ``theta``, ``history``
        (best value after each evaluation), ``message``.
    """
    import scipy.optimize

    n, m = np.shape(A)[0], np.shape(B)[1]
    f = exact_radius_fn(A, B)
    x0 = np.zeros(n + m) if theta0 is None else np.asarray(theta0, dtype=np.float64)
    f(jnp.asarray(x0)).block_until_ready()  # compile outside the timing
    hist = []

    def fun(th):
        v = float(f(jnp.asarray(th, dtype=jnp.float64)))
        hist.append(v)
        return v

    t0 = time.perf_counter()
    sol = scipy.optimize.minimize(fun, x0, method="Nelder-Mead",
                                  options=dict(maxfev=int(max_evaluations), xatol=tol, fatol=tol, adaptive=True),
                                  bounds=None if bound is None else [(-float(bound), float(bound))] * (n + m))
    wall = time.perf_counter() - t0
    return dict(spectral_radius=float(sol.fun), evaluations=int(sol.nfev), wall_s=wall, theta=np.asarray(sol.x),
                history=np.minimum.accumulate(np.asarray(hist)), message=str(sol.message))


# ----------------------------------------------------------------------------- closed loop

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


def basin(step_batch: Callable, x_star, u_star, K, P, scale_r, directions, sizes, n_beats: int, lo: float,
          hi: float, *, fraction: float = 0.01) -> list[dict]:
    """Fraction of random perturbations recovered, per size.

    Arguments:
        step_batch: vmapped map ``(X [b, 12], U [b, 6]) -> (X_next, status [b])``.
        directions: [b, 12] perturbation directions (unit scaled norm in reduced coordinates);
            ``x0 = x* + size * direction``.
        sizes: perturbation sizes (scaled norm).

    A sample is recovered when its status stays OK and its scaled reduced error after
    ``n_beats`` is below ``fraction`` of the initial one.
    """
    clip_b = jax.jit(jax.vmap(lambda u: clip_controls(u, u_star, lo, hi)))
    Kp = jnp.asarray(K) @ jnp.asarray(P)
    out = []
    for s in sizes:
        X = jnp.asarray(np.asarray(x_star)[None] + float(s) * np.asarray(directions))
        st = np.zeros(X.shape[0], np.int32)
        for _ in range(int(n_beats)):
            U = jnp.asarray(u_star)[None] - (X - jnp.asarray(x_star)[None]) @ Kp.T
            U, _ = clip_b(U)
            X, s_ = step_batch(X, U)
            st = np.maximum(st, np.asarray(s_))
        Xn = np.asarray(X)
        e = scaled_error(Xn, x_star, P, scale_r) / float(s)
        ok = (st == Status.OK) & np.all(np.isfinite(Xn), axis=1) & (e < fraction)
        out.append(dict(size=float(s), samples=int(X.shape[0]), recovered_fraction=float(np.mean(ok))))
    return out


def random_directions(n: int, free, scale_r, seed: int = 0, dim: int = 12):
    """``n`` random directions in the free coordinates with unit scaled norm."""
    rng = np.random.default_rng(seed)
    D = rng.normal(size=(n, len(free)))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    out = np.zeros((n, dim))
    out[:, np.asarray(free)] = D * np.asarray(scale_r)[None]
    return out
