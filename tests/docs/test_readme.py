"""The README's "Python API" code blocks run as written (each in a fresh namespace, in order)."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def _blocks():
    text = README.read_text()
    m = re.search(r"^## Python API\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert m, "README has no '## Python API' section"
    return re.findall(r"```python\n(.*?)```", m.group(1), flags=re.S)


BLOCKS = _blocks()


def test_every_subsystem_has_an_example():
    text = "\n".join(BLOCKS)
    for sub in ("actuator", "linkage", "hover", "control", "design", "optimize"):
        assert f"flapjax.{sub}" in text or f"from flapjax import {sub}" in text or f"import {sub}" in text, sub


@pytest.mark.parametrize("i", [pytest.param(i, marks=[pytest.mark.slow] if "# slow" in b.splitlines()[0] else [])
                               for i, b in enumerate(BLOCKS)])
def test_readme_python_block_runs(i, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[i], f"README.md:python-block-{i}", "exec"), {"__name__": f"readme_block_{i}"})
