"""The vehicle co-design's hover chain: the static setup of the problem and, at a design, its hovering limit
cycle with everything the problem needs at it (power, force error, the scaled per-wingbeat Jacobians A, B,
the sampled stroke and currents) and their exact first derivatives (:mod:`._problem`, "Derivatives").

* :class:`_Setup` (base vehicle, warm start, numerics) and :meth:`_Setup.vehicle`, the vehicle at a design.
* :func:`_root_step` and :func:`_ab_tangents`: the two compiled programs; :func:`_newton_host`: the Newton on
  the host over the first; :func:`_values_host`, :func:`_jacobian_host`: the chain's outputs and their
  derivatives (implicit function theorem at the root); ``_hover_chain``: the ``jax.custom_jvp`` the problem
  calls, through ``jax.pure_callback``.
* :func:`solve_base_cycle`: the base vehicle's cycle by the same programs.
* :func:`_at_cycle`: the outputs at a solved cycle inside one traced program (the design sweep's).
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import hashlib
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from ...compilation import FAST_COMPILE, program
from ...status import Status

if TYPE_CHECKING:
    from ._problem import VehicleDesignProblem

__all__ = ["solve_base_cycle", "compile_chain_ahead"]


class _Frozen:
    """A pytree held as a static field: hashed and printed by its content (so that programs are keyed
    by it, on disk too), never traced."""

    def __init__(self, value):
        self.value = value
        leaves, treedef = jax.tree_util.tree_flatten(value)
        h = hashlib.sha256(str(treedef).encode())
        for x in leaves:
            a = np.asarray(x)
            h.update(str((a.shape, a.dtype)).encode())
            h.update(np.ascontiguousarray(a).tobytes())
        self.digest = h.hexdigest()[:24]

    def __hash__(self):
        return hash(self.digest)

    def __eq__(self, other):
        return isinstance(other, _Frozen) and other.digest == self.digest

    def __repr__(self):
        return f"Frozen({self.digest})"


class _Setup(eqx.Module):
    """The static part of the problem: base vehicle, base cycle, numerics (hashable by content)."""

    base: _Frozen = eqx.field(static=True)  # flapjax.vehicle.VehicleParams
    cycle: _Frozen | None = eqx.field(static=True)  # (y* [n], u* [6], T* [s]) of the base vehicle (the warm start)
    physical: tuple = eqx.field(static=True)  # names of the physical variables, in order
    steps: int = eqx.field(static=True)
    samples: int = eqx.field(static=True)
    free: tuple = eqx.field(static=True)
    newton_steps: int = eqx.field(static=True)
    tol: float = eqx.field(static=True)
    held: _Frozen | None = eqx.field(static=True, default=None)  # the base's 7 control coordinates (T, c) [7]

    @property
    def model(self) -> "_Setup":
        """This setup without its warm start (``cycle``): what the warm-start program :func:`_start` is keyed by, so
        that the base cycle's solve and the designs' share it."""
        return dataclasses.replace(self, cycle=None)

    @property
    def tangent_model(self) -> "_Setup":
        """This setup without its warm start and held controls either: what the chain's two programs are keyed by
        (:func:`_root_step` takes the held controls as an input, :func:`_ab_tangents` the whole wingbeat input
        w), so that both can be prepared before the base cycle is settled."""
        return dataclasses.replace(self, cycle=None, held=None)

    @property
    def n(self) -> int:
        """The vehicle's state size (16; 20 with pitch hinges): also the number of shooting unknowns."""
        return self.base.value.n_states

    @property
    def fourbar(self) -> bool:
        """Whether the base vehicle is crank-driven through a four-bar (:attr:`flapjax.vehicle.VehicleParams.fourbar`)."""
        return self.base.value.fourbar

    def vehicle(self, xp, fixed):
        """The vehicle at a design.

        Arguments:
            xp: the physical variables (``physical`` order, SI); fixed: the values of
                :data:`flapjax.design.FIXED`.

        Returns:
            (VehicleParams, drive period T [s]).
        """
        p = self.base.value
        v = dict(zip(self.physical, [xp[i] for i in range(len(self.physical))]))
        d, b = p.drive, p.body
        two = lambda s: jnp.full((2,), 1.0) * s  # noqa: E731
        S0, c0 = b.wing_length, b.wing_chord
        S, c = v.get("wing.span", S0), v.get("wing.chord", c0)
        d = eqx.tree_at(lambda t: (t.spring_N_m_rad, t.gear.ratio, t.motor.resistance_ohm, t.motor.torque_constant_N_m_A),
                        d, (two(v.get("spring.stiffness", d.spring_N_m_rad[0])), two(v.get("gear.ratio", d.gear.ratio[0])),
                            two(fixed[2]), two(fixed[3])))
        if self.fourbar:
            lk = d.transmission.linkage
            L = [v.get(f"fourbar.L{i}_L1", getattr(lk, f"L{i}") / lk.L1) * lk.L1 for i in (2, 3, 4)]
            d = eqx.tree_at(lambda t: (t.transmission.linkage.L2, t.transmission.linkage.L3, t.transmission.linkage.L4),
                            d, tuple(L))
        b = eqx.tree_at(lambda t: (t.wing_length, t.wing_chord, t.wing_mass, t.body_mass, t.air_density), b,
                        (S, c, b.wing_mass * (S * c) / (S0 * c0), fixed[0], fixed[1]))
        if "wing.r2" in v:
            b = eqx.tree_at(lambda t: t.planform.r2, b, v["wing.r2"])
        hinge, plate = p.hinge, p.wing_inertia
        if hinge is not None:
            hinge = eqx.tree_at(lambda h: (h.stiffness_N_m_rad, h.rest_rad, h.stop_angle_rad), hinge,
                                (v.get("hinge.stiffness", hinge.stiffness_N_m_rad), v.get("hinge.rest_angle", hinge.rest_rad),
                                 v.get("hinge.stop_angle", hinge.stop_angle_rad)))
            if plate is not None and ("wing.span" in v or "wing.chord" in v):  # the given plate, stretched
                from ...flight._hinge import scaled_plate

                plate = scaled_plate(plate, S / S0, c / c0)
        if "drive.frequency" in v:
            T = 1.0 / v["drive.frequency"]
        elif self.cycle is not None or self.held is not None:  # the base period (with the period free: its
            # starting value, replaced by the solve's unknown)
            T = jnp.asarray(self.cycle.value[2] if self.cycle is not None else self.held.value[0], jnp.float64)
        else:  # a tangent_model: its programs take the period from their inputs
            T = None
        return dataclasses.replace(p, drive=d, body=b, hinge=hinge, wing_inertia=plate), T


