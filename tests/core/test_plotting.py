"""The figure style (flapjax.plotting): every figure function of the package, drawn from small synthetic
inputs, has units on its axes, one legend and lines apart in black and white; importing flapjax or
drawing a figure leaves matplotlib's backend and pyplot alone."""

import subprocess
import sys
import textwrap
import types

import numpy as np
import pytest

from flapjax import plotting as P


@pytest.fixture
def drawn(monkeypatch):
    """The figures that plotting.save writes in a test (the files are written too)."""
    figs = []
    save = P.save

    def record(fig, path, **kw):
        figs.append((path.name, fig))
        return save(fig, path, **kw)

    monkeypatch.setattr(P, "save", record)
    return figs


def _assert_clean(figs, names):
    assert [n for n, _ in figs] == list(names)
    for name, fig in figs:
        assert P.problems(fig) == [], name


def _labelled_lines(ax):
    return [ln for ln in ax.lines if not ln.get_label().startswith("_")]


# ------------------------------------------------------------------ the checker itself


def test_the_checker_finds_a_missing_unit_two_legends_and_colour_only_lines():
    fig, (a, b) = P.figure(1, 2)
    a.plot([0, 1], [0, 1], label="left", color="C0", ls="-")
    a.plot([0, 1], [1, 0], label="right", color="C1", ls="-")  # colour only
    a.set_xlabel("time")  # no unit
    a.set_ylabel(P.label("angle", "deg"))
    b.plot([0, 1], [0, 1], label="x")
    b.set_xlabel(P.label("t", "s"))
    b.set_ylabel(P.label("y", "m"))
    a.legend()
    b.legend()
    found = P.problems(fig)
    assert any("2 legends" in p for p in found)
    assert any("differ in colour only" in p for p in found)
    assert any("x axis has no label with a unit" in p for p in found)
    P.legend(fig)  # one figure legend instead of the two
    assert not any("legends" in p for p in P.problems(fig))


def test_the_default_cycle_tells_lines_apart_without_colour():
    fig, ax = P.figure()
    for k in range(len(P.COLORS)):
        ax.plot([0, 1], [k, k + 1], label=f"line {k}")
    ax.set(xlabel=P.label("t", "s"), ylabel=P.label("y", "m"))
    assert P.problems(fig) == []
    assert len({(ln.get_linestyle(), tuple(ln._dash_pattern[1] or ())) for ln in ax.lines}) == len(P.COLORS)


def test_log_axis_labels_do_not_crowd():
    fig, ax = P.figure()
    ax.plot([1e-3, 5e-2], [4, 30])
    P.log_axis(ax, "x")
    P.log_axis(ax, "y")
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
    lo, hi = ax.get_xlim()
    shown = [t for t, v in zip(ax.get_xticklabels(), ax.get_xticks()) if lo <= v <= hi and t.get_text()]
    assert 3 <= len(shown) <= 8, labels
    boxes = [t.get_window_extent() for t in shown]
    assert all(b1.x1 < b2.x0 for b1, b2 in zip(boxes, boxes[1:])), "x tick labels overlap"


# ------------------------------------------------------------------ every figure of the package


