"""The optimisation core against scipy SLSQP, central differences and its own contracts."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import flapjax  # noqa: F401  (float64)
from flapjax.optimize import (AbstractProblem, Evaluation, SolverOptions, check_sensitivities, grid_check, local_check,
                              nelder_mead, polish_result, reoptimized_value, solve)
from flapjax.status import Status


class Quadratic(AbstractProblem):
    """min (x0 - a)^2 + 2 (x1 - b)^2 + x0 x1  s.t.  x0 + x1 <= c,  x0 x1^2 = e (optional)."""

    lower: jax.Array
    upper: jax.Array
    a: jax.Array
    b: jax.Array
    c: jax.Array
    e: jax.Array
    equality: bool = eqx.field(static=True, default=False)
    variables: tuple = eqx.field(static=True, default=("x0", "x1"))
    log_scale: tuple = eqx.field(static=True, default=(False, True))
    maximize: bool = eqx.field(static=True, default=False)
    inequality_names: tuple = eqx.field(static=True, default=("sum",))

    @property
    def equality_names(self):
        return ("product",) if self.equality else ()

    def evaluate(self, x):
        f = (x[0] - self.a) ** 2 + 2 * (x[1] - self.b) ** 2 + x[0] * x[1]
        g = jnp.stack([(x[0] + x[1]) / self.c - 1.0])
        h = jnp.stack([x[0] * x[1] ** 2 / self.e - 1.0]) if self.equality else jnp.zeros((0,))
        return Evaluation(f, g, h, jnp.asarray(Status.OK), f)


def _problem(equality=False):
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    return Quadratic(f([0.0, 0.1]), f([3.0, 3.0]), f(2.0), f(2.0), f(2.5), f(0.8), equality=equality)


def _scipy(p):
    lo, hi = np.asarray(p.lower), np.asarray(p.upper)
    fun = lambda x: float(p.evaluate(jnp.asarray(x)).objective)  # noqa: E731
    cons = [{"type": "ineq", "fun": lambda x: -np.asarray(p.evaluate(jnp.asarray(x)).inequality)}]
    if p.equality:
        cons.append({"type": "eq", "fun": lambda x: np.asarray(p.evaluate(jnp.asarray(x)).equality)})
    best = None
    for x0 in ([1.0, 1.0], [0.5, 2.0], [2.0, 0.5]):
        r = scipy.optimize.minimize(fun, x0, method="SLSQP", bounds=list(zip(lo, hi)), constraints=cons,
                                    options=dict(ftol=1e-14, maxiter=500))
        if r.success and (best is None or r.fun < best.fun):
            best = r
    return best


# Adam on a curved equality manifold needs a stiff penalty and converges slowly: the
# equality-constrained problems (the linkage) use L-BFGS.
@pytest.mark.parametrize("inner,equality", [("adam", False), pytest.param("lbfgs", False, marks=pytest.mark.slow),
                                             pytest.param("lbfgs", True, marks=pytest.mark.slow)])
def test_matches_slsqp_and_verifies(inner, equality):
    p = _problem(equality)
    opts = SolverOptions(starts=4, inner_solver=inner, outer=10, inner=150 if inner == "adam" else 60)
    r = solve(p, opts)
    ref = _scipy(p)
    assert r.status == "ok" and r.verified
    np.testing.assert_allclose(r.x, ref.x, rtol=1e-6, atol=1e-8)
    assert r.objective <= ref.fun + 1e-9
    for name, c in r.constraints.items():
        assert c["satisfied"], name
    if inner == "lbfgs" and equality:  # the starts one after another (map_starts): the same starts, the same answer
        m = solve(p, dataclasses.replace(opts, map_starts=True))
        assert m.status == "ok" and m.verified
        np.testing.assert_allclose([st["objective"] for st in m.starts], [st["objective"] for st in r.starts],
                                   rtol=1e-9)
        np.testing.assert_allclose(m.x, r.x, rtol=1e-9)


@pytest.mark.slow  # (the fast lane's 3-minute budget; the plain run keeps it)
@pytest.mark.parametrize("hessian", ["autodiff", "central"])
def test_sensitivities_match_central_differences(hessian):
    """Envelope sensitivities against central differences of the optimum re-solved by KKT Newton, and an
    independent SLSQP re-solve; with ``polish_hessian="central"`` the polish and the re-solves are chord
    Newton on the Hessian and constraint Jacobian by central differences of the exact gradients (for
    models without curvature), and still verify at SLSQP's optimum."""
    p = _problem(True)
    r = solve(p, SolverOptions(starts=4 if hessian == "autodiff" else 2, inner_solver="lbfgs", outer=10, inner=60,
                               polish_hessian=hessian, polish_steps=10 if hessian == "autodiff" else 12))
    assert r.status == "ok" and r.verified and (r.kkt_blocks is not None) == (hessian == "central")
    if hessian == "central":
        assert r.kkt_blocks[0].shape == (2, 2) and r.kkt_blocks[1].shape == (2, 2)
        np.testing.assert_allclose(r.x, _scipy(p).x, rtol=1e-6, atol=1e-8)
    chk = check_sensitivities(p, r)
    assert chk["checked"] >= 8  # a, b, c, e and the four bounds
    assert chk["max_rel_error"] < 1e-5, chk
    # min_elasticity: the entries that do not matter (inactive bounds) are listed, not re-solved; the others
    # are the same re-solves
    ticks = []
    sig = check_sensitivities(p, r, min_elasticity=1e-6, progress=ticks.append)
    skipped = [n for n, e in sig["entries"].items() if e["finite_difference"] is None]
    assert set(sig["entries"]) == set(chk["entries"]) and skipped and sig["checked"] == len(chk["entries"]) - len(skipped)
    assert all(chk["entries"][n]["rel_error"] is None for n in skipped) and len(ticks) == sig["checked"]
    assert sig["max_rel_error"] == chk["max_rel_error"]
    # an independent reference: the re-solved SLSQP optimum for a change of the equality limit e
    h = 1e-4
    fp = _scipy(eqx.tree_at(lambda q: q.e, p, p.e + h)).fun
    fm = _scipy(eqx.tree_at(lambda q: q.e, p, p.e - h)).fun
    np.testing.assert_allclose(r.sensitivities["e"], (fp - fm) / (2 * h), rtol=1e-4)


