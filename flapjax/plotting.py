"""The one figure style of every flapjax figure, drawn without pyplot or a global backend.

Every figure the package writes is made here:

- :func:`figure` makes a :class:`matplotlib.figure.Figure` on an Agg canvas of its own. No pyplot,
  no ``matplotlib.use``, no rcParams: importing flapjax, or saving a study, never changes the user's
  matplotlib settings, and the figures are drawn the same headless or in a notebook.
- Lines are told apart in black and white as well as in colour: each axes cycles through
  :data:`COLORS` (Okabe-Ito, colour-blind safe) together with :data:`LINESTYLES` (solid, dashed,
  dotted, dash-dot, ...); :func:`line` adds the style's marker (:data:`MARKERS`) at a few points along
  the curve; :func:`style` gives the keyword arguments of style ``k`` for any other artist.
- Axis labels name the physical quantity and its unit in brackets (:func:`label`:
  ``"stroke angle [deg]"``; ``"[-]"`` for a dimensionless one).
- :func:`legend` puts one legend on the figure, outside the axes, each label once.
- :func:`save` writes the PNG; :func:`problems` lists what a figure lacks (used by the tests).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["COLORS", "LINESTYLES", "MARKERS", "figure", "style", "line", "label", "legend", "log_axis",
           "integer_axis", "save", "problems"]

COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
"""Line colours, in order (Okabe & Ito's colour-blind-safe palette: blue, vermillion, green, purple,
orange, sky blue, black)."""

LINESTYLES = ("-", "--", ":", "-.", (0, (6, 1.5, 1, 1.5, 1, 1.5)), (0, (9, 2.5)), (0, (1, 1)))
"""Line styles, in the order of :data:`COLORS` (solid, dashed, dotted, dash-dot, dash-dot-dot, long
dash, densely dotted): the curves stay distinct printed in black and white."""

MARKERS = ("o", "s", "^", "v", "D", "x", "P")
"""Markers, in the order of :data:`COLORS`."""

FONT = {"tick": 9, "label": 10, "title": 10, "legend": 9, "suptitle": 11}
"""Font sizes [pt] of tick labels, axis labels, axes titles, the legend and the figure title."""

DPI = 120
"""Resolution of the saved PNGs [dots per inch]."""

_UNIT = re.compile(r"\[[^\]]+\]")


def figure(rows: int = 1, cols: int = 1, *, size=(6.4, 4.2), title: str | None = None, **subplots):
    """A figure of ``rows`` x ``cols`` axes in the house style.

    Arguments:
        rows, cols: the grid of axes.
        size: (width, height) [in].
        title: the figure's title (``suptitle``), if any.
        **subplots: passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``squeeze``, ...).

    Returns:
        ``(fig, axes)`` as :meth:`~matplotlib.figure.Figure.subplots` gives them; the figure has an Agg
        canvas and a constrained layout, and every axes cycles colours and line styles together.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, **subplots)
    for ax in np.atleast_1d(axes).ravel():
        style_axes(ax)
    if title:
        fig.suptitle(title, fontsize=FONT["suptitle"])
    return fig, axes


def style_axes(ax) -> None:
    """The house style on one axes (for axes made outside :func:`figure`, e.g. a colorbar's)."""
    from cycler import cycler

    ax.set_prop_cycle(cycler(color=COLORS) + cycler(linestyle=LINESTYLES))
    ax.grid(True, alpha=0.3, lw=0.6)
    ax.tick_params(labelsize=FONT["tick"])
    ax.xaxis.label.set_size(FONT["label"])
    ax.yaxis.label.set_size(FONT["label"])
    ax.title.set_size(FONT["title"])


def style(k: int, *, marker: bool = True) -> dict:
    """Keyword arguments of line style ``k`` (colour, line style and, unless ``marker=False``, marker)."""
    k = int(k) % len(COLORS)
    out = {"color": COLORS[k], "linestyle": LINESTYLES[k], "linewidth": 1.5}
    if marker:
        out.update(marker=MARKERS[k], markersize=5)
    return out


