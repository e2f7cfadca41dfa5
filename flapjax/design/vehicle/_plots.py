"""The vehicle design sweep's figure in the house style of :mod:`flapjax.plotting` (no pyplot, no global
backend): hover power against the closed-loop spectral radius, with its Pareto front."""

from __future__ import annotations

import numpy as np

from ... import plotting as P

__all__ = ["vehicle_pareto"]


def vehicle_pareto(power, rho, ok, candidates, front, rho_max, path, marks=()) -> None:
    """Hover power against the closed-loop spectral radius of a vehicle sweep, with its Pareto front.

    Arguments:
        power, rho: per design [W], [-]. ok: hovering designs; candidates: those within the stroke, voltage
        and current limits; front: the non-dominated candidates. rho_max: the limit (dashed).
        marks: ((label, rho, power, style), ...) extra points (the co-design optimum, the sequential design);
            ``style`` a matplotlib format string (``"r*"``), drawn large with a black edge.
    """
    power, rho = np.asarray(power), np.asarray(rho)
    ok, candidates, front = (np.asarray(a, bool) for a in (ok, candidates, front))
    fig, ax = P.figure(size=(6.8, 5.2),
                       title=f"vehicle sweep: {int(ok.sum())} hovering designs, {int(front.sum())} on the front")
    ax.scatter(rho[ok & ~candidates], power[ok & ~candidates], s=10, marker="x", c="0.6", lw=0.7,
               label="hovers, outside the stroke, voltage or current limit")
    ax.scatter(rho[candidates], power[candidates], s=12, marker="o", c=P.COLORS[0], alpha=0.5, lw=0,
               label="within the stroke, voltage and current limits")
    i = np.flatnonzero(front)
    i = i[np.argsort(rho[i])]
    ax.step(rho[i], power[i], where="post", color=P.COLORS[1], lw=1.6, ls="-", label="Pareto front")
    ax.plot(rho[i], power[i], ls="none", marker="s", ms=4.5, color=P.COLORS[1], zorder=3)
    ax.axvline(rho_max, ls="--", color="k", lw=1, label=f"limit ρ_max = {rho_max:g}")
    for label, r, p, fmt in marks:
        ax.plot([r], [p], fmt, ms=13 if "*" in fmt else 9, mec="k", label=label, zorder=4)
    ax.set_xlabel(P.label("closed-loop spectral radius per wingbeat ρ (best LQR weight candidate)", None))
    ax.set_ylabel(P.label("hover power, both motors", "W"))
    P.log_axis(ax, "y")
    P.legend(fig, ncol=2)
    P.save(fig, path)
