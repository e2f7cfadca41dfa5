"""The key of a traced program: everything that determines it, as text (or :class:`_Uncacheable`)."""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from pathlib import Path

import jax
import numpy as np


# The libraries whose versions are in every key (so their files need no hash of their own)
_VERSIONED = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax", "optax", "numpy")
# Top-level packages whose files a key does not hash: flapjax's sources and those versions are in every key
_NOT_HASHED = frozenset({"flapjax", *_VERSIONED, *sys.stdlib_module_names})


def _sources() -> tuple[Path, list[Path]]:
    """The flapjax package folder and every Python source in it (all of them are in every key)."""
    pkg = Path(__file__).resolve().parents[1]
    return pkg, sorted(pkg.rglob("*.py"))


@functools.cache
def _environment() -> str:
    """The part of every key that is fixed for the process: sources, versions, backend, settings."""
    from importlib import metadata

    h = hashlib.sha256()
    pkg, files = _sources()
    for f in files:
        h.update(str(f.relative_to(pkg)).encode())
        h.update(f.read_bytes())
    versions = []
    for name in _VERSIONED:
        try:
            versions.append(f"{name}={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{name}=?")
    return "|".join([h.hexdigest(), *versions, jax.default_backend(), str(jax.device_count()),
                     str(jax.process_count()), os.environ.get("XLA_FLAGS", ""),
                     "EQX_ON_ERROR=" + _equinox_on_error()])


def _equinox_on_error() -> str:
    """equinox's runtime-error mode as read when it was imported (it changes what a traced program holds)."""
    try:
        from equinox._config import EQX_ON_ERROR
    except ImportError:  # pragma: no cover - another equinox layout
        return os.environ.get("EQX_ON_ERROR", "raise")
    return str(EQX_ON_ERROR)


@functools.cache
def _module_source(fn) -> str:
    """A hash of the file defining ``fn`` when it is not part of flapjax (whose sources are all in the key)."""
    import inspect

    mod = getattr(fn, "__module__", "") or ""
    if mod == "flapjax" or mod.startswith("flapjax."):
        return ""
    try:
        return hashlib.sha256(Path(inspect.getsourcefile(inspect.unwrap(fn))).read_bytes()).hexdigest()
    except (TypeError, OSError) as e:
        raise _Uncacheable(f"no source for {mod}") from e


@functools.lru_cache(maxsize=None)
def _file_hash(module: str) -> str:
    """A hash of the file of a loaded module (its source does not change under a running process)."""
    f = getattr(sys.modules.get(module), "__file__", None)
    if not f:
        raise _Uncacheable(f"no source for {module}")
    return hashlib.sha256(Path(f).read_bytes()).hexdigest()[:24]


def _tree_sources(treedef, static) -> str:
    """Hashes of the files outside flapjax (and the versioned libraries and the standard library) that define
    the classes of a call's pytree nodes (with their bases) and its static callables: a user's problem class
    whose source changed must not find the program of the old one."""
    mods, todo = set(), [treedef]
    while todo:
        td = todo.pop()
        nd = td.node_data()
        if nd is not None:
            mods.update(getattr(c, "__module__", None) for c in getattr(nd[0], "__mro__", ()))
        todo.extend(td.children())
    mods.update(getattr(x, "__module__", None) for x in static if callable(x))
    own = sorted(m for m in mods if m and m.split(".")[0] not in _NOT_HASHED)
    return ";".join(f"{m}:{_file_hash(m)}" for m in own)


def _settings() -> str:
    c = jax.config
    return f"x64={c.jax_enable_x64}|promotion={c.jax_numpy_dtype_promotion}|matmul={c.jax_default_matmul_precision}"


class _Uncacheable(Exception):
    pass


def _token(x) -> str:
    """A static leaf as text that determines it, or :class:`_Uncacheable`."""
    if x is None or isinstance(x, (bool, int, float, complex, str, bytes)):
        return f"{type(x).__name__}:{x!r}"
    if isinstance(x, functools.partial):
        return (f"partial({_token(x.func)};{','.join(_token(a) for a in x.args)};"
                f"{','.join(f'{k}={_token(v)}' for k, v in sorted(x.keywords.items()))})")
    if callable(x) and hasattr(x, "__qualname__") and hasattr(x, "__module__"):
        q = x.__qualname__
        if "<lambda>" in q or "<locals>" in q or getattr(x, "__closure__", None):
            raise _Uncacheable(q)
        return f"fn:{x.__module__}.{q}"
    if isinstance(x, (tuple, list)):
        return f"{type(x).__name__}({','.join(_token(e) for e in x)})"
    if isinstance(x, np.dtype) or (isinstance(x, type) and issubclass(x, np.generic)):
        return f"dtype:{np.dtype(x).str}"
    raise _Uncacheable(type(x).__name__)


def _aval(x):
    a = jax.typeof(x)
    return jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=bool(getattr(a, "weak_type", False)))


_OPTIONS_PREFIX = "compiler_options:"


def _options_line(options: dict | None) -> str:
    """A program's XLA compile options as one line of its key (empty: none)."""
    return "" if not options else _OPTIONS_PREFIX + ",".join(f"{k}={options[k]!r}" for k in sorted(options))


def _for_backend(options: dict | None) -> dict | None:
    """XLA:CPU compile options apply on the CPU only (None elsewhere)."""
    return options if options and jax.default_backend() == "cpu" else None


def _options_from_key(key: str | None) -> dict | None:
    """The compile options a key's :func:`_options_line` holds (:func:`_for_backend`), or None."""
    import ast

    for line in (key or "").split("\n"):
        if line.startswith(_OPTIONS_PREFIX):
            return _for_backend({k: ast.literal_eval(v) for k, v in
                                 (kv.split("=", 1) for kv in line[len(_OPTIONS_PREFIX):].split(","))})
    return None
