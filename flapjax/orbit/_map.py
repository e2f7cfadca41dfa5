"""The wingbeat map: what a flying model hands the periodic-orbit core.

A hovering flapping flyer is periodic: one wingbeat takes the state y_k at the section (the start of
the downstroke, or of the drive's waveform) to y_{k+1}. Every model that flies (the prescribed-kinematics
hover body of Vejdani et al. 2022, the motor-driven vehicle) describes that map by one
:class:`AbstractWingbeatMap`; shooting, Floquet multipliers, the per-wingbeat LQR and the closed loop
are written once, over it.

Two parameterisations of the wingbeat's inputs meet here:

* the *control coordinates* c, the unknowns of the hover solve (the hover body's shape coordinates,
  the vehicle's waveform coordinates with the period); the shooting problem uses :meth:`state_scale`,
  :meth:`segments` and :meth:`flow`;
* the *per-wingbeat inputs* v that a controller sets at the section and holds for one wingbeat (the
  hover body's six time segments, the vehicle's waveform parameters and its period); the closed loop
  uses :meth:`step`, :meth:`clip` and :meth:`period`.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp

__all__ = ["AbstractWingbeatMap", "NEUTRAL_STATES"]

NEUTRAL_STATES = (0, 1, 2, 5)
"""x, y, z, yaw: neutral under the hover symmetries (translations and the turn about the vertical)."""


class AbstractWingbeatMap(eqx.Module):
    """One wingbeat of a flying model, as the periodic-orbit core sees it.

    The state is ``[q, q_dot]`` with the body's six coordinates first (x, y, z, roll, pitch, yaw) and
    ``n_states // 2`` coordinates in all, so the neutral generators of the hover symmetries
    (:func:`flapjax.orbit.neutral_directions`) are the same for every model.
    """

    @property
    @abc.abstractmethod
    def n_states(self) -> int:
        """Length of the state at the section."""

    @property
    def n_segments(self) -> int:
        """Shooting segments per wingbeat (1: single shooting)."""
        return 1

    @abc.abstractmethod
    def state_scale(self, c):
        """Scale of each state at the control coordinates c [n_states] (positions, angles, rates / T)."""

    def shift(self):
        """The state's shift over one period (a crank's 2 pi turn), subtracted for the fixed point [n_states]."""
        return jnp.zeros(self.n_states)

    def segments(self, c):
        """The shooting segments at c: a pytree whose leaves lead with ``n_segments`` (default: none)."""
        return jnp.zeros((self.n_segments,))

    @abc.abstractmethod
    def flow(self, y, segment, c):
        """Integrate one shooting segment from y at the control coordinates c: (y_end, status int32)."""

    @abc.abstractmethod
    def step(self, y, v):
        """One wingbeat at the per-wingbeat inputs v: (y_next less :meth:`shift`, status int32)."""

    @abc.abstractmethod
    def clip(self, v, v_star):
        """The inputs within their limits: (v clipped, whether any limit was active)."""

    @abc.abstractmethod
    def period(self, v):
        """The wingbeat period [s] of the per-wingbeat inputs v."""
