"""The four-bar flapping linkage of Vejdani et al. (2022), Sec. 2.

Kinematics and transmission (eqs. (1)-(2)), stroke and the symmetry objective J_design
(:mod:`._kinematics`); the link-length design as one :class:`flapjax.optimize.AbstractProblem`
(:class:`LinkageDesign`); inverse kinematics for split-cycle wing motion (Sec. 5.1, Fig. 7);
the ``linkage`` config kind and the study ``run(config) -> Study``.

Example:
    >>> from flapjax import linkage, optimize
    >>> prob = linkage.design_problem(linkage.load_config().values)
    >>> res = optimize.solve(prob, linkage.solver_options())
    >>> res.objective * prob.j_ref  # J_design (rad^3)
"""

from ._kinematics import (Linkage, Stroke, asin_argument, assembly_margins, check_linkage, diagonal, gamma, grashof,
                          half_stroke_beta, j_design, j_design_curves, make_linkage, rocker_angle, stroke,
                          transmission, transmission_angle, transmission_angle_range, transmission_eq2,
                          transmission_prime, wing_angle, wing_kinematics)
from ._inverse import MotorProfile, forward_check, integrate_crank, inverse_kinematics, split_cycle_profile
from ._design import LinkageDesign, complete_starts, make_design, max_feasible_stroke, solver_options
from ._config import KIND, SCHEMA, design_problem, initial_linkage, load_config
from ._study import run

__all__ = [
    "Linkage", "make_linkage", "diagonal", "gamma", "asin_argument", "rocker_angle", "transmission",
    "transmission_prime", "transmission_eq2", "transmission_angle", "transmission_angle_range", "assembly_margins",
    "grashof", "check_linkage", "Stroke", "stroke", "wing_angle", "wing_kinematics", "half_stroke_beta", "j_design",
    "j_design_curves",
    "split_cycle_profile", "MotorProfile", "inverse_kinematics", "integrate_crank", "forward_check",
    "LinkageDesign", "make_design", "solver_options", "max_feasible_stroke", "complete_starts",
    "KIND", "SCHEMA", "design_problem", "initial_linkage", "load_config", "run",
]