@pytest.mark.slow
def test_polish_result_of_an_unpolished_solve():
    """``polish_result`` polishes a finished AL result once (central differences or autodiff): it verifies
    and lands on SLSQP's optimum."""
    p = _problem(True)
    raw = solve(p, SolverOptions(starts=1, inner_solver="lbfgs", outer=10, inner=60, polish=False))
    assert not raw.verified and "polish" not in raw.info
    ref = _scipy(p)
    for hessian, zero in (("central", False), ("central", True), ("autodiff", False), ("central_damped", False),
                          ("central_damped", True)):
        r = polish_result(p, raw, SolverOptions(polish_hessian=hessian, polish_steps=12), zero_multipliers=zero)
        assert r.verified and r.status == "ok" and r.info["polish"]["kkt_residual"] <= 1e-9, r.info["polish"]
        np.testing.assert_allclose(r.x, ref.x, rtol=1e-7, atol=1e-9)
        assert abs(r.objective - ref.fun) <= 1e-9 * abs(ref.fun)
        assert (r.kkt_blocks is not None) == (hessian != "autodiff")
        if hessian == "central_damped":  # its blocks re-solve the problem (reoptimized_value's chord Newton)
            F, res = reoptimized_value(p, r)
            assert res <= 1e-9 and abs(F - r.objective) <= 1e-12 * abs(r.objective)


