"""Loading ahead: the programs the last run of the same work used, loaded in a background thread."""

from __future__ import annotations

import contextlib
import hashlib
import os
import time
from pathlib import Path

import jax

from ._folder import cache_dir
from ._keys import _options_from_key
from ._store import _MEMORY, _path, _read, _stored_key


_PENDING: dict = {}  # key -> Future of (compiled, output tree, load seconds) or None, loaded by :func:`prefetched`
_USED: list = []  # lists of the cache file names that the :func:`prefetched` blocks use, in order of first use


def _manifest(name: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / "programs" / (hashlib.sha256(name.encode()).hexdigest()[:32] + ".used")


def _note_use(key: str) -> None:
    path = _path(key)
    if path is not None:
        for used in _USED:
            if path.name not in used:
                used.append(path.name)


def _load(path: Path, key: str):
    """``(key, (compiled, output tree), load seconds)`` of a stored program, or ``None``."""
    t0 = time.perf_counter()
    try:
        got = _read(path, key)
        if got is None:
            return None
        exp, tree = got
        compiled = jax.jit(exp.call).lower(*exp.in_avals).compile(compiler_options=_options_from_key(key))
        return key, (compiled, tree), time.perf_counter() - t0
    except Exception:  # whatever fails here is loaded (or reported) by the call that needs it
        return None


def _take_prefetched(key: str):
    """``(entry, load seconds)`` of a prefetched program (waiting while it loads; an ``ahead`` one gives
    ``(trace_s, compile_s)``), or ``(None, 0)``."""
    fut = _PENDING.pop(key, None)
    if fut is None or fut.cancel():
        return None, 0.0
    if not fut.done():
        from ..progress import working
        from ._program import describe

        what = describe(key.split("\n", 1)[0])  # (a key's first line is the program's name)
        text = (f"waiting for {what}, compiling in the background" if getattr(fut, "flapjax_ahead", False)
                else f"loading {what} from the compilation cache")
        with working(text, after=0.0 if getattr(fut, "flapjax_ahead", False) else 2.0):
            got = fut.result()
    else:
        got = fut.result()
    return (got[1], got[2]) if got is not None and got[0] == key else (None, 0.0)


@contextlib.contextmanager
def prefetched(name: str):
    """Load ahead, in a background thread, the stored programs that the last block under ``name``
    used, in the order it first used them, while this block runs (a call whose program is still
    loading waits for it, one that has not started loads it itself); at the end, record this
    block's programs under ``name``. Does nothing while the caches are off.

    Arguments:
        name: what identifies the work, e.g. the command and its config file.
    """
    import concurrent.futures

    manifest = _manifest(name)
    if manifest is None:
        yield
        return
    try:
        names = manifest.read_text().split() if manifest.exists() else []
    except OSError:
        names = []
    used: list = []
    _USED.append(used)
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="flapjax-prefetch")
    mine = {}
    try:
        for n in names:
            key = _stored_key(manifest.parent / n) if n.endswith(".bin") else None
            if key is not None and key not in _MEMORY and key not in _PENDING:
                mine[key] = _PENDING[key] = pool.submit(_load, manifest.parent / n, key)
        yield
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for key, fut in mine.items():
            if _PENDING.get(key) is fut:
                del _PENDING[key]
        _USED.remove(used)
        if used and cache_dir() is not None and used != names:
            tmp = manifest.with_suffix(f".tmp{os.getpid()}")
            try:
                tmp.write_text("\n".join(used) + "\n")
                os.replace(tmp, manifest)
            except OSError:  # a full or read-only folder: no list this time (the programs' own writes warn)
                with contextlib.suppress(OSError):
                    tmp.unlink()
