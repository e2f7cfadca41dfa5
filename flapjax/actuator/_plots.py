"""Figures of Zhang & Deng (2017) from a :class:`~flapjax.actuator.SweepRun` (matplotlib, Agg).

- :func:`fig8` frequency responses (amplitude, velocity amplitude, mean lift) per wing,
  simulated on both grids with the analytic curves of eq. (31) overlaid;
- :func:`fig9` characteristic frequencies and lifts per wing;
- :func:`fig11cd` simulated peak frequency against the corrected (eqs. (31)+(34)) and
  linear-theory predictions;
- :func:`fig7d` predicted against simulated amplitude at ω_n and ω_p.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["fig7d", "fig8", "fig9", "fig11cd", "figures", "save_all"]


def fig8(study):
    """Zhang & Deng Fig. 8: amplitude, velocity amplitude and mean lift against drive frequency, simulated and eq. (31), one column per wing."""
    names = study.problem.names
    W = len(names)
    fig, axes = plt.subplots(3, W, figsize=(2.6 * W, 7.5), sharex=True, squeeze=False)
    rows = [
        ("amplitude_rad", "theory_amplitude_rad", np.degrees, "stroke amplitude [deg]"),
        ("velocity_amplitude_rad_s", "theory_velocity_rad_s", lambda x: x, "velocity amplitude [rad/s]"),
        ("lift_mean_N", "theory_lift_N", lambda x: 1e3 * x, "mean lift [mN]"),
    ]
    f_fine, f_paper = np.asarray(study.fine.frequency_hz), np.asarray(study.paper.frequency_hz)
    fn = np.asarray(study.characteristics.prediction.omega_n) / (2 * np.pi)
    for j, name in enumerate(names):
        for i, (m, th, conv, label) in enumerate(rows):
            ax = axes[i, j]
            ax.plot(f_fine, conv(np.asarray(getattr(study.fine.sim, m))[j]), "r-", lw=1.2, label="simulation (0.1 Hz)")
            ax.plot(f_paper, conv(np.asarray(getattr(study.paper.sim, m))[j]), "ro", ms=3, label="simulation (paper grid)")
            ax.plot(f_fine, conv(np.asarray(getattr(study.fine, th))[j]), "b--", lw=1, label="analytic, eq. (31)")
            ax.axvline(fn[j], color="k", lw=0.6, ls=":")
            if j == 0:
                ax.set_ylabel(label)
            if i == 0:
                ax.set_title(f"wing #{name}")
            if i == 2:
                ax.set_xlabel("frequency [Hz]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle("Fig. 8: frequency responses at %.3g %s" % (study.problem.amplitude, "V" if study.problem.actuator.drive == "voltage" else "A"))
    fig.tight_layout()
    return fig


def _per_wing(ax, rows, series, ylabel):
    """One line per ``(label, summary key, style[, scale])`` over the wings of ``rows``."""
    x = np.arange(1, len(rows) + 1)
    for label, key, style, *scale in series:
        y = np.asarray(key) if not isinstance(key, str) else np.array([r[key] for r in rows])
        ax.plot(x, y * (scale[0] if scale else 1.0), style, label=label, ms=5)
    ax.set_xticks(x, [r["name"] for r in rows])
    ax.set_xlabel("wing")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def fig9(study):
    """Zhang & Deng Fig. 9: characteristic frequencies (a) and the lifts at them (b), per wing."""
    rows = study.wings()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    _per_wing(a, rows, [("natural freq. (theory)", "f_natural_hz", "ks-"), ("peak freq. (sim.)", "f_peak_amplitude_hz", "bo-"),
                        ("max.-velocity freq. (sim.)", "f_max_velocity_hz", "g^-"),
                        ("max.-lift freq. (sim.)", "f_max_lift_hz", "rv-")], "frequency [Hz]")
    a.set_title("Fig. 9(a): characteristic frequencies")
    v_lift = np.asarray(study.characteristics.at_max_velocity.lift_mean_N)
    _per_wing(b, rows, [("lift at peak freq.", "lift_at_peak_amplitude_N", "bo-", 1e3),
                        ("lift at max.-velocity freq.", v_lift, "g^-", 1e3), ("max. lift", "max_lift_N", "rv-", 1e3)],
              "mean lift [mN]")
    b.set_title("Fig. 9(b): lifts")
    fig.tight_layout()
    return fig


def fig11cd(study):
    """Zhang & Deng Fig. 11(c)/(d): the simulated peak frequency against the corrected (eqs. (31)+(34)) and linear predictions."""
    fig, ax = plt.subplots(figsize=(6, 4))
    _per_wing(ax, study.wings(), [("simulated peak", "f_peak_amplitude_hz", "ko-"),
                                  ("corrected, eqs. (31)+(34)", "f_peak_corrected_hz", "rs--"),
                                  ("linear, ω_n√(1−2ξ²)", "f_peak_linear_hz", "b^:"), ("natural", "f_natural_hz", "g.-")],
              "frequency [Hz]")
    ax.set_title("Fig. 11(d): peak frequencies, simulation vs prediction")
    fig.tight_layout()
    return fig


def fig7d(study):
    """Zhang & Deng Fig. 7(d): predicted and simulated amplitude at ω_n (eq. (38)) and at the peak frequency."""
    rows = study.wings()
    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    _per_wing(a, rows, [("simulated", "amplitude_at_natural_deg", "ko-"),
                        ("eq. (38)", "amplitude_at_natural_predicted_deg", "rs--")], "A at ω_n [deg]")
    _per_wing(b, rows, [("simulated", "amplitude_at_peak_deg", "ko-"),
                        ("eqs. (31)+(34)", "amplitude_at_peak_predicted_deg", "rs--")], "A at ω_p [deg]")
    a.set_title("Fig. 7(d): predicted and simulated amplitudes")
    fig.tight_layout()
    return fig


FIGURES = (("fig7d_amplitudes", fig7d), ("fig8_frequency_response", fig8), ("fig9_characteristic", fig9),
           ("fig11cd_peak_frequencies", fig11cd))


def _drawer(fn, study):
    def draw(path):
        fig = fn(study)
        fig.savefig(path, dpi=110)
        plt.close(fig)

    return draw


def figures(study) -> dict:
    """``{file.png: draw(path)}`` for Figs. 7(d), 8, 9 and 11(c, d) of a sweep (a :class:`flapjax.study.Study`'s figures)."""
    return {f"{name}.png": _drawer(fn, study) for name, fn in FIGURES}


def save_all(study, out) -> list[Path]:
    """Write fig7d, fig8, fig9 and fig11cd PNGs into ``out``; returns the paths."""
    out = Path(out)
    paths = []
    for name, draw in figures(study).items():
        draw(out / name)
        paths.append(out / name)
    return paths