class _Flat(AbstractProblem):
    """min x0  s.t.  1 + 4 (x1 - b)^2 + (x1 - b)^3 <= x0: the objective is flat in x1, which the active
    constraint's curvature alone sets (as the LQR weights of the vehicle co-design, by the spectral radius)."""

    lower: jax.Array
    upper: jax.Array
    b: jax.Array
    variables: tuple = eqx.field(static=True, default=("x0", "x1"))
    inequality_names: tuple = eqx.field(static=True, default=("curved",))

    def evaluate(self, x):
        g = jnp.stack([1.0 + 4.0 * (x[1] - self.b) ** 2 + (x[1] - self.b) ** 3 - x[0]])
        return Evaluation(x[0], g, jnp.zeros((0,)), jnp.asarray(Status.OK), x[0])


@pytest.mark.slow
def test_damped_polish_takes_the_active_constraints_curvature():
    """From a rough AL point (2 x 5 L-BFGS steps, 4 % off) the damped polish verifies the optimum (1, b), from the AL
    multipliers or from zero; the chord Newton from zero multipliers, whose blocks then hold no curvature at all,
    does not, and says so: status not_converged, the last round's residual, the AL point kept."""
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    p = _Flat(f([0.0, 0.0]), f([3.0, 3.0]), f(1.2))
    raw = solve(p, SolverOptions(starts=1, inner_solver="lbfgs", outer=2, inner=5, polish=False))
    assert raw.status == "ok" and abs(raw.x[0] - 1.0) > 1e-2  # feasible, far from the optimum
    for zero in (False, True):
        r = polish_result(p, raw, SolverOptions(polish_hessian="central_damped", polish_steps=12), zero_multipliers=zero)
        assert r.verified and r.status == "ok", r.info["polish"]
        np.testing.assert_allclose(r.x, [1.0, 1.2], atol=1e-9)
        np.testing.assert_allclose(r.multipliers, [1.0 / r.scale], rtol=1e-8)
    chord = polish_result(p, raw, SolverOptions(polish_hessian="central", polish_steps=12), zero_multipliers=True)
    note = chord.info["polish"]
    assert not chord.verified and chord.status == "not_converged" and note["kkt_residual"] > 1e-9, note
    assert "no KKT point verified" in note["message"] and np.array_equal(chord.x, raw.x)


@pytest.mark.slow
def test_grid_local_and_nelder_mead_agree():
    p = _problem(False)
    r = solve(p, SolverOptions(starts=4))
    g = grid_check(p, r, 120)
    assert g["gradient_optimum_is_best"] and g["relative_margin"] <= 1e-3
    loc = local_check(p, r)
    assert loc["feasible"] > 0 and loc["better"] == 0
    nm = nelder_mead(p, np.asarray([[0.3, 0.3], [0.6, 0.6]]), max_evaluations=2000)
    assert nm["violation"] <= 1e-6
    assert r.objective <= nm["objective"] + 1e-9


def test_nelder_mead_gets_at_least_its_wall_time_by_restarts():
    p = _problem(False)
    u0 = np.asarray([[0.3, 0.3]])
    once = nelder_mead(p, u0, max_evaluations=2000)
    assert once["restarts"] == 0 and once["evaluations"] < 2000  # converged before its evaluations were spent
    timed = nelder_mead(p, u0, max_evaluations=2000, min_seconds=0.5)
    assert timed["wall_s"] >= 0.5 and timed["restarts"] >= 1 and timed["evaluations"] > once["evaluations"]
    assert timed["objective"] <= once["objective"] + 1e-12  # restarts keep the best point


