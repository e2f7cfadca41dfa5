"""A newcomer's inputs: absurd values refused by the schema, failures headlined as what they are, design errors
whose every suggestion works, the Python co-design entry point, and result files with the user's umask.

Everything here stops at config validation, or works on stand-in results, except the two ``slow`` tests that
run the vehicle on a failing config (a 5 deg stop, a 2 V limit).
"""

import json
import os
import re
import shutil
import stat
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from flapjax import config as C
from flapjax.cli import main
from flapjax.commands._parser import COMMANDS

ROOT = Path(__file__).resolve().parents[2]
VEHICLE_TABLE = "[motor]\nresistance = 8.8\n"  # a table only the vehicle kinds have: routes a design file there


def _flapjax(*args, cwd):
    """The console script in a fresh process (what a user runs); a hang fails the test instead of the suite."""
    exe = Path(sys.executable).with_name("flapjax")
    return subprocess.run([str(exe), *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def _err(capsys) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


# ----------------------------------------------------------------------------- absurd inputs (item 2)


@pytest.mark.parametrize("kind, text, key, problem", [
    ("vehicle", "[waveform]\nsteps = 100000000\n", "waveform.steps", "must be <= 4000, got 100000000"),
    ("vehicle_design", VEHICLE_TABLE + "[waveform]\nsteps = 100000000\n", "waveform.steps", "must be <= 4000"),
    ("vehicle_design", VEHICLE_TABLE + "[design]\nsteps = 100000000\n", "design.steps", "must be <= 4000"),
    ("vehicle", "[stops]\nangle = 200\n", "stops.angle", "must be < 180 deg"),
    ("vehicle", "[stops]\nangle = 180\n", "stops.angle", "must be < 180 deg"),
    ("vehicle", '[stops]\nangle = "3.2 rad"\n', "stops.angle", "must be < 180 deg"),
    ("vehicle", "[stops]\nangle = 0\n", "stops.angle", "must be positive"),
    ("vehicle", "[recovery]\npitch = 120\n", "recovery.pitch", "must be <= 90 deg"),
    ("vehicle", "[waveform]\nsettle = 100000000\n", "waveform.settle", "must be <= 1000"),
    ("vehicle", "[recovery]\nwingbeats = 100000000\n", "recovery.wingbeats", "must be <="),
    ("vehicle", "[lqr]\nstarts = 100000000\n", "lqr.starts", "must be <="),
    ("hover", "[limit_cycle]\nsteps = 100000000\n", "limit_cycle.steps", "must be <="),
    ("control", "[optimiser]\nstarts = 100000000\n", "optimiser.starts", "must be <="),
])
def test_absurd_value_is_refused_by_the_schema(tmp_path, kind, text, key, problem):
    f = tmp_path / "absurd.toml"
    f.write_text(text)
    with pytest.raises(C.ConfigError) as e:
        C.load(kind, f)
    assert e.value.key == key and problem in e.value.problem, str(e.value)


@pytest.mark.parametrize("angle", [5, 179.9, "3.14 rad"])
def test_stop_angles_inside_the_open_interval_load(tmp_path, angle):
    f = tmp_path / "ok.toml"
    f.write_text(f"[stops]\nangle = {json.dumps(angle)}\n")
    got = C.load("vehicle", f).values["stops"]["angle"]
    want = 3.14 if isinstance(angle, str) else np.radians(angle)
    assert got == pytest.approx(want, rel=1e-12)


@pytest.mark.cli
@pytest.mark.parametrize("command, text", [
    ("vehicle", "[waveform]\nsteps = 100000000\n"),
    ("design", VEHICLE_TABLE + "[waveform]\nsteps = 100000000\n"),
])
def test_huge_step_count_exits_2_at_once(tmp_path, command, text):
    """The case that used to hang: one line, exit 2, and no --out folder left behind."""
    f = tmp_path / "steps.toml"
    f.write_text(text)
    r = _flapjax(command, str(f), "--out", str(tmp_path / "out"), cwd=ROOT)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0] == f"error: {f}: waveform.steps: must be <= 4000, got 100000000"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("start, stop, step", [(20.0, 45.0, 1e-7), (20.0, 45.0, 0.00025), (1.0, 1000.0, 0.001),
                                             (30.0, 30.5, 1e-9)])
def test_a_frequency_grid_too_fine_to_finish_is_refused_and_its_advice_works(tmp_path, start, stop, step):
    f = tmp_path / "fine.toml"
    f.write_text(f"[frequency]\nstart = {start}\nstop = {stop}\nstep = {step!r}\n")
    with pytest.raises(C.ConfigError) as e:
        C.load("sweep", f)
    assert e.value.key == "frequency.step" and "at most 100000" in e.value.problem, str(e.value)
    least = float(re.search(r"a step of at least ([0-9.e+-]+) Hz", e.value.problem).group(1))
    f.write_text(f"[frequency]\nstart = {start}\nstop = {stop}\nstep = {least!r}\npaper_step = {stop - start}\n")
    assert C.load("sweep", f).values["frequency"]["step"] == least  # the advice followed resolves


# ----------------------------------------------------------------------------- statuses and headlines (items 2, 3)


def _cycle(status, **kw):
    """A stand-in :class:`~flapjax.vehicle.VehicleLimitCycle` with the fields the verdict and headline read."""
    nan = float("nan")
    base = dict(status=int(status), iterations=7, periodicity_residual=nan, voltage_needed_V=nan, voltage_max_V=8.0,
                frequency_hz=18.0, stroke_amplitude_deg=np.array([nan, nan]),
                power={"electrical": np.array([nan, nan])})
    base.update(kw)
    return types.SimpleNamespace(**base)


def _values(**over):
    v = C.load("vehicle").values
    for table, entries in over.items():
        v[table].update(entries)
    return v


def test_failed_limit_cycle_names_its_cause_not_nan():
    from flapjax.status import Status
    from flapjax.vehicle._study import _headline, verdict

    lc = _cycle(Status.MAX_STEPS)
    status, cause = verdict(lc, None, [], _values(stops={"angle": np.radians(5.0)}))
    line = _headline("direct", status, cause, lc, None, [], 40)
    assert status == "max_steps" and "ODE solver failed" in cause and "+-5 deg" in cause, cause
    assert line.startswith("vehicle (direct): max_steps: no limit cycle") and "nan" not in line.lower(), line
    status, cause = verdict(_cycle(Status.NOT_CONVERGED, periodicity_residual=3e-4), None, [], _values())
    assert status == "not_converged" and "3.0e-04 > 1e-9" in cause, cause


def _recovery(name, beats, status):
    return dict(perturbation=name, wingbeats_to_1pct=beats, status=status)


def test_cannot_hover_says_what_it_needs_and_no_recovery_is_ok():
    from flapjax.status import Status
    from flapjax.vehicle._study import _headline, verdict

    lc = _cycle(Status.CANNOT_HOVER, voltage_needed_V=5.9131, voltage_max_V=2.0, periodicity_residual=3e-15,
                stroke_amplitude_deg=np.array([74.0, 74.0]), power={"electrical": np.array([1.45, 1.45])})
    rec = [_recovery(n, None, "cannot_hover") for n in ("pitch", "roll", "altitude")]
    status, cause = verdict(lc, {"status": "ok", "spectral_radius": 0.66}, rec, _values())
    line = _headline("direct", status, cause, lc, {"status": "ok", "spectral_radius": 0.66}, rec, 40)
    assert status == "cannot_hover" and cause == "cannot hover: needs 5.91 V > 2 V limit (motor.voltage_max)"
    assert "cannot hover: needs 5.91 V > 2 V limit" in line and "None" not in line and "beats" not in line, line


def test_recoveries_in_words():
    from flapjax.status import Status, recovery_text
    from flapjax.vehicle._study import _headline, verdict

    assert recovery_text(_recovery("pitch", 12, "ok"), 40) == "12 beats to 1 %"
    assert recovery_text(_recovery("pitch", None, "not_recovered"), 40) == \
        "did not recover to 1 % in 40 beats (not_recovered)"
    lc = _cycle(Status.OK, voltage_needed_V=5.9, periodicity_residual=1e-14, stroke_amplitude_deg=np.array([74.0] * 2),
                power={"electrical": np.array([1.4, 1.4])})
    lqr = {"status": "ok", "spectral_radius": 0.66}
    rec = [_recovery("pitch", None, "saturated"), _recovery("roll", 9, "ok")]
    status, cause = verdict(lc, lqr, rec, _values())
    line = _headline("direct", status, cause, lc, lqr, rec, 40)
    assert status == "not_converged" and cause == "pitch did not recover to 1 % in 40 beats (saturated)"
    assert "None" not in line and line.endswith("pitch: did not recover to 1 % in 40 beats (saturated)"), line


def test_co_design_headline_sign_and_infeasible():
    from flapjax.design.vehicle._study import headline

    # the README's row: sequential 2.848 W, co-design 1.819 W -> (1.819 - 2.848) / 2.848 = -36.13 %
    ok = headline("ok", None, 1.819, {"objective": 2.848, "feasible": True}, 2.2, ["stroke"])
    assert "1.819 W (\u221236.1 % against the sequential design's 2.848 W" in ok, ok
    more = headline("ok", None, 3.0, {"objective": 2.5, "feasible": True}, 3.1, [])
    assert "(+20.0 % against" in more, more
    bad = headline("infeasible", "spectral_radius 0.93 > limit 0.8", 1.9, {"objective": 2.848}, 2.2, [])
    assert bad.startswith("vehicle co-design: infeasible: spectral_radius 0.93 > limit 0.8") and "%" not in bad, bad


def test_failed_linkage_and_actuator_designs_are_not_headlined_as_improvements():
    from flapjax.design._study import objective_line
    from flapjax.linkage._study import headline_line

    assert objective_line("max_lift", "N", "ok", 0.05, 0.07) == \
        "objective max_lift: 0.05 (config design) -> 0.07 N  [ok]"
    bad = objective_line("max_lift", "N", "infeasible", 0.05, 0.07)
    assert bad.startswith("objective max_lift: infeasible: no design") and "->" not in bad, bad
    assert headline_line("ok", 2.0, 1.5, 140.0) == "J_design 2 -> 1.5 (stroke 140.0000 deg, status ok)"
    bad = headline_line("infeasible", 2.0, 1.5, 120.0)
    assert bad.startswith("linkage: infeasible: no design") and "->" not in bad, bad


def _cli_vehicle(tmp_path, capsys, text):
    f = tmp_path / "v.toml"
    f.write_text("[aero]\nn_segments = 4\n[waveform]\nsteps = 100\nsettle = 20\n[recovery]\nwingbeats = 12\n" + text)
    out = tmp_path / "out"
    code = main(["vehicle", str(f), "--out", str(out)])
    printed = capsys.readouterr()
    return code, printed.out.strip().splitlines()[-1], json.loads((out / "summary.json").read_text()), out


@pytest.mark.cli
def test_five_degree_stops_fail_with_their_cause_and_no_figures(tmp_path, capsys):
    code, line, s, out = _cli_vehicle(tmp_path, capsys, "[stops]\nangle = 5\n")
    assert code == 1 and s["status"] in ("max_steps", "not_converged") and s["cause"].startswith("no limit cycle")
    assert line.startswith(f"vehicle (direct): {s['status']}: no limit cycle") and "nan" not in line.lower(), line
    assert not list(out.glob("*.png")) and not (out / "jacobians.json").exists()
    assert "frequency_hz" not in s and "last_iterate" in s  # nothing read as a result


@pytest.mark.cli
def test_two_volt_limit_cannot_hover_and_says_why(tmp_path, capsys):
    code, line, s, out = _cli_vehicle(tmp_path, capsys, "[motor]\nvoltage_max = 2\n")
    need = s["voltage_needed_V"]
    assert code == 1 and s["status"] == "cannot_hover" and need > 2.0
    assert f"cannot hover: needs {need:.2f} V > 2 V limit" in line and "None" not in line, line
    assert s["lqr"]["recovery"] and all(r["status"] == "cannot_hover" for r in s["lqr"]["recovery"])
    assert not (out / "recovery.png").exists()


# ----------------------------------------------------------------------------- design errors (item 4)


def _design_kinds():
    return [n for n, k in C.kinds().items() if k.design]


def _misspell(key: str) -> str:
    """A typo: the second and third letters swapped (or the last one doubled, for a key that short)."""
    return key[0] + key[2] + key[1] + key[3:] if len(key) > 3 and key[1] != key[2] else key + key[-1]


def _design_keys():
    for kind in ("design", "vehicle_design", "linkage"):
        for key, spec in C.get_kind(kind).get_schema()["design"].items():
            if isinstance(spec, C.Field):
                yield kind, key


def _toml(v) -> str:
    return json.dumps(v) if not isinstance(v, bool) else ("true" if v else "false")


@pytest.mark.parametrize("alone", [False, True], ids=["with_its_tables", "design_table_alone"])
@pytest.mark.parametrize("kind, key", list(_design_keys()), ids=lambda x: x)
def test_every_design_key_gets_a_did_you_mean_that_works(tmp_path, kind, key, alone):
    """A typo in any [design] key, with a table that tells the kind, or in a [design] table alone (whose kind
    is then told by the keys it holds)."""
    from flapjax.commands._runner import design_kind

    extra = "" if alone else {"vehicle_design": VEHICLE_TABLE, "linkage": "[linkage]\nL1 = 5.0\n", "design": "[air]\n"}[kind]
    spec = C.get_kind(kind).get_schema()["design"][key]
    value = _toml(spec.default if spec.default is not None else ("x" if spec.kind is str else 1.0))
    f = tmp_path / "typo.toml"
    f.write_text(f"{extra}[design]\n{_misspell(key)} = {value}\n")
    with pytest.raises(C.ConfigError) as e:
        C.load(design_kind(f), f)
    assert e.value.key == f"design.{_misspell(key)}" and e.value.problem == f"unknown key (did you mean {key!r}?)"
    f.write_text(f"{extra}[design]\n{key} = {value}\n")  # the suggestion followed: that key is no longer the error
    try:
        C.load(design_kind(f), f)
    except C.ConfigError as err:
        assert "unknown key" not in err.problem, str(err)


@pytest.mark.parametrize("extra", ["", VEHICLE_TABLE])
def test_misspelt_key_with_quick_blames_the_key(tmp_path, capsys, extra):
    f = tmp_path / "typo.toml"
    f.write_text(extra + '[design]\nobjectve = "min_power"\n')
    assert main(["design", str(f), "--quick", "--out", str(tmp_path / "out")]) == 2
    (line,) = _err(capsys)
    assert line == f"error: {f}: design.objectve: unknown key (did you mean 'objective'?)", line
    assert "linkage" not in line and "design.quick" not in line


def test_quick_on_another_design_kind_blames_the_flag_and_its_advice_works(tmp_path, capsys):
    cfg = ROOT / "configs" / "design.toml"
    assert main(["design", str(cfg), "--quick", "--out", str(tmp_path / "out")]) == 2
    (line,) = _err(capsys)
    assert line == (f"error: {cfg}: --quick: applies to vehicle co-design configs only; this is a resonant-actuator "
                    "design config: run it without --quick"), line
    from flapjax.commands._runner import design_kind

    C.load(design_kind(cfg), cfg)  # without --quick it resolves (running it is the design study)


def test_empty_design_file_suggests_files_that_work(tmp_path, capsys):
    from flapjax.commands._runner import design_kind

    f = tmp_path / "empty.toml"
    f.write_text("")
    assert main(["design", str(f), "--out", str(tmp_path / "out")]) == 2
    (line,) = _err(capsys)
    assert "--command" not in line and "empty config" in line, line
    named = re.findall(r"configs/(\w+)\.toml", line)
    assert sorted(named) == ["control", "design", "linkage", "vehicle_design"], line
    for stem in named:  # the advice followed: start from that file
        shutil.copy(ROOT / "configs" / f"{stem}.toml", f)
        kind = design_kind(f)
        assert C.load(kind, f).kind == kind


@pytest.mark.parametrize("kind, text, key, followed", [
    ("vehicle", '[drive]\nkind = "fourbar"\nfree_frequency = false\n', "drive.free_frequency", "must be true"),
    ("vehicle", "[motor]\ninductance = 1e-4\n", "motor.inductance", "use 0"),
    ("vehicle_design", VEHICLE_TABLE + "[drive]\nfree_frequency = true\n", "drive.free_frequency", "use false"),
    ("vehicle_design", VEHICLE_TABLE + '[drive]\nkind = "fourbar"\nfree_frequency = true\n[design.variables]\n'
     "frequency = [15.0, 25.0]\n", "design.variables.frequency", "remove the bound"),
    ("design", '[design]\nfrequency = "natural"\n[design.variables]\n"drive.frequency" = [20.0, 40.0]\n',
     "design.variables.drive.frequency", "set frequency = 'free'"),
])
def test_config_advice_works_when_followed(tmp_path, kind, text, key, followed):
    """Each error that gives advice, then the file with the advice followed: that error is gone."""
    fixes = {"must be true": ("free_frequency = false", "free_frequency = true"),
             "use 0": ("inductance = 1e-4", "inductance = 0.0"),
             "use false": ("free_frequency = true", "free_frequency = false"),
             "remove the bound": ("frequency = [15.0, 25.0]\n", ""),
             "set frequency = 'free'": ('frequency = "natural"', 'frequency = "free"')}
    f = tmp_path / "advice.toml"
    f.write_text(text)
    with pytest.raises(C.ConfigError) as e:
        C.load(kind, f)
    assert e.value.key == key and followed in e.value.problem, str(e.value)
    old, new = fixes[followed]
    f.write_text(text.replace(old, new))
    C.load(kind, f)


def test_config_show_suggestions_work(tmp_path, capsys):
    f = tmp_path / "empty.toml"
    f.write_text("")
    assert main(["config", "show", str(f)]) == 2
    (line,) = _err(capsys)
    names = re.search(r"pass --command ([\w|]+)$", line).group(1).split("|")
    assert sorted(names) == sorted(C.kinds())
    for name in names:  # each one that the message offers resolves the file
        assert main(["config", "show", str(f), "--command", name]) == 0, name
        capsys.readouterr()


@pytest.mark.parametrize("stem, kind", [("vehicle_design", "vehicle_design"), ("design", "design"),
                                        ("linkage", "linkage"), ("vehicle_fourbar", "vehicle")])
def test_config_show_names_a_real_command(capsys, stem, kind):
    assert main(["config", "show", str(ROOT / "configs" / f"{stem}.toml")]) == 0
    line = _err(capsys)[-1]
    assert f"resolved as a {kind} config" in line, line
    commands = re.findall(r"`flapjax (\w+)`", line)
    assert commands and all(c in COMMANDS for c in commands), line
    assert ("design" in commands) == C.get_kind(kind).design


def test_design_help_names_each_kinds_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["design", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in ("zhang2017.toml", "vehicle_direct.toml", "linkage.toml", "control.toml", "configs/design.toml"):
        assert name in text, name


def test_shipped_design_configs_are_told_apart():
    from flapjax.commands._runner import design_kind

    want = {"design": "design", "design_sweep": "design", "vehicle_design": "vehicle_design",
            "vehicle_design_fourbar": "vehicle_design", "vehicle_sweep": "vehicle_design", "linkage": "linkage",
            "control": "control"}
    assert {s: design_kind(ROOT / "configs" / f"{s}.toml") for s in want} == want


# ----------------------------------------------------------------------------- Python (item 6)


def test_design_run_dispatches_a_vehicle_config(monkeypatch):
    import flapjax.design

    seen = []

    def fake(cfg, out=None):
        seen.append((cfg.kind, cfg.file, out))
        return "study"

    fake.takes_out = True
    monkeypatch.setattr(flapjax.design, "run_vehicle_design", fake)
    assert flapjax.design.run("configs/vehicle_design.toml") == "study"
    assert flapjax.design.run({"design": {"quick": True}}, out="o") == "study"
    assert seen == [("vehicle_design", "configs/vehicle_design.toml", None), ("vehicle_design", "<dict>", "o")]


def test_design_kind_of_python_configs():
    from flapjax.design._study import design_kind

    assert design_kind(None) == design_kind({}) == design_kind("configs/design.toml") == "design"
    assert design_kind(C.load("vehicle_design")) == "vehicle_design"
    assert design_kind("configs/linkage.toml") == "linkage"
    assert design_kind({"design": {"starts": 4}}) == "design"  # keys several kinds know: the actuator's, as before
    assert design_kind({"design": {"stroke": 2.0}}) == "linkage"


# ----------------------------------------------------------------------------- file modes (item 7)


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_result_files_get_the_users_umask(tmp_path, mask):
    from flapjax.io import atomic_write
    from flapjax.study import Study

    st = Study(kind="t", title="t", summary={"x": 1.0}, config=None, tables={"sweep.csv": {"a": [1.0, 2.0]}},
               files={"jacobians.json": {"A": [[1.0]]}}, readme={"sweep.csv": "a table"})
    old = os.umask(mask)
    try:
        st.save(tmp_path / "out", plots=False)
        # a chunk, as flapjax.chunks writes it
        atomic_write(tmp_path / "out" / "chunks" / "c.npz", lambda f: np.savez(f, a=np.zeros(2)), binary=True)
    finally:
        os.umask(old)
    files = sorted(p for p in (tmp_path / "out").rglob("*") if p.is_file())
    assert [p.name for p in files] == ["README.txt", "c.npz", "jacobians.json", "summary.json", "sweep.csv"]
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask, (p.name, oct(p.stat().st_mode))
