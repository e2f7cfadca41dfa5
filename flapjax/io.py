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

__all__ = ["atomic_write_text", "write_json", "write_csv", "fresh_run_dir", "provenance", "jsonable"]


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same folder + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON, atomically. NaN/inf become ``null``."""
    atomic_write_text(path, json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")


def write_csv(path, columns: dict[str, "np.ndarray | list"]) -> None:
    """Write a tidy CSV (one column per key, equal lengths), atomically."""
    names = list(columns)
    cols = [np.asarray(columns[n]).ravel() if not isinstance(columns[n], list) else columns[n] for n in names]
    n = len(cols[0])
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(names)
    for i in range(n):
        row = []
        for c in cols:
            v = c[i]
            if isinstance(v, (float, np.floating)):
                v = repr(float(v)) if math.isfinite(v) else ""
            elif isinstance(v, np.integer):
                v = int(v)
            row.append(v)
        w.writerow(row)
    atomic_write_text(path, buf.getvalue())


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


def provenance(resolved_config: dict) -> dict:
    """Versions, devices, config hash and timestamp for a ``summary.json``."""
    import jax
    import jaxlib

    from . import __version__
    from .config import config_hash

    return {
        "flapjax_version": __version__,
        "jax_version": jax.__version__,
        "jaxlib_version": jaxlib.__version__,
        "devices": [str(d) for d in jax.devices()],
        "config_hash": config_hash(resolved_config),
        "timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(),
    }
