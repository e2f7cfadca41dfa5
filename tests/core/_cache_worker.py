"""Run by tests/core/test_compilation.py in a fresh process: a few cached programs, results as JSON on stdout.

usage: python _cache_worker.py SCALE [fsize_limit_bytes]
(FLAPJAX_TEST_PREFETCH=1: the calls run inside ``prefetched("worker")``)
"""

import contextlib
import json
import os
import sys

if len(sys.argv) > 2:  # simulate a full disk: writes beyond this size fail with EFBIG
    import resource
    import signal

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    lim = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_FSIZE, (lim, lim))

import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import flapjax  # noqa: E402,F401  (switches the cache on)
from flapjax.compilation import FAST_COMPILE, cache_dir, prefetched, program, timings  # noqa: E402

_OPTIONS_SEEN = []  # the compiler_options of every XLA compile in this process
_compile = jax.stages.Lowered.compile


def _recording_compile(self, compiler_options=None, **kwargs):
    _OPTIONS_SEEN.append(compiler_options)
    return _compile(self, compiler_options=compiler_options, **kwargs)


jax.stages.Lowered.compile = _recording_compile


class Spring(eqx.Module):
    k: jax.Array
    n: int = eqx.field(static=True)


@program
def energy(s: Spring, x, scale: float):
    """A small program with a static Module field and a static float."""
    return {"e": scale * 0.5 * s.k * jnp.sum(jnp.sin(x) ** s.n), "grad": jax.grad(lambda y: jnp.sum(jnp.sin(y) ** s.n))(x)}


@program
def solve(a):
    """A program returning an equinox Module (its tree is stored beside the program)."""
    return Spring(jnp.linalg.solve(a, jnp.ones(a.shape[0])), 3)


@program
def double(a):
    """A program whose output shapes are asked for before it runs."""
    return {"y": 2.0 * a, "s": jnp.sum(a)}


@program(compiler_options=FAST_COMPILE)
def fast(a):
    """A program with compiler options: in its key, and given to every compile of it (traced, loaded, prefetched)."""
    return jnp.cos(a)


scale = float(sys.argv[1])
ahead = prefetched("worker") if os.environ.get("FLAPJAX_TEST_PREFETCH") else contextlib.nullcontext()
with ahead, timings() as log:
    out = energy(Spring(jnp.asarray(2.0), 2), jnp.linspace(0.0, 1.0, 5), scale)
    m = solve(jnp.eye(3) * 4.0)
    with timings() as log3:
        c = fast(jnp.zeros(3))
log = [t for t in log if not t.name.endswith(".fast")]
with timings() as log2:
    shapes = double.output_shapes(jnp.ones((2, 3)))
    d = double(jnp.ones((2, 3)))
print(json.dumps({"e": float(out["e"]), "grad": [float(v) for v in out["grad"]], "solve": [float(v) for v in m.k],
                  "n": m.n, "sources": [t.source for t in log], "trace_s": [t.trace_s for t in log],
                  "shapes": {k: [list(v.shape), str(v.dtype)] for k, v in shapes.items()}, "double": float(d["s"]),
                  "shape_sources": [t.source for t in log2], "fast": [float(v) for v in c],
                  "fast_source": log3[0].source, "options": [o for o in _OPTIONS_SEEN if o],
                  "cache": None if cache_dir() is None else str(cache_dir())}))
