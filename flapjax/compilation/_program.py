"""The decorator: an ``equinox.filter_jit`` whose traced program is kept on disk across runs."""

from __future__ import annotations

import functools
import pickle
import time

import equinox as eqx
import jax

from .._x64 import require_x64
from . import _prefetch
from ._folder import cache_dir
from ._keys import (_aval, _environment, _for_backend, _module_source, _options_from_key, _options_line, _settings,
                    _token, _tree_sources, _Uncacheable)
from ._store import _MEMORY, _UNEXPORTABLE, _path, _read, _write
from ._timings import Timing, _record


_OPTIONS: dict = {}  # label -> the XLA compile options of a program (part of its key)
_WHAT: dict = {}  # label -> what the program computes, in words (progress notices)

FAST_COMPILE = {"xla_cpu_use_fusion_emitters": False}
"""``compiler_options`` for programs made of one large model differentiated through an ODE loop, or run only
a few times: XLA:CPU's classic emitters instead of its fusion emitters. Measured on the vehicle's wingbeat
programs (quick co-design settings, 2 cores): the root step compiles in 5.0 s instead of 8.9 s
and runs in 0.07 s instead of 0.13 s; its second-derivative program compiles in 15.0 s instead of 17.3 s
and runs as fast (0.29 s). Ignored off the CPU."""


def program(fn=None, *, name: str | None = None, compiler_options: dict | None = None, what: str | None = None):
    """``equinox.filter_jit`` whose traced program is kept on disk across runs.

    Array leaves of the arguments are traced (weakly typed ones as strongly typed arrays of
    their dtype, so that they do not make another program); every other leaf is static, as
    with ``filter_jit``. Called inside another trace, the function is inlined. Outputs must be
    pytrees of arrays (equinox Modules included). Every call is timed into
    :func:`timings` (tracing, compilation and execution apart). ``wrapped.output_shapes(*args)``
    gives the output's ``ShapeDtypeStruct`` tree without running it, from the stored program
    (loaded or traced once, and kept for the call), e.g. for a ``jax.pure_callback``.
    ``wrapped.ahead(*args)`` prepares the call's program in a background thread (a program needed
    later, compiled while other work runs; the call waits for it). Inside a study's stage report
    (:func:`flapjax.progress.stages`) a call that traces and compiles says so as it starts ("compiling
    the wingbeat map, first run only": the bar's text on a terminal, a line otherwise), as does one
    whose stored program takes more than 2 s to load.

    Arguments:
        fn: the function; name: its name in keys and timings (default module.qualname);
            compiler_options: XLA options for its compilation on the CPU (e.g. :data:`FAST_COMPILE`;
            part of its key: a stored program is compiled with them again); what: what it computes, in
            words, for the progress notices (default: its name).

    Returns:
        The wrapped function (``__wrapped__`` is ``fn``).
    """
    if fn is None:
        return functools.partial(program, name=name, compiler_options=compiler_options, what=what)
    label = name or f"{fn.__module__}.{fn.__qualname__}"
    if compiler_options:
        _OPTIONS[label] = dict(compiler_options)
    if what:
        _WHAT[label] = str(what)
    jitted = eqx.filter_jit(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        leaves, treedef = jax.tree_util.tree_flatten((args, kwargs))
        if any(isinstance(x, jax.core.Tracer) for x in leaves):
            return fn(*args, **kwargs)
        require_x64()  # float64 turned off since import: one error, not single-precision numbers
        return _call(fn, jitted, label, args, kwargs, leaves, treedef)

    def output_shapes(*args, **kwargs):
        leaves, treedef = jax.tree_util.tree_flatten((args, kwargs))
        return _output_shapes(fn, jitted, label, args, kwargs, leaves, treedef)

    def ahead(*args, **kwargs):
        leaves, treedef = jax.tree_util.tree_flatten((args, kwargs))
        _ahead(fn, jitted, label, args, kwargs, leaves, treedef)

    wrapper.output_shapes = output_shapes
    wrapper.ahead = ahead
    return wrapper


def _strong(x):
    """A weakly typed array as a strongly typed one of its dtype (a Python scalar turned array must
    not make another program than the float64 array it stands for)."""
    if isinstance(x, jax.Array) and getattr(jax.typeof(x), "weak_type", False):
        return jax.numpy.asarray(x, x.dtype)
    return x


def _resolve(fn, label, args, kwargs, leaves, treedef):
    """A call's ``(args, kwargs, mask, dynamic leaves, static leaves, avals, key or None)``."""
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
                         _settings(), _environment(), _module_source(fn), _tree_sources(treedef, static)]
                        + ([_options_line(_OPTIONS[label])] if label in _OPTIONS else []))
    except _Uncacheable:
        key = None
    return args, kwargs, mask, dyn, static, avals, key


