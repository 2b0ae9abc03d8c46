"""What the uniform and the adaptive loop share: resume, timing, records, checkpoints, progress.

A :class:`Session` holds one run's bookkeeping, so each loop only decides how many samples go
where. The timings it reports leave out the time spent in the ``on_pass`` observer.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import interrupts
from ..checkpoint import Checkpoint
from ..errors import AdjustedSetting
from ..live import LiveView
from ..renderer import PassSums, Renderer
from ..result import PassRecord, ProgressEvent, RenderResult
from ..settings import Settings
from ..units import FrameEstimator, Unit, get_unit
from .denoised import DenoisedStop, make_judge
from .estimate import adjustment_notes, effective_settings, session


class Session:
    """One run of a loop: its settings with the field of view filled in, clock and records."""

    def __init__(
        self,
        renderer: Renderer,
        settings: Settings,
        *,
        seed: int,
        scene_key: str,
        variant: str,
        progress: Callable[[ProgressEvent], None] | None,
        stop_event: threading.Event | None,
        checkpoint_path,
        resume: bool,
        clock,
        on_pass,
        start: float,
        guard: interrupts.InterruptGuard | None = None,
        live_name: str = "",
    ):
        self.renderer = renderer
        self.settings = effective_settings(settings, renderer)
        adjusted = adjustment_notes(settings, self.settings, renderer)
        for note in adjusted:
            warnings.warn(note, AdjustedSetting, stacklevel=4)
        #: The renderer's notes, then the settings adapted to its film (the result's notes).
        self.notes = [*(str(n) for n in getattr(renderer, "notes", ())), *adjusted]
        #: The stop's unit: its direction, prediction and estimator (progressive.units).
        self.unit: Unit = get_unit(self.settings.unit)
        self.estimator: FrameEstimator
        self.estimator, self.ppd, self.key = session(
            renderer, self.settings, seed=seed, scene_key=scene_key
        )
        self.seed = int(seed)
        self.variant = variant
        self.progress = progress
        self.stop_event = stop_event or threading.Event()
        self.guard = guard
        self.checkpoint_path = checkpoint_path
        self.resume = resume
        self.clock = clock
        self.on_pass = on_pass
        self.start = start
        limit_s = self.settings.time_limit_s
        self.deadline = start + limit_s if limit_s > 0 else None
        #: The denoised side of the stop (``denoise`` set), made before any pass.
        self.denoised: DenoisedStop | None = None
        if self.settings.denoise != "none":
            self.denoised = DenoisedStop(
                make_judge(renderer, self.settings, seed=self.seed, clock=clock), self.settings
            )
        self.passes: list[PassRecord] = []
        self.render_s = 0.0
        self.observer_s = 0.0
        self.resumed_from = 0
        self.sums: PassSums | None = None  # the latest accumulated sums, for the extra channels
        self.scene_key = scene_key
        #: The tev live view (``settings.tev`` set): made last, so that a bad setting above
        #: fails before its thread starts.
        self.live: LiveView | None = None
        if self.settings.tev:
            self.live = LiveView(
                self.settings.tev,
                live_name or "progressive",
                width=renderer.width,
                height=renderer.height,
                channels=renderer.channels,
                map_name=f"estimate.{self.settings.unit}",
                tile_px=self.settings.tile_px,
            )

    def load_checkpoint(self) -> Checkpoint | None:
        """The checkpoint to continue from, when resuming and one exists (its passes adopted)."""
        path = self.checkpoint_path
        if not (self.resume and path is not None and Path(path).exists()):
            return None
        ckpt = Checkpoint.load(path, key=self.key)
        self.passes = list(ckpt.passes)
        self.resumed_from = ckpt.spp
        self.sums = ckpt.sums
        self.estimator.restore(dict(ckpt.extra or {}))
        return ckpt

    def checkpoint_extra(self, loop_state: dict | None = None) -> dict | None:
        """The checkpoint's extra arrays: the estimator's state and the loop's own (None when
        both are empty)."""
        return {**self.estimator.state(), **(loop_state or {})} or None

    def stop_requested(self) -> bool:
        """Whether the caller's ``stop_event`` or a signal asks the loop to stop."""
        return self.stop_event.is_set() or (
            self.guard is not None and self.guard.stop_event.is_set()
        )

    def remaining_s(self) -> float | None:
        """Seconds left before the time limit, or None without one."""
        return None if self.deadline is None else self.deadline - self.clock()

    def render(self, call: Callable[[], tuple]) -> tuple[tuple, float] | None:
        """Run one pass; what ``call`` returns and its seconds, or None if abandoned.

        A ``KeyboardInterrupt`` (a second Ctrl-C, see :mod:`progressive.interrupts`) abandons
        the pass: the loop then stops with the passes before it.
        """
        t0 = self.clock()
        try:
            with interrupts.rendering():
                new = call()
        except KeyboardInterrupt:
            return None
        dt = self.clock() - t0
        self.render_s += dt
        return new, dt

    def record(
        self,
        record: PassRecord,
        frame: np.ndarray,
        sums: PassSums,
        *,
        spp: int,
        index: int,
        extra: dict | None = None,
        regions=None,
    ) -> None:
        """Keep a finished pass: record it, show it to the observer and the live view, save the
        checkpoint. ``regions`` is the live view's region map: an array, a callable that makes
        one (called only if the view sends this frame, on its own thread), or None."""
        self.passes.append(record)
        self.sums = sums
        if self.live is not None:
            self.live.show(frame, regions)
        if self.on_pass is not None:
            t_obs = self.clock()
            self.on_pass(record, frame, t_obs - self.start - self.observer_s)
            self.observer_s += self.clock() - t_obs
        if self.checkpoint_path is not None:
            Checkpoint(sums, spp, index, tuple(self.passes), self.seed, self.key, extra=extra).save(
                self.checkpoint_path
            )

    def report(
        self,
        spp: int,
        index: int,
        estimate: float | None,
        predicted_spp: int,
        eta_s: float | None,
        active_share: float = 1.0,
    ) -> None:
        """A progress event after a pass."""
        if self.progress is not None:
            s = self.settings
            self.progress(
                ProgressEvent(
                    spp,
                    index,
                    estimate,
                    s.threshold,
                    s.max_spp,
                    predicted_spp,
                    self.clock() - self.start,
                    eta_s,
                    active_share=active_share,
                    unit=s.unit,
                    quality=s.quality,
                )
            )

    def finish(
        self,
        *,
        image: np.ndarray | None,
        spp: int,
        index: int,
        reason: str,
        estimate: float | None,
        spp_map=None,
        tile_errors=None,
        final_share: float = 1.0,
        denoised: dict | None = None,
    ) -> RenderResult:
        """The result (a black image if no pass finished), and the final progress event."""
        r = self.renderer
        if image is None:
            image = np.zeros((r.height, r.width, r.channels), np.float32)
        result = RenderResult(
            image=image,
            spp=spp,
            stop_reason=reason,
            estimated_error=estimate,
            passes=tuple(self.passes),
            settings=self.settings,
            seed=self.seed,
            ppd=self.ppd,
            wall_s=self.clock() - self.start - self.observer_s,
            render_s=self.render_s,
            variant=self.variant,
            resumed_from_spp=self.resumed_from,
            spp_map=spp_map,
            tile_errors=tile_errors,
            **(denoised or {}),
            extra_image=None if self.sums is None else self.sums.develop_extra(),
            extra_channels=tuple(getattr(r, "extra_channels", ())),
            film_format=getattr(r, "film_format", "rgb"),
            notes=tuple(self.notes),
            scene_key=self.scene_key,
            estimated_jod=None if estimate is None else self.unit.jod_of(estimate),
            estimator=self.estimator.record(),
        )
        if self.live is not None:
            self.live.show(image, tile_errors)
            self.close_live()
        if self.progress is not None:
            s = self.settings
            self.progress(
                ProgressEvent(
                    spp,
                    index,
                    estimate,
                    s.threshold,
                    s.max_spp,
                    spp,
                    result.wall_s,
                    0.0,
                    active_share=final_share,
                    done=True,
                    stop_reason=reason,
                    unit=s.unit,
                    quality=s.quality,
                )
            )
        return result

    def live_regions(self, current, previous, *, spp_before: int, pass_spp: int):
        """The live view's region map of a whole-frame pass, to be made on the view's thread:
        the unit's region estimates of the two prepared frames
        (:meth:`~progressive.units.FrameEstimator.live_tile_estimates`; None when there is no view,
        or nothing to compare yet)."""
        if self.live is None or current is None or previous is None or spp_before <= 0:
            return None
        estimator, correction = self.estimator, math.sqrt(spp_before / pass_spp)
        spp = spp_before + pass_spp
        return lambda: estimator.live_tile_estimates(
            current, previous, correction=correction, spp=spp
        )

    def close_live(self, *, flush: bool = True) -> None:
        """Stop the live view (after its last frame, unless ``flush`` is False); idempotent."""
        if self.live is not None:
            self.live.close(**({} if flush else {"flush_s": 0.0}))