def _scaled(p, T, A, B):
    """dP/dy, dP/du on the scaled system of :func:`flapjax.vehicle.vehicle_lqr`: (sx_j / sx_i) A_ij, (su_j / sx_i) B_ij."""
    from ...vehicle import input_scale, state_scale

    sx, su = state_scale(p, T), jnp.asarray(input_scale(p))
    return A * sx[None, :] / sx[:, None], B * su[None, :] / sx[:, None]


def _at_cycle(setup: _Setup, p, y, u, T1, st):
    """Everything the sweep needs at a solved cycle (y, u, T1) of vehicle ``p``: power, force
    error, periodicity residual, the scaled per-wingbeat Jacobians A, B, the sampled stroke and current, and
    the status (``st``: the solve's; NOT_CONVERGED where the residual exceeds 1e-9)."""
    from ...vehicle import crank_shift, state_scale, trajectory, wingbeat

    def beat(y_, u_):
        y1, I, s = wingbeat(p, y_, u_, T1, steps=setup.steps)
        return y1, (y1, I, s)

    (A, B), (y1, I, s1) = jax.jacfwd(beat, argnums=(0, 1), has_aux=True)(y, u)
    sx = state_scale(p, T1)
    A, B = _scaled(p, T1, A, B)
    ts = jnp.linspace(0.0, 1.0, setup.samples, endpoint=False) * T1
    tr, s2 = trajectory(p, y, u, T1, ts, setup.steps)
    residual = jnp.max(jnp.abs((y1 - y - crank_shift(p)) / sx))
    status = jnp.maximum(jnp.maximum(st, s1), s2)
    status = jnp.where((residual <= 1e-9) | (status != Status.OK), status, jnp.int32(Status.NOT_CONVERGED))
    return dict(power=jnp.sum(I["electrical"]) / T1, force_error=I["force"][2] / T1 - p.body.weight,
                residual=residual, y=y, u=u, T=T1, A=A, B=B,
                phi=tr["phi"], current=tr["current"], status=status)


