"""Writing results: atomic JSON/CSV files, run folders and provenance."""

from __future__ import annotations

import csv
import datetime
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = [
    "atomic_write",
    "prepare_out",
    "atomic_write_text", "write_json", "write_csv", "write_readme", "fresh_run_dir", "provenance", "jsonable",
    "nonfinite_keys", "mark_nonfinite",
]


def _umask() -> int:
    """The process's umask (read from /proc where it can be: setting it to read it races other threads)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write, *, binary: bool = False) -> None:
    """Write a file atomically: ``write(f)`` into a temp file in the same folder, fsync, rename.

    The file gets the mode any new file gets (0666 less the user's umask), not the temp file's 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same folder + rename)."""
    atomic_write(path, lambda f: f.write(text))


def jsonable(x):
    """Convert numpy/jax scalars and arrays to JSON-able Python; non-finite floats to ``None``."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if hasattr(x, "shape") and hasattr(x, "dtype"):
        a = np.asarray(x)
        if a.ndim == 0:
            return jsonable(a.item())
        return [jsonable(v) for v in a.tolist()]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, (np.floating,)):
        return jsonable(float(x))
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


def nonfinite_keys(obj, prefix: str = "", skip=("provenance", "config")) -> list[str]:
    """Dotted keys of every non-finite float in a nested dict/list (``skip``: keys not searched)."""
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k in skip:
                continue
            out += nonfinite_keys(v, f"{prefix}{k}.", skip)
        return out
    if isinstance(obj, (list, tuple)) or (hasattr(obj, "shape") and hasattr(obj, "dtype")):
        a = np.asarray(obj)
        if a.dtype.kind in "fc":
            return [prefix.rstrip(".")] if not np.all(np.isfinite(a)) else []
        if a.dtype == object or isinstance(obj, (list, tuple)):
            for i, v in enumerate(obj):
                out += nonfinite_keys(v, f"{prefix.rstrip('.')}[{i}].", skip)
        return out
    if isinstance(obj, (float, np.floating)) and not math.isfinite(obj):
        return [prefix.rstrip(".")]
    return out


def mark_nonfinite(summary: dict, status_key: str = "status", exempt=()) -> dict:
    """Mark a summary that holds a non-finite number, so that no NaN or inf (``null``) passes unmarked.

    Every such key is listed under ``non_finite``; unless all of them lie under the
    top-level keys in ``exempt`` (entries that carry their own status, such as
    per-start lists next to a ``status_per_start``), an ``ok`` ``summary[status_key]``
    becomes ``unstable``.
    """
    bad = nonfinite_keys(summary)
    if bad:
        summary["non_finite"] = bad
        own = [k for k in bad if k.split(".")[0].split("[")[0] not in exempt]
        if own and summary.get(status_key, "ok") == "ok":
            summary[status_key] = "unstable"
    return summary


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON, atomically. NaN/inf become ``null``."""
    atomic_write_text(path, json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")


def _nonfinite(v) -> bool:
    return isinstance(v, (float, np.floating)) and not math.isfinite(v)


def write_csv(path, columns: dict[str, "np.ndarray | list"], *, status: str = "status") -> str:
    """Write a tidy CSV (one column per key, equal lengths), atomically; returns the text.

    A non-finite number is written as an empty cell, and never unmarked: a row
    holding one gets the status ``unstable`` if its ``status`` column says ``ok``
    (status codes are written as names), and a table without a status column gets
    one (``ok`` / ``unstable``) as soon as any of its cells is non-finite.
    """
    from .status import Status, status_names

    names = list(columns)
    cols = [np.asarray(columns[n]).ravel() if not isinstance(columns[n], list) else columns[n] for n in names]
    n = len(cols[0]) if cols else 0
    for name, c in zip(names, cols):
        if len(c) != n:
            raise ValueError(f"{path}: column {name!r} has {len(c)} rows, expected {n}")
    if status in columns:
        j = names.index(status)
        c = cols[j]
        if isinstance(c, np.ndarray) and np.issubdtype(c.dtype, np.integer):
            cols[j] = status_names(c)
        cols[j] = [str(v) for v in cols[j]]
    bad = [any(_nonfinite(c[i]) for c in cols) for i in range(n)]
    if any(bad):
        if status not in columns:
            names.append(status)
            cols.append(["ok"] * n)
        j = names.index(status)
        unstable = Status.UNSTABLE.name.lower()
        cols[j] = [unstable if b and v == "ok" else v for v, b in zip(cols[j], bad)]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(names)
    for i in range(n):
        row = []
        for c in cols:
            v = c[i]
            if isinstance(v, (float, np.floating)):
                v = repr(float(v)) if math.isfinite(v) else ""
            elif isinstance(v, (np.integer, np.bool_)):
                v = v.item()
            row.append(v)
        w.writerow(row)
    text = buf.getvalue()
    atomic_write_text(path, text)
    return text


def write_readme(folder, files: dict[str, str], title: str) -> None:
    """Write ``folder/README.txt``: a title line and one entry per output file saying what it is."""
    width = max((len(k) for k in files), default=0)
    lines = [title, "=" * len(title), "", "Files in this folder:", ""]
    for name, what in files.items():
        lines.append(f"  {name.ljust(width)}  {what}")
    lines += [
        "",
        "Units are SI unless a column or key says otherwise. In CSV files an empty cell is a",
        "non-finite value (NaN/inf); its row's status column says why (ok, not_converged,",
        "max_steps, unstable, infeasible). In JSON files such values are null.",
        "summary.json records the resolved config, its hash, the flapjax/jax/jaxlib versions,",
        "the devices used and a timestamp.",
    ]
    atomic_write_text(Path(folder) / "README.txt", "\n".join(lines) + "\n")


def fresh_run_dir(command: str, base: str | os.PathLike = "results") -> Path:
    """A new, unused folder ``results/<command>-YYYYmmdd-HHMMSS[-n]``."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(base)
    p = base / f"{command}-{stamp}"
    i = 1
    while p.exists():
        p = base / f"{command}-{stamp}-{i}"
        i += 1
    p.mkdir(parents=True)
    return p


