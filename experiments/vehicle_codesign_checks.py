"""Vehicle co-design: the checks of issue 14 on the quick co-design (too slow for the timed test suite).

Run:  python experiments/vehicle_codesign_checks.py [--out DIR] [--full]

Public API only (flapjax.design). Runs the co-design of configs/vehicle_design.toml with
``[design] quick = true`` (coarse model, one start; ``--full``: the shipped settings) and checks it
against independent things:

  * the optimum hovers: periodicity residual <= 1e-9 and |mean F_z - W| <= 1e-6 N on the re-solved cycle;
  * every exact constraint and bound holds, and the power is at most the sequential design's;
  * the problem's gradient (implicit function theorem through the hover Newton, the Jacobians A, B and
    the DARE) equals central differences of re-solved evaluations for a spring, a gear and an LQR-weight
    coordinate (1e-5 relative);
  * whether the optimum is a verified KKT point (only with ``[design] polish = true``, not measured in
    quick mode: the chord KKT polish on central differences of the exact gradients), and dP*/d(body mass) by
    the envelope theorem against central differences of the optimum re-solved by KKT Newton (1e-4
    asked): reported.

Takes ~10-15 min on 2 cores (mostly compilation). Exits 1 if a required check fails.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import flapjax  # noqa: F401  (float64)
from flapjax import design
from flapjax.compilation import program


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output folder of the co-design (default: a temporary one)")
    ap.add_argument("--full", action="store_true", help="the shipped settings instead of quick = true")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="flapjax-codesign-"))
    cfg = tmp / "checks.toml"
    cfg.write_text("" if a.full else "[design]\nquick = true\nderivative_free_evaluations = 10\n"
                   "check_sensitivities = true\n")
    study = design.run_vehicle_design(str(cfg))
    study.save(Path(a.out) if a.out else tmp / "out", plots=False)
    s = study.summary
    fails = []

    def check(ok, what):
        print(("ok    " if ok else "FAIL  ") + what)
        if not ok:
            fails.append(what)

    for k in ("problem", "objective", "design", "constraints", "sensitivities", "evaluations", "wall_s", "status",
              "baseline_sequential", "baseline_derivative_free"):
        check(k in s, f"summary key {k}")
    h = s["hover"]
    check(h["periodicity_residual"] <= 1e-9, f"periodicity residual {h['periodicity_residual']:.1e} <= 1e-9")
    check(abs(h["force_error_N"]) <= 1e-6, f"|mean F_z - W| {abs(h['force_error_N']):.1e} N <= 1e-6")
    check(s["status"] == "ok", f"status {s['status']}")
    for name, e in s["constraints"].items():
        check(bool(e["satisfied"]), f"constraint {name}: {e['value']:.6g} (limit {e['limit']})")
    P, P_seq = s["objective"]["optimum"], s["baseline_sequential"]["objective"]
    check(P <= P_seq * (1 + 1e-12), f"power {P:.6f} W <= sequential {P_seq:.6f} W ({100 * (1 - P / P_seq):.1f} % saved)")

    prob = study.data["problem"]  # the co-design's own problem (its base cycle is not solved again)
    w = jnp.array([0.3, 0.2, 0.1, 0.05])

    @program
    def merit(pr, u):
        ev = pr.evaluate_u(u)
        return ev.objective + jnp.dot(w, ev.inequality)

    @program
    def grad(pr, u):
        return jax.grad(lambda uu: merit(pr, uu))(u)

    u0 = jnp.clip(prob.to_u(prob.initial()) + 0.05, 0.0, 1.0)
    g, h = np.asarray(grad(prob, u0)), 1e-5
    for j in (0, 1, 5):
        fd = (float(merit(prob, u0.at[j].add(h))) - float(merit(prob, u0.at[j].add(-h)))) / (2 * h)
        check(abs(g[j] - fd) <= 1e-5 * abs(fd) + 1e-9,
              f"gradient of the merit in {prob.variables[j]}: autodiff {g[j]:.9g}, central difference {fd:.9g}")
    print(f"info  the optimum is {'a verified KKT point' if s.get('verified') else 'not verified by the polish'}")
    chk = s.get("sensitivity_check")
    if chk and chk.get("rel_error") is not None:
        print(f"info  dP*/d(body mass): envelope vs re-solved optimum, relative error {chk['rel_error']:.2g} (1e-4 asked)")
    print(f"{len(fails)} check(s) failed" if fails else "all checks passed")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