# ---- the hover chain, host-side Newton over two small programs
#
# A design's chain is: its hovering cycle (Newton on the shooting residual of
# flapjax.vehicle.hover_solution, the same unknowns z), then everything the problem needs at it. The
# Newton runs on the host over one program (_root_step): one wingbeat from the shooting unknowns with its
# first derivatives in zeta = (z, xp, fixed), forward mode; at the root the same call's derivatives give
# the implicit-function-theorem derivative dz/dtheta = -R_z^-1 R_theta and the total derivative of every
# output. The second derivatives the spectral radius needs (dA/dtheta, dB/dtheta, A = dP/dy and B = dP/du
# of one wingbeat) are a second program (_ab_tangents): the JVP of the Jacobians along the total
# directions. No program holds a Newton loop or differentiates through one: compiled inside a traced
# Newton (and a JVP of it) the chain took ~150 s of tracing and compiling on 2 cores, these two ~25 s.


def _split_w(setup: _Setup, w):
    """w = (y0 [setup.n], u [n_inputs], T, xp [k], fixed [4]) -> its parts."""
    nu, k, n = setup.base.value.n_inputs, len(setup.physical), setup.n
    return w[:n], w[n:n + nu], w[n + nu], w[n + 1 + nu:n + 1 + nu + k], w[n + 1 + nu + k:]


def _inputs(setup: _Setup, zeta, held):
    """The wingbeat's inputs w at zeta = (z [setup.n] shooting unknowns of :func:`flapjax.vehicle.hover_solution`,
    xp [n], fixed [4]), the held control coordinates being ``held`` (the base's, ``setup.held``)."""
    from ...vehicle import controls_to_u
    from ...vehicle._hover import _shooting

    n, k = setup.n, len(setup.physical)
    z, xp, fixed = zeta[:n], zeta[n:n + k], zeta[n + k:]
    p, T = setup.vehicle(xp, fixed)
    T = held[0] if T is None else T
    y0, k = _shooting(p, setup.steps, setup.free).start(z, held.at[0].set(T))
    u, T1 = controls_to_u(p, k)
    return jnp.concatenate([y0, u, jnp.stack([T1]), xp, fixed])


@program(name="flapjax.design.vehicle_start")
def _start(setup: _Setup, xp, fixed, y, u, T):
    """The shooting unknowns z [setup.n] of the warm start (y, u, T) at the design (``setup``: a ``model``)."""
    from ...vehicle import u_to_controls
    from ...vehicle._hover import _shooting

    p, Tv = setup.vehicle(xp, fixed)
    T = Tv if "drive.frequency" in setup.physical else T
    return _shooting(p, setup.steps, setup.free).pack(y, u_to_controls(p, u, T))


