"""The whole-frame loop: every pass adds the same spp to every pixel, until the estimate is low.

Pass sizes come from :mod:`progressive.loop.schedule`, the estimate from
:mod:`progressive.loop.estimate` (the frame-to-frame change of [Rushmeier1995]'s metrics, corrected by
``sqrt(N / k)``).

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

from ..result import PassRecord, RenderResult
from .estimate import tile_errors
from .schedule import (next_pass_spp, pass_seed, predicted_spp, render_pass_chunked,
                       render_pass_timed)
from .bookkeeping import Session


def run_uniform(run: Session) -> RenderResult:
    """The whole-frame loop under ``run``'s settings; see :func:`progressive.loop.run`."""
    renderer, settings, estimator = run.renderer, run.settings, run.estimator
    denoised = run.denoised
    sums, spp, index, estimate, prev = None, 0, 0, None, None
    ckpt = run.load_checkpoint()
    if ckpt is not None:
        sums, spp, index = ckpt.sums, ckpt.spp, ckpt.pass_index
        estimate = run.passes[-1].estimated_error if run.passes else None
        prev = estimator.prepare(sums.develop())
        if denoised is not None:
            denoised.restore(ckpt.extra, run.passes)
    # The raw estimate's own chain (the decay guard and the schedule read it); with denoising
    # the stop's estimate is the lower of it and the denoised one.
    raw_estimate = estimate if denoised is None else denoised.raw
    seconds_per_spp = None
    previous_frame = None
    new, spp_before = None, 0
    frame = None if sums is None else sums.develop()
    reason = None

    while reason is None:
        if (estimate is not None and spp >= settings.min_spp
                and run.unit.meets(estimate, settings.threshold)):
            reason = "converged"
            break
        if spp >= settings.max_spp:
            reason = "max_spp"
            break
        if run.stop_requested():
            reason = "interrupted"
            break
        k = min(next_pass_spp(settings, spp, raw_estimate), settings.max_spp - spp)
        remaining_s = run.remaining_s()
        if remaining_s is not None and denoised is not None:
            remaining_s -= denoised.reserve_s()  # denoising time counts against the limit
        if remaining_s is not None:
            fit = math.inf if seconds_per_spp is None else math.floor(remaining_s / seconds_per_spp)
            if remaining_s <= 0 or fit < 1:
                reason = "time_limit"
                break
            k = int(min(k, fit))
        seed = pass_seed(run.seed, index)
        if run.deadline is None:
            done = run.render(lambda: (render_pass_chunked(renderer, k, seed), k, None))
        else:  # in short calls, with the deadline checked between them
            done = run.render(lambda: render_pass_timed(
                renderer, k, seed, seconds_per_spp=seconds_per_spp, deadline=run.deadline,
                clock=run.clock))
        if done is None:
            reason = "interrupted"
            break
        (new, k, measured), dt = done
        seconds_per_spp = measured if measured is not None else dt / k
        spp_before = spp
        previous_frame = frame
        sums = new if sums is None else sums + new
        spp += k
        index += 1
        frame = sums.develop()
        current = estimator.prepare(frame)
        raw = estimator.estimate(current, prev, spp_before=spp_before, pass_spp=k)
        if settings.decay_guard:
            raw = estimator.guard(raw, raw_estimate, spp_before=spp_before, spp_after=spp)
        raw_estimate = estimate = None if raw is None else float(raw)
        prev = current
        if denoised is not None:
            estimate = denoised.after_pass(raw_estimate, previous_frame=previous_frame,
                                           pass_sums=new, sums=sums, spp_before=spp_before,
                                           spp=spp, index=index)
        run.record(PassRecord(spp, k, dt, estimate), frame, sums, spp=spp, index=index,
                   extra=run.checkpoint_extra(None if denoised is None else denoised.state()))
        target = predicted_spp(settings, spp, estimate)
        run.report(spp, index, estimate, target, (target - spp) * seconds_per_spp)

    regions = None
    if len(run.passes) >= 2 and previous_frame is not None:
        last = run.passes[-1]
        regions = tile_errors(estimator, prev, estimator.prepare(previous_frame),
                              correction=math.sqrt((last.spp_total - last.pass_spp) / last.pass_spp))
    extra = None
    if denoised is not None:
        image, final, info = denoised.finish(frame, sums, spp=spp, previous_frame=previous_frame,
                                             pass_sums=new, spp_before=spp_before, index=index)
        extra = dict(noisy_image=frame, denoise=info)
        if sums is not None and sums.features is not None:
            extra["albedo"], extra["normal"] = sums.develop_features()
        if final is not None:
            estimate = final
        if info["output"] == "denoised":
            frame = image
            regions = denoised.tile_errors if final is not None else None
    return run.finish(image=frame, spp=spp, index=index, reason=reason, estimate=estimate,
                      tile_errors=regions, denoised=extra)
