"""The MJCF export (issue 35): both shipped vehicles load in MuJoCo unmodified; masses, inertias, joint
ranges, stiffnesses, armature, damping and gears read back from the compiled ``mujoco.MjModel`` equal
the flapjax parameters; MuJoCo's kinematics of the file put the bodies where flapjax does; the
``flapjax export`` command."""

import jax.numpy as jnp
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo checks need the `mujoco` extra (pip install flapjax[mujoco])")

import flapjax  # noqa: E402,F401  (float64)
from flapjax import hover  # noqa: E402
from flapjax import vehicle as vh  # noqa: E402
from flapjax.cli import main  # noqa: E402

from _mapping import to_mujoco  # noqa: E402

CONFIGS = ["configs/vehicle_direct.toml", "configs/vehicle_fourbar.toml"]


def _load(path):
    return vh.vehicle_params_from_config(vh.load_config(path))


@pytest.mark.parametrize("path", CONFIGS)
def test_round_trip(path):
    """Every exported number, read back from the compiled model, equals its flapjax source (rtol 1e-15)."""
    p = _load(path)
    m = mujoco.MjModel.from_xml_string(vh.to_mjcf(p, voltage_max=8.0, timestep=1e-5))
    b, d = p.body, p.drive
    rt = dict(rtol=1e-15, atol=0)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and m.opt.timestep == 1e-5
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -float(b.gravity)], **rt)
    body = m.body("body")
    np.testing.assert_allclose(body.mass, float(b.body_mass), **rt)
    np.testing.assert_allclose(body.inertia, np.asarray(b.body_inertia), **rt)
    np.testing.assert_allclose(body.ipos, 0.0, atol=0)
    assert m.jnt_type[m.body_jntadr[body.id]] == mujoco.mjtJoint.mjJNT_FREE
    S, mw = float(b.wing_length), float(b.wing_mass)
    fourbar = isinstance(d.transmission, vh.FourBar)
    for k, (side, sgn) in enumerate((("left", 1.0), ("right", -1.0))):
        w = m.body(f"wing_{side}")
        np.testing.assert_allclose(w.pos, [0, sgn * float(b.hinge_offset), float(b.hinge_height)], **rt)
        np.testing.assert_allclose(w.mass, mw, **rt)
        np.testing.assert_allclose(w.ipos, [0, sgn * S / 2, 0], **rt)
        np.testing.assert_allclose(w.inertia[[0, 2]], mw * S**2 / 12, **rt)
        assert 0 < w.inertia[1] < 1e-5 * mw * S**2 / 12
        j = m.joint(f"stroke_{side}")
        np.testing.assert_allclose(j.stiffness, float(d.spring_N_m_rad[k]), **rt)
        np.testing.assert_allclose(m.qpos_spring[j.qposadr], float(d.spring_rest_rad[k]), **rt)
        np.testing.assert_allclose(j.range, [-float(d.stop_angle_rad[k]), float(d.stop_angle_rad[k])], **rt)
        assert j.limited == 1
        np.testing.assert_allclose(m.jnt_axis[j.id], [0, 0, -sgn], atol=0)
        mot, g = d.motor, d.gear
        arm = float(vh.reflected_inertia(vh.Drive(motor=mot, gear=g))[k])
        damp = float(g.efficiency[k] * g.ratio[k] ** 2 * (mot.torque_constant_N_m_A[k] ** 2 / mot.resistance_ohm[k]
                                                          + mot.damping_N_m_s_rad[k]))
        drive_joint = m.joint(f"crank_{side}" if fourbar else f"stroke_{side}")
        np.testing.assert_allclose(m.dof_armature[drive_joint.dofadr], arm, rtol=1e-15)
        np.testing.assert_allclose(m.dof_damping[drive_joint.dofadr], damp, rtol=1e-15)
        a = m.actuator(f"motor_{side}")
        assert a.trnid[0] == drive_joint.id
        np.testing.assert_allclose(a.gear[0], float(g.ratio[k]), **rt)
        tmax = float(g.efficiency[k] * mot.torque_constant_N_m_A[k] * 8.0 / mot.resistance_ohm[k])
        np.testing.assert_allclose(a.ctrlrange, [-tmax, tmax], rtol=1e-15)
    # the total mass is flapjax's (the four-bar's rotors weigh 1e-9 of the body)
    np.testing.assert_allclose(m.body_subtreemass[body.id], float(b.total_mass), rtol=1e-8)


def test_kinematics_match_flapjax():
    """At a state with the body turned and the wings swept, MuJoCo's forward kinematics of the file put the
    body and wing centres of mass and frames where flapjax's body_poses does (1e-15)."""
    p = _load(CONFIGS[0])
    m = mujoco.MjModel.from_xml_string(vh.to_mjcf(p))
    d = mujoco.MjData(m)
    y = np.array([0.01, -0.02, 0.03, 0.3, -0.4, 1.1, 0.7, -0.5] + [0.0] * 8)
    d.qpos[:], d.qvel[:] = to_mujoco(y, [7, 8], [6, 7])
    mujoco.mj_kinematics(m, d)
    c, R = hover.body_poses(p.body, jnp.asarray(y[:8]))
    ids = [m.body(n).id for n in ("body", "wing_left", "wing_right")]
    np.testing.assert_allclose(d.xipos[ids], np.asarray(c), atol=1e-15)
    np.testing.assert_allclose(d.xmat[ids].reshape(3, 3, 3), np.asarray(R), atol=1e-15)


def test_clamped_and_refusals():
    """A clamped vehicle has no free joint (the wings alone move); inductance and unknown stop modes are
    refused; stops="force" keeps the range but not the MuJoCo limit."""
    p = _load(CONFIGS[0])
    m = mujoco.MjModel.from_xml_string(vh.to_mjcf(vh.VehicleParams(body=p.body, drive=p.drive, clamped=True)))
    assert m.nq == 2 and m.nv == 2
    m = mujoco.MjModel.from_xml_string(vh.to_mjcf(p, stops="force"))
    assert not m.jnt_limited.any() and m.jnt_range[1, 1] == pytest.approx(np.deg2rad(85.0), rel=1e-15)
    with pytest.raises(ValueError, match="inductance"):
        vh.to_mjcf(vh.VehicleParams(body=p.body, drive=p.drive, inductance=True))
    with pytest.raises(ValueError, match="stops"):
        vh.to_mjcf(p, stops="soft")


def test_export_command(tmp_path, capsys):
    """`flapjax export` writes a file MuJoCo loads; an existing file is kept without --force (exit 2, one
    line); an unknown config key is a one-line error (exit 2)."""
    out = tmp_path / "vehicle.xml"
    assert main(["export", CONFIGS[1], "--format", "mjcf", "--out", str(out), "-q"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == 2 and m.body("wing_left").mass == pytest.approx(2e-4, rel=1e-15)
    capsys.readouterr()
    assert main(["export", CONFIGS[0], "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "exists" in err and "--force" in err
    assert main(["export", CONFIGS[0], "--out", str(out), "--force", "-q"]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).nv == 8
    bad = tmp_path / "bad.toml"
    bad.write_text("[gear]\nratoi = 3\n")
    capsys.readouterr()
    assert main(["export", str(bad), "--out", str(tmp_path / "x.xml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ratoi" in err
    assert not (tmp_path / "x.xml").exists()
