"""Figures of design runs (matplotlib, Agg): the 2-variable landscape, sensitivity bars, Pareto front."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["landscape", "sensitivity_bars", "pareto", "sweep_sensitivity", "vehicle_pareto"]


def landscape(grid: dict, result, path) -> None:
    """Objective over the 2-variable box, the infeasible region hatched, the optimum and the grid best."""
    X, F, feas = grid["x"], grid["objective"], grid["feasible"]
    names = result.problem.variables
    fig, ax = plt.subplots(figsize=(6.4, 5))
    cs = ax.contourf(X[..., 0], X[..., 1], F, levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label=result.problem.objective)
    ax.contourf(X[..., 0], X[..., 1], (~feas).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
    ax.contour(X[..., 0], X[..., 1], feas.astype(float), levels=[0.5], colors="w", linewidths=1)
    x = [result.design[n] for n in names]
    ax.plot(*x, "r*", ms=14, label="gradient optimum")
    ax.set_xscale("log" if result.problem.log_scale[0] else "linear")
    ax.set_yscale("log" if result.problem.log_scale[1] else "linear")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_title("design landscape (hatched: infeasible)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def sensitivity_bars(elasticities: dict, path, title="elasticity of the optimum  (θ/F*) dF*/dθ") -> None:
    """Horizontal bars of the optimum's elasticities, largest first (zeros left out)."""
    items = sorted(((k, v) for k, v in elasticities.items() if abs(v) > 1e-9), key=lambda kv: abs(kv[1]))
    fig, ax = plt.subplots(figsize=(7, 0.3 * max(len(items), 4) + 1.2))
    if items:
        ax.barh([k for k, _ in items], [v for _, v in items], color=["tab:blue" if v > 0 else "tab:red" for _, v in items])
    ax.axvline(0, color="k", lw=0.8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def pareto(lift, power, feasible, front, path) -> None:
    """Mean lift against electrical power: every design, the feasible ones, and the Pareto front."""
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.scatter(power[~feasible], 1e3 * lift[~feasible], s=3, c="0.8", label="infeasible / failed", rasterized=True)
    ax.scatter(power[feasible], 1e3 * lift[feasible], s=4, c="tab:blue", label="feasible", rasterized=True)
    o = np.argsort(power[front])
    ax.plot(power[front][o], 1e3 * lift[front][o], "r.-", lw=1.5, ms=5, label="Pareto front (max lift, min power)")
    ax.set_xlabel("mean electrical power [W]")
    ax.set_ylabel("mean lift [mN]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def sweep_sensitivity(paths, el_lift, el_power, ok, path) -> None:
    """Median elasticities (with interquartile ranges) of lift and power over the ok designs."""
    k = len(paths)
    fig, ax = plt.subplots(figsize=(7, 0.5 * k + 1.5))
    y = np.arange(k)
    for off, el, lab, col in ((-0.18, el_lift, "mean lift", "tab:blue"), (0.18, el_power, "electrical power", "tab:orange")):
        e = el[ok] if ok.any() else np.full((1, k), np.nan)
        med = np.median(e, axis=0)
        lo, hi = np.percentile(e, 25, axis=0), np.percentile(e, 75, axis=0)
        ax.barh(y + off, med, height=0.34, xerr=[med - lo, hi - med], color=col, label=lab)
    ax.set_yticks(y, paths)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("elasticity ∂ln(metric)/∂ln(parameter): median, IQR over designs")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def vehicle_pareto(power, rho, ok, candidates, front, rho_max, path, marks=()) -> None:
    """Hover power against the closed-loop spectral radius of a vehicle sweep, with its Pareto front.

    Arguments:
        power, rho: per design [W], [-]. ok: hovering designs; candidates: those within the stroke, voltage
        and current limits; front: the non-dominated candidates. rho_max: the limit (dashed).
        marks: ((label, rho, power, style), ...) extra points (the co-design optimum, the sequential design).
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.scatter(rho[ok & ~candidates], power[ok & ~candidates], s=8, c="0.75", label="hovers, outside the stroke/V/I limits")
    ax.scatter(rho[candidates], power[candidates], s=10, c="tab:blue", alpha=0.6, label="within the stroke/V/I limits")
    i = np.flatnonzero(front)
    i = i[np.argsort(rho[i])]
    ax.step(rho[i], power[i], where="post", c="tab:red", lw=1.5, label="Pareto front")
    ax.scatter(rho[i], power[i], s=18, c="tab:red", zorder=3)
    ax.axvline(rho_max, ls="--", c="k", lw=1, label=f"ρ_max = {rho_max:g}")
    for label, r, p, style in marks:
        ax.plot([r], [p], style, ms=12, label=label)
    ax.set_xlabel("closed-loop per-wingbeat spectral radius ρ (best of the LQR weight candidates)")
    ax.set_ylabel("hover power, both motors [W]")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter

    lead = lambda v: round(v / 10 ** np.floor(np.log10(v)))  # noqa: E731
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if lead(v) in (2, 3, 5) else ""))
    ax.set_title(f"vehicle sweep: {int(ok.sum())} hovering designs, {int(front.sum())} on the front")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
