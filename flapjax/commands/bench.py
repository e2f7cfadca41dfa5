"""``flapjax bench``: time the Table I sweep against the scipy baseline (:func:`flapjax.actuator.run_benchmark`)."""

from __future__ import annotations

import json

HELP = "benchmark the Table I sweep (10 wings x 251 frequencies) against a scipy solve_ivp loop"
EXAMPLE = "flapjax bench --json > bench.json"


def add_arguments(p):
    p.add_argument("--json", action="store_true", help="print the results as one JSON document on stdout")
    p.add_argument("--scipy-points", type=int, default=6, help="points timed for the scipy baseline (default 6)")
    p.add_argument("--max-wings", type=int, default=10000, help="largest wing batch of the scaling study (default 10000)")


def run(args) -> int:
    from ..actuator import run_benchmark
    from ..progress import info

    scaling = tuple(n for n in (10, 100, 1000, 10000) if n <= args.max_wings)
    # with --json the results are the JSON on stdout and the log lines are informational (stderr, not with --quiet)
    out = run_benchmark(scipy_points=args.scipy_points, scaling=scaling, progress=True, log=info if args.json else print)
    if args.json:
        print(json.dumps(out, indent=2))
    return 0
