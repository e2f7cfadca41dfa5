"""Per-wingbeat LQR of the vehicle on its waveform inputs, over the full 16-dimensional state.

Unlike the hover controller (:mod:`flapjax.control`, which acts on the 8-state quotient and
leaves x, y, z and yaw neutral), the vehicle's LQR regulates every state, positions and
heading included: u_k = clip(u* - K (y_k - y*)), set at the waveform's start and held for the
wingbeat. Position is held through attitude (bias -> pitch -> x, amplitude difference -> roll
-> y), altitude through the amplitude (or the level), heading through the split-cycle
difference. The map is the vehicle's Poincare map (:func:`flapjax.vehicle.vehicle_jacobians`,
less the crank's 2 pi turn for the four-bar), its Jacobians by forward-mode autodiff; the DARE
and the weight design are :mod:`flapjax.control` (:func:`flapjax.control.dlqr`, the LQR-weight
problem on the optimisation core, on the non-dimensional system: states / :func:`state_scale`,
inputs / :func:`input_scale`). :func:`stabilizability` reports, by the PBH test, any mode with
|lambda| >= 1 that the inputs cannot reach (then no gain makes every multiplier < 1).

With ``lqr.period_input`` the waveform's period is one more per-wingbeat input (B gains the column
dP/dT, K a row): T_k = T - K_T (y_k - y*), held within ``lqr.period_change_max`` of T, as the hover
controller's period change (``max_period_change`` in the recoveries). On the four-bar it moves the
crank's phase against the waveform and the lift directly, which the voltage levels do only through
the crank's speed.

The nonlinear closed loop (:func:`vehicle_closed_loop`) is the periodic-orbit core's
(:func:`flapjax.orbit.closed_loop`) on the :class:`VehicleMap`, with the inputs clipped to the motor's
voltage limit (:func:`clip_inputs`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..orbit import closed_loop, recovery_metrics
from ..status import Status
from ._map import VehicleMap
from ..flight._model import VehicleParams

__all__ = ["RECOVERY_PERTURBATIONS", "weight_groups", "recovery_groups", "tune_vehicle_weights", "recovery_states",
           "input_scale", "stabilizability", "vehicle_lqr", "vehicle_closed_loop",
           "vehicle_recovery_metrics"]

RECOVERY_PERTURBATIONS = {
    "pitch": (4, "nose-down pitch angle (+pitch turns body x toward -z)"),
    "roll": (3, "roll angle"),
    "altitude": (2, "altitude offset z"),
}
"""Perturbation name -> (state index, label) of the vehicle's recovery runs."""


def weight_groups(n_inputs: int = 6, n_states: int = 16) -> dict:
    """LQR log-weight groups: name -> indices into theta = (log q [n_states], log r [n_inputs]) of the scaled system.

    The states are the vehicle's [q, q_dot], q = (body position 3, attitude 3, drive strokes 2) and, with
    pitch hinges (``n_states = 20``), the two pitch angles (group ``lqr.q_pitch``). The inputs are (left,
    right) halves whose last entry is the split-cycle sigma; the rest are voltages (amplitude and bias, or
    the levels).
    """
    per, n = n_inputs // 2, n_states
    nq = n // 2
    volts = tuple(n + side * per + j for side in (0, 1) for j in range(per - 1))
    groups = {"lqr.q_position": (0, 1, 2), "lqr.q_attitude": (3, 4, 5), "lqr.q_drive": (6, 7)}
    if nq == 10:
        groups["lqr.q_pitch"] = (8, 9)
    return dict(groups, **{"lqr.q_rates": tuple(range(nq, n)), "lqr.r_voltage": volts,
                           "lqr.r_split": (n + per - 1, n + n_inputs - 1)})


def recovery_groups(n_inputs: int = 6, n_states: int = 16, period_input: bool = False) -> dict:
    """The groups of :func:`weight_groups` with the rates split by kind (``lqr.q_rates_body``: the body's six,
    ``lqr.q_rates_drive``: the strokes', ``lqr.q_rates_pitch``: the pitch angles', with hinges) and, with the period
    as an input, its weight (``lqr.r_period``, last): the offsets :func:`tune_vehicle_weights` moves."""
    g = weight_groups(n_inputs, n_states)
    nq = n_states // 2
    rates = {"lqr.q_rates_body": tuple(range(nq, nq + 6)), "lqr.q_rates_drive": (nq + 6, nq + 7)}
    if nq == 10:
        rates["lqr.q_rates_pitch"] = (nq + 8, nq + 9)
    out = {}
    for name, idx in g.items():
        if name == "lqr.q_rates":
            out.update(rates)
        else:
            out[name] = idx
    if period_input:
        out["lqr.r_period"] = (n_states + n_inputs,)
    return out


def input_scale(p: VehicleParams, period=None):
    """Scale of the inputs in the LQR weights: 1 V for amplitudes, biases and levels, 0.05 for sigma, and,
    given the ``period`` T [s] (the period as an input, last), 0.05 T."""
    per_motor = p.n_inputs // 2
    su = ([1.0] * (per_motor - 1) + [0.05]) * 2
    return np.array(su + ([0.05 * float(period)] if period is not None else []))