def line(ax, x, y, k: int, label: str | None = None, *, markers: int | None = 10, **kw):
    """One curve of ``y`` against ``x`` in style ``k``.

    Arguments:
        markers: about how many markers along the curve (staggered between styles, so that curves that
            coincide still show each marker); ``None`` or 0: none; every point when there are fewer.
        **kw: any :meth:`matplotlib.axes.Axes.plot` keyword (overrides the style).

    Returns:
        The :class:`~matplotlib.lines.Line2D`.
    """
    x = np.asarray(x)
    st = style(k, marker=bool(markers))
    if markers and x.size > markers:
        step = max(1, x.size // markers)
        st["markevery"] = ((int(k) * step) // 3 % step, step)
    from matplotlib.cbook import normalize_kwargs
    from matplotlib.lines import Line2D

    st.update(normalize_kwargs(kw, Line2D))
    return ax.plot(x, y, label=label, **st)[0]


def label(name: str, unit: str | None) -> str:
    """``"name [unit]"``; ``unit`` ``None``, ``""`` or ``"-"``: ``"name [-]"`` (dimensionless)."""
    return f"{name} [{unit or '-'}]"


def legend(fig, *, loc: str = "outside lower center", ncol: int | None = None, handles=None, labels=None,
           title: str | None = None):
    """The figure's one legend, outside its axes, each label once (axes legends are removed).

    Arguments:
        loc: a figure legend location; the ``"outside ..."`` ones make room for it in the layout.
        ncol: columns (default: all entries on one row, at most 4 per row).
        handles, labels: the entries (default: every labelled artist of every axes, first one of a label).
        title: the legend's title.

    Returns:
        The :class:`~matplotlib.legend.Legend`, or ``None`` when there is nothing to show.
    """
    if handles is None:
        seen: dict = {}
        for ax in fig.axes:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(lab, h)
        labels, handles = list(seen), list(seen.values())
    for ax in fig.axes:
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    if not handles:
        return None
    labels = list(labels) if labels is not None else [h.get_label() for h in handles]
    n = len(handles)
    ncol = ncol or (n if n <= 4 else int(np.ceil(n / np.ceil(n / 4))))
    return fig.legend(handles, labels, loc=loc, ncol=ncol, fontsize=FONT["legend"], title=title,
                      title_fontsize=FONT["legend"], frameon=False)


def log_axis(ax, which: str = "x") -> None:
    """A log axis labelled at 1, 2 and 5 per decade (plain numbers; over three decades only the
    decades; under one, a few more), its minor ticks unlabelled: the tick labels do not overlap."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis = ax.xaxis if which == "x" else ax.yaxis
    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    lo, hi = sorted(abs(v) for v in (ax.get_xlim() if which == "x" else ax.get_ylim()))
    decades = np.log10(hi / lo) if lo > 0 else 99
    if decades > 3:
        subs = (1.0,)
    elif decades > 1:
        subs = (1.0, 2.0, 5.0)
    else:  # under a decade: more labels (fewer along x, where they are wider)
        subs = (1.0, 2.0, 3.0, 5.0) if which == "x" else (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
    axis.set_major_locator(LogLocator(base=10, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def integer_axis(ax, which: str = "x") -> None:
    """Ticks at whole numbers only (wingbeats, counts)."""
    from matplotlib.ticker import MaxNLocator

    (ax.xaxis if which == "x" else ax.yaxis).set_major_locator(MaxNLocator(integer=True))


def save(fig, path, *, dpi: int = DPI) -> Path:
    """Write ``fig`` as a PNG at ``path`` (no pyplot: nothing else to close); returns the path."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


def problems(fig) -> list[str]:
    """What a figure lacks against the house style (empty: none). Used by the tests.

    - every axes with data has an x and a y label with a unit in brackets (an axes of a shared
      column or row may leave it to its neighbour; a categorical axis, one with fixed tick labels,
      needs none; a colorbar needs its label);
    - at most one legend in the figure (one figure legend, or one axes legend and no figure legend);
    - within an axes, differently labelled lines differ in line style, dash pattern or marker, not in
      colour alone (they stay apart in black and white).
    """
    out = []
    n_legends = len(fig.legends) + sum(ax.get_legend() is not None for ax in fig.axes)
    if n_legends > 1:
        out.append(f"{n_legends} legends (one per figure)")
    for i, ax in enumerate(fig.axes):
        name = ax.get_title() or f"axes {i}"
        if getattr(ax, "_colorbar", None) is not None:
            if not _UNIT.search(ax.get_ylabel() or ax.get_xlabel()):
                out.append(f"{name}: the colorbar has no label with a unit in brackets")
            continue
        if not (ax.lines or ax.collections or ax.patches or ax.images):
            continue
        looks: dict = {}
        for ln in ax.lines:
            lab = ln.get_label()
            if not lab or lab.startswith("_"):
                continue
            look = (ln.get_linestyle(), tuple(ln._dash_pattern[1] or ()), str(ln.get_marker()),
                    str(ln.get_markerfacecolor()) == "none")
            if looks.setdefault(look, lab) != lab:
                out.append(f"{name}: {looks[look]!r} and {lab!r} differ in colour only")
        for which in ("x", "y"):
            axis = ax.xaxis if which == "x" else ax.yaxis
            if _categorical(axis):
                continue
            group = set((ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()).get_siblings(ax))
            group |= set(_same_line(fig, ax, "col" if which == "x" else "row"))
            texts = [a.get_xlabel() if which == "x" else a.get_ylabel() for a in group]
            if not any(_UNIT.search(t) for t in texts):
                own = ax.get_xlabel() if which == "x" else ax.get_ylabel()
                out.append(f"{name}: {which} axis has no label with a unit in brackets ({own!r})")
    return out


def _categorical(axis) -> bool:
    """Tick labels set by hand (``set_xticks(ticks, labels)``): a categorical axis."""
    from matplotlib.ticker import FixedFormatter, FuncFormatter

    f = axis.get_major_formatter()
    func = getattr(getattr(f, "func", None), "func", None)  # set_ticklabels: a partial of _format_with_dict
    return isinstance(f, FixedFormatter) or (isinstance(f, FuncFormatter) and "with_dict" in getattr(func, "__name__", ""))


def _same_line(fig, ax, which: str) -> list:
    """The axes of ``fig`` in the same grid row (``which="row"``) or column as ``ax``."""
    spec = ax.get_subplotspec() if hasattr(ax, "get_subplotspec") else None
    if spec is None:
        return [ax]
    mine = spec.rowspan if which == "row" else spec.colspan
    out = []
    for a in fig.axes:
        s = a.get_subplotspec() if hasattr(a, "get_subplotspec") else None
        if s is not None and s.get_gridspec() is spec.get_gridspec():
            if (s.rowspan if which == "row" else s.colspan) == mine:
                out.append(a)
    return out
