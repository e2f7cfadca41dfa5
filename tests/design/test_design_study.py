"""The design kind on the one config loader, the design study through the thin CLI, infeasible problems."""

import json
import math
import tomllib

import jax.numpy as jnp
import numpy as np
import pytest
import tomli_w

from flapjax import config as C
from flapjax.cli import main
from flapjax.config import ConfigError
from flapjax.design import DESIGN_SCHEMA, DesignProblem, ActuatorBench, design_config_from_dict, run
from flapjax.optimize import SolverOptions, solve
from flapjax.compilation import timings

from zd_fixtures import table1, wing
from cli_helpers import snapshot

SMALL = """
[design]
wing = "6"
method = "analytic"
starts = 2
seed = 1
grid_points = 12

[design.variables]
"actuator.spring.stiffness" = [0.001, 0.05]
"actuator.gear.ratio" = [4.0, 30.0]
"""


@pytest.mark.cli
def test_design_cli_happy_path_refuses_a_finished_out_and_overwrites(tmp_path):
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "run"
    assert main(["design", str(cfg), "--out", str(out), "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for k in ("problem", "objective", "design", "constraints", "sensitivities", "evaluations", "wall_s", "status",
              "grid_check", "sensitivity_check", "elasticities", "starts", "provenance"):
        assert k in s, k
    assert s["status"] == "ok" and s["problem"]["kind"] == "actuator" and s["problem"]["method"] == "analytic"
    assert set(s["design"]) == {"actuator.spring.stiffness", "actuator.gear.ratio"}
    assert s["grid_check"]["points"] == 144 and s["grid_check"]["gradient_optimum_is_best"]
    # the names users see: parameter paths, limits, bounds, design variables
    assert {"actuator.motor.resistance", "limit:amplitude_max", "bound:actuator.gear.ratio:lower",
            "design:actuator.gear.ratio"} <= set(s["sensitivities"])
    assert s["sensitivity_check"]["max_rel_error"] < 1e-4
    assert s["constraints"]["amplitude_max"]["unit"] == "rad"
    for f in ("README.txt", "starts.csv", "sensitivity.png", "landscape.png"):
        assert (out / f).exists(), f
    rows = (out / "starts.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].split(",") == ["start", "objective", "feasible", "violation", "polished", "status"]
    before = snapshot(out)
    with timings() as log:  # refused before anything is compiled or run
        assert main(["design", str(cfg), "--out", str(out), "-q"]) == 2
    assert log == []
    assert snapshot(out) == before
    assert main(["design", str(cfg), "--out", str(out), "--overwrite", "--no-plots", "-q"]) == 0
    s2 = json.loads((out / "summary.json").read_text())
    # the folder was replaced: the earlier figures are gone, and nothing is as before
    assert not (out / "sensitivity.png").exists() and snapshot(out) != before
    assert s2["objective"]["optimum"] == pytest.approx(s["objective"]["optimum"], rel=1e-12)


# every [design] / [sweep] default, written by hand in its config unit (the amplitude window in degrees)
EXPLICIT = """
[design]
objective = "max_lift"
frequency = "natural"
method = "harmonic"
starts = 8
seed = 0
grid_points = 128
check_sensitivities = true
variables = {}

[design.constraints]
voltage_max = 6.0
amplitude_min = 15.0
amplitude_max = 60.0
lift_min = 0.0

[sweep]
chunk_size = 2048
random_samples = 0
seed = 0
log_uniform = true
grid = {}
zip = {}
random = {}
"""


def test_design_kind_explicit_defaults_equal_an_empty_config(tmp_path):
    """The defaults written out explicitly, over the shipped zhang2017 tables, resolve like an empty config."""
    explicit = C.load_toml(C.default_config_path("zhang2017"))
    explicit.update(tomllib.loads(EXPLICIT))
    f = tmp_path / "explicit.toml"
    f.write_text(tomli_w.dumps(explicit))
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    a, b = C.load("design", f).values, C.load("design", empty).values
    assert a == b == C.load("design").values
    assert b["design"]["constraints"]["amplitude_max"] == pytest.approx(math.radians(60.0), rel=1e-15)
    assert b["design"]["constraints"]["current_max"] is None  # default: the stall current, set per problem


def test_amplitude_window_defaults_are_radians(tmp_path):
    """configs/design.toml without the amplitude lines reads 15 deg and 60 deg as radians (issue 12)."""
    text = C.default_config_path("design").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(("amplitude_min", "amplitude_max"))]
    assert len(lines) == len(text.splitlines()) - 2
    f = tmp_path / "design.toml"
    f.write_text("\n".join(lines) + "\n")
    c = C.load("design", f).values["design"]["constraints"]
    assert math.isclose(c["amplitude_min"], math.radians(15.0), rel_tol=1e-15)
    assert math.isclose(c["amplitude_max"], math.radians(60.0), rel_tol=1e-15)
    assert round(c["amplitude_min"], 4) == 0.2618 and round(c["amplitude_max"], 4) == 1.0472
    assert C.detect_kind(C.load_toml(f), f) == "design"


def test_design_table_has_no_problem_switch():
    assert "problem" not in DESIGN_SCHEMA
    with pytest.raises(ConfigError) as e:
        design_config_from_dict({"design": {"problem": "linkage"}}, file="t.toml")
    assert e.value.key == "design.problem" and "unknown key" in e.value.problem


def test_nothing_to_optimise_or_sweep_is_a_config_error():
    with pytest.raises(ConfigError) as e:
        run({"design": {"wing": "6"}, "sweep": {"chunk_size": 8}})
    assert e.value.key == "design.variables"


@pytest.mark.slow
def test_infeasible_design_problem_reports_infeasible():
    """No spring and gear in the box lift 1 N at 6 V: the status says so, the least violating start is kept."""
    p = table1()
    base = ActuatorBench(wing(5), p.actuator, p.aero, 6.0)
    prob = DesignProblem(
        base=base, lower=jnp.array([0.001, 4.0]), upper=jnp.array([0.05, 30.0]), limits=jnp.array([np.radians(60), 1.0]),
        variables=("actuator.spring.stiffness", "actuator.gear.ratio"), log_scale=(True, True),
        objective="max_lift", constraint_names=("amplitude_max", "lift_min"), method="analytic",
    )
    r = solve(prob, SolverOptions(starts=2, outer=4, inner=50), sensitivities=False)
    assert r.status == "infeasible" and not r.verified
    assert not r.constraints["lift_min"]["satisfied"]
    assert r.info["lift_mean_N"] < 0.1