def stabilizability(A, B, tol: float = 1e-7) -> dict:
    """PBH test: the modes with |lambda| >= 1 - 1e-9 for which rank [A - lambda I, B] < n.

    Returns:
        dict ``stabilizable`` (bool), ``unreachable`` (list of [Re, Im] of such modes),
        ``controllability_rank`` (numerical rank of [B, AB, ..., A^{n-1} B], relative tol).
    """
    A, B = np.asarray(A), np.asarray(B)
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1 - 1e-9:
            s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
            if s[-1] < tol * s[0]:
                bad.append([float(lam.real), float(lam.imag)])
    blocks, M = [], B
    for _ in range(n):
        blocks.append(M / max(np.linalg.norm(M), 1e-300))
        M = A @ M
    s = np.linalg.svd(np.hstack(blocks), compute_uv=False)
    return dict(stabilizable=not bad, unreachable=bad, controllability_rank=int(np.sum(s > 1e-10 * s[0])))


def vehicle_lqr(A, B, sx, su, *, design: bool = True, starts: int = 4, steps: int = 100, rounds: int = 5,
                lr: float = 0.1, bound: float = 3.0, seed: int = 0, method: str = "adam", screen: int = 256,
                max_iter: int = 100, log_weights=None) -> dict:
    """LQR gain of the vehicle's per-wingbeat map, identity weights or designed weights.

    Arguments:
        A, B: dP/dy [16, 16], dP/du [16, m] (SI); sx, su: state and input scales;
        design: optimise the diagonal weights (minimum closed-loop spectral radius,
            :func:`flapjax.control.design_weights`) or keep identity weights;
        starts, steps, rounds, lr, bound, seed: the weight design (:func:`flapjax.control.weight_options`).
        method: ``"adam"`` (the continuation, :func:`flapjax.control.weight_options`) or ``"nonsmooth"``
            (:func:`flapjax.control.nonsmooth_options`: ``screen`` screened log weights, BFGS with a weak
            Wolfe line search from the ``starts`` best for ``max_iter`` iterations, gradient sampling).
        log_weights: given log-weights (log q [n], log r [m]) of the scaled system: their gain, no design.

    Returns:
        dict ``K`` [6, 16] (SI, u = u* - K (y - y*)), ``spectral_radius`` (max |eig(A - B K)|),
        ``spectral_radius_identity``, ``eigenvalues`` (closed loop), ``q``, ``r``, ``status``
        (``"ok"`` or why not), ``stabilizability`` (:func:`stabilizability`).
    """
    from ..control import (design_weights, dlqr, nonsmooth_options, scale_system, unscale_gain, weight_options,
                           weight_problem)

    if method not in ("adam", "nonsmooth"):
        raise ValueError(f"vehicle_lqr: method {method!r}: expected 'adam' or 'nonsmooth'")

    sx, su = np.asarray(sx), np.asarray(su)
    At, Bt = scale_system(A, B, sx, su)
    n, m = At.shape[0], Bt.shape[1]
    stab = stabilizability(At, Bt)
    r0 = dlqr(At, Bt, np.eye(n), np.eye(m))
    rho0 = float(r0.spectral_radius)
    Kt, q, r, status = np.asarray(r0.K), np.ones(n), np.ones(m), Status(int(r0.status)).name.lower()
    if log_weights is not None:
        w = np.asarray(log_weights, float)
        if w.shape != (n + m,):
            raise ValueError(f"vehicle_lqr: {w.size} log-weights given, expected {n + m} ({n} states, {m} inputs)")
        rg = dlqr(At, Bt, np.diag(np.exp(w[:n])), np.diag(np.exp(w[n:])))
        Kt, q, r, status = np.asarray(rg.K), np.exp(w[:n]), np.exp(w[n:]), Status(int(rg.status)).name.lower()
    elif design:
        problem = weight_problem(At, Bt, bound=bound)
        opts = (nonsmooth_options(problem, screen=screen, starts=starts, max_iter=max_iter, seed=seed)
                if method == "nonsmooth" else
                weight_options(problem, starts=starts, steps=steps, rounds=rounds, lr=lr, seed=seed))
        wd = design_weights(problem, opts, sensitivities=False)
        if wd.status == "ok" and wd.spectral_radius < rho0:
            Kt, q, r, status = np.asarray(wd.K), wd.q, wd.r, "ok"
    K = unscale_gain(Kt, sx, su)
    eig = np.linalg.eigvals(np.asarray(A) - np.asarray(B) @ K)
    rho = float(np.max(np.abs(eig)))
    if status == "ok" and not rho < 1.0:
        status = "unstable"
    return dict(K=K, spectral_radius=rho, spectral_radius_identity=rho0, eigenvalues=eig, q=np.asarray(q),
                r=np.asarray(r), status=status, stabilizability=stab)


