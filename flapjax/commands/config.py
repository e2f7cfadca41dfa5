"""``flapjax config show``: print a fully resolved config, defaults included."""

from __future__ import annotations

import json

HELP = "show the fully resolved config (defaults included, SI units)"
EXAMPLE = "flapjax config show configs/zhang2017.toml"


def add_arguments(p):
    p.add_argument("action", choices=["show"], help="what to do")
    p.add_argument("config", nargs="?", default=None, help="TOML config (default: the shipped zhang2017.toml)")


def run(args) -> int:
    from ..io import jsonable
    from ..problem import load_problem

    problem = load_problem(args.config)
    print(json.dumps(jsonable(problem.resolved), indent=2))
    return 0
