"""The error types of the package, and which exceptions count as bad input.

Callers tell failures apart by type, never by message text: a checkpoint that belongs to another
render is a :class:`CheckpointMismatch`, an unreadable one a :class:`CheckpointUnreadable`. Both
are ``ValueError`` s, so code that only wants "bad input" can keep catching that.
"""

from __future__ import annotations


class CheckpointError(ValueError):
    """A checkpoint cannot be resumed; deleting it starts the render over."""


class CheckpointUnreadable(CheckpointError):
    """The checkpoint file is truncated, foreign, or of another format version."""


class CheckpointMismatch(CheckpointError):
    """The checkpoint was made with other sampling settings, another scene, size or seed."""


class LibLLVMUnusable(RuntimeError):
    """Dr.Jit was imported with a libLLVM older than 16 and an LLVM variant is asked for.

    Such a library aborts the process at the first kernel ("LLVM ERROR: Cannot select:
    fminimum"); this error is raised instead, before any kernel. Dr.Jit loads libLLVM once, when
    ``drjit`` is first imported, so the fix is outside the running process: set
    ``DRJIT_LIBLLVM_PATH`` before Python starts, or import :mod:`progressive` before Mitsuba.
    """


class DenoiserUnavailable(ImportError):
    """The denoiser's package is not installed (the message names what to install)."""


class FeaturesUnavailable(ValueError):
    """The renderer or scene cannot give the feature buffers (albedo, normal) a denoiser needs."""


class AdjustedSetting(RuntimeWarning):
    """A setting was adapted to the scene (a region larger than the film is clamped to it); the
    same sentence is in the result's ``notes``. The CLI prints the notes itself."""


class ClusterStartFailed(RuntimeError):
    """The local Dask cluster of a batch did not start, after a second try (a worker process
    died while it started, the machine is out of processes or memory, ...)."""


#: Exceptions that mean "the input is wrong": the CLI reports them in one line, exit code 2,
#: and a batch reports them without the exception's type.
USER_ERRORS = (
    ValueError,
    TypeError,
    FileNotFoundError,
    PermissionError,
    IsADirectoryError,
    NotADirectoryError,
    KeyError,
    DenoiserUnavailable,
)


def one_line(exc: BaseException, *, with_type: bool | None = None) -> str:
    """An exception as one line: its first non-empty line, with the type for non-input errors.

    ``with_type`` forces (True) or suppresses (False) the ``TypeName:`` prefix; by default it is
    added for exceptions that are not :data:`USER_ERRORS`. A message-less exception is its type.
    """
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    text = lines[0] if lines else ""
    if isinstance(exc, KeyError):
        text = text.strip("'\"")
    if with_type is None:
        with_type = not isinstance(exc, USER_ERRORS)
    if with_type or not text:
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text


class LiveViewWarning(UserWarning):
    """The live view (tev) could not be reached or went away; the render went on without it."""
