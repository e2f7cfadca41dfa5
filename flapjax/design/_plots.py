"""Figures of the resonant actuator's design runs in the house style of :mod:`flapjax.plotting` (no pyplot,
no global backend): the 2-variable landscape, sensitivity bars, the lift-power Pareto front of a sweep and
its elasticities."""

from __future__ import annotations

import numpy as np

from .. import plotting as P

__all__ = ["landscape", "sensitivity_bars", "pareto", "sweep_sensitivity", "quantity"]

_DISPLAY = {"N*m/rad": ("mN·m/rad", 1e3), "m": ("mm", 1e3), "kg/m^2": ("g/m²", 1e3), "Pa": ("GPa", 1e-9),
            "kg*m^2": ("kg·m²", 1.0), "N*m/A": ("mN·m/A", 1e3), "N*m*s/rad": ("N·m·s/rad", 1.0), "ohm": ("Ω", 1.0),
            "kg/m^3": ("kg/m³", 1.0), "deg": ("deg", 1.0), "Hz": ("Hz", 1.0), "rad": ("deg", float(np.degrees(1.0))),
            "N": ("mN", 1e3), "W": ("W", 1.0), "V": ("V", 1.0), "A": ("A", 1.0)}
"""SI unit -> (the unit a figure shows, factor from SI)."""

_NAMES = {"wings.r2": "wing radius of the second moment r̂2", "wings.r3": "wing radius of the third moment r̂3",
          "aero.angle_of_attack": "angle of attack α", "wings.areal_density": "wing areal density ρ_w",
          "wings.span": "wing length R_w", "wings.chord": "mean chord c̄"}
"""Figure names of the parameters whose :data:`~flapjax.design.PARAMETERS` description is a config note."""

_CONSTRAINT_NAMES = {"voltage_max": "voltage limit", "current_max": "peak-current limit",
                     "amplitude_min": "lower stroke-amplitude limit", "amplitude_max": "stroke-amplitude limit",
                     "lift_min": "lower lift limit"}


def quantity(path: str) -> tuple[str, str | None, float]:
    """``(physical name, display unit, factor from SI)`` of a design parameter path
    (``"actuator.spring.stiffness"`` -> ``("torsion stiffness K_s", "mN·m/rad", 1e3)``), of an objective
    name (``"max_lift"`` -> ``("mean lift", "mN", 1e3)``) or of a swept metric; unknown: the path itself."""
    from ._problem import OBJECTIVES
    from ._bench import PARAMETERS

    if path in PARAMETERS:
        p = PARAMETERS[path]
        if path == "drive.amplitude":
            return "drive amplitude (voltage or current)", "V or A", 1.0
        si = p.si or p.unit
        unit, f = _DISPLAY.get(si, (si.replace("*", "·"), 1.0)) if si else (None, 1.0)
        return _NAMES.get(path, p.doc), unit, f
    if path in OBJECTIVES:
        metric, _, si = OBJECTIVES[path]
        name = {"lift_mean_N": "mean lift", "efficiency": "efficiency", "power_electrical_W": "mean electrical power"}
        unit, f = _DISPLAY.get(si, (None, 1.0))
        return name.get(metric, "weighted objective"), unit, f
    return path, None, 1.0


def _name(key: str) -> str:
    """A sensitivity key (``design:<v>``, a parameter path, ``limit:<c>``, ``bound:<v>:<side>``) in words."""
    if key.startswith("design:"):
        return f"design variable: {quantity(key[7:])[0]}"
    if key.startswith("limit:"):
        return _CONSTRAINT_NAMES.get(key[6:], key[6:])
    if key.startswith("bound:"):
        _, v, side = key.split(":")
        return f"{side} bound of {quantity(v)[0]}"
    return quantity(key)[0]


