"""Per-element numerical status codes shared by every batched result.

Status is an ``int32`` array alongside every batched result, so that solver
trouble is reported per element and never as a silent NaN.
"""

from __future__ import annotations

import enum

import jax.numpy as jnp

__all__ = ["Status", "CAUSES", "status_names", "count_status", "combine", "cut_runs", "recovery_text"]


class Status(enum.IntEnum):
    """Per-element status codes, worst last: ``OK``, ``NOT_CONVERGED``, ``MAX_STEPS``, ``UNSTABLE``, ``INFEASIBLE``,
    ``CANNOT_HOVER``."""
    OK = 0
    NOT_CONVERGED = 1  # steady state / Newton / limit cycle not reached
    MAX_STEPS = 2  # ODE solver hit its step limit or failed
    UNSTABLE = 3  # diverged, non-finite, or not stabilisable
    INFEASIBLE = 4  # constraints cannot be met / geometry does not assemble
    CANNOT_HOVER = 5  # hover needs more than the motor's voltage limit (flapjax.vehicle)


CAUSES = {
    Status.OK: "",
    Status.NOT_CONVERGED: "the iteration did not converge",
    Status.MAX_STEPS: "the ODE solver failed (its step limit, or a failed step)",
    Status.UNSTABLE: "the solution diverged or is not finite",
    Status.INFEASIBLE: "the constraints cannot be met",
    Status.CANNOT_HOVER: "hover needs more than the motor's voltage limit",
}
"""What each status means, in words (a summary's or headline's ``cause`` starts from it)."""


def recovery_text(r: dict, wingbeats: int) -> str:
    """A closed-loop recovery in words for a headline: ``"12 beats to 1 %"``, or why it did not recover.

    Arguments:
        r: a recovery entry (``wingbeats_to_1pct``: ``None`` when not recovered; ``status``).
        wingbeats: the wingbeats simulated.
    """
    n = r.get("wingbeats_to_1pct")
    if n is not None and r.get("status", "ok") == "ok":
        return f"{n} beats to 1 %"
    return f"did not recover to 1 % in {wingbeats} beats ({r.get('status', 'not_recovered')})"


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


def cut_runs(statuses, states: dict, steps: dict, n: int) -> list[dict]:
    """Per-row runs of a batched stepped simulation, each cut after its first failed step.

    Arguments:
        statuses: [b, n] status after each step (a failed step holds the state, so what follows is not a run).
        states: name -> [b, n + 1, ...] (the state before each step and after the last).
        steps: name -> [b, n, ...] (one entry per step).
        n: steps simulated.

    Returns:
        b dicts: each ``states`` entry up to and including the state after the last kept step, each ``steps``
        entry up to it, and ``status`` (that of the last kept step; ``OK`` for no step).
    """
    import numpy as np

    sts = np.asarray(statuses)
    runs = []
    for i in range(sts.shape[0]):
        bad = np.flatnonzero(sts[i] != Status.OK)
        k = int(bad[0]) + 1 if bad.size else int(n)
        run = {name: np.asarray(a)[i, :k + 1] for name, a in states.items()}
        run.update({name: np.asarray(a)[i, :k] for name, a in steps.items()})
        run["status"] = int(sts[i, k - 1]) if k else int(Status.OK)
        runs.append(run)
    return runs
