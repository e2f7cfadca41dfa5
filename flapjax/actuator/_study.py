"""The frequency-sweep study of the resonant actuator (Zhang & Deng 2017, Secs. IV-D, IV-E, Table I).

config -> :class:`~flapjax.actuator._config.Problem` -> paper- and fine-grid sweeps
(harmonic balance, eq. (11)) -> refined characteristic frequencies and eq. (31)-(38)
predictions -> :func:`run` returns a :class:`flapjax.study.Study` (``summary.json``,
``sweep.csv``, Figs. 7(d), 8, 9, 11). :class:`SweepRun` holds the in-memory results
(``study.data["sweep"]``) that the summary rows, the CSV columns and the figures read.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import config as C
from ..io import write_csv
from ..study import Study
from ._config import Problem, config_from_dict, problem_from_config
from ._simulate import SteadyState
from ..status import Status, count_status, status_names
from ._sweep import Characteristics, SweepResult, analytic_curves, batch_simulate, characteristic_frequencies

__all__ = ["run", "SweepRun", "chunk_plan", "SUMMARY_WING_KEYS", "DEFAULT_CHUNK_SIZE", "README_FILES"]

SUMMARY_WING_KEYS = (
    "name",
    "f_natural_hz",
    "f_damped_hz",
    "damping_ratio",
    "f_peak_amplitude_hz",
    "f_max_velocity_hz",
    "f_max_lift_hz",
    "f_max_efficiency_hz",
    "f_peak_corrected_hz",
    "f_peak_linear_hz",
    "amplitude_at_natural_deg",
    "amplitude_at_natural_predicted_deg",
    "amplitude_at_peak_deg",
    "amplitude_at_peak_predicted_deg",
    "max_lift_N",
    "lift_at_peak_amplitude_N",
    "status",
)
"""Keys of each per-wing row of the sweep's ``summary.json`` (characteristic frequencies, simulated and predicted)."""

_HZ = 1.0 / (2 * np.pi)

DEFAULT_CHUNK_SIZE = 512
"""(wing, frequency) points per chunk of a sweep (one saved file and one compiled program)."""
_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(SteadyState))


