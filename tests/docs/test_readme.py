"""The README is a front page: short, the quick start CI runs, and links that resolve."""

import re

from _markdown import DOCS, ROOT

README = ROOT / "README.md"


def _quick_start(text: str) -> str:
    m = re.search(r"^## Quick start\n+```bash\n(.*?)```", text, flags=re.S | re.M)
    assert m, "no '## Quick start' bash block"
    return m.group(1)


def test_readme_is_a_front_page_under_150_lines():
    assert len(README.read_text().splitlines()) < 150


def test_quick_start_is_what_ci_installs_and_the_home_page_says():
    qs = _quick_start(README.read_text())
    assert qs == ('python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/flapjax sweep\n'
                  ".venv/bin/python -m pytest -q\n")
    assert _quick_start((DOCS / "index.md").read_text()) == qs
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install -q -e ".[test]"' in ci and "pytest -q" in ci


def test_readme_links_resolve():
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README.read_text())
    local = [u for u in links if not re.match(r"[a-z]+://", u)]
    assert local, "the README links no docs page"
    for u in local:
        assert (ROOT / u).exists(), u