def describe(label: str) -> str:
    """What the program named ``label`` computes, in words (its ``what=``), else its name."""
    return _WHAT.get(label, label)


def _notice(label, key):
    """``(text, after seconds)`` of the progress notice of building a program (:func:`_build`)."""
    what = describe(label)
    if cache_dir() is None:
        return f"compiling {what} (the compilation cache is off)", 0.0
    if key is None or label in _UNEXPORTABLE:
        return f"compiling {what}", 0.0
    path = _path(key)
    if path is not None and path.exists():  # stored: loaded and compiled from XLA's cache, if it is there
        return f"loading {what} from the compilation cache", 2.0
    return f"compiling {what}, first run only", 0.0


def _build(fn, jitted, label, args, kwargs, treedef, mask, static, avals, key):
    """Load (disk) or trace, then compile a call's program, kept in memory:
    ``((compiled, output tree or None), source, trace_s, compile_s)``; said while it runs
    (:func:`flapjax.progress.working`)."""
    from ..progress import working

    text, after = _notice(label, key)
    with working(text, after=after):
        return _build_quietly(fn, jitted, label, args, kwargs, treedef, mask, static, avals, key)


def _build_quietly(fn, jitted, label, args, kwargs, treedef, mask, static, avals, key):
    exported, source, trace_s = None, "uncached", 0.0
    if key is not None and label not in _UNEXPORTABLE and cache_dir() is not None:
        exported, source, trace_s = _exported(fn, label, key, treedef, mask, static, avals)
    options = _options_from_key(key) if key is not None else _for_backend(_OPTIONS.get(label))
    t0 = time.perf_counter()
    if exported is not None:
        exp, out_tree = exported
        entry = (jax.jit(exp.call).lower(*avals).compile(compiler_options=options), out_tree)
    else:
        t_trace = time.perf_counter()
        lowered = jitted.lower(*args, **kwargs)
        trace_s = time.perf_counter() - t_trace
        t0 = time.perf_counter()
        entry = (lowered.compile(compiler_options=options), None)
    compile_s = time.perf_counter() - t0
    if key is not None:
        if len(_MEMORY) >= 256:
            _MEMORY.pop(next(iter(_MEMORY)))
        _MEMORY[key] = entry
    return entry, source, trace_s, compile_s


def _prepare(fn, jitted, label, args, kwargs, leaves, treedef):
    """The compiled entry of a call, from memory, disk or traced and compiled:
    ``(args, kwargs, dynamic leaves, (compiled, output tree or None), source, trace_s, compile_s)``."""
    args, kwargs, mask, dyn, static, avals, key = _resolve(fn, label, args, kwargs, leaves, treedef)
    entry = _MEMORY.get(key) if key is not None else None
    source, trace_s, compile_s = "memory", 0.0, 0.0
    if key is not None and _prefetch._USED:
        _prefetch._note_use(key)
    if key is not None and key in _prefetch._PENDING:  # (an ahead program that finished is in memory already)
        got, seconds = _prefetch._take_prefetched(key)
        if got is not None:
            entry = got
            source, compile_s = "prefetched", seconds
            if isinstance(seconds, tuple):  # prepared by .ahead(): its own trace and compile times
                source, (trace_s, compile_s) = "ahead", seconds
            _MEMORY[key] = entry
    if entry is None:
        entry, source, trace_s, compile_s = _build(fn, jitted, label, args, kwargs, treedef, mask, static, avals,
                                                   key)
    return args, kwargs, dyn, entry, source, trace_s, compile_s


_AHEAD_POOL = None


def _ahead(fn, jitted, label, args, kwargs, leaves, treedef):
    """``wrapped.ahead(*args)``: prepare (load or trace, then compile) the program of this call in a
    background thread while the caller goes on; the call that needs it waits for it (one that comes
    before the thread has started it prepares it itself). Does nothing for a program already in memory,
    loading, or one whose key is not determined (closures). Array leaves stand for their shapes and
    dtypes only (zeros will do)."""
    import concurrent.futures

    global _AHEAD_POOL
    args, kwargs, mask, dyn, static, avals, key = _resolve(fn, label, args, kwargs, leaves, treedef)
    if key is None or key in _MEMORY or key in _prefetch._PENDING:
        return
    if _AHEAD_POOL is None:
        _AHEAD_POOL = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="flapjax-ahead")

    def work():  # the result _take_prefetched hands over: (key, entry, (trace_s, compile_s))
        try:
            entry, _, trace_s, compile_s = _build(fn, jitted, label, args, kwargs, treedef, mask, static, avals, key)
        except Exception:  # the call that needs the program prepares it, and reports what fails
            return None
        return key, entry, (trace_s, compile_s)

    fut = _AHEAD_POOL.submit(work)
    fut.flapjax_ahead = True
    _prefetch._PENDING[key] = fut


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
        from ..progress import debug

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
