"""Resumable chunked runs: flapjax.chunks on its own, and `flapjax sweep` killed mid-run and resumed."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flapjax.chunks import chunk_path, run_chunked
from flapjax.cli import main
from flapjax.config import ConfigError


def _compute(calls):
    def f(start, stop):
        calls.append((start, stop))
        x = np.arange(start, stop, dtype=np.float64)
        return {"x": x, "sq": x**2, "status": np.array(["ok" if i % 3 else "not_converged" for i in range(start, stop)])}

    return f


def test_run_chunked_saves_and_reuses(tmp_path):
    calls = []
    r = run_chunked(tmp_path, 10, 3, _compute(calls), key="k1", progress=False)
    assert (r.total, r.computed, r.reused) == (4, 4, 0)
    assert calls == [(0, 3), (3, 6), (6, 9), (9, 10)]
    np.testing.assert_array_equal(r.arrays["sq"], np.arange(10.0) ** 2)
    assert list(r.arrays["status"][:4]) == ["not_converged", "ok", "ok", "not_converged"]
    assert json.loads((tmp_path / "manifest.json").read_text())["key"] == "k1"
    # lose one chunk, leave a half-written temp file and a corrupt chunk: only those two are recomputed
    chunk_path(tmp_path, 1).unlink()
    (tmp_path / ".chunk-00001.npz.abc.tmp").write_bytes(b"partial")
    chunk_path(tmp_path, 2).write_bytes(b"garbage")
    calls.clear()
    r2 = run_chunked(tmp_path, 10, 3, _compute(calls), key="k1", progress=False)
    assert (r2.computed, r2.reused) == (2, 2) and calls == [(3, 6), (6, 9)]
    assert not list(tmp_path.glob(".chunk-*.tmp"))
    for k in r.arrays:
        np.testing.assert_array_equal(r.arrays[k], r2.arrays[k])


def test_run_chunked_refuses_another_run(tmp_path):
    run_chunked(tmp_path, 4, 2, _compute([]), key="a", progress=False)
    for kw in ({"key": "b"}, {"key": "a", "n": 5}, {"key": "a", "size": 3}):
        with pytest.raises(ConfigError, match="holds chunks of a different run"):
            run_chunked(tmp_path, kw.get("n", 4), kw.get("size", 2), _compute([]), key=kw["key"], progress=False)


def test_run_chunked_in_memory_and_empty():
    r = run_chunked(None, 5, 2, _compute([]), key="m", progress=False)
    assert (r.total, r.computed, r.reused) == (3, 3, 0) and r.arrays["x"].tolist() == [0, 1, 2, 3, 4]
    e = run_chunked(None, 0, 2, _compute([]), key="m", progress=False)
    assert (e.total, e.arrays) == (0, {})


# one wing, 170 points (161 fine + 9 paper) in 22 chunks of 8
CONFIG = """
[frequency]
start = 28.0
stop = 36.0
step = 0.05
paper_step = 1.0