def _beat(setup: _Setup, w):
    """One wingbeat from w (dense Tsit5, fixed steps): y(T), the electrical energy and force integrals, and
    phi, the currents and the pitch from the vertical plate (zero without hinges) at ``samples`` times of the
    period; status."""
    from ...vehicle import stroke_and_current, voltage
    from ...vehicle._wingbeat import _solve, _split

    y0, u, T, xp, fixed = _split_w(setup, w)
    p, _ = setup.vehicle(xp, fixed)
    sol, st = _solve(p, y0, u, T, setup.steps, None, None, "forward", True)
    zT, n = sol.ys[-1], setup.n
    I = _split(zT[n:])

    def at(t):  # not the whole field: its equations would be transformed again with this loop's
        y_t = sol.evaluate(t / T)[:n]
        phi_t, cur_t = stroke_and_current(p, y_t, voltage(p, t, u, T))
        psi_t = y_t[8:10] - jnp.pi / 2 if p.hinge is not None else jnp.zeros(2)  # pitch from the vertical plate
        return phi_t, cur_t, psi_t

    phi, cur, psi = jax.lax.map(at, jnp.linspace(0.0, 1.0, setup.samples, endpoint=False) * T)
    return dict(y1=zT[:n], electrical=I["electrical"], force=I["force"], phi=phi, current=cur, pitch=psi), st


# An inner jit: the wingbeat's Python is traced once per process, then its jaxpr transformed
_beat_jit = jax.jit(_beat, static_argnums=0)


def _root_step(setup: _Setup, zeta, held):
    """One Newton evaluation at zeta = (z, xp, fixed) with the held control coordinates ``held`` (an input, so
    that the program is keyed by :attr:`_Setup.tangent_model` and prepared before the base cycle): the outputs (shooting residual ``r``, power, force error,
    y, u, T, the sampled phi and currents), their Jacobians ``d`` in zeta, the scaled A, B, the wingbeat
    inputs w with dw/dzeta, and the status (forward mode: one wingbeat with len(w) tangents)."""
    from ...vehicle import crank_shift, state_scale

    w = _inputs(setup, zeta, held)
    dw = jax.jacfwd(lambda q: _inputs(setup, q, held))(zeta)

    def beat(w_):
        F, st = _beat_jit(setup, w_)
        return F, (F, st)

    dF, (F, st) = jax.jacfwd(beat, has_aux=True)(w)

    def outputs(q):  # the wingbeat replaced by its linearisation at w: exact values and first derivatives
        w_ = _inputs(setup, q, held)
        dw_ = w_ - jax.lax.stop_gradient(w_)
        Fl = {k: F[k] + jnp.tensordot(dF[k], dw_, axes=1) for k in F}
        y0, u, T, xp, fixed = _split_w(setup, w_)
        p, _ = setup.vehicle(xp, fixed)
        return dict(r=(Fl["y1"] - y0 - crank_shift(p)) / state_scale(p, T), power=jnp.sum(Fl["electrical"]) / T,
                    force_error=Fl["force"][2] / T - p.body.weight, y=y0, u=u, T=T, phi=Fl["phi"], current=Fl["current"],
                    pitch=Fl["pitch"])

    y0, u, T, xp, fixed = _split_w(setup, w)
    p, _ = setup.vehicle(xp, fixed)
    n = setup.n
    A, B = _scaled(p, T, dF["y1"][:, :n], dF["y1"][:, n:n + u.shape[0]])
    return dict(out=outputs(zeta), d=jax.jacfwd(outputs)(zeta), A=A, B=B, w=w, dw=dw, status=st)


def _ab(setup: _Setup, w):
    """The scaled per-wingbeat Jacobians A = dP/dy, B = dP/du at w (:func:`_scaled`), from the wingbeat without
    dense output (y(T) alone: the same steps as :func:`_beat`'s, 3 s less to compile with the quick settings)."""
    from ...vehicle._wingbeat import _wingbeat_jit

    y0, u, T, xp, fixed = _split_w(setup, w)
    p, _ = setup.vehicle(xp, fixed)
    nu, n = u.shape[0], setup.n
    J = jax.jacfwd(lambda yu: _wingbeat_jit(p, yu[:n], yu[n:], T, steps=setup.steps, rtol=None, pitch=None,
                                            adjoint="forward")[0])(w[:n + nu])
    return _scaled(p, T, J[:, :n], J[:, n:])


