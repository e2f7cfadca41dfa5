"""Figures of the linkage study (:func:`flapjax.linkage.run`) in the house style of
:mod:`flapjax.plotting`: wing velocity against wing angle (cf. Vejdani et al. Fig. 3), eqs. (1)-(2)
against the crank angle, the optimised mechanism (cf. Fig. 1), the optimisation history and the motor
profile."""

from __future__ import annotations

import numpy as np

from .. import plotting as P

__all__ = ["fig3", "phi_g", "mechanism", "history", "motor"]


def fig3(c, Js, speeds, path):
    """Wing velocity against wing angle at several crank speeds, initial and optimised linkage."""
    fig, axs = P.figure(1, 2, size=(10.5, 4.6), sharey=True,
                        title="wing velocity against wing angle (cf. Vejdani et al. Fig. 3)")
    for ax, key, J_, name in zip(axs, ("initial", "final"), Js, ("initial", "optimised")):
        ph = np.degrees(np.asarray(c[key]["phi"]))
        G = np.asarray(c[key]["nG"])
        for k, f in enumerate(speeds):
            P.line(ax, ph, np.degrees(G * 2 * np.pi * f), k, f"crank speed dβ/dt = {f:g} rev/s")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel(P.label("wing angle φ", "deg"))
        ax.set_title(f"{name} linkage: J_design = {J_:.4g} rad³")
    axs[0].set_ylabel(P.label("wing velocity dφ/dt", "deg/s"))
    P.legend(fig)
    P.save(fig, path)


def phi_g(c, path):
    """Eq. (1), the wing angle, and eq. (2), the transmission, against the crank angle."""
    beta = np.degrees(np.asarray(c["beta"]))
    fig, axs = P.figure(2, 1, size=(7, 6.2), sharex=True, title="eq. (1) and the transmission of eq. (2)")
    for k, (key, name) in enumerate([("initial", "initial linkage"), ("final", "optimised linkage")]):
        P.line(axs[0], beta, np.degrees(np.asarray(c[key]["phi"])), k, name)
        P.line(axs[1], beta, np.asarray(c[key]["nG"]), k, name)
    st = c["stroke"]
    for ax in axs:
        ax.axvspan(np.degrees(float(st.beta_lo)), np.degrees(float(st.beta_hi)), color="0.9",
                   label="downstroke of the optimised linkage")
    axs[0].set_ylabel(P.label("wing angle φ", "deg"))
    axs[1].set_ylabel(P.label("transmission G = dφ/dβ", None))
    axs[1].set_xlabel(P.label("crank angle β", "deg"))
    P.legend(fig)
    P.save(fig, path)


def mechanism(lk, angles, c, path):
    """The optimised four-bar linkage at several crank angles (cf. Vejdani et al. Fig. 1)."""
    n = len(angles)
    fig, axs = P.figure(1, n, size=(2.5 * n + 0.4, 3.9), squeeze=False,
                        title="the optimised four-bar linkage (cf. Vejdani et al. Fig. 1)")
    axs = axs[0]
    s = 1e3  # mm
    L1, L3, L4 = float(lk.L1), float(lk.L3), float(lk.L4)
    th = np.asarray(c["beta"])
    pr = np.asarray(c["final"]["rocker"])
    for ax, b, p in zip(axs, angles, np.asarray(c["rocker_at"])):
        C = np.array([np.cos(b), np.sin(b)]) * L1
        R = np.array([0.0, L4])
        D = R + L3 * np.array([np.cos(p), np.sin(p)])
        ax.plot(*(s * np.array([[0, 0], C]).T), color=P.COLORS[1], ls="-", lw=3, label="crank L1")
        ax.plot(*(s * np.array([C, D]).T), color=P.COLORS[0], ls="--", lw=2, label="coupler L2")
        ax.plot(*(s * np.array([R, D]).T), color=P.COLORS[2], ls="-.", lw=3, label="rocker L3")
        ax.plot(*(s * np.array([[0, 0], R]).T), color="k", ls=":", lw=1.2, label="ground L4")
        ax.plot(*(s * np.array([[0, 0], R]).T), "ko", ms=4, label="pivots")
        ax.plot(s * L1 * np.cos(th), s * L1 * np.sin(th), ":", color="0.6", lw=0.8, label="crank-pin path")
        ax.plot(s * L3 * np.cos(pr), s * (L4 + L3 * np.sin(pr)), color=P.COLORS[2], ls=P.LINESTYLES[4], lw=0.8,
                label="rocker-tip path")
        span = (L1 + L3) * 1.15
        ax.set_xlim(-s * span, s * span)
        ax.set_ylim(-s * L1 * 1.3, s * (L4 + L3 * 1.15))
        ax.set_aspect("equal")
        ax.set_title(f"β = {np.degrees(b):.0f}°")
        ax.set_xlabel(P.label("x", "mm"))
    axs[0].set_ylabel(P.label("y", "mm"))
    P.legend(fig, ncol=4)
    P.save(fig, path)


def history(res, base, j_ref, path):
    """The objective against evaluations: the gradient starts' ends and the Nelder-Mead baseline."""
    fig, ax = P.figure(size=(7, 4.6), title="design optimisation: evaluations to the optimum")
    per = res.evaluations / max(len(res.starts), 1)
    F = [s["objective"] * j_ref for s in res.starts if s["objective"] is not None]
    ax.plot([per] * len(F), F, ls="none", marker="o", ms=7, mfc="none", mec=P.COLORS[0], mew=1.3,
            label="L-BFGS + augmented Lagrangian: final J of each start (at its mean evaluations)")
    if base is not None:
        h = np.asarray(base["history"]) * j_ref
        P.line(ax, np.arange(1, h.size + 1), h, 1, "Nelder-Mead (best start, best merit)", markers=None)
    ax.axhline(res.objective * j_ref, color="k", lw=0.8, ls=":", label="gradient optimum")
    ax.set_yscale("log")
    ax.set_xscale("log")
    ax.set_xlabel(P.label("objective evaluations", None))
    ax.set_ylabel(P.label("J_design", "rad³"))
    P.legend(fig, ncol=1)
    P.save(fig, path)


def motor(t, pd, mp, path):
    """Wing velocity, motor speed and motor torque over split-cycle wing kinematics (eq. (2) inverted)."""
    fig, axs = P.figure(3, 1, size=(7, 7), sharex=True,
                        title="motor profile for split-cycle wing kinematics (inverse of eq. (2))")
    tm = 1e3 * np.asarray(t)
    P.line(axs[0], tm, np.degrees(np.asarray(pd)), 0, markers=None)
    axs[0].set_ylabel(P.label("wing velocity dφ/dt", "deg/s"))
    P.line(axs[1], tm, np.asarray(mp.beta_dot) * 60 / (2 * np.pi), 0, markers=None)
    axs[1].set_ylabel(P.label("motor speed", "rpm"))
    P.line(axs[2], tm, 1e3 * np.asarray(mp.motor_torque), 0, markers=None)
    axs[2].set_ylabel(P.label("motor torque", "mN·m"))
    axs[2].set_xlabel(P.label("time t", "ms"))
    P.save(fig, path)
