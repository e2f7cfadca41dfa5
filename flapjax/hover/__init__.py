"""3D hover of a two-winged flapping robot (Vejdani et al. 2022, Secs. 3-5.1).

8-DoF multibody model by an autodiff Lagrangian, blade-element quasi-steady
aerodynamics, split-cycle wing kinematics, the Poincare map with its Jacobians,
and hovering limit cycles by multiple shooting with Floquet multipliers.
"""

from ._kinematics import pitch_angle, period, piece_state, segment_times, subintervals, wing_kinematics
from ._model import (
    HoverParams,
    bias_forces,
    body_poses,
    blade_element,
    dynamics,
    generalized_aero,
    kinetic_energy,
    lift_drag_coefficients,
    mass_matrix,
    momentum_global,
    potential_energy,
    rotation_zyx,
    segment_geometry,
    segment_lift_drag,
)
from ._poincare import (
    N_INTEGRALS,
    evaluate,
    flow,
    poincare_jacobians,
    poincare_map,
    simulate_cycle,
    state_scale,
    wingbeat,
    cycle_means,
)
from ._limit_cycle import (
    NEUTRAL_STATES,
    SHAPE_NAMES,
    LimitCycle,
    find_limit_cycle,
    floquet,
    neutral_directions,
    shape_to_u,
    u_to_shape,
)
from ._config import SCHEMA, load_hover_config, params_from_config
