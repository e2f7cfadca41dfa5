"""Run a command on a terminal (a new pseudo-terminal as its controlling tty) and type Ctrl-C into it."""

from __future__ import annotations

import fcntl
import os
import pty
import select
import signal
import struct
import termios
import time


def child_env(**extra):
    """The environment of a child ``flapjax`` process: this one's without flapjax's and pytest's variables, on
    the CPU, with ``extra`` set."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("FLAPJAX_", "PYTEST_"))}
    env.update(JAX_PLATFORMS="cpu", **extra)
    return env


def run_on_a_terminal(argv, env, *, press=None, cwd=None, timeout=600.0, columns=250):
    """Run ``argv`` with a new pty as stdin, stdout and stderr (and its controlling terminal).

    Arguments:
        argv: the command (``argv[0]`` a path); env: its environment; cwd: its folder.
        press: ``press(output_so_far: bytes, seconds_since_start) -> bool``, asked as output arrives and
            every 20 ms until it says yes; then Ctrl-C (``\\x03``) is typed once, as a user would.
        timeout: seconds after which the command is killed (SIGKILL); columns: the terminal's width.

    Returns:
        ``dict(code=exit code or -signal number, output=bytes, pressed=seconds since start or None,
        to_exit=seconds from the key press to the process's end or None, killed=bool)``.
    """
    pid, fd = pty.fork()
    if pid == 0:  # the child: the pty is its controlling terminal, stdin, stdout and stderr
        try:
            if cwd is not None:
                os.chdir(cwd)
            os.execve(argv[0], list(argv), env)
        finally:
            os._exit(127)
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 50, columns, 0, 0))
    out, pressed, killed = b"", None, False
    t0 = time.monotonic()
    while True:
        ready, _, _ = select.select([fd], [], [], 0.02)
        if ready:
            try:
                data = os.read(fd, 65536)
            except OSError:  # EIO: the child closed the terminal
                data = b""
            if not data:
                break
            out += data
        now = time.monotonic() - t0
        if pressed is None and press is not None and press(out, now):
            os.write(fd, b"\x03")
            pressed = time.monotonic() - t0
        if now > timeout:
            os.kill(pid, signal.SIGKILL)
            killed = True
            break
    _, status = os.waitpid(pid, 0)
    ended = time.monotonic() - t0
    os.close(fd)
    return dict(code=os.waitstatus_to_exitcode(status), output=out, pressed=pressed,
                to_exit=None if pressed is None else ended - pressed, killed=killed)


CRASH_SIGNS = (b"Traceback", b"terminate called", b"pure virtual method", b"Segmentation fault", b"Fatal Python error",
               b"Aborted", b"core dumped")