@pytest.mark.slow
def test_infeasible_problem_reports_status():
    p = eqx.tree_at(lambda q: q.c, _problem(False), jnp.asarray(0.05))  # x0 + x1 <= 0.05 but x1 >= 0.1
    r = solve(p, SolverOptions(starts=2, outer=4, inner=50))
    assert r.status == "infeasible"
    assert not r.constraints["sum"]["satisfied"]
    # each start reports its largest violation: (x0 + x1) / 0.05 - 1 >= 1 on the box (x0 >= 0, x1 >= 0.1)
    assert [s["feasible"] for s in r.starts] == [False, False]
    assert all(s["violation"] >= 1.0 - 1e-12 for s in r.starts)
    assert min(s["violation"] for s in r.starts) == r.constraints["sum"]["value"]  # the least violating is picked


@pytest.mark.slow
def test_a_second_solve_of_the_same_shape_compiles_nothing():
    p = _problem(False)
    opts = SolverOptions(starts=2, outer=3, inner=20)
    solve(p, opts)
    q = eqx.tree_at(lambda q: q.a, p, jnp.asarray(1.5))  # new values, same program
    r = solve(q, opts)
    assert r.compile_s == 0.0
    assert abs(r.objective - solve(q, opts).objective) == 0.0


class Cliff(AbstractProblem):
    """min (x - 0.9)^2 on [0, 1] whose evaluation fails (NOT_CONVERGED, a finite but meaningless value, as a
    limit cycle that was not found) for x > 0.6: the best design with a valid evaluation is x = 0.6."""

    lower: jax.Array
    upper: jax.Array
    variables: tuple = eqx.field(static=True, default=("x",))
    log_scale: tuple = eqx.field(static=True, default=(False,))
    maximize: bool = eqx.field(static=True, default=False)
    inequality_names: tuple = eqx.field(static=True, default=())
    equality_names: tuple = eqx.field(static=True, default=())

    def evaluate(self, x):
        f = (x[0] - 0.9) ** 2
        st = jnp.where(x[0] > 0.6, Status.NOT_CONVERGED, Status.OK).astype(jnp.int32)
        return Evaluation(f, jnp.zeros((0,)), jnp.zeros((0,)), st, f)

    def initial(self):
        return jnp.asarray([0.2])


@pytest.mark.slow
def test_lbfgs_line_search_rejects_failed_evaluations():
    # Before the rule, the line search took the failed x = 0.9 and the result was the start (its only valid iterate)
    p = Cliff(jnp.asarray([0.0]), jnp.asarray([1.0]))
    r = solve(p, SolverOptions(starts=1, inner_solver="lbfgs", outer=1, inner=30, polish=False, track_best=True),
              sensitivities=False)
    assert r.status == "ok"
    assert 0.5 < r.x[0] <= 0.6, r.x
    assert r.objective < (0.5 - 0.9) ** 2


class Ramp(AbstractProblem):
    """min (x - 0.9)^2 on [0, 1] s.t. x <= 0.5: with a soft penalty one AL round ends at an infeasible x."""

    lower: jax.Array
    upper: jax.Array
    variables: tuple = eqx.field(static=True, default=("x",))
    log_scale: tuple = eqx.field(static=True, default=(False,))
    maximize: bool = eqx.field(static=True, default=False)
    inequality_names: tuple = eqx.field(static=True, default=("cap",))
    equality_names: tuple = eqx.field(static=True, default=())

    def evaluate(self, x):
        f = (x[0] - 0.9) ** 2
        return Evaluation(f, jnp.stack([x[0] / 0.5 - 1.0]), jnp.zeros((0,)), jnp.asarray(Status.OK), f)

    def initial(self):
        return jnp.asarray([0.1])


@pytest.mark.slow
def test_lbfgs_track_best_keeps_the_best_feasible_iterate_of_a_round():
    # The round ends infeasible (x ~ 0.63 with rho = 1); before, only round ends were candidates: the start came back
    p = Ramp(jnp.asarray([0.0]), jnp.asarray([1.0]))
    r = solve(p, SolverOptions(starts=1, inner_solver="lbfgs", outer=1, inner=30, rho=1.0, polish=False,
                               track_best=True, scale_objective=False), sensitivities=False)
    assert r.status == "ok"
    assert 0.1 < r.x[0] <= 0.5, r.x


