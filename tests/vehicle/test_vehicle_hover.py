"""The vehicle's hovering limit cycle, its Floquet multipliers, the full-state LQR, the co-design's hover
chain on it, the config kind and the CLI. A small model (2 blade elements, 40 steps per period) keeps the
file fast: every check here holds at any resolution (periodicity, force and power balances, Floquet
multipliers against central differences of the map, derivatives against central differences)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flapjax  # noqa: F401  (float64)
from flapjax import hover
from flapjax import vehicle as vh
from flapjax.cli import main

pytestmark = pytest.mark.xdist_group("vehicle_cycle")  # its module fixture is built once, on one worker

STEPS = 40  # Tsit5 steps per period (the shipped configs use 160)
CHEAP = f"[aero]\nn_segments = 2\n[waveform]\nsteps = {STEPS}\nsettle = 10\n"


@pytest.fixture(scope="module")
def direct():
    """A small direct-drive vehicle (2 blade elements) and its limit cycle at 18 Hz."""
    body = hover.HoverParams(n_segments=2)
    p = vh.VehicleParams(body=body, drive=vh.Drive(spring_N_m_rad=5.83e-3))
    lc = vh.find_vehicle_limit_cycle(p, jnp.array([6.0, 0.0, 0.5] * 2), 1 / 18.0, steps=STEPS, settle=10,
                                     voltage_max=8.0, samples=16)
    return p, lc


@pytest.mark.slow
def test_limit_cycle_periodic_and_weight(direct, tmp_path):
    """Periodic to 1e-9 (scaled), mean F_z = weight to 1e-6 W, horizontal force and moments ~ 0, status ok;
    then `flapjax vehicle` with the same cheap settings (the same programs, in this process) writes
    summary.json with the issue's keys; a voltage limit below the waveform's peak is CANNOT_HOVER."""
    p, lc = direct
    assert lc.status == 0, lc
    assert lc.periodicity_residual <= 1e-9
    W = lc.weight_N
    assert abs(lc.mean_force_N[2] - W) <= 1e-6 * W
    assert np.max(np.abs(lc.mean_force_N[:2])) <= 1e-6 * W
    assert np.max(np.abs(lc.mean_moment_Nm)) <= 1e-6 * W * 0.075
    # power balance of the cycle means: electrical = copper + motor + gear + mechanical (per motor)
    pw = lc.power
    np.testing.assert_allclose(pw["electrical"], pw["copper"] + pw["motor_loss"] + pw["gear_loss"] + pw["mechanical"],
                               rtol=1e-9)
    # periodic: the mechanical work goes to the air
    np.testing.assert_allclose(np.sum(pw["mechanical"]), pw["aero"], rtol=1e-6)
    assert 4.0 < lc.u_star[0] < 8.0 and 50.0 < lc.stroke_amplitude_deg[0] < 85.0

    cfg = tmp_path / "cheap.toml"
    cfg.write_text(CHEAP + "[lqr]\ndesign = false\n[recovery]\nwingbeats = 12\n[output]\nsamples = 16\n")
    out = tmp_path / "out"
    assert main(["vehicle", str(cfg), "--out", str(out), "--no-plots", "--allow-failures"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for k in ("drive", "frequency_hz", "u_star", "x_star", "periodicity_residual", "mean_force_N", "weight_N",
              "power_electrical_W", "power_mechanical_W", "power_aero_W", "current_peak_A", "stroke_amplitude_deg",
              "floquet_multipliers", "lqr", "status"):
        assert k in s, k
    for k in ("spectral_radius", "K", "recovery"):
        assert k in s["lqr"], k
    assert {r_["perturbation"] for r_ in s["lqr"]["recovery"]} == {"pitch", "roll", "altitude"}
    for r_ in s["lqr"]["recovery"]:
        assert {"wingbeats_to_1pct", "max_period_change", "status"} <= set(r_)

    # a voltage limit below the hover waveform's peak gives CANNOT_HOVER with the voltage needed
    lc2 = vh.find_vehicle_limit_cycle(p, lc.u_star, lc.period_s, steps=STEPS, settle=10, voltage_max=5.0, samples=16)
    assert lc2.status == flapjax.status.Status.CANNOT_HOVER
    assert lc2.voltage_needed_V == pytest.approx(lc.voltage_needed_V, rel=1e-8) and lc2.voltage_needed_V > 5.0


@pytest.mark.slow
def test_floquet_neutral_monodromy_and_closed_loop(direct):
    """The four neutral multipliers (x, y, z, yaw) are 1 to 1e-8 and their generators are eigenvectors;
    the monodromy matrix equals central differences of the Poincare map. Then the full-state LQR
    (identity weights on the scaled system): every multiplier < 1, neutral modes included; (A, B) is
    stabilisable. One Floquet analysis for both (it is the expensive part). Then the co-design's plain
    Newton at a corner of its design box (:func:`_check_plain_newton_at_a_design_box_corner`)."""
    p, lc = direct
    fl = vh.vehicle_floquet(p, lc.y_star, lc.u_star, lc.period_s, STEPS)
    lam = fl["multipliers"]
    assert np.max(np.abs(lam[fl["neutral"]] - 1.0)) < 1e-8
    assert fl["neutral_residual"] < 1e-8
    sx = np.asarray(vh.state_scale(p, lc.period_s))
    P = lambda y: np.asarray(vh.vehicle_map(p, y, lc.u_star, lc.period_s, STEPS)[0])  # noqa: E731
    for j in (3, 4, 6, 11):  # roll, pitch, s_L, roll rate
        h = 1e-6 * sx[j]
        e = np.zeros(16)
        e[j] = h
        fd = (P(lc.y_star + e) - P(lc.y_star - e)) / (2 * h)
        np.testing.assert_allclose(fl["A"][:, j] * sx[j] / sx, fd * sx[j] / sx, atol=1e-6)

    su = vh.input_scale(p)
    L = vh.vehicle_lqr(fl["A"], fl["B"], sx, su, design=False)
    assert L["status"] == "ok" and L["spectral_radius"] < 1.0
    assert L["stabilizability"]["stabilizable"]
    assert np.max(np.abs(np.linalg.eigvals(fl["A"] - fl["B"] @ L["K"]))) < 1.0

    # here rather than in a test of its own: the module's fixture is built once per xdist worker
    _check_plain_newton_at_a_design_box_corner(direct)


def _check_plain_newton_at_a_design_box_corner(direct):
    """The co-design re-solves the direct drive's cycle by plain Newton from the base cycle
    (``hover_solution(line_search=False)``): at the corner of the shipped design box farthest in
    Newton steps (stiff spring, low gear, small wing; wing mass with the wing area: 11 two-phase steps) it
    converges, to the root the globalised two-phase solve finds (residual <= 1e-9, same root to 1e-9 in
    scaled units). The opposite corner behaves alike (5 plain against 7 two-phase steps)."""
    import equinox as eqx

    from flapjax import orbit
    from flapjax.vehicle import _hover as H

    p, lc = direct
    b = p.body
    Ks, Ng, S, c = 7.5e-3, 8.0, 0.065, 0.026
    q = eqx.tree_at(lambda t: (t.drive.spring_N_m_rad, t.drive.gear.ratio, t.body.wing_length, t.body.wing_chord,
                               t.body.wing_mass), p,
                    (jnp.full(2, Ks), jnp.full(2, Ng), jnp.asarray(S), jnp.asarray(c),
                     b.wing_mass * S * c / (b.wing_length * b.wing_chord)))
    prob = H._shooting(q, STEPS, vh.FREE_DEFAULT["cosine"])
    k0 = vh.u_to_controls(q, lc.u_star, lc.period_s)
    z0 = prob.pack(jnp.asarray(lc.y_star), k0)
    z_ls, ok_ls, _, r_ls, _ = orbit.solve_shooting(prob, z0, k0, 1e-11, 1e-11, 40, True)
    z_pl, ok_pl, n_pl, r_pl, st = orbit.solve_shooting(prob, z0, k0, 1e-11, 1e-11, 40, False)
    assert bool(ok_ls) and bool(ok_pl) and int(st) == 0
    assert float(r_pl) <= 1e-9 and float(r_ls) <= 1e-9
    assert 2 <= int(n_pl) <= 12  # a genuine re-solve, not the start
    np.testing.assert_allclose(np.asarray(z_pl), np.asarray(z_ls), atol=1e-9)


@pytest.mark.study  # (65 s: the plain run's budget; the study lane runs it, beside the co-designs' own checks)
def test_codesign_chain_power_and_derivatives(direct):
    """The vehicle co-design's hover chain (:mod:`flapjax.design.vehicle`): it solves each design's cycle by
    Newton on the host over one compiled wingbeat and hands back the implicit-function-theorem derivative
    through a ``jax.custom_jvp`` (with a second program for the derivatives of the Jacobians A, B). Its power
    at the base design equals the periodic-orbit core's solve of the same cycle (optimistix Newton, an
    independent solver of the same equations); its derivatives of the power, the stroke samples and A, B in
    the spring stiffness and the gear ratio equal central differences of re-solved chain values."""
    from flapjax.design import vehicle_design_problem
    from flapjax.design.vehicle._chain import _hover_chain

    p, lc = direct
    limits = {"spectral_radius": 0.95, "stroke": 1.4, "voltage": 8.0, "current": 1.0}
    prob = vehicle_design_problem(p, (lc.y_star, lc.u_star, lc.period_s), steps=STEPS, samples=16, limits=limits,
                                  variables={"spring.stiffness": (3e-3, 9e-3), "gear.ratio": (6.0, 14.0)})
    xp0 = jnp.asarray([float(p.drive.spring_N_m_rad[0]), float(p.drive.gear.ratio[0])])
    fixed = prob.fixed()
    chain = lambda xp: _hover_chain(prob.setup, xp, fixed)  # noqa: E731

    out = chain(xp0)
    assert int(out["status"]) == 0
    assert float(out["power"]) == pytest.approx(float(np.sum(lc.power["electrical"])), rel=1e-9)

    J = jax.jacfwd(chain)(xp0)
    for j in range(2):
        h = 1e-4 * float(xp0[j])
        lo, hi = [float(v) for v in xp0], [float(v) for v in xp0]
        lo[j] -= h
        hi[j] += h
        o_hi, o_lo = chain(jnp.asarray(hi)), chain(jnp.asarray(lo))
        assert int(o_hi["status"]) == 0 and int(o_lo["status"]) == 0
        for key in ("power", "A", "B", "phi"):
            fd = (np.asarray(o_hi[key]) - np.asarray(o_lo[key])) / (2 * h)
            scale = max(np.max(np.abs(fd)), 1e-12)
            np.testing.assert_allclose(np.asarray(J[key][..., j]), fd, atol=1e-5 * scale, err_msg=key)


def test_config_error_one_line(tmp_path, capsys):
    """A bad combination or value is a one-line error naming the file and key, exit code 2, no output folder."""
    for text, key in (('[drive]\nkind = "fourbar"\nfree_frequency = false\n', "drive.free_frequency"),
                      ('[motor]\nvoltage_max = "-3 V"\n', "motor.voltage_max"),
                      ('[spring]\nstiffness = "2 m"\n', "spring.stiffness"),
                      ('[waveform]\nlevel_count = 3\n', "waveform.level_count")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        capsys.readouterr()
        assert main(["vehicle", str(bad), "--out", str(tmp_path / "o")]) == 2
        lines = [s for s in capsys.readouterr().err.strip().splitlines() if s.strip()]
        assert len(lines) == 1 and key in lines[0] and "bad.toml" in lines[0], lines
    assert not (tmp_path / "o").exists()


def test_config_loads_shipped():
    """Both shipped configs resolve (fourbar merged over direct), with the drive and the spring as documented."""
    from flapjax.config import configs_dir, load

    d = load("vehicle")
    f = load("vehicle", configs_dir() / "vehicle_fourbar.toml")
    assert d["drive"]["kind"] == "direct" and f["drive"]["kind"] == "fourbar"
    assert d["spring"]["stiffness"] == pytest.approx(5.83e-3) and f["spring"]["stiffness"] == 0.0
    p = vh.vehicle_params_from_config(f)
    assert p.waveform == "levels" and isinstance(p.drive.transmission, vh.FourBar)
