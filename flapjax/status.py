"""Per-element numerical status codes shared by every batched result.

Status is an ``int32`` array alongside every batched result, so that solver
trouble is reported per element and never as a silent NaN.
"""

from __future__ import annotations

import enum

import jax.numpy as jnp

__all__ = ["Status", "status_names", "count_status", "combine"]


class Status(enum.IntEnum):
    """Per-element status codes, worst last: ``OK``, ``NOT_CONVERGED``, ``MAX_STEPS``, ``UNSTABLE``, ``INFEASIBLE``,
    ``CANNOT_HOVER``."""
    OK = 0
    NOT_CONVERGED = 1  # steady state / Newton / limit cycle not reached
    MAX_STEPS = 2  # ODE solver hit its step limit or failed
    UNSTABLE = 3  # diverged, non-finite, or not stabilisable
    INFEASIBLE = 4  # constraints cannot be met / geometry does not assemble
    CANNOT_HOVER = 5  # hover needs more than the motor's voltage limit (flapjax.vehicle)


def status_names(codes) -> list[str]:
    """Map an array of codes to their lower-case names (``"ok"``, ``"max_steps"``, ...)."""
    import numpy as np

    return [Status(int(c)).name.lower() for c in np.asarray(codes).ravel()]


def count_status(codes) -> dict[str, int]:
    """Counts of each status name in an array of codes (only non-zero counts)."""
    import collections

    return dict(collections.Counter(status_names(codes)))


def combine(*codes):
    """Element-wise worst (largest) of several status arrays."""
    out = jnp.asarray(codes[0], dtype=jnp.int32)
    for c in codes[1:]:
        out = jnp.maximum(out, jnp.asarray(c, dtype=jnp.int32))
    return out
