"""The vehicle co-design with wings on pitch hinges: the stretched plate, the config's hinge variables and
their refusals, and the hover chain's derivatives in the hinge's stiffness, rest angle and stop angle and in
the planform's r2 against central differences of re-solved cycles."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flapjax.config import ConfigError
from flapjax.flight import WingInertia
from flapjax.flight._hinge import scaled_plate


def test_stretched_plate_against_the_plate_and_point_masses():
    """A uniform plate stretched is the uniform plate of the new span and chord (Eq. of
    :meth:`WingInertia.plate`); a cloud of point masses stretched has the inertia summed point by point."""
    a = WingInertia.plate(0.2e-3, 0.075, 0.030)
    b = scaled_plate(a, 1.2, 0.9)
    ref = WingInertia.plate(0.2e-3 * 1.2 * 0.9, 0.075 * 1.2, 0.030 * 0.9)
    np.testing.assert_allclose(np.asarray(b.inertia_kg_m2), np.asarray(ref.inertia_kg_m2), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(b.com_m), np.asarray(ref.com_m), rtol=1e-14)
    assert float(b.mass_kg) == pytest.approx(float(ref.mass_kg), rel=1e-14)

    rng = np.random.default_rng(3)
    pts = rng.normal(size=(7, 3)) * [0.01, 0.03, 0.001]  # plate frame (chord, span, normal), about the CoM
    m = rng.uniform(0.1, 1.0, 7) * 1e-5
    pts -= (m[:, None] * pts).sum(0) / m.sum()

    def inertia(x, w):
        return sum(wi * (x_ @ x_ * np.eye(3) - np.outer(x_, x_)) for x_, wi in zip(x, w))

    wi = WingInertia(m.sum(), (0.04, 0.002), inertia(pts, m))
    s = np.array([0.8, 1.3, 1.0])  # chord, span, normal
    st = scaled_plate(wi, 1.3, 0.8)
    np.testing.assert_allclose(np.asarray(st.inertia_kg_m2), inertia(pts * s, m * 1.3 * 0.8), rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(np.asarray(st.com_m), [0.04 * 1.3, 0.002 * 0.8], rtol=1e-14)


def test_hinge_design_config_resolves_in_si():
    from flapjax import config as C
    from flapjax import design

    f = "configs/vehicle_design_hinge.toml"  # its [wing] table is the vehicle's too: flapjax design tells the kind
    assert C.detect_kind(C.load_toml(f), f, among=("design", "vehicle_design", "linkage", "control")) == "vehicle_design"
    v = design.load_vehicle_design_config("configs/vehicle_design_hinge.toml").values
    dv = v["design"]["variables"]
    assert v["hinge"]["enabled"] and v["wing"]["planform"] == "beta"
    np.testing.assert_allclose(dv["hinge_rest_angle"], np.radians([-10.0, 10.0]), rtol=1e-15)
    np.testing.assert_allclose(dv["hinge_stop_angle"], np.radians([60.0, 85.0]), rtol=1e-15)
    assert dv["hinge_stiffness"] == [4.0e-4, 1.5e-3] and dv["wing_r2"] == [0.45, 0.62]
    np.testing.assert_allclose(v["design"]["constraints"]["pitch_margin_min"], np.radians(4.0), rtol=1e-15)


@pytest.mark.parametrize("text, key", [
    ('[design.variables]\nhinge_stiffness = [1e-4, 1e-3]\n', "design.variables.hinge_stiffness"),
    ('[hinge]\nenabled = true\n[design.variables]\nwing_r2 = [0.45, 0.6]\n', "design.variables.wing_r2"),
    ('[hinge]\nenabled = true\n[wing]\nplanform = "beta"\nbeta.r2 = 0.5\n[design.variables]\nwing_r2 = [0.3, 0.6]\n',
     "design.variables.wing_r2"),
    ('[hinge]\nenabled = true\n[design.variables]\nhinge_stop_angle = [60.0, 95.0]\n', "design.variables.hinge_stop_angle"),
    ('[hinge]\nenabled = true\n[sweep.grid]\nspring_stiffness = [5e-3, 6e-3]\n', "sweep"),
    ('[design.constraints]\npitch_margin_min = 4.0\n', "design.constraints.pitch_margin_min"),
    ('[hinge]\nenabled = true\n[design.constraints]\npitch_margin_min = -1.0\n', "design.constraints.pitch_margin_min"),
])
def test_hinge_design_config_refusals_name_the_key(tmp_path, text, key):
    from flapjax import design

    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        design.load_vehicle_design_config(f)
    assert e.value.key == key, str(e.value)


def test_hinge_design_problem_variables_and_weight_groups():
    """The problem knows the hinge's variables (the rest angle on a linear scale) and the pitch weight group."""
    from flapjax.design import vehicle_design_problem, weight_groups
    from flapjax.vehicle import load_config, vehicle_params_from_config

    p = vehicle_params_from_config(load_config("configs/vehicle_direct_hinge.toml"))
    g = weight_groups(6, 20)
    assert g["lqr.q_pitch"] == (8, 9) and g["lqr.q_rates"] == tuple(range(10, 20))
    assert g["lqr.r_split"] == (22, 25) and g["lqr.r_voltage"] == (20, 21, 23, 24)
    limits = {"spectral_radius": 0.8, "stroke": 1.4, "voltage": 8.0, "current": 1.0}
    prob = vehicle_design_problem(p, (np.zeros(20), np.zeros(6), 1 / 18.0), steps=50, limits=limits,
                                  variables={"hinge.stiffness": (4e-4, 2e-3), "hinge.rest_angle": (-0.2, 0.2)})
    assert prob.variables[:2] == ("hinge.stiffness", "hinge.rest_angle") and "lqr.q_pitch" in prob.variables
    assert prob.log_scale[:2] == (True, False)
    assert prob.x0[:2] == pytest.approx((7.011e-4, 0.0))  # the shipped hinge
    with pytest.raises(ValueError, match="beta"):
        vehicle_design_problem(p, (np.zeros(20), np.zeros(6), 1 / 18.0), steps=50, limits=limits,
                               variables={"wing.r2": (0.45, 0.6)})
    # a pitch margin adds the ``pitch`` constraint, its limit entry the margin; without hinges it is refused
    pm = vehicle_design_problem(p, (np.zeros(20), np.zeros(6), 1 / 18.0), steps=50,
                                limits=dict(limits, pitch_margin=np.radians(4.0)), variables={"hinge.stiffness": (4e-4, 2e-3)})
    assert pm.inequality_names[-1] == "pitch" and prob.inequality_names[-1] == "current"
    assert float(pm.limits[-1]) == pytest.approx(np.radians(4.0), rel=1e-15) and len(pm.limits) == 5
    rigid = vehicle_params_from_config(load_config("configs/vehicle_direct.toml"))
    with pytest.raises(ValueError, match="pitch hinges"):
        vehicle_design_problem(rigid, (np.zeros(16), np.zeros(6), 1 / 18.0), steps=50,
                               limits=dict(limits, pitch_margin=0.07), variables={"gear.ratio": (8.0, 13.0)})


