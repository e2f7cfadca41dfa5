"""The hover flown in MuJoCo (issue 35): from flapjax's hovering limit cycle, with the motors and the
aerodynamics on, one wingbeat in MuJoCo returns to its start and its mean aerodynamic force is the
weight; the per-wingbeat LQR recovers the 5 deg pitch perturbation in MuJoCo as in flapjax; ``flapjax
mujoco``. One limit cycle (4 blade elements, 160 steps, as cheap as the vehicle tests') for the file."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo checks need the `mujoco` extra (pip install flapjax[mujoco])")

import flapjax  # noqa: E402,F401  (float64)
import flapjax.mujoco as fm  # noqa: E402
from flapjax import plotting  # noqa: E402
from flapjax import vehicle as vh  # noqa: E402
from flapjax.cli import main  # noqa: E402

pytestmark = pytest.mark.xdist_group("mujoco_hover")  # its module fixture is built once, on one worker

STEPS = 160  # flapjax's Tsit5 steps per wingbeat (the shipped config's)
CHEAP = "[aero]\nn_segments = 4\n[waveform]\nsteps = 160\nsettle = 20\n"


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    cfg = tmp_path_factory.mktemp("cfg") / "cheap.toml"
    cfg.write_text(CHEAP)
    p = vh.vehicle_params_from_config(vh.load_config(cfg))
    lc = vh.find_vehicle_limit_cycle(p, jnp.array([6.0, 0.0, 0.5] * 2), 1 / 18.0, steps=STEPS, settle=20,
                                     voltage_max=8.0, samples=50)
    assert lc.status == 0 and lc.periodicity_residual < 1e-9
    return cfg, p, lc


@pytest.mark.study
def test_hover_wingbeat_in_mujoco(cycle):
    """One wingbeat in MuJoCo (RK4, T / 2000) from the limit cycle's state under its waveform ends within
    1e-4 (scaled: wing length, 1 rad, / T) of its start, and the mean aerodynamic force (RK4-stage
    quadrature) is (0, 0, weight) to 1e-4 of the weight."""
    _, p, lc = cycle
    T = lc.period_s
    sim = fm.simulate(p, lc.y_star, lc.u_star, T, wingbeats=1, steps=2000)
    sc = np.asarray(vh.state_scale(p, T))
    ret = np.max(np.abs(sim["y"][1] - lc.y_star) / sc)
    W = lc.weight_N
    ferr = np.max(np.abs(sim["mean_force_N"][0] - [0.0, 0.0, W])) / W
    print(f"hover in MuJoCo: return {ret:.2e} (scaled), mean force - weight {ferr:.2e} W")
    assert sim["status"] == 0
    assert ret < 1e-4
    assert ferr < 1e-4


@pytest.mark.study
def test_closed_loop_recovery_in_mujoco(cycle):
    """The per-wingbeat LQR (identity weights on the scaled system: the designed weights' optimisation is
    the vehicle tests'; the law is the same) recovers the 5 deg nose-down pitch in MuJoCo (RK4, T / 500)
    to 1 % within the wingbeat count flapjax's closed loop reports, +-1; the two runs agree to 1e-4 scaled
    at every wingbeat."""
    _, p, lc = cycle
    y, u, T = lc.y_star, lc.u_star, lc.period_s
    fl = vh.vehicle_floquet(p, y, u, T, STEPS)
    sx, su = np.asarray(vh.state_scale(p, T)), vh.input_scale(p, None)
    lqr = vh.vehicle_lqr(fl["A"], fl["B"], sx, su, design=False)
    assert lqr["status"] == "ok"
    y0 = y.copy()
    y0[vh.RECOVERY_PERTURBATIONS["pitch"][0]] += np.deg2rad(5.0)
    n = 40
    ref = vh.vehicle_closed_loop(p, y, u, T, lqr["K"], y0[None], n, 8.0, steps=STEPS)[0]
    k_fj = vh.vehicle_recovery_metrics(ref, y, u, sx, su)["wingbeats_to_1pct"]
    ctrl = fm.lqr_controller(p, y, u, T, lqr["K"], 8.0)
    sim = fm.simulate(p, y0, u, T, wingbeats=n, steps=500, controller=ctrl)
    run = dict(y=sim["y"], u=sim["u"], saturated=np.array(ctrl.saturated), period_change=sim["T"] / T - 1,
               status=sim["status"])
    met = vh.vehicle_recovery_metrics(run, y, u, sx, su)
    diff = np.max(np.abs(sim["y"] - ref["y"]) / sx)
    print(f"closed loop: flapjax {k_fj} wingbeats, MuJoCo {met['wingbeats_to_1pct']}, max difference {diff:.2e}")
    assert k_fj is not None and met["status"] == "ok"
    assert abs(met["wingbeats_to_1pct"] - k_fj) <= 1
    assert diff < 1e-4


@pytest.mark.cli
def test_mujoco_command(cycle, tmp_path, monkeypatch):
    """`flapjax mujoco CONFIG --hover DIR` (the hover of a finished run's summary.json): writes the summary
    with its agreement figures, the trajectory, the exported model and the comparison figure (house
    style); an existing run is kept without --overwrite, a four-bar config is a one-line error."""
    cfg, p, lc = cycle
    hov = tmp_path / "vehicle"
    hov.mkdir()
    (hov / "summary.json").write_text(json.dumps(dict(drive="direct", x_star=lc.y_star.tolist(),
                                                      u_star=lc.u_star.tolist(), period_s=lc.period_s)))
    out = tmp_path / "out"
    assert main(["mujoco", str(cfg), "--hover", str(hov), "--out", str(out), "--steps", "1000", "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["max_scaled_difference"] < 1e-4 and s["force_error_rel"] < 1e-4
    assert mujoco.MjModel.from_xml_path(str(out / "vehicle.xml")).nu == 2
    assert (out / "trajectory.csv").read_text().splitlines()[0].startswith("t_s,x,y,z")
    assert (out / "comparison.png").stat().st_size > 10_000
    # the figure in the house style (units on every axis, one legend): drawn again from the saved trajectory
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)[:11]
    made = []
    monkeypatch.setattr(plotting, "save", lambda fig, path, **kw: made.append(fig))
    fm.plot_comparison(tmp_path / "c.png", t=rows[:, 0], y_mj=rows[:, 1:], y_fj=rows[:, 1:])
    assert made and not plotting.problems(made[0]), plotting.problems(made[0])
    assert main(["mujoco", str(cfg), "--hover", str(hov), "--out", str(out), "-q"]) == 2
    four = tmp_path / "four.toml"
    four.write_text('[drive]\nkind = "fourbar"\nfree_frequency = true\n')
    assert main(["mujoco", str(four), "--hover", str(hov), "--out", str(tmp_path / "o2"), "-q"]) == 2

