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
# share flapjax's program store (a new folder per run), so a program that both need (the scheduler
# splits a file's tests) is traced once; a run without xdist has no cache. They do not share XLA's
# executables: serialising an executable for JAX's persistent cache aborted a worker now and then
# (``put_executable_and_time``, in a long run of the suite at -O0; not reproduced alone).
_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
if _run:
    os.environ["FLAPJAX_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), f"flapjax-pytest-cache-{_run}")
    os.environ["FLAPJAX_CACHE_MIN_COMPILE_S"] = "1e9"  # no executable is written to JAX's cache
    os.environ.pop("FLAPJAX_NO_CACHE", None)
else:
    os.environ["FLAPJAX_NO_CACHE"] = "1"


# The lanes of their own: not in a plain ``pytest`` run (the README's command and CI's), run by name.
LANES = ("cli", "docs", "study")


def pytest_addoption(parser):
    parser.addoption("--all-lanes", action="store_true",
                     help="also run the cli, docs and study lanes (a plain run leaves them out)")


def pytest_collection_modifyitems(config, items):
    """The lanes: ``slow`` marks what the fast lane (``-m "not slow"``) leaves out; ``cli`` (a command end
    to end, in another process or on a terminal), ``docs`` (the site build, the guides' examples) and
    ``study`` (a shipped config's study) count as slow and sit outside a plain run too, unless ``-m``
    names what to run, a test file or test is named on the command line, or ``--all-lanes`` is given."""
    import pytest

    for item in items:
        if any(item.get_closest_marker(m) for m in LANES):
            item.add_marker(pytest.mark.slow)
    named = any(a.split("::")[0].endswith(".py") for a in config.args)
    if config.getoption("markexpr") or named or config.getoption("all_lanes"):
        return
    keep, out = [], []
    for item in items:
        (out if any(item.get_closest_marker(m) for m in LANES) else keep).append(item)
    if out:
        config.hook.pytest_deselected(items=out)
        items[:] = keep


def pytest_report_header(config):
    return "lanes: a plain run leaves out -m cli, -m docs and -m study (--all-lanes runs everything)"
