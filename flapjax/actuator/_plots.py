"""Figures of Zhang & Deng (2017) from a :class:`~flapjax.actuator.SweepRun`, in the house style
(:mod:`flapjax.plotting`: no pyplot, no global backend).

- :func:`fig8` frequency responses (amplitude, velocity amplitude, mean lift) per wing,
  simulated on both grids with the analytic curves of eq. (31) overlaid;
- :func:`fig9` characteristic frequencies and lifts per wing;
- :func:`fig11cd` simulated peak frequency against the corrected (eqs. (31)+(34)) and
  linear-theory predictions;
- :func:`fig7d` predicted against simulated amplitude at ω_n and ω_p.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import plotting as P

__all__ = ["fig7d", "fig8", "fig9", "fig11cd", "figures", "save_all"]


def _unit(study) -> str:
    return "V" if study.problem.actuator.drive == "voltage" else "A"


def fig8(study):
    """Zhang & Deng Fig. 8: amplitude, velocity amplitude and mean lift against drive frequency, simulated
    (fine grid: line; the paper's grid: open squares) and eq. (31), the natural frequency dotted; five
    wings per row of panels."""
    names = study.problem.names
    W = len(names)
    cols = min(W, 5)
    blocks = -(-W // cols)
    fig, axes = P.figure(3 * blocks, cols, size=(2.6 * cols + 0.6, 2.05 * 3 * blocks + 0.9), sharex=True,
                         squeeze=False,
                         title=f"Zhang & Deng Fig. 8: frequency responses at {study.problem.amplitude:.3g} {_unit(study)}")
    rows = [
        ("amplitude_rad", "theory_amplitude_rad", np.degrees, P.label("stroke amplitude", "deg")),
        ("velocity_amplitude_rad_s", "theory_velocity_rad_s", lambda x: x, P.label("velocity amplitude", "rad/s")),
        ("lift_mean_N", "theory_lift_N", lambda x: 1e3 * x, P.label("mean lift", "mN")),
    ]
    f_fine, f_paper = np.asarray(study.fine.frequency_hz), np.asarray(study.paper.frequency_hz)
    step = float(np.min(np.diff(f_fine))) if f_fine.size > 1 else 0.0
    paper_step = float(np.min(np.diff(f_paper))) if f_paper.size > 1 else 0.0
    fn = np.asarray(study.characteristics.prediction.omega_n) / (2 * np.pi)
    for j, name in enumerate(names):
        b, c = divmod(j, cols)
        for i, (m, th, conv, label) in enumerate(rows):
            ax = axes[3 * b + i, c]
            ax.plot(f_fine, conv(np.asarray(getattr(study.fine.sim, m))[j]), color=P.COLORS[0], ls="-", lw=2.6, alpha=0.8,
                    label=f"simulation, {step:.2g} Hz grid")
            ax.plot(f_paper, conv(np.asarray(getattr(study.paper.sim, m))[j]), ls="none", marker="s", ms=3.6,
                    mfc="white", mec=P.COLORS[1], mew=1.1, label=f"simulation, paper's {paper_step:g} Hz grid")
            ax.plot(f_fine, conv(np.asarray(getattr(study.fine, th))[j]), color=P.COLORS[6], ls="--", lw=1.1,
                    label="analytic, eq. (31)")
            ax.axvline(fn[j], color="0.35", lw=1.0, ls=":", label="natural frequency f_n (theory)")
            if c == 0:
                ax.set_ylabel(label)
            if i == 0:
                ax.set_title(f"wing {name}")
            if 3 * b + i == 3 * blocks - 1 or (b == blocks - 1 and i == 2):
                ax.set_xlabel(P.label("drive frequency", "Hz"))
    for j in range(W, blocks * cols):  # empty panels of a short last row
        b, c = divmod(j, cols)
        for i in range(3):
            axes[3 * b + i, c].set_visible(False)
        axes[3 * b - 1, c].xaxis.set_tick_params(labelbottom=True)
        axes[3 * b - 1, c].set_xlabel(P.label("drive frequency", "Hz"))
    P.legend(fig)
    return fig


def _per_wing(ax, rows, series, ylabel):
    """One line per ``(label, summary key or values, style index[, scale[, plot keywords]])`` over the
    wings of ``rows``."""
    x = np.arange(1, len(rows) + 1)
    for label, key, k, *more in series:
        scale, kw = (more + [1.0, {}])[:2] if len(more) < 2 else more
        y = np.asarray(key) if not isinstance(key, str) else np.array([r[key] for r in rows])
        P.line(ax, x, y * scale, k, label, **kw)
    ax.set_xticks(x, [r["name"] for r in rows])
    ax.set_xlabel("Table I wing")
    ax.set_ylabel(ylabel)


def fig9(study):
    """Zhang & Deng Fig. 9: characteristic frequencies (a) and the lifts at them (b), per wing."""
    rows = study.wings()
    fig, (a, b) = P.figure(1, 2, size=(11, 4.4), title="Zhang & Deng Fig. 9: characteristic frequencies and lifts "
                                                        "(simulated)")
    v_lift = np.asarray(study.characteristics.at_max_velocity.lift_mean_N)
    # the natural, maximum-velocity and maximum-lift frequencies nearly coincide: large open, medium open
    # and small filled markers keep all three visible
    nat, vel, lift = {"marker": "o", "ms": 10, "mfc": "none"}, {"marker": "^", "ms": 7, "mfc": "none"}, {"ms": 3.5}
    _per_wing(a, rows, [("natural frequency f_n (theory)", "f_natural_hz", 6, 1.0, nat),
                        ("at the peak-amplitude frequency", "f_peak_amplitude_hz", 0, 1.0, {"marker": "D", "ms": 4}),
                        ("at the maximum-velocity frequency", "f_max_velocity_hz", 2, 1.0, vel),
                        ("at the maximum-lift frequency", "f_max_lift_hz", 1, 1.0, lift)], P.label("frequency", "Hz"))
    a.set_title("(a) characteristic frequencies")
    _per_wing(b, rows, [("at the peak-amplitude frequency", "lift_at_peak_amplitude_N", 0, 1e3, {"marker": "D", "ms": 4}),
                        ("at the maximum-velocity frequency", v_lift, 2, 1e3, vel),
                        ("at the maximum-lift frequency", "max_lift_N", 1, 1e3, lift)], P.label("mean lift", "mN"))
    b.set_title("(b) mean lift at those frequencies")
    P.legend(fig)
    return fig


def fig11cd(study):
    """Zhang & Deng Fig. 11(d): the simulated peak frequency against the corrected (eqs. (31)+(34)) and
    linear predictions (a), and their errors (b). (Fig. 11(c) is the same comparison on the paper's
    experiments, which flapjax has no counterpart of.)"""
    rows = study.wings()
    fig, (a, b) = P.figure(1, 2, size=(11, 4.4),
                           title="Zhang & Deng Fig. 11(d): peak frequencies, simulation against prediction")
    _per_wing(a, rows, [("simulated peak", "f_peak_amplitude_hz", 6, 1.0, {"marker": "o", "ms": 9, "mfc": "none"}),
                        ("corrected prediction, eqs. (31)+(34)", "f_peak_corrected_hz", 1, 1.0, {"ms": 3.5}),
                        ("linear prediction, ω_n √(1 − 2ξ²)", "f_peak_linear_hz", 0),
                        ("natural frequency f_n (theory)", "f_natural_hz", 2)], P.label("frequency", "Hz"))
    a.set_title("(a) peak-amplitude frequency")
    sim = np.array([r["f_peak_amplitude_hz"] for r in rows])
    err = [("corrected prediction, eqs. (31)+(34)", "f_peak_corrected_hz", 1),
           ("linear prediction, ω_n √(1 − 2ξ²)", "f_peak_linear_hz", 0)]
    _per_wing(b, rows, [(lab, 100 * (np.array([r[k] for r in rows]) - sim) / sim, k_) for lab, k, k_ in err],
              P.label("prediction − simulation", "% of the simulated peak"))
    b.axhline(0.0, color="k", lw=0.8)
    b.set_title("(b) prediction error")
    P.legend(fig)
    return fig


def fig7d(study):
    """Zhang & Deng Fig. 7(d): predicted and simulated amplitude at ω_n (eq. (38)) and at the peak frequency."""
    rows = study.wings()
    fig, (a, b) = P.figure(2, 1, size=(6, 6.2), sharex=True,
                           title="Zhang & Deng Fig. 7(d): predicted and simulated amplitudes")
    big = {"marker": "o", "ms": 9, "mfc": "none"}
    _per_wing(a, rows, [("simulated", "amplitude_at_natural_deg", 6, 1.0, big),
                        ("predicted: eq. (38) in (a), eqs. (31)+(34) in (b)", "amplitude_at_natural_predicted_deg", 1)],
              P.label("amplitude at ω_n", "deg"))
    _per_wing(b, rows, [("simulated", "amplitude_at_peak_deg", 6, 1.0, big),
                        ("predicted: eq. (38) in (a), eqs. (31)+(34) in (b)", "amplitude_at_peak_predicted_deg", 1)],
              P.label("amplitude at ω_p", "deg"))
    a.set_xlabel("")
    a.set_title("(a) at the natural frequency ω_n")
    b.set_title("(b) at the peak frequency ω_p")
    P.legend(fig)
    return fig


FIGURES = (("fig7d_amplitudes", fig7d), ("fig8_frequency_response", fig8), ("fig9_characteristic", fig9),
           ("fig11cd_peak_frequencies", fig11cd))


def _drawer(fn, study):
    def draw(path):
        P.save(fn(study), path)

    return draw


def figures(study) -> dict:
    """``{file.png: draw(path)}`` for Figs. 7(d), 8, 9 and 11(d) of a sweep (a :class:`flapjax.study.Study`'s figures)."""
    return {f"{name}.png": _drawer(fn, study) for name, fn in FIGURES}


def save_all(study, out) -> list[Path]:
    """Write fig7d, fig8, fig9 and fig11cd PNGs into ``out``; returns the paths."""
    out = Path(out)
    paths = []
    for name, draw in figures(study).items():
        draw(out / name)
        paths.append(out / name)
    return paths
