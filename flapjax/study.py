"""The last link of every subsystem's chain: a :class:`Study` holds a finished run and saves it.

config -> parameters -> model -> solver -> **study** -> files. Each subsystem's
``run(config) -> Study`` builds one; ``Study.save(out)`` writes it atomically:
``summary.json`` (with provenance), one CSV per table, extra JSON files, the figures
and a ``README.txt`` that says what each file is.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any, Callable

from .io import mark_nonfinite, provenance, write_csv, write_json, write_readme

__all__ = ["Study", "render_ahead"]


@dataclasses.dataclass
class Study:
    """A finished run of one subsystem.

    Attributes:
        kind: the config kind / command that made it.
        title: one line for README.txt.
        summary: the ``summary.json`` content (without provenance).
        tables: ``{file.csv: {column: values}}``.
        files: ``{file.json: object}``.
        figures: ``{file.png: callable(path)}`` drawing one figure each.
        readme: ``{file: what it is}``.
        config: the resolved :class:`~flapjax.config.Config`.
        headline: the one line the CLI prints.
        status: ``"ok"`` or why not.
        data: in-memory results for Python use.
    """

    kind: str
    title: str
    summary: dict
    config: Any
    status: str = "ok"
    headline: str = ""
    tables: dict = dataclasses.field(default_factory=dict)
    files: dict = dataclasses.field(default_factory=dict)
    figures: dict[str, Callable[[Path], None]] = dataclasses.field(default_factory=dict)
    readme: dict = dataclasses.field(default_factory=dict)
    data: dict = dataclasses.field(default_factory=dict)
    exempt: tuple = ()

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def save(self, out, *, plots: bool = True) -> Path:
        """Write the study into ``out`` (created; see :func:`flapjax.io.prepare_out` for the checks).

        summary.json is written last, so a folder holding it is a finished run.
        """
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for name, cols in self.tables.items():
            write_csv(out / name, cols)
        for name, obj in self.files.items():
            write_json(out / name, obj)
        drawn = []
        if plots and self.figures:  # drawn by flapjax.plotting: no pyplot, the user's backend untouched
            for name, draw in self.figures.items():
                draw(out / name)
                drawn.append(name)
        readme = {"summary.json": "results, status and provenance (resolved config, hash, versions, devices)"}
        readme.update({k: v for k, v in self.readme.items() if not k.endswith(".png") or k in drawn or "*" in k})
        write_readme(out, readme, title=self.title)
        summary = dict(self.summary)
        summary.setdefault("status", self.status)
        cfg = self.config
        summary["provenance"] = provenance(getattr(cfg, "values", cfg) or {}, config_file=getattr(cfg, "file", None),
                                           include_config=True)
        mark_nonfinite(summary, exempt=self.exempt)
        from ._interrupt import finalising

        with finalising():  # never after a Ctrl-C or SIGTERM (flapjax._interrupt): the folder would claim a finished run
            write_json(out / "summary.json", summary)
        return out


def render_ahead(figures: dict, busy: Callable[[], bool]) -> dict:
    """Draw figures into memory now, while ``busy()`` holds (e.g. while a batch runs in another thread).

    A study's figures are drawn by :meth:`Study.save`; one that must wait for a computation anyway can
    draw the figures that are ready meanwhile. Each figure drawn here is replaced by a writer of its
    bytes (the file is identical); the rest are left to :meth:`Study.save`.

    Arguments:
        figures: ``{file.png: draw(path)}``.
        busy: drawing stops at the first figure for which it returns false.

    Returns:
        the same keys, drawn ones replaced.
    """
    import tempfile

    out = dict(figures)
    with tempfile.TemporaryDirectory(prefix="flapjax-fig-") as tmp:
        for name, draw in figures.items():
            if not busy():
                break
            path = Path(tmp) / name
            draw(path)
            out[name] = functools.partial(_write_bytes, data=path.read_bytes())
    return out


def _write_bytes(path, *, data: bytes) -> None:
    Path(path).write_bytes(data)