def _ab_tangents(setup: _Setup, w, W):
    """dA, dB along the columns of W [len(w), k]: shapes [n, n, k], [n, n_inputs, k] (forward over forward)."""
    return jax.vmap(lambda v: jax.jvp(functools.partial(_ab, setup), (w,), (v,))[1], in_axes=1, out_axes=-1)(W)


_root_program = program(_root_step, name="flapjax.design.vehicle_root_step", compiler_options=FAST_COMPILE)
# (compiled in a background thread: on one thread, so that the foreground's compiles keep the other core)
_ab_program = program(_ab_tangents, name="flapjax.design.vehicle_ab_tangents",
                      compiler_options=dict(FAST_COMPILE, xla_cpu_parallel_codegen_split_count=1))
_ROOTS: collections.OrderedDict = collections.OrderedDict()


def _at_zeta(setup, z, xp, fixed):
    o = _root_program(setup.tangent_model, jnp.asarray(np.concatenate([z, xp, fixed])), jnp.asarray(setup.held.value))
    return jax.tree.map(np.asarray, o)


_WARM: collections.OrderedDict = collections.OrderedDict()  # setup -> [(log |(xp, fixed)|, (y, u, T))], newest last
_WARM_KEEP = 32  # solved cycles kept per setup as warm starts


def _log_key(xp, fixed):
    return np.log(np.abs(np.concatenate([np.ravel(xp), np.ravel(fixed)])) + 1e-300)


def _base_key(setup: _Setup):
    """:func:`_log_key` of the design that ``setup.cycle`` belongs to: the base vehicle's variables and fixed
    parameters (the problem's, :func:`flapjax.design.vehicle_design_problem`)."""
    p = setup.base.value
    base = _base_values(p, setup.cycle.value[2])
    fixed = [p.body.body_mass, p.body.air_density, p.drive.motor.resistance_ohm[0], p.drive.motor.torque_constant_N_m_A[0]]
    return _log_key(np.asarray([base[n] for n in setup.physical], np.float64), np.asarray(fixed, np.float64))


def _warm_start(setup: _Setup, xp, fixed):
    """The solved cycle nearest the design (largest log-ratio of its variables and fixed parameters): one of
    this setup's last :data:`_WARM_KEEP` converged designs, or ``setup.cycle`` (the base vehicle's) where that
    is nearer. Returns ``((y, u, T), whether it is the base cycle)``."""
    k = _log_key(xp, fixed)
    best, d_best = setup.cycle.value, float(np.max(np.abs(k - _base_key(setup)), initial=0.0))
    for kk, cyc in _WARM.get(setup, ()):
        d = float(np.max(np.abs(k - kk), initial=0.0))
        if d < d_best:
            best, d_best = cyc, d
    return best, best is setup.cycle.value


def _remember(setup: _Setup, xp, fixed, o):
    pool = _WARM.setdefault(setup, [])
    pool.append((_log_key(xp, fixed), tuple(np.asarray(o["out"][k], np.float64) for k in ("y", "u", "T"))))
    del pool[:-_WARM_KEEP]
    _WARM.move_to_end(setup)
    while len(_WARM) > 8:
        _WARM.popitem(last=False)


