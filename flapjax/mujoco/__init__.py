"""Fly a flapjax vehicle in MuJoCo (the optional ``mujoco`` extra: ``pip install 'flapjax[mujoco]'``).

:func:`load_model` is the exported vehicle (:func:`flapjax.vehicle.to_mjcf`) as a ``mujoco.MjModel``;
:func:`simulate` steps it with flapjax's blade-element aerodynamics, passive pitch, motor voltage
waveform, stroke stops and friction, evaluated at every RK4 stage from MuJoCo's state and applied
through ``ctrl`` and ``qfrc_applied`` (:mod:`flapjax.mujoco._runtime`), optionally under the per-wingbeat
LQR (:func:`lqr_controller`); :func:`to_mujoco_state` and
:func:`from_mujoco_state` map flapjax's state y [16] to MuJoCo's qpos, qvel and back; :func:`run` is the
``flapjax mujoco`` study (the hover flown in MuJoCo against flapjax's wingbeat). Direct drive only.
Importing this module does not import ``mujoco``; the functions that need it say how to install it.
"""

from ._runtime import Forcing, from_mujoco_state, load_model, lqr_controller, simulate, to_mujoco_state
from ._study import hover_from_summary, plot_comparison, render_strip, run

__all__ = ["load_model", "to_mujoco_state", "from_mujoco_state", "Forcing", "simulate", "lqr_controller", "run",
           "hover_from_summary", "plot_comparison", "render_strip"]
