"""What the commands of ``progressive`` share: the start clock, exit codes, the one-line error,
the signal guard. Below :mod:`progressive.cli` and its commands (which all import it), so that no
command imports the package that imports it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time


def _process_start() -> float:
    """``time.perf_counter()`` at the moment this process started (Linux), else now.

    The kernel records a process's start in clock ticks since boot (``/proc/self/stat``, field
    22); its age is the uptime minus that. Elsewhere the module's import time is the best guess.
    """
    now = time.perf_counter()
    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as f:
            uptime_s = float(f.read().split()[0])
        age_s = uptime_s - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return now
    return now - min(max(age_s, 0.0), 60.0)  # a clock oddity never moves the start far


#: When the command's process started: the CLI's time limit counts from here.
STARTED_AT = _process_start()

from .. import interrupts  # noqa: E402 (after the clock: the imports count)
from ..errors import one_line  # noqa: E402
from ..interrupts import InterruptGuard  # noqa: E402

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
#: As a C tool killed by SIGPIPE: the reader of stdout closed it.
EXIT_BROKEN_PIPE = 141


class _Parser(argparse.ArgumentParser):
    def parse_known_args(self, args=None, namespace=None):
        self._argv = list(sys.argv[1:] if args is None else args)  # for error()'s hint
        return super().parse_known_args(args, namespace)

    def error(self, message):  # one line, not argparse's usage block
        if message.startswith("argument ") and message.endswith(": expected one argument"):
            # argparse reads a value such as -inf or -1e3 after an option as another option,
            # and reports the value missing: say how to write it.
            names = message.removeprefix("argument ").split(":")[0].split("/")
            argv = getattr(self, "_argv", [])
            if any(a in names and b.startswith("-") for a, b in zip(argv, argv[1:])):
                message += f"; a value that starts with '-' is written {names[-1]}=VALUE"
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def fail(prog: str, exc: BaseException) -> int:
    """Print ``exc`` as one line (``prog: error: ...``) on stderr; the bad-input exit code."""
    print(f"{prog}: error: {one_line(exc, with_type=False)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def command_guard() -> InterruptGuard:
    """The guard :func:`main` installed for SIGINT and SIGTERM (one for the whole command)."""
    g = interrupts.active()
    if g is None:  # cmd_* called directly (tests): guard SIGINT/SIGTERM from here on
        g = InterruptGuard(signals=(signal.SIGINT, signal.SIGTERM)).install()
    return g


_OWNS_PROCESS = False


def owns_process() -> bool:
    """Whether this process is the ``progressive`` command (then it may end the process early:
    ``cmd_render``'s start-up deadline), not a caller that runs :func:`main` in its own."""
    return _OWNS_PROCESS


def claim_process() -> None:
    """Say that this process is the ``progressive`` command (:func:`console_main`)."""
    global _OWNS_PROCESS
    _OWNS_PROCESS = True
