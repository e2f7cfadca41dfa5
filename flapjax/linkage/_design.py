"""Link-length design of the four-bar linkage (Vejdani et al. 2022, Sec. 2) as one design problem.

    minimise   J_design(L2/L1, L3/L1, L4/L1, n) / J_ref           (Sec. 2, eqs. (1)-(2))
    subject to stroke(x) = 2 phi0                                   (equality)
               mu_min <= mu(beta) <= pi - mu_min  for every beta    (transmission angle)
               box bounds on the ratios (and a free gear ratio n).

The stroke equality is eliminated: the solver moves the reduced vector ``y`` (``L2/L1,
L4/L1`` with a fixed gear ratio; ``L2/L1, L3/L1, L4/L1`` with a free one) in its box, and
:meth:`LinkageDesign.complete` solves the stroke equation for ``L3/L1`` (bracketed
Newton) or the gear ratio (explicitly). The equality is still reported (its residual is
~1e-15 where the completion converged), and the bounds of the completed variable become
two inequalities. It is an :class:`flapjax.optimize.AbstractProblem`, solved by
:func:`flapjax.optimize.solve` (augmented Lagrangian, L-BFGS on the sine transform).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..compilation import program
from ..optimize import AbstractProblem, Evaluation, SolverOptions
from ._kinematics import Linkage, assembly_margins, j_design, stroke, transmission_angle_range

__all__ = ["LinkageDesign", "make_design", "solver_options", "max_feasible_stroke", "complete_starts"]


class LinkageDesign(AbstractProblem):
    """The link-length design problem (Vejdani et al. 2022, Sec. 2).

    Fields (array fields are the parameters the envelope sensitivities are taken against):
        lower, upper: box of the reduced vector y (ratios to L1; see the module docstring).
        L1: crank length (m), fixes the scale. stroke: wing stroke 2 phi0 (rad).
        mu_min: smallest transmission angle (rad). gear_ratio: the fixed gear ratio (unused
        when free). completed_min, completed_max: bounds of the completed variable
        (L3/L1 with a fixed gear, the gear ratio with a free one).
        j_ref: objective scale (J_design of the initial design), static.
        free_gear: the gear ratio is a design variable. n_nodes: Gauss-Legendre nodes of J_design.
    """

    lower: Float[Array, " n"]
    upper: Float[Array, " n"]
    L1: Float[Array, ""]
    stroke: Float[Array, ""]
    mu_min: Float[Array, ""]
    gear_ratio: Float[Array, ""]
    completed_min: Float[Array, ""]
    completed_max: Float[Array, ""]
    j_ref: float = eqx.field(static=True, default=1.0)
    free_gear: bool = eqx.field(static=True, default=False)
    n_nodes: int = eqx.field(static=True, default=64)
    maximize = False
    equality_names = ("stroke",)

    @property
    def variables(self):
        return ("L2/L1", "L3/L1", "L4/L1") if self.free_gear else ("L2/L1", "L4/L1")

    @property
    def log_scale(self):
        return (False,) * len(self.variables)

    @property
    def completed(self) -> str:
        """The variable the stroke equality is solved for."""
        return "gear_ratio" if self.free_gear else "L3/L1"

    @property
    def inequality_names(self):
        return ("transmission_min", "transmission_max", f"{self.completed}_min", f"{self.completed}_max")

    def linkage(self, x) -> Linkage:
        """The linkage of full design vector(s) ``x = (L2/L1, L3/L1, L4/L1, gear ratio)`` (..., 4)."""
        return Linkage(jnp.broadcast_to(self.L1, x[..., 0].shape), self.L1 * x[..., 0], self.L1 * x[..., 1],
                       self.L1 * x[..., 2], x[..., 3])

    def complete(self, y) -> Float[Array, " 4"]:
        """The full design vector of a reduced one, the stroke equality solved.

        Free gear: ``n = stroke / (rocker swing)``. Fixed gear: L3/L1 by bracketed Newton on
        the interval where the linkage assembles (the swing falls with the rocker length),
        then one differentiable Newton step (implicit function theorem) where it converged.
        """
        if self.free_gear:
            x = jnp.concatenate([y, jnp.ones(1)])
            sw = stroke(self.linkage(x)).stroke  # rocker swing at gear ratio 1
            return x.at[3].set(self.stroke / jnp.where(sw > 0.0, sw, 1.0))
        n = self.gear_ratio
        r2, r4 = y[0], y[1]

        def h(r3):
            return stroke(self.linkage(jnp.stack([r2, r3, r4, n]))).stroke - self.stroke

        # r3 interval on which the linkage assembles (crank-rocker), within the bounds
        a = jnp.maximum(self.completed_min, jnp.maximum(r4 + 1.0 - r2, r2 - r4 + 1.0)) + 1e-9
        c = jnp.minimum(self.completed_max, r2 + r4 - 1.0) - 1e-9
        a_, c_ = jax.lax.stop_gradient(a), jax.lax.stop_gradient(c)

        def body(_, carry):
            r, lo_, hi_ = carry
            v, dv = jax.jvp(h, (r,), (jnp.ones_like(r),))
            past = v < 0.0
            hi_ = jnp.where(past, r, hi_)
            lo_ = jnp.where(past, lo_, r)
            rn = r - v / jnp.where(dv == 0.0, 1.0, dv)
            inside = (rn >= lo_) & (rn <= hi_) & (dv < 0.0)
            return jnp.where(inside, rn, 0.5 * (lo_ + hi_)), lo_, hi_

        r3, _, _ = jax.lax.fori_loop(0, 30, body, (jax.lax.stop_gradient(0.5 * (a_ + c_)), a_, c_))
        r3 = jax.lax.stop_gradient(jnp.clip(r3, a_, c_))
        res, dv = jax.jvp(h, (r3,), (jnp.ones_like(r3),))
        dv = jax.lax.stop_gradient(dv)
        solved = jnp.abs(jax.lax.stop_gradient(res)) < 1e-8
        r3 = jnp.where(solved, r3 - res / jnp.where(dv == 0.0, -1.0, dv), r3)
        return jnp.stack([r2, r3, r4, n])

    def design_linkage(self, y) -> Linkage:
        """The completed linkage of a reduced vector y."""
        return self.linkage(self.complete(y))

    def evaluate(self, y) -> Evaluation:
        """J_design / j_ref, the transmission-angle and completed-bound inequalities, the stroke residual.

        Inequalities (<= 0 feasible): ``mu_min - mu_lo``, ``mu_hi - (pi - mu_min)`` (rad; outside
        assembly the raw margins / L1 are added so that they keep pointing back), and the
        bounds of the completed variable. Equality: ``stroke - 2 phi0`` (rad).
        """
        x = self.complete(y)
        lk = self.linkage(x)
        st = stroke(lk)
        mlo, mhi = transmission_angle_range(lk)
        m = jnp.maximum(-jnp.min(assembly_margins(lk)) / self.L1, 0.0)
        k = 3 if self.free_gear else 1
        g = jnp.stack([self.mu_min - mlo + m, mhi - (jnp.pi - self.mu_min) + m,
                       self.completed_min - x[k], x[k] - self.completed_max])
        h = jnp.stack([st.stroke - self.stroke])
        J = j_design(lk, self.n_nodes) / self.j_ref
        return Evaluation(J, g, h, st.status.astype(jnp.int32), J)

    def info(self, y) -> dict:
        """The completed linkage (m), its J_design (rad^3), stroke and transmission range (rad)."""
        x = np.asarray(complete_starts(self, self.to_u(jnp.asarray(y, jnp.float64))[None])[0])
        return {"L1": float(self.L1), "L2": float(self.L1 * x[0]), "L3": float(self.L1 * x[1]),
                "L4": float(self.L1 * x[2]), "gear_ratio": float(x[3]), "ratios": x.tolist()}


@program
def complete_starts(problem: LinkageDesign, u) -> Float[Array, "k 4"]:
    """Full design vectors (k, 4) of box-coordinate points u (k, n), the stroke equality solved."""
    return jax.vmap(lambda uu: problem.complete(problem.to_x(uu)))(u)


def make_design(L1, stroke_rad, mu_min_rad, gear_ratio, ratio_min, ratio_max, *, free_gear=False, gear_min=1.0,
                gear_max=3.0, n_nodes=64, reference: Linkage | None = None) -> LinkageDesign:
    """Build a :class:`LinkageDesign` (SI units; one ratio box for L2/L1, L3/L1, L4/L1).

    Arguments:
        L1: crank length (m). stroke_rad: wing stroke 2 phi0 (rad). mu_min_rad: smallest
        transmission angle (rad). gear_ratio: the fixed gear ratio. ratio_min, ratio_max:
        bounds on the link ratios. free_gear, gear_min, gear_max: a free gear ratio and its
        bounds. n_nodes: quadrature nodes. reference: a linkage whose J_design scales the objective.

    Returns:
        A :class:`LinkageDesign`.
    """
    f = jnp.float64
    nred = 3 if free_gear else 2
    j_ref = 1.0
    if reference is not None:
        jr = float(program(j_design)(reference, n_nodes))
        j_ref = jr if np.isfinite(jr) and jr > 0 else 1.0
    cmin, cmax = (gear_min, gear_max) if free_gear else (ratio_min, ratio_max)
    return LinkageDesign(jnp.full((nred,), ratio_min, f), jnp.full((nred,), ratio_max, f), jnp.asarray(L1, f),
                         jnp.asarray(stroke_rad, f), jnp.asarray(mu_min_rad, f), jnp.asarray(gear_ratio, f),
                         jnp.asarray(cmin, f), jnp.asarray(cmax, f), j_ref=float(j_ref), free_gear=bool(free_gear),
                         n_nodes=int(n_nodes))


def solver_options(starts: int = 8, seed: int = 0, outer: int = 8, inner: int = 40, **kw) -> SolverOptions:
    """The :class:`~flapjax.optimize.SolverOptions` the linkage design is solved with.

    Augmented Lagrangian (rho 100, x10 up to 1e9, stopped once feasible) around L-BFGS on
    the sine transform of the box, unscaled objective (already J/J_ref), feasible starts.
    The KKT polish is off: its Newton steps need second derivatives through the two nested
    root solves (the stroke completion and the branch inversion of eq. (1)), which carry
    exact first derivatives only, so it does not verify to 1e-9 and it would quadruple the
    compile time; a feasible AL point is then ``"ok"`` and the envelope sensitivities use
    the AL multipliers (checked by central differences in tests/linkage).
    ``kw`` overrides any option (e.g. ``polish=True``).
    """
    opts = dict(starts=starts, seed=seed, inner_solver="lbfgs", outer=outer, inner=inner, rho=100.0, rho_growth=10.0,
                rho_max=1e9, stop_when_feasible=True, scale_objective=False, feasible_starts=True, polish=False)
    opts.update(kw)
    return SolverOptions(**opts)


def max_feasible_stroke(problem: LinkageDesign, n_grid: int = 24) -> float:
    """Largest wing stroke (rad) over a grid of the ratio box that meets the transmission-angle limits.

    Plain numpy (no compilation), from the toggle positions in closed form: with L1 = 1 the
    rocker angle at R between RO and RD with |OD| = d is ``psi(d) = acos((L4^2 + L3^2 - d^2) /
    (2 L4 L3))``, and a crank-rocker swings its rocker by ``psi(L2 + L1) - psi(L2 - L1)``.
    A free gear ratio is taken at its upper bound.
    """
    lo, hi = np.asarray(problem.lower), np.asarray(problem.upper)
    if problem.free_gear:
        boxes = [(lo[i], hi[i]) for i in range(3)]
        gear = float(problem.completed_max)
    else:
        boxes = [(lo[0], hi[0]), (float(problem.completed_min), float(problem.completed_max)), (lo[1], hi[1])]
        gear = float(problem.gear_ratio)
    r2, r3, r4 = (a.ravel() for a in np.meshgrid(*[np.linspace(a, b, n_grid) for a, b in boxes], indexing="ij"))
    ok = (r2 + r3 - r4 - 1.0 > 0) & (r4 - 1.0 - np.abs(r2 - r3) > 0) & (r4 > 1.0)
    with np.errstate(invalid="ignore"):
        psi = lambda d: np.arccos(np.clip((r4**2 + r3**2 - d**2) / (2 * r4 * r3), -1.0, 1.0))  # noqa: E731
        mu = lambda w: np.arccos(np.clip((r2**2 + r3**2 - w**2) / (2 * r2 * r3), -1.0, 1.0))  # noqa: E731
        mu_min = float(problem.mu_min)
        ok &= (mu(r4 - 1.0) >= mu_min) & (mu(r4 + 1.0) <= np.pi - mu_min)
        s = gear * (psi(r2 + 1.0) - psi(r2 - 1.0))
    s = s[ok]
    return float(s.max()) if s.size else 0.0

