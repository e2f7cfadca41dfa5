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
of every flapjax module and of every other file that defines the function, a class of
its input tree (bases included) or a static callable (a user's problem class), the versions of jax, jaxlib, equinox, diffrax, optimistix,
lineax, optax and numpy, the backend and device count, and the JAX settings that change
tracing (x64, dtype promotion, matmul precision, ``XLA_FLAGS``), and the program's XLA compile options
(``program(compiler_options=...)``, given to every compile of it). The file stores that key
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
the study computes; a call whose program is still loading waits for it. ``wrapped.ahead(*args)``
does the same for one program on a cold run: it traces and compiles it in a background thread (the
vehicle co-design's chain Jacobian, the longest compile, beside everything before its first gradient).
Inside a study's stage report (:func:`flapjax.progress.stages`) a call that traces and compiles says so as
it starts ("compiling <what>, first run only", ``program(what=...)`` naming the program in words), as does
a wait for a program compiling in the background or a stored one loading for more than 2 s.

Programs that compile in under ``FLAPJAX_CACHE_MIN_COMPILE_S`` (default 0.1 s: the tiny
programs of eager operations) are not stored. When the caches are enabled, the least
recently used entries are evicted beyond 2 GiB of compiled and 1 GiB of traced programs. A traced program's output tree is
stored pickled: the folder is trusted like the user's own files.

The folder is ``$FLAPJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/flapjax``, else
``~/.cache/flapjax``; ``FLAPJAX_NO_CACHE=1`` (or ``flapjax --no-cache``) turns both caches
off. ``import flapjax`` enables them (see :func:`enable`); ``flapjax cache info|clear``
shows or empties the folder.
"""

from ._folder import (ENV_DIR, ENV_MIN_COMPILE, ENV_OFF, PROGRAMS_MAX_BYTES, XLA_MAX_BYTES, _enable_from_env,
                      cache_dir, cache_info, clear_cache, default_cache_dir, disable, enable)
from ._prefetch import prefetched
from ._program import FAST_COMPILE, program
from ._timings import Timing, report, summarize, timing_summary, timings

__all__ = ["program", "FAST_COMPILE", "enable", "disable", "cache_dir", "default_cache_dir", "cache_info", "clear_cache",
           "Timing", "timings", "summarize", "timing_summary", "report", "prefetched", "ENV_OFF", "ENV_DIR",
           "ENV_MIN_COMPILE"]