def _newton_host(setup: _Setup, xp, fixed, max_steps=None):
    """The design's hovering cycle by Newton on the host (the unknowns, tolerance and step limit of
    :func:`flapjax.vehicle.hover_solution`; optimistix's Cauchy test: max |r| < tol where the step is below
    tol (1 + |z|)), with a backtracking Armijo line search on 0.5 |r|^2 (free where full steps decrease it, as
    the direct drive's do from the base cycle; what the four-bar needs, module docstring of
    :mod:`flapjax.vehicle._hover`). It gives up where no step along the Newton direction, down to 1e-3 of
    it, lowers |r| (a stall, where the next step would repeat this one).

    It starts from the nearest solved cycle (:func:`_warm_start`): ``setup.cycle`` or a design solved
    before, which a solver's next point usually lies close to (the four-bar's Newton took 10-20 steps from
    the base cycle near its optimum, 2-4 from the previous point). A Newton from another design's cycle that
    does not converge is run again from ``setup.cycle``. The converged cycle is the same to the Newton's
    tolerance from either start.

    Returns:
        (the :func:`_root_step` outputs at the last iterate, converged, Newton steps taken).
    """
    max_steps = setup.newton_steps if max_steps is None else int(max_steps)
    key = (setup, max_steps, np.asarray(xp).tobytes(), np.asarray(fixed).tobytes())
    if key in _ROOTS:
        _ROOTS.move_to_end(key)
        return _ROOTS[key]
    xp, fixed = np.asarray(xp, np.float64), np.asarray(fixed, np.float64)
    cycle, base = _warm_start(setup, xp, fixed)
    o, ok, steps = _newton_from(setup, xp, fixed, cycle, max_steps)
    if not ok and not base:
        o, ok, s2 = _newton_from(setup, xp, fixed, setup.cycle.value, max_steps)
        steps += s2
    if ok:
        _remember(setup, xp, fixed, o)
    _ROOTS[key] = (o, ok, steps)
    while len(_ROOTS) > 16:
        _ROOTS.popitem(last=False)
    return o, ok, steps


def _newton_from(setup: _Setup, xp, fixed, cycle, max_steps):
    """:func:`_newton_host`'s Newton from the cycle ``(y, u, T)``: (last :func:`_root_step` outputs, converged, steps)."""
    model = setup.model
    z = np.asarray(_start(model, jnp.asarray(xp), jnp.asarray(fixed), *(jnp.asarray(c, jnp.float64) for c in cycle)))
    o, ok, steps = _at_zeta(setup, z, xp, fixed), False, 0
    while steps < max_steps:
        r = o["out"]["r"]
        try:
            dz = np.linalg.solve(o["d"]["r"][:, :setup.n], -r)
        except np.linalg.LinAlgError:
            break
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(dz))):
            break
        if np.max(np.abs(r)) < setup.tol and np.max(np.abs(dz) / (setup.tol * (1.0 + np.abs(z + dz)))) < 1:
            ok = True
            break
        t, f0 = 1.0, 0.5 * float(r @ r)
        while True:
            o1 = _at_zeta(setup, z + t * dz, xp, fixed)
            r1 = o1["out"]["r"]
            f1 = 0.5 * float(r1 @ r1) if np.all(np.isfinite(r1)) else np.inf
            if f1 <= (1.0 - 2e-4 * t) * f0 or t < 1e-3:
                break
            t *= 0.5
        if not f1 < f0 and np.max(np.abs(r)) >= setup.tol:  # stalled: no step along dz lowers |r| (the next
            break                                              # Newton step would repeat this one)
        z, o, steps = z + t * dz, o1, steps + 1
    return o, ok, steps


_TRACKED = ("power", "force_error", "y", "u", "T", "phi", "current", "pitch")
"""The chain's outputs whose total derivatives the implicit function theorem gives (A, B: :func:`_ab_tangents`)."""


def _values_host(setup: _Setup, xp, fixed) -> dict:
    """The chain's outputs at a design (the keys of :func:`_shapes`; status NOT_CONVERGED where the Newton did not converge
    or the periodicity residual exceeds 1e-9, else the integrator's)."""
    return _outputs(*_newton_host(setup, xp, fixed)[:2])


def _outputs(o, ok) -> dict:
    """The chain's outputs from the Newton's last iterate ``o`` (its :func:`_root_step` dict) and whether it converged."""
    out = {k: o["out"][k] for k in _TRACKED}
    residual, st = _residual_status(o, ok)
    return dict(out, residual=np.float64(residual), A=o["A"], B=o["B"], status=np.float64(st))


