"""Co-design: the actuator bench's metrics, the design problem on the optimisation core, sensitivities, design sweeps, CLI."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, optimize as sopt

from flapjax.cli import main
from flapjax.config import ConfigError, default_config_path
from flapjax.design import (
    PARAMETERS,
    DesignProblem,
    ActuatorBench,
    design_config_from_dict,
    expand,
    get_values,
    load_design_config,
    pareto_mask,
    set_values,
    bench_metrics,
)
from flapjax.optimize import SolverOptions, solve

from zd_fixtures import system, table1, wing

pytestmark = pytest.mark.xdist_group("design_shipped")  # its module fixture is built once, on one worker


def _bench(i=5, **kw):
    p = table1()
    return ActuatorBench(wing(i), p.actuator, p.aero, 6.0, **kw)


def test_parameter_paths_round_trip():
    v = _bench()
    names = tuple(n for n in PARAMETERS if PARAMETERS[n].applies(v))
    x = get_values(v, names)
    v2 = set_values(v, names, 1.5 * x)
    np.testing.assert_allclose(get_values(v2, names), 1.5 * x, rtol=0, atol=0)


def test_peak_current_and_metrics_match_solve_ivp():
    """Harmonic-balance metrics (incl. the peak motor current) vs an independent scipy integration."""
    v = _bench(5, lock_frequency=False, frequency_hz=29.0)
    m = jax.jit(bench_metrics)(v)
    s = system(5)
    Js, Bs1, Bs2, Ks, Ku = (float(a) for a in (s.J_s, s.B_s1, s.B_s2, s.K_s, s.K_u))
    Ra, Ka, N, V, W = float(s.R_a), float(s.K_a), float(s.N_g), 6.0, 2 * np.pi * 29.0

    def rhs(t, y):
        return [y[1], (Ku * V * np.cos(W * t) - Bs1 * y[1] - Bs2 * abs(y[1]) * y[1] - Ks * y[0]) / Js]

    T = 2 * np.pi / W
    sol = integrate.solve_ivp(rhs, (0, 60 * T), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True)
    ts = np.linspace(59 * T, 60 * T, 20001)
    y = sol.sol(ts)
    current = (V * np.cos(W * ts) - Ka * N * y[1]) / Ra
    # the current involves φ̇, which the harmonic balance resolves to ~1e-5 (README, "Fast exact steady states")
    np.testing.assert_allclose(float(m.current_peak_A), np.abs(current).max(), rtol=1e-5)
    np.testing.assert_allclose(float(m.amplitude_rad), np.abs(y[0]).max(), rtol=1e-6)
    np.testing.assert_allclose(float(m.lift_mean_N), float(s.lift_gain) * np.mean(y[1][:-1] ** 2), rtol=1e-6)
    # the analytic path (eq. (31) + the phase-aware current) agrees to the harmonic-balance accuracy
    ma = bench_metrics(v, "analytic")
    np.testing.assert_allclose(float(ma.current_peak_A), float(m.current_peak_A), rtol=0.03)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    """One `flapjax design` run of the shipped 2-variable problem (wing 6, K_s and N_g, max lift at 6 V,
    harmonic steady state) with 2 starts instead of 8 and a 48 x 48 grid check instead of 128 x 128:
    the same problem and optimum at a third of the run time (the shipped run is `flapjax design`)."""
    out = tmp_path_factory.mktemp("design")
    cfg = out / "shipped_small.toml"
    cfg.write_text(default_config_path("design").read_text().replace("starts = 8 ", "starts = 2 ")
                   .replace("grid_points = 128 ", "grid_points = 48 "))
    assert "starts = 2 " in cfg.read_text() and "grid_points = 48 " in cfg.read_text()
    assert main(["design", str(cfg), "--out", str(out / "run"), "--no-plots", "-q"]) == 0
    return json.loads((out / "run" / "summary.json").read_text()), out / "run"


@pytest.mark.study
def test_summary_has_the_issue_keys(shipped):
    s, out = shipped
    for k in ("problem", "objective", "design", "constraints", "sensitivities", "grid_check", "evaluations", "wall_s", "status"):
        assert k in s, k
    assert set(s["objective"]) >= {"name", "initial", "optimum"}
    assert set(s["grid_check"]) >= {"points", "best_feasible", "gradient_optimum_is_best"}
    for c in s["constraints"].values():
        assert set(c) >= {"value", "limit", "active", "satisfied"}
    assert (out / "README.txt").exists() and "provenance" in s


@pytest.mark.study
def test_shipped_optimum_beats_the_grid_and_holds_constraints(shipped):
    s, _ = shipped
    assert s["status"] == "ok"
    g = s["grid_check"]
    assert g["points"] == 48 * 48 and g["feasible"] > 0
    assert g["relative_margin"] <= 1e-3 and g["gradient_optimum_is_best"]
    for name, c in s["constraints"].items():
        if name.startswith("bound:"):
            lo, hi = c["limit"]
            assert lo * (1 - 1e-12) <= c["value"] <= hi * (1 + 1e-12)
        elif name.endswith("_max"):
            assert c["value"] <= c["limit"] * (1 + 1e-6), name
        else:
            assert c["value"] >= c["limit"] * (1 - 1e-6), name
    # the amplitude limit binds (lift prefers a softer spring); it holds to 1e-12 after the KKT polish
    a = s["constraints"]["amplitude_max"]
    assert a["active"] and abs(a["value"] / a["limit"] - 1) < 1e-12
    assert s["objective"]["optimum"] > s["objective"]["initial"]


@pytest.mark.study
def test_sensitivities_match_central_differences(shipped):
    s, _ = shipped
    chk = s["sensitivity_check"]
    assert chk["checked"] == len(s["sensitivities"]) >= 20
    assert chk["max_rel_error"] <= 1e-5
    assert chk["max_elasticity_error"] <= 1e-5
    # the amplitude limit's multiplier is positive: relaxing it raises the optimum
    assert s["sensitivities"]["limit:amplitude_max"] > 0


@pytest.mark.slow
def test_optimum_agrees_with_scipy_slsqp():
    """An independent optimiser (scipy SLSQP) on the same model finds the same optimum (analytic path)."""
    p = table1()
    base = ActuatorBench(wing(2), p.actuator, p.aero, 6.0)
    prob = DesignProblem(
        base=base, lower=jnp.array([0.001, 4.0]), upper=jnp.array([0.05, 30.0]), limits=jnp.array([np.radians(15), np.radians(55)]),
        variables=("actuator.spring.stiffness", "actuator.gear.ratio"), log_scale=(True, True),
        objective="max_efficiency", constraint_names=("amplitude_min", "amplitude_max"), method="analytic",
    )
    r = solve(prob, SolverOptions(starts=4))
    assert r.status == "ok"
    f = jax.jit(lambda u: -prob.objective_value(prob.metrics(u)))
    g = jax.jit(lambda u: -prob.normalised_constraints(prob.metrics(u)))
    best = None
    for u0 in ([0.5, 0.5], [0.2, 0.8], [0.8, 0.2]):
        res = sopt.minimize(lambda u: float(f(jnp.asarray(u))), u0, jac=lambda u: np.asarray(jax.grad(f)(jnp.asarray(u))), method="SLSQP",
                            bounds=[(0, 1), (0, 1)], constraints=[{"type": "ineq", "fun": lambda u: np.asarray(g(jnp.asarray(u))), "jac": lambda u: np.asarray(jax.jacfwd(g)(jnp.asarray(u)))}],
                            options={"ftol": 1e-14, "maxiter": 500})
        if res.success and (best is None or res.fun < best.fun):
            best = res
    assert best is not None
    assert r.objective >= -best.fun * (1 - 1e-7)
    np.testing.assert_allclose(r.objective, -best.fun, rtol=1e-6)


def _sweep_cfg(**sweep):
    return {"design": {"wing": "6"}, "sweep": sweep}


def test_sweep_expansion_grid_zip_random():
    cfg = design_config_from_dict(_sweep_cfg(
        grid={"actuator.gear.ratio": [8, 10, 12]},
        zip={"actuator.spring.stiffness": [0.004, 0.006], "wings.span": ["45 mm", "50 mm"]},
        random={"wings.chord": ["8 mm", "12 mm"]}, random_samples=5, seed=3,
    ), file="t.toml")
    base = {p: 1.0 for p in ("actuator.gear.ratio", "actuator.spring.stiffness", "wings.span", "wings.chord")}
    paths, X = expand(cfg.sweep, base)
    assert paths == ("actuator.gear.ratio", "actuator.spring.stiffness", "wings.span", "wings.chord")
    assert X.shape == (3 * 2 + 5, 4)
    np.testing.assert_allclose(X[:6, 2], [0.045, 0.05] * 3)  # units converted at the boundary
    assert np.all((X[6:, 3] >= 0.008) & (X[6:, 3] <= 0.012)) and np.all(X[6:, 0] == 1.0)
    _, X2 = expand(cfg.sweep, base)
    np.testing.assert_array_equal(X, X2)  # seeded


@pytest.mark.parametrize("sweep,key", [
    ({"zip": {"actuator.gear.ratio": [1, 2], "wings.span": [40]}}, "sweep.zip"),
    ({"grid": {"actuator.gear.rato": [1, 2]}}, "sweep.grid.actuator.gear.rato"),
    ({"random": {"wings.span": [50, 40]}, "random_samples": 3}, "sweep.random.wings.span"),
    ({"grid": {"wings.span": ["3 kg"]}}, "sweep.grid.wings.span[0]"),
])
def test_bad_sweep_tables_are_one_line_errors(sweep, key):
    with pytest.raises(ConfigError) as e:
        design_config_from_dict(_sweep_cfg(**sweep), file="t.toml")
    assert e.value.key == key


def test_pareto_front_is_non_dominated():
    rng = np.random.default_rng(0)
    L, P = rng.random(500), rng.random(500)
    m = pareto_mask(L, P, np.ones(500, bool))
    for k in np.flatnonzero(m):
        assert not np.any((L > L[k]) & (P <= P[k]))
    for k in np.flatnonzero(~m):
        assert np.any((L >= L[k]) & (P <= P[k]) & ((L > L[k]) | (P < P[k])))


@pytest.mark.cli
def test_design_sweep_cli_writes_csv_and_plots(tmp_path):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text('[design]\nwing = "6"\n[sweep]\nchunk_size = 64\nrandom_samples = 150\n'
                   '[sweep.grid]\n"actuator.gear.ratio" = [8.0, 10.0]\n"actuator.spring.stiffness" = [0.004, 0.006, 0.008]\n'
                   '[sweep.random]\n"wings.span" = ["40 mm", "60 mm"]\n')
    out = tmp_path / "out"
    assert main(["design", str(cfg), "--out", str(out), "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["sweep"]["designs"] == 156 and s["sweep"]["chunks"]["total"] == 3
    lines = (out / "designs.csv").read_text().splitlines()
    assert len(lines) == 157 and "pareto" in lines[0] and "elasticity_lift:wings.span" in lines[0]
    for f in ("pareto.png", "sweep_sensitivity.png", "README.txt"):
        assert (out / f).exists()
    # the grid rows at the base span reproduce the single-design metrics
    header = lines[0].split(",")
    row = dict(zip(header, lines[1].split(",")))
    v = set_values(_bench(5), ("actuator.gear.ratio", "actuator.spring.stiffness"), [8.0, 0.004])
    np.testing.assert_allclose(float(row["lift_mean_N"]), float(bench_metrics(v).lift_mean_N), rtol=1e-12)
    # finished --out is refused
    assert main(["design", str(cfg), "--out", str(out), "-q"]) == 2


def test_design_config_errors():
    base = {"design": {"wing": "6", "variables": {"actuator.gear.ratio": [4, 30]}}}
    for patch, key in [
        ({"wing": "66"}, "design.wing"),
        ({"variables": {"actuator.gear.ratio": [30, 4]}}, "design.variables.actuator.gear.ratio"),
        ({"variables": {"wings.shape_p": [1, 3]}}, "design.variables.wings.shape_p"),
        ({"objective": "min_power"}, "design.constraints.lift_min"),
        ({"frequency": "free"}, "design.variables"),
    ]:
        raw = {"design": dict(base["design"], **patch)}
        with pytest.raises(ConfigError) as e:
            from flapjax.design import build_problem

            build_problem(design_config_from_dict(raw, file="t.toml"))
        assert e.value.key == key, (patch, e.value)


_SHARDED = """
import jax, numpy as np
from flapjax.design import evaluate_designs, load_design_config
from flapjax.actuator import stack

