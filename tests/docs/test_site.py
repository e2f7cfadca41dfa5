"""The site builds with ``mkdocs build --strict`` (no broken link or reference, every public symbol
documented, every public module with its API page), and each guide page's configuration reference
lists exactly the keys of its schema, with their units: the schema is walked here, independently of
the generator (:func:`flapjax.config.reference_markdown`)."""

import html
import os
import re
import subprocess
import sys

import pytest

from _markdown import ROOT

pytestmark = pytest.mark.docs

# guide page -> (config kind, its top-level tables documented there; None: all)
PAGES = {
    "actuator": ("sweep", None),
    "linkage": ("linkage", None),
    "hover": ("hover", None),
    "control": ("control", ("control", "optimiser", "flight", "recovery", "basin")),
    "design": ("design", ("design", "sweep")),
    "vehicle_design": ("vehicle_design", ("design", "sweep")),
}


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built in fast mode (no gallery scripts: placeholders for missing figures); not ``-q``,
    which hides the warnings that ``--strict`` turns into a failure."""
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, FLAPJAX_DOCS_FAST="1", NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-6000:]
    return out


def _leaves(schema, prefix=""):
    from flapjax.config import Field

    for k, spec in schema.items():
        if isinstance(spec, Field):
            yield prefix + k, spec
        elif isinstance(spec, list):
            yield from _leaves(spec[0], prefix + k + "[].")
        else:
            yield from _leaves(spec, prefix + k + ".")


def test_strict_build_renders_pages_api_and_math(site):
    for page in ("index", "papers", "performance", "development", "gallery/index", "api/index", "guide/actuator"):
        assert (site / f"{page}.html").is_file(), page
    api = (site / "api" / "actuator.html").read_text()
    assert 'id="flapjax.actuator.lump"' in api and 'id="flapjax.actuator.run"' in api
    guide = (site / "guide" / "actuator.html").read_text()
    assert "<math" in guide and 'class="arithmatex"' not in guide  # LaTeX became MathML at build time
    assert "http://" not in re.sub(r'(xmlns|href)="http[^"]*"', "", guide).replace("https://", "")  # nothing fetched


@pytest.mark.parametrize("page", sorted(PAGES))
def test_config_reference_matches_the_schema(site, page):
    from flapjax.config import get_kind

    kind, tables = PAGES[page]
    schema = get_kind(kind).get_schema()
    schema = {t: schema[t] for t in (tables or schema)}
    text = (site / "guide" / f"{page}.html").read_text()
    rows = dict(re.findall(r"<tr>\s*<td><code>([\w.\[\]]+)</code></td>\s*<td>(.*?)</td>", text))
    expected = {key: spec for key, spec in _leaves(schema)}
    assert set(rows) == set(expected), (set(expected) ^ set(rows))
    for key, spec in expected.items():
        unit = html.unescape(rows[key])
        assert unit.split(" → ")[0] == (spec.unit or "–"), (key, unit, spec.unit)
        if spec.si and spec.si != spec.unit:
            assert unit.endswith(f"→ {spec.si}"), (key, unit)
