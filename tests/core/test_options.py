"""String options are checked when their object is built: every allowed value builds, a typo is one
ValueError line that names the field and lists the allowed values (before: SimOptions' ``stepping``,
``adjoint`` and ``initial`` took any other string as their second branch)."""

import jax.numpy as jnp
import pytest

import flapjax  # noqa: F401  (float64)
from flapjax.actuator import Actuator, SimOptions, System
from flapjax.optimize import SolverOptions

SIM = {"method": ("harmonic", "transient"), "model": ("nonlinear", "linear"), "initial": ("analytic", "rest"),
       "adjoint": ("checkpoint", "forward"), "stepping": ("fixed", "adaptive")}


def _one_line_error(build, owner, name, allowed, typo):
    with pytest.raises(ValueError) as e:
        build(typo)
    msg = str(e.value)
    assert "\n" not in msg and f"{owner}.{name}" in msg and repr(typo) in msg, msg
    assert all(repr(a) in msg for a in allowed), msg


@pytest.mark.parametrize("name", sorted(SIM))
def test_sim_options_check_every_string_field(name):
    for value in SIM[name]:
        assert getattr(SimOptions(**{name: value}), name) == value
    for typo in (SIM[name][-1][:-1], SIM[name][0].upper(), ""):
        _one_line_error(lambda v: SimOptions(**{name: v}), "SimOptions", name, SIM[name], typo)


def test_drive_kinds_are_checked():
    from zd_fixtures import table1

    a = table1().actuator
    _one_line_error(lambda v: Actuator(a.motor, a.gear, a.spring, drive=v), "Actuator", "drive", ("voltage", "current"),
                    "volts")
    one = jnp.ones(())
    assert System(*(one,) * 9, drive="current").drive == "current"
    _one_line_error(lambda v: System(*(one,) * 9, drive=v), "System", "drive", ("voltage", "current"), "Voltage")


def test_solver_and_design_options_are_checked():
    _one_line_error(lambda v: SolverOptions(inner_solver=v), "SolverOptions", "inner_solver", ("adam", "lbfgs"), "bfgs")
    _one_line_error(lambda v: SolverOptions(polish_hessian=v), "SolverOptions", "polish_hessian",
                    ("autodiff", "central"), "centre")
    from flapjax.design import DesignProblem, ActuatorBench
    from zd_fixtures import table1, wing

    p = table1()

    def problem(method):
        return DesignProblem(base=ActuatorBench(wing(2), p.actuator, p.aero, 6.0), lower=jnp.array([0.001, 4.0]),
                             upper=jnp.array([0.05, 30.0]), limits=jnp.array([0.3, 0.9]),
                             variables=("actuator.spring.stiffness", "actuator.gear.ratio"), log_scale=(True, True),
                             objective="max_lift", constraint_names=("amplitude_min", "amplitude_max"), method=method)

    assert problem("analytic").method == "analytic"
    _one_line_error(problem, "DesignProblem", "method", ("harmonic", "analytic"), "analytical")


def test_wingbeat_adjoint_is_checked_before_anything_runs():
    from flapjax.vehicle._wingbeat import wingbeat

    _one_line_error(lambda v: wingbeat(None, None, None, None, adjoint=v), "wingbeat", "adjoint", ("forward", "reverse"),
                    "backward")
