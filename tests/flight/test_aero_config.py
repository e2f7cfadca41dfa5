"""The config's coefficient law and planform keys (``aero.lift_law`` and its tables, ``wing.planform`` and its
tables): params_from_config builds them, the vehicle kind checks them too, and each refusal names its key."""

import numpy as np
import pytest

import flapjax  # noqa: F401  (float64)
from flapjax import flight
from flapjax.config import ConfigError, load
from flapjax.hover import params_from_config


def test_config_builds_the_law_and_the_planform_and_names_the_keys():
    c = load("hover", table={"aero": {"lift_law": "dickinson1999", "dickinson1999": {"lift_amplitude": 1.6,
                                                                                   "drag_phase": "10 deg"}},
                             "wing": {"planform": "beta", "beta": {"r2": 0.55}}})
    p = params_from_config(c)
    assert type(p.lift_law) is flight.Dickinson1999Law and float(p.lift_law.lift_amplitude) == 1.6
    assert abs(float(p.lift_law.drag_phase) - np.radians(10.0)) < 1e-15 and float(p.lift_law.lift_rate) == 2.13
    assert type(p.planform) is flight.BetaPlanform and float(p.planform.r2) == 0.55
    c = load("hover", table={"aero": {"lift_law": "table", "table": {"alpha": [0, 45, 90], "lift": [0, 1.5, 0],
                                                                     "drag": [0.1, 1.5, 3]}},
                             "wing": {"planform": "table", "table": {"radius": [0, 0.4, 1], "chord": [1, 2, 1]}}})
    p = params_from_config(c)
    assert not p.lift_law.full_range and abs(float(p.lift_law.alpha[-1]) - np.pi / 2) < 1e-15
    assert type(p.planform) is flight.TablePlanform
    for table, key in [({"wing": {"planform": "beta"}}, "wing.beta.r2"),
                       ({"wing": {"beta": {"r2": 0.5}}}, "wing.beta.r2"),
                       ({"wing": {"planform": "beta", "beta": {"r2": 0.8}}}, "wing.beta.r2"),
                       ({"wing": {"planform": "table", "table": {"radius": [0, 0.5], "chord": [1, 1]}}}, "wing.table.radius"),
                       ({"aero": {"lift_law": "table"}}, "aero.table.alpha"),
                       ({"aero": {"lift_law": "table", "table": {"alpha": [0, 90], "lift": [0, 1, 2],
                                                                 "drag": [0, 1]}}}, "aero.table.lift"),
                       ({"aero": {"table": {"drag": [0, 1]}}}, "aero.table.drag"),
                       ({"aero": {"lift_law": "robofly"}}, "aero.lift_law"),
                       ({"aero": {"vejdani": {"amplitude": -1.0}}}, "aero.vejdani.amplitude")]:
        with pytest.raises(ConfigError) as e:
            load("hover", table=table)
        assert e.value.key == key, (table, str(e.value))


def test_vehicle_kind_checks_the_law_and_the_lumped_wing_takes_the_planforms_moments():
    from flapjax.vehicle._config import lumped_wing

    with pytest.raises(ConfigError) as e:
        load("vehicle", table={"aero": {"model": "lumped", "lift_law": "sin2a"}})
    assert e.value.key == "aero.lift_law"
    with pytest.raises(ConfigError) as e:
        load("vehicle", table={"wing": {"planform": "beta"}})
    assert e.value.key == "wing.beta.r2"
    c = load("vehicle", table={"aero": {"model": "lumped"}, "wing": {"planform": "beta", "beta": {"r2": 0.55}}})
    w = lumped_wing(c["wing"])
    m, S = c["wing"]["mass"], c["wing"]["length"]
    assert abs(float(w.r2_hat) - 0.55) < 1e-15 and abs(float(w.inertia_kg_m2) - m * S**2 / 3) < 1e-15 * m * S**2


def test_config_selects_the_centre_of_pressure_and_the_rotational_damping_for_hinged_wings():
    """``aero.centre_of_pressure``, ``aero.moving`` and ``aero.rotational_damping`` build the pitching loads'
    options (SI, the given constants); without pitch hinges, or the moving table without its choice, each is
    refused by its key."""
    from flapjax.vehicle import vehicle_params_from_config

    hinge = {"enabled": True, "stiffness": 7.0e-4}
    c = load("hover", table={"hinge": hinge, "aero": {"centre_of_pressure": "moving", "moving": {"slope": 0.8},
                                                      "rotational_damping": 5.0}})
    p = params_from_config(c)
    assert type(p.centre_of_pressure) is flight.MovingCentreOfPressure
    assert (float(p.centre_of_pressure.offset), float(p.centre_of_pressure.slope)) == (0.05, 0.8)
    assert float(p.rotational_damping.coefficient) == 5.0
    # 45 deg: x_cp / c = 0.05 + 0.8 / 4 behind the leading edge (the fit; tanh blend 1 - 7e-14 away from 90 deg)
    assert abs(float(p.centre_of_pressure.fraction(np.pi / 4)) - 0.25) < 1e-12
    d = params_from_config(load("hover"))
    assert type(d.centre_of_pressure) is flight.QuarterChord and d.rotational_damping is None
    for kind, table, key in [("hover", {"aero": {"rotational_damping": 5.0}}, "aero.rotational_damping"),
                             ("hover", {"aero": {"centre_of_pressure": "moving"}}, "aero.centre_of_pressure"),
                             ("hover", {"hinge": hinge, "aero": {"moving": {"offset": 0.1}}}, "aero.moving.offset"),
                             ("hover", {"hinge": hinge, "aero": {"rotational_damping": -1.0}}, "aero.rotational_damping"),
                             ("hover", {"hinge": hinge, "aero": {"centre_of_pressure": "half_chord"}},
                              "aero.centre_of_pressure"),
                             ("vehicle", {"aero": {"centre_of_pressure": "moving"}}, "aero.centre_of_pressure")]:
        with pytest.raises(ConfigError) as e:
            load(kind, table=table)
        assert e.value.key == key, (table, str(e.value))
    pv = vehicle_params_from_config(load("vehicle", table={"hinge": hinge, "aero": {"rotational_damping": 5.0}}))
    assert float(pv.body.rotational_damping.coefficient) == 5.0 and type(pv.body.centre_of_pressure) is flight.QuarterChord
