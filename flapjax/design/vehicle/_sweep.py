"""The vehicle design sweep: many (K_s, N_g, span, chord, frequency) designs of the co-design's vehicle,
each hovered, batched and sharded in resumable chunks.

Every design is the co-design's vehicle (:meth:`flapjax.design.VehicleDesignProblem` setup: the same
model, wing scaling and fixed parameters) at its physical variables. Per design:

* **Hover.** The limit cycle by a fixed number of plain Newton steps on the shooting residual of
  :func:`flapjax.vehicle.hover_solution` (the same unknowns: 12 body and drive states, the 4 free
  waveform coordinates), from the cycle of a nearby design already solved (continuation, below),
  then a fixed number of chord steps (Newton steps on the last Newton step's Jacobian: one wingbeat
  each instead of the Jacobian's 17). Near the root a chord step contracts about as fast as a Newton
  step: from the base cycle to designs halfway to the box's corners (farther than any warm start of
  the shipped grid), 4 Newton steps + 1 chord step reach the residual of 5 Newton steps (4.7e-15).
  Fixed counts keep each device's shard independent (no tolerance loop across a sharded batch, see
  the actuator guide) and nothing is differentiated. Status NOT_CONVERGED where the periodicity
  residual exceeds 1e-9 after the last step, the integrator's status where it failed.
* **Controllability.** The per-wingbeat Jacobians A, B at the cycle (scaled as in the co-design),
  and the closed-loop spectral radius of the LQR for each of a fixed set of weight candidates
  (identity, the sequential design's grouped weights, seeded random grouped log-weights in the
  co-design's box): ``spectral_radius`` is the smallest, ``lqr_candidate`` which one.
* **Outputs.** Hover power of both motors, peak voltage, stroke amplitude, peak current, the hover
  residual and force error, feasibility against the co-design's limits.

Continuation. The designs are ordered greedily: each chunk holds the unsolved designs nearest (in the
co-design's box coordinates) to the designs of earlier chunks, each warm-started from its nearest
solved one (the base cycle for the first chunk). The order depends only on the designs, so a resumed
run computes the same chunks from the same warm starts.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ...status import Status

__all__ = ["continuation_order", "newton_chord", "sweep_vehicle_designs", "weight_candidates", "SWEEP_OUTPUTS"]

SWEEP_OUTPUTS = ("power_W", "voltage_peak_V", "stroke_amplitude_deg", "current_peak_A", "spectral_radius",
                 "spectral_radius_identity", "lqr_candidate", "periodicity_residual", "force_error_N", "frequency_hz",
                 "status")
"""Per-design outputs of :func:`sweep_vehicle_designs` (SI, angles in degrees)."""


def continuation_order(U, u_base, size: int):
    """The continuation order of designs in box coordinates.

    Arguments:
        U: (n, k) designs (box coordinates, e.g. log-scaled to [0, 1]). u_base: (k,) the solved base design.
        size: designs per chunk; a design's warm start is always in an earlier chunk (or the base).

    Returns:
        (order (n,) design indices in solve order, parent (n,) for each design the design it starts from,
        -1 for the base).
    """
    U = np.asarray(U, np.float64)
    n = U.shape[0]
    d = np.linalg.norm(U - np.asarray(u_base)[None], axis=1)
    parent = np.full(n, -1)
    done = np.zeros(n, bool)
    order = []
    while len(order) < n:
        cand = np.flatnonzero(~done)
        pick = cand[np.lexsort((cand, d[cand]))[:size]]
        order.extend(pick.tolist())
        done[pick] = True
        rest = np.flatnonzero(~done)
        if rest.size:
            dn = np.linalg.norm(U[rest][:, None, :] - U[pick][None, :, :], axis=2)
            j = np.argmin(dn, axis=1)
            closer = dn[np.arange(rest.size), j] < d[rest]
            d[rest[closer]] = dn[np.arange(rest.size), j][closer]
            parent[rest[closer]] = pick[j[closer]]
    return np.asarray(order), parent


def weight_candidates(sequential, bound: float, count: int, seed: int = 0):
    """LQR grouped log-weight candidates [count, groups]: identity (0), the sequential ones, then seeded uniform
    draws in [-bound, bound]."""
    sequential = np.asarray(sequential, np.float64)
    rng = np.random.default_rng(seed)
    rows = [np.zeros_like(sequential), sequential]
    rows += list(rng.uniform(-bound, bound, (max(count - 2, 0), sequential.size)))
    return np.stack(rows[:max(count, 1)])


def newton_chord(fun, z0, newton_steps: int, chord_steps: int):
    """A fixed number of Newton steps on ``fun(z) = 0``, then chord steps on the last Newton step's Jacobian.

    A step whose result is not finite keeps its iterate. No tolerance loop: under ``vmap`` and sharding
    every element takes the same steps (module docstring, "Hover").

    Arguments:
        fun: the residual R^n -> R^n. z0: the start [n]. newton_steps: steps with a fresh Jacobian
            (forward mode), at least 1. chord_steps: then steps with the last one (one evaluation each).

    Returns:
        The last iterate [n].
    """
    from ...linalg import gauss_solve

    def update(z, J, r):
        z1 = z + gauss_solve(J, -r)
        return jnp.where(jnp.all(jnp.isfinite(z1)), z1, z)

    def twice(z):  # one evaluation: the residual differentiated, and as the aux value
        r = fun(z)
        return r, r

    def newton(_, zJ):
        J, r = jax.jacfwd(twice, has_aux=True)(zJ[0])
        return update(zJ[0], J, r), J

    def chord(_, zJ):
        return update(zJ[0], zJ[1], fun(zJ[0])), zJ[1]

    zJ = jax.lax.fori_loop(0, newton_steps, newton, (z0, jnp.zeros((z0.shape[0],) * 2, z0.dtype)))
    return jax.lax.fori_loop(0, chord_steps, chord, zJ)[0]


def _design(setup, newton_steps, chord_steps, fixed, element):
    from ...vehicle import controls_to_u, peak_voltage, u_to_controls
    from ...vehicle._hover import _shooting
    from ._chain import _at_cycle

    xp, y0, u0 = element
    p, T = setup.vehicle(xp, fixed)
    prob = _shooting(p, setup.steps, setup.free)
    k0 = u_to_controls(p, u0, T)

    z = newton_chord(lambda z_: prob.residual(z_, k0)[0], prob.pack(y0, k0), newton_steps, chord_steps)
    y, k = prob.start(z, k0)
    u, T1 = controls_to_u(p, k)
    c = _at_cycle(setup, p, y, u, T1, jnp.int32(Status.OK))
    out = dict(power_W=c["power"], voltage_peak_V=jnp.max(peak_voltage(p, u)),
               stroke_amplitude_deg=jnp.degrees(jnp.max(jnp.abs(c["phi"]))),
               current_peak_A=jnp.max(jnp.abs(c["current"])), periodicity_residual=c["residual"],
               force_error_N=c["force_error"], frequency_hz=1.0 / T1)
    A, B, st = c["A"], c["B"], c["status"].astype(jnp.int32)
    finite = jnp.all(jnp.isfinite(jnp.stack(list(out.values())))) & jnp.all(jnp.isfinite(A)) & jnp.all(jnp.isfinite(B))
    out["status"] = jnp.where(finite, st, jnp.maximum(st, jnp.int32(Status.UNSTABLE)))
    return out, y, u, A, B


@jax.jit
def _spectral_radii(A, B, thetas):
    """Closed-loop spectral radius of every design [n] for every weight candidate [c]: (n, c).

    Its own program, one (design, candidate) pair after another unless :func:`flapjax.linalg.batched_lapack`
    (:func:`flapjax.linalg.mapped`): a vmapped batch of DAREs
    (the doubling iteration with LAPACK solves inside a while loop) can stall XLA:CPU's thread pool
    (:mod:`flapjax.linalg`; the history is in the development notes); mapped, it runs."""
    from ...control._weights import lqr_objective
    from ...linalg import mapped
    from ._problem import expand_weights

    n, c = A.shape[0], thetas.shape[0]
    pairs = (jnp.repeat(A, c, axis=0), jnp.repeat(B, c, axis=0), jnp.tile(thetas, (n, 1)))
    rho = mapped(lambda t: lqr_objective(expand_weights(t[2]), t[0], t[1], 200.0)[1][0], pairs)
    return rho.reshape(n, c)


def sweep_vehicle_designs(problem, X, *, newton_steps: int = 4, chord_steps: int = 2, candidates=None, chunk: int = 64,
                          folder=None, key: str = "", progress: bool = True) -> dict:
    """Hover, power, voltage, stroke, current and closed-loop spectral radius of many vehicle designs.

    Arguments:
        problem: the :class:`~flapjax.design.VehicleDesignProblem` (its model, base cycle, fixed parameters).
        X: (n, k) physical designs (SI), columns in ``problem.setup.physical`` order.
        newton_steps: plain Newton steps per design (from its warm start), at least 1; chord_steps: then
            Newton steps on the last step's Jacobian (module docstring, "Hover").
        candidates: (c, groups) LQR grouped log-weights (:func:`weight_candidates`; default: identity).
        chunk: designs per chunk (one compiled program, sharded over the local devices); folder, key:
            where the chunks are saved and the run's identity (:func:`flapjax.chunks.run_chunked`).

    Returns:
        dict of (n,) arrays in the order of ``X``: :data:`SWEEP_OUTPUTS`, ``order`` (solve position) and
        ``parent`` (warm-start design, -1: the base), plus ``chunks`` (computed, reused, total).
    """
    from ...chunks import run_chunked
    from ...sharding import batched_map
    from ._problem import WEIGHT_GROUPS

    setup = problem.setup
    X = np.asarray(X, np.float64).reshape(-1, len(setup.physical))
    n = X.shape[0]
    lo, hi = np.asarray(problem.lower)[:X.shape[1]], np.asarray(problem.upper)[:X.shape[1]]
    box = lambda x: (np.log(x) - np.log(lo)) / (np.log(hi) - np.log(lo))  # noqa: E731
    order, parent = continuation_order(box(X), box(np.asarray(problem.x0)[:X.shape[1]]), int(chunk))
    y_base, u_base, _ = setup.cycle.value
    thetas = np.zeros((1, len(WEIGHT_GROUPS))) if candidates is None else np.asarray(candidates, np.float64)
    fixed = np.asarray(problem.fixed())
    if int(newton_steps) < 1:
        raise ValueError(f"newton_steps must be >= 1 (the chord steps reuse the last Newton step's Jacobian), "
                         f"got {newton_steps}")
    fn = functools.partial(_design, setup, int(newton_steps), int(chord_steps))
    cycles = {}  # design index -> (y, u) of its cycle (a failed one: its own start), the warm starts of later chunks
    pos = np.empty(n, int)
    pos[order] = np.arange(n)

    def start_of(i):
        j = parent[i]
        if j < 0 or j not in cycles:
            return np.asarray(y_base), np.asarray(u_base)
        return cycles[j]

    def compute(a, b, previous):
        for c, part in enumerate(previous):  # chunks loaded from disk on a resumed run
            for m, i in enumerate(order[c * int(chunk):c * int(chunk) + len(part["power_W"])]):
                if i not in cycles:
                    cycles[i] = (part["y"][m], part["u"][m]) if part["status"][m] == Status.OK else start_of(i)
        idx = order[a:b]
        starts = [start_of(i) for i in idx]
        Y0 = np.stack([s[0] for s in starts])
        U0 = np.stack([s[1] for s in starts])
        out, y, u, A, B = batched_map(fn, fixed, (X[idx], Y0, U0), chunk=int(chunk))
        pad = np.minimum(np.arange(int(chunk)), len(idx) - 1)  # one program shape for every chunk, the last too
        rho = np.asarray(_spectral_radii(A[pad], B[pad], thetas))[:len(idx)]
        best = np.argmin(rho, axis=1)
        out = dict(out, spectral_radius=rho[np.arange(len(idx)), best], spectral_radius_identity=rho[:, 0],
                   lqr_candidate=best.astype(np.int32))
        for m, i in enumerate(idx):
            cycles[i] = (y[m], u[m]) if out["status"][m] == Status.OK else start_of(i)
        return dict(out, y=y, u=u)

    ch = run_chunked(folder, n, int(chunk), compute, key=key, desc="vehicle designs", progress=progress, previous=True)
    res = {k: np.asarray(v)[pos] for k, v in ch.arrays.items() if k in SWEEP_OUTPUTS}
    res.update(order=pos, parent=parent, chunks={"computed": ch.computed, "reused": ch.reused, "total": ch.total})
    return res
