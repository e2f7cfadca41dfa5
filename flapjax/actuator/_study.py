"""Typed results of a resonant-actuator study, and their JSON/CSV forms.

:func:`run_study` runs a :class:`~flapjax.actuator._config.Problem` end to end (paper and
fine sweeps, characteristic frequencies, analytic predictions) and returns a
:class:`Study`, which knows how to write ``summary.json`` and ``sweep.csv``.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..io import provenance, write_csv, write_json, write_readme
from ._config import Problem
from ._simulate import SteadyState
from ..status import Status, count_status, status_names
from ._sweep import Characteristics, SweepResult, analytic_curves, batch_simulate, characteristic_frequencies

__all__ = ["Study", "run_study", "chunk_plan", "SUMMARY_WING_KEYS", "DEFAULT_CHUNK_SIZE"]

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

_HZ = 1.0 / (2 * np.pi)

DEFAULT_CHUNK_SIZE = 512
_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(SteadyState))


@dataclasses.dataclass
class Study:
    """A finished sweep study.

    Attributes:
        problem: the :class:`~flapjax.actuator._config.Problem` it ran.
        fine, paper: :class:`~flapjax.actuator._sweep.SweepResult` on the fine and the paper grids.
        characteristics: :class:`~flapjax.actuator._sweep.Characteristics` (refined on the simulated model).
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

    def summary(self, results_sha256: str | None = None) -> dict:
        """The ``summary.json`` document.

        Keys: ``flapjax_version``, ``config`` (path, hash, resolved config, provenance:
        versions, devices, timestamp), ``wings`` (one row per wing), ``status_counts``,
        ``chunks`` (total/computed/reused) and ``results_sha256`` (of ``sweep.csv``).
        """
        from .. import __version__

        prov = provenance(self.problem.resolved, config_file=self.problem.source)
        return {
            "flapjax_version": __version__,
            "config": {
                "path": self.problem.source,
                "hash": prov["config_hash"],
                "resolved": self.problem.resolved,
                "provenance": prov,
            },
            "wings": self.wings(),
            "status_counts": self.status_counts(),
            "chunks": self.chunks,
            "results_sha256": results_sha256,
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

    def save(self, out: str | Path) -> None:
        """Write ``sweep.csv``, ``summary.json`` and ``README.txt`` into ``out`` (atomically).

        ``summary.json`` is written last: its presence marks a finished run.
        """
        out = Path(out)
        text = write_csv(out / "sweep.csv", self.csv_columns())
        write_readme(out, README_FILES, title="flapjax sweep: frequency sweep of the resonant actuator")
        write_json(out / "summary.json", self.summary(hashlib.sha256(text.encode()).hexdigest()))


README_FILES = {
    "summary.json": "per-wing characteristic frequencies and amplitudes (SI / Hz / deg), status counts, "
                    "chunk counts, the resolved config, its hash and provenance (versions, devices, time)",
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
    """(key, points, chunk size) of a study's resumable chunks, as :func:`run_study` uses them."""
    from ..config import config_hash

    n = len(problem.names) * (len(problem.paper_frequency_hz) + len(problem.frequency_hz))
    return "sweep:" + config_hash(problem.resolved), n, max(1, min(int(chunk_size), n))


def run_study(
    problem: Problem,
    *,
    progress: bool = False,
    chunk_dir: str | Path | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> Study:
    """Run a problem's paper-grid and fine-grid sweeps and refine its characteristic frequencies.

    The (wing, frequency) points of both grids are simulated in chunks of
    ``chunk_size`` through :func:`flapjax.chunks.run_chunked`: with ``chunk_dir``
    each finished chunk is saved there atomically, and a rerun on the same folder
    (same config, same chunk size) reuses the finished chunks. Every chunk is padded
    to ``chunk_size`` points, so one compiled program serves them all and the
    result does not depend on which chunks were reused.

    Arguments:
        problem: a loaded :class:`~flapjax.actuator._config.Problem`.
        progress: show a progress bar on a terminal.
        chunk_dir: folder of the resumable chunks (``None``: in memory only).
        chunk_size: points per chunk.

    Returns:
        A :class:`Study` (``study.chunks`` holds the chunk counts).
    """
    from ..chunks import run_chunked

    s = problem.systems()
    W = len(problem.names)
    n_paper = len(problem.paper_frequency_hz)
    both, flat_s, V, Omega = _flat_points(problem, s)
    key, n, size = chunk_plan(problem, chunk_size)  # a chunk never pads beyond the whole study

    def compute(start, stop):
        idx = np.minimum(np.arange(start, start + size), n - 1)  # pad: one shape for every chunk
        part = jax.tree.map(lambda x: x[idx], (flat_s, V, Omega))
        out = batch_simulate(*part, problem.options, chunk=size)
        return {f: np.asarray(getattr(out, f))[: stop - start] for f in _STATE_FIELDS}

    res = run_chunked(chunk_dir, n, size, compute, key=key, desc="sweep", progress=progress)
    sim = SteadyState(**{f: jnp.asarray(res.arrays[f].reshape(W, -1)) for f in _STATE_FIELDS})
    A, Av, L, E = analytic_curves(s, jnp.full((W,), problem.amplitude, dtype=jnp.float64), 2 * np.pi * jnp.asarray(both))
    full = SweepResult(jnp.asarray(both), sim, A, Av, L, E)
    split = lambda sl: jax.tree.map(lambda a: a[..., sl], full)
    paper, fine = split(slice(0, n_paper)), split(slice(n_paper, None))
    from ..progress import progress as bar

    with bar(total=1, desc="refine characteristic frequencies", unit="step", disable=not progress) as pb:
        ch = characteristic_frequencies(s, problem.amplitude, fine, problem.options)
        pb.update(1)
    chunks = {"total": res.total, "computed": res.computed, "reused": res.reused, "chunk_size": size, "points": n}
    return Study(problem, fine, paper, ch, chunks)