def test_vehicle_figures(tmp_path, drawn):
    from flapjax.vehicle import _plots as V

    t = np.linspace(0, 2 * np.pi, 60)
    tr = {"phi": np.stack([np.sin(t), np.sin(t)], 1), "voltage": np.stack([np.cos(t)] * 2, 1),
          "current": np.stack([0.1 * np.cos(t)] * 2, 1)}
    V.plot_wingbeat(tmp_path / "wingbeat.png", tr=tr, T=1 / 18)
    tr2 = dict(tr, phi=np.stack([np.sin(t), 0.8 * np.sin(t)], 1))
    V.plot_wingbeat(tmp_path / "wingbeat2.png", tr=tr2, T=1 / 18)
    power = {"electrical": np.array([1.4, 1.4]), "copper": np.array([1.0, 1.0]), "motor_loss": np.array([0.01] * 2),
             "gear_loss": np.array([0.08] * 2), "mechanical": np.array([0.3] * 2), "aero": 0.6}
    V.plot_power_flow(tmp_path / "power_flow.png", power=power)
    y_star = np.zeros(16)
    runs = {}
    for name, j, d in (("pitch", 4, np.radians(5)), ("roll", 3, np.radians(5)), ("altitude", 2, 0.01)):
        y = np.zeros((21, 16))
        y[:, j] = d * 0.7 ** np.arange(21)
        runs[name] = {"y": y}
    V.plot_recovery(tmp_path / "recovery.png", runs=runs, y_star=y_star)
    _assert_clean(drawn, ["wingbeat.png", "wingbeat2.png", "power_flow.png", "recovery.png"])
    # identical wings: one line named for both; different wings: two lines, two line styles
    same, diff = drawn[0][1].axes[0], drawn[1][1].axes[0]
    assert [ln.get_label() for ln in _labelled_lines(same)] == ["both wings (left = right)"]
    assert [ln.get_label() for ln in _labelled_lines(diff)] == ["left wing", "right wing"]
    assert len({ln.get_linestyle() for ln in _labelled_lines(diff)}) == 2
    # the power bars carry physical names and their values, in watts
    ax = drawn[2][1].axes[0]
    names = [t.get_text() for t in ax.get_yticklabels()]
    assert "motor_loss" not in names and "aero / 2" not in names and any("copper" in n for n in names)
    values = [t.get_text() for t in ax.texts]
    assert "1.400 W" in values and "0.300 W" in values
    # the perturbations: one figure legend, no legend in a panel
    rec = drawn[3][1]
    assert len(rec.legends) == 1 and all(a.get_legend() is None for a in rec.axes)
    assert [t.get_text() for t in rec.legends[0].get_texts()][0].startswith("pitch +5")


def test_hover_figures(tmp_path, drawn):
    from flapjax.hover import _plots as H

    t = np.linspace(0, 0.05, 50)
    s = np.sin(2 * np.pi * t / 0.05)
    q = np.zeros((50, 8))
    q[:, 6] = q[:, 7] = s
    sim = {"t": t, "q": q, "qd": q * 10, "force": np.stack([s, 0 * s, 1 + s], 1), "moment": np.stack([s, s, s], 1) * 1e-4,
           "tau": np.stack([s, s], 1) * 1e-3, "power": np.stack([s, s], 1), "state": np.tile(s[:, None], (1, 12)) * 1e-3}
    p = types.SimpleNamespace(weight=0.02, wing_length=0.07)
    for name, draw in H.FIGURES.items():
        draw(tmp_path / name, sim=sim, p=p, T=0.05)
    _assert_clean(drawn, list(H.FIGURES))


def test_control_figures(tmp_path, drawn):
    from flapjax.control import _plots as C

    u_star = np.full(6, 0.0125)
    U = u_star * (1 + 0.1 * np.outer(0.5 ** np.arange(10), np.linspace(-1, 1, 6)))
    t = np.linspace(0, 0.5, 100)
    loads = (t, np.stack([np.sin(t)] * 3, 1), np.stack([np.cos(t)] * 3, 1))
    eig = np.array([0.5 + 0.1j, 0.5 - 0.1j, 0.2])
    errors = {"pitch": 0.6 ** np.arange(10), "roll": 0.7 ** np.arange(10)}
    basin = [{"size": s, "recovered_fraction": f} for s, f in ((0.01, 1.0), (0.1, 0.5), (1.0, 0.0))]
    figs = C.figures({"u": U}, u_star, loads, eig, 0.8 * eig, basin, errors)
    for name, draw in figs.items():
        draw(tmp_path / name)
    _assert_clean(drawn, list(figs))
    # the time intervals: one figure legend below the panels, the period in its own panel
    iv = drawn[0][1]
    assert len(iv.legends) == 1 and all(a.get_legend() is None for a in iv.axes) and len(iv.axes) == 2


