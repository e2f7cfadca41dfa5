"""Ctrl-C typed on a terminal during a cold ``flapjax vehicle`` (empty compilation cache), at 5 moments spread
over its compile and run: each time the run exits 130 within 2 s, with no crash and no summary.json.

One cold run with its output to a pipe comes first: it checks the line per stage and the compile notices, and
measures each stage's duration; the 5 moments are placed in the stages of that run (a stage is recognised on
the terminal by its name in the stage bar; MOMENTS). The runs inherit the suite's XLA flags (-O0: shorter compiles);
tests/core/test_interrupt.py covers a full-length XLA compile, a long compiled program and a C call that never
returns. Cost: about 3.5 cold runs (7 to 15 minutes on 2 shared cores)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _pty import CRASH_SIGNS, run_on_a_terminal

CONFIG = """
[waveform]
steps = 60
settle = 10
[lqr]
starts = 2
steps = 20
rounds = 2
[recovery]
wingbeats = 10
[output]
samples = 100
"""
STAGES = ("limit cycle", "Floquet multipliers", "LQR weights", "recovery", "trajectory")
# (stage, fraction of its duration in the measured run, at most this many seconds): a later run may be several
# times faster than the measured one (the machine's load), so the moments after the first stage stay early in
# their stage (each begins with a compile of 10 s or more)
MOMENTS = (("limit cycle", 0.02, 2.0), ("limit cycle", 0.4, 60.0), ("Floquet multipliers", 0.3, 3.0),
           ("LQR weights", 0.3, 3.0), ("recovery", 0.3, 2.0))
FLAPJAX = str(Path(sys.executable).with_name("flapjax"))


def _env(cache):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FLAPJAX_", "PYTEST_"))}
    env.update(JAX_PLATFORMS="cpu", FLAPJAX_CACHE_DIR=str(cache))  # an empty folder: a cold run
    return env


@pytest.mark.cli
def test_ctrl_c_on_a_terminal_during_a_cold_vehicle_run(tmp_path, capsys):
    cfg = tmp_path / "vehicle.toml"
    cfg.write_text(CONFIG)

    # the cold run to a pipe: a line per stage, a line before each compile; each stage's start
    p = subprocess.Popen([FLAPJAX, "vehicle", str(cfg), "--out", str(tmp_path / "full"), "--no-plots",
                          "--allow-failures"], env=_env(tmp_path / "cache-full"), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    t0, lines = time.monotonic(), []
    for line in p.stderr:
        lines.append((time.monotonic() - t0, line.rstrip("\n")))
    p.wait(timeout=60)
    total = time.monotonic() - t0
    err = [s for _, s in lines]
    assert p.returncode == 0 and (tmp_path / "full" / "summary.json").exists(), "\n".join(err)
    starts = {s.split(": ", 2)[2]: t for t, s in lines if s.startswith("vehicle: stage ")}
    assert [s for s in err if s.startswith("vehicle: stage ")] == [
        f"vehicle: stage {i}/5: {name}" for i, name in enumerate(STAGES, 1)], err
    first = err.index("vehicle: stage 1/5: limit cycle")
    assert any(s.startswith("vehicle: compiling ") and s.endswith(", first run only") for s in err[first:first + 3]), err
    assert err.index("vehicle: stage 2/5: Floquet multipliers") > first + 2, err  # the compiles of stage 1 said
    ends = [starts[n] for n in STAGES[1:]] + [total]
    duration = {n: e - starts[n] for n, e in zip(STAGES, ends)}
    with capsys.disabled():
        print(f"\ncold run to a pipe: {total:.1f} s; stages start at "
              + ", ".join(f"{n} {starts[n]:.1f} s" for n in STAGES))

    # Ctrl-C on a terminal at each moment, each run cold
    results = []
    for i, (stage, fraction, most) in enumerate(MOMENTS):
        seen = {}
        marker = f", {stage}".encode()  # the running stage's name in the bar: "... [00:12, limit cycle: ...]"

        def press(output, now, marker=marker, wait=min(fraction * duration[stage], most), seen=seen):
            if "t" not in seen and marker in output:
                seen["t"] = now
            return "t" in seen and now - seen["t"] >= wait

        out = tmp_path / f"run-{i}"
        r = run_on_a_terminal([FLAPJAX, "vehicle", str(cfg), "--out", str(out), "--no-plots", "--allow-failures"],
                              _env(tmp_path / f"cache-{i}"), press=press, timeout=3 * total)
        text = r["output"].decode(errors="replace")
        results.append((stage, r["pressed"], r["code"], r["to_exit"]))
        wait = min(fraction * duration[stage], most)
        with capsys.disabled():
            print(f"Ctrl-C {r['pressed'] or float('nan'):.1f} s into the run ({wait:.1f} s after {stage!r} showed on the bar): "
                  f"exit {r['code']} {r['to_exit'] or float('nan'):.2f} s later")
        assert r["pressed"] is not None, f"the stage {stage!r} never showed on the terminal:\n{text[-3000:]}"
        assert r["code"] == 130 and not r["killed"], text[-3000:]
        assert r["to_exit"] < 2.0, (r["to_exit"], text[-3000:])
        assert not any(s.decode() in text for s in CRASH_SIGNS), text[-3000:]
        assert text.count("interrupted") == 1, text[-3000:]
        assert not (out / "summary.json").exists()
    assert len(results) == 5
