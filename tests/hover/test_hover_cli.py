"""Hover config and CLI wiring (no solve: the solve is covered in test_hover_poincare.py)."""

import numpy as np
import pytest

import flapjax  # noqa: F401
from flapjax.cli import build_parser, main
from flapjax.config import ConfigError
from flapjax.hover import HoverParams, load_hover_config, params_from_config


def test_shipped_config_is_table_1():
    cfg = load_hover_config()
    p = params_from_config(cfg)
    assert float(p.body_mass) == pytest.approx(8.7e-3, rel=1e-12)
    np.testing.assert_allclose(p.body_inertia, [20e-6, 5e-6, 20e-6], rtol=1e-12)
    assert float(p.wing_length) == pytest.approx(0.075, rel=1e-12)
    assert float(p.wing_chord) == pytest.approx(0.030, rel=1e-12)
    assert float(p.stroke_amplitude) == pytest.approx(np.radians(70.0), rel=1e-12)
    assert float(p.air_density) == pytest.approx(1.2, rel=1e-12)
    assert p.n_segments == 10
    # the dataclass defaults agree with the shipped file
    d = HoverParams()
    for name in ("body_mass", "wing_mass", "hinge_offset", "hinge_height", "wing_pitch"):
        assert float(getattr(p, name)) == pytest.approx(float(getattr(d, name)), rel=1e-12)


def test_units_and_errors(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[wing]\nmass = "0.35 g"\nlength = "80 mm"\n')
    p = params_from_config(load_hover_config(f))
    assert float(p.wing_mass) == pytest.approx(0.35e-3) and float(p.wing_length) == pytest.approx(0.08)
    f.write_text('[wing]\nmas = 1\n')
    with pytest.raises(ConfigError, match="wing.mas: unknown key.*mass"):
        load_hover_config(f)
    f.write_text('[wing]\nlength = "3 s"\n')
    with pytest.raises(ConfigError, match="wing.length"):
        load_hover_config(f)
    f.write_text('[limit_cycle]\nobjective = "fastest"\n')
    with pytest.raises(ConfigError, match="limit_cycle.objective"):
        load_hover_config(f)
    assert main(["hover", str(f), "--out", str(tmp_path / "o")]) == 2


def test_parser_has_hover():
    args = build_parser().parse_args(["hover", "x.toml", "--out", "d"])
    assert args.config == "x.toml" and args.out == "d"
