"""Importing flapjax changes nothing outside flapjax (bar the documented float64 switch), and solver
trouble inside a program is a NaN whatever equinox's error mode is.

Each check runs in a fresh interpreter (``subprocess``): what an import does is only visible there.
"""

import json
import os
import subprocess
import sys

import pytest

SUBPACKAGES = ("actuator", "linkage", "hover", "vehicle", "orbit", "control", "design", "optimize", "config", "study",
               "status", "sharding", "chunks", "io", "linalg", "compilation", "benchmark", "cli")


def _fresh(code: str, env_drop=("EQX_ON_ERROR", "FLAPJAX_BATCHED_LAPACK"), **env_set) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in env_drop}
    env.update(env_set)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_import_sets_no_other_library_setting_and_starts_no_backend():
    """``import flapjax`` and every subpackage: ``EQX_ON_ERROR`` and matplotlib's backend as they were,
    and JAX's backend not initialised (no array created at import: module constants and Module
    defaults are NumPy or built on first use), so ``jax.distributed`` can still be joined."""
    code = f"""
import importlib, json, os, sys
import matplotlib
backend_before = matplotlib.get_backend()
import flapjax
for name in {SUBPACKAGES!r}:
    importlib.import_module("flapjax." + name)
from jax._src import xla_bridge
import jax
print(json.dumps(dict(eqx=os.environ.get("EQX_ON_ERROR"), mpl_before=backend_before, mpl=matplotlib.get_backend(),
                      backends=xla_bridge.backends_are_initialized(), x64=bool(jax.config.jax_enable_x64))))
"""
    got = _fresh(code)
    assert got["eqx"] is None, got
    assert got["mpl"] == got["mpl_before"], got
    assert got["backends"] is False, "importing flapjax initialised JAX's backend (an array made at import)"
    assert got["x64"] is True  # the documented switch


def test_float64_turned_off_after_import_is_a_clear_error():
    """A user who turns float64 off gets one RuntimeError naming the switch from a compiled flapjax program
    and from the DARE, not single-precision numbers."""
    code = """
import json
import flapjax, jax, numpy as np
from flapjax.compilation import program
from flapjax.control import dlqr

@program
def double(x):
    return 2 * x

jax.config.update("jax_enable_x64", False)
msgs = []
for call in (lambda: dlqr(np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1)), lambda: double(np.ones(3))):
    try:
        call()
        msgs.append(None)
    except RuntimeError as e:
        msgs.append(str(e))
print(json.dumps(msgs))
"""
    msgs = _fresh(code)
    assert len(msgs) == 2 and all(m is not None and "jax_enable_x64" in m and "\n" not in m for m in msgs), msgs


@pytest.mark.slow
def test_a_failed_implicit_derivative_is_nan_not_an_exception():
    """With equinox's default mode (``EQX_ON_ERROR`` unset: raise), the implicit derivative of a root through
    :class:`flapjax.linalg.ImplicitAdjoint` matches the closed form, a singular one is non-finite (no
    exception), and the program holds no host callback (so the compilation cache can store it);
    optimistix's own adjoint holds one (what the check would catch)."""
    code = """
import json
import jax, jax.numpy as jnp, optimistix as optx
import flapjax
from flapjax.linalg import ImplicitAdjoint

def root(theta, p, adjoint):  # y^3 + p y - theta = 0, from y0 = theta (singular at theta = p = 0)
    return optx.root_find(lambda y, a: y ** 3 + a[1] * y - a[0], optx.Newton(rtol=1e-13, atol=1e-13), theta,
                          args=(theta, p), throw=False, adjoint=adjoint, max_steps=100).value

out = {}
for name, adj in (("ours", ImplicitAdjoint()), ("optimistix", optx.ImplicitAdjoint())):
    g = jax.jit(jax.grad(lambda t, p: root(t, p, adj)))
    out[name + "_callback"] = "callback" in g.lower(2.0, 1.0).as_text()
ours = ImplicitAdjoint()
g = jax.jit(jax.grad(lambda t, p: root(t, p, ours), argnums=(0, 1)))
y = float(root(2.0, 1.0, ours))
out["y"] = y
out["grad"] = [float(v) for v in g(2.0, 1.0)]
out["hessian"] = float(jax.jit(jax.grad(jax.grad(lambda t: root(t, 1.0, ours))))(2.0))
out["singular"] = [float(v) for v in g(0.0, 0.0)]
print(json.dumps(out))
"""
    got = _fresh(code)
    assert got["ours_callback"] is False and got["optimistix_callback"] is True, got
    y = got["y"]
    assert abs(y ** 3 + y - 2.0) < 1e-12
    # dy/dtheta = 1 / (3 y^2 + p), dy/dp = -y / (3 y^2 + p); d2y/dtheta2 = -6 y (dy/dtheta)^3
    d = 3 * y ** 2 + 1.0
    assert abs(got["grad"][0] - 1 / d) < 1e-12 and abs(got["grad"][1] + y / d) < 1e-12, got
    assert abs(got["hessian"] + 6 * y / d ** 3) < 1e-12, got
    assert not all(abs(v) < float("inf") for v in got["singular"]), got  # inf or NaN, not an exception
