"""The ``flapjax`` command line: a thin layer over the library (the parser is
:mod:`flapjax.commands._parser`; this module dispatches and maps errors to exit codes).

Each subcommand lives in ``flapjax/commands/<name>.py`` and defines ``HELP``,
``EXAMPLE``, ``add_arguments(parser)`` and ``run(args) -> int``; the study commands
go through :func:`flapjax.commands._runner.run_study` (config -> ``--out`` check ->
``run(config)`` -> ``Study.save``). User errors (:class:`flapjax.config.ConfigError`) print one line and exit with
code 2. Every subcommand takes ``--quiet``, ``--verbose``, ``--no-cache`` (no compilation
cache: :mod:`flapjax.compilation`) and ``--distributed`` (join a ``jax.distributed`` run:
:func:`flapjax.sharding.initialize`; process 0 alone prints and writes). Ctrl-C and SIGTERM
stop a run cleanly with exit code 130 (chunked runs keep their finished chunks, and no ``summary.json``
is written after the signal). The console script ends within about a second then (:mod:`flapjax._interrupt`),
even while the main thread is in a long compile, without tearing the interpreter down around threads
still compiling.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

from . import _interrupt
from .commands._parser import COMMANDS, _load_commands, build_parser  # noqa: F401  (re-exported)
from .config import ConfigError


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (``None``: ``sys.argv[1:]``, the console script) and return its exit code.

    The console script (``argv`` is ``None``, in the main thread) watches for Ctrl-C and SIGTERM from
    its start (:func:`flapjax._interrupt.install`) and ends with ``os._exit(130)`` once one arrives,
    whatever the run was doing; a caller of ``main([...])`` gets 130 back and keeps its process.
    """
    if argv is not None or threading.current_thread() is not threading.main_thread():
        return _main(argv, console=False)
    uninstall = _interrupt.install()
    try:
        return _main(argv, console=True)
    except KeyboardInterrupt:  # (before the run: while the commands load)
        _interrupt.exit_now(130)
    finally:
        if _interrupt.interrupted():  # whatever the interrupt turned into: an error, or a run that went on
            _interrupt.exit_now(130)
        uninstall()


def _main(argv, console: bool) -> int:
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
        if console:  # at once: no teardown around threads still compiling
            _interrupt.exit_now(130)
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
