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

import functools
from typing import NamedTuple

import numpy as np

from ..renderer import RunningSum
from ..result import PassRecord, RenderResult
from .bookkeeping import Session
from .estimate import tile_errors
from .schedule import FIRST_CALL_SPP, pass_seed, predicted_pass_spp, render_pass_sized


def dilate(mask: np.ndarray) -> np.ndarray:
    """Grow a boolean tile mask by one tile in all 8 directions."""
    padded = np.pad(mask, 1)
    out = np.zeros_like(mask)
    h, w = mask.shape
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out |= padded[dy : dy + h, dx : dx + w]
    return out


def _tile_index(height: int, width: int, tile_px: int) -> np.ndarray:
    """Tile number of every pixel, row-major over tiles, H x W."""
    tiles_x = -(-width // tile_px)
    rows = np.arange(height) // tile_px
    cols = np.arange(width) // tile_px
    return rows[:, None] * tiles_x + cols[None, :]


def run_adaptive(run: Session) -> RenderResult:
    """The region-adaptive loop (see the module docstring), called by :func:`loop.run`."""
    return AdaptiveLoop(run).run()


class _Plan(NamedTuple):
    """The next pass: the regions that take part, each one's spp, the samples in all, and the
    share of the frame's pixels they cover."""

    active: np.ndarray
    k: np.ndarray
    samples: int
    share: float


def _render_pixels(renderer, pixel_index, per_pixel, seed):
    return renderer.render_pixels(pixel_index, per_pixel, seed), None


class AdaptiveLoop:
    """One run of the region-adaptive loop: the per-region state between passes, and the steps
    of a pass (:meth:`plan`, :meth:`render_pass`, :meth:`take_pass`), as in
    :class:`progressive.loop.uniform.UniformLoop`."""

    def __init__(self, run: Session):
        renderer, settings = run.renderer, run.settings
        if not getattr(renderer, "filter_is_box", True):
            raise ValueError(
                "adaptive sampling needs a box reconstruction filter (per-pixel "
                "sample counts cannot share samples between pixels): add "
                '<rfilter type="box"/> to the film, or render without adaptive'
            )
        self.session = run
        self.settings = settings
        self.estimator = run.estimator
        self.h, self.w, t = renderer.height, renderer.width, settings.tile_px
        self.shape_tiles = (-(-self.h // t), -(-self.w // t))
        self.tile_of_pixel = _tile_index(self.h, self.w, t)
        self.pixels_per_tile = np.bincount(
            self.tile_of_pixel.ravel(), minlength=self.shape_tiles[0] * self.shape_tiles[1]
        )
        self.floor_spp = max(settings.min_spp, settings.region_min_spp)
        self.running = RunningSum()  # the accumulated raw sums (self.sums)
        self.tile_spp = np.zeros(self.shape_tiles, dtype=np.int64)
        self.last_before = np.zeros(self.shape_tiles, dtype=np.int64)  # each tile's spp before
        self.last_k = np.zeros(self.shape_tiles, dtype=np.int64)  # ... its own last pass
        self.composite = None  # each tile's frame before its own last pass
        self.index = 0
        self.frame = None
        self.errors = None  # each tile's estimate (decay-guarded)
        self.seconds_per_sample = None

    @property
    def sums(self):
        """The accumulated raw sums (the running total's; None before the first pass)."""
        return self.running.total

    def run(self) -> RenderResult:
        self.resume()
        while True:
            plan = self.plan()
            if isinstance(plan, str):
                reason = plan
                break
            done = self.render_pass(plan)
            if done is None:
                reason = "interrupted"
                break
            self.take_pass(*done)
        return self.finish(reason)

    def samples(self, k) -> int:
        """Samples in all of a pass that gives each tile ``k`` spp."""
        return int((k.ravel() * self.pixels_per_tile).sum())

    def mean_spp(self, per_tile) -> float:
        return float((per_tile.ravel() * self.pixels_per_tile).sum() / (self.h * self.w))

    def estimate_tiles(self, frame):
        """Each tile's estimate from its change over its own last pass (None before two)."""
        if self.composite is None or frame is None or self.index < 2:
            return None
        with np.errstate(divide="ignore", invalid="ignore"):
            correction = np.where(
                self.last_k > 0, np.sqrt(self.last_before / np.maximum(self.last_k, 1)), 1.0
            )
        return tile_errors(
            self.estimator,
            self.estimator.prepare(frame),
            self.estimator.prepare(self.composite),
            correction=correction,
        )

    def resume(self) -> None:
        """Continue from the checkpoint, when resuming and there is one."""
        saved_errors = None
        ckpt = self.session.load_checkpoint()
        if ckpt is not None:
            self.running = RunningSum(ckpt.sums)
            self.index = ckpt.pass_index
            extra = ckpt.extra or {}
            self.tile_spp, self.last_before, self.last_k = (
                extra[k].astype(np.int64) for k in ("tile_spp", "last_before", "last_k")
            )
            self.composite = extra["composite"]
            # The estimates the next pass allocates by, as they were: decay-guarded, which
            # estimate_tiles alone would not reproduce (the guard needs the pass before).
            saved_errors = extra.get("errors")
        self.frame = None if self.sums is None else self.sums.develop()
        self.errors = saved_errors if saved_errors is not None else self.estimate_tiles(self.frame)

    def plan(self) -> _Plan | str:
        """The next pass, or the reason to stop (converged, max_spp, interrupted, time_limit)."""
        s, run, unit = self.settings, self.session, self.session.unit
        errors, tile_spp = self.errors, self.tile_spp
        whole_frame = errors is None or tile_spp.min() < self.floor_spp
        if whole_frame:
            active = np.ones(self.shape_tiles, dtype=bool)
        else:
            active = dilate(unit.short_of(errors, s.threshold))
        active &= tile_spp < s.max_spp
        if not active.any():
            above = errors is None or unit.short_of(errors, s.threshold).any()
            return "max_spp" if above else "converged"
        if run.stop_requested():
            return "interrupted"
        if whole_frame:
            k = np.where(tile_spp > 0, tile_spp, s.initial_spp)
        else:
            k = predicted_pass_spp(tile_spp, errors, s.threshold, unit=unit)
        k = np.where(active, np.minimum(k, s.max_spp - tile_spp), 0)
        samples = self.samples(k)
        remaining_s = run.remaining_s()
        if remaining_s is not None:
            if remaining_s <= 0:
                return "time_limit"
            rate = self.seconds_per_sample
            if rate is not None and samples * rate > remaining_s:
                scale = remaining_s / (samples * rate)
                k = np.where(active, np.floor(k * scale).astype(np.int64), 0)
                if not k.any():
                    return "time_limit"
                active &= k > 0
                samples = self.samples(k)
        share = float(self.pixels_per_tile[active.ravel()].sum() / (self.h * self.w))
        return _Plan(active, k, samples, share)

    def render_pass(self, plan: _Plan):
        """Render the plan: one whole-frame pass where every tile takes the same spp, else a
        per-pixel pass. The plan as rendered (a deadline may cut a whole-frame pass short), the
        pass's sums and seconds; None if abandoned."""
        run, renderer = self.session, self.session.renderer
        active, k, samples, share = plan
        seed = pass_seed(run.seed, self.index)
        if active.all() and (k == k.flat[0]).all():
            k_all = int(k.flat[0])
            rate = self.seconds_per_sample
            call = functools.partial(
                render_pass_sized,
                renderer,
                k_all,
                seed,
                seconds_per_spp=None if rate is None else rate * self.h * self.w,
                deadline=run.deadline,
                clock=run.clock,
            )
            done = run.render(call)
            if done is None:
                return None
            (new, k_done, _measured), dt = done
            if k_done < k_all:  # the deadline came first
                k = np.where(active, k_done, 0)
                samples = self.samples(k)
        else:
            # Per-pixel passes are sized to fit the time left (plan), in one call. With no
            # speed measured yet (the first pass after a resume), nothing can size it: each
            # region takes at most FIRST_CALL_SPP, as the first call of a whole-frame pass.
            if run.deadline is not None and self.seconds_per_sample is None:
                k = np.where(active, np.minimum(k, FIRST_CALL_SPP), 0)
                samples = self.samples(k)
            tiles = self.tile_of_pixel.ravel()
            pixel_index = np.flatnonzero(active.ravel()[tiles])
            per_pixel = k.ravel()[tiles[pixel_index]]
            done = run.render(
                functools.partial(_render_pixels, renderer, pixel_index, per_pixel, seed)
            )
            if done is None:
                return None
            (new, _), dt = done
        return _Plan(active, k, samples, share), new, dt

    def take_pass(self, plan: _Plan, new, dt: float) -> None:
        """Add the pass, estimate every tile, record and report it."""
        run, s = self.session, self.settings
        active, k, samples, share = plan
        self.seconds_per_sample = dt / max(samples, 1)
        if self.frame is not None:
            if self.composite is None:
                self.composite = self.frame.copy()
            pixel_mask = active.ravel()[self.tile_of_pixel]
            self.composite[pixel_mask] = self.frame[pixel_mask]
        self.last_before = np.where(active, self.tile_spp, self.last_before)
        self.last_k = np.where(active, k, self.last_k)
        self.running.add(new)
        self.tile_spp = self.tile_spp + k
        self.index += 1
        self.frame = self.sums.develop()
        previous_errors = self.errors
        errors = self.estimate_tiles(self.frame)
        if s.decay_guard and errors is not None and previous_errors is not None:
            # Per region: only the regions that took part in this pass can have fallen.
            guarded = self.estimator.guard(
                errors,
                previous_errors,
                spp_before=np.maximum(self.last_before, 1),
                spp_after=np.maximum(self.tile_spp, 1),
            )
            errors = np.where(active, guarded, errors)
        self.errors = errors
        estimate = self.pooled()
        pixels = self.h * self.w
        record = PassRecord(
            round(self.mean_spp(self.tile_spp), 3), round(samples / pixels, 3), dt, estimate
        )
        spp_now = int(round(record.spp_total))
        state = {
            "tile_spp": self.tile_spp,
            "last_before": self.last_before,
            "last_k": self.last_k,
            "composite": self.composite if self.composite is not None else self.frame,
        }
        if errors is not None:
            state["errors"] = errors
        run.record(
            record,
            self.frame,
            self.sums,
            spp=spp_now,
            index=self.index,
            extra=run.checkpoint_extra(state),
            regions=errors,
        )
        run.report(
            spp_now, self.index, estimate, spp_now + samples // pixels, None, active_share=share
        )

    def pooled(self) -> float | None:
        """The whole frame's estimate from the tile estimates, as the unit pools them
        (:meth:`progressive.units.Unit.pool_regions`: the RMS over tiles for an error)."""
        return (
            None
            if self.errors is None
            else self.session.unit.pool_regions(self.errors, self.pixels_per_tile)
        )

    def finish(self, reason: str) -> RenderResult:
        spp_map = self.tile_spp.ravel()[self.tile_of_pixel].astype(np.int32)
        return self.session.finish(
            image=self.frame,
            spp=int(round(float(spp_map.mean()))),
            index=self.index,
            reason=reason,
            estimate=self.pooled(),
            spp_map=spp_map,
            tile_errors=self.errors,
            final_share=0.0,
        )
