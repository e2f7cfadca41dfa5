import os
import sys
import tempfile

import jax

# shared fixtures modules (zd_fixtures, ...) live beside this file; tests sit in per-subsystem folders
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")

# The two pytest-xdist workers of one run share a compilation cache (a new folder per run), so a
# program that both compile (work stealing splits a file's tests) is compiled once. JAX keys every
# entry by the program itself, so an entry never serves a different program.
_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
if _run:
    jax.config.update("jax_compilation_cache_dir", os.path.join(tempfile.gettempdir(), f"flapjax-pytest-xla-{_run}"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
