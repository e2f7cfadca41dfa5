"""Resumable chunked evaluation: each finished chunk is saved atomically and reused on a rerun.

A long batch (a frequency sweep, a design sweep) is split into fixed chunks of
items. :func:`run_chunked` computes each chunk with a user function, writes it
to ``folder/chunk-00000.npz`` (temp file in the same folder, fsync, then
``os.replace``) and records the run's identity in ``folder/manifest.json``. A
run that was interrupted (Ctrl-C, SIGTERM, SIGKILL) and is started again on the
same folder loads the finished chunks and computes only the missing ones; the
chunk boundaries are fixed by ``chunk_size``, so the concatenated result is
identical whether or not the run was resumed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from .config import ConfigError

__all__ = ["ChunkedResult", "run_chunked", "chunk_path", "check_folder"]

_FORMAT = 1


class ChunkedResult(NamedTuple):
    """The concatenated outputs of a chunked run and how they were obtained.

    Fields:
        arrays: each output array concatenated along axis 0 over the chunks, in order.
        computed: chunks computed in this call.
        reused: chunks found complete on disk and loaded.
        total: number of chunks.
    """

    arrays: dict
    computed: int
    reused: int
    total: int


def chunk_path(folder, i: int) -> Path:
    """The file of chunk ``i``: ``folder/chunk-00000.npz``."""
    return Path(folder) / f"chunk-{i:05d}.npz"


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _save_atomic(path: Path, arrays: dict) -> None:
    from .io import atomic_write

    atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)
    _fsync_dir(path.parent)


def _load(path: Path, n: int) -> dict | None:
    """A chunk's arrays, or ``None`` if the file is unreadable or has the wrong length."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception:
        return None
    if not arrays or any(a.ndim == 0 or a.shape[0] != n for a in arrays.values()):
        return None
    return arrays


def _check_output(out, n: int, i: int) -> dict:
    if not isinstance(out, dict) or not out:
        raise TypeError(f"chunk {i}: compute must return a non-empty dict of arrays")
    arrays = {}
    for k, v in out.items():
        a = np.asarray(v)
        if a.dtype == object:
            a = a.astype(str)
        if a.ndim == 0 or a.shape[0] != n:
            raise ValueError(f"chunk {i}: output {k!r} has shape {a.shape}, expected leading axis {n}")
        arrays[str(k)] = a
    return arrays


def check_folder(folder, key: str, n_items: int, chunk_size: int) -> None:
    """Raise :class:`ConfigError` now if ``folder`` holds chunks of a different run (writes nothing)."""
    folder = Path(folder)
    if (folder / "manifest.json").exists():
        _manifest(folder, key, n_items, chunk_size, -(-int(n_items) // max(int(chunk_size), 1)), write=False)


def _manifest(folder: Path, key: str, n_items: int, chunk_size: int, total: int, write: bool = True) -> None:
    """Write the manifest, or check that an existing one describes the same run."""
    want = {"format": _FORMAT, "key": str(key), "n_items": int(n_items), "chunk_size": int(chunk_size), "total": total}
    path = folder / "manifest.json"
    if path.exists():
        try:
            have = json.loads(path.read_text())
        except (OSError, ValueError):
            have = None
        if not isinstance(have, dict):
            raise ConfigError(folder, "--out", "holds an unreadable chunk manifest.json; use a new --out or --overwrite")
        diff = [k for k in ("key", "n_items", "chunk_size") if have.get(k) != want[k]]
        if diff:
            short = lambda v: (v[:20] + "...") if isinstance(v, str) and len(v) > 23 else v  # noqa: E731
            what = ", ".join(f"{k} {short(have.get(k))!r}, not {short(want[k])!r}" for k in diff)
            raise ConfigError(folder, "--out", f"holds chunks of a different run ({what}); use a new --out or --overwrite")
        return
    if not write:
        return
    from .io import atomic_write_text

    atomic_write_text(path, json.dumps(want, indent=2) + "\n")


def run_chunked(
    folder,
    n_items: int,
    chunk_size: int,
    compute: Callable[[int, int], dict],
    *,
    key: str,
    desc: str = "chunks",
    progress: bool = True,
    previous: bool = False,
) -> ChunkedResult:
    """Evaluate ``compute`` over ``n_items`` items in chunks, saving and reusing finished chunks.

    Arguments:
        folder: where the chunks and ``manifest.json`` live (created if needed);
            ``None`` keeps everything in memory (nothing is saved or reused).
        n_items: number of items. chunk_size: items per chunk (the last may be shorter).
        compute: ``compute(start, stop) -> {name: array}``; every array's leading axis
            must be ``stop - start``. String arrays are allowed.
        key: identity of the run (e.g. a config hash); a folder holding chunks of a
            run with another key, item count or chunk size is refused.
        desc: progress-bar label. progress: show a progress bar (on a terminal only).
        previous: call ``compute(start, stop, parts)`` with the list of the earlier chunks' arrays
            (loaded or computed), for runs whose chunks build on earlier ones (continuation).

    Returns:
        :class:`ChunkedResult`.

    Raises:
        ConfigError: the folder holds chunks of a different run.
    """
    n_items, chunk_size = int(n_items), int(chunk_size)
    if n_items < 0:
        raise ValueError(f"n_items must be >= 0, got {n_items}")
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    total = -(-n_items // chunk_size)
    from .sharding import all_processes_agree, is_primary

    writer = is_primary()  # under jax.distributed, process 0 alone writes (every process computes)
    saved = [False] * total
    if folder is not None:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        _manifest(folder, key, n_items, chunk_size, total, write=writer)
        if writer:
            for stale in folder.glob(".chunk-*.tmp"):  # a chunk whose write was interrupted
                try:
                    stale.unlink()
                except OSError:  # pragma: no cover
                    pass
        # every process decides from the same view, taken before anything is computed
        saved = [chunk_path(folder, i).exists() for i in range(total)]
        if not all_processes_agree(np.array(saved)):
            raise ConfigError(folder, "--out", "the processes of this multi-process run see different saved chunks; "
                                               "--out must be a folder every process shares")
    from .progress import progress as bar

    parts: list[dict] = []
    computed = reused = 0
    with bar(total=total, desc=desc, unit="chunk", disable=not progress) as pb:
        for i in range(total):
            start, stop = i * chunk_size, min((i + 1) * chunk_size, n_items)
            path = chunk_path(folder, i) if folder is not None else None
            arrays = _load(path, stop - start) if path is not None and saved[i] else None
            if arrays is None:
                got = compute(start, stop, parts) if previous else compute(start, stop)
                arrays = _check_output(got, stop - start, i)
                if path is not None and writer:
                    _save_atomic(path, arrays)
                computed += 1
            else:
                reused += 1
            parts.append(arrays)
            pb.update(1)
    names = list(parts[0]) if parts else []
    for i, p in enumerate(parts):
        if list(p) != names:
            raise ValueError(f"chunk {i} has outputs {sorted(p)}, expected {sorted(names)}")
    out = {k: np.concatenate([p[k] for p in parts]) for k in names}
    return ChunkedResult(out, computed, reused, total)
