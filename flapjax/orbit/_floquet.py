"""Floquet multipliers of a hovering limit cycle and the generators of its symmetries (Vejdani et al. Sec. 4)."""

from __future__ import annotations

import numpy as np

from ._map import NEUTRAL_STATES

__all__ = ["neutral_directions", "floquet_multipliers"]


def neutral_directions(y_star):
    """Generators of the hover symmetries at y*: translations in x, y, z and yaw about the global z axis.

    The state is ``[q, q_dot]`` with n = len(y*) / 2 coordinates, the body's (x, y, z, roll, pitch, yaw)
    first. Yaw by an angle ψ turns the position (x, y) and the velocity (x_dot, y_dot) about z and adds
    ψ to the yaw angle; nothing else moves.

    Returns:
        [4, len(y*)]; each is an eigenvector of dP/dy with multiplier 1.
    """
    y = np.asarray(y_star)
    n = y.shape[0] // 2
    V = np.zeros((4, y.shape[0]))
    V[0, 0] = V[1, 1] = V[2, 2] = 1.0
    V[3, [0, 1, 5, n, n + 1]] = [-y[1], y[0], 1.0, -y[n + 1], y[n]]
    return V


def floquet_multipliers(A, y_star) -> dict:
    """Floquet multipliers: the eigenvalues of the monodromy matrix A = dP/dy at the fixed point y*.

    Returns:
        dict ``multipliers`` complex, by decreasing modulus; ``neutral`` bool, the four nearest 1 (they
        belong to x, y, z and yaw, :data:`NEUTRAL_STATES`); ``neutral_residual``: max |A v - v| over the
        symmetry generators v of :func:`neutral_directions` (zero up to round-off on a true cycle);
        ``A``.
    """
    A = np.asarray(A)
    lam = np.linalg.eigvals(A)
    lam = lam[np.argsort(-np.abs(lam), kind="stable")]
    neutral = np.zeros(lam.shape[0], bool)
    neutral[np.argsort(np.abs(lam - 1.0), kind="stable")[:len(NEUTRAL_STATES)]] = True
    V = neutral_directions(y_star)
    return dict(multipliers=lam, neutral=neutral, neutral_residual=float(np.max(np.abs(V @ A.T - V))), A=A)
