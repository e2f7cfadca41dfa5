"""Figures of the control study (:func:`flapjax.control.run`) in the house style of
:mod:`flapjax.plotting`: the controlled time intervals (cf. Vejdani et al. Fig. 8), the aerodynamic
loads during the pitch recovery (cf. Fig. 9), the closed-loop eigenvalues, the recovery errors and the
basin of attraction."""

from __future__ import annotations

import numpy as np

from .. import plotting as P

__all__ = ["figures"]

U_LABELS = ("t_R1", "t_R2", "t_R3", "t_R4", "t_L1", "t_L3")
"""The six controlled time intervals of the split-cycle kinematics (right wing's four, left wing's first
and third; :mod:`flapjax.hover`)."""


def figures(sim, u_star, loads, eig0, eig1, basin_rows, errors) -> dict:
    """``{png: draw(path)}`` of the control study (matplotlib imported only when drawing).

    Arguments:
        sim: the pitch recovery (``u``: per-wingbeat intervals [s]). u_star: the hover intervals [s].
        loads: ``(t [s], F / weight [n, 3], M / (weight · wing length) [n, 3])`` or ``None``.
        eig0, eig1: closed-loop eigenvalues at identity and at the optimised weights.
        basin_rows: ``[{"size", "recovered_fraction"}, ...]`` (empty: no basin figure).
        errors: ``{perturbation: scaled error per wingbeat}``.
    """
    Tref = float(np.sum(np.asarray(u_star)[:4]))

    def intervals(path):
        U = np.asarray(sim["u"]) / Tref
        k = np.arange(1, len(U) + 1)
        fig, ax = P.figure(2, 1, sharex=True, size=(6.6, 6.0), height_ratios=(2.2, 1.0),
                           title="controlled time intervals during a nose-down pitch recovery (cf. Vejdani Fig. 8)")
        for j in range(U.shape[1]):
            P.line(ax[0], k, U[:, j], j, U_LABELS[j], markers=None, drawstyle="steps-post")
        ax[0].set_ylabel(P.label("time interval / T_ref", None))
        ax[0].set_title("(a) the six time intervals of the split-cycle stroke")
        T = U[:, :4].sum(axis=1)
        P.line(ax[1], k, 100 * (T - 1.0), 6, "period T = t_R1 + t_R2 + t_R3 + t_R4", markers=None,
               drawstyle="steps-post", color="k", ls="--")
        ax[1].axhline(0.0, color="0.5", lw=0.7)
        ax[1].set_ylabel(P.label("T / T_ref − 1", "%"))
        ax[1].set_title("(b) the wingbeat period")
        ax[1].set_xlabel(P.label("wingbeat", None))
        P.integer_axis(ax[1])
        P.legend(fig, ncol=4)
        P.save(fig, path)

    def loads_fig(path):
        t, F, M = loads
        fig, ax = P.figure(2, 1, sharex=True, size=(7, 5.6),
                           title="aerodynamic loads during the pitch recovery (cf. Vejdani Fig. 9)")
        for j, c in enumerate("xyz"):
            ax[0].plot(t / Tref, F[:, j], lw=0.9, label=f"{c} component")
            ax[1].plot(t / Tref, M[:, j], lw=0.9, label=f"{c} component")
        ax[0].set_ylabel(P.label("force / body weight", None))
        ax[1].set_ylabel(P.label("moment / (weight × wing length)", None))
        ax[1].set_xlabel(P.label("time t / T_ref", "wingbeats"))
        P.legend(fig)
        P.save(fig, path)

    def eigen(path):
        fig, ax = P.figure(size=(5.4, 5.8), title="closed-loop eigenvalues of A − B K")
        th = np.linspace(0, 2 * np.pi, 300)
        ax.plot(np.cos(th), np.sin(th), color="0.4", ls=":", lw=0.9, label="unit circle")
        ax.plot(eig0.real, eig0.imag, ls="none", marker="o", ms=8, mfc="none", mec=P.COLORS[0], mew=1.3,
                label=f"identity weights, ρ = {np.max(np.abs(eig0)):.3f}")
        ax.plot(eig1.real, eig1.imag, ls="none", marker="x", ms=8, color=P.COLORS[1], mew=1.6,
                label=f"optimised weights, ρ = {np.max(np.abs(eig1)):.3f}")
        ax.set_aspect("equal")
        ax.set_xlabel(P.label("Re λ", None))
        ax.set_ylabel(P.label("Im λ", None))
        P.legend(fig, ncol=1)
        P.save(fig, path)

    def errs(path):
        fig, ax = P.figure(size=(6.6, 4.8), title="closed-loop recoveries: scaled state error per wingbeat")
        for j, (name, e) in enumerate(errors.items()):
            e = np.asarray(e)
            P.line(ax, np.arange(len(e)), np.maximum(e, 1e-12), j, name.replace("_", " "), markers=8)
        ax.axhline(0.01, color="k", ls="--", lw=0.8, label="1 % of the initial error")
        ax.set_yscale("log")
        ax.set_xlabel(P.label("wingbeat", None))
        P.integer_axis(ax)
        ax.set_ylabel(P.label("scaled error / initial error", None))
        P.legend(fig, ncol=3)
        P.save(fig, path)

    def basin_fig(path):
        fig, ax = P.figure(size=(5.6, 4.0), title="basin of attraction")
        P.line(ax, [b["size"] for b in basin_rows], [b["recovered_fraction"] for b in basin_rows], 0,
               "random perturbations recovered")
        P.log_axis(ax, "x")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(P.label("perturbation size (scaled norm)", None))
        ax.set_ylabel(P.label("fraction recovered", None))
        P.save(fig, path)

    out = {"time_intervals.png": intervals, "eigenvalues.png": eigen, "recovery_errors.png": errs}
    if loads is not None:
        out["loads.png"] = loads_fig
    if basin_rows:
        out["basin.png"] = basin_fig
    return out
