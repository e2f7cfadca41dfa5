"""Traced programs in memory and on disk: the file format (key, checksum, output tree, serialized program)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import tempfile
from pathlib import Path

import jax

from ._folder import cache_dir, disable, _warn_once


_MAGIC = b"flapjax-program-v2\n"
_MEMORY: dict = {}  # key -> (compiled, output tree of a cached program, or None: compiled in-process)
_UNEXPORTABLE: set = set()  # function names whose export failed once (compiled in-process from then on)


def _path(key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / "programs" / (hashlib.sha256(key.encode()).hexdigest() + ".bin")


def _header(f) -> str:
    """The stored key, from a file opened for binary reading at its start (the magic line, the key's
    length in 8 bytes, the key); the file is left at the checksum that follows."""
    head = f.read(len(_MAGIC) + 8)
    if not head.startswith(_MAGIC):
        raise ValueError("not a flapjax program")
    return f.read(int.from_bytes(head[len(_MAGIC):], "little")).decode()


def _stored_key(path: Path) -> str | None:
    """The key a stored program's file holds (its header only is read), or ``None``."""
    try:
        with open(path, "rb") as f:
            return _header(f)
    except (OSError, ValueError):
        return None


def _read(path: Path, key: str):
    try:
        with open(path, "rb") as f:
            stored_key = _header(f)
            data = f.read()
        if stored_key != key:
            return None  # a hash collision: never serve another program
        digest, body = data[:32], data[32:]
        if hashlib.sha256(body).digest() != digest:
            raise ValueError("checksum mismatch")
        m = int.from_bytes(body[:8], "little")
        tree = pickle.loads(body[8:8 + m])
        exp = jax.export.deserialize(bytearray(body[8 + m:]))
        with contextlib.suppress(OSError):
            os.utime(path)  # recently used (eviction goes by modification time)
        return exp, tree
    except Exception as e:
        _warn_once(f"compilation cache entry {path.name} is unreadable ({type(e).__name__}: {e}); "
                   "removed and traced again")
        with contextlib.suppress(OSError):
            path.unlink()
        return None


def _write(path: Path, key: str, tree_bytes: bytes, payload: bytes) -> None:
    k = key.encode()
    body = len(tree_bytes).to_bytes(8, "little") + tree_bytes + payload
    blob = _MAGIC + len(k).to_bytes(8, "little") + k + hashlib.sha256(body).digest() + body
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except OSError as e:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        _warn_once(f"compilation cache {path.parent.parent} failed ({type(e).__name__}: {e.strerror or e}); "
                   "compiling without it")
        disable()


def _missing():
    from equinox._module._flatten import MISSING

    return MISSING


def _register_missing() -> None:
    # equinox unflattens by identity with its MISSING sentinel: pickle it as that one object
    with contextlib.suppress(Exception):
        import copyreg

        from equinox._module._flatten import _Missing

        copyreg.pickle(_Missing, lambda _: (_missing, ()))


_register_missing()
