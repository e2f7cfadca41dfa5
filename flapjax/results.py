"""Typed results of a resonant-actuator study, and their JSON/CSV forms.

:func:`run_study` runs a :class:`~flapjax.problem.Problem` end to end (paper and
fine sweeps, characteristic frequencies, analytic predictions) and returns a
:class:`Study`, which knows how to write ``summary.json`` and ``sweep.csv``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import numpy as np

from .io import provenance, write_csv, write_json
from .problem import Problem
from .status import Status, status_names
from .sweep import Characteristics, SweepResult, characteristic_frequencies, sweep

__all__ = ["Study", "run_study", "SUMMARY_WING_KEYS"]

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


@dataclasses.dataclass
class Study:
    """A finished sweep study.

    Attributes:
        problem: the :class:`~flapjax.problem.Problem` it ran.
        fine, paper: :class:`~flapjax.sweep.SweepResult` on the fine and the paper grids.
        characteristics: :class:`~flapjax.sweep.Characteristics` (refined on the simulated model).
    """

    problem: Problem
    fine: SweepResult
    paper: SweepResult
    characteristics: Characteristics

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
        return int(sum((np.asarray(a) != Status.OK).sum() for a in arrs))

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
            rows.append({k: (float(v) if not isinstance(v, str) else v) for k, v in row.items()})
        return rows

    def summary(self) -> dict:
        """The ``summary.json`` document: ``{"flapjax_version", "config", "wings"}``."""
        from . import __version__

        prov = provenance(self.problem.resolved)
        return {
            "flapjax_version": __version__,
            "config": {
                "path": self.problem.source,
                "hash": prov["config_hash"],
                "resolved": self.problem.resolved,
                "provenance": prov,
            },
            "wings": self.wings(),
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
        """Write ``sweep.csv`` and ``summary.json`` into ``out`` (atomically)."""
        out = Path(out)
        write_csv(out / "sweep.csv", self.csv_columns())
        write_json(out / "summary.json", self.summary())


def run_study(problem: Problem, *, progress: bool = False) -> Study:
    """Run a problem's paper-grid and fine-grid sweeps and refine its characteristic frequencies.

    Arguments:
        problem: a loaded :class:`~flapjax.problem.Problem`.
        progress: show a progress bar on a terminal.

    Returns:
        A :class:`Study`.
    """
    from .progress import progress as bar

    s = problem.systems()
    W = len(problem.names)
    total = W * (len(problem.frequency_hz) + len(problem.paper_frequency_hz))
    with bar(total=total, desc="sweep", unit="pt") as pb:
        tick = pb.update if progress else None
        # one batch for both grids: one compiled chunk shape serves the whole study
        n_paper = len(problem.paper_frequency_hz)
        both = np.concatenate([problem.paper_frequency_hz, problem.frequency_hz])
        res = sweep(s, problem.amplitude, both, problem.options, progress=tick)
        split = lambda sl: jax.tree.map(lambda a: a[..., sl], res)
        paper, fine = split(slice(0, n_paper)), split(slice(n_paper, None))
    ch = characteristic_frequencies(s, problem.amplitude, fine, problem.options)
    return Study(problem, fine, paper, ch)
