"""Region-adaptive perceptual sampling: samples go only where the eye would still see noise.

The frame is cut into square regions (tiles) of ``settings.tile_px``. After a whole-frame start
of ``region_min_spp`` samples per pixel (doubling passes, as in :mod:`progressive.loop.uniform`),
every pass gives each active tile the samples its estimate predicts it still needs
(:func:`progressive.loop.schedule.predicted_pass_spp` per region: between a quarter of
and as many as it has; exact doubling would overshoot the need by up to 2x in every region),
so for that tile the
change between its frames before and after its own last pass, times ``sqrt(N / k)``, estimates
its remaining error, exactly as the whole-frame rule does.

The change is measured with the *localised* CSF metric: the difference between the current frame
and a composite "previous" frame, in which each tile holds its own state before its own last
pass, is transformed, CSF-filtered and brought back to image space
(:func:`metric_core.relative_tile_error`, mirror boundary), then pooled per tile in the unit of
the threshold. A tile's estimate therefore uses only its own samples: tiles that did not take part
in a pass keep their difference, and so their estimate. The unit pools the map into the
whole-frame estimate (:meth:`progressive.units.Unit.pool_regions`: the RMS over tiles of an error
unit's, the JOD of the pooled tiles in the ``jod`` unit).

Allocation rule: a tile is active while its estimate is above the threshold; the active mask is
dilated by one tile (8-neighbourhood), so a feature on a region border is sampled from both sides;
tiles at ``max_spp`` stop. The render stops when no tile is active (``converged`` if every tile
is at or below the threshold, ``max_spp`` otherwise), at the time limit, or on an interrupt.

Why 16-pixel tiles and a 16-spp start: a tile's estimate is a variance estimate over its pixels,
and 256 pixels keep its relative noise near 1/sqrt(256) ~ 6%, small against the factor-of-two
steps of the schedule; smaller tiles make the stop itself noisy. The CSF's support at life-size
viewing is a few pixels, so 16-pixel tiles are still local. 16 spp before any tile may stop
keeps dark or rare-light tiles from looking converged because no sample has hit the light yet.
Per-pixel counts go through :meth:`Renderer.render_pixels`, which needs a box filter.

References
----------
Per-region stopping from a two-buffer error estimate follows [Dammertz2010]; the metric is
[Rushmeier1995]'s (entries in :mod:`metric_core.references`).
"""

from __future__ import annotations

import numpy as np

from ..result import PassRecord, RenderResult
from .estimate import tile_errors
from .schedule import (FIRST_CALL_SPP, pass_seed, predicted_pass_spp, render_pass_chunked,
                       render_pass_timed)
from .bookkeeping import Session


def dilate(mask: np.ndarray) -> np.ndarray:
    """Grow a boolean tile mask by one tile in all 8 directions."""
    padded = np.pad(mask, 1)
    out = np.zeros_like(mask)
    h, w = mask.shape
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out |= padded[dy:dy + h, dx:dx + w]
    return out