def _ill_conditioned(n, cond, seed):
    """A square matrix with singular values from 1 down to 1/cond (random orthogonal factors)."""
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return U @ np.diag(np.geomspace(1.0, 1.0 / cond, n)) @ V.T


def test_kkt_step_solves_the_matrix_itself_not_the_normal_equations():
    """At cond(J) = 1e7 the step is accurate to about cond * eps (the normal equations, cond² * eps =
    0.02, plus their regularisation, lose it); a rank-deficient J gets scipy's minimum-norm lstsq step."""
    from flapjax.optimize._solver import kkt_step

    J = _ill_conditioned(6, 1e7, seed=0)
    x_true = np.random.default_rng(1).normal(size=6)
    r = J @ x_true
    dz = np.asarray(jax.jit(kkt_step)(jnp.asarray(J), jnp.asarray(r)))
    assert np.linalg.norm(dz - x_true) / np.linalg.norm(x_true) < 1e-7
    # vmapped (the starts), as the polish runs it
    Js = np.stack([J, _ill_conditioned(6, 1e7, seed=2)])
    rs = np.stack([r, Js[1] @ x_true])
    dzs = np.asarray(jax.jit(jax.vmap(kkt_step))(jnp.asarray(Js), jnp.asarray(rs)))
    assert np.max(np.abs(dzs - x_true)) / np.linalg.norm(x_true) < 1e-7
    # a flat direction: the minimum-norm least-squares step
    Js = J.copy()
    Js[:, -1] = Js[:, 0]  # two equal columns: rank 5
    rr = np.random.default_rng(3).normal(size=6)
    ref = scipy.linalg.lstsq(Js, rr)[0]
    got = np.asarray(kkt_step(jnp.asarray(Js), jnp.asarray(rr)))
    assert np.linalg.norm(got - ref) <= 1e-8 * np.linalg.norm(ref)


class _Valley(AbstractProblem):
    """min ½ (x - a)ᵀ H (x - a) with cond(H) = 1e7: a long, flat valley."""

    lower: jax.Array
    upper: jax.Array
    H: jax.Array
    a: jax.Array
    variables: tuple = eqx.field(static=True, default=("x0", "x1", "x2"))

    def evaluate(self, x):
        d = x - self.a
        f = 0.5 * d @ self.H @ d
        return Evaluation(f, jnp.zeros((0,)), jnp.zeros((0,)), jnp.asarray(Status.OK), f)


def test_polish_takes_the_newton_step_of_an_ill_conditioned_problem():
    """One polish step on a quadratic whose Hessian has cond 1e7 lands on the minimiser (a Newton step
    is exact on a quadratic); the regularised normal equations took a sixth of the step along the flat
    direction."""
    from flapjax.optimize._solver import polish

    rng = np.random.default_rng(4)
    Qm, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    H = Qm @ np.diag([1.0, 1e-3, 1e-7]) @ Qm.T
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    p = _Valley(f([0.0] * 3), f([1.0] * 3), f(H), f([0.3, 0.6, 0.45]))
    none = jnp.zeros((3,), bool)
    u, mult, res = jax.jit(lambda u: polish(p, u, jnp.zeros((0,)), 1.0, (none, none, jnp.zeros((0,), bool)), 1))(
        jnp.full((3,), 0.5))
    assert np.max(np.abs(np.asarray(u) - [0.3, 0.6, 0.45])) < 1e-8, u
    assert float(res) < 1e-12


