import os
import sys
import tempfile

# The suite is compile-bound: XLA's backend at -O0 compiles about a quarter faster, and every
# check here compares against its own reference at tolerances far above code-generation effects.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()

import jax  # noqa: E402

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
    os.environ["FLAPJAX_CACHE_MIN_COMPILE_S"] = "1.0"  # only what is worth sharing: no eager-op programs
    os.environ.pop("FLAPJAX_NO_CACHE", None)
else:
    os.environ["FLAPJAX_NO_CACHE"] = "1"


def pytest_collection_modifyitems(config, items):
    """The CLI/subprocess and docs lanes (markers ``cli``, ``docs``) sit outside the fast lane: they count as slow."""
    import pytest

    for item in items:
        if item.get_closest_marker("cli") or item.get_closest_marker("docs"):
            item.add_marker(pytest.mark.slow)
