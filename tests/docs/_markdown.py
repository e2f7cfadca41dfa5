"""Read the docs' markdown: the Python examples and the Output block that follows each."""

from __future__ import annotations

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
# the pages whose ```python blocks are examples (the gallery's blocks are its scripts, run by docs/build.py)
EXAMPLE_PAGES = sorted(DOCS.glob("guide/*.md")) + [DOCS / "development.md"]

_FENCE = re.compile(r"^```(\w*)([^\n]*)\n(.*?)^```[ \t]*$", re.S | re.M)
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def examples(page: pathlib.Path) -> list[tuple[str, str | None]]:
    """``(code, expected output or None)`` of each ```python block of a page, in order.

    The expected output is a ```text block titled "Output" that follows the example with only
    blank lines between them.
    """
    text = page.read_text()
    fences = list(_FENCE.finditer(text))
    out = []
    for i, m in enumerate(fences):
        if m.group(1) != "python":
            continue
        expected = None
        nxt = fences[i + 1] if i + 1 < len(fences) else None
        if (nxt is not None and nxt.group(1) == "text" and 'title="Output"' in nxt.group(2)
                and not text[m.end():nxt.start()].strip()):
            expected = nxt.group(3)
        out.append((m.group(3), expected))
    return out


def same_output(expected: str, got: str) -> str | None:
    """``None`` if ``got`` prints what ``expected`` shows, else why not.

    Text between numbers must match exactly (whitespace-normalised); each number must agree to
    the digits shown: within 2 units of its last shown decimal, or 1e-9 relative.
    """
    e_lines = [ln.split() for ln in expected.strip().splitlines()]
    g_lines = [ln.split() for ln in got.strip().splitlines()]
    if len(e_lines) != len(g_lines):
        return f"{len(g_lines)} lines printed, {len(e_lines)} documented"
    for e_words, g_words in zip(e_lines, g_lines):
        e, g = " ".join(e_words), " ".join(g_words)
        e_text, g_text = _NUMBER.split(e), _NUMBER.split(g)
        e_nums, g_nums = _NUMBER.findall(e), _NUMBER.findall(g)
        if e_text != g_text or len(e_nums) != len(g_nums):
            return f"printed {g!r}, documented {e!r}"
        for a, b in zip(e_nums, g_nums):
            decimals = len(a.split(".")[1].split("e")[0].split("E")[0]) if "." in a else 0
            tol = max(2 * 10.0 ** -decimals if "." in a or "e" in a.lower() else 0.0, 1e-9 * abs(float(a)))
            if abs(float(a) - float(b)) > tol:
                return f"printed {b} where the docs show {a} (line {g!r})"
    return None
