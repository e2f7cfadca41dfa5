"""The ``flapjax`` command line: a thin layer over the library.

Each subcommand lives in ``flapjax/commands/<name>.py`` and defines ``HELP``,
``EXAMPLE``, ``add_arguments(parser)`` and ``run(args) -> int``. User errors
(:class:`flapjax.config.ConfigError`) print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .config import ConfigError

# Order is the order shown in --help. A missing module is skipped.
COMMANDS = ["sweep", "bench", "linkage", "hover", "control", "design", "config"]


def _load_commands():
    mods = {}
    for name in COMMANDS:
        try:
            mods[name] = importlib.import_module(f"flapjax.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"flapjax.commands.{name}":
                raise
    return mods


def build_parser() -> argparse.ArgumentParser:
    mods = _load_commands()
    examples = "\n".join(f"  {m.EXAMPLE}" for m in mods.values())
    parser = argparse.ArgumentParser(
        prog="flapjax",
        description="Differentiable design of flapping-wing micro air vehicles.",
        epilog="examples:\n" + examples,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"flapjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod in mods.items():
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=mod.HELP,
            epilog=f"example:\n  {mod.EXAMPLE}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
