"""Ctrl-C and SIGTERM during a render: the first stops after the pass, a second abandons it.

One :class:`InterruptGuard` is active per process at a time (signals are process-wide). It is
installed by :func:`guard` for the duration of a render (``progressive.render``, the loop), or
by the CLI for the whole command, and only ever *records* a signal, except in two cases:

* a second signal while a renderer call is running (:func:`rendering`) raises
  ``KeyboardInterrupt`` there, so the loop abandons that pass and keeps the passes before it;
* a second signal before the loop has started (imports, variant choice, scene load) raises
  ``KeyboardInterrupt`` at once: there is nothing to save, and the user insists.

Everything else (the estimate, checkpoints, the output files) runs to its end, so a signal can
never leave a half-written state. A signal that lands in C++ code is seen when it returns.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator

#: Phases of a guarded run, in order; see the module docstring.
PHASES = ("startup", "loop", "saving")

_ACTIVE: list[InterruptGuard] = []


class InterruptGuard:
    """Signal handlers that turn SIGINT (and optionally SIGTERM) into a stop request.

    Attributes
    ----------
    stop_event : threading.Event
        Set by the first signal.
    abandon_event : threading.Event
        Set by a second signal (outside ``saving``): work in other processes (a batch's
        workers) is abandoned on it.
    count : int
        Signals received.
    phase : str
        ``startup``, ``loop`` or ``saving`` (see :data:`PHASES`).
    """

    def __init__(
        self,
        *,
        signals=(signal.SIGINT,),
        on_first: Callable[[], None] | None = None,
        stop_event: threading.Event | None = None,
    ):
        self.signals = tuple(signals)
        self.on_first = on_first
        self.stop_event = stop_event if stop_event is not None else threading.Event()
        self.abandon_event = threading.Event()
        self.count = 0
        self.phase = "startup"
        self._rendering = 0
        self._previous: dict = {}

    @property
    def interrupted(self) -> bool:
        """Whether a signal (or a stop request) arrived."""
        return self.count > 0 or self.stop_event.is_set()

    def _handle(self, signum, frame) -> None:
        self.count += 1
        first = not self.stop_event.is_set()
        self.stop_event.set()
        if self.phase == "saving":
            return
        if first:
            if self.on_first is not None and self.phase == "loop":
                self.on_first()
            return
        self.abandon_event.set()
        if self._rendering or self.phase == "startup":
            raise KeyboardInterrupt

    def install(self) -> InterruptGuard:
        """Install the handlers (main thread only) and make this the active guard."""
        for s in self.signals:
            self._previous[s] = signal.signal(s, self._handle)
        _ACTIVE.append(self)
        return self

    def uninstall(self) -> None:
        """Put the previous handlers back."""
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous.clear()
        if self in _ACTIVE:
            _ACTIVE.remove(self)

    def __enter__(self) -> InterruptGuard:
        return self.install()

    def __exit__(self, *exc) -> None:
        self.uninstall()


def check_event(value, *, name: str = "stop_event"):
    """``value`` if it is None or event-like (``is_set()``, as :class:`threading.Event`), else a
    TypeError naming the argument: a string there would fail deep inside the loop."""
    if value is not None and not callable(getattr(value, "is_set", None)):
        raise TypeError(f"{name} must be a threading.Event (or None), got {value!r}")
    return value


def active() -> InterruptGuard | None:
    """The guard now installed, or None."""
    return _ACTIVE[-1] if _ACTIVE else None


@contextlib.contextmanager
def guard(stop_event: threading.Event | None = None) -> Iterator[InterruptGuard]:
    """The active guard, or a new one for SIGINT while the block runs.

    A new guard is installed only in the main thread and only over Python's default SIGINT
    handler: a caller's own handler is left alone (the guard then only carries ``stop_event``).
    The loop polls both the guard's event and its own ``stop_event``.
    """
    current = active()
    if current is not None:
        yield current
        return
    g = InterruptGuard(stop_event=stop_event)
    own = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if not own:
        yield g
        return
    with g:
        yield g


@contextlib.contextmanager
def rendering() -> Iterator[None]:
    """Mark a renderer call: a second signal inside it abandons the call."""
    g = active()
    if g is None:
        yield
        return
    g._rendering += 1
    try:
        yield
    finally:
        g._rendering -= 1


@contextlib.contextmanager
def phase(name: str) -> Iterator[None]:
    """Run the block in ``name`` phase of the active guard (if any), then restore the phase."""
    g = active()
    if g is None:
        yield
        return
    if name not in PHASES:
        raise ValueError(f"unknown phase {name!r} (valid: {', '.join(PHASES)})")
    before, g.phase = g.phase, name
    try:
        yield
    finally:
        g.phase = before
