"""``flapjax sweep``: frequency sweeps of the resonant actuator (Zhang & Deng 2017).

The study is :func:`flapjax.actuator.run`; this module only parses arguments, prints the
per-wing table and goes through :func:`flapjax.commands._runner.run_study`. The simulated
points are computed in chunks saved under ``OUT/chunks/``: a run that was interrupted
(Ctrl-C, SIGTERM, SIGKILL) and is started again with the same ``--out`` reuses the finished
chunks and gives the same results as an uninterrupted run. A finished ``--out`` (one
holding ``summary.json``) is refused with exit 2 unless ``--overwrite`` is given.
"""

from __future__ import annotations

import contextlib
import sys
import time

from ._runner import add_study_arguments, run_study

HELP = "frequency sweep of wings on the resonant actuator; writes sweep.csv, summary.json and Figs. 7(d), 8, 9, 11"
EXAMPLE = "flapjax sweep configs/zhang2017.toml --out results/zhang2017"

_COLUMNS = (("f_n", "Hz", "f_natural_hz", "8.3f"), ("f_peak", "Hz", "f_peak_amplitude_hz", "8.3f"),
            ("f_pred", "Hz", "f_peak_corrected_hz", "8.3f"), ("f_maxV", "Hz", "f_max_velocity_hz", "8.3f"),
            ("f_maxL", "Hz", "f_max_lift_hz", "8.3f"), ("A_n sim", "deg", "amplitude_at_natural_deg", "8.2f"),
            ("A_n (38)", "deg", "amplitude_at_natural_predicted_deg", "8.2f"))
"""(header, unit, summary key, format) of the per-wing table: the natural frequency (theory), the simulated
peak-amplitude frequency, its prediction (eqs. (31)+(34)), the maximum-velocity and maximum-lift
frequencies, and the amplitude at f_n simulated and by eq. (38)."""


def add_arguments(p):
    add_study_arguments(p, "sweep", "configs/zhang2017.toml")
    p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                   help="simulated points per saved chunk (default 512); an interrupted run resumes "
                        "when started again with the same --out and chunk size")


def print_table(rows) -> None:
    """The per-wing table of characteristic frequencies [Hz] and amplitudes at f_n [deg], units in a
    second header line."""
    print(f"{'wing':>6} " + " ".join(f"{h:>8}" for h, _, _, _ in _COLUMNS) + "  status")
    print(f"{'':>6} " + " ".join(f"{'[' + u + ']':>8}" for _, u, _, _ in _COLUMNS))
    for r in rows:
        print(f"{r['name']:>6} " + " ".join(format(r[k], fmt) for _, _, k, fmt in _COLUMNS) + f"  {r['status']}")
    sys.stdout.flush()


@contextlib.contextmanager
def _jax_compile_times():
    """Collect JAX's tracing, lowering and XLA compilation durations in the block (yields the dict)."""
    import jax.monitoring as mon

    out = {"trace_s": 0.0, "lower_s": 0.0, "compile_s": 0.0, "compiles": 0}
    names = {"/jax/core/compile/jaxpr_trace_duration": "trace_s",
             "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
             "/jax/core/compile/backend_compile_duration": "compile_s"}

    def listen(event, duration, **_):
        key = names.get(event)
        if key is not None:
            out[key] += float(duration)
            out["compiles"] += key == "compile_s"

    mon.register_event_duration_secs_listener(listen)
    try:
        yield out
    finally:
        unregister = getattr(mon, "unregister_event_duration_listener", None)
        if unregister is not None:
            unregister(listen)


def print_timings(wall_s: float, jax_times: dict, chunks: dict | None) -> None:
    """The ``--verbose`` timing lines: wall time, JAX's tracing and compilation, the chunks (stderr)."""
    from ..progress import debug

    t = jax_times
    debug(f"timing: sweep {wall_s:.1f} s in all; tracing {t['trace_s']:.1f} s, lowering {t['lower_s']:.1f} s, "
          f"XLA compilation {t['compile_s']:.1f} s ({t['compiles']} programs), the rest running")
    if chunks:
        debug(f"  points: {chunks.get('points')} simulated (wing, frequency) points in {chunks.get('total')} chunks of "
              f"{chunks.get('chunk_size')}: {chunks.get('computed')} computed, {chunks.get('reused')} reused")


def run(args) -> int:
    from ..actuator import run as sweep_study

    from ..progress import verbosity

    def study(config, out):
        t0 = time.perf_counter()
        with _jax_compile_times() if verbosity() >= 2 else contextlib.nullcontext({}) as jt:
            st = sweep_study(config, out=out, chunk_size=args.chunk_size, progress=True)
        print_table(st.data["wings"])
        if verbosity() >= 2:
            print_timings(time.perf_counter() - t0, jt, getattr(st.data.get("sweep"), "chunks", None))
        return st

    study.takes_out = True
    return run_study(args, "sweep", "sweep", study)