@dataclasses.dataclass
class SweepRun:
    """The in-memory results of a sweep study (``Study.data["sweep"]``), and their rows and columns.

    Attributes:
        problem: the :class:`~flapjax.actuator._config.Problem` it ran.
        fine, paper: :class:`~flapjax.actuator._sweep.SweepResult` on the fine and the paper grids.
        characteristics: :class:`~flapjax.actuator._sweep.Characteristics` (refined on the simulated model).
        chunks: the chunk counts of the run (total, computed, reused, chunk_size, points).
    """

    problem: Problem
    fine: SweepResult
    paper: SweepResult
    characteristics: Characteristics
    chunks: dict | None = None

    def wing_status(self) -> list[str]:
        """Worst status per wing over both sweeps, the refinement and the theory."""
        c = self.characteristics
        worst = np.maximum.reduce(
            [
                np.asarray(self.fine.sim.status).max(axis=1),
                np.asarray(self.paper.sim.status).max(axis=1),
                np.asarray(c.refine_status).max(axis=1),
                np.asarray(c.at_natural.status),
                np.asarray(c.prediction.status),
            ]
        )
        return status_names(worst)

    def failures(self) -> int:
        """Number of failed elements (sweep points, refinements, predictions)."""
        c = self.characteristics
        arrs = [self.fine.sim.status, self.paper.sim.status, c.refine_status, c.at_natural.status, c.prediction.status]
        n = int(sum((np.asarray(a) != Status.OK).sum() for a in arrs))
        # a wing whose summary row holds a non-finite value although every status is ok
        marked = sum(r["status"] != s for r, s in zip(self.wings(), self.wing_status()))
        return n + marked

    def wings(self) -> list[dict]:
        """Per-wing summary rows with exactly :data:`SUMMARY_WING_KEYS`."""
        c = self.characteristics
        pr = jax.tree.map(np.asarray, c.prediction)
        f = np.asarray(c.f_sim)
        rows = []
        st = self.wing_status()
        for i, name in enumerate(self.problem.names):
            row = {
                "name": name,
                "f_natural_hz": pr.omega_n[i] * _HZ,
                "f_damped_hz": pr.omega_d[i] * _HZ,
                "damping_ratio": pr.damping_ratio[i],
                "f_peak_amplitude_hz": f[i, 0],
                "f_max_velocity_hz": f[i, 1],
                "f_max_lift_hz": f[i, 2],
                "f_max_efficiency_hz": f[i, 3],
                "f_peak_corrected_hz": pr.omega_p[i] * _HZ,
                "f_peak_linear_hz": pr.omega_p_linear[i] * _HZ,
                "amplitude_at_natural_deg": np.degrees(np.asarray(c.at_natural.amplitude_rad)[i]),
                "amplitude_at_natural_predicted_deg": np.degrees(pr.A_n[i]),
                "amplitude_at_peak_deg": np.degrees(np.asarray(c.at_peak.amplitude_rad)[i]),
                "amplitude_at_peak_predicted_deg": np.degrees(pr.A_p[i]),
                "max_lift_N": np.asarray(c.at_max_lift.lift_mean_N)[i],
                "lift_at_peak_amplitude_N": np.asarray(c.at_peak.lift_mean_N)[i],
                "status": st[i],
            }
            row = {k: (float(v) if not isinstance(v, str) else v) for k, v in row.items()}
            if row["status"] == "ok" and not all(np.isfinite(v) for v in row.values() if isinstance(v, float)):
                row["status"] = "unstable"  # a non-finite value never passes as ok
            rows.append(row)
        return rows

    def status_counts(self) -> dict:
        """Counts of each status over the sweep points, the refinements and the predictions."""
        c = self.characteristics
        grids = np.concatenate([np.asarray(self.paper.sim.status).ravel(), np.asarray(self.fine.sim.status).ravel()])
        return {
            "sweep_points": count_status(grids),
            "refinements": count_status(c.refine_status),
            "at_natural": count_status(c.at_natural.status),
            "predictions": count_status(c.prediction.status),
            "wings": dict(collections.Counter(self.wing_status())),
            "failed_elements": self.failures(),
        }

    def csv_columns(self) -> dict:
        """Tidy columns, one row per (grid, wing, frequency)."""
        cols: dict[str, list] = {}
        for grid, res in (("paper", self.paper), ("fine", self.fine)):
            W, F = np.asarray(res.sim.amplitude_rad).shape
            sim = jax.tree.map(np.asarray, res.sim)
            block = {
                "grid": [grid] * (W * F),
                "wing": [n for n in self.problem.names for _ in range(F)],
                "frequency_hz": np.tile(np.asarray(res.frequency_hz), W),
                "amplitude_deg": np.degrees(sim.amplitude_rad).ravel(),
                "velocity_amplitude_rad_s": sim.velocity_amplitude_rad_s.ravel(),
                "phase_deg": np.degrees(sim.phase_rad).ravel(),
                "lift_mean_N": sim.lift_mean_N.ravel(),
                "power_electrical_W": sim.power_electrical_W.ravel(),
                "power_aero_W": sim.power_aero_W.ravel(),
                "efficiency": sim.efficiency.ravel(),
                "settle": sim.settle.ravel(),
                "status": status_names(sim.status),
                "theory_amplitude_deg": np.degrees(np.asarray(res.theory_amplitude_rad)).ravel(),
                "theory_velocity_rad_s": np.asarray(res.theory_velocity_rad_s).ravel(),
                "theory_lift_N": np.asarray(res.theory_lift_N).ravel(),
                "theory_efficiency": np.asarray(res.theory_efficiency).ravel(),
            }
            for k, v in block.items():
                cols.setdefault(k, []).extend(list(v))
        return cols


