"""``flapjax design``: gradient-based co-design of the resonant actuator, and config-driven design sweeps.

A config with a ``[design]`` table is solved (multi-start augmented Lagrangian, KKT
polish, sensitivities, grid check for 2 variables, finite-difference check of the
sensitivities); a ``[sweep]`` table evaluates a batch of designs in resumable chunks.
Linkage, LQR-weight and vehicle co-design configs go to their own studies (the runner
detects the kind from the file's tables among the design kinds).
"""

from __future__ import annotations

HELP = "co-design: optimise spring, gear, wing and drive (objective, limits, sensitivities), or sweep many designs"
EXAMPLE = "flapjax design configs/design.toml --out results/design"


def add_arguments(p):
    from ._runner import add_study_arguments

    add_study_arguments(p, "design", "zhang2017.toml (no CONFIG: configs/design.toml)")
    p.add_argument("--quick", action="store_true",
                   help="vehicle co-design only: the test settings of [design] quick = true (coarse model, one start, "
                        "few iterations, no polish or sensitivity check)")


# kinds whose study is not ``flapjax.<kind>.run``: kind -> (module, function)
_STUDIES = {"vehicle_design": ("flapjax.design", "run_vehicle_design")}


def _run(cfg, out=None):
    """The study of the config's kind: ``flapjax.<kind>.run`` (design, linkage, control), or :data:`_STUDIES`'s."""
    import importlib

    module, name = _STUDIES.get(cfg.kind, (f"flapjax.{cfg.kind}", "run"))
    study = getattr(importlib.import_module(module), name)
    return study(cfg, out=out) if getattr(study, "takes_out", False) else study(cfg)


_run.takes_out = True


def run(args) -> int:
    from ..config import ConfigError, default_config_path
    from ._runner import design_kind, run_study

    if args.config is None:
        args.config = str(default_config_path("design"))
    kind, overrides = None, None
    if args.quick:
        kind = design_kind(args.config)
        if kind != "vehicle_design":
            raise ConfigError(args.config, "design.quick",
                              f"--quick applies to vehicle co-design configs only (this one is a {kind} config)")
        overrides = {"design": {"quick": True}}
    return run_study(args, "design", kind, _run, overrides)
