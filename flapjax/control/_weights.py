"""The LQR-weight design problem of the hover model (Vejdani et al. 2022, Sec. 5.2).

* :func:`reduction` / :func:`reduce_system`: the Poincare map has four neutral
  directions (translations in x, y, z and yaw about the vertical, multipliers
  exactly 1; :func:`flapjax.hover.neutral_directions`). They are invariant under
  dP/dx, so the map passes to the 8-dimensional *quotient* state
  ``z = P_r x`` (``P_r V = 0`` for the neutral generators V). The LQR acts on z:
  ``A_r = P_r A E``, ``B_r = P_r B`` (exact, not a truncation; E lifts z back by
  zero-filling the neutral coordinates). ``state = "full"`` keeps all 12 states.
* :func:`scale_system`: the weights act on the non-dimensional system (states over
  :func:`flapjax.hover.state_scale`, inputs ``(u - u*) / T_ref``); the eigenvalues are
  unchanged, only what "identity weights" and the weight box mean.
* :class:`LQRWeights`: the weight design as an instance of the one design-problem core
  (:class:`flapjax.optimize.AbstractProblem`). Variables: the log weights
  ``theta = (log q, log r)`` (n + m) in the box ``|theta_i| <= bound``; objective: the
  smooth maximum (log-sum-exp, :func:`flapjax.control.smooth_spectral_radius`) of the
  closed-loop eigenvalue moduli of ``A - B K(theta)`` (eq. (5); K from the DARE,
  differentiated by the implicit function theorem), its sharpness annealed
  geometrically over the outer rounds (:meth:`LQRWeights.anneal`): ties between the
  moduli (complex pairs, clusters the optimiser pushes together) share a gradient while
  the sharpness is low. ``report`` is the exact spectral radius, which ranks the
  iterates and starts. No constraints. Solved by :func:`design_weights`
  (:func:`flapjax.optimize.solve` with projected Adam, multi-start, best iterate);
  :func:`weight_baseline` is the core's Nelder-Mead on the exact radius.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..optimize import AbstractProblem, Evaluation, SolverOptions, nelder_mead, solve
from ..status import Status
from ._lqr import dlqr, smooth_spectral_radius, spectral_radius

__all__ = ["reduction", "reduce_system", "scale_system", "unscale_gain", "weights_from_theta", "lqr_gain",
           "lqr_objective", "LQRWeights", "weight_problem", "WeightDesign", "weight_options", "design_weights", "weight_baseline",
           "INFEASIBLE_PENALTY", "UNBOUNDED_BOX"]

INFEASIBLE_PENALTY = 10.0  # objective value where the DARE has no stabilising solution
"""Objective value where the DARE has no stabilising solution."""
UNBOUNDED_BOX = 20.0  # the box |theta_i| <= this stands in for "unbounded" (log_weight_bound <= 0)
"""The box |theta_i| <= this stands in for unbounded log-weights (``log_weight_bound <= 0``)."""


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
    """LQR result (:class:`flapjax.control.LQRResult`) for the log weights ``theta``."""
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


class LQRWeights(AbstractProblem):
    """Minimise the largest closed-loop eigenvalue modulus over diagonal LQR weights (Sec. 5.2).

    Fields:
        A, B: the (reduced, scaled) per-wingbeat map, [n, n] and [n, m] (differentiable:
            the sensitivities of the optimum are taken with respect to their entries).
        lower, upper: the box on theta = (log q, log r), [n + m].
        sharpness: the log-sum-exp sharpness of the smooth max at this stage.
        sharpness_start, sharpness_end: the annealing schedule (:meth:`anneal`, static).
        smooth: ``False``: the objective is the exact spectral radius (the
            derivative-free baseline).
    """

    A: jax.Array
    B: jax.Array
    lower: jax.Array
    upper: jax.Array
    sharpness: float
    sharpness_start: float = eqx.field(static=True, default=20.0)
    sharpness_end: float = eqx.field(static=True, default=1e5)
    smooth: bool = eqx.field(static=True, default=True)

    @property
    def variables(self):
        n, m = self.A.shape[0], self.B.shape[1]
        return tuple(f"log_q{i + 1}" for i in range(n)) + tuple(f"log_r{j + 1}" for j in range(m))

    def evaluate(self, x) -> Evaluation:
        """The smooth (or, with ``smooth=False``, exact) closed-loop spectral radius at log-weights ``x``."""
        val, (exact, status) = lqr_objective(x, self.A, self.B, self.sharpness)
        return Evaluation(objective=val if self.smooth else exact, inequality=jnp.zeros((0,)),
                          equality=jnp.zeros((0,)), status=jnp.asarray(status, jnp.int32), report=exact)

    def initial(self):
        """Identity weights (theta = 0)."""
        return jnp.zeros((self.n,))

    def anneal(self, t):
        """Sharpness ``s0 (s1 / s0)^t`` at stage ``t`` in [0, 1] (geometric)."""
        s0, s1 = self.sharpness_start, self.sharpness_end
        return dataclasses.replace(self, sharpness=s0 * (s1 / s0) ** jnp.asarray(t, jnp.float64))

    def info(self, x) -> dict:
        """Weights q, r, the gain K and the exact spectral radius at log-weights ``x`` (NumPy)."""
        x = jnp.asarray(x, jnp.float64)
        res = lqr_gain(x, self.A, self.B)
        n = self.A.shape[0]
        return {"q": np.exp(np.asarray(x[:n])), "r": np.exp(np.asarray(x[n:])), "K": np.asarray(res.K),
                "spectral_radius": float(res.spectral_radius), "lqr_status": int(res.status)}


def weight_problem(A, B, *, bound: float | None = 3.0, sharpness=(20.0, 1e5)) -> LQRWeights:
    """:class:`LQRWeights` for ``(A, B)`` in the box ``|theta_i| <= bound``
    (``None`` or <= 0: ``UNBOUNDED_BOX``), at the final sharpness (its stage t = 1)."""
    A = jnp.asarray(A, jnp.float64)
    B = jnp.asarray(B, jnp.float64)
    b = UNBOUNDED_BOX if bound is None or bound <= 0 else float(bound)
    k = A.shape[0] + B.shape[1]
    return LQRWeights(A=A, B=B, lower=jnp.full((k,), -b), upper=jnp.full((k,), b), sharpness=float(sharpness[1]),
                      sharpness_start=float(sharpness[0]), sharpness_end=float(sharpness[1]))


def weight_options(problem: LQRWeights, *, starts: int = 8, steps: int = 200, rounds: int = 10, lr: float = 0.1,
                   init_scale: float = 1.0, seed: int = 0) -> SolverOptions:
    """The solver options of the weight design.

    Projected Adam (no polish: the spectral radius is not smooth at its optimum, where
    moduli tie), ``rounds`` annealing stages of ``steps / rounds`` Adam steps at the fixed
    rate ``lr`` (in theta; box coordinates move ``lr / (2 bound)``), the best iterate by
    the exact radius, starts Gaussian with std ``init_scale`` (theta) around identity weights.
    """
    width = float(problem.upper[0] - problem.lower[0])
    inner = max(1, int(round(steps / max(rounds, 1))))
    return SolverOptions(starts=int(starts), seed=int(seed), start_spread=float(init_scale) / width,
                         inner_solver="adam", outer=int(rounds), inner=inner, lr=float(lr) / width,
                         lr_final=float(lr) / width, lr_outer_decay=1.0, polish=False, track_best=True,
                         scale_objective=False)


@dataclasses.dataclass
class WeightDesign:
    """The designed weights (host-side).

    Attributes:
        result: the core's :class:`flapjax.optimize.Result` (theta in ``result.x``).
        theta, q, r, K: log weights, weights, gain of the scaled system.
        spectral_radius: the exact max |eig(A - B K)|; status: "ok" or why not.
    """

    result: object
    theta: np.ndarray
    q: np.ndarray
    r: np.ndarray
    K: np.ndarray
    spectral_radius: float
    status: str


def design_weights(problem: LQRWeights, opts: SolverOptions, *, sensitivities: bool = True) -> WeightDesign:
    """Solve the weight design with the core (:func:`flapjax.optimize.solve`).

    Returns:
        :class:`WeightDesign`; the status is not ok if the DARE failed or the closed loop
        is not Schur stable.
    """
    res = solve(problem, opts, sensitivities=sensitivities)
    inf = res.info
    status = res.status
    if status == "ok" and (inf["lqr_status"] != Status.OK or not inf["spectral_radius"] < 1.0):
        status = Status(max(inf["lqr_status"], int(Status.UNSTABLE))).name.lower()
    return WeightDesign(result=res, theta=np.asarray(res.x), q=inf["q"], r=inf["r"], K=inf["K"],
                        spectral_radius=inf["spectral_radius"], status=status)


def weight_baseline(problem: LQRWeights, *, max_evaluations: int = 4000) -> dict:
    """The derivative-free baseline: the core's Nelder-Mead (adaptive) on the exact spectral radius,
    from identity weights, in the same box, with ``max_evaluations``.

    Returns:
        :func:`flapjax.optimize.nelder_mead`'s dict plus ``spectral_radius`` and ``theta``.
    """
    exact = dataclasses.replace(problem, smooth=False)
    u0 = np.asarray(exact.to_u(exact.initial()))[None]
    nm = nelder_mead(exact, u0, max_evaluations=int(max_evaluations), xatol=1e-8, fatol=1e-8, adaptive=True)
    nm["theta"] = np.asarray(exact.to_x(jnp.asarray(nm["u"])))
    nm["spectral_radius"] = float(nm["objective"])
    return nm
