"""``flapjax config show``: print a fully resolved config (defaults included, SI units).

The kind of a config is detected from its top-level tables (:func:`flapjax.config.detect_kind`);
``--command NAME`` overrides the detection.
"""

from __future__ import annotations

import json

HELP = "show the fully resolved config (defaults included, SI units) of any command's TOML"
EXAMPLE = "flapjax config show configs/linkage.toml"


def add_arguments(p):
    p.add_argument("action", choices=["show"], help="what to do")
    p.add_argument("config", nargs="?", default=None, help="TOML config (default: the shipped zhang2017.toml)")
    p.add_argument("--command", default=None, metavar="NAME",
                   help="the command the config is for (default: detected from its top-level tables)")


def run(args) -> int:
    from .. import config as C
    from ..io import jsonable
    from ..progress import info

    name = args.command
    if name is not None:
        C.get_kind(name)
    elif args.config is None:
        name = "sweep"
    else:
        name = C.detect_kind(C.load_toml(args.config), args.config)
    cfg = C.load(name, args.config)
    print(json.dumps(jsonable(cfg.values), indent=2))
    info(f"config show: resolved as a {name} config; run it with {' or '.join(runs(name))}")
    return 0


def runs(kind: str) -> list[str]:
    """The commands that run a config of this kind (``flapjax <kind>``, and ``flapjax design`` for a design kind)."""
    from .. import config as C
    from ._parser import COMMANDS

    out = [f"`flapjax {kind}`"] if kind in COMMANDS else []
    if C.get_kind(kind).design and kind != "design":
        out.append("`flapjax design`")
    return out
