"""Markdown table of the malformed-config cases of tests/core/test_malformed_configs.py: case, command,
the exact one-line message and the exit code. Usage: ``python experiments/malformed_config_table.py``."""

import pathlib
import sys
import tempfile

_TESTS = pathlib.Path(__file__).resolve().parents[1] / "tests"
sys.path[:0] = [str(_TESTS / "core"), str(_TESTS)]  # the cases, and the helpers they import
import flapjax  # noqa: E402,F401  (float64 on)
from test_malformed_configs import CASES, run_case  # noqa: E402

print("| # | case | command | message (stderr) | exit code |")
print("|---|------|---------|------------------|-----------|")
for i, case in enumerate(CASES, 1):
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        path, code, lines = run_case(case, d)
        msg = " / ".join(lines).replace(str(d), "DIR").replace("|", "\\|")
    print(f"| {i} | {case[0]} | {case[1]} | `{msg}` | {code} |")
