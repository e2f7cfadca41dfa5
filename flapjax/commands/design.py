"""``flapjax design``: gradient-based co-design of the resonant actuator, and config-driven design sweeps.

A config with a ``[design]`` table is solved (multi-start augmented Lagrangian, KKT
polish, sensitivities, grid check for 2 variables, finite-difference check of the
sensitivities); a ``[sweep]`` table evaluates a batch of designs in resumable chunks.
Linkage, LQR-weight and vehicle co-design configs go to their own studies: the kind is detected
from the file's tables among the design kinds, and :func:`flapjax.design.run` runs it.
"""

from __future__ import annotations

HELP = "co-design: optimise spring, gear, wing and drive (objective, limits, sensitivities), or sweep many designs"
EXAMPLE = "flapjax design configs/design.toml --out results/design"

CONFIG_HELP = ("TOML merged over the shipped defaults of its kind, told by its tables: zhang2017.toml (resonant "
               "actuator: [design] with [wings], [actuator], ...), vehicle_direct.toml over vejdani2022.toml (vehicle "
               "co-design: [design] with [motor], [gear], [spring], ...), linkage.toml ([linkage]) or control.toml "
               "([optimiser], ...) (default: configs/design.toml)")

_KINDS = {"design": "a resonant-actuator design config", "linkage": "a linkage design config",
          "control": "an LQR-weight design config", "vehicle_design": "a vehicle co-design config"}


def add_arguments(p):
    from ._runner import add_study_arguments

    add_study_arguments(p, "design", "zhang2017.toml", config_help=CONFIG_HELP)
    p.add_argument("--quick", action="store_true",
                   help="vehicle co-design only: the test settings of [design] quick = true (coarse model, one start, "
                        "few iterations, no polish or sensitivity check)")


def _run(cfg, out=None):
    """The study of the config's kind (:func:`flapjax.design.run`)."""
    from ..design import run as design_run

    return design_run(cfg, out=out)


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
            raise ConfigError(args.config, "--quick", f"applies to vehicle co-design configs only; this is "
                              f"{_KINDS.get(kind, kind)}: run it without --quick")
        overrides = {"design": {"quick": True}}
    return run_study(args, "design", kind, _run, overrides)
