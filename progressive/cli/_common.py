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


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


class _Parser(argparse.ArgumentParser):
    """argparse with our one-line error, and numbers such as ``-inf`` or ``-1e3`` after an
    option read as its value (argparse reads them as another option and reports the value
    missing; it knows only ``-1`` and ``-.5`` as negative numbers)."""

    def parse_known_args(self, args=None, namespace=None):
        args = list(sys.argv[1:] if args is None else args)
        # The options of exactly one value, argument groups' included. argparse lists them only
        # in this attribute (stable since Python 2.7); its error message for the case is
        # translated text, which no rule here should read.
        valued = {o for o, a in self._option_string_actions.items() if a.nargs is None}
        joined, i = [], 0
        while i < len(args):
            if args[i] == "--":  # positionals only from here on, as they are
                joined += args[i:]
                break
            if (
                self._takes_one_value(args[i], valued)
                and i + 1 < len(args)
                and args[i + 1].startswith("-")
                and _is_number(args[i + 1])
            ):
                # No option name is a number: "--threshold -inf" is "--threshold=-inf".
                joined.append(f"{args[i]}={args[i + 1]}")
                i += 2
            else:
                joined.append(args[i])
                i += 1
        return super().parse_known_args(joined, namespace)

    def _takes_one_value(self, arg: str, valued: set) -> bool:
        """Whether ``arg`` names an option of one value: its full name, or (as argparse reads
        ``--thr`` for ``--threshold`` when ``allow_abbrev``) the prefix of exactly one long
        option name. A prefix of several is left to argparse, which calls it ambiguous."""
        if arg in valued:
            return True
        if not (self.allow_abbrev and arg.startswith("--") and len(arg) > 2 and "=" not in arg):
            return False
        names = [o for o in self._option_string_actions if o.startswith(arg)]
        return len(names) == 1 and names[0] in valued

    def error(self, message):  # one line, not argparse's usage block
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
