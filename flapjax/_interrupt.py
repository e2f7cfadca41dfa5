"""Ctrl-C and SIGTERM in the console script: exit 130 within about a second, whatever the main thread is doing.

Python runs a signal's handler only when its main thread next executes Python code. A compiled
program runs to its end in C++ before that (measured: a Ctrl-C waited 18 s for one), and so may
other C++ calls; jaxlib's XLA compile does return a ``KeyboardInterrupt`` at once, but its compile
thread goes on, and an interpreter that then tears itself down segfaults or aborts ("pure virtual
method called"). So the console script (:func:`flapjax.cli.main`) calls :func:`install`:

- CPython's C-level handler writes each signal's number into a pipe (:func:`signal.set_wakeup_fd`)
  the moment it arrives, even while the main thread is in C++; a watchdog thread reads it and
  marks the run as interrupted (:func:`interrupted`);
- when the main thread runs Python, its ``KeyboardInterrupt`` unwinds the run as usual (a chunked
  sweep says which chunks it kept) and the CLI ends the process with :func:`exit_now`; one raised
  where Python can only print and drop it (a garbage-collector callback such as jax's, a ``__del__``)
  ends the process there (:data:`sys.unraisablehook`), instead of a traceback and a run that goes on;
- if the process has not ended :data:`GRACE_S` seconds after the signal (the main thread is
  blocked, or something swallowed the exception), the watchdog ends it itself; a second Ctrl-C
  ends it at once.

Either way the process ends with ``os._exit(130)`` after one ``interrupted`` line and a flush of
stdout and stderr: no interpreter teardown with live compile threads. A run's completion marker
(``summary.json``, :meth:`flapjax.study.Study.save`) is written inside :func:`finalising`, which
refuses once a signal has arrived, so an interrupted run never leaves a folder that claims to be
finished. Outside the console script (``main([...])``, the Python API) nothing here is installed.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import threading
import time

from . import progress

__all__ = ["install", "interrupted", "finalising", "exit_now", "GRACE_S"]

GRACE_S = 1.0
"""Seconds the main thread has to end an interrupted run itself before the watchdog ends the process."""

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_SIGNALLED = threading.Event()  # a SIGINT or SIGTERM reached the process (set by the watchdog)
_FINAL = threading.Lock()  # held while a completion marker is written (the watchdog waits for it)
_EXITING = threading.Lock()  # the first caller of exit_now ends the process; any other waits for that


def interrupted() -> bool:
    """Whether a SIGINT or SIGTERM has reached this process since :func:`install`."""
    return _SIGNALLED.is_set()


@contextlib.contextmanager
def finalising():
    """Write a run's completion marker inside this block: it raises ``KeyboardInterrupt`` (and writes
    nothing) once the run has been interrupted, and the watchdog does not end the process while the
    block runs (a marker is either written whole by an uninterrupted run, or not at all)."""
    with _FINAL:
        if _SIGNALLED.is_set():
            raise KeyboardInterrupt
        yield


def _flush(timeout: float = 0.5) -> None:
    """Flush stdout and stderr, giving up after ``timeout`` (the main thread may hold a stream's lock
    while it is blocked writing to a full pipe)."""
    def run():
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()

    t = threading.Thread(target=run, daemon=True, name="flapjax-flush")
    t.start()
    t.join(timeout)


def exit_now(code: int = 130, message: str = "interrupted") -> None:
    """End the process now: flush stdout and stderr, write ``message`` as one line on stderr (on a
    terminal, over an open progress bar's line), then ``os._exit(code)`` (no interpreter teardown)."""
    _EXITING.acquire()  # never released: the process ends
    _flush()
    clear = "\r\x1b[2K" if progress._bar_open() and _isatty(2) else ""
    with contextlib.suppress(OSError):
        os.write(2, f"{clear}{message}\n".encode())
    os._exit(code)


def _isatty(fd: int) -> bool:
    try:
        return os.isatty(fd)
    except OSError:
        return False


def _watch(fd: int, grace: float) -> None:
    deadline = None
    while True:
        timeout = None if deadline is None else max(deadline - time.monotonic(), 0.0)
        ready, _, _ = select.select([fd], [], [], timeout)
        if ready:
            data = os.read(fd, 512)
            if not data or 0 in data:  # uninstall()
                return
            if any(b in _SIGNALS for b in data):
                if deadline is not None:  # a second signal: at once
                    exit_now()
                _SIGNALLED.set()
                deadline = time.monotonic() + grace
        elif deadline is not None and time.monotonic() >= deadline:
            # the main thread has not ended the run: it is blocked in a long C++ call
            _FINAL.acquire(timeout=grace)  # a completion marker being written is let finish
            exit_now()


def install(grace: float = GRACE_S):
    """Watch for SIGINT and SIGTERM (from the main thread of the console script; see the module).

    The signals' own handlers are left as they are (Python's ``KeyboardInterrupt`` for SIGINT; an
    ignored SIGINT, as under ``nohup``, stays ignored). Returns a function that undoes this.
    """
    r, w = os.pipe()
    os.set_blocking(w, False)
    previous = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    _SIGNALLED.clear()
    unraisable = sys.unraisablehook

    def hook(u):  # a KeyboardInterrupt that Python would print as "Exception ignored in ..." and drop
        if isinstance(u.exc_value, KeyboardInterrupt) or (isinstance(u.exc_type, type)
                                                          and issubclass(u.exc_type, KeyboardInterrupt)):
            exit_now()
        unraisable(u)

    sys.unraisablehook = hook
    watcher = threading.Thread(target=_watch, args=(r, grace), daemon=True, name="flapjax-interrupt")
    watcher.start()

    def uninstall():
        signal.set_wakeup_fd(previous)
        if sys.unraisablehook is hook:
            sys.unraisablehook = unraisable
        with contextlib.suppress(OSError):
            os.write(w, b"\0")
        watcher.join(timeout=1.0)
        for fd in (r, w):
            with contextlib.suppress(OSError):
                os.close(fd)

    return uninstall
