"""The resonant actuator of Zhang & Deng (2017): DC motor + gear + torsion spring driving a wing.

Parameters and model (wing, aero, actuator, lumped system of eqs. (10)-(11)) -> theory
(eqs. (29)-(44)) and solvers (harmonic balance, transient) -> the frequency-sweep study
(:func:`run` -> :class:`flapjax.study.Study`).

    >>> from flapjax.actuator import run
    >>> study = run("configs/zhang2017.toml")          # or a Config, a dict, None
    >>> study.data["wings"][0]["f_natural_hz"]
"""

from ._wing import (
    Wing,
    PlanformWing,
    offset_correction,
    stack,
)
from ._aero import (
    Aero,
    lift_coefficient,
    drag_coefficient,
    damping_coefficient,
    lift_instantaneous,
    lift_mean_sinusoidal,
)
from ._model import (
    Motor,
    Gear,
    Spring,
    WireSpring,
    Actuator,
    System,
    lump,
    spring_stiffness_from_wire,
)
from ._theory import (
    natural_frequency,
    perturbation_parameters,
    slow_flow,
    frequency_response_residual,
    amplitude_multiple_scales,
    amplitude_natural,
    equivalent_damping,
    total_linear_damping,
    damping_ratio,
    damped_frequency,
    amplitude,
    amplitude_residual,
    amplitude_seed,
    phase,
    peak,
    peak_linear,
    power_aero_mean,
    power_electrical_mean,
    efficiency,
    lift_mean,
    linearisation_error,
    linearisation_error_min,
    Prediction,
    predict,
)
from ._simulate import (
    SimOptions,
    SteadyState,
    simulate,
    trajectory,
    vector_field,
    linear_damping_39,
)
from ._periodic import (
    HarmonicOptions,
    solve_harmonics,
    reconstruct,
    steady_state_harmonic,
    current_peak,
)
from ._sweep import (
    SweepResult,
    Characteristics,
    sweep,
    characteristic_frequencies,
    analytic_curves,
    batch_simulate,
)
from ._config import (
    KIND,
    SCHEMA,
    CONFIG_TABLES,
    Problem,
    load_problem,
    problem_from_config,
    problem_from_dict,
    config_from_dict,
)
from ._study import (
    run,
    SweepRun,
    chunk_plan,
    SUMMARY_WING_KEYS,
    DEFAULT_CHUNK_SIZE,
)
from ._plots import (
    fig7d,
    fig8,
    fig9,
    fig11cd,
    figures,
    save_all,
)

__all__ = sorted(n for n in dir() if not n.startswith("_"))
