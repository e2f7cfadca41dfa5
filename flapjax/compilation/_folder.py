"""The cache folder: where it is, switching both caches on and off, what it holds, eviction, the one warning."""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
import warnings
from pathlib import Path

import jax


ENV_OFF = "FLAPJAX_NO_CACHE"
"""Environment variable that turns both caches off when set to 1."""
ENV_DIR = "FLAPJAX_CACHE_DIR"
"""Environment variable overriding the cache folder."""
ENV_MIN_COMPILE = "FLAPJAX_CACHE_MIN_COMPILE_S"
"""Environment variable: programs compiling faster than this many seconds are not stored (default 0.1)."""
XLA_MAX_BYTES = 2 << 30  # compiled programs: the least recently written are deleted beyond this (at enable)
PROGRAMS_MAX_BYTES = 1 << 30  # traced programs: the least recently used are deleted beyond this (at enable)
_lock = threading.Lock()
_state = {"dir": None, "warned": False}


def default_cache_dir() -> Path:
    """``$FLAPJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/flapjax``, else ``~/.cache/flapjax``."""
    if os.environ.get(ENV_DIR):
        return Path(os.environ[ENV_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flapjax"


def cache_dir() -> Path | None:
    """The active cache folder, or ``None`` when the caches are off."""
    return _state["dir"]


def _off_by_env() -> bool:
    return os.environ.get(ENV_OFF, "").strip().lower() not in ("", "0", "false", "no")


def enable(directory=None, *, quiet: bool = False) -> Path | None:
    """Switch both caches on in ``directory`` (default :func:`default_cache_dir`).

    Sets JAX's ``jax_compilation_cache_dir`` (programs that take at least
    ``FLAPJAX_CACHE_MIN_COMPILE_S``, default 0.1 s, to compile). Takes effect for programs
    compiled afterwards: call it before the first compilation of the process (``import
    flapjax`` does, unless ``FLAPJAX_NO_CACHE`` is set).

    Arguments:
        directory: the folder; created if missing.
        quiet: do not warn when the folder cannot be used.

    Returns:
        The folder in use, or ``None`` when it is not writable (one warning line; the
        caches stay off).
    """
    root = Path(directory).expanduser() if directory is not None else default_cache_dir()
    try:
        (root / "xla").mkdir(parents=True, exist_ok=True)
        (root / "programs").mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=root / "programs", prefix=".probe-"):
            pass
    except OSError as e:
        if not quiet:
            _warn_once(f"compilation cache {root} is not usable ({type(e).__name__}: {e.strerror or e}); "
                       "compiling without it")
        disable()
        return None
    jax.config.update("jax_compilation_cache_dir", str(root / "xla"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", _min_compile_s())
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    # JAX's own LRU eviction scans the whole folder on every write (quadratic in the entries):
    # evict here instead, once per process
    jax.config.update("jax_compilation_cache_max_size", -1)
    _evict(root / "xla", "*", XLA_MAX_BYTES)
    jax.config.update("jax_enable_compilation_cache", True)
    _reset_jax_cache()
    _evict(root / "programs")
    _state["dir"] = root
    _install_warning_hook()
    return root


def _min_compile_s() -> float:
    """Programs compiling faster than this are not stored (``FLAPJAX_CACHE_MIN_COMPILE_S``, default 0.1 s:
    storing the thousands of tiny programs of eager operations made a first ``flapjax linkage`` 91 s
    instead of 76 s, and its rerun only 1-2 s shorter)."""
    try:
        return max(float(os.environ.get(ENV_MIN_COMPILE, "0.1") or 0.0), 0.0)
    except ValueError:
        return 0.1


def disable() -> None:
    """Switch both caches off for the rest of the process (compiling as usual)."""
    _state["dir"] = None
    jax.config.update("jax_enable_compilation_cache", False)
    _reset_jax_cache()


def _reset_jax_cache() -> None:
    # JAX decides once per process whether its cache is in use; make it decide again
    with contextlib.suppress(Exception):
        from jax._src import compilation_cache

        compilation_cache.reset_cache()


def _enable_from_env() -> None:
    if _off_by_env():
        disable()
    else:
        enable()


def cache_info(directory=None) -> dict:
    """Entries and bytes of the cache folder (default: the active or default one): traced programs
    (``programs/*.bin``; the prefetch lists beside them are not entries) and compiled ones (``xla/``)."""
    root = Path(directory) if directory is not None else (cache_dir() or default_cache_dir())
    out = {"dir": str(root), "enabled": cache_dir() is not None}
    for sub, pattern in (("programs", "*.bin"), ("xla", "*")):
        files = [f for f in (root / sub).glob(pattern) if f.is_file()] if (root / sub).is_dir() else []
        out[sub] = {"entries": len(files), "bytes": int(sum(f.stat().st_size for f in files))}
    return out


def clear_cache(directory=None) -> dict:
    """Delete every entry of the cache folder; returns :func:`cache_info` from before."""
    import shutil

    before = cache_info(directory)
    root = Path(before["dir"])
    for sub in ("programs", "xla"):
        if (root / sub).is_dir():
            shutil.rmtree(root / sub, ignore_errors=True)
            (root / sub).mkdir(parents=True, exist_ok=True)
    from ._store import _MEMORY

    _MEMORY.clear()
    return before


def _warn_once(msg: str) -> None:
    with _lock:
        if _state["warned"]:
            return
        _state["warned"] = True
    from ..progress import warning

    warning(f"warning: {msg}")  # (above an open progress bar, not on its line)


def _install_warning_hook() -> None:
    """JAX reports a failed cache read or write as a Python warning per program: turn the first
    into one line and switch the caches off, silence the rest."""
    if getattr(warnings.showwarning, "_flapjax", False):
        return
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if "persistent compilation cache" in text:
            _warn_once(f"compilation cache {cache_dir() or default_cache_dir()} failed "
                       f"({text.split(': ', 1)[-1][:160]}); compiling without it")
            disable()
            return
        previous(message, category, filename, lineno, file, line)

    show._flapjax = True
    warnings.showwarning = show


def _evict(folder: Path, pattern: str = "*.bin", limit: int = PROGRAMS_MAX_BYTES) -> None:
    """Delete the least recently modified files of ``folder`` while it holds more than ``limit`` bytes."""
    files = []
    for f in folder.glob(pattern):
        with contextlib.suppress(OSError):
            st = f.stat()
            files.append((st.st_mtime, st.st_size, f))
    total = sum(s for _, s, _ in files)
    if total <= limit:
        return
    for _, size, f in sorted(files, key=lambda e: e[0]):
        if total <= limit:
            break
        with contextlib.suppress(OSError):
            f.unlink()
            total -= size
