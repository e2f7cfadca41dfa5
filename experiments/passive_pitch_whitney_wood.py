"""A passively pitching wing on the kinematic bench, against the published passive-pitch findings.

Run:  python experiments/passive_pitch_whitney_wood.py [--out DIR] [--segments N] [--steps N]

Public API only (flapjax.flight). The bench of Whitney & Wood (2010): the stroke prescribed (a clamped
body, the kinematic drive, phi = Phi sin(2 pi f t)), the wing a rigid plate that pitches freely on a
compliant hinge (flight.Hinge, flight.WingInertia), their aerodynamic model's parts (Dickinson et al.
1999's coefficients, the centre of pressure that moves with the angle of attack, the plate's rotational
damping C_rd = 5). For each hinge stiffness (and, at the shipped stiffness, each stroke frequency) the
periodic pitch response: settled wingbeats, then Newton on the pitch state over one wingbeat (jacfwd;
its residual is printed). Reported: the pitch amplitude, the mid-stroke angle of attack, how long the
wing takes to turn over, the pitch reversal's lead on the stroke reversal, mean lift and stroke power.
Writes passive_pitch.csv and passive_pitch.png into --out.

The published case. Whitney & Wood (2010) measured the flapping, pitch and deviation of insect-scale
wings on a mechanically driven bench with a polyimide flexure hinge, over wingbeat frequency, stroke
amplitude and hinge compliance, and found "strong agreement with predicted forces and kinematics, without
variation or fitting of model parameters" (their abstract). Their wing's dimensions and inertia, the
flexure's stiffness, the stroke kinematics and the measured pitch traces (their tables and figures) are
NOT in the sources this project could consult (only the paper's abstract): they are not in this script,
and no number here is theirs. What could be found and cited is in PUBLISHED below: statements, not
numbers. The wing here is therefore the shipped hinged vehicle's plate and hinge
(configs/vehicle_direct_hinge.toml) on the shipped hover stroke, and the comparison is with the
published statements (the vehicle guide, "A published passive-pitch case").
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import flapjax  # noqa: F401  (float64)
from flapjax import flight
from flapjax import plotting as P
from flapjax.progress import info, progress

from _common import out_dir

PUBLISHED = {
    "whitney_wood_2010": dict(
        source="Whitney, J.P. & Wood, R.J. 2010 Aeromechanics of passive rotation in flapping flight. "
               "J. Fluid Mech. 660, 197-220, doi:10.1017/S002211201000265X (abstract; "
               "https://scribd.com/document/593354564/AeromechanicsofPassiveRotationinFlappingFlight-Wood)",
        statement="passive-rotation flapping experiments with insect-scale mechanically driven wings, varying "
                  "frequency, stroke amplitude and torsional compliance: strong agreement of the blade-element "
                  "model with the measured forces and kinematics, without fitting",
        numbers=None,  # wing, flexure stiffness, kinematics, measured pitch: not retrievable here
    ),
    "jeb_2009_crane_fly": dict(
        source="Passive maintenance of high angle of attack and its lift generation during flapping translation "
               "in crane fly wing, J. Exp. Biol. 212(23), 3882 (2009), abstract "
               "(https://journals.biologists.com/jeb/article/212/23/3882/9637)",
        statement="a dynamically scaled model wing kept a high angle of attack passively through the flapping "
                  "translation (the hinge's elastic moment against the fluid pressure) and rotated quickly at "
                  "the stroke reversal",
        numbers=None,
    ),
    "jeb_2009_dipteran_fsi": dict(
        source="J. Exp. Biol. 212(1), 1 (2009), abstract (http://jeb.biologists.org/content/jexbio/212/1/1): "
               "fluid-structure simulation and a lumped torsional-flexibility model of a dipteran wing",
        statement="sinusoidal flapping below the natural frequency of the wing's torsion gives a passive pitch, "
                  "in the steady state under fluid damping, that is about sinusoidal with an advanced phase",
        numbers=None,
    ),
    "ke_2021": dict(
        source="Ke, X., Zhang, W., Shi, J. & Chen, W. 2021 The numerical solution for flapping wing hovering "
               "wingbeat dynamics. Aerosp. Sci. Technol. 110, 106474, abstract "
               "(https://github.com/xijunke/HoverWingbeatDynamics)",
        statement="the peak wing pitch angle decreases monotonically as the pitch hinge stiffens, the angle of "
                  "attack the opposite (a quasi-steady model, consistent with the measurements of Muijres, the "
                  "abstract says)",
        numbers=None,
    ),
    "hao_2019": dict(
        source="Hao, J., Wu, J. & Zhang, Y. 2019 Aerodynamic performance of a passive pitching model on bionic "
               "flapping wing micro air vehicles. Appl. Bionics Biomech. 2019, 1504310, abstract "
               "(https://scribd.com/document/521787948/1504310-bionic)",
        statement="excess rigidity or flexibility of the torsional-spring wing root deteriorates the aerodynamic force "
                  "and efficiency (a coupled dynamic and CFD model)",
        numbers=None,
    ),
}
"""What the published passive-pitch literature available here says (abstracts only; no measured numbers)."""


def bench(n_segments: int):
    """The clamped bench's body (the default 75 mm x 30 mm wing) with Whitney & Wood's aerodynamic parts:
    Dickinson et al.'s coefficients and moving centre of pressure, the rotational damping C_rd = 5."""
    return flight.HoverParams(n_segments=n_segments, lift_law=flight.Dickinson1999Law(),
                              centre_of_pressure=flight.MovingCentreOfPressure(),
                              rotational_damping=flight.RotationalDamping())