def _residual_status(o, ok):
    """(max |r|, status) of a Newton's last iterate: the integrator's, else NOT_CONVERGED where the Newton did
    not converge or the periodicity residual exceeds 1e-9."""
    residual, st = float(np.max(np.abs(o["out"]["r"]))), int(o["status"])
    if st == Status.OK and not (ok and residual <= 1e-9):
        st = int(Status.NOT_CONVERGED)
    return residual, st


def _jacobian_host(setup: _Setup, xp, fixed, V):
    """The outputs and their total derivatives along the columns of V [n + 4, k] in (xp, fixed): the implicit
    function theorem at the root for all but A, B, whose derivatives :func:`_ab_tangents` gives."""
    o, ok, _ = _newton_host(setup, xp, fixed)
    out = _outputs(o, ok)
    d, n = o["d"], setup.n
    try:
        S = -np.linalg.solve(d["r"][:, :n], d["r"][:, n:])  # dz/d(xp, fixed)
    except np.linalg.LinAlgError:
        S = np.full((n, V.shape[0]), np.nan)
    V = np.asarray(V)
    S = S @ V
    JV = {k: d[k][..., :n] @ S + d[k][..., n:] @ V for k in _TRACKED}
    dA, dB = _ab_program(setup.tangent_model, jnp.asarray(o["w"]), jnp.asarray(o["dw"][:, :n] @ S + o["dw"][:, n:] @ V))
    k = V.shape[1]
    JV.update(A=np.asarray(dA), B=np.asarray(dB), residual=np.zeros(k), status=np.zeros(k))
    return out, JV


def _shapes(setup: _Setup, k=None):
    nu, s, n = setup.base.value.n_inputs, setup.samples, setup.n
    shapes = dict(power=(), force_error=(), residual=(), y=(n,), u=(nu,), T=(), A=(n, n), B=(n, nu), phi=(s, 2),
                  current=(s, 2), pitch=(s, 2), status=())
    out = {key: jax.ShapeDtypeStruct(v, jnp.float64) for key, v in shapes.items()}
    if k is None:
        return out
    return out, {key: jax.ShapeDtypeStruct(v + (k,), jnp.float64) for key, v in shapes.items()}


def _call(setup, xp, fixed, V=None):
    def host(a, b, *v):
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        return _jacobian_host(setup, a, b, np.asarray(v[0], np.float64)) if v else _values_host(setup, a, b)

    shapes = _shapes(setup, None if V is None else V.shape[1])
    return jax.pure_callback(host, shapes, xp, fixed, *(() if V is None else (V,)), vmap_method="sequential")


def _basis(n: int, m: int, arg: int) -> np.ndarray:
    """V [n + m, max(n, m)]: the unit vectors of argument ``arg`` (0: xp [n], 1: fixed [m]), zero-padded."""
    V = np.zeros((n + m, max(n, m)))
    rows = np.arange(n) if arg == 0 else n + np.arange(m)
    V[rows, np.arange(rows.size)] = 1.0
    return V


def _chain(setup, xp, fixed):
    return _call(setup, xp, fixed)


def compile_chain_ahead(problem: "VehicleDesignProblem") -> None:
    """Prepare the hover chain's two programs in a background thread (``program.ahead``), the root step (the base
    cycle's solve needs it first) then the second-derivative program (the gradient's): their traces and
    compiles overlap the base cycle's settle, the sequential LQR weights and the solver's own programs. Their
    keys hold neither the cycle nor the held controls (:attr:`_Setup.tangent_model`): a problem on a first
    guess of the cycle will do."""
    s = problem.setup
    k, m = len(s.physical), problem.fixed().shape[0]
    nw = s.n + 1 + s.base.value.n_inputs + k + m
    _root_program.ahead(s.tangent_model, np.zeros(s.n + k + m), np.zeros_like(s.held.value))  # needed first
    _ab_program.ahead(s.tangent_model, np.zeros(nw), np.zeros((nw, max(k, m))))


