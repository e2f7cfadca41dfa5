"""Fuzzing the config loaders: arbitrary TOML documents give a valid config or one clean exit-2 line.

Hypothesis builds TOML documents from a mix of real schema keys and junk, with
values of every TOML type: numbers (NaN, inf, huge, negative, zero), unit strings
(good, incompatible, unparsable), booleans, strings, arrays (empty, mixed) and
nested tables. Each document is loaded through the real CLI (``flapjax config show
FILE --command NAME``): it must exit 0, or exit 2 with exactly one stderr line
``error: FILE: KEY: PROBLEM``; any other exception fails the test. No simulation runs.
Derandomised, so CI sees the same examples every time.
"""

import contextlib
import functools
import io
import json
import math
import os
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flapjax import config as C
from flapjax.cli import main
from flapjax.config import ConfigError, Field

SCHEMAS = {name: C.get_kind(name).get_schema() for name in ("sweep", "linkage", "hover", "control", "design")}
JUNK = ["", "x", "spann", "Span", "mass ", "1", "wing", "wings", "drive", "ratio", "étude", "a.b", "L5"]
UNITS = ["47 mm", "4.7 cm", "3 kg", "0.0588 N*m/rad", "5 parsecs", "nan mm", "inf Hz", "1e400 m", "-2 mm",
         "0 m", "12", "mm", "", "abc", "3 +", "45 deg", "2 rad", "6 V", "1 A", "20 Hz", "1 s", "8.7 g", "(1"]

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
numbers = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    finite,
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 1e-320, 0.5, 1.0, 2.0, 10.0, 45.0]),
)
text = st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), max_size=12)
scalars = st.one_of(numbers, st.booleans(), st.sampled_from(UNITS), text)


@functools.lru_cache(maxsize=None)  # strategies are built once, not at every draw (most of the test's time)
def values(depth=2):
    if depth == 0:
        return scalars
    inner = values(depth - 1)
    return st.one_of(
        scalars,
        scalars,
        st.lists(st.one_of(numbers, st.sampled_from(UNITS)), max_size=5),
        st.lists(inner, max_size=3),
        st.dictionaries(st.one_of(st.sampled_from(JUNK), text), inner, max_size=3),
    )


def plausible(spec: Field):
    """Values a user would write for ``spec``: in range, with or without its unit, or a choice."""
    if spec.kind is bool:
        return st.booleans()
    if spec.kind is str:
        return st.sampled_from(spec.choices) if spec.choices else text
    if spec.kind is int:
        lo = int(spec.min) if spec.min is not None else 1
        return st.integers(min_value=lo, max_value=max(lo, min(int(spec.max or 64), 64)))
    x = st.floats(min_value=0.01, max_value=min(spec.max or 100.0, 100.0))
    with_unit = x.map(lambda v: f"{v} {spec.unit}") if spec.unit and " or " not in spec.unit else x
    one = st.one_of(x, with_unit) if spec.default is None else st.one_of(x, with_unit, st.just(spec.default))
    if spec.kind is list:
        return st.lists(one, min_size=1, max_size=5)
    return one


def mostly(usual, wild, odds=6):
    """``usual`` ``odds`` times out of ``odds + 1``, else ``wild``."""
    return st.integers(0, odds).flatmap(lambda i: usual if i else wild)


def table_for(schema, depth=2):
    """A table drawn from ``schema``'s keys (with plausible or wild values) and junk keys."""
    entries = []
    for k, spec in schema.items():
        if isinstance(spec, Field):
            entries.append((k, mostly(plausible(spec), values(1))))
        elif isinstance(spec, list):
            entries.append((k, st.lists(table_for(spec[0], depth - 1), max_size=3) if depth else values(1)))
        else:
            sub = table_for(spec, depth - 1)
            entries.append((k, mostly(sub, values(1)) if depth else values(1)))

    @st.composite
    def build(draw):
        chosen = draw(st.lists(st.sampled_from(range(len(entries))), unique=True, max_size=6))
        out = {entries[i][0]: draw(entries[i][1]) for i in chosen}
        if draw(st.integers(0, 7)) == 0:  # now and then a junk key
            out[draw(st.one_of(st.sampled_from(JUNK), text))] = draw(values(1))
        return out

    return build()


def _key(k: str) -> str:
    return json.dumps(k, ensure_ascii=False)


def to_toml(v) -> str:
    """Serialise to TOML with inline tables and arrays (keys always quoted)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(to_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {to_toml(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def document(doc: dict) -> str:
    return "".join(f"{_key(k)} = {to_toml(v)}\n" for k, v in doc.items())


TABLES = {c: table_for(schema) for c, schema in SCHEMAS.items()}
docs = st.sampled_from(sorted(SCHEMAS)).flatmap(lambda c: st.tuples(st.just(c), TABLES[c]))
pytestmark = pytest.mark.xdist_group("fuzz_config")  # COUNT is per process: the file's tests on one worker

COUNT = {"n": 0, "ok": 0}


def _check(command: str, text_: str, path: str):
    with open(path, "w", encoding="utf-8") as f:
        f.write(text_)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["config", "show", path, "--command", command, "-q"])
    lines = err.getvalue().strip().splitlines()
    COUNT["n"] += 1
    if code == 0:
        COUNT["ok"] += 1
        json.loads(out.getvalue())  # a valid resolved config
        assert not lines, lines
    else:
        assert code == 2, (code, lines)
        assert len(lines) == 1 and lines[0].startswith(f"error: {path}: "), lines


@pytest.mark.slow
@settings(max_examples=500, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(docs)
def test_fuzz_config_documents(case):
    command, doc = case
    with tempfile.TemporaryDirectory() as d:
        _check(command, document(doc), os.path.join(d, "c.toml"))


@settings(max_examples=150, deadline=None, derandomize=True, database=None)
@given(st.text(max_size=200))
def test_fuzz_raw_text(raw):
    """Arbitrary text (mostly invalid TOML) never gives a traceback."""
    with tempfile.TemporaryDirectory() as d:
        try:
            _check("hover", raw, os.path.join(d, "c.toml"))
        except UnicodeEncodeError:  # lone surrogates cannot be written as UTF-8 at all
            pass


@pytest.mark.slow
def test_fuzz_ran_enough_examples():
    """Runs after the fuzz tests above (file order): at least 500 documents went through the CLI."""
    if COUNT["n"] == 0:
        pytest.skip("counts the examples of the fuzz tests above; run the whole file")
    assert COUNT["n"] >= 500 + 100, COUNT
    print(f"fuzz: {COUNT['n']} documents, {COUNT['ok']} valid")


def test_loader_errors_are_config_errors(tmp_path):
    """A few hand-picked documents straight through the loaders (no CLI)."""
    from flapjax.actuator import load_problem

    p = tmp_path / "c.toml"
    for t in ["wings = 3\n", 'wings = [1]\n', "drive = []\n", 'frequency = {start = nan}\n', "[simulation]\nharmonics = 1e3\n"]:
        p.write_text(t)
        try:
            load_problem(p)
        except ConfigError:
            pass