def landscape(grid: dict, result, path) -> None:
    """Objective over the 2-variable box, the infeasible region hatched, the gradient optimum and the best
    feasible grid point; axes in physical units."""
    from matplotlib.patches import Patch

    from ._problem import OBJECTIVES

    X, F, feas = np.asarray(grid["x"]), np.asarray(grid["objective"]), np.asarray(grid["feasible"], bool)
    names = result.problem.variables
    (n0, u0, f0), (n1, u1, f1) = quantity(names[0]), quantity(names[1])
    on, ou, of = quantity(result.problem.objective)
    fig, ax = P.figure(size=(6.8, 5.6), title="objective over the design box")
    X0, X1 = X[..., 0] * f0, X[..., 1] * f1
    cs = ax.contourf(X0, X1, F * of, levels=30, cmap="viridis")
    cb = fig.colorbar(cs, ax=ax, label=P.label(on, ou))
    cb.ax.tick_params(labelsize=P.FONT["tick"])
    ax.contourf(X0, X1, (~feas).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
    ax.contour(X0, X1, feas.astype(float), levels=[0.5], colors="w", linewidths=1.2)
    handles = [Patch(facecolor="none", edgecolor="k", hatch="//", label="infeasible")]
    sign = OBJECTIVES.get(result.problem.objective, (None, 1.0))[1]
    if feas.any():
        i = np.unravel_index(np.argmax(np.where(feas, sign * F, -np.inf)), F.shape)
        handles += ax.plot([X0[i]], [X1[i]], ls="none", marker="X", ms=10, mfc="white", mec="k",
                           label="best feasible grid point")
    handles += ax.plot([result.design[names[0]] * f0], [result.design[names[1]] * f1], ls="none", marker="*",
                       ms=16, mfc=P.COLORS[1], mec="k", label="gradient optimum")
    ax.set_xlabel(P.label(n0, u0))
    ax.set_ylabel(P.label(n1, u1))
    for which, log in zip("xy", result.problem.log_scale):
        if log:
            P.log_axis(ax, which)
    ax.grid(False)
    P.legend(fig, handles=handles)
    P.save(fig, path)


def sensitivity_bars(elasticities: dict, path, title="elasticities of the optimum") -> None:
    """Horizontal bars of the optimum's elasticities (θ/F*) dF*/dθ, largest first (zeros left out), each
    named physically and labelled with its value; negative bars hatched."""
    items = sorted(((k, v) for k, v in elasticities.items() if abs(v) > 1e-9), key=lambda kv: abs(kv[1]))
    fig, ax = P.figure(size=(7.6, 0.32 * max(len(items), 4) + 1.6), title=title)
    if items:
        v = np.array([x for _, x in items])
        bars = ax.barh(np.arange(len(items)), v, color=[P.COLORS[0] if x > 0 else P.COLORS[1] for x in v],
                       hatch=[None if x > 0 else "///" for x in v], edgecolor="k", linewidth=0.5)
        ax.bar_label(bars, labels=[f"{x:+.3g}" for x in v], padding=3, fontsize=P.FONT["tick"] - 1)
        ax.set_yticks(np.arange(len(items)), [_name(k) for k, _ in items])
        lim = 1.25 * float(np.max(np.abs(v)))
        ax.set_xlim(min(-0.05 * lim, 1.25 * float(v.min())), max(0.05 * lim, 1.25 * float(v.max())))
    ax.axvline(0, color="k", lw=0.8)
    ax.grid(False, axis="y")
    ax.set_xlabel(P.label("elasticity (θ/F*) ∂F*/∂θ", None))
    P.save(fig, path)


def pareto(lift, power, feasible, front, path) -> None:
    """Mean lift against electrical power: every design, the feasible ones, and the Pareto front."""
    lift, power, feasible, front = np.asarray(lift), np.asarray(power), np.asarray(feasible, bool), np.asarray(front, bool)
    fig, ax = P.figure(size=(6.6, 5.0), title="design sweep: mean lift against electrical power")
    ax.scatter(power[~feasible], 1e3 * lift[~feasible], s=4, marker="x", c="0.6", lw=0.6, label="infeasible or failed",
               rasterized=True)
    ax.scatter(power[feasible], 1e3 * lift[feasible], s=6, marker="o", c=P.COLORS[0], alpha=0.6, lw=0, label="feasible",
               rasterized=True)
    o = np.argsort(power[front])
    P.line(ax, power[front][o], 1e3 * lift[front][o], 1, "Pareto front (max lift, min power)", markers=None,
           marker="o", ms=4, lw=1.8)
    ax.set_xlabel(P.label("mean electrical power", "W"))
    ax.set_ylabel(P.label("mean lift", "mN"))
    P.legend(fig)
    P.save(fig, path)


def sweep_sensitivity(paths, el_lift, el_power, ok, path) -> None:
    """Median elasticities (with interquartile ranges) of lift and power over the ok designs."""
    k = len(paths)
    el_lift, el_power, ok = np.asarray(el_lift), np.asarray(el_power), np.asarray(ok, bool)
    fig, ax = P.figure(size=(7.6, 0.55 * k + 2.0), title="elasticities of lift and power over the sweep's designs")
    y = np.arange(k)
    for off, el, lab, j, hatch in ((-0.18, el_lift, "mean lift", 0, None), (0.18, el_power, "electrical power", 1, "///")):
        e = el[ok] if ok.any() else np.full((1, k), np.nan)
        med = np.median(e, axis=0)
        lo, hi = np.percentile(e, 25, axis=0), np.percentile(e, 75, axis=0)
        ax.barh(y + off, med, height=0.34, xerr=[med - lo, hi - med], color=P.COLORS[j], hatch=hatch, edgecolor="k",
                linewidth=0.5, label=lab, error_kw={"lw": 1, "capsize": 2})
    ax.set_yticks(y, [quantity(p)[0] for p in paths])
    ax.axvline(0, color="k", lw=0.8)
    ax.grid(False, axis="y")
    ax.set_xlabel(P.label("elasticity ∂ln(metric)/∂ln(parameter): median and interquartile range", None))
    P.legend(fig)
    P.save(fig, path)
