"""The vehicle with its wings pitching on compliant hinges (configs/vehicle_direct_hinge.toml): config keys and
refusals, the energy balance of a free-flight wingbeat with the hinges' losses, and (study lane) the shipped
vehicle's flight targets and its LQR weights as the recovery tuning gives them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flapjax  # noqa: F401  (float64)
from flapjax import vehicle as vh
from flapjax.config import ConfigError, load, resolve

HINGE = "configs/vehicle_direct_hinge.toml"


def test_hinge_config_builds_the_plate_and_hinge_in_si():
    p = vh.vehicle_params_from_config(load("vehicle", HINGE))
    assert p.hinge is not None and p.n_states == 20
    np.testing.assert_allclose(float(p.hinge.stiffness_N_m_rad), 7.011e-4, rtol=1e-15)
    np.testing.assert_allclose(float(p.hinge.stop_angle_rad), np.radians(70.0), rtol=1e-15)
    np.testing.assert_allclose(np.asarray(p.plate.com_m), [37.5e-3, 2.25e-3], rtol=1e-15)
    # g mm^2 -> kg m^2; a flat plate has I_zz = I_xx + I_yy
    I = np.asarray(p.plate.inertia_kg_m2)
    np.testing.assert_allclose(np.diag(I), [93.75e-9, 7.9875e-9, 101.7375e-9], rtol=1e-12)
    assert abs(I[2, 2] - I[0, 0] - I[1, 1]) < 1e-20
    assert vh.vehicle_params_from_config(resolve("vehicle", None)).hinge is None  # off by default


@pytest.mark.parametrize("table, key", [
    ({"hinge": {"enabled": True}, "aero": {"model": "lumped"}}, "hinge.enabled"),
    ({"hinge": {"enabled": True}, "wing_inertia": {"center_of_mass": [80.0, 2.0],
                                                   "inertia": [90.0, 8.0, 98.0, 0.0, 0.0, 0.0]}},
     "wing_inertia.center_of_mass"),
    ({"hinge": {"enabled": True}, "wing_inertia": {"center_of_mass": [37.5, 2.0],
                                                   "inertia": [90.0, 8.0, 200.0, 0.0, 0.0, 0.0]}},
     "wing_inertia.inertia"),
    ({"hinge": {"enabled": True}, "wing_inertia": {"center_of_mass": [37.5, 2.0]}}, "wing_inertia"),
    ({"hinge": {"stop_angle": 95.0}}, "hinge.stop_angle"),
    ({"lqr": {"log_weights": [0.0] * 21}}, "lqr.log_weights"),  # 16 states and 6 inputs want 22: with the period, 23
    ({"lqr": {"log_weights": [0.0] * 22, "period_input": True}}, "lqr.log_weights"),
    ({"hinge": {"enabled": True}, "lqr": {"log_weights": [0.0] * 22}}, "lqr.log_weights"),  # 20 states
    ({"lqr": {"tune_evaluations": -1}}, "lqr.tune_evaluations"),
])
def test_hinge_config_refusals_name_the_key(table, key):
    with pytest.raises(ConfigError) as e:
        resolve("vehicle", table)
    assert key in str(e.value)


@pytest.mark.slow
def test_hinged_wingbeat_energy_balance():
    """One free-flight wingbeat of the hinged vehicle from its settled clamped state, adaptive Tsit5
    (rtol 1e-12): per motor int V i = copper + motor + gear + mechanical, and the mechanical work plus the
    air's less the hinges' damping loss is the change of T + V (the plates' and hinges' included), to 1e-8 of
    the electrical energy."""
    cfg = load("vehicle", HINGE)
    p = vh.vehicle_params_from_config(cfg)
    u0, T0, _ = vh.initial_waveform(p, cfg.values)
    y0, u0, T0 = vh.limit_cycle_guess(p, u0, T0, steps=300, settle=10)
    y0 = y0.at[10:13].set(jnp.array([0.1, -0.05, 0.2]))  # a moving body
    y1, I, st = vh.wingbeat(p, y0, u0, T0, rtol=1e-12)
    assert int(st) == 0
    el = I["electrical"]
    per_motor = el - (I["copper"] + I["motor_loss"] + I["gear_loss"] + I["mechanical"])
    assert float(jnp.max(jnp.abs(per_motor))) < 1e-10 * float(jnp.max(el))
    E = jax.jit(jax.vmap(vh.energy, in_axes=(None, 0)))(p, jnp.stack([y0, y1]))
    loss = float(jnp.sum(I["pitch_damping_loss"]))
    resid = float(jnp.sum(I["mechanical"]) + I["aero_work"]) - loss - float(E[1] - E[0])
    print(f"hinged energy balance residual {resid / float(jnp.sum(el)):.1e} of the electrical energy; damper "
          f"{loss / float(jnp.sum(el)):.1e}")
    assert loss > 0 and float(jnp.max(jnp.abs(y1[8:10] - jnp.pi / 2))) > 0.3
    assert abs(resid) < 1e-8 * float(jnp.sum(el))


@pytest.mark.study
def test_hover_power_gradient_in_the_hinge_matches_central_differences():
    """d(hover power)/d(hinge stiffness, rest angle) through the limit cycle's implicit derivative
    (flapjax.vehicle.hover_power) equals fourth-order central differences of the re-solved cycle's power, 1e-5
    relative; a coarse model (4 blade elements, 200 steps per period), the rest angle 0.1 rad off the vertical (at
    0 the up/down symmetry makes its derivative vanish). At the shipped 0.7 mN m/rad the power curves strongly in
    k: a two-point difference with a 2e-6 N m/rad step is 8e-4 off, so the step is 1e-7 and the stencil fourth
    order."""
    import dataclasses

    cfg = load("vehicle", HINGE)
    p = vh.vehicle_params_from_config(cfg)
    p = dataclasses.replace(p, body=dataclasses.replace(p.body, n_segments=4),
                            hinge=dataclasses.replace(p.hinge, rest_rad=0.1))
    u0, T0, free = vh.initial_waveform(p, cfg.values)
    steps = 200
    lc = vh.find_vehicle_limit_cycle(p, u0, T0, free=free, steps=steps, settle=30)
    assert lc.status == 0

    def with_hinge(x):
        h = dataclasses.replace(p.hinge, stiffness_N_m_rad=x[0], rest_rad=x[1])
        return dataclasses.replace(p, hinge=h)

    @jax.jit
    def power(x):
        return vh.hover_power(with_hinge(x), lc.y_star, lc.u_star, lc.period_s, free=free, steps=steps)

    x0 = jnp.array([float(p.hinge.stiffness_N_m_rad), 0.1])
    P0, st = power(x0)
    assert int(st) == 0
    grad = jax.jit(jax.jacfwd(lambda x: power(x)[0]))(x0)
    hs = np.array([1e-7, 2e-4])  # N m/rad, rad
    Ph = lambda i, s: float(power(x0.at[i].add(s * hs[i]))[0])  # noqa: E731
    fd = [(8 * (Ph(i, 1) - Ph(i, -1)) - (Ph(i, 2) - Ph(i, -2))) / (12 * hs[i]) for i in range(2)]
    print(f"hover power {float(P0):.6f} W; dP/dk {float(grad[0]):.6e} (FD {fd[0]:.6e}) W/(N m/rad), "
          f"dP/dpsi0 {float(grad[1]):.6e} (FD {fd[1]:.6e}) W/rad")
    scale = np.abs(np.asarray(grad)) * 1e-5 + 1e-9 * float(P0) / np.array([1e-3, 1.0])
    assert np.all(np.abs(np.asarray(grad) - np.asarray(fd)) <= scale), (grad, fd)


@pytest.mark.study
def test_hover_power_and_floquet_gradients_in_the_hinge_and_r2_match_central_differences():
    """d(hover power)/d theta and d|lambda|/d theta of the Floquet multipliers, theta = (hinge stiffness k, rest
    angle psi_0, the beta planform's r2), through the limit cycle's implicit derivative
    (flapjax.vehicle.hover_solution), against fourth-order central differences of re-solved cycles, 1e-5
    relative. The multipliers' derivatives are first-order eigenvalue perturbation, w^H dA v / w^H v with
    dA = d(dP/dy)/d theta by forward-over-forward autodiff through the re-solved cycle (the multipliers of
    modulus 0.5 and more that are not the four neutral ones: the unstable pairs and the slowest stable modes;
    each matched to its nearest neighbour in the complex plane at the perturbed designs). A coarse model
    (4 blade elements, 200 steps per period) on a beta planform of r2 = 0.55, the rest angle 0.1 rad."""
    import dataclasses

    import equinox as eqx

    from flapjax import flight

    cfg = load("vehicle", HINGE)
    p = vh.vehicle_params_from_config(cfg)
    p = dataclasses.replace(p, body=dataclasses.replace(p.body, n_segments=4, planform=flight.BetaPlanform(0.55)),
                            hinge=dataclasses.replace(p.hinge, rest_rad=0.1))
    u0, T0, free = vh.initial_waveform(p, cfg.values)
    steps = 200
    lc = vh.find_vehicle_limit_cycle(p, u0, T0, free=free, steps=steps, settle=30)
    assert lc.status == 0

    def with_theta(x):
        h = dataclasses.replace(p.hinge, stiffness_N_m_rad=x[0], rest_rad=x[1])
        return dataclasses.replace(p, hinge=h, body=eqx.tree_at(lambda b: b.planform.r2, p.body, x[2]))

    def monodromy_and_power(x):
        q = with_theta(x)
        y, u, T, st = vh.hover_solution(q, lc.y_star, lc.u_star, lc.period_s, free=free, steps=steps)
        A = jax.jacfwd(lambda y_: vh.wingbeat(q, y_, u, T, steps=steps)[0])(y)
        _, I, st1 = vh.wingbeat(q, y, u, T, steps=steps)
        return A, jnp.sum(I["electrical"]) / T, jnp.maximum(st, st1)

    f = jax.jit(monodromy_and_power)
    x0 = jnp.array([float(p.hinge.stiffness_N_m_rad), 0.1, 0.55])
    A0, P0, st = f(x0)
    assert int(st) == 0
    dA, dP = jax.jit(jax.jacfwd(lambda x: f(x)[:2]))(x0)  # [20, 20, 3], [3]
    A0, dA, dP = np.asarray(A0), np.asarray(dA), np.asarray(dP)

    lam, V = np.linalg.eig(A0)
    lamL, W = np.linalg.eig(A0.T)
    assert np.sum(np.abs(lam - 1.0) < 1e-6) == 4  # x, y, z, yaw
    pick = [j for j in np.argsort(-np.abs(lam)) if abs(lam[j] - 1.0) > 1e-6 and abs(lam[j]) >= 0.5]
    d_abs = np.zeros((len(pick), 3))
    for n, j in enumerate(pick):
        jl = int(np.argmin(np.abs(lamL - lam[j])))
        v, wl = V[:, j], W[:, jl]
        for i in range(3):
            dlam = wl @ dA[:, :, i] @ v / (wl @ v)
            d_abs[n, i] = np.real(np.conj(lam[j]) * dlam) / np.abs(lam[j])

    hs = (1e-7, 5e-5, 5e-5)  # N m/rad, rad, -
    fd_P, fd_abs = np.zeros(3), np.zeros((len(pick), 3))
    for i, h in enumerate(hs):
        vals = {}
        for s in (-2, -1, 1, 2):
            A, P, st = f(x0.at[i].add(s * h))
            assert int(st) == 0
            ev = np.linalg.eigvals(np.asarray(A))
            vals[s] = (float(P), np.array([abs(ev[np.argmin(np.abs(ev - lam[j]))]) for j in pick]))
        d4 = lambda k: (8 * (vals[1][k] - vals[-1][k]) - (vals[2][k] - vals[-2][k])) / (12 * h)  # noqa: E731
        fd_P[i], fd_abs[:, i] = d4(0), d4(1)
    names = ("k", "psi_0", "r2")
    print(f"hover power {float(P0):.6f} W; " + ", ".join(
        f"dP/d{n} {dP[i]:.8e} (FD {fd_P[i]:.8e}, {abs(dP[i] / fd_P[i] - 1):.1e})" for i, n in enumerate(names)))
    for n, j in enumerate(pick):
        print(f"|lambda| = {abs(lam[j]):.6f} ({lam[j]:.4f}): " + ", ".join(
            f"d/d{m} {d_abs[n, i]:.8e} (FD {fd_abs[n, i]:.8e}, {abs(d_abs[n, i] / fd_abs[n, i] - 1):.1e})"
            for i, m in enumerate(names)))
    assert len(pick) >= 6 and max(abs(lam[j]) for j in pick) > 1.0  # the unstable pairs among them
    np.testing.assert_allclose(dP, fd_P, rtol=1e-5)
    np.testing.assert_allclose(d_abs, fd_abs, rtol=1e-5)


@pytest.mark.study
def test_shipped_hinged_vehicle_hovers_within_its_stops_and_recovers_in_20_wingbeats(tmp_path):
    """``flapjax vehicle configs/vehicle_direct_hinge.toml``: the hover (periodicity residual <= 1e-9, |mean F_z - W|
    <= 1e-6 N), the pitch inside its stops, rho < 1 over all 20 states, and the 5 deg pitch, 5 deg roll and 1 cm
    altitude recoveries to 1 % within 20 wingbeats, none saturated (the issue's targets, not our own output)."""
    s = vh.run(HINGE).summary
    assert s["status"] == "ok", s["cause"]
    assert s["periodicity_residual"] <= 1e-9 and abs(s["force_error_N"]) <= 1e-6
    assert s["pitch"]["within_stops"] and max(s["pitch"]["pitch_max_deg"]) < s["pitch"]["stop_angle_deg"]
    assert s["lqr"]["spectral_radius"] < 1.0 and len(s["x_names"]) == 20
    rec = {r["perturbation"]: r for r in s["lqr"]["recovery"]}
    assert set(rec) == {"pitch", "roll", "altitude"}
    for name, r in rec.items():
        assert r["status"] == "ok" and r["wingbeats_to_1pct"] <= 20 and not r["saturated"], (name, r)


@pytest.mark.study
def test_shipped_hinged_weights_are_the_recovery_tunings():
    """The shipped log-weights are what the config gives with ``log_weights = []`` and ``tune_evaluations = 120``
    (the spectral-radius design, then Nelder-Mead on the recoveries): the tuning lowers its objective, and the
    weights it ends at are the shipped ones (to 1e-6: under the suite's -O0 XLA flags the same simplex path ends
    3.8e-8 from the 10 digits the file keeps, which the command gave without them)."""
    from flapjax.config import load_toml

    raw = load_toml(HINGE)
    shipped = np.asarray(raw["lqr"]["log_weights"])
    raw["lqr"] = dict(raw["lqr"], log_weights=[], tune_evaluations=120)
    s = vh.run(raw).summary
    t = s["lqr"]["tuning"]
    assert t["status"] == "ok" and t["objective_after"] < t["objective_before"]
    assert max(t["beats_after"]) <= 20 < max(t["beats_before"])
    np.testing.assert_allclose(s["lqr"]["log_weights"], shipped, rtol=0, atol=1e-6)