def make_solver(body, plate, hinge0, amplitude, steps, settle):
    """A jitted function (stiffness k [N m/rad], frequency f [Hz]) -> the periodic response over one wingbeat
    (dict: t, beta, beta_dot, phi, phi_dot [steps]; settled_residual and residual, the periodicity of the pitch
    state (rates per 2 pi f) after the settling wingbeats and after the Newton steps; multiplier, the largest
    modulus of the pitch map's Floquet multipliers (how much of a pitch disturbance is left after a wingbeat);
    lift_N, power_W (both wings' stroke power), damper_W: the cycle means)."""

    def params(k):
        h = flight.Hinge(stiffness_N_m_rad=k, damping_N_m_s_rad=hinge0.damping_N_m_s_rad,
                         rest_rad=hinge0.rest_rad, stop_angle_rad=hinge0.stop_angle_rad,
                         stop_stiffness_N_m_rad=hinge0.stop_stiffness_N_m_rad, stop_width_rad=hinge0.stop_width_rad)
        return flight.VehicleParams(body=body, drive=flight.Kinematic(), clamped=True, hinge=h, wing_inertia=plate)

    def quantities(p, f, t, z):
        w = 2 * np.pi * f
        one = jnp.ones(2)
        stroke = (amplitude * jnp.sin(w * t) * one, amplitude * w * jnp.cos(w * t) * one,
                  -amplitude * w**2 * jnp.sin(w * t) * one)
        e = flight.evaluate(p, jnp.zeros(16).at[6:8].set(z[0:2]).at[14:16].set(z[2:4]), stroke=stroke)
        return e

    def step_fn(p, f, t, z, h):  # one classical RK4 step of the pitch state and its integrals
        def rhs(t_, z_):
            e = quantities(p, f, t_, z_)
            return jnp.concatenate([e["dy"][6:8], e["dy"][14:16],
                                    jnp.stack([e["force"][2], jnp.sum(e["power"]), jnp.sum(e["pitch_damping_loss"])])])
        k1 = rhs(t, z)
        k2 = rhs(t + h / 2, z + h / 2 * k1)
        k3 = rhs(t + h / 2, z + h / 2 * k2)
        k4 = rhs(t + h, z + h * k3)
        return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def wingbeat(p, f, z0, save=False):
        T = 1.0 / f
        h = T / steps

        def body_(z, i):
            z1 = step_fn(p, f, i * h, z, h)
            return z1, z1 if save else None

        zs0 = jnp.concatenate([z0, jnp.zeros(3)])
        z1, zs = jax.lax.scan(body_, zs0, jnp.arange(steps, dtype=jnp.float64))
        return z1, zs

    @jax.jit
    def solve(k, f):
        p = params(k)
        z = jnp.array([jnp.pi / 2, jnp.pi / 2, 0.0, 0.0])
        z = jax.lax.fori_loop(0, settle, lambda _, z_: wingbeat(p, f, z_)[0][:4], z)

        def newton(_, z_):
            P_ = lambda x: wingbeat(p, f, x)[0][:4] - x  # noqa: E731
            r, J = P_(z_), jax.jacfwd(P_)(z_)
            return z_ - jnp.linalg.solve(J, r)

        w = 2 * np.pi * f
        scale = jnp.array([1.0, 1.0, w, w])
        settled = jnp.max(jnp.abs(wingbeat(p, f, z)[0][:4] - z) / scale)
        z = jax.lax.fori_loop(0, 3, newton, z)
        z1, zs = wingbeat(p, f, z, save=True)
        multiplier = jnp.max(jnp.abs(jnp.linalg.eigvals(jax.jacfwd(lambda x: wingbeat(p, f, x)[0][:4])(z))))
        T = 1.0 / f
        t = jnp.arange(1, steps + 1) * T / steps
        beta = zs[:, 0]
        return dict(t=t, beta=beta, beta_dot=zs[:, 2], phi=amplitude * jnp.sin(w * t),
                    phi_dot=amplitude * w * jnp.cos(w * t),
                    settled_residual=settled, residual=jnp.max(jnp.abs(z1[:4] - z) / scale), multiplier=multiplier,
                    lift_N=z1[4] / T, power_W=z1[5] / T, damper_W=z1[6] / T)

    return solve


