"""The one generic path of every study command: config -> out folder -> run -> save -> exit code."""

from __future__ import annotations

import sys


def add_study_arguments(p, kind: str, default: str, config_help: str | None = None) -> None:
    """The arguments every study command takes (``config_help``: CONFIG's help, if not the plain one)."""
    p.add_argument("config", nargs="?", default=None, metavar="CONFIG",
                   help=config_help or f"TOML merged over the shipped {default} (default: that file alone)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: a fresh results/<command>-<time>)")
    p.add_argument("--overwrite", action="store_true", help="replace a finished run in --out")
    p.add_argument("--allow-failures", action="store_true", help="exit 0 even if the study's status is not ok")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")


def run_study(args, command: str, kind: str | None, run, overrides: dict | None = None, **kwargs) -> int:
    """Resolve the config and check ``--out`` (both before any compilation), run, save, report.

    Arguments:
        args: the parsed arguments (``config``, ``out``, ``overwrite``, ``allow_failures``, ``no_plots``).
        command: the command name (output folder prefix). kind: the config kind (``None``:
            detected from the file's tables among the design kinds).
        run: ``run(config, **kwargs) -> Study``; it may take ``out`` for resumable chunks.
        overrides: a table merged over the config last (command-line settings such as ``--quick``).

    Returns:
        The exit code: 0, or 1 when the study's status is not ok (unless --allow-failures).
    """
    from .. import config as C
    from pathlib import Path

    from ..compilation import prefetched, report, timing_summary, timings
    from ..io import prepare_out
    from ..progress import info
    from ..sharding import is_primary

    if kind is None:
        kind = design_kind(args.config)
    cfg = C.load(kind, args.config, overrides)
    out = prepare_out(args.out, command, args.overwrite)
    if getattr(run, "takes_out", False):
        kwargs["out"] = out
    # the programs that the last run of this command on this config used load while it computes
    work = f"{command}|{kind}|{Path(args.config).resolve() if args.config else ''}"
    with timings() as log, prefetched(work):
        study = run(cfg, **kwargs)
    if log:
        study.summary.setdefault("timing", timing_summary(log))
    if is_primary():  # under jax.distributed every process computes the same study; process 0 writes it
        study.save(out, plots=not args.no_plots)
    print(f"{study.headline}  -> {out}" if study.headline else f"{command}: {study.status} -> {out}")
    sys.stdout.flush()
    report(log)
    if not study.ok and not args.allow_failures:
        print(f"error: {command} status {study.status}; use --allow-failures to exit 0", file=sys.stderr)
        return 1
    info(f"wrote {out}")
    return 0


def design_kind(path) -> str:
    """The design kind of the config at ``path``, detected from its tables (``None``: ``design``)."""
    from ..design._study import design_kind as kind_of

    return kind_of(path)


def design_kinds() -> tuple[str, ...]:
    from ..config import kinds

    return tuple(n for n, k in kinds().items() if k.design)


# the plain study commands: kind -> (help, example, shipped default)
PLAIN = {
    "linkage": ("four-bar flapping linkage: kinematics, symmetry design of L1..L4, motor profiles",
                "flapjax linkage configs/linkage.toml --out results/linkage", "configs/linkage.toml"),
    "hover": ("find the 3D hovering limit cycle (multiple shooting), its Floquet multipliers and loads",
              "flapjax hover configs/vejdani2022.toml --out results/hover", "configs/vejdani2022.toml"),
    "control": ("optimise per-wingbeat LQR weights at the hover limit cycle and simulate closed-loop recovery",
                "flapjax control configs/control.toml --out results/control",
                "configs/control.toml (and configs/vejdani2022.toml)"),
    "vehicle": ("motor-driven vehicle: hovering limit cycle on the voltage waveform, Floquet multipliers, full-state LQR",
                "flapjax vehicle configs/vehicle_fourbar.toml --out results/vehicle",
                "configs/vehicle_direct.toml (and configs/vejdani2022.toml)"),
}


def study_command(kind: str):
    """``(HELP, EXAMPLE, add_arguments, run)`` of a plain study command: ``flapjax.<kind>.run`` on its config."""
    help, example, default = PLAIN[kind]

    def add_arguments(p):
        add_study_arguments(p, kind, default)

    def run(args) -> int:
        import importlib

        return run_study(args, kind, kind, importlib.import_module(f"flapjax.{kind}").run)

    return help, example, add_arguments, run
