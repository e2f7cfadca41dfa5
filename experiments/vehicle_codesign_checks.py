"""Vehicle co-design: the checks of issue 14 on the quick co-design (too slow for the timed test suite).

Run:  python experiments/vehicle_codesign_checks.py [--out DIR] [--full] [--check body_mass|fixed|all]

Public API only (flapjax.design, flapjax.config). Runs the co-design of configs/vehicle_design.toml with
``[design] quick = true`` (coarse model, one start, no polish; ``--full``: the shipped settings, with the
KKT polish) and checks it against independent things:

  * the optimum hovers: periodicity residual <= 1e-9 and |mean F_z - W| <= 1e-6 N on the re-solved cycle;
  * every exact constraint and bound holds, and the power is at most the sequential design's;
  * the problem's gradient (implicit function theorem through the hover Newton, the Jacobians A, B and
    the DARE) equals central differences of re-solved evaluations for a spring, a gear and an LQR-weight
    coordinate (1e-5 relative);
  * with ``--full``: the optimum is a verified KKT point (the chord KKT polish on central differences of
    the exact gradients), and the envelope sensitivities dP*/dθ of ``--check`` (``[design]
    check_parameters``: body mass; the four fixed parameters; or ``all``: every fixed parameter, limit and
    bound with |elasticity| >= 1e-6) match central differences of the optimum re-solved by KKT Newton to
    1e-4 relative.

Takes ~3.5 min on 2 cores in quick mode (mostly compilation); ``--full --check all`` ~10 min.
Exits 1 if a required check fails.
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
from flapjax.config import default_config_path, load


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output folder of the co-design (default: a temporary one)")
    ap.add_argument("--full", action="store_true", help="the shipped settings instead of quick = true")
    ap.add_argument("--check", default="body_mass", choices=("body_mass", "fixed", "all"),
                    help="the sensitivities checked with --full ([design] check_parameters)")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="flapjax-codesign-"))
    d = ({"check_sensitivities": True, "check_parameters": a.check} if a.full else
         {"quick": True, "derivative_free_evaluations": 10, "check_sensitivities": False})
    cfg = load("vehicle_design", default_config_path("vehicle_design"), overrides={"design": d})
    study = design.run_vehicle_design(cfg)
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
    if a.full:
        check(bool(s.get("verified")), "the optimum is a verified KKT point (KKT residual "
              f"{s['optimum']['polish']['kkt_residual']:.1e})")
        chk = s.get("sensitivity_check") or {}
        for name, e in chk.get("entries", {}).items():
            if e["finite_difference"] is None:
                print(f"info  {name}: dP*/dθ {e['autodiff']:.6g} (elasticity {e['elasticity']:.1e}: inactive, zero by "
                      "complementarity; not re-solved)")
            else:
                print(f"info  {name}: envelope {e['autodiff']:.9g}, central difference {e['finite_difference']:.9g}, "
                      f"relative error {e['rel_error'] if e['rel_error'] is not None else float('nan'):.2g}")
        mx = chk.get("max_rel_error")
        check(mx is not None and mx <= 1e-4 and chk.get("checked", 0) > 0,
              f"sensitivities vs central differences of the re-solved optimum: max relative error {mx} over "
              f"{chk.get('checked')} re-solved entries <= 1e-4")
    else:
        print("info  quick mode: no KKT polish, so no verified optimum and no sensitivity check (use --full)")
    print(f"{len(fails)} check(s) failed" if fails else "all checks passed")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
