"""The vehicle: motors, gears, springs and linkages driving the hovering body (the flight model of
:mod:`flapjax.flight` with a drive train; its names are re-exported here).

Chain: drive trains (:class:`Drive`: :class:`flapjax.actuator.Motor`, :class:`flapjax.actuator.Gear`,
friction, spring, stroke stops, and the map s -> phi, :class:`Direct` or :class:`FourBar`) ->
:class:`VehicleParams` (the :mod:`flapjax.hover` body, one drive per wing, blade-element or lumped
aero, passive pitch, optionally clamped) -> equations of motion (:func:`evaluate`, Lagrangian of
the hover body pulled back through the drive maps) -> voltage waveforms of the inputs u
(:func:`voltage`: six for the cosine, 2 (level_count + 1) for the levels) -> one drive period with its energy integrals (:func:`wingbeat`, :func:`cycle`,
:func:`trajectory`) and the Poincare map on the full state (:func:`vehicle_map`).

Hover and control: the hovering limit cycle by shooting on the voltage waveform
(:func:`find_vehicle_limit_cycle`, :class:`VehicleLimitCycle`), its Floquet multipliers
(:func:`vehicle_floquet`), the full-state per-wingbeat LQR on the waveform inputs (and
optionally the period; :func:`vehicle_lqr`) and its nonlinear closed loop (:func:`vehicle_closed_loop`); the study
:func:`run` (``flapjax vehicle``) on the config kind ``vehicle`` (:func:`load_config`).

State y = [x, y, z, roll, pitch, yaw, s_L, s_R, their rates (8), (i_L, i_R with inductance)].
"""

from ..flight import Direct, Drive, FourBar, drive_potential, motor_torque, reflected_inertia, stroke_map
from ..flight import (
    N_STATES,
    VehicleParams,
    scale_design,
    aero_loads,
    armature_current,
    bias_forces,
    energy,
    evaluate,
    hover_coordinates,
    kinetic_energy,
    mass_matrix,
    passive_pitch,
    potential_energy,
    stroke_and_current,
)
from ._waveform import input_names, split_cosine, voltage, voltage_cosine, voltage_levels
from ._wingbeat import DEFAULT_STEPS, INTEGRALS, cycle, trajectory, vehicle_map, wingbeat
from ..orbit import NEUTRAL_STATES, neutral_directions
from ._map import SIGMA_RANGE, VehicleMap, clip_inputs, controls_to_u, crank_shift, state_scale, u_to_controls
from ._hover import (CONTROL_NAMES, FREE_DEFAULT, LEVEL_CONTROL_NAMES, VehicleLimitCycle, find_vehicle_limit_cycle,
                     limit_cycle_guess, peak_voltage, vehicle_floquet, vehicle_jacobians, hover_solution, hover_power)
from ._control import (RECOVERY_PERTURBATIONS, input_scale, recovery_groups, recovery_states, stabilizability,
                       tune_vehicle_weights, vehicle_closed_loop, vehicle_lqr, vehicle_recovery_metrics, weight_groups)
from ._config import KIND, load_config, vehicle_params_from_config
from ._study import README_FILES, STATE_NAMES, initial_waveform, pitch_report, run, state_names
from ._mjcf import to_mjcf

__all__ = [
    # drive trains
    "Direct", "FourBar", "Drive", "stroke_map", "motor_torque", "drive_potential", "reflected_inertia",
    # model
    "VehicleParams", "N_STATES", "scale_design", "hover_coordinates", "passive_pitch", "kinetic_energy", "potential_energy",
    "energy", "mass_matrix", "bias_forces", "aero_loads", "armature_current", "stroke_and_current", "evaluate",
    # waveforms
    "split_cosine", "voltage_cosine", "voltage_levels", "voltage", "input_names",
    # one wingbeat
    "INTEGRALS", "DEFAULT_STEPS", "wingbeat", "cycle", "vehicle_map", "trajectory",
    # the wingbeat map of the periodic-orbit core (flapjax.orbit)
    "VehicleMap", "SIGMA_RANGE",
    # hover
    "CONTROL_NAMES", "LEVEL_CONTROL_NAMES", "NEUTRAL_STATES", "FREE_DEFAULT", "controls_to_u", "u_to_controls",
    "state_scale", "neutral_directions", "crank_shift", "peak_voltage", "VehicleLimitCycle",
    "find_vehicle_limit_cycle", "limit_cycle_guess", "vehicle_jacobians", "vehicle_floquet", "hover_solution", "hover_power",
    # control
    "RECOVERY_PERTURBATIONS", "input_scale", "clip_inputs", "stabilizability", "vehicle_lqr", "vehicle_closed_loop",
    "vehicle_recovery_metrics", "weight_groups", "recovery_groups", "recovery_states", "tune_vehicle_weights",
    # config and study
    "KIND", "load_config", "vehicle_params_from_config", "README_FILES", "STATE_NAMES", "state_names", "pitch_report",
    "initial_waveform", "run",
    # interop
    "to_mjcf",
]