assert jax.device_count() == 2, jax.devices()
cfg = load_design_config()
v = stack([cfg.bench()])
rng = np.random.default_rng(1)
X = np.stack([rng.uniform(0.003, 0.02, 300), rng.uniform(6, 20, 300)], axis=1)
r = evaluate_designs(v, ("actuator.spring.stiffness", "actuator.gear.ratio"), X, np.zeros(300, np.int32))
np.save(r"{out}", np.stack([r["lift_mean_N"], r["current_peak_A"], r["elasticity_lift"][:, 1]]))
"""


@pytest.mark.cli
def test_sharded_design_sweep_matches_single_device(tmp_path):
    """The design sweep's batched_map over 2 forced CPU devices (shard_map) equals the 1-device result."""
    import os
    import subprocess
    import sys

    from flapjax.actuator import stack
    from flapjax.design import evaluate_designs

    env = dict(os.environ, XLA_FLAGS=os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2")
    subprocess.run([sys.executable, "-c", _SHARDED.format(out=tmp_path / "r.npy")], check=True, env=env, timeout=300)
    sharded = np.load(tmp_path / "r.npy")
    cfg = load_design_config()
    rng = np.random.default_rng(1)
    X = np.stack([rng.uniform(0.003, 0.02, 300), rng.uniform(6, 20, 300)], axis=1)
    r = evaluate_designs(stack([cfg.bench()]), ("actuator.spring.stiffness", "actuator.gear.ratio"), X, np.zeros(300, np.int32))
    np.testing.assert_allclose(sharded, np.stack([r["lift_mean_N"], r["current_peak_A"], r["elasticity_lift"][:, 1]]), rtol=1e-12)
