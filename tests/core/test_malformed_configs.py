"""Malformed configs across the commands: each gives exactly one line ``error: FILE: KEY: PROBLEM`` and exit 2.

Every case runs the real CLI entry point (in-process; two also as a subprocess to
show that no traceback is printed). ``CASES`` is also used to build the table of
messages in the docs: (name, command, TOML text, extra CLI args, dotted key, message).
"""

import subprocess
import sys

import pytest

from flapjax.cli import main

WING = 'name = "x"\nmass = 1\nspan = 40\nchord = 5\nr2 = 0.5\nr3 = 0.6\ninertia = 100\n'
# (name, command, toml, extra args, key expected in the line, text expected in the line)
CASES = [
    ("unknown key (did you mean)", "sweep", "[drive]\nampltude = 6\n", [], "drive.ampltude", "did you mean 'amplitude'"),
    ("unknown table (did you mean)", "sweep", "[frequncy]\nstart = 20\n", [], "frequncy", "did you mean 'frequency'"),
    ("missing required key", "sweep", "[[wings]]\n" + WING.replace("span = 40\n", ""), [], "wings[0].span", "missing"),
    ("missing wing name", "sweep", "[[wings]]\n" + WING.replace('name = "x"\n', ""), [], "wings[0].name", "missing required key"),
    ("wrong type (string for int)", "sweep", '[simulation]\ncycles = "many"\n', [], "simulation.cycles", "expected an integer"),
    ("wrong type (bool for number)", "sweep", "[air]\ndensity = true\n", [], "air.density", "expected a number, got boolean"),
    ("out of range", "sweep", "[aero]\nangle_of_attack = 120\n", [], "aero.angle_of_attack", "must be <= 90 deg"),
    ("negative mass", "sweep", "[[wings]]\n" + WING.replace("mass = 1", "mass = -1"), [], "wings[0].mass", "must be positive"),
    ("zero-length wing", "sweep", "[[wings]]\n" + WING.replace("span = 40", "span = 0"), [], "wings[0].span", "must be positive"),
    ("unparsable unit string", "sweep", '[actuator.spring]\nstiffness = "0.3 blargs"\n', [], "actuator.spring.stiffness", "cannot parse"),
    ("incompatible unit", "sweep", "[[wings]]\n" + WING.replace("span = 40", 'span = "3 kg"'), [], "wings[0].span", "not compatible"),
    ("NaN value", "sweep", "[air]\ndensity = nan\n", [], "air.density", "must be finite"),
    ("invalid TOML syntax", "sweep", "[drive\namplitude = 6\n", [], "<root>", "invalid TOML"),
    ("empty frequency range", "sweep", "[frequency]\nstart = 40.0\nstop = 30.0\n", [], "frequency.stop", "empty frequency range"),
    ("step wider than range", "sweep", "[frequency]\nstart = 30.0\nstop = 31.0\nstep = 5.0\n", [], "frequency.step", "larger than the range"),
    ("non-table where a table is expected", "sweep", "air = 5\n", [], "air", "expected a table"),
    ("wings not an array of tables", "sweep", 'wings = "all"\n', [], "wings", "expected a non-empty array of tables"),
    ("duplicate wing names", "sweep", "[[wings]]\n" + WING + "[[wings]]\n" + WING, [], "wings", "must be unique"),
    ("spring over-specified", "sweep", "[actuator.spring]\nstiffness = 0.005\nturns = 4\n", [], "actuator.spring", "not both"),
    ("invalid choice", "sweep", '[drive]\nkind = "pressure"\n', [], "drive.kind", "must be one of"),
    ("unit not matching the drive kind", "sweep", '[drive]\nkind = "current"\namplitude = "3 V"\n', [], "drive.amplitude",
     "not compatible with A"),
    ("bad --chunk-size", "sweep", "", ["--chunk-size", "0"], "--chunk-size", "must be a positive integer"),
    ("file not found", "sweep", None, [], "<root>", "file not found"),
    ("unknown key (did you mean)", "linkage", "[linkage]\ngear_ration = 2\n", [], "linkage.gear_ration", "did you mean 'gear_ratio'"),
    ("linkage cannot assemble", "linkage", "[linkage]\nL2 = 8.0\nL3 = 6.0\n", [], "linkage", "cannot assemble"),
    ("Grashof violation (crank not shortest)", "linkage", "[linkage]\nL1 = 25.0\n", [], "linkage", "not a Grashof crank-rocker"),
    ("array length wrong", "linkage", "[inverse]\nsegments = [0.5, 0.5]\n", [], "inverse.segments", "needs four time fractions"),
    ("inconsistent bounds", "linkage", "[design]\nratio_min = 3.0\nratio_max = 2.0\n", [], "design.ratio_max", "must exceed design.ratio_min"),
    ("incompatible unit", "linkage", '[linkage]\nL1 = "5 s"\n', [], "linkage.L1", "not compatible"),
    ("unreachable stroke", "linkage", "[linkage]\ngear_ratio = 1.0\n[design]\nstroke = 170\n", [], "design.stroke", "unreachable"),
    ("array length wrong", "hover", "[body]\ninertia = [1e-5, 2e-5]\n", [], "body.inertia", "expected 3 values"),
    ("zero-length wing", "hover", "[wing]\nlength = 0\n", [], "wing.length", "must be positive"),
    ("invalid choice", "hover", '[limit_cycle]\nobjective = "fastest"\n', [], "limit_cycle.objective", "must be one of"),
    ("non-table where a table is expected", "hover", "body = 3\n", [], "body", "expected a table"),
    ("empty bounds", "hover", "[limit_cycle]\nfraction_bounds = [0.6, 0.4]\n", [], "limit_cycle.fraction_bounds", "low < high"),
    ("out of range (with units)", "hover", '[wing]\nstroke_amplitude = "100 deg"\n', [], "wing.stroke_amplitude", "must be <= 1.5708 rad"),
    ("incompatible unit", "hover", '[wing]\nlength = "3 s"\n', [], "wing.length", "not compatible"),
    ("out of range", "control", "[optimiser]\nstarts = 0\n", [], "optimiser.starts", "must be positive"),
    ("invalid choice", "control", '[control]\nstate = "partial"\n', [], "control.state", "must be one of"),
    ("out of range", "control", "[recovery]\nsegment_max = 0.5\n", [], "recovery.segment_max", "must be >= 1"),
    ("unknown table (did you mean)", "control", "[controll]\nstate = \"full\"\n", [], "controll", "did you mean 'control'"),
    ("missing limit-cycle file", "control", '[control]\nlimit_cycle_file = "/nonexistent/jacobians.json"\n', [],
     "control.limit_cycle_file", "no such file"),
    ("array length wrong (hover table in a control config)", "control", "[body]\ninertia = [1e-5]\n", [],
     "body.inertia", "expected 3 values"),
    ("empty config file", "config", "", [], "<root>", "cannot tell which command"),
]
IDS = [f"{c[1]}-{c[0]}" for c in CASES]