def _jvp_rule(setup, primals, tangents):
    live = tuple(i for i, t in enumerate(tangents) if not isinstance(t, SymbolicZero))
    if not live:
        out = _call(setup, *primals)
        return out, jax.tree.map(jnp.zeros_like, out)
    n, m = primals[0].shape[0], primals[1].shape[0]
    tan = None
    for i in live:  # one call per differentiated argument, each on the same program (no curvature: module docstring)
        out, JV = _call(setup, *primals, V=jnp.asarray(_basis(n, m, i)))
        d = (n, m)[i]
        part = {key: jnp.tensordot(JV[key][..., :d], tangents[i], axes=1) for key in out}
        tan = part if tan is None else {key: tan[key] + part[key] for key in out}
    tan["status"] = jnp.zeros_like(out["status"])
    return out, tan


_hover_chain = jax.custom_jvp(_chain, nondiff_argnums=(0,))
_hover_chain.defjvp(_jvp_rule, symbolic_zeros=True)


def _base_values(p, T) -> dict:
    """The physical variables of vehicle ``p`` at period ``T`` (all of :data:`PHYSICAL` that it has)."""
    base = {"spring.stiffness": float(p.drive.spring_N_m_rad[0]), "gear.ratio": float(p.drive.gear.ratio[0]),
            "wing.span": float(p.body.wing_length), "wing.chord": float(p.body.wing_chord), "drive.frequency": 1.0 / float(T)}
    if p.fourbar:
        lk = p.drive.transmission.linkage
        base.update({f"fourbar.L{i}_L1": float(np.ravel(getattr(lk, f"L{i}") / lk.L1)[0]) for i in (2, 3, 4)})
    if p.hinge is not None:
        h = p.hinge
        base.update({"hinge.stiffness": float(h.stiffness_N_m_rad), "hinge.rest_angle": float(h.rest_rad),
                     "hinge.stop_angle": float(h.stop_angle_rad)})
    if hasattr(p.body.planform, "r2"):
        base["wing.r2"] = float(p.body.planform.r2)
    return base


def solve_base_cycle(problem: "VehicleDesignProblem", *, max_steps: int | None = None):
    """The base vehicle's hovering limit cycle, from the problem's warm start (e.g. the settled guess of
    :func:`flapjax.vehicle.find_vehicle_limit_cycle`), by the chain's own Newton (the same programs as every
    design's evaluation, so a co-design compiles no limit-cycle solver of its own).

    Arguments:
        problem: a :class:`VehicleDesignProblem` built on a guess (y0, u0, T0) of the base cycle.
        max_steps: Newton steps (default 4 x the problem's ``newton_steps``, as the line-search phase of
            :func:`flapjax.vehicle.hover_solution`).

    Returns:
        (the problem warm-started from the solved cycle, dict ``y_star``, ``u_star``, ``period_s``, ``frequency_hz``,
        ``periodicity_residual``, ``iterations``, ``status``: OK, or NOT_CONVERGED / the integrator's).
    """
    s = problem.setup
    T0 = float(s.cycle.value[2])
    base = _base_values(s.base.value, T0)
    xp = np.asarray([base[n] for n in s.physical])
    fixed = np.asarray(problem.fixed())
    o, ok, steps = _newton_host(s, xp, fixed, 4 * s.newton_steps if max_steps is None else max_steps)
    res, st = _residual_status(o, ok)
    y, u, T = (np.asarray(o["out"][k], np.float64) for k in ("y", "u", "T"))
    solved = dataclasses.replace(problem, setup=dataclasses.replace(s, cycle=_Frozen((y, u, float(T)))))
    return solved, {"y_star": y, "u_star": u, "period_s": float(T), "frequency_hz": 1.0 / float(T),
                    "periodicity_residual": res, "iterations": int(steps), "status": st}
