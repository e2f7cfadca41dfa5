"""``flapjax sweep``: frequency sweeps of the resonant actuator (Zhang & Deng 2017)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

HELP = "frequency sweep of wings on the resonant actuator; writes sweep.csv, summary.json and Figs. 7(d), 8, 9, 11"
EXAMPLE = "flapjax sweep configs/zhang2017.toml --out results/zhang2017"


def add_arguments(p):
    p.add_argument("config", nargs="?", default=None, help="TOML config (default: the shipped configs/zhang2017.toml)")
    p.add_argument("--out", default=None, help="output folder (default: a fresh folder under results/)")
    p.add_argument("--overwrite", action="store_true", help="allow writing into an --out that already holds a summary.json")
    p.add_argument("--allow-failures", action="store_true", help="exit 0 even if some points did not reach a steady state")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")


def run(args) -> int:
    from ..config import ConfigError
    from ..io import fresh_run_dir
    from ..problem import load_problem

    problem = load_problem(args.config)
    if args.out is None:
        out = fresh_run_dir("sweep")
    else:
        out = Path(args.out)
        if (out / "summary.json").exists() and not args.overwrite:
            raise ConfigError(out, "--out", "already holds a finished run (summary.json); pass --overwrite or choose another folder")
        out.mkdir(parents=True, exist_ok=True)
    from ..results import run_study

    t0 = time.perf_counter()
    n = len(problem.names) * (len(problem.frequency_hz) + len(problem.paper_frequency_hz))
    print(f"flapjax sweep: {len(problem.names)} wings x {n // len(problem.names)} frequencies from {problem.source}", file=sys.stderr)
    study = run_study(problem, progress=True)
    study.save(out)
    if not args.no_plots:
        from ..plots import save_all

        save_all(study, out)
    dt = time.perf_counter() - t0
    fails = study.failures()
    print(f"{'wing':>6} {'f_n':>8} {'f_peak':>8} {'f_pred':>8} {'f_maxV':>8} {'f_maxL':>8} {'A_n sim':>8} {'A_n (38)':>8}  status")
    for r in study.wings():
        print(
            f"{r['name']:>6} {r['f_natural_hz']:8.3f} {r['f_peak_amplitude_hz']:8.3f} {r['f_peak_corrected_hz']:8.3f} "
            f"{r['f_max_velocity_hz']:8.3f} {r['f_max_lift_hz']:8.3f} {r['amplitude_at_natural_deg']:8.2f} "
            f"{r['amplitude_at_natural_predicted_deg']:8.2f}  {r['status']}"
        )
    print(f"wrote {out}/summary.json, sweep.csv{'' if args.no_plots else ' and figures'} in {dt:.1f} s; {fails} failed element(s)", file=sys.stderr)
    if fails and not args.allow_failures:
        print("error: some elements did not reach an ok status (see the status column); use --allow-failures to exit 0", file=sys.stderr)
        return 1
    return 0