def vehicle_closed_loop(p: VehicleParams, y_star, u_star, T, K, Y0, n_beats: int, voltage_max: float, *,
                        steps: int, period_change_max: float = 0.2) -> list[dict]:
    """The nonlinear per-wingbeat closed loop from a batch of initial states, in one program
    (:func:`flapjax.orbit.closed_loop` on the :class:`VehicleMap`).

    Arguments:
        K: the gain [m, 16] on the m waveform inputs, or [m + 1, 16] whose last row moves the waveform's
            period too: T_k = T - K_T (y_k - y*), held within T (1 +- ``period_change_max``)
            (``lqr.period_input``; the crank's phase and the lift follow the period directly).

    Returns:
        a list (one per row of Y0) of dicts ``y`` [N+1, 16] (the crank's turns removed), ``u`` [N, m]
        (applied), ``period_change`` [N] (T_k / T - 1), ``saturated`` [N], ``status`` (worst; a run stops
        at its first failed wingbeat).
    """
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    K = np.asarray(K, float)
    m = len(u_star)
    if K.shape[0] == m:
        K = np.vstack([K, np.zeros((1, K.shape[1]))])  # the period held
    vmap_ = VehicleMap(p, int(steps), f(voltage_max), f(period_change_max))
    runs = closed_loop(vmap_, y_star, np.append(np.asarray(u_star, float), float(T)), K, Y0, n_beats)
    for r in runs:
        r["u"], r["u_raw"] = r["u"][:, :m], r["u_raw"][:, :m]
    return runs


def recovery_states(y_star, values: dict):
    """The recoveries' initial states [3, n]: the cycle's state with each of :data:`RECOVERY_PERTURBATIONS` added
    (sizes: the config's ``[recovery]`` table), in that order."""
    rc = values["recovery"]
    Y0 = np.repeat(np.asarray(y_star, float)[None], len(RECOVERY_PERTURBATIONS), axis=0)
    for i, (name, (idx, _)) in enumerate(RECOVERY_PERTURBATIONS.items()):
        Y0[i, idx] += rc[name]
    return Y0


def tune_vehicle_weights(p: VehicleParams, y_star, u_star, T, A, B, sx, su, theta0, values: dict, *, steps: int,
                         evaluations: int, bound: float = 2.0, wingbeats: int = 30) -> dict:
    """The LQR weights tuned on the vehicle's own nonlinear recoveries (:func:`flapjax.control.tune_recovery_weights`
    on the :class:`VehicleMap`, the offsets of :func:`recovery_groups` from ``theta0``).

    Arguments:
        p, y_star, u_star, T: the vehicle and its cycle; A, B: the SI map (B with the period's column last when the
            period is an input); sx, su: the scales; theta0: log-weights (log q, log r) of the scaled system to start
            from; values: the config's values (``[recovery]`` sizes, the voltage and period limits);
        steps: Tsit5 steps per wingbeat; evaluations, bound, wingbeats: the tuning's budget, box and run length.

    Returns:
        :func:`flapjax.control.tune_recovery_weights`'s dict with ``groups`` (the offsets' names).
    """
    from ..control import scale_system
    from ..control._recovery import tune_recovery_weights

    with_T = np.shape(B)[1] == len(u_star) + 1
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    vmap_ = VehicleMap(p, int(steps), f(values["motor"]["voltage_max"]), f(values["lqr"]["period_change_max"]))
    At, Bt = scale_system(A, B, sx, su)
    groups = recovery_groups(p.n_inputs, p.n_states, with_T)
    out = tune_recovery_weights(vmap_, At, Bt, sx, su, theta0, y_star, np.append(np.asarray(u_star, float), float(T)),
                                recovery_states(y_star, values), groups, evaluations=int(evaluations),
                                bound=float(bound),
                                n_beats=int(wingbeats))
    out["groups"] = list(groups)
    return out


def vehicle_recovery_metrics(run: dict, y_star, u_star, sx, su, *, fraction: float = 0.01) -> dict:
    """Recovery of one closed-loop run: :func:`flapjax.orbit.recovery_metrics` on the scaled full state
    |(y_k - y*) / sx| (positions and heading included), with the input excursions.

    Returns:
        the core's dict (``status``, ``wingbeats_to_1pct``, ``max_period_change``, ``saturated``,
        ``saturated_beats``, ``final_error``, ``errors``) and ``max_input_change`` (max |u_k - u*| / su),
        ``max_voltage_change_V``.
    """
    met = recovery_metrics(run, y_star, sx, fraction=fraction)
    du = np.asarray(run["u"]) - np.asarray(u_star)[None]
    volt = np.abs(du.reshape(du.shape[0], 2, -1)[:, :, :-1]) if du.size else np.zeros(1)  # all but sigma
    met.update(max_input_change=float(np.max(np.abs(du) / np.asarray(su))) if du.size else 0.0,
               max_voltage_change_V=float(np.max(volt)))
    return met