def test_design_figures(tmp_path, drawn):
    from flapjax.design import _plots as D
    from flapjax.design.vehicle import _plots as V

    g = np.meshgrid(np.geomspace(1e-3, 5e-2, 12), np.geomspace(4, 30, 10), indexing="ij")
    X = np.stack(g, -1)
    F = np.exp(-np.log(X[..., 0] / 1e-2) ** 2) * 0.03
    grid = {"x": X, "objective": F, "feasible": X[..., 0] > 5e-3}
    res = types.SimpleNamespace(design={"actuator.spring.stiffness": 1e-2, "actuator.gear.ratio": 9.0},
                                problem=types.SimpleNamespace(variables=("actuator.spring.stiffness", "actuator.gear.ratio"),
                                                              log_scale=(True, True), objective="max_lift"))
    D.landscape(grid, res, tmp_path / "landscape.png")
    D.sensitivity_bars({"wings.span": 0.3, "actuator.motor.resistance": -0.7, "limit:amplitude_max": 0.01,
                        "bound:actuator.gear.ratio:upper": 0.0}, tmp_path / "sensitivity.png")
    rng = np.random.default_rng(0)
    lift, power = rng.uniform(0.01, 0.04, 50), rng.uniform(0.5, 2.0, 50)
    feas = lift > 0.015
    D.pareto(lift, power, feas, feas & (lift > 0.035), tmp_path / "pareto.png")
    D.sweep_sensitivity(["wings.span", "actuator.gear.ratio"], rng.normal(size=(50, 2)), rng.normal(size=(50, 2)),
                        feas, tmp_path / "sweep_sensitivity.png")
    rho = rng.uniform(0.6, 0.9, 50)
    V.vehicle_pareto(power, rho, np.ones(50, bool), feas, feas & (rho < 0.7), 0.8, tmp_path / "vehicle_pareto.png",
                     marks=[("co-design optimum", 0.79, 0.6, "r*")])
    _assert_clean(drawn, ["landscape.png", "sensitivity.png", "pareto.png", "sweep_sensitivity.png", "vehicle_pareto.png"])
    land = drawn[0][1].axes[0]
    assert land.get_xlabel() == "torsion stiffness K_s [mN·m/rad]" and land.get_ylabel() == "gear ratio N_g [-]"
    bars = [t.get_text() for t in drawn[1][1].axes[0].get_yticklabels()]
    assert "armature resistance R_a" in bars and not any("." in b and " " not in b for b in bars)


def test_linkage_figures(tmp_path, drawn):
    from flapjax.linkage import _plots as L

    beta = np.linspace(0, 2 * np.pi, 40)
    curve = {"phi": np.sin(beta), "nG": np.cos(beta), "rocker": 1.2 + 0.3 * np.sin(beta)}
    c = {"beta": beta, "initial": curve, "final": {k: 1.1 * v for k, v in curve.items()},
         "stroke": types.SimpleNamespace(beta_lo=0.5, beta_hi=3.0), "rocker_at": np.array([1.1, 1.3])}
    lk = types.SimpleNamespace(L1=0.002, L3=0.003, L4=0.012)
    L.fig3(c, (1.0, 0.5), [10, 20], tmp_path / "fig3.png")
    L.phi_g(c, tmp_path / "phi_g.png")
    L.mechanism(lk, [0.0, 1.5], c, tmp_path / "mechanism.png")
    res = types.SimpleNamespace(evaluations=40, objective=0.5, starts=[{"objective": 0.5}, {"objective": 0.6}])
    L.history(res, {"history": np.geomspace(2, 0.6, 30)}, 1.0, tmp_path / "history.png")
    mp = types.SimpleNamespace(beta_dot=100 + np.sin(beta), motor_torque=1e-4 * np.cos(beta))
    L.motor(beta / 100, np.cos(beta), mp, tmp_path / "motor.png")
    _assert_clean(drawn, ["fig3.png", "phi_g.png", "mechanism.png", "history.png", "motor.png"])


