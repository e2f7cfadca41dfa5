"""The ``flapjax`` argument parser: one subparser per module of :mod:`flapjax.commands`, with the
options every subcommand takes."""

from __future__ import annotations

import argparse
import importlib

# Order is the order shown in --help. A missing module is skipped.
COMMANDS = ["sweep", "bench", "linkage", "hover", "control", "vehicle", "design", "export", "mujoco", "config", "cache"]


def _load_commands():
    mods = {}
    for name in COMMANDS:
        try:
            mods[name] = importlib.import_module(f"flapjax.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"flapjax.commands.{name}":
                raise
    return mods


def _common() -> argparse.ArgumentParser:
    """Options every subcommand takes."""
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bars or informational messages")
    g.add_argument("-v", "--verbose", action="store_true", help="also print timings and details")
    common.add_argument("--no-cache", action="store_true",
                        help="do not use the compilation cache (also: FLAPJAX_NO_CACHE=1)")
    common.add_argument("--distributed", action="store_true",
                        help="join a multi-process run (jax.distributed): coordinator, process count and id from "
                             "FLAPJAX_COORDINATOR, FLAPJAX_NUM_PROCESSES, FLAPJAX_PROCESS_ID or the SLURM / Open MPI "
                             "launcher")
    return common


def build_parser() -> argparse.ArgumentParser:
    mods = _load_commands()
    common = _common()
    examples = "\n".join(f"  {m.EXAMPLE}" for m in mods.values())
    parser = argparse.ArgumentParser(
        prog="flapjax",
        description="Differentiable design of flapping-wing micro air vehicles.",
        epilog="examples:\n" + examples,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"flapjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod in mods.items():
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=mod.HELP,
            epilog=f"example:\n  {mod.EXAMPLE}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
            parents=[common],
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser
