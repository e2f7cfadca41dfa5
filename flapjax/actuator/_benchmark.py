"""Benchmark of the Table I sweep (10 wings × 251 frequencies, 20–45 Hz at 0.1 Hz, 6 V).

Measures, in one process: cold and warm time of the harmonic-balance sweep, its
maximum relative error against a converged long-transient reference, the
per-point time of the baseline a user would otherwise write (a Python loop of
``scipy.integrate.solve_ivp``, RK45, rtol 1e-8, integrated cycle by cycle until
the amplitude settles to 1e-4), the cost of one gradient of the summed mean lift
with respect to every wing's K_s, N_g, R_w and c̄, the warm-time scaling with
the wing batch, and the peak memory. Used by ``flapjax bench`` and
``benchmarks/sweep.py``.
"""

from __future__ import annotations

import resource
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignVariables, evaluate
from ._config import load_problem
from ._simulate import SimOptions
from ._sweep import sweep

__all__ = ["run_benchmark", "scipy_baseline_point"]


def _block(x):
    return jax.block_until_ready(x)


def _timeit(fn, repeat=3):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        _block(fn())
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def scipy_baseline_point(s, V, Omega, settle=1e-4, max_cycles=2000):
    """The user's baseline: solve_ivp (RK45, rtol 1e-8) from rest, one cycle at a time,
    until the cycle amplitude changes by less than ``settle`` (relative). Returns the amplitude."""
    from scipy.integrate import solve_ivp

    Js, Bs1, Bs2, Ks, Ku = (float(v) for v in (s.J_s, s.B_s1, s.B_s2, s.K_s, s.K_u))

    def rhs(t, y):
        return [y[1], (Ku * V * np.cos(Omega * t) - Bs1 * y[1] - Bs2 * abs(y[1]) * y[1] - Ks * y[0]) / Js]

    T = 2 * np.pi / Omega
    y, prev = [0.0, 0.0], None
    for n in range(max_cycles):
        sol = solve_ivp(rhs, (n * T, (n + 1) * T), y, method="RK45", rtol=1e-8, atol=1e-10, dense_output=True)
        amp = float(np.max(sol.sol(np.linspace(n * T, (n + 1) * T, 200))[0]))
        y = sol.y[:, -1]
        if prev is not None and abs(amp - prev) <= settle * abs(amp):
            return amp
        prev = amp
    return amp


def _perturbed_wings(wings, n, seed=0):
    """``n`` wings: the Table I wings, tiled and perturbed by ±10 % (seeded)."""
    rng = np.random.default_rng(seed)
    idx = np.arange(n) % wings.span_m.shape[0]
    f = lambda x: jnp.asarray(np.asarray(x)[idx] * (1 + 0.1 * (rng.random(n) - 0.5)))
    return jax.tree.map(f, wings)


