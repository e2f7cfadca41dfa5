"""The ``flapjax`` command line: a thin layer over the library.

Each subcommand lives in ``flapjax/commands/<name>.py`` and defines ``HELP``,
``EXAMPLE``, ``add_arguments(parser)`` and ``run(args) -> int``; the study commands
go through :func:`flapjax.commands._runner.run_study` (config -> ``--out`` check ->
``run(config)`` -> ``Study.save``). User errors (:class:`flapjax.config.ConfigError`) print one line and exit with
code 2. Every subcommand takes ``--quiet``, ``--verbose``, ``--no-cache`` (no compilation
cache: :mod:`flapjax.compilation`) and ``--distributed`` (join a ``jax.distributed`` run:
:func:`flapjax.sharding.initialize`; process 0 alone prints and writes). Ctrl-C and SIGTERM
stop a run cleanly with exit code 130 (chunked runs keep their finished chunks).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from .config import ConfigError

# Order is the order shown in --help. A missing module is skipped.
COMMANDS = ["sweep", "bench", "linkage", "hover", "control", "vehicle", "design", "config", "cache"]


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
            parents=[common],
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    from .progress import set_verbosity

    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    set_verbosity(0 if args.quiet else 2 if args.verbose else 1)
    if args.no_cache:
        from .compilation import disable

        disable()
    from .sharding import is_primary, join_if_requested

    stdout = sys.stdout
    try:
        if join_if_requested(args.distributed) and not is_primary():
            set_verbosity(0)  # process 0 prints; errors still reach stderr
            sys.stdout = open(os.devnull, "w")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _sigterm) if main_thread else None
    try:
        return int(args._run(args) or 0)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (e.g. piped into `head`): not an error of the run
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        set_verbosity(1)
        if sys.stdout is not stdout:
            sys.stdout.close()
            sys.stdout = stdout
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