[[wings]]
name = "a"
mass = 42
span = 47
offset = 12
chord = 8.2
r2 = 0.61
r3 = 0.67
inertia = 34045
"""
CHUNK = 8
TOTAL = -(-170 // CHUNK)


def _cmd(cfg, out):
    return [sys.executable, "-m", "flapjax.cli", "sweep", str(cfg), "--out", str(out), "--chunk-size", str(CHUNK), "--no-plots"]


def _n_chunks(out):
    return len(list((out / "chunks").glob("chunk-*.npz")))


def _start_and_stop(cfg, out, sig):
    """Start a sweep, send ``sig`` once about half of its chunks are on disk; (returncode, stderr, chunks)."""
    proc = subprocess.Popen(_cmd(cfg, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while _n_chunks(out) < TOTAL // 2:
        assert proc.poll() is None, "the sweep ended before it was interrupted"
        assert time.monotonic() - t0 < 120
        time.sleep(0.002)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, _n_chunks(out)


def _numbers(out):
    s = json.loads((out / "summary.json").read_text())
    return s["wings"], s["status_counts"], s["results_sha256"], s["chunks"]


@pytest.mark.cli
def test_sweep_killed_and_resumed_matches_a_clean_run(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    clean = tmp_path / "clean"
    assert main(["sweep", str(cfg), "--out", str(clean), "--chunk-size", str(CHUNK), "--no-plots"]) == 0
    wings0, counts0, sha0, ch0 = _numbers(clean)
    assert ch0 == {"total": TOTAL, "computed": TOTAL, "reused": 0, "chunk_size": CHUNK, "points": 170}

    # SIGKILL at about 50 %: nothing is written but the finished chunks
    killed = tmp_path / "killed"
    rc, _, done = _start_and_stop(cfg, killed, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert 0 < done < TOTAL and not (killed / "summary.json").exists()
    r = subprocess.run(_cmd(cfg, killed), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    wings1, counts1, sha1, ch1 = _numbers(killed)
    with capsys.disabled():
        print(f"\nSIGKILL after {done}/{TOTAL} chunks on disk; resumed run: {ch1}")
    assert (ch1["total"], ch1["reused"], ch1["computed"]) == (TOTAL, done, TOTAL - done)
    assert f"{TOTAL} total, {TOTAL - done} computed, {done} reused" in r.stderr
    assert sha1 == sha0 and wings1 == wings0 and counts1 == counts0
    assert (killed / "sweep.csv").read_bytes() == (clean / "sweep.csv").read_bytes()

    # SIGTERM behaves like Ctrl-C: exit 130, one message, no traceback, chunks kept; then resume in-process
    termed = tmp_path / "termed"
    rc, err, done = _start_and_stop(cfg, termed, signal.SIGTERM)
    assert rc == 130 and "Traceback" not in err and "interrupted" in err, err
    assert 0 < done < TOTAL and not (termed / "summary.json").exists()
    capsys.readouterr()
    assert main(["sweep", str(cfg), "--out", str(termed), "--chunk-size", str(CHUNK), "--no-plots"]) == 0
    wings2, _, sha2, ch2 = _numbers(termed)
    with capsys.disabled():
        print(f"SIGTERM (exit {rc}) after {done}/{TOTAL} chunks on disk; resumed run: {ch2}")
    assert (ch2["reused"], ch2["computed"]) == (done, TOTAL - done)
    assert sha2 == sha0 and wings2 == wings0

    # a finished --out is not overwritten silently, nor are chunks of another config reused
    assert main(["sweep", str(cfg), "--out", str(termed), "--chunk-size", str(CHUNK), "--no-plots"]) == 2
    assert "already holds a finished run" in capsys.readouterr().err
    (termed / "summary.json").unlink()
    other = tmp_path / "other.toml"
    other.write_text(CONFIG.replace("chord = 8.2", "chord = 8.3"))
    assert main(["sweep", str(other), "--out", str(termed), "--chunk-size", str(CHUNK), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out: holds chunks of a different run" in err[0]


@pytest.mark.cli
def test_same_config_twice_gives_identical_numbers(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("step = 0.05", "step = 0.5"))
    for d in ("a", "b"):
        assert main(["sweep", str(cfg), "--out", str(tmp_path / d), "--no-plots", "-q"]) == 0
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("a", "b"))
    assert a["results_sha256"] == b["results_sha256"] and a["wings"] == b["wings"]
    assert a["config"]["hash"] == b["config"]["hash"]
    prov = a["provenance"]
    for k in ("flapjax_version", "jax_version", "jaxlib_version", "devices", "config_hash", "timestamp"):
        assert prov[k]
    assert a["config"]["resolved"]["wings"][0]["span"] == 0.047
    assert (tmp_path / "a" / "README.txt").read_text().count("summary.json") >= 1