def run_benchmark(*, scipy_points: int = 6, scaling=(10, 100, 1000, 10000), progress: bool = False, log=print) -> dict:
    """Run the benchmark and return the ``--json`` document (see the module docstring)."""
    from ._model import lump
    from ..progress import progress as bar

    p = load_problem()
    s = p.systems()
    f = jnp.asarray(p.frequency_hz)
    V = p.amplitude
    W, F = s.J_s.shape[0], f.shape[0]
    points = int(W * F)
    opts = SimOptions()

    t = time.perf_counter()
    res = _block(sweep(s, V, f, opts))
    cold = time.perf_counter() - t
    warm = _timeit(lambda: sweep(s, V, f, opts).sim, repeat=5)
    log(f"sweep of {points} points: cold {cold:.2f} s, warm {warm * 1e3:.1f} ms")

    ref = _block(sweep(s, V, f, SimOptions(method="transient", cycles=24, steps_per_cycle=512)))
    errs = [np.max(np.abs(np.asarray(getattr(res.sim, m)) / np.asarray(getattr(ref.sim, m)) - 1)) for m in ("amplitude_rad", "velocity_amplitude_rad_s", "lift_mean_N")]
    max_rel_err = float(max(errs))
    n_bad = int((np.asarray(res.sim.status) != 0).sum() + (np.asarray(ref.sim.status) != 0).sum())
    log(f"max relative error against the converged transient: {max_rel_err:.2e} ({n_bad} non-ok elements)")

    scipy_pp = speedup = None
    if scipy_points > 0:
        rng = np.random.default_rng(1)
        pick = rng.choice(points, size=scipy_points, replace=False)
        t = time.perf_counter()
        sp_err = []
        for k in bar(pick, desc="scipy baseline", unit="pt") if progress else pick:
            i, j = divmod(int(k), F)
            amp = scipy_baseline_point(jax.tree.map(lambda x: x[i], s), V, 2 * np.pi * float(f[j]))
            sp_err.append(abs(amp / float(res.sim.amplitude_rad[i, j]) - 1))
        scipy_pp = (time.perf_counter() - t) / scipy_points
        speedup = scipy_pp / (warm / points)
        log(f"scipy baseline: {scipy_pp:.3f} s per point (its amplitude differs by up to {max(sp_err):.1e}); "
            f"speed-up {speedup:.0f}x")

    # gradient of the summed mean lift w.r.t. every wing's K_s, N_g, R_w, c̄
    wings = p.wings
    x0 = jax.vmap(lambda w: DesignVariables.from_base(w, p.actuator, V))(wings)

    def total_lift(x):
        m = jax.vmap(lambda x_, w_: jax.vmap(lambda f_: evaluate(x_, w_, p.actuator, p.aero, frequency_hz=f_, method="simulated", opts=opts).lift_mean_N)(f))(x, wings)
        return jnp.sum(m)

    fwd = jax.jit(total_lift)
    grad = jax.jit(jax.grad(total_lift))
    _block(fwd(x0))
    _block(grad(x0))
    t_f = _timeit(lambda: fwd(x0))
    t_g = _timeit(lambda: grad(x0))
    g = grad(x0)
    # central differences on two components
    fd_err = 0.0
    for name, i in (("stiffness_N_m_rad", 0), ("chord_m", 7)):
        v = getattr(x0, name)
        h = 1e-5 * float(v[i])
        xp = eqx.tree_at(lambda x: getattr(x, name), x0, v.at[i].add(h))
        xm = eqx.tree_at(lambda x: getattr(x, name), x0, v.at[i].add(-h))
        fd = (float(fwd(xp)) - float(fwd(xm))) / (2 * h)
        fd_err = max(fd_err, abs(float(getattr(g, name)[i]) - fd) / abs(fd))
    log(f"gradient of summed lift: {t_g * 1e3:.1f} ms vs forward {t_f * 1e3:.1f} ms (x{t_g / t_f:.2f}); FD check rel. err {fd_err:.1e}")

    scaling_rows = []
    for n in scaling:
        wn = _perturbed_wings(wings, n)
        sn = jax.vmap(lambda w: lump(w, p.actuator, p.aero))(wn)
        if n * F > 8192:  # compile the full-size chunk on a small batch first
            warm_w = _perturbed_wings(wings, -(-8192 // F) + 1)
            _block(sweep(jax.vmap(lambda w: lump(w, p.actuator, p.aero))(warm_w), V, f, opts).sim)
        else:
            _block(sweep(sn, V, f, opts).sim)
        tn = _timeit(lambda: sweep(sn, V, f, opts).sim, repeat=1 if n >= 1000 else 3)
        scaling_rows.append({"wings": int(n), "warm_s": tn})
        log(f"  {n:>6} wings x {F} frequencies: warm {tn:.3f} s")

    return {
        "points": points,
        "cold_s": cold,
        "warm_s": warm,
        "max_rel_err": max_rel_err,
        "scipy_per_point_s": scipy_pp,
        "speedup_per_point": speedup,
        "grad_over_forward": t_g / t_f,
        "scaling": scaling_rows,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "devices": [str(d) for d in jax.devices()],
        "grad_fd_rel_err": fd_err,
        "forward_s": t_f,
        "grad_s": t_g,
    }