@pytest.mark.study
def test_hinged_chain_derivatives_in_the_hinge_and_r2_match_central_differences(tmp_path):
    """The co-design's hover chain on the hinged vehicle (2 blade elements, 60 steps per period, a beta
    planform): its derivatives of the power, the stroke and pitch samples and the Jacobians A, B in the hinge's
    stiffness, rest angle and stop angle and in r2 equal central differences of re-solved cycles (1e-5)."""
    from flapjax.design.vehicle._chain import _hover_chain
    from flapjax.design.vehicle._study import build_vehicle_design

    src = open("configs/vehicle_design_hinge.toml").read()
    src = src.replace("steps = 100 ", "steps = 60 ").replace("blade_elements = 4", "blade_elements = 2")
    src = src.replace("samples = 48", "samples = 8")
    cfg = tmp_path / "hinge_design.toml"
    cfg.write_text(src)
    b = build_vehicle_design(cfg)
    prob = b["problem"]
    assert prob is not None and b["cycle"]["status"] == 0
    assert prob.setup.physical == ("hinge.stiffness", "hinge.rest_angle", "hinge.stop_angle", "wing.r2")
    fixed = prob.fixed()
    xp0 = jnp.asarray(prob.x0[:4])
    chain = lambda xp: _hover_chain(prob.setup, xp, fixed)  # noqa: E731
    J = jax.jacfwd(chain)(xp0)
    # the sampled pitch (the pitch constraint's) is the cycle's pitch from the vertical plate, as the vehicle's own
    # dense trajectory gives it at the same instants
    from flapjax.vehicle import trajectory

    o0 = chain(xp0)
    T0 = float(o0["T"])
    tr, st = trajectory(prob.setup.vehicle(xp0, fixed)[0], o0["y"], o0["u"], T0,
                        jnp.linspace(0.0, 1.0, prob.setup.samples, endpoint=False) * T0, prob.setup.steps)
    assert int(st) == 0
    np.testing.assert_allclose(np.asarray(o0["pitch"]), np.asarray(tr["beta"]) - np.pi / 2, atol=1e-9)
    assert np.max(np.abs(np.asarray(o0["pitch"]))) > 0.5  # a real pitch motion (tens of degrees), not zeros
    for j, h in enumerate((1e-4 * 7e-4, 1e-4, 3e-5, 1e-4 * 0.55)):  # the stop angle: its stiff contact curves B
        lo, hi = np.asarray(xp0).copy(), np.asarray(xp0).copy()
        lo[j] -= h
        hi[j] += h
        o_hi, o_lo = chain(jnp.asarray(hi)), chain(jnp.asarray(lo))
        assert int(o_hi["status"]) == 0 and int(o_lo["status"]) == 0
        for key in ("power", "A", "B", "phi", "pitch"):
            fd = (np.asarray(o_hi[key]) - np.asarray(o_lo[key])) / (2 * h)
            # relative to the derivative, with a floor where it vanishes by symmetry (the power and its
            # Jacobians in the rest angle at 0): there the differences are round-off, ~1e-16 |f| / h
            scale = max(np.max(np.abs(fd)), 1e-9 * np.max(np.abs(np.asarray(o0[key]))) / h)
            np.testing.assert_allclose(np.asarray(J[key][..., j]), fd, atol=1e-5 * scale, err_msg=f"{key} {j}")


