import os
import sys
import tempfile

import jax

# shared fixtures modules (zd_fixtures, ...) live beside this file; tests sit in per-subsystem folders
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")

# Tests never use the per-user cache (~/.cache/flapjax). The two pytest-xdist workers of one run
# share flapjax's compilation cache (a new folder per run), so a program that both need (work
# stealing splits a file's tests) is traced and compiled once; a run without xdist has no cache.
_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
if _run:
    os.environ["FLAPJAX_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), f"flapjax-pytest-cache-{_run}")
    os.environ.pop("FLAPJAX_NO_CACHE", None)
else:
    os.environ["FLAPJAX_NO_CACHE"] = "1"
