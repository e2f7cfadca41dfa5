"""`flapjax sweep` through the generic runner, the Python API `flapjax.actuator.run`, and the
defaults of the "sweep" config kind."""

import json

import numpy as np
import pytest

from flapjax import config as C
from flapjax.actuator import SUMMARY_WING_KEYS, load_problem, run
from flapjax.cli import main
from flapjax.compilation import timings
from cli_helpers import snapshot

WING_A = """
[[wings]]
name = "a"
mass = 42
span = 47.0
offset = 12
chord = 8.2
r2 = 0.61
r3 = 0.67
inertia = 34045
"""

# one Table I wing (#1) on a coarse grid around its resonance: 11 + 3 points
SMALL = """
[frequency]
start = 30.0
stop = 40.0
step = 1.0
paper_step = 5.0
""" + WING_A

FIGS = ("fig7d_amplitudes.png", "fig8_frequency_response.png", "fig9_characteristic.png", "fig11cd_peak_frequencies.png")


@pytest.mark.cli
def test_sweep_cli_happy_path_refuses_a_finished_out_and_overwrites(tmp_path, capsys):
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "run"
    assert main(["sweep", str(cfg), "--out", str(out), "--chunk-size", "8"]) == 0
    printed = capsys.readouterr().out
    assert "f_peak" in printed and "-> " + str(out) in printed
    s = json.loads((out / "summary.json").read_text())
    assert {"flapjax_version", "config", "wings", "status_counts", "chunks", "results_sha256", "status", "provenance"} <= set(s)
    assert s["status"] == "ok" and s["status_counts"]["failed_elements"] == 0
    assert s["chunks"] == {"total": 2, "computed": 2, "reused": 0, "chunk_size": 8, "points": 14}
    (w,) = s["wings"]
    assert tuple(w) == SUMMARY_WING_KEYS and w["name"] == "a" and w["status"] == "ok"
    # Table I, wing 1: f_n = 35.98 Hz (the paper's value, an external reference); the amplitude
    # peak lies below f_n and the velocity maximum at it (Sec. IV-E)
    assert w["f_natural_hz"] == pytest.approx(35.98, abs=0.01)
    assert w["f_peak_amplitude_hz"] < w["f_natural_hz"]
    assert abs(w["f_max_velocity_hz"] / w["f_natural_hz"] - 1) < 0.005
    assert s["config"]["resolved"]["aero"]["angle_of_attack"] == 45.0
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 14 and lines[0].startswith("grid,wing,frequency_hz,amplitude_deg")
    for f in FIGS:
        assert (out / f).stat().st_size > 1000
    assert "sweep.csv" in (out / "README.txt").read_text()

    # a second run into the finished --out: exit 2, one line, no file changed
    before = snapshot(out)
    assert main(["sweep", str(cfg), "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already holds a finished run" in err[0]
    assert snapshot(out) == before

    # --overwrite replaces the run (recomputed from scratch: its saved chunks are dropped)
    assert main(["sweep", str(cfg), "--out", str(out), "--chunk-size", "8", "--no-plots", "--overwrite", "-q"]) == 0
    s2 = json.loads((out / "summary.json").read_text())
    assert s2["wings"] == s["wings"] and s2["results_sha256"] == s["results_sha256"]
    assert s2["chunks"]["computed"] == s2["chunks"]["total"]
    assert s2["provenance"]["timestamp"] != s["provenance"]["timestamp"]
    assert (out / "sweep.csv").stat().st_mtime_ns > before["sweep.csv"][0]


def test_finished_out_is_refused_before_any_work(tmp_path, capsys):
    """Fast lane: a finished --out (summary.json present) exits 2 at once and changes no file."""
    
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "done"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / "sweep.csv").write_text("x\n")
    before = snapshot(out)
    with timings() as log:  # refused before anything is compiled or run
        assert main(["sweep", str(cfg), "--out", str(out)]) == 2
    assert log == []
    assert "already holds a finished run" in capsys.readouterr().err
    assert snapshot(out) == before


def test_bad_chunk_size_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--chunk-size", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--chunk-size: must be a positive integer" in err[0]


@pytest.mark.cli
def test_python_api_takes_a_dict_a_path_or_a_config(tmp_path):
    import tomllib

    raw = tomllib.loads(SMALL)
    study = run(raw)
    assert study.kind == "sweep" and study.ok
    assert set(study.tables) == {"sweep.csv"} and set(study.figures) == set(FIGS)
    row = study.data["wings"][0]
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    again = run(C.load("sweep", p))
    assert again.data["wings"] == study.data["wings"]
    assert again.summary["results_sha256"] == study.summary["results_sha256"]
    assert row["f_natural_hz"] == pytest.approx(35.98, abs=0.01)
    out = study.save(tmp_path / "saved", plots=False)
    assert json.loads((out / "summary.json").read_text())["wings"] == study.data["wings"]


# every default of the "sweep" kind, written out by hand in its config unit (deg, Hz, V, kg*m^2, ...)
ALL_DEFAULTS = """
[meta]
name = "custom"
description = ""
inherit = false

[air]
density = 1.225

[aero]
angle_of_attack = 45.0

[drive]
kind = "voltage"
amplitude = 6.0

[actuator.motor]
resistance = 8.8
torque_constant = 1.09e-3
inertia = 9.5e-10
damping = 9.74e-9

[actuator.gear]
ratio = 10.0
inertia = 5e-9
efficiency = 0.8

[actuator.spring]
stiffness = 0.00588

[frequency]
start = 20.0
stop = 45.0
step = 0.1
paper_step = 1.0

[simulation]
method = "harmonic"
harmonics = 10
quadrature = 24
model = "nonlinear"
cycles = 16
steps_per_cycle = 256
samples_per_cycle = 256
settle_tol = 1e-6
initial = "analytic"
stepping = "fixed"
rtol = 1e-10
atol = 1e-10
max_steps = 100000

[[wings]]
name = "a"
form = "table"
mass = 42
span = 47.0
offset = 12
chord = 8.2
r2 = 0.61
r3 = 0.67
inertia = 34045
"""

# the same with only what has no default: the wings (required) and K_s (no default with meta.inherit = false)
MINIMAL = '[meta]\ninherit = false\n\n[actuator.spring]\nstiffness = 0.00588\n' + WING_A


def test_explicit_defaults_resolve_like_an_empty_config(tmp_path):
    full, minimal = tmp_path / "full.toml", tmp_path / "minimal.toml"
    full.write_text(ALL_DEFAULTS)
    minimal.write_text(MINIMAL)
    a, b = C.load("sweep", full).values, C.load("sweep", minimal).values
    assert a == b
    # converted like given values: the angle stays in its config unit (deg: Aero reads degrees),
    # the wing's mm / mg*mm^2 are SI, the fine grid is 251 points
    assert a["aero"]["angle_of_attack"] == 45.0 and a["meta"]["inherit"] is False
    assert a["wings"][0]["span"] == pytest.approx(0.047, rel=1e-14)
    assert a["wings"][0]["inertia"] == pytest.approx(34045e-12, rel=1e-14)
    assert len(load_problem(full).frequency_hz) == 251


def test_inheriting_config_matches_the_shipped_file_written_out(tmp_path):
    """An empty file (inherits configs/zhang2017.toml) resolves like the shipped file given in full,
    and like no file at all; the Table I f_n of all ten wings come out of it."""
    from zd_fixtures import TABLE1_FN_HZ

    empty = tmp_path / "empty.toml"
    empty.write_text("")
    shipped = C.default_config_path("zhang2017")
    copy = tmp_path / "copy.toml"
    copy.write_text(shipped.read_text())
    base = C.load("sweep").values
    assert C.load("sweep", empty).values == base == C.load("sweep", copy).values
    assert C.detect_kind(C.load_toml(copy), copy) == "sweep"
    p = load_problem(empty)
    from flapjax.actuator import natural_frequency

    import jax

    fn = np.asarray(jax.vmap(natural_frequency)(p.systems())) / (2 * np.pi)
    np.testing.assert_allclose(fn, TABLE1_FN_HZ, atol=0.011)


def test_wire_spring_replaces_the_inherited_stiffness(tmp_path):
    f = tmp_path / "wire.toml"
    f.write_text("[actuator.spring]\nyoungs_modulus = 193\nwire_diameter = 0.3\ncoil_diameter = 2.67\nturns = 4.25\n")
    v = C.load("sweep", f).values["actuator"]["spring"]
    assert v["stiffness"] == pytest.approx(193e9 * 0.3e-3**4 / (64 * 2.67e-3 * 4.25), rel=1e-12)
    assert v["youngs_modulus"] == 193e9
