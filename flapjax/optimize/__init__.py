"""The constrained-optimisation core that every design problem in flapjax uses.

One problem object (:class:`AbstractProblem`: objective, inequality and equality
constraints, box bounds), one augmented-Lagrangian solver with a pluggable inner
solver (projected Adam or sine-transformed L-BFGS), vmapped multi-start, a KKT polish
with verified multipliers, envelope-theorem sensitivities with a finite-difference
check, optimality checks (dense grid for 2 variables, local neighbourhood otherwise),
one derivative-free baseline (Nelder-Mead), and one :class:`Result` with a status.

Example:
    >>> sol = solve(MyProblem(...), SolverOptions(starts=8))
    >>> sol.status, sol.objective, sol.design
"""

from ._problem import AbstractProblem, Evaluation, stack_problems
from ._solver import SolverOptions, kkt_blocks_central, polish, solve_starts
from ._solve import (Result, objective_scale, parameter_values, polish_result, reoptimized_value, solve, solve_many, start_points,
                     with_central_blocks)
from ._nonsmooth import NonsmoothOptions, NonsmoothResult, minimize_nonsmooth, min_norm_convex
from ._checks import (SIGNIFICANT_ELASTICITY, check_sensitivities, elasticities, grid_check, local_check, nelder_mead,
                      optimality_check)

__all__ = ["AbstractProblem", "Evaluation", "SolverOptions", "Result", "solve", "solve_many", "start_points",
           "objective_scale", "parameter_values", "reoptimized_value", "with_central_blocks", "polish_result", "polish", "kkt_blocks_central",
           "solve_starts", "stack_problems", "check_sensitivities", "elasticities", "SIGNIFICANT_ELASTICITY", "grid_check", "local_check", "nelder_mead",
           "optimality_check", "NonsmoothOptions", "NonsmoothResult", "minimize_nonsmooth", "min_norm_convex"]
