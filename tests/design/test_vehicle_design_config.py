"""Vehicle co-design config (issue 14): the shipped file resolves in SI, and its user errors are one line with
exit code 2 before anything is computed. The co-design's numerical checks (hover at the optimum, constraints,
power against the sequential design, gradients against central differences) take ~10 min and run in
``experiments/vehicle_codesign_checks.py``."""

import pytest

from flapjax import design
from flapjax.cli import main


def test_shipped_config_resolves_in_si():
    c = design.load_vehicle_design_config().values
    d = c["design"]
    assert c["drive"]["kind"] == "direct" and d["objective"] == "min_power"
    assert d["variables"]["wing_span"] == pytest.approx([0.065, 0.085], rel=1e-12)  # mm -> m
    assert d["variables"]["frequency"] is None and d["constraints"]["stroke_max"] is None  # defaults: given, stops


@pytest.mark.parametrize("text, key", [
    ("[design.variables]\ngear_ratio = [13.0, 8.0]\n", "design.variables.gear_ratio"),
    ('[drive]\nkind = "fourbar"\nfree_frequency = true\n[design]\nquick = true\n', "drive.kind"),
    ("[design]\nstarts = 0\n", "design.starts"),
])
def test_user_errors_are_one_line(tmp_path, capsys, text, key):
    f = tmp_path / "bad.toml"
    f.write_text("[gear]\nratio = 10.0\n" + text)  # a vehicle table: the vehicle_design kind
    assert main(["design", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and "bad.toml" in err[0] and "parameter path" not in err[0], err
    assert not (tmp_path / "out" / "summary.json").exists()
