"""The ``progressive`` command: ``compare`` two images, ``render`` a scene, ``batch`` many,
``info`` on what a render was.

Only this package prints and exits; the library raises. Bad input becomes one line on stderr and
exit code 2, never a traceback. Nothing in the library imports it. What the commands share is in
:mod:`progressive.cli._common`, below every command module.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from ..errors import USER_ERRORS  # noqa: E402
from ..interrupts import InterruptGuard  # noqa: E402

# First: it reads the clock the time limit counts from (where /proc cannot say).
from ._common import (
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_INTERRUPTED,
    STARTED_AT,  # isort: skip
    _Parser,
    claim_process,
    command_guard,
    fail,
    owns_process,
)


def build_parser() -> argparse.ArgumentParser:
    from . import batch, compare, info, render

    parser = _Parser(
        prog="progressive",
        description="Perceptual progressive rendering on Mitsuba 3 (Rushmeier et al. 1995).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    compare.add_compare(sub)
    render.add_render(sub)
    batch.add_batch(sub)  # imports Dask only when a batch runs
    info.add_info(sub)
    return parser


def main(argv=None) -> int:
    # From the first instruction: a signal is recorded, never a traceback (see
    # progressive.interrupts); commands decide what it means for them.
    g = InterruptGuard(signals=(signal.SIGINT, signal.SIGTERM)).install()
    prog = "progressive"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_BAD_INPUT
        prog = f"progressive {args.command}"
        if g.interrupted:
            raise KeyboardInterrupt
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (`progressive compare ... | head`): nothing to report to it.
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except USER_ERRORS as exc:
        return fail(prog, exc)
    except OSError as exc:
        return fail(prog, exc)
    finally:
        g.uninstall()
        if argv is None:
            # The command ends here, its files written and its exit code chosen. Python's
            # shutdown would put SIG_DFL back, and a late Ctrl-C would then kill the process
            # with SIGINT's status instead: ignored signals stay ignored through shutdown.
            for s in g.signals:
                signal.signal(s, signal.SIG_IGN)


def console_main() -> None:
    """The ``progressive`` command: :func:`main`, then a quick exit.

    Every file is written and closed when :func:`main` returns, so the process ends at once
    (``os._exit``) instead of tearing Mitsuba's JIT down, which takes seconds on a loaded
    machine and would run past a time limit.
    """
    claim_process()
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more to say to it
            pass
    os._exit(code)


def _silence_stdout() -> None:
    # Python flushes stdout at exit, which would raise (and print) BrokenPipeError again.
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_BROKEN_PIPE",
    "EXIT_INTERRUPTED",
    "STARTED_AT",
    "build_parser",
    "command_guard",
    "console_main",
    "fail",
    "main",
    "owns_process",
]