README_FILES = {
    "summary.json": "per-wing characteristic frequencies and amplitudes (SI / Hz / deg), status counts, "
                    "chunk counts, the resolved config and its hash, provenance (versions, devices, time)",
    "sweep.csv": "one row per (grid, wing, frequency): simulated steady state and eq. (31) theory; "
                 "an empty cell is a non-finite value, and its row's status says why",
    "chunks/": "resumable chunks of the simulated points (chunk-NNNNN.npz + manifest.json); "
               "rerun with the same --out to resume an interrupted run",
    "*.png": "figures 7(d), 8, 9 and 11(c, d) of Zhang & Deng (2017) (unless --no-plots)",
}


def _flat_points(problem: Problem, s):
    """The study's (wing, frequency) points, flattened wing-major: paper grid, then fine grid."""
    both = np.concatenate([problem.paper_frequency_hz, problem.frequency_hz])
    F = both.shape[0]
    flat_s = jax.tree.map(lambda x: jnp.repeat(x, F, axis=0), s)
    W = len(problem.names)
    V = jnp.full((W * F,), problem.amplitude, dtype=jnp.float64)
    Omega = jnp.asarray(np.tile(2 * np.pi * both, W), dtype=jnp.float64)
    return both, flat_s, V, Omega


def chunk_plan(problem: Problem, chunk_size: int = DEFAULT_CHUNK_SIZE) -> tuple[str, int, int]:
    """(key, points, chunk size) of a study's resumable chunks, as :func:`run` uses them."""
    from ..config import config_hash

    n = len(problem.names) * (len(problem.paper_frequency_hz) + len(problem.frequency_hz))
    return "sweep:" + config_hash(problem.resolved), n, max(1, min(int(chunk_size), n))


def _csv_sha256(columns: dict) -> str:
    """SHA-256 of the text :func:`flapjax.io.write_csv` writes for these columns."""
    with tempfile.TemporaryDirectory() as d:
        return hashlib.sha256(write_csv(Path(d) / "sweep.csv", columns).encode()).hexdigest()


def _simulate_points(problem: Problem, out, chunk_size: int, progress: bool) -> tuple[SteadyState, dict]:
    """Every (wing, frequency) point of both grids, in resumable chunks (see :func:`run`)."""
    from ..chunks import run_chunked
    from ..progress import info

    s = problem.systems()
    W = len(problem.names)
    both, flat_s, V, Omega = _flat_points(problem, s)
    key, n, size = chunk_plan(problem, chunk_size)  # a chunk never pads beyond the whole study
    chunk_dir = Path(out) / "chunks" if out is not None else None

    def compute(start, stop):
        idx = np.minimum(np.arange(start, start + size), n - 1)  # pad: one shape for every chunk
        part = jax.tree.map(lambda x: x[idx], (flat_s, V, Omega))
        res = batch_simulate(*part, problem.options, chunk=size)
        return {f: np.asarray(getattr(res, f))[: stop - start] for f in _STATE_FIELDS}

    try:
        res = run_chunked(chunk_dir, n, size, compute, key=key, desc="sweep", progress=progress)
    except KeyboardInterrupt:
        if chunk_dir is not None:
            done = len(list(chunk_dir.glob("chunk-*.npz")))
            info(f"flapjax sweep: interrupted; {done} finished chunk(s) kept in {chunk_dir}; "
                 f"run again with --out {out} to resume")
        raise
    chunks = {"total": res.total, "computed": res.computed, "reused": res.reused, "chunk_size": size, "points": n}
    if chunk_dir is not None and progress:
        info(f"chunks: {res.total} total, {res.computed} computed, {res.reused} reused from {chunk_dir}")
    sim = SteadyState(**{f: jnp.asarray(res.arrays[f].reshape(W, -1)) for f in _STATE_FIELDS})
    return sim, chunks


