"""Compile once and reuse it: JAX's persistent compilation cache and a cache of traced programs.

A cold command spends most of its time turning Python into XLA programs: *tracing*
(running the Python model under JAX's tracers, then lowering to StableHLO) and
*compiling* (XLA). Two caches, in one per-user folder, keep both across runs:

- **compiled programs**: JAX's persistent compilation cache (``jax_compilation_cache_dir``),
  keyed by JAX on the HLO module, the compile options, the backend and the versions;
- **traced programs**: every API-edge function decorated with :func:`program` is exported
  (:mod:`jax.export`) once per static structure and input shapes, and its serialized
  StableHLO is stored. A rerun loads it instead of tracing, and XLA's cache serves the
  compiled code, so it compiles nothing.

An entry never serves a different program. The key of a traced program holds the
function's qualified name, the input tree (with every static field of every equinox
Module), each static leaf, the shape and dtype of each array leaf, a hash of the source
of every flapjax module, the versions of jax, jaxlib, equinox, diffrax, optimistix,
lineax, optax and numpy, the backend and device count, and the JAX settings that change
tracing (x64, dtype promotion, matmul precision, ``XLA_FLAGS``). The file stores that key
and a SHA-256 of its payload; both are checked before the payload is deserialized.
Functions of closures or lambdas, whose behaviour their name does not capture, are
never stored (they are compiled in-process as usual).

A full, read-only or corrupted cache degrades to compiling: the first problem prints one
warning line; a failed write (full or read-only folder) or a failed read of JAX's cache
switches both caches off for the rest of the process, and a corrupted traced program is
removed and traced again.

Loading a stored program also takes time (deserializing XLA's code: 0.1-0.5 s for a big one).
:func:`prefetched` (around every command's study) loads, in a background thread, the programs
that the previous run of the same command and config used, in the order it used them, while
the study computes; a call whose program is still loading waits for it.

Programs that compile in under ``FLAPJAX_CACHE_MIN_COMPILE_S`` (default 0.1 s: the tiny
programs of eager operations) are not stored. When the caches are enabled, the least
recently used entries are evicted beyond 2 GiB of compiled and 1 GiB of traced programs. A traced program's output tree is
stored pickled: the folder is trusted like the user's own files.

The folder is ``$FLAPJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/flapjax``, else
``~/.cache/flapjax``; ``FLAPJAX_NO_CACHE=1`` (or ``flapjax --no-cache``) turns both caches
off. ``import flapjax`` enables them (see :func:`enable`); ``flapjax cache info|clear``
shows or empties the folder.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
import pickle
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

__all__ = ["program", "enable", "disable", "cache_dir", "default_cache_dir", "cache_info", "clear_cache",
           "Timing", "timings", "summarize", "timing_summary", "report", "prefetched", "ENV_OFF", "ENV_DIR",
           "ENV_MIN_COMPILE"]

ENV_OFF = "FLAPJAX_NO_CACHE"
"""Environment variable that turns both caches off when set to 1."""
ENV_DIR = "FLAPJAX_CACHE_DIR"
"""Environment variable overriding the cache folder."""
ENV_MIN_COMPILE = "FLAPJAX_CACHE_MIN_COMPILE_S"
"""Environment variable: programs compiling faster than this many seconds are not stored (default 0.1)."""
_MAGIC = b"flapjax-program-v2\n"
XLA_MAX_BYTES = 2 << 30  # compiled programs: the least recently written are deleted beyond this (at enable)
PROGRAMS_MAX_BYTES = 1 << 30  # traced programs: the least recently used are deleted beyond this (at enable)

_lock = threading.Lock()
_state = {"dir": None, "warned": False}
_MEMORY: dict = {}  # key -> (compiled, output tree of a cached program, or None: compiled in-process)
_UNEXPORTABLE: set = set()  # function names whose export failed once (compiled in-process from then on)
_RECORDERS: list = []
_PENDING: dict = {}  # key -> Future of (compiled, output tree, load seconds) or None, loaded by :func:`prefetched`
_USED: list = []  # lists of the cache file names that the :func:`prefetched` blocks use, in order of first use


# ----------------------------------------------------------------------------- the folder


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
    """Entries and bytes of the cache folder (default: the active or default one)."""
    root = Path(directory) if directory is not None else (cache_dir() or default_cache_dir())
    out = {"dir": str(root), "enabled": cache_dir() is not None}
    for sub in ("programs", "xla"):
        files = [f for f in (root / sub).glob("*") if f.is_file()] if (root / sub).is_dir() else []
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
    _MEMORY.clear()
    return before


def _warn_once(msg: str) -> None:
    with _lock:
        if _state["warned"]:
            return
        _state["warned"] = True
    print(f"warning: {msg}", file=sys.stderr)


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


# ----------------------------------------------------------------------------- keys


@functools.cache
def _environment() -> str:
    """The part of every key that is fixed for the process: sources, versions, backend, settings."""
    from importlib import metadata

    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent
    for f in sorted(pkg.rglob("*.py")):
        h.update(str(f.relative_to(pkg)).encode())
        h.update(f.read_bytes())
    versions = []
    for name in ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax", "optax", "numpy"):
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


# ----------------------------------------------------------------------------- timings


@dataclasses.dataclass
class Timing:
    """One call of a :func:`program`.

    Fields:
        name: the function; source: ``"memory"`` (compiled earlier in this process),
            ``"disk"`` (traced program loaded from the cache), ``"prefetched"`` (loaded from the
            cache in the background by :func:`prefetched`), ``"traced"`` (traced now and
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
    """Totals of a :func:`timings` list: ``trace_s``, ``compile_s``, ``run_s``, ``programs``, ``from_cache``."""
    return {"trace_s": round(sum(t.trace_s for t in log), 3), "compile_s": round(sum(t.compile_s for t in log), 3),
            "run_s": round(sum(t.run_s for t in log), 3), "programs": len(log),
            "from_cache": sum(t.source in ("memory", "disk", "prefetched") for t in log)}


def timing_summary(log) -> dict:
    """:func:`summarize` plus the cache folder in use (``summary.json`` key ``timing``)."""
    out = summarize(log)
    out["cache"] = str(cache_dir()) if cache_dir() is not None else None
    return out


def report(log) -> None:
    """One line, tracing + compilation against execution; each program's with ``--verbose``."""
    from .progress import debug, info

    if not log:
        return
    s = summarize(log)
    info(f"timing: compile {s['trace_s'] + s['compile_s']:.1f} s (tracing {s['trace_s']:.1f} s), "
         f"run {s['run_s']:.1f} s; {s['programs']} program calls, {s['from_cache']} without tracing")
    for t in log:
        debug(f"  {t.name}: {t.source}, trace {t.trace_s:.2f} s, compile {t.compile_s:.2f} s, run {t.run_s:.2f} s")


def _record(t: Timing) -> None:
    for log in _RECORDERS:
        log.append(t)


# ----------------------------------------------------------------------------- prefetch


def _manifest(name: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / "programs" / (hashlib.sha256(name.encode()).hexdigest()[:32] + ".used")


def _note_use(key: str) -> None:
    path = _path(key)
    if path is not None:
        for used in _USED:
            if path.name not in used:
                used.append(path.name)


def _stored_key(path: Path) -> str | None:
    """The key a stored program's file names (its header), or ``None``."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(_MAGIC) + 8)
            if not head.startswith(_MAGIC):
                return None
            return f.read(int.from_bytes(head[len(_MAGIC):], "little")).decode()
    except (OSError, UnicodeDecodeError):
        return None


def _load(path: Path, key: str):
    """``(key, (compiled, output tree), load seconds)`` of a stored program, or ``None``."""
    t0 = time.perf_counter()
    try:
        got = _read(path, key)
        if got is None:
            return None
        exp, tree = got
        return key, (jax.jit(exp.call).lower(*exp.in_avals).compile(), tree), time.perf_counter() - t0
    except Exception:  # whatever fails here is loaded (or reported) by the call that needs it
        return None


def _take_prefetched(key: str):
    """``(entry, load seconds)`` of a prefetched program (waiting while it loads), or ``(None, 0)``."""
    fut = _PENDING.pop(key, None)
    if fut is None or fut.cancel():
        return None, 0.0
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
            with contextlib.suppress(OSError):
                tmp = manifest.with_suffix(f".tmp{os.getpid()}")
                tmp.write_text("\n".join(used) + "\n")
                os.replace(tmp, manifest)


# ----------------------------------------------------------------------------- the decorator


def program(fn=None, *, name: str | None = None):
    """``equinox.filter_jit`` whose traced program is kept on disk across runs.

    Array leaves of the arguments are traced (weakly typed ones as strongly typed arrays of
    their dtype, so that they do not make another program); every other leaf is static, as
    with ``filter_jit``. Called inside another trace, the function is inlined. Outputs must be
    pytrees of arrays (equinox Modules included). Every call is timed into
    :func:`timings` (tracing, compilation and execution apart). ``wrapped.output_shapes(*args)``
    gives the output's ``ShapeDtypeStruct`` tree without running it, from the stored program
    (loaded or traced once, and kept for the call), e.g. for a ``jax.pure_callback``.

    Arguments:
        fn: the function; name: its name in keys and timings (default module.qualname).

    Returns:
        The wrapped function (``__wrapped__`` is ``fn``).
    """
    if fn is None:
        return functools.partial(program, name=name)
    label = name or f"{fn.__module__}.{fn.__qualname__}"
    jitted = eqx.filter_jit(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        leaves, treedef = jax.tree_util.tree_flatten((args, kwargs))
        if any(isinstance(x, jax.core.Tracer) for x in leaves):
            return fn(*args, **kwargs)
        return _call(fn, jitted, label, args, kwargs, leaves, treedef)

    def output_shapes(*args, **kwargs):
        leaves, treedef = jax.tree_util.tree_flatten((args, kwargs))
        return _output_shapes(fn, jitted, label, args, kwargs, leaves, treedef)

    wrapper.output_shapes = output_shapes
    return wrapper


def _strong(x):
    """A weakly typed array as a strongly typed one of its dtype (a Python scalar turned array must
    not make another program than the float64 array it stands for)."""
    if isinstance(x, jax.Array) and getattr(jax.typeof(x), "weak_type", False):
        return jax.numpy.asarray(x, x.dtype)
    return x


def _prepare(fn, jitted, label, args, kwargs, leaves, treedef):
    """The compiled entry of a call, from memory, disk or traced and compiled:
    ``(args, kwargs, dynamic leaves, (compiled, output tree or None), source, trace_s, compile_s)``."""
    mask = [eqx.is_array(x) for x in leaves]
    if any(m and getattr(jax.typeof(x), "weak_type", False) for x, m in zip(leaves, mask)):
        leaves = [_strong(x) if m else x for x, m in zip(leaves, mask)]
        args, kwargs = jax.tree_util.tree_unflatten(treedef, leaves)
    dyn = [x for x, m in zip(leaves, mask) if m]
    static = [x for x, m in zip(leaves, mask) if not m]
    avals = [_aval(x) for x in dyn]
    tree_text = str(treedef)
    try:
        if " at 0x" in tree_text or "..." in tree_text:  # a static field whose text does not determine it
            raise _Uncacheable(label)
        key = "\n".join([label, tree_text, ";".join(_token(s) for s in static),
                         ";".join(f"{a.shape}{a.dtype}{'w' if a.weak_type else ''}" for a in avals),
                         _settings(), _environment(), _module_source(fn)])
    except _Uncacheable:
        key = None
    entry = _MEMORY.get(key) if key is not None else None
    source, trace_s, compile_s = "memory", 0.0, 0.0
    if key is not None and _USED:
        _note_use(key)
    if entry is None and key is not None and key in _PENDING:
        entry, compile_s = _take_prefetched(key)
        if entry is not None:
            source = "prefetched"
            _MEMORY[key] = entry
    if entry is None:
        exported, source, trace_s = None, "uncached", 0.0
        if key is not None and label not in _UNEXPORTABLE and cache_dir() is not None:
            exported, source, trace_s = _exported(fn, label, key, treedef, mask, static, avals)
        t0 = time.perf_counter()
        if exported is not None:
            exp, out_tree = exported
            entry = (jax.jit(exp.call).lower(*avals).compile(), out_tree)
        else:
            t_trace = time.perf_counter()
            lowered = jitted.lower(*args, **kwargs)
            trace_s = time.perf_counter() - t_trace
            t0 = time.perf_counter()
            entry = (lowered.compile(), None)
        compile_s = time.perf_counter() - t0
        if key is not None:
            if len(_MEMORY) >= 256:
                _MEMORY.pop(next(iter(_MEMORY)))
            _MEMORY[key] = entry
    return args, kwargs, dyn, entry, source, trace_s, compile_s


def _call(fn, jitted, label, args, kwargs, leaves, treedef):
    args, kwargs, dyn, (compiled, out_tree), source, trace_s, compile_s = _prepare(fn, jitted, label, args, kwargs,
                                                                                  leaves, treedef)
    t0 = time.perf_counter()
    if out_tree is not None:
        out = jax.tree_util.tree_unflatten(out_tree, jax.block_until_ready(compiled(*dyn)))
    else:
        out = jax.block_until_ready(compiled(*args, **kwargs))
    _record(Timing(label, source, trace_s, compile_s, time.perf_counter() - t0))
    return out


def _output_shapes(fn, jitted, label, args, kwargs, leaves, treedef):
    """The output's ``jax.ShapeDtypeStruct`` tree without running: the call's program is prepared (loaded or
    traced and compiled, and kept for the call that follows); a program that is not exported is traced
    by ``jax.eval_shape``."""
    args, kwargs, dyn, (compiled, out_tree), source, trace_s, compile_s = _prepare(fn, jitted, label, args, kwargs,
                                                                                  leaves, treedef)
    _record(Timing(label, source, trace_s, compile_s, 0.0))
    if out_tree is None:
        return jax.eval_shape(fn, *args, **kwargs)
    return jax.tree_util.tree_unflatten(out_tree, [jax.ShapeDtypeStruct(o.shape, o.dtype) for o in
                                                   jax.tree_util.tree_leaves(compiled.out_info)])


def _path(key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / "programs" / (hashlib.sha256(key.encode()).hexdigest() + ".bin")


def _exported(fn, label, key, treedef, mask, static, avals):
    """``((Exported, output tree) or None, source, trace seconds)``: from the disk cache, else
    traced (and stored). The exported program returns the output's leaves; the output tree is
    kept beside it (pickled, with equinox's MISSING sentinel kept as the one object)."""
    path = _path(key)
    if path is not None and path.exists():
        got = _read(path, key)
        if got is not None:
            return got, "disk", 0.0
    out_tree = {}

    def flat(*dyn):
        it_d, it_s = iter(dyn), iter(static)
        a, k = jax.tree_util.tree_unflatten(treedef, [next(it_d) if m else next(it_s) for m in mask])
        leaves, out_tree["tree"] = jax.tree_util.tree_flatten(fn(*a, **k))
        return leaves

    t0 = time.perf_counter()
    try:
        exp = jax.export.export(jax.jit(flat))(*avals)
        payload = bytes(exp.serialize()) if path is not None else None
    except Exception as e:  # host callbacks, non-array outputs, ...: compile in-process instead
        from .progress import debug

        debug(f"compilation: {label} is not exportable ({type(e).__name__}: {str(e)[:120]}); not cached")
        _UNEXPORTABLE.add(label)
        return None, "uncached", 0.0
    trace_s = time.perf_counter() - t0
    tree = out_tree["tree"]
    if path is not None:
        try:
            tree_bytes = pickle.dumps(tree)
            ok = pickle.loads(tree_bytes) == tree
        except Exception:
            ok = False
        if ok:
            _write(path, key, tree_bytes, payload)
    return (exp, tree), "traced", trace_s


def _read(path: Path, key: str):
    try:
        data = path.read_bytes()
        if not data.startswith(_MAGIC):
            raise ValueError("not a flapjax program")
        pos = len(_MAGIC)
        n = int.from_bytes(data[pos:pos + 8], "little")
        stored_key = data[pos + 8:pos + 8 + n].decode()
        pos += 8 + n
        if stored_key != key:
            return None  # a hash collision: never serve another program
        digest, body = data[pos:pos + 32], data[pos + 32:]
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
