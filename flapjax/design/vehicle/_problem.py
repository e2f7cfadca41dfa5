"""Vehicle co-design: spring, gear, wing, link ratios and LQR weights of the motor-driven vehicle
(direct drive or crank-driven four-bar) in one problem on the optimisation core.

:class:`VehicleDesignProblem` is an :class:`flapjax.optimize.AbstractProblem` over the motor-driven
vehicle of :mod:`flapjax.vehicle`:

* **Variables** (SI, log-scaled): any of :data:`PHYSICAL` (K_s, N_g, wing span, wing chord, the drive
  frequency of the direct drive; the four-bar's link ratios L2/L1, L3/L1, L4/L1 with L1 held, its
  frequency being a hover unknown) and the LQR log-weights of :data:`WEIGHT_GROUPS` (diagonal weights on the scaled system of
  :func:`flapjax.vehicle.vehicle_lqr`, one per state or input group, linear in the box |log w| <= bound).
* **Wing scaling.** The hover body's wings are slender rods (:class:`flapjax.hover.HoverParams`):
  inertia m_w S^2 / 3 about the stroke axis, blade-element aerodynamics over span S and chord c. A design
  wing keeps the base wing's areal density: m_w = m_w0 (S c) / (S0 c0), so its inertia scales as
  S^3 c and the vehicle's weight includes the two wings.
* **Wings on pitch hinges** (``VehicleParams.hinge``): the hinge's stiffness, rest angle (on a linear
  scale, :data:`LINEAR`) and stop angle are variables too, and with a beta-distribution planform
  (:class:`flapjax.flight.BetaPlanform`) its r2. A given plate (``wing_inertia``) is stretched with the
  span and chord at its areal density (:func:`flapjax.flight._hinge.scaled_plate`: exact for an affine
  stretch of its mass distribution). The state then has 20 entries (the pitch angles and rates) and the
  LQR weights a ``lqr.q_pitch`` group (:func:`weight_groups`).
* **Inner unknowns.** The hovering limit cycle: Newton on the shooting residual of
  :func:`flapjax.vehicle.hover_solution` (the same 16 unknowns, tolerance and step limit), run on the
  host over one compiled wingbeat with its first derivatives (:func:`_root_step`), warm-started from the
  base cycle stored in the problem, with a backtracking Armijo line search (full steps from the base
  cycle for the direct drive; what the ill-conditioned four-bar needs). The base cycle itself is solved
  the same way from the settled guess (:func:`solve_base_cycle`).
* **Objective.** Total mean electrical power of both motors [W].
* **Constraints** (g <= 0, normalised by their limits, the array field ``limits``):
  ``spectral_radius`` (smooth max of the closed-loop multipliers of the full-state per-wingbeat LQR
  <= rho_max), ``stroke`` (smooth max of |phi| over the cycle <= the stops), ``voltage`` (smooth max of
  the two motors' peak |V| <= V_max), ``current`` (smooth max of |i| over the cycle <= I_max), and for
  the four-bar ``transmission`` (the transmission angle in [mu_min, 180 deg - mu_min] over the crank
  cycle, :func:`flapjax.linkage.transmission_angle_range` in closed form), and with pitch hinges and a margin
  given ``pitch`` (smooth max of |pitch from the vertical plate| over the cycle <= the design's stop angle
  less the margin: the wing's pitch kept off its stops). The
  smooth maxima (log-sum-exp) bound the exact ones from above, so a feasible design is feasible
  exactly; the exact values are in :meth:`VehicleDesignProblem.info` and the spectral radius's in
  ``Evaluation.report``.
* **Fixed parameters** the sensitivities see: ``body_mass``, ``air_density``, ``resistance`` (R_a),
  ``torque_constant`` (K_a) and the ``limits``; the core returns dP*/dθ for each (envelope theorem).

Derivatives. The chain (limit cycle -> one wingbeat with its Jacobians A = dP/dy, B = dP/du -> samples of
the cycle) is wrapped in one ``jax.custom_jvp`` whose rule returns J @ dθ for the physical variables (and,
only when asked, the fixed parameters: symbolic zeros): linear, hence reverse-differentiable by
transposition; the LQR part (DARE, eigenvalues) is plain JAX. J comes from the implicit function
theorem at the root, never from an unrolled or differentiated Newton: the root's wingbeat, in forward
mode over zeta = (z, xp, fixed), gives R_z, R_theta and the first derivatives of every output, so
dz/dtheta = -R_z^-1 R_theta and each output's total derivative are host linear algebra; A and B, being
derivatives already, get theirs from a second program, the JVP of the Jacobians along the total
directions (:func:`_ab_tangents`, forward over forward). Both programs are kept on disk by
:mod:`flapjax.compilation` and reached from the traced problem through ``jax.pure_callback`` (starts
vmapped sequentially): inlined, the solver's programs would hold several copies of them. Compiled
with the Newton inside (and a JVP of it) the chain took ~150 s of tracing and compiling on 2 cores;
these two take ~60 s, mostly in the background. Second derivatives of the problem are not provided
(the Jacobian is held constant): the solver returns the
best feasible iterate of the augmented Lagrangian (L-BFGS inner solver), and ``[design] polish = true``
(on in the shipped config) polishes it with the core's KKT polish as a chord Newton on the Hessian and
constraint Jacobian by central differences of these exact gradients, from zero multipliers
(``SolverOptions(polish_hessian="central")``, :func:`flapjax.optimize.polish_result`: 2n gradient
evaluations, then a few per active-set round).

Status. Each evaluation's status is the Newton's (NOT_CONVERGED, or the integrator's), NOT_CONVERGED
where the re-solved cycle's periodicity residual exceeds 1e-9, or the DARE's: never a silent
NaN (non-finite values carry a non-ok status).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ...compilation import FAST_COMPILE, program
from ...optimize import AbstractProblem, Evaluation
from ...status import Status
from ...vehicle._control import weight_groups  # noqa: F401  (the vehicle's state layout; re-exported)
from ._chain import _base_values, _Frozen, _hover_chain, _Setup  # noqa: F401  (_Frozen: tests)

__all__ = ["PHYSICAL", "WEIGHT_GROUPS", "FIXED", "VEHICLE_CONSTRAINTS", "VehicleDesignProblem",
           "vehicle_design_problem", "expand_weights", "weight_groups", "sequential_weights"]

PHYSICAL = {
    "spring.stiffness": "torsion spring K_s [N m/rad]",
    "gear.ratio": "gear ratio N_g",
    "wing.span": "wing span S [m] (wing mass scales with S c)",
    "wing.chord": "wing chord c [m]",
    "drive.frequency": "drive frequency [Hz] (given frequency of the hover solve; direct drive)",
    "fourbar.L2_L1": "four-bar coupler-to-crank ratio L2/L1 (L1 held)",
    "fourbar.L3_L1": "four-bar rocker-to-crank ratio L3/L1",
    "fourbar.L4_L1": "four-bar ground-to-crank ratio L4/L1",
    "hinge.stiffness": "pitch-hinge stiffness k [N m/rad] (wings on compliant hinges)",
    "hinge.rest_angle": "pitch-hinge rest angle psi_0 [rad] from the vertical plate (linear: may be negative)",
    "hinge.stop_angle": "pitch-stop angle [rad] from the vertical plate",
    "wing.r2": "r2, the radius of the second moment of area of Ellington's beta-distribution planform",
}
"""Physical design variables (name: meaning, SI)."""

LINEAR = ("hinge.rest_angle",)
"""The physical variables on a linear box scale (the others are positive and log-scaled)."""

WEIGHT_GROUPS = weight_groups(6)
"""The groups of six inputs (cosine waveform; levels with level_count = 2): :func:`weight_groups`."""

FIXED = ("body_mass", "air_density", "resistance", "torque_constant")
"""Fixed physical parameters held as array fields (their sensitivities are reported)."""

VEHICLE_CONSTRAINTS = ("spectral_radius", "stroke", "voltage", "current")
"""The normalised inequality constraints, in order (limits: rho_max, stop angle [rad], V_max [V], I_max [A]);
the four-bar adds ``transmission``: max |mu - 90 deg| over the crank cycle <= 90 deg - mu_min [rad]; wings on
pitch hinges given a margin add ``pitch``: max |psi| over the cycle <= stop angle - margin [rad] (psi: the pitch from
the vertical plate; the limit entry holds the margin)."""


def expand_weights(w, n_inputs: int = 6, n_states: int = 16):
    """Group log-weights (len(weight_groups(n_inputs, n_states))) -> theta [n_states + n_inputs] = (log q, log r)."""
    theta = jnp.zeros(n_states + n_inputs)
    for j, idx in enumerate(weight_groups(n_inputs, n_states).values()):
        theta = theta.at[jnp.asarray(idx)].set(w[j])
    return theta


def _smax(x, k):
    """Log-sum-exp smooth maximum over all entries (>= the max, by at most log(N)/k)."""
    x = jnp.ravel(x)
    m = jax.lax.stop_gradient(jnp.max(x))
    m = jnp.where(jnp.isfinite(m), m, 0.0)
    return m + jnp.log(jnp.sum(jnp.exp(k * (x - m)))) / k


class VehicleDesignProblem(AbstractProblem):
    """Minimum hover power of the vehicle over spring, gear, wing, link ratios and LQR weights (module docstring).

    Fields:
        lower, upper: SI bounds of the variables [n] (physical first, then the LQR log-weights).
        limits: [4] rho_max, stroke stop [rad], V_max [V], I_max [A] (:data:`VEHICLE_CONSTRAINTS`); then the
            four-bar's 90 deg - mu_min [rad] and the hinged wings' pitch margin [rad] (:attr:`inequality_names`).
        body_mass [kg], air_density [kg/m^3], resistance [ohm], torque_constant [N m/A]: fixed parameters.
        setup: base vehicle, base cycle and numerics (static).
        x0: the base design [n] (start 0, static).
        weight_names: the LQR log-weight groups used (static; the others stay 0).
        rho_sharpness, peak_sharpness: log-sum-exp sharpness of the spectral radius and of the peaks (on
            values normalised by their limits) (static).
    """

    lower: jax.Array
    upper: jax.Array
    limits: jax.Array
    body_mass: jax.Array
    air_density: jax.Array
    resistance: jax.Array
    torque_constant: jax.Array
    setup: _Setup = eqx.field(static=True)
    x0: tuple = eqx.field(static=True)
    weight_names: tuple = eqx.field(static=True)
    rho_sharpness: float = eqx.field(static=True, default=200.0)
    peak_sharpness: float = eqx.field(static=True, default=200.0)
    pitch_margin: bool = eqx.field(static=True, default=False)

    @property
    def variables(self):
        """The physical variables (:data:`PHYSICAL` order), then the LQR weight groups."""
        return tuple(self.setup.physical) + tuple(self.weight_names)

    @property
    def log_scale(self):
        """Log-spaced boxes for the (positive) physical variables, linear for the hinge's rest angle and the
        log-weights."""
        return tuple(n not in LINEAR for n in self.setup.physical) + (False,) * len(self.weight_names)

    @property
    def groups(self) -> dict:
        """The LQR weight groups of this vehicle (:func:`weight_groups` of its inputs and states)."""
        return weight_groups(self.setup.base.value.n_inputs, self.setup.n)

    @property
    def inequality_names(self):
        """:data:`VEHICLE_CONSTRAINTS`, ``transmission`` for the four-bar and ``pitch`` with a pitch margin."""
        return (VEHICLE_CONSTRAINTS + (("transmission",) if self.setup.fourbar else ())
                + (("pitch",) if self.pitch_margin else ()))

    equality_names = ()
    maximize = False

    def initial(self):
        """The base design (start 0)."""
        return jnp.asarray(self.x0, jnp.float64)

    def fixed(self):
        """The fixed parameters as a vector, :data:`FIXED` order."""
        return jnp.stack([self.body_mass, self.air_density, self.resistance, self.torque_constant])

    def _weights(self, x):
        """All :attr:`groups` log-weights at ``x`` (0 for the groups that are not variables)."""
        k, groups = len(self.setup.physical), list(self.groups)
        w = jnp.zeros(len(groups))
        for j, name in enumerate(self.weight_names):
            w = w.at[groups.index(name)].set(x[k + j])
        return w

    def lqr_radius(self, x, A, B):
        """The closed loop's smooth spectral radius at the LQR weights of ``x`` on the scaled per-wingbeat map
        ``(A, B)``, and as aux ``(exact radius, DARE status)`` (:func:`flapjax.control.lqr_objective`, sharpness
        :attr:`rho_sharpness`): the ``spectral_radius`` constraint's value times its limit. The physical entries
        of ``x`` do not enter (they act through A and B): :func:`redesign_weights` holds A and B."""
        from ...control._weights import lqr_objective

        return lqr_objective(expand_weights(self._weights(x), B.shape[1], self.setup.n), A, B, self.rho_sharpness)

    def outputs(self, x):
        """Every quantity at design ``x``: the hover chain's dict plus the exact and smooth constraint values."""
        from ...vehicle import peak_voltage

        k = len(self.setup.physical)
        ph = _hover_chain(self.setup, x[:k], self.fixed())
        rho_s, (rho, lqr_st) = self.lqr_radius(x, ph["A"], ph["B"])
        lim = self.limits
        lim_at = lim  # the limits at x (the pitch's: the design's stop angle less the margin)
        vpk = peak_voltage(self.setup.base.value, ph["u"])
        ks = self.peak_sharpness
        smooth = [rho_s / lim[0], _smax(jnp.abs(ph["phi"]) / lim[1], ks), _smax(vpk / lim[2], ks),
                  _smax(jnp.abs(ph["current"]) / lim[3], ks)]
        exact = [rho, jnp.max(jnp.abs(ph["phi"])), jnp.max(vpk), jnp.max(jnp.abs(ph["current"]))]
        if self.setup.fourbar:  # transmission angle in [mu_min, 180 deg - mu_min] over the crank cycle (closed form)
            from ...linkage import transmission_angle_range

            mu_lo, mu_hi = transmission_angle_range(self.setup.vehicle(x[:k], self.fixed())[0].drive.transmission.linkage)
            dev = jnp.stack([jnp.pi / 2 - mu_lo, mu_hi - jnp.pi / 2])
            smooth.append(_smax(dev / lim[4], ks))
            exact.append(jnp.max(dev))
        if self.pitch_margin:  # |psi| <= stop - margin, the stop angle the design's (a variable or the base's)
            psi_max = self.setup.vehicle(x[:k], self.fixed())[0].hinge.stop_angle_rad - lim[-1]
            smooth.append(_smax(jnp.abs(ph["pitch"]) / psi_max, ks))
            exact.append(jnp.max(jnp.abs(ph["pitch"])))
            lim_at = lim.at[-1].set(psi_max)
        smooth, exact = jnp.stack(smooth), jnp.stack(exact)
        st = jnp.maximum(ph["status"].astype(jnp.int32), lqr_st.astype(jnp.int32))
        vals = jnp.concatenate([jnp.stack([ph["power"]]), smooth, exact])
        st = jnp.where(jnp.all(jnp.isfinite(vals)), st, jnp.maximum(st, jnp.int32(Status.UNSTABLE)))
        return dict(ph, smooth=smooth, exact=exact, status=st, rho_smooth=rho_s, limits=lim_at)

    def evaluate(self, x) -> Evaluation:
        """Power [W], the four normalised constraints, status, and the exact spectral radius as report."""
        o = self.outputs(x)
        return Evaluation(objective=o["power"], inequality=o["smooth"] - 1.0, equality=jnp.zeros((0,)),
                          status=o["status"], report=o["power"])

    def info(self, x) -> dict:
        """Exact values at ``x``: power, constraint values against limits, hover residual, force error, cycle."""
        from ...status import status_names

        o = jax.tree.map(np.asarray, _outputs_at(self, jnp.asarray(x, jnp.float64)))
        lim = np.asarray(o["limits"])
        extra = {}
        if self.setup.fourbar:
            extra = {"transmission_deviation_deg": float(np.degrees(o["exact"][4])),
                     "transmission_angle_min_deg": float(90.0 - np.degrees(o["exact"][4]))}
        return {**extra, "power_W": float(o["power"]), "spectral_radius": float(o["exact"][0]),
                "spectral_radius_smooth": float(o["rho_smooth"]), "stroke_amplitude_deg": float(np.degrees(o["exact"][1])),
                "voltage_peak_V": float(o["exact"][2]), "current_peak_A": float(o["exact"][3]),
                "limits": {"spectral_radius": float(lim[0]), "stroke_deg": float(np.degrees(lim[1])),
                           "voltage_V": float(lim[2]), "current_A": float(lim[3]),
                           **({"transmission_angle_min_deg": float(90.0 - np.degrees(lim[4]))} if self.setup.fourbar else {}),
                           **({"pitch_deg": float(np.degrees(lim[-1]))} if self.pitch_margin else {})},
                "exact_margins": {n: float(o["exact"][i] / lim[i] - 1.0) for i, n in enumerate(self.inequality_names)},
                "periodicity_residual": float(o["residual"]), "force_error_N": float(o["force_error"]),
                **({"pitch_max_deg": float(np.degrees(o["exact"][-1]))} if self.pitch_margin else {}),
                "frequency_hz": float(1.0 / o["T"]), "u_star": o["u"].tolist(), "y_star": o["y"].tolist(),
                "status": status_names(np.reshape(o["status"], (1,)))[0]}


