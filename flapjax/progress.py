"""Progress bars and console messages: tqdm on a terminal, silent otherwise.

The CLI sets one process-wide verbosity (``--quiet`` = 0, default = 1,
``--verbose`` = 2) with :func:`set_verbosity`. Progress bars appear only on a
terminal and never when quiet; :func:`info` lines go to stderr unless quiet;
:func:`debug` lines (timings, details) only when verbose.
"""

from __future__ import annotations

import sys
import threading

from tqdm.auto import tqdm

__all__ = ["progress", "set_verbosity", "verbosity", "info", "debug"]

_LEVEL = {"value": 1}


def set_verbosity(level: int) -> None:
    """0: quiet (errors only), 1: normal, 2: verbose."""
    _LEVEL["value"] = int(level)


def verbosity() -> int:
    """The current verbosity level (see :func:`set_verbosity`)."""
    return _LEVEL["value"]


def info(*parts) -> None:
    """An informational line on stderr (suppressed by ``--quiet``)."""
    if _LEVEL["value"] >= 1:
        print(*parts, file=sys.stderr)


def debug(*parts) -> None:
    """A detail line on stderr (shown only with ``--verbose``)."""
    if _LEVEL["value"] >= 2:
        print(*parts, file=sys.stderr)


class _LiveBar(tqdm):
    """A tqdm bar that redraws itself (elapsed time) while a long step runs between updates."""

    def __init__(self, *a, live_after: float = 2.0, **kw):
        super().__init__(*a, **kw)
        self._stop = threading.Event()
        self._thread = None
        if not self.disable:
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
        super().close()


def progress(iterable=None, *, total=None, desc=None, unit="it", disable=False, initial=0):
    """A tqdm bar on stderr, disabled when stderr is not a terminal, when quiet, or if ``disable``.

    It appears after about 2 s (short stages print nothing) and then redraws itself
    twice a second, so that a long step between two updates shows its elapsed time.
    """
    off = disable or _LEVEL["value"] < 1 or not sys.stderr.isatty()
    return _LiveBar(iterable, total=total, desc=desc, unit=unit, disable=off, leave=False, delay=2.0, initial=initial)