def test_hinge_stiffness_design_is_the_shipped_hinged_vehicle():
    """configs/vehicle_design_hinge_stiffness.toml chooses the stiffness of configs/vehicle_direct_hinge.toml: the
    two shipped files must describe the same vehicle (hinge, plate, motor, wing), the stiffness alone free."""
    from flapjax import config as C
    from flapjax import design

    f = "configs/vehicle_design_hinge_stiffness.toml"
    assert C.detect_kind(C.load_toml(f), f, among=("design", "vehicle_design", "linkage", "control")) == "vehicle_design"
    v = design.load_vehicle_design_config(f).values
    shipped = C.load("vehicle", "configs/vehicle_direct_hinge.toml").values
    for table in ("hinge", "wing_inertia", "motor", "wing", "body", "spring", "gear", "drive", "aero"):
        a = {k: x for k, x in v[table].items() if not (table == "hinge" and k == "stiffness")}
        b = {k: x for k, x in shipped[table].items() if not (table == "hinge" and k == "stiffness")}
        assert a == b, table
    dv = v["design"]["variables"]
    assert [k for k, b in dv.items() if b] == ["hinge_stiffness"] and not v["design"]["weights"]
    lo, hi = dv["hinge_stiffness"]
    assert lo < shipped["hinge"]["stiffness"] < hi


