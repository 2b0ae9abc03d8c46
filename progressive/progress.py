"""Progress of a render: a tqdm bar on a terminal, tqdm's notebook bar in Jupyter, plain periodic
lines on stderr otherwise (a log file, a pipe)."""

from __future__ import annotations

import math
import sys
import time

from .quality import asked_target
from .result import ProgressEvent

#: Weight of the newest prediction in the smoothed total (in log spp): the total moves towards
#: a new prediction, never jumps to it.
SMOOTHING = 0.35

#: Seconds between plain lines when stderr is not a terminal (a log file, a pipe).
LINE_INTERVAL_S = 5.0

BAR_FORMAT = (
    "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} spp [{elapsed}<{remaining}{postfix}]"
)


def in_notebook() -> bool:
    """Whether this process is a Jupyter kernel (IPython's kernel app is configured).

    tqdm's own ``autonotebook`` test; a terminal IPython is not a notebook. Never imports
    IPython: without it loaded, this is no kernel.
    """
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
    except AttributeError:
        return False
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def _format(event: ProgressEvent, value: float, spec: str) -> str:
    if not event.unit:
        return format(value, spec)
    from .units import get_unit

    return get_unit(event.unit).format(value, spec)


def _higher_is_better(event: ProgressEvent) -> bool:
    if not event.unit:
        return False
    from .units import get_unit

    return get_unit(event.unit).higher_is_better


def _error_text(event: ProgressEvent) -> str:
    e = event.estimated_error
    if e is None:
        return "-"
    if not math.isfinite(e):
        return "noise"  # the frame is all noise: the relative error has no finite value yet
    return _format(event, e, ".4f")


class _Total:
    """A steady total: the cap until there is a finite estimate, then a smoothed prediction.

    The first prediction replaces the cap at once (one step, from "unknown"); later ones move
    the total by :data:`SMOOTHING` in log spp.
    """

    def __init__(self):
        self.value: float | None = None
        self.predicted = False

    def update(self, event: ProgressEvent) -> int:
        if event.done:
            return max(event.spp, 1)
        estimated = event.estimated_error is not None and math.isfinite(event.estimated_error)
        if not estimated:
            target = event.max_spp if self.value is None else self.value
        else:
            target = event.predicted_spp
        target = min(max(target, event.spp, 1), event.max_spp)
        if not self.predicted:
            self.value = float(target)
            self.predicted = estimated
        else:
            self.value = math.exp(
                (1 - SMOOTHING) * math.log(self.value) + SMOOTHING * math.log(target)
            )
        self.value = min(max(self.value, event.spp, 1), event.max_spp)
        return int(round(self.value))


class ProgressBar:
    """Shows spp against a steady total, the estimate against the threshold, and the time.

    On a terminal it is a tqdm bar whose total is a smoothed prediction of the spp at which the
    error reaches the threshold (error falls like 1/sqrt(spp)), so its ETA is the time to
    converge; the final state is drawn once. Elsewhere (stderr piped to a log) it writes a plain
    line every :data:`LINE_INTERVAL_S` seconds, one when an adaptive render starts sampling only
    part of the frame, and one at the end.
    """

    def __init__(
        self, *, desc: str = "render", disable: bool = False, stream=None, clock=time.monotonic
    ):
        self.desc = desc
        self.stream = stream if stream is not None else sys.stderr
        self.disable = disable
        self.clock = clock
        self._total = _Total()
        self._last_line = None
        self._regions_shown = False
        self._bar = None
        isatty = getattr(self.stream, "isatty", lambda: False)
        # A Jupyter kernel's stderr is no terminal, but the notebook draws tqdm's own bar.
        self._notebook = not disable and stream is None and in_notebook()
        self._terminal = not disable and not self._notebook and isatty()

    def _terminal_bar(self):
        # The bar appears with the first event, so that an error found while the loop sets up
        # (a missing denoiser, a scene it cannot use) stays a single line on stderr.
        if self._bar is None:
            # tqdm's own class, not tqdm.auto: which bar to draw is decided here (tqdm.auto
            # also loads asyncio).
            from tqdm import tqdm

            self._bar = tqdm(
                total=1,
                desc=self.desc,
                unit="spp",
                dynamic_ncols=True,
                file=self.stream,
                bar_format=BAR_FORMAT,
            )
        return self._bar

    def _notebook_bar(self):
        if self._bar is None:
            import tqdm.notebook

            # Without ipywidgets tqdm has no widget (its IProgress is None) and its bar would
            # fail half made: plain lines instead.
            if getattr(tqdm.notebook, "IProgress", None) is None:
                self._notebook = False
                return None
            self._bar = tqdm.notebook.tqdm(
                total=1, desc=self.desc, unit="spp", bar_format=BAR_FORMAT
            )
        return self._bar

    def _postfix(self, event: ProgressEvent) -> str:
        if _higher_is_better(event):  # a quality (JOD): "9.52 JOD estimated, target 9.5 JOD"
            post = (
                f"pass {event.pass_index}, {_error_text(event)} estimated, target "
                f"{_format(event, asked_target(event.quality, event.threshold), 'g')}"
            )
            if event.quality and event.quality != event.threshold:
                # The target asked for, as the summary line names it, and the level the stop
                # waits for (the jod unit's margin above it), which the estimate must reach.
                post += f" (stops at {event.threshold:g})"
        else:
            post = (
                f"pass {event.pass_index}, err {_error_text(event)}/"
                f"{_format(event, event.threshold, 'g')}"
            )
        if event.active_share < 1 and not event.done:
            post += f", active {event.active_share:.0%}"
        if event.done:
            post += f", {event.stop_reason}"
        return post

    def __call__(self, event: ProgressEvent) -> None:
        if self.disable:
            return
        total = self._total.update(event)
        bar = self._notebook_bar() if self._notebook else None
        if bar is not None:
            # The widget's own maximum: tqdm.notebook sets it once, from the first total.
            widget = getattr(bar, "container", None)
            try:
                widget.children[1].max = total
            except (AttributeError, IndexError):
                pass
        elif self._terminal:
            bar = self._terminal_bar()
        if bar is not None:
            bar.total = total
            bar.n = event.spp
            bar.set_postfix_str(self._postfix(event), refresh=False)
            if event.done:
                bar.close()  # draws the final state once
            else:
                bar.refresh()
            return
        now = self.clock()
        # Also the first pass that samples only part of the frame: the adaptive phase began.
        regions_began = event.active_share < 1 and not event.done and not self._regions_shown
        self._regions_shown |= regions_began
        if (
            event.done
            or regions_began
            or self._last_line is None
            or now - self._last_line >= LINE_INTERVAL_S
        ):
            self._last_line = now
            print(
                f"{self.desc}: {event.spp}/{total} spp, {self._postfix(event)}, "
                f"{event.elapsed_s:.1f} s",
                file=self.stream,
                flush=True,
            )