def _tile_index(height: int, width: int, tile_px: int) -> np.ndarray:
    """Tile number of every pixel, row-major over tiles, H x W."""
    tiles_x = -(-width // tile_px)
    rows = np.arange(height) // tile_px
    cols = np.arange(width) // tile_px
    return rows[:, None] * tiles_x + cols[None, :]


def run_adaptive(run: Session) -> RenderResult:
    """The region-adaptive loop (see the module docstring), called by :func:`loop.run`."""
    renderer, settings, estimator = run.renderer, run.settings, run.estimator
    if not getattr(renderer, "filter_is_box", True):
        raise ValueError("adaptive sampling needs a box reconstruction filter (per-pixel sample "
                         "counts cannot share samples between pixels): add <rfilter type=\"box\"/> "
                         "to the film, or render without adaptive")
    h, w, t = renderer.height, renderer.width, settings.tile_px
    shape_tiles = (-(-h // t), -(-w // t))
    tile_of_pixel = _tile_index(h, w, t)
    pixels_per_tile = np.bincount(tile_of_pixel.ravel(), minlength=shape_tiles[0] * shape_tiles[1])
    floor_spp = max(settings.min_spp, settings.region_min_spp)

    sums = None
    tile_spp = np.zeros(shape_tiles, dtype=np.int64)
    last_before = np.zeros(shape_tiles, dtype=np.int64)
    last_k = np.zeros(shape_tiles, dtype=np.int64)
    composite = None  # each tile's frame before its own last pass
    saved_errors = None
    index = 0
    ckpt = run.load_checkpoint()
    if ckpt is not None:
        sums, index = ckpt.sums, ckpt.pass_index
        extra = ckpt.extra or {}
        tile_spp, last_before, last_k = (extra[k].astype(np.int64) for k in
                                         ("tile_spp", "last_before", "last_k"))
        composite = extra["composite"]
        # The estimates the next pass allocates by, as they were: decay-guarded, which
        # estimate_tiles alone would not reproduce (the guard needs the pass before).
        saved_errors = extra.get("errors")

    def mean_spp(per_tile) -> float:
        return float((per_tile.ravel() * pixels_per_tile).sum() / (h * w))

    def estimate_tiles(frame):
        if composite is None or frame is None or index < 2:
            return None
        with np.errstate(divide="ignore", invalid="ignore"):
            correction = np.where(last_k > 0, np.sqrt(last_before / np.maximum(last_k, 1)), 1.0)
        return tile_errors(estimator, estimator.prepare(frame), estimator.prepare(composite),
                           correction=correction)

    frame = None if sums is None else sums.develop()
    errors = saved_errors if saved_errors is not None else estimate_tiles(frame)
    seconds_per_sample = None
    reason = None

    while reason is None:
        whole_frame = errors is None or tile_spp.min() < floor_spp
        if whole_frame:
            active = np.ones(shape_tiles, dtype=bool)
        else:
            active = dilate(run.unit.short_of(errors, settings.threshold))
        active &= tile_spp < settings.max_spp
        if not active.any():
            above = errors is None or run.unit.short_of(errors, settings.threshold).any()
            reason = "max_spp" if above else "converged"
            break
        if run.stop_requested():
            reason = "interrupted"
            break
        if whole_frame:
            k = np.where(tile_spp > 0, tile_spp, settings.initial_spp)
        else:
            k = predicted_pass_spp(tile_spp, errors, settings.threshold, unit=run.unit)
        k = np.where(active, np.minimum(k, settings.max_spp - tile_spp), 0)
        samples = int((k.ravel() * pixels_per_tile).sum())
        remaining_s = run.remaining_s()
        if remaining_s is not None:
            if remaining_s <= 0:
                reason = "time_limit"
                break
            if seconds_per_sample is not None and samples * seconds_per_sample > remaining_s:
                scale = remaining_s / (samples * seconds_per_sample)
                k = np.where(active, np.floor(k * scale).astype(np.int64), 0)
                if not k.any():
                    reason = "time_limit"
                    break
                active &= k > 0
                samples = int((k.ravel() * pixels_per_tile).sum())
        share = float(pixels_per_tile[active.ravel()].sum() / (h * w))
        seed = pass_seed(run.seed, index)
        if active.all() and (k == k.flat[0]).all():
            k_all = int(k.flat[0])
            if run.deadline is None:
                done = run.render(lambda: (render_pass_chunked(renderer, k_all, seed), k_all))
            else:  # in short calls, with the deadline checked between them
                done = run.render(lambda: render_pass_timed(
                    renderer, k_all, seed, seconds_per_spp=None if seconds_per_sample is None
                    else seconds_per_sample * h * w, deadline=run.deadline, clock=run.clock)[:2])
        else:
            # Per-pixel passes are sized to fit the time left (above), in one call. With no
            # speed measured yet (the first pass after a resume), nothing can size it: each
            # region takes at most FIRST_CALL_SPP, as the first call of a whole-frame pass.
            if run.deadline is not None and seconds_per_sample is None:
                k = np.where(active, np.minimum(k, FIRST_CALL_SPP), 0)
                samples = int((k.ravel() * pixels_per_tile).sum())
            chosen = active.ravel()[tile_of_pixel.ravel()]
            pixel_index = np.flatnonzero(chosen)
            per_pixel = k.ravel()[tile_of_pixel.ravel()[pixel_index]]
            done = run.render(lambda: (renderer.render_pixels(pixel_index, per_pixel, seed),
                                       None))
        if done is None:
            reason = "interrupted"
            break
        (new, k_done), dt = done
        if k_done is not None and k_done < k_all:  # the deadline came first
            k = np.where(active, k_done, 0)
            samples = int((k.ravel() * pixels_per_tile).sum())
        seconds_per_sample = dt / max(samples, 1)
        if frame is not None:
            if composite is None:
                composite = frame.copy()
            pixel_mask = active.ravel()[tile_of_pixel]
            composite[pixel_mask] = frame[pixel_mask]
        last_before = np.where(active, tile_spp, last_before)
        last_k = np.where(active, k, last_k)
        sums = new if sums is None else sums + new
        tile_spp = tile_spp + k
        index += 1
        frame = sums.develop()
        previous_errors = errors
        errors = estimate_tiles(frame)
        if settings.decay_guard and errors is not None and previous_errors is not None:
            # Per region: only the regions that took part in this pass can have fallen.
            guarded = estimator.guard(errors, previous_errors,
                                      spp_before=np.maximum(last_before, 1),
                                      spp_after=np.maximum(tile_spp, 1))
            errors = np.where(active, guarded, errors)
        estimate = None if errors is None else run.unit.pool_regions(errors, pixels_per_tile)
        record = PassRecord(round(mean_spp(tile_spp), 3), round(samples / (h * w), 3), dt, estimate)
        spp_now = int(round(record.spp_total))
        state = {"tile_spp": tile_spp, "last_before": last_before, "last_k": last_k,
                 "composite": composite if composite is not None else frame}
        if errors is not None:
            state["errors"] = errors
        run.record(record, frame, sums, spp=spp_now, index=index,
                   extra=run.checkpoint_extra(state))
        run.report(spp_now, index, estimate, spp_now + samples // (h * w), None,
                   active_share=share)

    spp_map = tile_spp.ravel()[tile_of_pixel].astype(np.int32)
    estimate = None if errors is None else run.unit.pool_regions(errors, pixels_per_tile)
    return run.finish(image=frame, spp=int(round(float(spp_map.mean()))), index=index,
                      reason=reason, estimate=estimate, spp_map=spp_map, tile_errors=errors,
                      final_share=0.0)