class _Counted(Quadratic):
    """The quadratic problem, counting its forward evaluations on the host (a vmapped batch of points: one per point,
    the callback seeing the batch)."""

    def evaluate(self, x):
        jax.debug.callback(lambda a: _COUNT.extend([1] * (np.size(a) // 2)), x)
        return super().evaluate(x)


_COUNT: list = []


@pytest.mark.slow
def test_damped_polish_counts_every_evaluation():
    """A damped polish's count (the Hessians' 2n, the active-set guess, each step's trials, the segments) equals the
    model's evaluations seen by a host callback."""
    from flapjax.optimize._solver import one_start

    q = _problem()
    p = _Counted(q.lower, q.upper, q.a, q.b, q.c, q.e)
    opts = SolverOptions(starts=1, inner_solver="lbfgs", outer=2, inner=4, track_best=True, polish_hessian="central_damped")
    _COUNT.clear()
    out = jax.jit(lambda u0: one_start(p, u0, 1.0, opts))(jnp.asarray([0.3, 0.6]))
    jax.effects_barrier()
    assert bool(out["polished"]) and int(out["evaluations"]) == len(_COUNT)


@pytest.mark.slow
def test_progress_reports_each_step(capsys):
    """``progress=True``: a line per L-BFGS step (round, step, evaluations, objective, violation) and per polish step."""
    solve(_problem(), SolverOptions(starts=1, inner_solver="lbfgs", outer=2, inner=3, polish_hessian="central_damped",
                                    track_best=True, progress=True))
    jax.effects_barrier()
    err = capsys.readouterr().err
    assert "augmented-Lagrangian round 2/2, step 3/3:" in err and "objective" in err and "max violation" in err
    assert "KKT polish round 1/4, step 1/10:" in err and "KKT residual" in err
    solve(_problem(), SolverOptions(starts=1, inner_solver="lbfgs", outer=1, inner=2, polish=False, progress=True))
    jax.effects_barrier()
    assert "augmented-Lagrangian round 1/1, step 2/2:" in capsys.readouterr().err  # the merit without track_best


@pytest.mark.parametrize("inner", ["adam", "lbfgs"])
def test_every_model_evaluation_is_counted(inner):
    """A start's evaluation count equals the number of times the solver ran the model: line-search trials,
    the best-so-far candidates, each round's end point and the final point included (no polish here, whose
    count is by formula)."""
    from flapjax.optimize._solver import one_start

    q = _problem()
    p = _Counted(q.lower, q.upper, q.a, q.b, q.c, q.e)
    opts = SolverOptions(starts=1, inner_solver=inner, outer=3, inner=8, polish=False, track_best=True)
    _COUNT.clear()
    out = jax.jit(lambda u0: one_start(p, u0, 1.0, opts))(jnp.asarray([0.3, 0.6]))
    jax.effects_barrier()
    assert int(out["evaluations"]) == len(_COUNT) > 3 * 8


@pytest.mark.slow  # (as the other L-BFGS solves against SLSQP: the fast lane's 3-minute budget)
def test_lbfgs_step_cap_bounds_each_step_and_still_converges():
    """``inner_max_step`` caps the L-BFGS step's length in the sine-transformed coordinates: one capped
    iteration moves the start by at most the cap (uncapped, the same iteration moves further), and the capped
    solve still ends at SLSQP's optimum."""
    p = _problem(False)
    z = lambda x: np.arcsin(np.clip(2.0 * np.asarray(p.to_u(jnp.asarray(x))) - 1.0, -1.0, 1.0))  # noqa: E731
    one = dict(starts=1, inner_solver="lbfgs", outer=1, inner=1, polish=False)
    z0 = z(p.initial())
    free = solve(p, SolverOptions(**one), sensitivities=False)
    capped = solve(p, SolverOptions(**one, inner_max_step=0.05), sensitivities=False)
    assert np.linalg.norm(z(free.x) - z0) > 0.1
    assert 0.0 < np.linalg.norm(z(capped.x) - z0) <= 0.05 * (1 + 1e-9)
    r = solve(p, SolverOptions(starts=1, inner_solver="lbfgs", outer=10, inner=60, inner_max_step=0.05))
    assert r.status == "ok" and r.verified
    np.testing.assert_allclose(r.x, _scipy(p).x, rtol=1e-6, atol=1e-8)
