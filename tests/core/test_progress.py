"""Stage reports (flapjax.progress.stages): a line per stage and per compile when the output is not a terminal,
a bar that names the running stage and what it compiles on a terminal, and info lines that never land on a
bar's line. The study is a stand-in (two stages, one small program) run through the real CLI."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from _pty import child_env, run_on_a_terminal

pytestmark = pytest.mark.cli  # subprocesses and terminals: the CLI lane

STAND_IN = r'''
import os, sys, time
import jax.numpy as jnp
import flapjax.cli as cli
import flapjax.hover as hover
from flapjax.compilation import program
from flapjax.progress import info, stages, working

def _map(x):
    return jnp.sin(x) * 2.0

wingbeat_map = program(_map, name="tests.core.progress_map", what="the test's wingbeat map")

def stand_in(cfg, **kwargs):
    from flapjax.study import Study
    bar = stages("hover", ("limit cycle", "Floquet multipliers"))
    wingbeat_map(jnp.zeros(3))
    with working("solving slowly"):
        time.sleep(float(os.environ.get("SLEEP", "0")))
    bar.update(1)
    info("a header line")
    wingbeat_map(jnp.zeros(4))
    bar.update(1)
    bar.close()
    return Study(kind="hover", title="stand-in", config=cfg, status="ok", summary={"x": 1.0}, headline="stand-in: ok")

hover.run = stand_in
sys.exit(cli.main())
'''


@pytest.fixture
def script(tmp_path):
    s = tmp_path / "stand_in.py"
    s.write_text(STAND_IN)
    return s


def _env(tmp_path):
    return child_env(FLAPJAX_CACHE_DIR=str(tmp_path / "cache"))


def test_a_line_per_stage_and_per_compile_when_the_output_is_a_pipe(script, tmp_path):
    def run(*extra):
        r = subprocess.run([sys.executable, str(script), "hover", "--out", str(tmp_path / "o"), "--no-plots",
                            "--overwrite", *extra], env=_env(tmp_path), capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        return r.stderr.splitlines(), r.stdout

    err, out = run()
    lines = [s for s in err if s.startswith("hover:") or s == "a header line"]
    assert lines == ["hover: stage 1/2: limit cycle",
                     "hover: compiling the test's wingbeat map, first run only",
                     "hover: solving slowly",
                     "hover: stage 2/2: Floquet multipliers",
                     "a header line",
                     "hover: compiling the test's wingbeat map, first run only"] + [lines[-1]], err
    assert re.fullmatch(r"hover: 2 stages done in \d+\.\d s", lines[-1]), lines
    assert out.startswith("stand-in: ok")
    # the second run loads both programs from the cache: stage lines only
    err, _ = run()
    assert not [s for s in err if "compiling" in s] and "hover: stage 2/2: Floquet multipliers" in err, err
    # --no-cache: every run compiles, and says so; --quiet: nothing but errors
    err, _ = run("--no-cache")
    assert "hover: compiling the test's wingbeat map (the compilation cache is off)" in err, err
    err, _ = run("--quiet")
    assert err == [], err


def test_the_bar_names_the_stage_and_an_info_line_starts_its_own_line(script, tmp_path):
    """On a terminal: the bar (shown after 2 s) names the running stage and what it is doing, advances to 1/2,
    and the info line printed while it is open starts at the beginning of a line, not on the bar's."""
    argv = [sys.executable, str(script), "hover", "--out", str(tmp_path / "o"), "--no-plots"]
    r = run_on_a_terminal(argv, dict(_env(tmp_path), SLEEP="3.2"), timeout=300)
    out = r["output"].decode(errors="replace")
    assert r["code"] == 0, out
    assert "0/2" in out and "limit cycle: solving slowly" in out, out
    assert "1/2" in out, out
    i = out.index("a header line")
    assert out[i - 1] in "\r\n", repr(out[max(i - 120, 0):i + 20])
