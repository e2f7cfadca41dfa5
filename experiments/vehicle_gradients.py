"""Vehicle: gradients of the hover power and of the Floquet multipliers against central differences.

Run:  python experiments/vehicle_gradients.py [CONFIG] [--rel-step 1e-5] [--coarse]

Public API only (flapjax.vehicle). On the shipped direct-drive vehicle (or CONFIG), with
theta = (K_s, N_g, wing span) scaled by (1 + h):

  * d(total mean electrical power)/d theta at the hovering limit cycle by forward-mode autodiff
    through the Newton solve (implicit function theorem, :func:`flapjax.vehicle.hover_power`),
    against central differences of re-solved limit cycles;
  * d|lambda|/d theta of the two unstable Floquet multipliers: the first-order eigenvalue
    perturbation w^H (dA) v / w^H v with dA = d(dP/dy)/d theta by autodiff through the re-solved
    cycle, against central differences of the re-solved cycle's multipliers.

Exits 1 if any relative error exceeds 1e-5 (the issue's tolerance). Takes a few minutes on 2 cores
(it is not in the timed test suite; tests/vehicle checks the limit cycle and its Floquet map).
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import flapjax  # noqa: F401  (float64)
from flapjax import vehicle as vh


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=None, help="vehicle config (default: configs/vehicle_direct.toml)")
    ap.add_argument("--rel-step", type=float, default=1e-5,
                    help="relative central-difference step (1e-4 leaves a 6e-5 truncation error on the multiplier near 1)")
    ap.add_argument("--coarse", action="store_true", help="4 blade elements and 100 steps (quicker)")
    a = ap.parse_args()
    cfg = vh.load_config(a.config)
    p = vh.vehicle_params_from_config(cfg)
    steps = int(cfg["waveform"]["steps"])
    if a.coarse:  # n_segments is a static field: rebuild the body
        import dataclasses
        p, steps = dataclasses.replace(p, body=dataclasses.replace(p.body, n_segments=4)), 100
    w = cfg["waveform"]
    u0 = jnp.array([w["amplitude"], w["bias"], w["split_cycle"]] * 2)
    t0 = time.perf_counter()
    lc = vh.find_vehicle_limit_cycle(p, u0, 1.0 / cfg["drive"]["frequency"], steps=steps, settle=int(w["settle"]))
    print(f"limit cycle: status {lc.status}, residual {lc.periodicity_residual:.1e}, "
          f"power {np.sum(lc.power['electrical']):.6f} W ({time.perf_counter() - t0:.1f} s)")
    if lc.status != 0:
        return 1

    def solved(theta):
        """The power of the re-solved cycle."""
        return vh.hover_power(vh.scale_design(p, *theta), lc.y_star, lc.u_star, lc.period_s, steps=steps)[0]

    one, h, names = jnp.ones(3), a.rel_step, ("K_s", "N_g", "span")
    t0 = time.perf_counter()
    g = np.asarray(jax.jit(jax.jacfwd(solved))(one))
    f = jax.jit(solved)
    fd = np.array([(float(f(one.at[i].add(h))) - float(f(one.at[i].add(-h)))) / (2 * h) for i in range(3)])
    err_p = np.abs(g / fd - 1)
    print(f"\nd(power)/d(theta) [W per unit relative change] ({time.perf_counter() - t0:.1f} s)")
    print(f"{'':>6}{'autodiff':>16}{'central diff.':>16}{'rel. error':>12}")
    for n, x, y, e in zip(names, g, fd, err_p):
        print(f"{n:>6}{x:>16.9g}{y:>16.9g}{e:>12.1e}")

    # Floquet multipliers: d|lambda| by eigenvector perturbation, dA by autodiff through the re-solved cycle
    def monodromy(theta):
        q = vh.scale_design(p, *theta)
        y, u, T, _ = vh.hover_solution(q, lc.y_star, lc.u_star, lc.period_s, steps=steps)
        return jax.jacfwd(lambda y_: vh.wingbeat(q, y_, u, T, steps=steps)[0])(y)

    t0 = time.perf_counter()
    A0 = np.asarray(jax.jit(monodromy)(one))
    dA = np.asarray(jax.jit(jax.jacfwd(monodromy))(one))  # [16, 16, 3]
    lam, V = np.linalg.eig(A0)
    lamL, W = np.linalg.eig(A0.T)
    idx = np.argsort(-np.abs(lam))[:2]  # the two unstable multipliers
    err_f = []
    print(f"\nd|lambda|/d(theta) of the unstable Floquet multipliers ({time.perf_counter() - t0:.1f} s)")
    print(f"{'':>6}{'|lambda|':>10}{'autodiff':>16}{'central diff.':>16}{'rel. error':>12}")
    Ap = [np.asarray(jax.jit(monodromy)(one.at[i].add(s * h))) for i in range(3) for s in (1, -1)]
    for j in idx:
        jl = int(np.argmin(np.abs(lamL - lam[j])))
        v, wl = V[:, j], W[:, jl]
        for i, n in enumerate(names):
            dlam = wl @ dA[:, :, i] @ v / (wl @ v)
            d_abs = float(np.real(np.conj(lam[j]) * dlam) / np.abs(lam[j]))
            mp = np.abs(np.linalg.eigvals(Ap[2 * i])); mm = np.abs(np.linalg.eigvals(Ap[2 * i + 1]))
            fdm = (mp[np.argmin(np.abs(mp - abs(lam[j])))] - mm[np.argmin(np.abs(mm - abs(lam[j])))]) / (2 * h)
            e = abs(d_abs / fdm - 1)
            err_f.append(e)
            print(f"{n:>6}{abs(lam[j]):>10.4f}{d_abs:>16.9g}{fdm:>16.9g}{e:>12.1e}")
    worst = max(float(np.max(err_p)), max(err_f))
    print(f"\nworst relative error {worst:.1e} (tolerance 1e-5)")
    return 0 if worst <= 1e-5 else 1


if __name__ == "__main__":
    sys.exit(main())
