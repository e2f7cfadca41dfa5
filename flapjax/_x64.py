"""The float64 guard: flapjax's solvers refuse to run in single precision instead of returning its numbers."""

from __future__ import annotations

import jax

X64_MESSAGE = ("flapjax computes in float64, but JAX's jax_enable_x64 is off (it was turned off after importing "
               "flapjax): call jax.config.update('jax_enable_x64', True) first")


def require_x64() -> None:
    """Raise unless ``jax_enable_x64`` is on: ``import flapjax`` turns it on, and every solver relies on it
    (tolerances of 1e-9 to 1e-15, float64 arrays); a program traced in float32 would return wrong numbers.

    Raises:
        RuntimeError: float64 is off, with :data:`X64_MESSAGE`.
    """
    if not jax.config.jax_enable_x64:
        raise RuntimeError(X64_MESSAGE)
