"""The benchmarks' one command line: the common flags, their checks, and the one-line refusal.

Every script builds its parser with :class:`Cli`, so that the same flag means the same thing in
every script (``--scenes`` a list of names, ``--reanalyse`` the one way to redo a report from
saved results, ``--out`` the results folder, ``--small`` the CI-sized run), and bad input is
refused the same way everywhere: one line, ``benchmarks.<script>: <problem and fix>``, exit 2,
before anything renders (the house rule for bad input).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import judging as _judging
from .errors import BadInput
from .judging import JudgeMissing
from .store import RESULTS_DIR, ROOT


def log(message: str) -> None:
    """A progress line, on stderr (stdout is the report)."""
    print(message, file=sys.stderr, flush=True)


def _suite() -> tuple[str, ...]:
    from benchmarks.scenes import SCENES

    return tuple(SCENES)


@dataclass(frozen=True)
class Scenes:
    """What ``--scenes`` accepts: ``valid`` names (default: the suite; a callable for a list
    that costs something to build, the held-out manifest) and the ``default`` list when none
    is given (default: every valid name; a callable ``default(args)`` for one that depends on
    other flags, e.g. ``--small``)."""

    valid: tuple | Callable[[], tuple] | None = None
    default: tuple | Callable[[argparse.Namespace], tuple] | None = None
    help: str = ""

    def valid_names(self) -> tuple[str, ...]:
        v = self.valid() if callable(self.valid) else self.valid
        return tuple(v) if v is not None else _suite()

    def check(self, given, args=None) -> list[str]:
        """The names given (``None``: the default), each split on commas; :class:`BadInput`
        for an unknown one, naming the valid ones."""
        if given is None:
            d = self.default(args) if callable(self.default) else self.default
            return list(d) if d is not None else list(self.valid_names())
        names = [n for item in given for n in str(item).split(",") if n]
        valid = self.valid_names()
        unknown = [n for n in names if n not in valid]
        if unknown:
            raise BadInput(f"unknown scene {unknown[0]!r} (valid: {', '.join(valid)})")
        if not names:
            raise BadInput(f"--scenes names no scene (valid: {', '.join(valid)})")
        return names


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().splitlines()[0] if (doc or "").strip() else ""


class Cli:
    """One benchmark's command line.

    Parameters
    ----------
    module : str
        The script's ``__name__`` (``benchmarks.x``): the prefix of its refusals and its
        ``prog``.
    doc : str
        The script's docstring; its first line (the question) is the ``--help`` description.
    scenes : Scenes, optional
        Adds ``--scenes NAME [NAME ...]`` (comma-separated names accepted too); ``args.scenes``
        is then the checked list.
    small : bool
        Adds ``--small``, the CI-sized run.
    out : bool or Path
        Adds ``--out DIR``, the results folder (default :data:`RESULTS_DIR`, or the path given).
    reanalyse : bool or str
        Adds ``--reanalyse [JSON]``: the report again from saved results, nothing rendered
        (:func:`saved_results`); a string is the help's name for what is read.
    judge : bool or callable
        Whether the run needs ColorVideoVDP: True (unless ``--reanalyse``) or ``judge(args)``.
        Checked after parsing, before :meth:`main` calls the run.
    """

    def __init__(
        self,
        module: str,
        doc: str | None,
        *,
        scenes: Scenes | None = None,
        small: bool = False,
        out: bool | Path = False,
        reanalyse: bool | str = False,
        judge: bool | Callable = False,
    ):
        if module == "__main__":  # run as ``python -m benchmarks.x``: its own name
            spec = getattr(sys.modules["__main__"], "__spec__", None)
            module = spec.name if spec is not None else module
        self.module = module
        self.scenes = scenes
        self.judge = judge
        self.parser = argparse.ArgumentParser(
            prog=f"python -m {module}",
            description=_first_line(doc),
            epilog="See the module docstring and benchmarks/RESULTS.md for the runs recorded.",
        )
        if scenes is not None:
            self.parser.add_argument(
                "--scenes",
                nargs="+",
                metavar="NAME",
                help=scenes.help
                or "scenes to run, space- or comma-separated (default: the script's own set)",
            )
        if small:
            self.parser.add_argument(
                "--small", action="store_true", help="the CI-sized run: small images, few spp"
            )
        if out:
            default = RESULTS_DIR if out is True else Path(out)
            self.parser.add_argument(
                "--out",
                type=Path,
                default=default,
                metavar="DIR",
                help=f"results folder (default {_shown(default)})",
            )
        if reanalyse:
            what = reanalyse if isinstance(reanalyse, str) else "the last run's saved results"
            self.parser.add_argument(
                "--reanalyse",
                nargs="?",
                const=True,
                default=None,
                type=Path,
                metavar="FILE",
                help=f"redo the report from saved results (default: {what}), render nothing",
            )

    def add_argument(self, *args, **kwargs):
        return self.parser.add_argument(*args, **kwargs)

    def add_mutually_exclusive_group(self, **kwargs):
        return self.parser.add_mutually_exclusive_group(**kwargs)

    def parse(self, argv=None) -> argparse.Namespace:
        """Parse and check ``argv``: :class:`BadInput` for an unknown scene. ``args.command`` is
        the command line as given (for the record a results file keeps)."""
        args = self.parser.parse_args(argv)
        given = sys.argv[1:] if argv is None else list(argv)
        args.command = " ".join([f"python -m {self.module}", *given])
        if self.scenes is not None:
            args.scenes = self.scenes.check(args.scenes, args)
        return args

    def needs_judge(self, args) -> bool:
        if callable(self.judge):
            return bool(self.judge(args))
        return bool(self.judge) and not getattr(args, "reanalyse", None)

    def refuse(self, problem) -> int:
        """Print the one-line refusal; the exit code (2)."""
        print(f"{self.module}: {problem}", file=sys.stderr)
        return 2

    def main(
        self,
        argv,
        run: Callable[[argparse.Namespace], int],
        *,
        check: Callable[[argparse.Namespace], None] | None = None,
    ) -> int:
        """Parse, ``check(args)`` (the script's own checks of its values: raise
        :class:`BadInput`), check the judge, and call ``run(args)``; bad input and a missing
        judge become one line on stderr and exit code 2."""
        try:
            args = self.parse(argv)
            if check is not None:
                check(args)
            if self.needs_judge(args):
                _judging.require()
            return run(args)
        except (BadInput, JudgeMissing) as exc:
            return self.refuse(exc)

    def entry(
        self,
        run: Callable[[argparse.Namespace], int],
        *,
        check: Callable[[argparse.Namespace], None] | None = None,
    ):
        """The script's ``main(argv=None) -> int``: :meth:`main` with ``run`` (and ``check``)."""

        def main(argv=None) -> int:
            return self.main(argv, run, check=check)

        main.__doc__ = f"``python -m {self.module}``: parse ``argv``, run, return the exit code."
        return main


def saved_results(args, default_name: str) -> Path | None:
    """With ``--reanalyse``: the file to read (the path given, else ``--out``'s
    ``default_name``); None without it."""
    given = getattr(args, "reanalyse", None)
    if given is None:
        return None
    if given is True:
        return Path(getattr(args, "out", RESULTS_DIR)) / default_name
    return Path(given)


def _shown(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)