def prepare_out(out, command: str, overwrite: bool = False) -> Path:
    """The output folder of a run: a fresh ``results/<command>-*`` when ``out`` is ``None``.

    An ``out`` holding a finished run (``summary.json``) is refused unless ``overwrite``,
    which removes the whole previous run (a folder with a summary, chunks or README.txt);
    an ``out`` with chunks but no summary resumes. Under ``jax.distributed`` process 0
    checks (or replaces) the shared ``out`` and every process waits for its verdict.
    """
    import jax

    from .config import ConfigError

    if jax.process_count() > 1:
        return _prepare_shared_out(out, command, overwrite)
    if out is None:
        return fresh_run_dir(command)
    return _prepare_local_out(Path(out), overwrite)


def _prepare_shared_out(out, command: str, overwrite: bool) -> Path:
    import numpy as np
    from jax.experimental import multihost_utils

    from .config import ConfigError
    from .sharding import is_primary

    if out is None:
        raise ConfigError("<command line>", "--out", "a multi-process run needs --out, a folder every process shares")
    err = ""
    if is_primary():
        try:
            _prepare_local_out(Path(out), overwrite)
        except ConfigError as e:
            err = e.problem
    if int(multihost_utils.broadcast_one_to_all(np.int32(bool(err)))):  # also a barrier
        raise ConfigError(out, "--out", err or "refused by process 0 (see its error)")
    return Path(out)


def _prepare_local_out(out: Path, overwrite: bool) -> Path:
    import shutil

    from .config import ConfigError

    if out.exists() and not out.is_dir():
        raise ConfigError(out, "--out", "exists and is not a folder")
    if (out / "summary.json").exists() and not overwrite:
        raise ConfigError(out, "--out", "already holds a finished run (summary.json); pass --overwrite or choose another folder")
    if overwrite and any((out / marker).exists() for marker in ("summary.json", "chunks", "README.txt")):
        shutil.rmtree(out)  # a run folder: replace the whole run (no stale figures or tables)
    out.mkdir(parents=True, exist_ok=True)
    return out


def provenance(resolved_config: dict, *, config_file=None, include_config: bool = False) -> dict:
    """Versions, devices, config hash and timestamp for a ``summary.json``.

    Arguments:
        resolved_config: the validated config (SI, defaults filled in).
        config_file: the config's path, recorded if given.
        include_config: also embed the resolved config itself (``"config"``).
    """
    import platform

    import jax
    import jaxlib

    from . import __version__
    from .config import config_hash

    out = {
        "flapjax_version": __version__,
        "jax_version": jax.__version__,
        "jaxlib_version": jaxlib.__version__,
        "python_version": platform.python_version(),
        "devices": [str(d) for d in jax.devices()],
        "config_hash": config_hash(resolved_config),
        "timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(),
    }
    if config_file is not None:
        out["config_file"] = str(config_file)
    if include_config:
        out["config"] = resolved_config
    return out
