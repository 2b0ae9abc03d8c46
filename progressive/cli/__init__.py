"""The ``progressive`` command: ``compare`` two images, ``render`` a scene, ``batch`` many.

Only this package prints and exits; the library raises. Bad input becomes one line on stderr and
exit code 2, never a traceback. Nothing in the library imports it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from ..errors import USER_ERRORS, one_line

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not argparse's usage block
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def fail(prog: str, exc: BaseException) -> int:
    """Print ``exc`` as one line (``prog: error: ...``) on stderr; the bad-input exit code."""
    print(f"{prog}: error: {one_line(exc, with_type=False)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def install_signal_handlers(stop_event: threading.Event, *, message: str | None = None):
    """First SIGINT/SIGTERM: set ``stop_event`` (finish this pass and save), printing ``message``.

    A second one raises ``KeyboardInterrupt`` (abandon the pass and save). Returns a function
    that restores the previous handlers.
    """

    def handler(signum, frame):
        if stop_event.is_set():
            raise KeyboardInterrupt
        stop_event.set()
        if message:
            print("\n" + message, file=sys.stderr)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    return lambda: [signal.signal(s, h) for s, h in previous.items()]


def build_parser() -> argparse.ArgumentParser:
    from . import batch, compare, render

    parser = _Parser(prog="progressive",
                     description="Perceptual progressive rendering on Mitsuba 3 (Rushmeier et al. 1995).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    compare.add_compare(sub)
    render.add_render(sub)
    batch.add_batch(sub)  # imports Dask only when a batch runs
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    prog = f"progressive {args.command}"
    try:
        return args.func(args)
    except USER_ERRORS as exc:
        return fail(prog, exc)
    except OSError as exc:
        return fail(prog, exc)


__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "build_parser", "fail",
           "install_signal_handlers", "main"]