@pytest.mark.study
def test_hinge_stiffness_codesign_ends_on_its_pitch_margin(tmp_path):
    """``flapjax design configs/vehicle_design_hinge_stiffness.toml`` end to end (the command takes about 19 min
    on 2 cores, its four sensitivity checks most of it): a verified KKT point on the active pitch margin, its
    sensitivities against central differences of the re-solved optimum, and, independently of the polish, the
    re-solved cycles 1 % either side: softer has less power but breaks the margin, stiffer keeps it at more power."""
    import jax.numpy as jnp

    from flapjax.design.vehicle import run_vehicle_design

    study = run_vehicle_design("configs/vehicle_design_hinge_stiffness.toml", out=tmp_path)
    s = study.summary
    assert s["status"] == "ok" and s["verified"], s["cause"]
    assert s["optimum"]["polish"]["kkt_residual"] <= 1e-9
    assert s["constraints"]["pitch"]["active"] and s["constraints"]["pitch"]["satisfied"]
    assert [n for n, c in s["constraints"].items() if c.get("active")] == ["pitch"]
    assert s["optimum"]["pitch_max_deg"] <= 70.0 - 4.0
    assert s["sensitivity_check"]["max_rel_error"] <= 1e-4
    k = s["design"]["hinge.stiffness"]
    prob = study.data["problem"]
    ev = [prob.evaluate(jnp.asarray([k * f])) for f in (0.99, 1.0, 1.01)]
    P = [float(e.objective) for e in ev]
    g = [float(e.inequality[list(prob.inequality_names).index("pitch")]) for e in ev]
    assert P[1] == pytest.approx(s["objective"]["optimum"], rel=1e-9)
    assert P[0] < P[1] < P[2] and g[0] > 0.0 > g[2], (P, g)


@pytest.mark.study
def test_full_hinge_codesign_is_a_verified_optimum_on_its_stroke_limit(tmp_path):
    """``flapjax design configs/vehicle_design_hinge.toml`` end to end (the command takes about 15 min on 2 cores):
    a verified KKT point with the stroke limit active and the stop angle and r2 at their upper bounds, its
    sensitivities against central differences of the re-solved optimum, at or below the derivative-free
    baseline's power; and, independently of the polish, the re-solved cycles 1 % either side in the stiffness:
    the side with less power breaks the stroke limit."""
    import jax.numpy as jnp

    from flapjax.design.vehicle import run_vehicle_design

    study = run_vehicle_design("configs/vehicle_design_hinge.toml", out=tmp_path)
    s = study.summary
    assert s["status"] == "ok" and s["verified"], s["cause"]
    assert s["optimum"]["polish"]["kkt_residual"] <= 1e-9
    active = [n for n, c in s["constraints"].items() if c.get("active")]
    assert active == ["stroke", "bound:hinge.stop_angle", "bound:wing.r2"], active
    assert s["optimum"]["pitch_max_deg"] <= 85.0 - 4.0
    assert s["sensitivity_check"]["max_rel_error"] <= 1e-4
    assert s["objective"]["optimum"] <= s["baseline_derivative_free"]["objective"] + 1e-9
    prob = study.data["problem"]
    x = np.array([s["design"][v] for v in prob.variables])
    P, g = [], []
    for f in (0.99, 1.0, 1.01):
        ev = prob.evaluate(jnp.asarray(x * np.array([f, 1.0, 1.0, 1.0])))
        P.append(float(ev.objective))
        g.append(float(ev.inequality[list(prob.inequality_names).index("stroke")]))
    assert P[1] == pytest.approx(s["objective"]["optimum"], rel=1e-9)
    lower = 0 if P[0] < P[2] else 2
    assert P[lower] < P[1] < P[2 - lower] and g[lower] > 0.0 > g[2 - lower], (P, g)