def describe(r) -> dict:
    """The reported numbers of one periodic response (both wings alike: the left's)."""
    t, beta, phid = (np.asarray(r[k]) for k in ("t", "beta", "phi_dot"))
    T = t[-1]
    psi = np.degrees(beta - np.pi / 2)
    amp = 0.5 * (psi.max() - psi.min())
    i_down = int(np.argmax(phid))
    aoa_mid = float(np.degrees(beta[i_down]))  # beta on the downstroke is the angle of attack
    # time near the extreme pitch: a pitch held through the half-strokes and turned over quickly at the reversals
    # spends more of the wingbeat within 10 % of its extremes than a sinusoid's 28.7 %
    near = np.mean(np.abs(psi - 0.5 * (psi.max() + psi.min())) >= 0.9 * amp)
    c = np.fft.rfft(psi - psi.mean())
    fundamental = np.abs(c[1]) ** 2 / np.sum(np.abs(c[1:]) ** 2)  # the first harmonic's share of the variance
    # the pitch reversal (psi through 0, - to +, as phi_dot goes + to -) against the stroke reversal at T / 4
    s = np.where((psi[:-1] < 0) & (psi[1:] >= 0))[0]
    t_flip = np.nan
    if s.size:
        j = s[np.argmin(np.abs(t[s] - T / 4))]
        t_flip = t[j] - psi[j] * (t[j + 1] - t[j]) / (psi[j + 1] - psi[j])
    lead = 360.0 * (T / 4 - t_flip) / T
    return dict(pitch_amplitude_deg=amp, aoa_mid_deg=aoa_mid, near_extreme_fraction=near,
                first_harmonic_share=fundamental, lead_deg=lead,
                lift_mN=1e3 * float(r["lift_N"]), power_mW=1e3 * float(r["power_W"]),
                damper_mW=1e3 * float(r["damper_W"]), multiplier=float(r["multiplier"]),
                settled_residual=float(r["settled_residual"]),
                residual=float(r["residual"]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/experiments/passive_pitch")
    ap.add_argument("--segments", type=int, default=10, help="blade elements per wing")
    ap.add_argument("--steps", type=int, default=720, help="RK4 steps per wingbeat")
    ap.add_argument("--settle", type=int, default=8, help="wingbeats before the Newton polish")
    ap.add_argument("--stiffness", type=float, nargs="*", default=[4e-4, 5e-4, 7e-4, 1e-3, 1.5e-3, 2e-3, 3e-3, 5e-3],
                    help="hinge stiffnesses [N m/rad]")
    ap.add_argument("--frequency-ratio", type=float, nargs="*", default=[0.15, 0.25, 0.35, 0.45, 0.55, 0.65],
                    help="stroke frequencies as fractions of the hinge's natural frequency (at 0.7 mN m/rad)")
    a = ap.parse_args()
    out = out_dir(a.out)
    # the shipped hinged vehicle's plate and hinge (configs/vehicle_direct_hinge.toml; its 0.7011 mN m/rad rounded to 0.7)
    plate = flight.WingInertia(0.2e-3, (37.5e-3, 2.25e-3), np.diag([93.75e-9, 7.9875e-9, 101.7375e-9]))
    hinge = flight.Hinge(stiffness_N_m_rad=7e-4, damping_N_m_s_rad=1e-7, stop_angle_rad=np.radians(70.0),
                         stop_stiffness_N_m_rad=0.2, stop_width_rad=np.radians(2.0))
    f0, amplitude = 18.0, np.radians(76.6)
    I_axis = float(plate.inertia_kg_m2[1, 1] + plate.mass_kg * plate.com_m[1] ** 2)  # about the pitch axis
    f_n = np.sqrt(7e-4 / I_axis) / (2 * np.pi)
    body = bench(a.segments)
    solve = make_solver(body, plate, hinge, amplitude, a.steps, a.settle)
    info(f"plate pitch inertia {I_axis:.3e} kg m^2 about the hinge: natural frequency {f_n:.1f} Hz at 0.7 mN m/rad "
         f"(in vacuo); stroke +-{np.degrees(amplitude):.1f} deg")
    rows, traces = [], {}
    cases = [("k", k, f0) for k in a.stiffness] + [("f", 7e-4, r * f_n) for r in a.frequency_ratio]
    with progress(total=len(cases), desc="passive pitch", unit="case") as bar:
        for kind, k, f in cases:
            t = time.perf_counter()
            r = solve(jnp.asarray(k, jnp.float64), jnp.asarray(f, jnp.float64))
            d = describe(r)
            rows.append(dict(sweep=kind, stiffness_N_m_rad=k, frequency_Hz=f, frequency_ratio=f / f_n, **d))
            traces[(kind, k, f)] = r
            bar.update(1)
            info(f"k = {1e3 * k:.2f} mN m/rad, f = {f:.2f} Hz: pitch +-{d['pitch_amplitude_deg']:.1f} deg, "
                 f"mid-stroke AoA {d['aoa_mid_deg']:.1f} deg, within 10 % of its extremes "
                 f"{100 * d['near_extreme_fraction']:.0f} % of the wingbeat, first harmonic "
                 f"{100 * d['first_harmonic_share']:.1f} %, reversal lead {d['lead_deg']:+.1f} deg, "
                 f"lift {d['lift_mN']:.2f} mN, power "
                 f"{d['power_mW']:.1f} mW, pitch multiplier {d['multiplier']:.1e}, periodicity "
                 f"{d['settled_residual']:.1e} settled, {d['residual']:.1e} after Newton "
                 f"({time.perf_counter() - t:.1f} s)")
    keys = [k for k in rows[0]]
    (out / "passive_pitch.csv").write_text(",".join(keys) + "\n" + "\n".join(
        ",".join(str(r[k]) if isinstance(r[k], str) else f"{r[k]:.6g}" for k in keys) for r in rows) + "\n")

    fig, ax = P.figure(1, 3, size=(14.0, 4.6), title="passive pitch on the kinematic bench (the shipped plate and "
                                                      "hinge, stroke \u00b176.6\u00b0)")
    shown = [k for k in a.stiffness if k in (5e-4, 7e-4, 1.5e-3, 5e-3)] or a.stiffness[:4]
    for i, k in enumerate(shown):
        r = traces[("k", k, f0)]
        P.line(ax[0], np.asarray(r["t"]) * f0, np.degrees(np.asarray(r["beta"]) - np.pi / 2), i,
               f"pitch, k = {1e3 * k:.2g} mN m/rad")
    r = traces[("k", shown[0], f0)]
    P.line(ax[0], np.asarray(r["t"]) * f0, np.degrees(np.asarray(r["phi"])), 6, "stroke angle", markers=None)
    ax[0].set_title(f"(a) over a wingbeat at {f0:g} Hz")
    ax[0].set_xlabel(P.label("time", "wingbeats"))
    ax[0].set_ylabel(P.label("pitch from the vertical, stroke angle", "deg"))
    ks = [r_ for r_ in rows if r_["sweep"] == "k"]
    kk = 1e3 * np.array([r_["stiffness_N_m_rad"] for r_ in ks])
    P.line(ax[1], kk, [r_["pitch_amplitude_deg"] for r_ in ks], 4, "pitch amplitude", markers=len(ks))
    P.line(ax[1], kk, [r_["aoa_mid_deg"] for r_ in ks], 5, "mid-stroke angle of attack", markers=len(ks))
    P.log_axis(ax[1], "x")
    ax[1].set_title(f"(b) against the hinge stiffness, {f0:g} Hz")
    ax[1].set_xlabel(P.label("hinge stiffness k", "mN m/rad"))
    ax[1].set_ylabel(P.label("angle", "deg"))
    fs = [r_ for r_ in rows if r_["sweep"] == "f"]
    ax[2].plot([r_["frequency_ratio"] for r_ in fs], [r_["lead_deg"] for r_ in fs], color="k", linestyle="-",
               marker="o", markersize=5, linewidth=1.5)
    ax[2].axhline(0.0, color="0.5", lw=0.8)
    ax[2].set_title("(c) against the frequency, k = 0.7 mN m/rad")
    ax[2].set_xlabel(P.label("stroke frequency / hinge natural frequency f_n", None))
    ax[2].set_ylabel(P.label("pitch reversal's lead", "deg of the wingbeat"))
    P.legend(fig)
    P.save(fig, out / "passive_pitch.png")

    amp = np.array([r_["pitch_amplitude_deg"] for r_ in ks])
    aoa = np.array([r_["aoa_mid_deg"] for r_ in ks])
    rising = np.where(np.diff(aoa) > 0.1)[0]
    print("\nagainst the published statements (PUBLISHED; statements, not measured numbers):")
    print(f"  the pitch amplitude falls as the hinge stiffens (Ke et al. 2021): "
          f"{'yes' if np.all(np.diff(amp) < 0) else 'no'} ({amp[0]:.1f} -> {amp[-1]:.1f} deg); the mid-stroke angle of "
          f"attack rises: {aoa[0]:.1f} -> {aoa[-1]:.1f} deg, "
          + ("monotone" if rising.size == len(aoa) - 1 else
             f"flat (within 0.1 deg) up to {1e3 * ks[rising[0]]['stiffness_N_m_rad']:.2g} mN m/rad" if rising.size
             else "not rising"))
    lift = np.array([r_["lift_mN"] for r_ in ks])
    i = int(np.argmax(lift))
    print(f"  the lift is largest at an intermediate stiffness (Hao et al. 2019): "
          f"{'yes' if 0 < i < len(lift) - 1 else 'no'} ({lift[i]:.1f} mN at {kk[i]:.2g} mN m/rad; {lift[0]:.1f} and "
          f"{lift[-1]:.1f} mN at the ends)")
    ref = [r_ for r_ in ks if r_["stiffness_N_m_rad"] == 7e-4]
    if ref:
        r0 = ref[0]
        print(f"  at 0.7 mN m/rad the pitch is within 10 % of its extremes {100 * r0['near_extreme_fraction']:.0f} % "
              f"of the wingbeat (a sinusoid: 28.7 %; a pitch held through the half-strokes and turned quickly at the "
              f"reversals, as the crane-fly model wing of J. Exp. Biol. 212:3882, 2009: more); its first harmonic "
              f"holds "
              f"{100 * r0['first_harmonic_share']:.1f} % of its variance (about sinusoidal, JEB 212:1, 2009)")
    leads = np.array([r_["lead_deg"] for r_ in fs])
    ratios = np.array([r_["frequency_ratio"] for r_ in fs])
    print(f"  below the hinge's natural frequency the pitch reversal leads the stroke's (JEB 212:1, 2009): "
          + ("at every frequency" if np.all(leads > 0) else
             f"only below f / f_n = {ratios[np.argmax(leads <= 0)]:.2f}" if leads[0] > 0 else "at none")
          + f" (leads {', '.join(f'{x:+.1f}' for x in leads)} deg at f / f_n = "
          + ", ".join(f"{x:.2f}" for x in ratios) + ")")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
