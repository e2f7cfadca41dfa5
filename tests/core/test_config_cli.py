"""Config validation (one line, exit 2) and the sweep CLI end to end."""

import json
import subprocess
import sys

import numpy as np
import pytest

from flapjax.cli import main
from flapjax.actuator._config import load_problem
from flapjax.actuator._study import SUMMARY_WING_KEYS

SMALL = """
[frequency]
start = 28.0
stop = 32.0
step = 1.0
paper_step = 2.0

[simulation]
cycles = 10

[[wings]]
name = "a"
mass = 42
span = "4.7 cm"
offset = 12
chord = 8.2
r2 = 0.61
r3 = 0.67
inertia = 34045

[[wings]]
name = "b"
form = "planform"
span = 50
chord = 10
shape_p = 2.0
shape_q = 1.5
areal_density = 100
offset = 5
"""


def _write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = {
    "unknown key": ("[drive]\nampltude = 6\n", "drive.ampltude", "did you mean 'amplitude'"),
    "missing key": ('[[wings]]\nname = "x"\nmass = 1\nchord = 5\nr2 = 0.5\nr3 = 0.6\ninertia = 100\n', "wings[0].span", "missing"),
    "negative mass": ('[[wings]]\nname = "x"\nmass = -1\nspan = 40\nchord = 5\nr2 = 0.5\nr3 = 0.6\ninertia = 100\n', "wings[0].mass", "positive"),
    "zero length": ('[[wings]]\nname = "x"\nmass = 1\nspan = 0\nchord = 5\nr2 = 0.5\nr3 = 0.6\ninertia = 100\n', "wings[0].span", "positive"),
    "negative stiffness": ("[actuator.spring]\nstiffness = -0.1\n", "actuator.spring.stiffness", "positive"),
    "empty range": ("[frequency]\nstart = 40.0\nstop = 30.0\n", "frequency.stop", "empty frequency range"),
    "bad units": ('[actuator.spring]\nstiffness = "3 mm"\n', "actuator.spring.stiffness", "not compatible"),
    "wrong type": ('[simulation]\ncycles = "many"\n', "simulation.cycles", "integer"),
    "bad toml": ("[drive\n", "<root>", "invalid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_config_one_line_exit_2(tmp_path, capsys, case):
    text, key, msg = BAD[case]
    p = _write(tmp_path, text)
    code = main(["sweep", str(p), "--out", str(tmp_path / "out"), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert str(p) in err[0] and key in err[0] and msg in err[0], err[0]


@pytest.mark.cli
def test_malformed_config_subprocess_has_no_traceback(tmp_path):
    p = _write(tmp_path, "[air]\ndensity = 0\n")
    r = subprocess.run([sys.executable, "-m", "flapjax.cli", "sweep", str(p)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.strip() == f"error: {p}: air.density: must be positive, got 0 kg/m^3"


def test_units_and_inheritance(tmp_path):
    p = load_problem(_write(tmp_path, SMALL))
    assert p.names == ("a", "b")
    assert float(p.wings.span_m[0]) == pytest.approx(0.047, rel=1e-14)  # "4.7 cm"
    np.testing.assert_allclose(p.frequency_hz, [28, 29, 30, 31, 32])
    # inherited from the shipped defaults
    assert float(p.actuator.spring.stiffness_N_m_rad) == 0.00588
    assert p.amplitude == 6.0
    q = load_problem(_write(tmp_path, '[actuator.spring]\nstiffness = "5.88 mN*m/rad"\n', "d.toml"))
    assert float(q.actuator.spring.stiffness_N_m_rad) == pytest.approx(0.00588, rel=1e-12)


def test_wire_spring_from_config(tmp_path):
    text = "[actuator.spring]\nyoungs_modulus = 193\nwire_diameter = 0.3\ncoil_diameter = 2.67\nturns = 4.25\n"
    p = load_problem(_write(tmp_path, text))
    assert float(p.actuator.spring.stiffness_N_m_rad) == pytest.approx(193e9 * 0.3e-3**4 / (64 * 2.67e-3 * 4.25), rel=1e-12)
    both = text + "stiffness = 0.001\n"
    with pytest.raises(Exception, match="either stiffness or the wire geometry"):
        load_problem(_write(tmp_path, both, "e.toml"))


def test_config_show(capsys):
    assert main(["config", "show"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["actuator"]["motor"]["resistance"] == 8.8
    assert len(out["wings"]) == 10


@pytest.mark.parametrize("name,command,probe", [
    ("zhang2017.toml", "sweep", lambda c: c["actuator"]["spring"]["stiffness"] == 0.00588),
    ("linkage.toml", "linkage", lambda c: c["linkage"]["L1"] == 0.005),
    ("vejdani2022.toml", "hover", lambda c: abs(c["body"]["mass"] - 8.7e-3) < 1e-15),
    ("control.toml", "control", lambda c: c["optimiser"]["starts"] == 8 and "body" in c),
    ("design.toml", "design", lambda c: "design" in c and len(c["wings"]) == 10),
])
def test_config_show_detects_every_command(capsys, name, command, probe):
    from flapjax.config import configs_dir

    assert main(["config", "show", str(configs_dir() / name)]) == 0
    cap = capsys.readouterr()
    assert probe(json.loads(cap.out)) and f"`flapjax {command}`" in cap.err
    assert main(["config", "show", str(configs_dir() / name), "--command", command, "-q"]) == 0
    assert probe(json.loads(capsys.readouterr().out))


def test_config_show_units_and_detection(tmp_path, capsys):
    p = _write(tmp_path, '[wing]\nlength = "80 mm"\n')  # a hover table
    assert main(["config", "show", str(p), "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["wing"]["length"] == pytest.approx(0.08, rel=1e-15)
    p = _write(tmp_path, '[linkage]\nL2 = "2 cm"\n', "l.toml")
    assert main(["config", "show", str(p), "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["linkage"]["L2"] == pytest.approx(0.02, rel=1e-15)
    p = _write(tmp_path, "[linkage]\nL1 = 5\n[control]\nstate = \"full\"\n", "mix.toml")
    assert main(["config", "show", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mixes tables of the control and linkage configs" in err[0]
    assert main(["config", "show", str(p), "--command", "nope"]) == 2
    assert "--command: no config kind 'nope'" in capsys.readouterr().err


def test_help_shows_examples(capsys):
    from flapjax.cli import _load_commands

    with pytest.raises(SystemExit):
        main(["--help"])
    assert "flapjax sweep configs/zhang2017.toml" in capsys.readouterr().out
    mods = _load_commands()
    assert {"sweep", "bench", "linkage", "hover", "control", "config"} <= set(mods)
    for name, mod in mods.items():
        with pytest.raises(SystemExit):
            main([name, "--help"])
        out = capsys.readouterr().out
        assert "example:" in out and mod.EXAMPLE in out, name
        assert "--quiet" in out and "--verbose" in out, name


@pytest.mark.cli
def test_sweep_cli_end_to_end(tmp_path, capsys):
    cfg = _write(tmp_path, SMALL)
    out = tmp_path / "run"
    assert main(["sweep", str(cfg), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"flapjax_version", "config", "wings", "status_counts", "chunks", "results_sha256",
                            "status", "provenance"}
    assert summary["chunks"]["computed"] == summary["chunks"]["total"] and summary["chunks"]["reused"] == 0
    assert summary["status_counts"]["failed_elements"] == 0
    assert "sweep.csv" in (out / "README.txt").read_text()
    assert [w["name"] for w in summary["wings"]] == ["a", "b"]
    for w in summary["wings"]:
        assert tuple(w) == SUMMARY_WING_KEYS
        assert w["status"] == "ok"
        assert w["f_peak_amplitude_hz"] < w["f_natural_hz"]
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 2 * (5 + 3)
    assert lines[0].startswith("grid,wing,frequency_hz,amplitude_deg")
    for png in ["fig7d_amplitudes.png", "fig8_frequency_response.png", "fig9_characteristic.png", "fig11cd_peak_frequencies.png"]:
        assert (out / png).stat().st_size > 1000
    # a finished --out is not overwritten silently
    assert main(["sweep", str(cfg), "--out", str(out), "--no-plots"]) == 2
    assert "already holds a finished run" in capsys.readouterr().err


def test_config_show_converts_defaults_like_given_values(tmp_path, capsys):
    """Issue 12: configs/design.toml without its amplitude lines shows the default limits in rad."""
    from flapjax.config import configs_dir

    text = "\n".join(l for l in (configs_dir() / "design.toml").read_text().splitlines()
                     if not l.strip().startswith(("amplitude_min", "amplitude_max")))
    p = _write(tmp_path, text, "d.toml")
    assert main(["config", "show", str(p), "-q"]) == 0
    c = json.loads(capsys.readouterr().out)["design"]["constraints"]
    assert c["amplitude_min"] == pytest.approx(0.2617993877991494, rel=1e-15)
    assert c["amplitude_max"] == pytest.approx(1.0471975511965976, rel=1e-15)
