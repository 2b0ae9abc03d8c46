"""The whole-frame loop: every pass adds the same spp to every pixel, until the estimate is low.

Pass sizes come from :mod:`progressive.loop.schedule`, the estimate from
:mod:`progressive.loop.estimate` (the frame-to-frame change of [Rushmeier1995]'s metrics, corrected by
``sqrt(N / k)``).

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import functools
import math

from ..renderer import RunningSum
from ..result import PassRecord, RenderResult
from .bookkeeping import Session
from .estimate import tile_errors
from .schedule import next_pass_spp, pass_seed, predicted_spp, render_pass_sized


def run_uniform(run: Session) -> RenderResult:
    """The whole-frame loop under ``run``'s settings; see :func:`progressive.loop.run`."""
    return UniformLoop(run).run()


class UniformLoop:
    """One run of the whole-frame loop: its state between passes, and the steps of a pass.

    :meth:`run` resumes, then until a stop reason: sizes the next pass (:meth:`pass_spp`),
    renders it (:meth:`render_pass`) and takes it in (:meth:`take_pass`: the sums, the
    estimate, the record and the progress event); :meth:`finish` makes the result.
    """

    def __init__(self, run: Session):
        self.session = run
        self.settings = run.settings
        self.estimator = run.estimator
        self.denoised = run.denoised
        self.running = RunningSum()  # the accumulated raw sums (self.sums)
        self.spp = 0
        self.index = 0  # passes so far
        self.estimate = None  # the stop's estimate (with denoising, the better of both)
        self.raw_estimate = None  # the raw estimate's own chain (decay guard, schedule)
        self.frame = None  # the newest frame, developed
        self.prepared = None  # ... and prepared by the estimator
        self.before = None  # the prepared frame before the last pass
        self.previous_frame = None  # the frame before the last pass
        self.pass_sums = None  # the last pass alone
        self.spp_before = 0  # spp before the last pass
        self.seconds_per_spp = None

    @property
    def sums(self):
        """The accumulated raw sums (the running total's; None before the first pass)."""
        return self.running.total

    def run(self) -> RenderResult:
        self.resume()
        while True:
            reason = self.stop_reason()
            if reason is not None:
                break
            k = self.pass_spp()
            if k is None:
                reason = "time_limit"
                break
            done = self.render_pass(k)
            if done is None:
                reason = "interrupted"
                break
            self.take_pass(*done)
        return self.finish(reason)

    def resume(self) -> None:
        """Continue from the checkpoint, when resuming and there is one."""
        run = self.session
        ckpt = run.load_checkpoint()
        if ckpt is not None:
            self.running = RunningSum(ckpt.sums)
            self.spp, self.index = ckpt.spp, ckpt.pass_index
            self.estimate = run.passes[-1].estimated_error if run.passes else None
            self.prepared = self.estimator.prepare(self.sums.develop())
            if self.denoised is not None:
                self.denoised.restore(ckpt.extra, run.passes)
        # With denoising the stop's estimate is the better of the raw chain's and the denoised
        # one, and the raw chain is the denoised side's to keep.
        self.raw_estimate = self.estimate if self.denoised is None else self.denoised.raw
        self.frame = None if self.sums is None else self.sums.develop()

    def stop_reason(self) -> str | None:
        """Why the loop stops before another pass (the time limit is :meth:`pass_spp`'s)."""
        s = self.settings
        if (
            self.estimate is not None
            and self.spp >= s.min_spp
            and self.session.unit.meets(self.estimate, s.threshold)
        ):
            return "converged"
        if self.spp >= s.max_spp:
            return "max_spp"
        if self.session.stop_requested():
            return "interrupted"
        return None

    def pass_spp(self) -> int | None:
        """The next pass's spp: the schedule's, under the caps and the time left (None: no
        pass fits in the time left)."""
        s = self.settings
        k = min(next_pass_spp(s, self.spp, self.raw_estimate), s.max_spp - self.spp)
        remaining_s = self.session.remaining_s()
        if remaining_s is not None and self.denoised is not None:
            remaining_s -= self.denoised.reserve_s()  # denoising time counts against the limit
        if remaining_s is not None:
            fit = (
                math.inf
                if self.seconds_per_spp is None
                else math.floor(remaining_s / self.seconds_per_spp)
            )
            if remaining_s <= 0 or fit < 1:
                return None
            k = int(min(k, fit))
        return k

    def render_pass(self, k: int):
        """Render a pass of ``k`` spp (in short calls under a deadline): the pass's sums, its
        spp, the measured seconds per spp (or None) and its seconds; None if abandoned."""
        run = self.session
        call = functools.partial(
            render_pass_sized,
            run.renderer,
            k,
            pass_seed(run.seed, self.index),
            seconds_per_spp=self.seconds_per_spp,
            deadline=run.deadline,
            clock=run.clock,
        )
        done = run.render(call)
        if done is None:
            return None
        (new, k, measured), dt = done
        return new, k, measured, dt

    def take_pass(self, new, k: int, measured: float | None, dt: float) -> None:
        """Add the pass, estimate the new frame's error, record and report it."""
        run, s = self.session, self.settings
        self.seconds_per_spp = measured if measured is not None else dt / k
        self.spp_before = self.spp
        self.previous_frame = self.frame
        self.pass_sums = new
        self.running.add(new)
        self.spp += k
        self.index += 1
        self.frame = self.sums.develop()
        current = self.estimator.prepare(self.frame)
        self.before = self.prepared  # the final region map and the live view reuse it
        raw = self.estimator.estimate(
            current, self.prepared, spp_before=self.spp_before, pass_spp=k
        )
        if s.decay_guard:
            raw = self.estimator.guard(
                raw, self.raw_estimate, spp_before=self.spp_before, spp_after=self.spp
            )
        self.raw_estimate = self.estimate = None if raw is None else float(raw)
        self.prepared = current
        if self.denoised is not None:
            self.estimate = self.denoised.after_pass(
                self.raw_estimate,
                previous_frame=self.previous_frame,
                pass_sums=new,
                sums=self.sums,
                spp_before=self.spp_before,
                spp=self.spp,
                index=self.index,
            )
        run.record(
            PassRecord(self.spp, k, dt, self.estimate),
            self.frame,
            self.sums,
            spp=self.spp,
            index=self.index,
            extra=run.checkpoint_extra(None if self.denoised is None else self.denoised.state()),
            regions=run.live_regions(current, self.before, spp_before=self.spp_before, pass_spp=k),
        )
        target = predicted_spp(s, self.spp, self.estimate)
        run.report(
            self.spp, self.index, self.estimate, target, (target - self.spp) * self.seconds_per_spp
        )

    def final_regions(self):
        """Each region's estimate after the last pass (None with fewer than two passes)."""
        run = self.session
        if len(run.passes) < 2 or self.previous_frame is None:
            return None
        last = run.passes[-1]
        return tile_errors(
            self.estimator,
            self.prepared,
            self.before,
            correction=math.sqrt((last.spp_total - last.pass_spp) / last.pass_spp),
        )

    def finish(self, reason: str) -> RenderResult:
        """The result: the frame (or, with denoising, the better of it and the denoised one)."""
        frame, estimate, regions = self.frame, self.estimate, self.final_regions()
        extra = None
        if self.denoised is not None:
            image, final, info = self.denoised.finish(
                frame,
                self.sums,
                spp=self.spp,
                previous_frame=self.previous_frame,
                pass_sums=self.pass_sums,
                spp_before=self.spp_before,
                index=self.index,
            )
            extra = dict(noisy_image=frame, denoise=info)
            if self.sums is not None and self.sums.features is not None:
                extra["albedo"], extra["normal"] = self.sums.develop_features()
            if final is not None:
                estimate = final
            if info["output"] == "denoised":
                frame = image
                regions = self.denoised.tile_errors if final is not None else None
        return self.session.finish(
            image=frame,
            spp=self.spp,
            index=self.index,
            reason=reason,
            estimate=estimate,
            tile_errors=regions,
            denoised=extra,
        )
