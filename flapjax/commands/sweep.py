"""``flapjax sweep``: frequency sweeps of the resonant actuator (Zhang & Deng 2017).

The study is :func:`flapjax.actuator.run`; this module only parses arguments, prints the
per-wing table and goes through :func:`flapjax.commands._runner.run_study`. The simulated
points are computed in chunks saved under ``OUT/chunks/``: a run that was interrupted
(Ctrl-C, SIGTERM, SIGKILL) and is started again with the same ``--out`` reuses the finished
chunks and gives the same results as an uninterrupted run. A finished ``--out`` (one
holding ``summary.json``) is refused with exit 2 unless ``--overwrite`` is given.
"""

from __future__ import annotations

import sys

from ._runner import add_study_arguments, run_study

HELP = "frequency sweep of wings on the resonant actuator; writes sweep.csv, summary.json and Figs. 7(d), 8, 9, 11"
EXAMPLE = "flapjax sweep configs/zhang2017.toml --out results/zhang2017"

_COLUMNS = (("f_n", "f_natural_hz", "8.3f"), ("f_peak", "f_peak_amplitude_hz", "8.3f"),
            ("f_pred", "f_peak_corrected_hz", "8.3f"), ("f_maxV", "f_max_velocity_hz", "8.3f"),
            ("f_maxL", "f_max_lift_hz", "8.3f"), ("A_n sim", "amplitude_at_natural_deg", "8.2f"),
            ("A_n (38)", "amplitude_at_natural_predicted_deg", "8.2f"))


def add_arguments(p):
    add_study_arguments(p, "sweep", "configs/zhang2017.toml")
    p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                   help="simulated points per saved chunk (default 512); an interrupted run resumes "
                        "when started again with the same --out and chunk size")


def print_table(rows) -> None:
    """The per-wing table of characteristic frequencies (Hz) and amplitudes at f_n (deg)."""
    print(f"{'wing':>6} " + " ".join(f"{h:>8}" for h, _, _ in _COLUMNS) + "  status")
    for r in rows:
        print(f"{r['name']:>6} " + " ".join(format(r[k], fmt) for _, k, fmt in _COLUMNS) + f"  {r['status']}")
    sys.stdout.flush()


def run(args) -> int:
    from ..actuator import run as sweep_study

    def study(config, out):
        st = sweep_study(config, out=out, chunk_size=args.chunk_size, progress=True)
        print_table(st.data["wings"])
        return st

    study.takes_out = True
    return run_study(args, "sweep", "sweep", study)
