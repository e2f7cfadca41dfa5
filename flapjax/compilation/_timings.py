"""The time of every program call: tracing, compilation (or loading) and execution apart."""

from __future__ import annotations

import contextlib
import dataclasses

from ._folder import cache_dir


_RECORDERS: list = []


@dataclasses.dataclass
class Timing:
    """One call of a :func:`program`.

    Fields:
        name: the function; source: ``"memory"`` (compiled earlier in this process),
            ``"disk"`` (traced program loaded from the cache), ``"prefetched"`` (loaded from the
            cache in the background by :func:`prefetched`), ``"ahead"`` (prepared in the background by
            ``wrapped.ahead``: its trace and compile times overlapped other work), ``"traced"`` (traced now and
            stored) or ``"uncached"`` (traced now, not storable); trace_s: tracing and
            lowering [s]; compile_s: XLA compilation, or loading it from the cache [s];
            run_s: execution [s].
    """

    name: str
    source: str
    trace_s: float
    compile_s: float
    run_s: float


@contextlib.contextmanager
def timings():
    """Collect the :class:`Timing` of every :func:`program` call in the block (yields the list)."""
    log: list[Timing] = []
    _RECORDERS.append(log)
    try:
        yield log
    finally:
        for i, other in enumerate(_RECORDERS):  # by identity: equal (e.g. empty) lists are other blocks' logs
            if other is log:
                del _RECORDERS[i]
                break


def summarize(log) -> dict:
    """Totals of a :func:`timings` list: ``trace_s``, ``compile_s``, ``run_s``, ``programs``, ``from_cache``, and
    ``background_s``: the part of trace + compile spent in a background thread (``wrapped.ahead``), beside
    the rest of the work rather than before it."""
    return {"trace_s": round(sum(t.trace_s for t in log), 3), "compile_s": round(sum(t.compile_s for t in log), 3),
            "run_s": round(sum(t.run_s for t in log), 3), "programs": len(log),
            "from_cache": sum(t.source in ("memory", "disk", "prefetched") for t in log),
            "background_s": round(sum(t.trace_s + t.compile_s for t in log if t.source == "ahead"), 3)}


def timing_summary(log) -> dict:
    """:func:`summarize` plus the cache folder in use (``summary.json`` key ``timing``)."""
    out = summarize(log)
    out["cache"] = str(cache_dir()) if cache_dir() is not None else None
    return out


def report(log) -> None:
    """One line, tracing + compilation against execution; each program's with ``--verbose``."""
    from ..progress import debug, info

    if not log:
        return
    s = summarize(log)
    bg = f"; {s['background_s']:.1f} s of it in the background" if s["background_s"] else ""
    info(f"timing: compile {s['trace_s'] + s['compile_s']:.1f} s (tracing {s['trace_s']:.1f} s{bg}), "
         f"run {s['run_s']:.1f} s; {s['programs']} program calls, {s['from_cache']} without tracing")
    for t in log:
        debug(f"  {t.name}: {t.source}, trace {t.trace_s:.2f} s, compile {t.compile_s:.2f} s, run {t.run_s:.2f} s")


def _record(t: Timing) -> None:
    for log in _RECORDERS:
        log.append(t)