@program(compiler_options=FAST_COMPILE)  # a few calls per run: its compile is what counts
def _outputs_at(problem: VehicleDesignProblem, x):
    o = problem.outputs(x)
    return {k: o[k] for k in ("power", "exact", "rho_smooth", "residual", "force_error", "T", "u", "y", "status", "A", "B",
                              "limits")}


def sequential_weights(problem: VehicleDesignProblem, x, *, starts=4, steps=100, rounds=5, lr=0.1, bound=3.0, seed=0):
    """The LQR weights designed on the vehicle at ``x`` alone (:func:`flapjax.vehicle.vehicle_lqr` on its A, B):
    the last step of the sequential design. Returns vehicle_lqr's dict (on the scaled system: sx = su = 1)."""
    from ...vehicle import vehicle_lqr

    o = _outputs_at(problem, jnp.asarray(x, jnp.float64))
    A, B = np.asarray(o["A"]), np.asarray(o["B"])
    return vehicle_lqr(A, B, np.ones(A.shape[0]), np.ones(B.shape[1]), design=True, starts=starts, steps=steps,
                       rounds=rounds, lr=lr, bound=bound, seed=seed)


def vehicle_design_problem(p, cycle, *, variables: dict, weights: tuple | None = None, weight_bound: float = 3.0,
                           limits: dict, steps: int, samples: int = 48, newton_steps: int = 20, tol: float = 1e-11,
                           free=None, rho_sharpness: float = 200.0, peak_sharpness: float = 200.0) -> VehicleDesignProblem:
    """Build a :class:`VehicleDesignProblem`.

    Arguments:
        p: the base :class:`flapjax.vehicle.VehicleParams` (direct drive at a given frequency, or the four-bar with
            its frequency solved for).
        cycle: (y* [16], u* [6], T* [s]) of its hovering limit cycle (:func:`flapjax.vehicle.find_vehicle_limit_cycle`),
            or a guess of it (:func:`flapjax.vehicle.limit_cycle_guess`) for :func:`solve_base_cycle`; the held
            control coordinates of (u*, T*) are the problem's.
        variables: {name in :data:`PHYSICAL`: (lower, upper)} (SI; frequency in Hz).
        weights: the LQR weight groups that are variables (keys of :func:`weight_groups` of the vehicle; default:
            all), each in [-bound, bound].
        limits: {"spectral_radius", "stroke" [rad], "voltage" [V], "current" [A]}, for the four-bar
            "transmission_min" [rad] (mu_min), and for wings on pitch hinges optionally "pitch_margin" [rad] (the
            ``pitch`` constraint: max |pitch from the vertical| <= stop angle - margin; absent or None: none).
        steps: Tsit5 steps per period; samples: points per cycle for the peaks; newton_steps, tol: the hover Newton.
        free: the hover solve's free control coordinates (default: the cosine waveform's at the given frequency,
            the levels waveform's with the frequency free).
        rho_sharpness, peak_sharpness: smooth-max sharpness.

    Returns:
        The problem, with the base design (base K_s, N_g, wing, frequency; zero log-weights) as start 0.
    """
    from ...vehicle import FREE_DEFAULT

    for name in variables:
        if name not in PHYSICAL:
            raise ValueError(f"unknown vehicle design variable {name!r}; known: {list(PHYSICAL)}")
    groups = weight_groups(p.n_inputs, p.n_states)
    weights = tuple(groups) if weights is None else tuple(weights)
    for name in weights:
        if name not in groups:
            raise ValueError(f"unknown LQR weight group {name!r}; known: {list(groups)}")
    margin = limits.get("pitch_margin")
    if margin is not None and p.hinge is None:
        raise ValueError("the pitch margin constrains wings on pitch hinges (VehicleParams.hinge)")
    if p.hinge is None and any(n.startswith("hinge.") for n in variables):
        raise ValueError("the hinge's variables need wings on pitch hinges (VehicleParams.hinge)")
    if "wing.r2" in variables and not hasattr(p.body.planform, "r2"):
        raise ValueError("wing.r2 is a variable of the beta-distribution planform (flapjax.flight.BetaPlanform)")
    from ...vehicle import u_to_controls

    physical = tuple(n for n in PHYSICAL if n in variables)
    y, u, T = (np.asarray(c, np.float64) for c in cycle)
    fourbar = p.fourbar
    if not fourbar and any(n.startswith("fourbar.") for n in variables):
        raise ValueError("the link ratios are variables of the four-bar drive only")
    base = _base_values(p, T)
    setup = _Setup(base=_Frozen(p), cycle=_Frozen((y, u, float(T))), physical=physical, steps=int(steps),
                   samples=int(samples), free=tuple(FREE_DEFAULT["levels" if fourbar else "cosine"] if free is None else free),
                   newton_steps=int(newton_steps), tol=float(tol), held=_Frozen(np.asarray(u_to_controls(p, u, T))))
    lo = [variables[n][0] for n in physical] + [-weight_bound] * len(weights)
    hi = [variables[n][1] for n in physical] + [weight_bound] * len(weights)
    x0 = [min(max(base[n], variables[n][0]), variables[n][1]) for n in physical] + [0.0] * len(weights)
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    return VehicleDesignProblem(
        lower=f(lo), upper=f(hi),
        limits=f([limits["spectral_radius"], limits["stroke"], limits["voltage"], limits["current"]]
                 + ([np.pi / 2 - limits["transmission_min"]] if fourbar else [])
                 + ([margin] if margin is not None else [])),
        body_mass=f(p.body.body_mass), air_density=f(p.body.air_density),
        resistance=f(p.drive.motor.resistance_ohm[0]), torque_constant=f(p.drive.motor.torque_constant_N_m_A[0]),
        x0=tuple(float(v) for v in x0), setup=setup, weight_names=tuple(weights), rho_sharpness=float(rho_sharpness),
        peak_sharpness=float(peak_sharpness), pitch_margin=margin is not None)
