"""Progress bars, stage reports and console messages.

The CLI sets one process-wide verbosity (``--quiet`` = 0, default = 1,
``--verbose`` = 2) with :func:`set_verbosity`. Progress bars appear only on a
terminal and never when quiet; :func:`info` lines go to stderr unless quiet (above an
open bar, not onto its line); :func:`debug` lines (timings, details) only when verbose.

A study reports its stages with :func:`stages`: on a terminal a bar that names the running
stage, otherwise one line per stage. A long step inside a stage says what it is doing
(:func:`working`; the compilation layer, :mod:`flapjax.compilation`, does so for every program it
compiles): the bar's text on a terminal, one line otherwise.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
import weakref

from tqdm.auto import tqdm

__all__ = ["progress", "stages", "working", "set_verbosity", "verbosity", "info", "warning", "debug"]

_LEVEL = {"value": 1}
_OPEN: list = []  # the open bars that are shown (not disabled), oldest first
_STAGES: list = []  # weak references to the open stage reports, innermost last (a study that raised leaves none)
_LOCK = threading.RLock()


def set_verbosity(level: int) -> None:
    """0: quiet (errors only), 1: normal, 2: verbose."""
    _LEVEL["value"] = int(level)


def verbosity() -> int:
    """The current verbosity level (see :func:`set_verbosity`)."""
    return _LEVEL["value"]


def _say(parts) -> None:
    text = " ".join(str(p) for p in parts)
    if _OPEN:  # above the bars, which are redrawn below it
        tqdm.write(text, file=sys.stderr)
    else:
        print(text, file=sys.stderr, flush=True)


def info(*parts) -> None:
    """An informational line on stderr (suppressed by ``--quiet``)."""
    if _LEVEL["value"] >= 1:
        _say(parts)


def warning(*parts) -> None:
    """A warning line on stderr (shown even when quiet), above any open bar."""
    _say(parts)


def debug(*parts) -> None:
    """A detail line on stderr (shown only with ``--verbose``)."""
    if _LEVEL["value"] >= 2:
        _say(parts)


def _bar_open() -> bool:
    """Whether a progress bar is being shown (on a terminal)."""
    return bool(_OPEN)


class _LiveBar(tqdm):
    """A tqdm bar that redraws itself (elapsed time) while a long step runs between updates."""

    def __init__(self, *a, live_after: float = 2.0, **kw):
        super().__init__(*a, **kw)
        self._stop = threading.Event()
        self._thread = None
        if not self.disable:
            _OPEN.append(self)
            self._thread = threading.Thread(target=self._tick, args=(live_after,), daemon=True)
            self._thread.start()

    def _tick(self, after):
        if self._stop.wait(after):
            return
        while not self._stop.wait(0.5):
            try:
                self.refresh()
            except Exception:  # pragma: no cover - the bar is closing
                return

    def close(self):
        stop = getattr(self, "_stop", None)
        if stop is not None:
            stop.set()
            if self._thread is not None and self._thread is not threading.current_thread():
                self._thread.join(timeout=1.0)
        with contextlib.suppress(ValueError):
            _OPEN.remove(self)
        super().close()


def progress(iterable=None, *, total=None, desc=None, unit="it", disable=False, initial=0, bar_format=None):
    """A tqdm bar on stderr, disabled when stderr is not a terminal, when quiet, or if ``disable``.

    It appears after about 2 s (short stages print nothing) and then redraws itself
    twice a second, so that a long step between two updates shows its elapsed time.
    """
    off = disable or _LEVEL["value"] < 1 or not sys.stderr.isatty()
    return _LiveBar(iterable, total=total, desc=desc, unit=unit, disable=off, leave=False, delay=2.0, initial=initial,
                    bar_format=bar_format)


_STAGE_BAR = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} stages [{elapsed}{postfix}]"  # no rate: stages differ


class Stages:
    """The stages of a study, reported as they start (see :func:`stages`).

    ``update(n=1)`` ends the running stage (``n`` stages) and starts the next; ``close()`` ends the
    report (also as a context manager). ``names[i]`` is stage ``i + 1``'s name.
    """

    def __init__(self, desc: str, names, *, disable: bool = False):
        self.desc, self.names = desc, [str(n) for n in names]
        self.total, self.done, self.note = len(self.names), 0, None
        self.t0 = time.perf_counter()
        self.lines = not disable and _LEVEL["value"] >= 1 and not sys.stderr.isatty()
        self.bar = progress(total=self.total, desc=desc, unit="stage", disable=disable, bar_format=_STAGE_BAR)
        self.closed, self.thread = False, threading.get_ident()
        _STAGES.append(weakref.ref(self))
        self._show(announce=True)

    @property
    def current(self) -> str | None:
        """The running stage's name (``None`` once all are done)."""
        return self.names[self.done] if self.done < self.total else None

    def _show(self, announce: bool = False):
        name = self.current
        text = name or ""
        if self.note:
            text = f"{name}: {self.note}" if name else self.note
        if not self.bar.disable:
            self.bar.set_postfix_str(text, refresh=False)  # drawn by the next update or redraw
        if self.lines and announce and name is not None:
            info(f"{self.desc}: stage {self.done + 1}/{self.total}: {name}")

    def update(self, n: int = 1) -> None:
        with _LOCK:
            self.done = min(self.done + int(n), self.total)
            self.note = None
            self._show(announce=True)
            self.bar.update(n)

    def say(self, text: str | None, *, line: bool = True) -> None:
        """Say what the running stage is doing now (``None``: nothing in particular): the bar's
        text on a terminal; one line otherwise (unless ``line`` is false)."""
        with _LOCK:
            self.note = text
            self._show()
            if self.lines and text and line:
                info(f"{self.desc}: {text}")

    def close(self) -> None:
        with _LOCK:
            if self.closed:
                return
            self.closed = True
            _STAGES[:] = [r for r in _STAGES if r() is not None and r() is not self]
            self.bar.close()
            if self.lines and self.done >= self.total:
                info(f"{self.desc}: {self.total} stages done in {time.perf_counter() - self.t0:.1f} s")

    def __del__(self):  # a study that raised: its bar goes with it
        with contextlib.suppress(Exception):
            self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def stages(desc: str, names, *, disable: bool = False) -> Stages:
    """Report a study's stages: on a terminal a bar (``desc``, done/total, the running stage's name and
    what it is doing), otherwise, unless quiet, one line on stderr as each stage starts
    (``"<desc>: stage 2/5: <name>"``) and one when all are done.

    Arguments:
        desc: the study's name; names: the stages' names, in order; disable: report nothing.

    Returns:
        A :class:`Stages`: ``update()`` after each stage, ``close()`` at the end.
    """
    return Stages(desc, names, disable=disable)


@contextlib.contextmanager
def working(text: str, *, after: float = 0.0):
    """Say ``text`` (e.g. ``"compiling ..."``) while the block runs, if it runs for more than ``after``
    seconds, through the innermost open :func:`stages` report (nothing outside one, or when quiet).
    Only the thread that opened the report speaks (background work stays silent)."""
    st = next((s for s in map(lambda r: r(), reversed(_STAGES)) if s is not None and not s.closed), None)
    if st is None or _LEVEL["value"] < 1 or threading.get_ident() != st.thread:
        yield
        return
    timer, before = None, st.note
    if after <= 0:
        st.say(text)
    else:
        timer = threading.Timer(after, st.say, args=(text,))
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()
            timer.join()
        with _LOCK:
            if st.note == text:  # what the enclosing block said, again
                st.say(before, line=False)
