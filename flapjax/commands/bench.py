"""``flapjax bench``: compile and run time of every subsystem (:func:`flapjax.benchmark.run_benchmarks`)."""

from __future__ import annotations

import json

HELP = "benchmark every subsystem (compile / run split): sweep vs scipy, hover, linkage, co-design, LQR weights"
EXAMPLE = "flapjax bench --json > bench.json"


def add_arguments(p):
    from ..benchmark import CASES

    p.add_argument("--json", action="store_true", help="print the results as one JSON document on stdout")
    p.add_argument("--only", default=",".join(CASES), metavar="CASES",
                   help=f"comma-separated cases (default all: {','.join(CASES)})")
    p.add_argument("--quick", action="store_true", help="small settings for a fast check (no scipy baseline or scaling)")
    p.add_argument("--repeat", type=int, default=3, help="warm calls per case, median reported (default 3)")
    p.add_argument("--scipy-points", type=int, default=6, help="points timed for the scipy baseline (default 6)")
    p.add_argument("--max-wings", type=int, default=10000, help="largest wing batch of the sweep scaling (default 10000)")


def run(args) -> int:
    from ..benchmark import CASES, run_benchmarks
    from ..config import ConfigError
    from ..progress import info

    cases = [c.strip() for c in args.only.split(",") if c.strip()]
    bad = [c for c in cases if c not in CASES]
    if bad:
        raise ConfigError("<command line>", "--only", f"unknown case(s) {', '.join(bad)}; choose from {', '.join(CASES)}")
    scaling = tuple(n for n in (10, 100, 1000, 10000) if n <= args.max_wings)
    # with --json the results are the JSON on stdout and the log lines are informational (stderr, not with --quiet)
    out = run_benchmarks(cases, quick=args.quick, repeat=args.repeat, scipy_points=args.scipy_points, scaling=scaling,
                         log=info if args.json else print)
    if args.json:
        print(json.dumps(out, indent=2))
    return 0