def run(config=None, *, out=None, chunk_size: int | None = None, progress: bool = False) -> Study:
    """Run the frequency-sweep study: paper and fine grids, refined characteristic frequencies.

    The (wing, frequency) points of both grids are simulated in chunks of ``chunk_size``
    through :func:`flapjax.chunks.run_chunked`: with ``out`` each finished chunk is saved
    under ``out/chunks/`` atomically, and a rerun on the same folder (same config, same
    chunk size) reuses the finished chunks. Every chunk is padded to ``chunk_size``
    points, so one compiled program serves them all and the result does not depend on
    which chunks were reused. The characteristic frequencies are then refined below the
    grid spacing on the simulated model (:func:`~flapjax.actuator.characteristic_frequencies`)
    and set beside the predictions of eqs. (29)-(38).

    Arguments:
        config: a ``"sweep"`` :class:`~flapjax.config.Config`, a TOML path, a raw table
            (taken as the user's file) or ``None`` (the shipped ``configs/zhang2017.toml``).
        out: folder of the resumable chunks (``None``: in memory only); the study itself is
            written by ``Study.save(out)``.
        chunk_size: points per chunk (default :data:`DEFAULT_CHUNK_SIZE`).
        progress: show progress bars and the chunk counts (stderr).

    Returns:
        A :class:`flapjax.study.Study` of kind ``"sweep"``: ``summary`` (``wings`` rows with
        :data:`SUMMARY_WING_KEYS`, ``status_counts``, ``chunks``, ``results_sha256``),
        ``tables["sweep.csv"]``, the four figures, and ``data`` = ``{"sweep": SweepRun,
        "problem": Problem, "wings": rows}``.

    Raises:
        ConfigError: a bad config, a bad ``chunk_size``, or an ``out`` holding chunks of another run.
    """
    from ..chunks import check_folder
    from ..progress import info, progress as bar
    from . import _plots

    cfg = config_from_dict(config) if isinstance(config, dict) else C.resolve("sweep", config)
    problem = problem_from_config(cfg)
    chunk_size = DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise C.ConfigError(problem.source, "--chunk-size", f"must be a positive integer, got {chunk_size}")
    if out is not None:
        check_folder(Path(out) / "chunks", *chunk_plan(problem, chunk_size))
    if progress:
        F = len(problem.frequency_hz) + len(problem.paper_frequency_hz)
        info(f"flapjax sweep: {len(problem.names)} wings x {F} frequencies from {problem.source}")
    sim, chunks = _simulate_points(problem, out, chunk_size, progress)
    s = problem.systems()
    W = len(problem.names)
    both = np.concatenate([problem.paper_frequency_hz, problem.frequency_hz])
    A, Av, L, E = analytic_curves(s, jnp.full((W,), problem.amplitude, dtype=jnp.float64), 2 * np.pi * jnp.asarray(both))
    full = SweepResult(jnp.asarray(both), sim, A, Av, L, E)
    split = lambda sl: jax.tree.map(lambda a: a[..., sl], full)  # noqa: E731
    n_paper = len(problem.paper_frequency_hz)
    paper, fine = split(slice(0, n_paper)), split(slice(n_paper, None))
    with bar(total=1, desc="refine characteristic frequencies", unit="step", disable=not progress) as pb:
        ch = characteristic_frequencies(s, problem.amplitude, fine, problem.options)
        pb.update(1)
    data = SweepRun(problem, fine, paper, ch, chunks)
    rows, columns, fails = data.wings(), data.csv_columns(), data.failures()
    from .. import __version__

    summary = {
        "flapjax_version": __version__,
        "config": {"path": problem.source, "hash": C.config_hash(problem.resolved), "resolved": problem.resolved},
        "wings": rows,
        "status_counts": data.status_counts(),
        "chunks": chunks,
        "results_sha256": _csv_sha256(columns),
    }
    bad = [r["status"] for r in rows if r["status"] != "ok"]
    status = "ok" if not fails else (bad[0] if bad else Status.NOT_CONVERGED.name.lower())
    return Study(
        kind="sweep",
        title="flapjax sweep: frequency sweep of the resonant actuator",
        summary=summary,
        config=cfg,
        status=status,
        headline=f"sweep: {W} wing(s) x {len(both)} frequencies, {fails} failed element(s)",
        tables={"sweep.csv": columns},
        figures=_plots.figures(data),
        readme=dict(README_FILES),
        data={"sweep": data, "problem": problem, "wings": rows},
    )


run.takes_out = True
