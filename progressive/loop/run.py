"""The entry of the progressive loop: render passes until the estimated visible error is low.

:func:`run` picks the whole-frame loop (:mod:`progressive.loop.uniform`) or the region-adaptive
one (:mod:`progressive.loop.adaptive`); both share their bookkeeping
(:class:`progressive.loop.bookkeeping.Session`). Everything here works on any
:class:`progressive.renderer.Renderer`, so unit tests drive it with a fake.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from .. import interrupts
from .. import settings as settings_mod
from ..renderer import Renderer
from ..result import PassRecord, ProgressEvent, RenderResult
from ..settings import Settings
from .adaptive import run_adaptive
from .bookkeeping import Session
from .schedule import as_int_seed
from .uniform import run_uniform


def run(
    renderer: Renderer,
    settings: Settings,
    *,
    seed: int = 0,
    progress: Callable[[ProgressEvent], None] | None = None,
    stop_event: threading.Event | None = None,
    checkpoint_path=None,
    resume: bool = False,
    scene_key: str = "",
    variant: str = "",
    clock=time.perf_counter,
    on_pass: Callable[[PassRecord, np.ndarray, float], None] | None = None,
    start_s: float | None = None,
    live_name: str = "",
) -> RenderResult:
    """Render ``renderer`` in passes under ``settings`` until a stop condition holds.

    Stops when the estimate is at or below the threshold (once ``min_spp`` is reached), at
    ``max_spp``, at the time limit (a pass that would overshoot it is shrunk, and none starts
    late), or when ``stop_event`` is set or a ``KeyboardInterrupt`` arrives during a pass (that
    pass is abandoned). SIGINT is handled as :mod:`progressive.interrupts` describes: a first
    Ctrl-C anywhere stops after the pass, a second abandons the pass; either way the passes
    before it come back with ``stop_reason="interrupted"``. With ``checkpoint_path`` the state
    is saved atomically after each pass; ``resume`` continues from it. ``on_pass(record, image, elapsed_s)`` sees every developed
    frame (the benchmarks use it); its own time is not counted in the result's timings.
    ``start_s`` is the ``clock()`` value the time limit and ``wall_s`` count from (default: now;
    the CLI passes its own start). ``live_name`` names the render in the live view
    (``settings.tev``; default ``progressive``).
    """
    seed = as_int_seed(seed)
    if not isinstance(settings, Settings):
        raise TypeError(f"settings must be a progressive.Settings, got {type(settings).__name__}")
    interrupts.check_event(stop_event)
    if progress is not None and not callable(progress):
        raise TypeError(
            f"progress must be a callable taking a ProgressEvent, or None, got {progress!r}"
        )
    start = clock() if start_s is None else start_s
    with interrupts.guard(stop_event) as g, interrupts.phase("loop"):
        session = Session(
            renderer,
            settings,
            seed=seed,
            scene_key=scene_key,
            variant=variant,
            progress=progress,
            stop_event=stop_event,
            checkpoint_path=checkpoint_path,
            resume=resume,
            clock=clock,
            on_pass=on_pass,
            start=start,
            guard=g,
            live_name=live_name,
        )
        try:
            if session.settings.adaptive:
                return run_adaptive(session)
            return run_uniform(session)
        finally:
            session.close_live(flush=False)  # done already unless the loop raised


def _progress(progress):
    if progress is True:
        from ..progress import ProgressBar

        return ProgressBar()
    if progress is False or progress is None:
        return None
    if not callable(progress):
        raise TypeError(
            f"progress must be True, False or a callable taking a ProgressEvent, got {progress!r}"
        )
    return progress


def render_renderer(
    renderer,
    *,
    preset: str | None = settings_mod.DEFAULT_PRESET,
    config=None,
    seed=0,
    overrides: dict | None = None,
    progress=False,
    stop_event=None,
    checkpoint=None,
    resume: bool = False,
    scene_id: str = "",
    variant: str = "",
    start_s: float | None = None,
    live_name: str = "",
) -> RenderResult:
    """Resolve the settings, then :func:`run` on any :class:`progressive.renderer.Renderer`.

    This is what :func:`progressive.render`, the ``perceptual`` plugin and the CLI share.
    ``overrides`` are :class:`Settings` fields; ``None`` values count as not given. ``progress``
    is True (a progress bar), False, or a callable; ``live_name`` names the render in the
    live view (``settings.tev``).
    """
    seed = as_int_seed(seed)  # a bad seed or progress fails before the settings load
    progress = _progress(progress)
    s = settings_mod.resolve(preset=preset, config=config, **(overrides or {}))
    return run(
        renderer,
        s,
        seed=seed,
        progress=progress,
        stop_event=stop_event,
        checkpoint_path=checkpoint,
        resume=resume,
        scene_key=scene_id,
        variant=variant,
        start_s=start_s,
        live_name=live_name,
    )
