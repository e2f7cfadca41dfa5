"""Shared by the experiment scripts: run the shipped Table I study once and cache nothing."""

from __future__ import annotations

import argparse
from pathlib import Path


def parse(description: str):
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("config", nargs="?", default=None, help="config (default: configs/zhang2017.toml)")
    ap.add_argument("--out", default="results/experiments", help="folder for the figure")
    return ap.parse_args()


def study(config):
    """The sweep's in-memory results (a :class:`flapjax.actuator.SweepRun`) of ``flapjax.actuator.run``."""
    from flapjax.actuator import run

    return run(config, progress=True).data["sweep"]


def table(rows, cols, fmt="{:>10.3f}"):
    head = "".join(f"{c:>12}" for c in cols)
    print(head)
    for r in rows:
        print("".join(f"{v:>12}" if isinstance(v, str) else f"{v:>12.3f}" for v in r))


def out_dir(path) -> Path:
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p
