"""``flapjax sweep``: frequency sweeps of the resonant actuator (Zhang & Deng 2017).

The simulated points are computed in chunks saved under ``OUT/chunks/``: a run
that was interrupted (Ctrl-C, SIGTERM, SIGKILL) and is started again with the
same ``--out`` reuses the finished chunks and gives the same results as an
uninterrupted run. A finished ``--out`` (one holding ``summary.json``) is
refused unless ``--overwrite`` is given.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HELP = "frequency sweep of wings on the resonant actuator; writes sweep.csv, summary.json and Figs. 7(d), 8, 9, 11"
EXAMPLE = "flapjax sweep configs/zhang2017.toml --out results/zhang2017"

# top-level tables that identify a sweep config (for `flapjax config show`)
CONFIG_TABLES = ("wings", "actuator", "drive", "frequency", "air", "aero", "simulation", "meta")


def resolve_config(path) -> dict:
    """The fully resolved sweep config (defaults merged, SI units)."""
    from ..actuator._config import load_problem

    return load_problem(path).resolved


def add_arguments(p):
    p.add_argument("config", nargs="?", default=None, help="TOML config (default: the shipped configs/zhang2017.toml)")
    p.add_argument("--out", default=None, help="output folder (default: a fresh folder under results/); "
                                               "an interrupted run resumes when started again with the same --out")
    p.add_argument("--overwrite", action="store_true",
                   help="start afresh in an --out that holds a finished run or chunks of another run")
    p.add_argument("--allow-failures", action="store_true", help="exit 0 even if some points did not reach a steady state")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                   help="simulated points per saved chunk (default 512)")


def run(args) -> int:
    from ..config import ConfigError
    from ..actuator._config import load_problem
    from ..progress import debug, info
    from ..chunks import check_folder
    from ..actuator._study import DEFAULT_CHUNK_SIZE, chunk_plan, run_study

    problem = load_problem(args.config)
    chunk_size = DEFAULT_CHUNK_SIZE if args.chunk_size is None else args.chunk_size
    if chunk_size < 1:
        raise ConfigError(problem.source, "--chunk-size", f"must be a positive integer, got {chunk_size}")
    from ..io import prepare_out

    out = prepare_out(args.out, "sweep", args.overwrite)
    check_folder(out / "chunks", *chunk_plan(problem, chunk_size))
    t0 = time.perf_counter()
    n = len(problem.names) * (len(problem.frequency_hz) + len(problem.paper_frequency_hz))
    info(f"flapjax sweep: {len(problem.names)} wings x {n // len(problem.names)} frequencies from {problem.source}")
    try:
        study = run_study(problem, progress=True, chunk_dir=out / "chunks", chunk_size=chunk_size)
    except KeyboardInterrupt:
        done = len(list((out / "chunks").glob("chunk-*.npz")))
        info(f"flapjax sweep: interrupted; {done} finished chunk(s) kept in {out / 'chunks'}; "
             f"run again with --out {out} to resume")
        raise
    ch = study.chunks
    info(f"chunks: {ch['total']} total, {ch['computed']} computed, {ch['reused']} reused from {out / 'chunks'}")
    debug(f"study computed in {time.perf_counter() - t0:.2f} s ({ch['points']} points, chunk size {ch['chunk_size']})")
    study.save(out)
    if not args.no_plots:
        from ..actuator._plots import save_all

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
    sys.stdout.flush()
    info(f"wrote {out}/summary.json, sweep.csv{'' if args.no_plots else ' and figures'} in {dt:.1f} s; {fails} failed element(s)")
    if fails and not args.allow_failures:
        print("error: some elements did not reach an ok status (see the status column); use --allow-failures to exit 0", file=sys.stderr)
        return 1
    return 0