def _fake_sweep():
    """A stand-in of an actuator SweepRun (two wings) with the attributes the figures read."""
    ns = types.SimpleNamespace
    f = np.linspace(20, 45, 26)
    fp = f[::5]
    shape = lambda x: np.stack([np.exp(-((x - 30) / 8) ** 2), np.exp(-((x - 25) / 8) ** 2)])  # noqa: E731
    res = lambda x: ns(amplitude_rad=shape(x), velocity_amplitude_rad_s=300 * shape(x), lift_mean_N=0.03 * shape(x))  # noqa: E731
    rows = [{"name": str(i + 1), "f_natural_hz": 30.0 - 5 * i, "f_peak_amplitude_hz": 26.0 - 5 * i,
             "f_max_velocity_hz": 30.0 - 5 * i, "f_max_lift_hz": 29.9 - 5 * i, "f_peak_corrected_hz": 26.1 - 5 * i,
             "f_peak_linear_hz": 27.0 - 5 * i, "amplitude_at_natural_deg": 80.0, "amplitude_at_natural_predicted_deg": 79.5,
             "amplitude_at_peak_deg": 90.0, "amplitude_at_peak_predicted_deg": 89.0, "max_lift_N": 0.03,
             "lift_at_peak_amplitude_N": 0.025} for i in range(2)]
    fine = ns(frequency_hz=f, sim=res(f), theory_amplitude_rad=shape(f), theory_velocity_rad_s=300 * shape(f),
              theory_lift_N=0.03 * shape(f))
    return ns(problem=ns(names=["1", "2"], amplitude=6.0, actuator=ns(drive="voltage")), fine=fine,
              paper=ns(frequency_hz=fp, sim=res(fp)),
              characteristics=ns(prediction=ns(omega_n=2 * np.pi * np.array([30.0, 25.0])),
                                 at_max_velocity=ns(lift_mean_N=np.array([0.03, 0.03]))),
              wings=lambda: rows)


def test_actuator_figures(tmp_path):
    from flapjax.actuator import _plots as A

    study = _fake_sweep()
    for name, fn in A.FIGURES:
        fig = fn(study)
        assert P.problems(fig) == [], name
        P.save(fig, tmp_path / f"{name}.png")
        assert len(fig.legends) == 1 and all(a.get_legend() is None for a in fig.axes), name
    fig8 = A.fig8(study)
    labels = [t.get_text() for t in fig8.legends[0].get_texts()]
    assert labels == ["simulation, 1 Hz grid", "simulation, paper's 5 Hz grid", "analytic, eq. (31)",
                      "natural frequency f_n (theory)"]
    titles = [a.get_title() for a in A.fig11cd(study).axes]
    assert titles == ["(a) peak-amplitude frequency", "(b) prediction error"]


# ------------------------------------------------------------------ matplotlib's settings are the user's


@pytest.mark.cli
def test_importing_flapjax_and_saving_figures_leaves_the_backend_and_pyplot_alone(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        import matplotlib
        matplotlib.use("svg")  # the user's choice
        import flapjax, flapjax.actuator, flapjax.design, flapjax.hover, flapjax.vehicle, flapjax.control
        import flapjax.linkage, flapjax.study
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        from flapjax.study import Study
        from flapjax.vehicle._plots import plot_power_flow
        import numpy as np
        power = {{k: np.array([1.0, 1.0]) for k in ("electrical", "copper", "motor_loss", "gear_loss", "mechanical")}}
        power["aero"] = 1.0
        st = Study(kind="vehicle", title="t", summary={{}}, config=None,
                   figures={{"power_flow.png": lambda p: plot_power_flow(p, power=power)}})
        st.save({str(tmp_path)!r})
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        assert "matplotlib.pyplot" not in sys.modules
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=None)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]
    assert (tmp_path / "power_flow.png").stat().st_size > 1000
