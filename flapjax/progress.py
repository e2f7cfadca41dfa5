"""Progress bars: tqdm on a terminal, silent otherwise."""

from __future__ import annotations

import sys

from tqdm.auto import tqdm

__all__ = ["progress"]


def progress(iterable=None, *, total=None, desc=None, unit="it"):
    """A tqdm bar that is disabled when stderr is not a terminal."""
    return tqdm(iterable, total=total, desc=desc, unit=unit, disable=not sys.stderr.isatty(), leave=False)
