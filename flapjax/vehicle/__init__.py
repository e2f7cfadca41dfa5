"""The vehicle: motors, gears, springs and linkages driving the hovering body (issue 13, phase 1).

Chain: drive trains (:class:`Drive`: :class:`flapjax.actuator.Motor`, :class:`flapjax.actuator.Gear`,
friction, spring, stroke stops, and the map s -> phi, :class:`Direct` or :class:`FourBar`) ->
:class:`VehicleParams` (the :mod:`flapjax.hover` body, one drive per wing, blade-element or lumped
aero, passive pitch, optionally clamped) -> equations of motion (:func:`evaluate`, Lagrangian of
the hover body pulled back through the drive maps) -> voltage waveforms of the six inputs u
(:func:`voltage`) -> one drive period with its energy integrals (:func:`wingbeat`, :func:`cycle`,
:func:`trajectory`) and the Poincare map on the full state (:func:`vehicle_map`).

State y = [x, y, z, roll, pitch, yaw, s_L, s_R, their rates (8), (i_L, i_R with inductance)].
"""

from ._drive import Direct, Drive, FourBar, drive_potential, motor_torque, reflected_inertia, stroke_map
from ._model import (
    N_STATES,
    VehicleParams,
    aero_loads,
    bias_forces,
    energy,
    evaluate,
    hover_coordinates,
    kinetic_energy,
    mass_matrix,
    passive_pitch,
    potential_energy,
)
from ._waveform import split_cosine, voltage, voltage_cosine, voltage_levels
from ._wingbeat import DEFAULT_STEPS, INTEGRALS, cycle, trajectory, vehicle_map, wingbeat

__all__ = [
    # drive trains
    "Direct", "FourBar", "Drive", "stroke_map", "motor_torque", "drive_potential", "reflected_inertia",
    # model
    "VehicleParams", "N_STATES", "hover_coordinates", "passive_pitch", "kinetic_energy", "potential_energy",
    "energy", "mass_matrix", "bias_forces", "aero_loads", "evaluate",
    # waveforms
    "split_cosine", "voltage_cosine", "voltage_levels", "voltage",
    # one wingbeat
    "INTEGRALS", "DEFAULT_STEPS", "wingbeat", "cycle", "vehicle_map", "trajectory",
]