def run_case(case, folder):
    """Run one case through ``flapjax.cli.main``; (file, exit code, stderr lines)."""
    import contextlib
    import io

    name, command, text, extra, _, _ = case
    path = folder / "bad.toml"
    if text is not None:
        path.write_text(text)
    else:
        path = folder / "missing.toml"
    argv = ["config", "show", str(path)] if command == "config" else [command, str(path), "--out", str(folder / "out")]
    if command == "sweep":
        argv.append("--no-plots")
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv + extra)
    return path, code, err.getvalue().strip().splitlines()


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_malformed_config(tmp_path, case):
    path, code, lines = run_case(case, tmp_path)
    key, msg = case[4], case[5]
    assert code == 2
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"error: {path}: {key}: "), lines[0]
    assert msg in lines[0], lines[0]
    assert not (tmp_path / "out" / "summary.json").exists()


def test_enough_cases_across_the_commands():
    commands = [c[1] for c in CASES]
    assert len(CASES) >= 24
    assert all(commands.count(c) >= 4 for c in ("sweep", "linkage", "hover", "control"))


@pytest.mark.cli
@pytest.mark.parametrize("argv_text", [
    (["sweep"], "[[wings]]\n" + WING.replace("span = 40", 'span = "3 kg"'), "wings[0].span: units of '3 kg' are not compatible with mm"),
    (["hover"], "[wing]\nlength = 0\n", "wing.length: must be positive, got 0 m"),
], ids=["sweep", "hover"])
def test_subprocess_prints_one_line_and_no_traceback(tmp_path, argv_text):
    argv, text, tail = argv_text
    p = tmp_path / "bad.toml"
    p.write_text(text)
    r = subprocess.run([sys.executable, "-m", "flapjax.cli", *argv, str(p), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == f"error: {p}: {tail}"
