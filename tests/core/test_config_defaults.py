"""Defaults are read exactly like given values: for every config kind, a file with every
default written out explicitly (schema defaults in their config units, under the shipped
TOML values) resolves identically to an empty config."""

import copy
import math

import pytest
import tomli_w

from flapjax import config as C


def _schema_defaults(schema):
    out = {}
    for k, spec in schema.items():
        if isinstance(spec, C.Field):
            if spec.default is not None:
                out[k] = copy.deepcopy(spec.default)
        elif isinstance(spec, dict):
            sub = _schema_defaults(spec)
            if sub:
                out[k] = sub
    return out


def _shipped(kind):
    """The shipped files of a kind as its loader merges them (with the kind's own merge rule, if any)."""
    raw = {}
    for stem in kind.defaults:
        raw = C.deep_merge(raw, C.load_toml(C.default_config_path(stem)))
    return kind.prepare(raw, {}, None) if kind.prepare is not None else raw


def _same(a, b, path=""):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0) or (math.isnan(a) and math.isnan(b)), (path, a, b)
    else:
        assert a == b, (path, a, b)


@pytest.mark.parametrize("name", sorted(C._REGISTRY))
def test_explicit_defaults_resolve_like_an_empty_config(name, tmp_path):
    kind = C.get_kind(name)
    explicit = C.deep_merge(_schema_defaults(kind.get_schema()), _shipped(kind))
    f = tmp_path / f"{name}.toml"
    f.write_text(tomli_w.dumps(explicit))
    _same(C.load(name, f).values, C.load(name).values)


def test_an_angle_default_is_converted_like_a_given_angle(tmp_path):
    field = C.Field(float, 15.0, unit="deg", si="rad")
    got = C.validate({}, {"a": field})["a"]
    assert math.isclose(got, math.radians(15.0), rel_tol=1e-15)
    assert C.validate({"a": 15.0}, {"a": field})["a"] == got
