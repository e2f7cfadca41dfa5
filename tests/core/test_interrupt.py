"""Ctrl-C and SIGTERM in the console script (flapjax._interrupt): exit 130, one line, no crash, no summary.json.

The run under test is ``flapjax hover`` with its study replaced by a stand-in that blocks in the way a
cold run does (a C call that never returns to Python, a busy Python loop, a background compile), so
each case costs an import, not a compile. The real cold ``flapjax vehicle`` is tests/core/test_interrupt_pty.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from _pty import CRASH_SIGNS, child_env, run_on_a_terminal

pytestmark = pytest.mark.cli  # subprocesses and terminals: the CLI lane

# MODE picks how the stand-in study spends its time once it has printed "started"
STAND_IN = r'''
import ctypes, os, sys, threading, time
import flapjax.cli as cli
import flapjax.hover as hover

def stand_in(cfg, **kwargs):
    mode = os.environ["MODE"]
    if mode == "ahead":  # a program traced in a background thread (wrapped.ahead); its tracing ends with a mark
        import jax.numpy as jnp
        import numpy as np
        from flapjax.compilation import program

        def slow(a):
            for _ in range(600):
                time.sleep(0.01)
                a = jnp.sin(a)
            open(os.environ["MARK"], "w").close()
            return a

        program(slow, name="tests.core.interrupt_ahead").ahead(np.zeros(3))
    if mode == "compile":  # a large program's XLA compile (jaxlib compiles it in a C++ thread; Ctrl-C abandons it)
        import jax, jax.numpy as jnp

        def big(a):
            for i in range(3000):
                a = jnp.sin(a) * (1.0001 + i * 1e-7) + jnp.cos(a[::-1])
            return a

        lowered = jax.jit(big).lower(jnp.zeros(50))
        print("started", flush=True)
        lowered.compile()
        print("compiled", flush=True)
        return None
    if mode == "running":  # a long compiled program: XLA does not return to Python until it ends
        import jax, jax.numpy as jnp

        loop = jax.jit(lambda x: jax.lax.fori_loop(0, 4_000_000_000, lambda i, a: jnp.sin(a) + 1e-9, x))
        compiled = loop.lower(jnp.zeros(())).compile()
        print("started", flush=True)
        compiled(jnp.zeros(())).block_until_ready()
        print("ran", flush=True)
        return None
    print("started", flush=True)
    if mode == "gc":  # the KeyboardInterrupt raised inside a garbage-collector callback (jax has one): dropped
        import gc

        def slow_callback(phase, info):
            for _ in range(50):
                time.sleep(0.01)

        gc.callbacks.append(slow_callback)
        while True:
            gc.collect()
    if mode == "blocked":  # the main thread in a C call that returns neither to Python nor on a signal:
        libc = ctypes.CDLL(None)  # a (normal, all-zero) mutex locked twice by one thread deadlocks
        mutex = ctypes.create_string_buffer(64)
        libc.pthread_mutex_lock(mutex)
        libc.pthread_mutex_lock(mutex)
        print("the C call returned", flush=True)
    elif mode == "swallow":  # the KeyboardInterrupt lost on its way (as inside a host callback): the run goes on
        try:
            while True:
                time.sleep(0.01)
        except KeyboardInterrupt:
            pass
        from flapjax.study import Study
        return Study(kind="hover", title="stand-in", config=cfg, status="ok", summary={"x": 1.0}, headline="ok")
    while True:  # "python", "ahead": busy in Python
        time.sleep(0.01)

hover.run = stand_in
sys.exit(cli.main())
'''


@pytest.fixture
def stand_in(tmp_path):
    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    env = child_env(FLAPJAX_NO_CACHE="1", MARK=str(tmp_path / "traced"))
    env.pop("XLA_FLAGS", None)  # (the suite's -O0: the compile below is to take seconds, as a user's does)

    def run(mode, *, signal_=None, timeout=120.0, press_after=0.3):
        out = tmp_path / f"out-{mode}"
        argv = [sys.executable, str(script), "hover", "--out", str(out), "--no-plots"]
        e = dict(env, MODE=mode)
        if signal_ is None:  # Ctrl-C typed on a terminal, press_after seconds after the stand-in started
            seen = {}

            def press(output, now):
                if b"started" in output:
                    seen.setdefault("t", now)
                    return now - seen["t"] > press_after
                return False

            r = run_on_a_terminal(argv, e, press=press, timeout=timeout)
        else:  # a signal sent to the process, its output to pipes
            p = subprocess.Popen(argv, env=e, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
            buf = b""
            while b"started" not in buf:
                line = p.stdout.readline()
                assert line, buf
                buf += line
            time.sleep(0.3)
            t = time.monotonic()
            p.send_signal(signal_)
            try:
                rest, _ = p.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                rest, _ = p.communicate()
            r = dict(code=p.returncode, output=buf + rest, to_exit=time.monotonic() - t)
        r["out"] = out
        return r

    return run


def _clean_130(r):
    out = r["output"]
    assert r["code"] == 130 and not r.get("killed"), r
    assert not any(s in out for s in CRASH_SIGNS), out.decode(errors="replace")
    assert out.count(b"interrupted") == 1, out
    assert not (r["out"] / "summary.json").exists()


def test_ctrl_c_while_the_main_thread_is_blocked_in_a_c_call(stand_in):
    """The main thread never returns to Python (so Python's own handler never runs): the watchdog ends the
    run. Before it, this run went on until killed."""
    r = stand_in("blocked")
    _clean_130(r)
    print(f"blocked in C: exit {r['code']} {r['to_exit']:.2f} s after Ctrl-C")


def test_ctrl_c_during_a_long_compiled_program(stand_in):
    """XLA runs a compiled program to its end before Python sees the signal (here minutes): the watchdog ends
    the run. Before it, Ctrl-C waited for the program."""
    r = stand_in("running")
    _clean_130(r)
    print(f"in a compiled program: exit {r['code']} {r['to_exit']:.2f} s after Ctrl-C")


def test_ctrl_c_during_an_xla_compile_does_not_crash(stand_in):
    """jaxlib's compile is interrupted (KeyboardInterrupt) while its C++ compile thread goes on: an interpreter
    that then tears down segfaults or aborts ("pure virtual method called"); the run exits 130 instead. Before,
    this run died with SIGSEGV."""
    r = stand_in("compile", press_after=1.0)
    _clean_130(r)
    print(f"in an XLA compile: exit {r['code']} {r['to_exit']:.2f} s after Ctrl-C")


def test_sigterm_while_the_main_thread_is_blocked_in_a_c_call(stand_in):
    r = stand_in("blocked", signal_=signal.SIGTERM)
    _clean_130(r)


def test_ctrl_c_while_python_runs_ends_through_keyboard_interrupt(stand_in):
    r = stand_in("python")
    _clean_130(r)


def test_ctrl_c_inside_a_garbage_collector_callback(stand_in):
    """Python prints "Exception ignored in ..." and drops a KeyboardInterrupt raised in a gc callback (as in
    jax's, during a cold vehicle run): the run ends there, without that traceback."""
    r = stand_in("gc")
    _clean_130(r)


def test_an_interrupt_that_is_swallowed_writes_no_summary(stand_in):
    """The study swallows the KeyboardInterrupt and returns a result: it is not saved as a finished run."""
    r = stand_in("swallow")
    _clean_130(r)


def test_ctrl_c_does_not_wait_for_a_program_compiling_in_the_background(stand_in, tmp_path):
    """A ``wrapped.ahead`` program is traced in a thread (6 s of tracing here): the process ends without
    waiting for it (the interpreter would join that thread at exit)."""
    r = stand_in("ahead")
    _clean_130(r)
    time.sleep(0.5)
    assert not (tmp_path / "traced").exists()


def test_save_refuses_summary_after_an_interrupt(tmp_path):
    """Study.save writes its other files but never summary.json once a signal has arrived."""
    from flapjax import _interrupt
    from flapjax.study import Study

    s = Study(kind="hover", title="t", config=None, status="ok", summary={"x": 1.0}, headline="ok",
              tables={"t.csv": {"a": [1.0, 2.0]}})
    s.save(tmp_path / "before", plots=False)
    assert (tmp_path / "before" / "summary.json").exists()
    _interrupt._SIGNALLED.set()
    try:
        with pytest.raises(KeyboardInterrupt):
            s.save(tmp_path / "after", plots=False)
    finally:
        _interrupt._SIGNALLED.clear()
    assert (tmp_path / "after" / "t.csv").exists() and not (tmp_path / "after" / "summary.json").exists()
