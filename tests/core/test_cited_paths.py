"""Every repository path that flapjax's sources and the experiment scripts cite (``tests/...``,
``experiments/...``, ``configs/...``, ``docs/...``; ``file.py::test_name`` included) exists."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]
CITED = re.compile(r"(?<![\w/.])((?:tests|experiments|configs|docs)/[\w./\-]+\w)(?:::(\w+))?")


def _citations():
    for folder in ("flapjax", "experiments"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                for m in CITED.finditer(line):
                    cited, test = m.group(1).rstrip("."), m.group(2)
                    if not any(c in cited for c in "{*"):  # templates and globs name no one file
                        yield f"{path.relative_to(ROOT)}:{lineno}", cited, test


def test_every_cited_path_exists():
    found = list(_citations())
    assert len(found) >= 5  # the pattern does find the citations (e.g. the experiment scripts' own paths)
    missing = [f"{where}: {cited}" for where, cited, _ in found if not (ROOT / cited).exists()]
    assert not missing, "cited paths that do not exist:\n" + "\n".join(missing)


def test_every_cited_test_exists():
    bad = [f"{where}: {cited}::{test}" for where, cited, test in _citations()
           if test and (ROOT / cited).is_file() and not re.search(rf"^\s*def {test}\(", (ROOT / cited).read_text(), re.M)]
    assert not bad, "cited tests that do not exist:\n" + "\n".join(bad)
