"""The progressive loop: render passes until the estimated visible error is small enough.

Error estimate (NOTES.md, "From the closing section to a stopping rule"). Let ``I_N`` be the
mean of N samples. A pass of k more samples changes the image by an RMS of
``sigma sqrt(k / (N (N + k)))``, while the remaining error of ``I_(N+k)`` is
``sigma / sqrt(N + k)``: their ratio is ``sqrt(k / N)``. So the change between the frames
before and after a pass, times ``sqrt(N / k)``, estimates the remaining error of the newer frame.
With the default doubling schedule (k = N) the factor is 1 and this is the half-buffer estimator
of production renderers (Dammertz et al. 2010; Blender Cycles). With fixed passes the uncorrected
change falls like 1/N, twice as fast as the error, and would stop far too early.

The change is measured by :func:`metric_core.relative_error`: the energy of the CSF-filtered
difference of the two frames, over the energy of the CSF-filtered newer frame, square-rooted.
It is multiplied by ``settings.calibration`` (measured against references in the benchmarks).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

import metric_core

from .checkpoint import Checkpoint
from .renderer import PassSums, Renderer
from .result import PassRecord, RenderResult
from .settings import Settings


def pass_seed(base_seed: int, pass_index: int) -> int:
    """The seed of pass ``pass_index``: distinct per pass, reproducible from the base seed.

    Passes are only independent if every one has its own seed; a hash (not ``base + i``) keeps
    runs with neighbouring base seeds from sharing passes.
    """
    state = np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, int(pass_index)])
    return int(state.generate_state(1, dtype=np.uint32)[0])


#: Samples per renderer call. A pass larger than this is split into calls of equal spp, each
#: with its own seed, so that a second Ctrl-C (which can only land between calls into the
#: renderer) takes effect within a second or two, and a wavefront stays a bounded size. The split
#: depends only on the film size, so it is deterministic.
CHUNK_SAMPLES = 1 << 24


def render_pass_chunked(renderer: Renderer, spp: int, seed: int) -> PassSums:
    """One pass of ``spp`` samples, in renderer calls of at most :data:`CHUNK_SAMPLES`."""
    chunk = max(1, CHUNK_SAMPLES // (renderer.width * renderer.height))
    if spp <= chunk:
        return renderer.render_pass(spp, seed)
    sums, done, j = None, 0, 0
    while done < spp:
        k = min(chunk, spp - done)
        part = renderer.render_pass(k, pass_seed(seed, j))
        sums = part if sums is None else sums + part
        done += k
        j += 1
    return sums


#: Margin on a predicted need, so that noise in the estimate rarely leaves the image just above
#: the threshold (one more pass) after a top-up.
NEED_MARGIN = 1.1


def predicted_pass_spp(spp, errors, threshold: float):
    """Samples per pixel to add so that an error ``errors`` at ``spp`` reaches ``threshold``.

    Error falls like 1/sqrt(N), so an image (or region) at error e after N samples needs about
    ``N (e / T)^2`` in all; this returns that (times :data:`NEED_MARGIN`) minus what it has, but
    at least a quarter and at most all of what it has. The floor keeps the pass's own change
    large enough to estimate from (the ``sqrt(N / k)`` correction handles any size); the ceiling
    is the doubling schedule. Exact doubling overshoots the need by up to 2x. Scalars or arrays.
    """
    spp = np.asarray(spp, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        need = np.ceil(spp * NEED_MARGIN * np.square(np.asarray(errors, float) / threshold)) - spp
    need = np.where(np.isfinite(need), need, spp)
    out = np.clip(need, np.ceil(spp / 4), spp).astype(np.int64)
    return int(out) if out.ndim == 0 else out


def next_pass_spp(settings: Settings, spp_so_far: int, estimate: float | None = None) -> int:
    """The schedule's next pass size, before caps."""
    if spp_so_far == 0:
        return settings.initial_spp
    if settings.schedule == "doubling" or (settings.schedule == "predictive" and estimate is None):
        return spp_so_far
    if settings.schedule == "predictive":
        return max(1, predicted_pass_spp(spp_so_far, estimate, settings.threshold))
    return settings.increment_spp


@dataclass(frozen=True)
class ProgressEvent:
    """Sent after every pass (and once at the end, with ``done=True``)."""

    spp: int
    pass_index: int
    estimated_error: float | None
    threshold: float
    max_spp: int
    predicted_spp: int
    elapsed_s: float
    eta_s: float | None
    active_share: float = 1.0
    done: bool = False
    stop_reason: str | None = None


def effective_settings(settings: Settings, renderer: Renderer) -> Settings:
    """Fill in the life-size field of view from the sensor, where the settings leave it to it."""
    if settings.viewing == "life-size" and not settings.fov_deg > 0:
        if renderer.fov_x_deg is None:
            raise ValueError("the sensor has no field of view (not a perspective camera): set "
                             "fov_deg, or viewing = \"display\" with ppd")
        return settings.replace(fov_deg=float(renderer.fov_x_deg))
    return settings


class ErrorEstimator:
    """Prepares each frame once and estimates the remaining error from two successive frames."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self.kwargs = settings.metric_kwargs()

    def prepare(self, image: np.ndarray):
        """The frame's prepared transform, or None for a black frame (nothing to judge yet)."""
        # Filters with negative lobes (Mitchell, Lanczos) can undershoot below 0; the eye sees
        # black there, and the metrics refuse negative luminance.
        try:
            return metric_core.prepare(np.maximum(image, 0.0), **self.kwargs)
        except ValueError as exc:
            if "zero mean" in str(exc):
                return None
            raise

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int) -> float | None:
        if current is None or previous is None:
            return None
        if current.energy == 0:
            return 0.0 if metric_core.difference_energy(current, previous) == 0 else math.inf
        raw = metric_core.relative_error(current, previous, estimator=self.settings.estimator)
        return self.settings.calibration * signal_relative(raw * math.sqrt(spp_before / pass_spp))


def signal_relative(raw):
    """Turn an error relative to the frame's energy into one relative to the signal's.

    ``raw^2 = D / E(cur)``, and the noisy frame's energy is signal plus noise,
    ``E(cur) = E_signal + D``, so ``D / E_signal = raw^2 / (1 - raw^2)``. This keeps the estimate
    in the unit of :func:`progressive.measure_error`, which divides by the reference's energy,
    instead of saturating near 1 when noise dominates. Scalars or arrays; >= 1 means the frame
    is all noise (infinite relative error).
    """
    raw = np.asarray(raw, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(raw < 1, raw / np.sqrt(np.maximum(1 - raw**2, 0)), np.inf)
    return float(out) if out.ndim == 0 else out


def session(renderer: Renderer, settings: Settings, *, seed: int, scene_key: str):
    """The estimator, pixels per degree and checkpoint key of one run (both controllers)."""
    estimator = ErrorEstimator(settings)
    ppd = metric_core.ViewingGeometry.resolve(
        width_px=renderer.width,
        **{k: v for k, v in estimator.kwargs.items() if k in ("fov_deg", "ppd")}).ppd
    key = f"{settings.sampling_hash()}:{scene_key}:{renderer.width}x{renderer.height}:{int(seed)}"
    return estimator, ppd, key


def tile_errors(estimator: ErrorEstimator, current, previous, *, correction=1.0):
    """Each region's estimate, in the threshold's unit (None until two frames can be judged).

    ``correction`` is the ``sqrt(N / k)`` factor, a scalar or one value per region.
    """
    if current is None or previous is None:
        return None
    if current.energy == 0:
        shape = tuple(-(-n // estimator.settings.tile_px) for n in current.shape)
        return np.zeros(shape)
    raw = metric_core.relative_tile_error(current, previous, tile_px=estimator.settings.tile_px)
    raw = raw * correction
    # Every region is judged against the whole signal: remove the frame's noise energy from the
    # denominator once, with the pooled estimate (see signal_relative).
    pooled = float(np.sqrt(np.mean(raw**2)))
    return estimator.settings.calibration * raw * (signal_relative(pooled) / pooled
                                                   if 0 < pooled < 1 else
                                                   (1.0 if pooled == 0 else np.inf))


#: How much faster than 1/sqrt(N) an estimate may fall before the decay guard holds it. Early
#: estimates read high (the nonlinear transforms of very noisy frames add a bias difference), and
#: a floor of exactly 1/sqrt(N) would carry that over-read to the end; 0.7 lets an estimate halve
#: per doubling (against the regular factor 0.71) and still catches a frame pair that missed a
#: rare path, whose estimate falls much faster.
DECAY_GUARD_SLACK = 0.7


def decay_guard(estimate, previous, *, spp_before: int, spp_after: int):
    """The estimate, floored at ``DECAY_GUARD_SLACK * previous * sqrt(spp_before / spp_after)``.

    Monte Carlo error cannot fall faster than 1/sqrt(N). When the estimate does, a rare light
    path (a caustic, a small light in a mirror) was missed by both frames, so they agree and
    their difference under-reads. The floor costs nothing when the error behaves, and stops the
    render from quitting on such a lucky pair. A previous estimate above 1 (more noise than
    signal, where the estimate itself is mostly noise) floors nothing. Works on scalars and on
    per-region arrays alike.
    """
    if estimate is None or previous is None:
        return estimate
    previous = np.asarray(previous, dtype=np.float64)
    floor = (DECAY_GUARD_SLACK * np.where(previous <= 1.0, previous, 0.0)
             * np.sqrt(spp_before / spp_after))
    return np.maximum(estimate, floor)


def predicted_spp(settings: Settings, spp: int, estimate: float | None) -> int:
    """spp at which the error should reach the threshold, from error ~ 1/sqrt(spp)."""
    if estimate is None or not math.isfinite(estimate):
        return settings.max_spp
    need = spp * (estimate / settings.threshold) ** 2
    return int(min(max(math.ceil(need), spp), settings.max_spp))


def run(renderer: Renderer, settings: Settings, *, seed: int = 0,
        progress: Callable[[ProgressEvent], None] | None = None,
        stop_event: threading.Event | None = None, checkpoint_path=None, resume: bool = False,
        scene_key: str = "", variant: str = "", clock=time.perf_counter,
        on_pass: Callable[[PassRecord, np.ndarray, float], None] | None = None) -> RenderResult:
    """Render ``renderer`` in passes under ``settings`` until a stop condition holds.

    Stops when the estimate is at or below the threshold (once ``min_spp`` is reached), at
    ``max_spp``, at the time limit (a pass that would overshoot it is shrunk, and none starts
    late), or when ``stop_event`` is set or a ``KeyboardInterrupt`` arrives during a pass (that
    pass is abandoned). With ``checkpoint_path`` the state is saved atomically after each pass;
    ``resume`` continues from it. ``on_pass(record, image, elapsed_s)`` sees every developed
    frame (the benchmarks use it); its own time is not counted in the result's timings.
    """
    start = clock()
    settings = effective_settings(settings, renderer)
    estimator, ppd, key = session(renderer, settings, seed=seed, scene_key=scene_key)
    stop_event = stop_event or threading.Event()
    if settings.adaptive:
        from .adaptive import run_adaptive

        return run_adaptive(renderer, settings, estimator=estimator, ppd=ppd, key=key, seed=seed,
                            progress=progress, stop_event=stop_event,
                            checkpoint_path=checkpoint_path, resume=resume, variant=variant,
                            clock=clock, on_pass=on_pass, start=start)

    sums: PassSums | None = None
    spp, index, passes, estimate, prev = 0, 0, [], None, None
    resumed_from = 0
    if resume and checkpoint_path is not None and Path(checkpoint_path).exists():
        ckpt = Checkpoint.load(checkpoint_path, key=key)
        sums, spp, index, passes = ckpt.sums, ckpt.spp, ckpt.pass_index, list(ckpt.passes)
        estimate = passes[-1].estimated_error if passes else None
        prev = estimator.prepare(sums.develop())
        resumed_from = spp
    deadline = start + settings.time_limit_s if settings.time_limit_s > 0 else None
    render_s, seconds_per_spp, observer_s = 0.0, None, 0.0
    previous_frame = None
    frame = None if sums is None else sums.develop()
    reason = None

    while reason is None:
        if estimate is not None and spp >= settings.min_spp and estimate <= settings.threshold:
            reason = "converged"
            break
        if spp >= settings.max_spp:
            reason = "max_spp"
            break
        if stop_event.is_set():
            reason = "interrupted"
            break
        k = min(next_pass_spp(settings, spp, estimate), settings.max_spp - spp)
        if deadline is not None:
            remaining_s = deadline - clock()
            fit = math.inf if seconds_per_spp is None else math.floor(remaining_s / seconds_per_spp)
            if remaining_s <= 0 or fit < 1:
                reason = "time_limit"
                break
            k = int(min(k, fit))
        t0 = clock()
        try:
            new = render_pass_chunked(renderer, k, pass_seed(seed, index))
        except KeyboardInterrupt:
            reason = "interrupted"
            break
        dt = clock() - t0
        render_s += dt
        seconds_per_spp = dt / k
        spp_before = spp
        previous_frame = frame
        sums = new if sums is None else sums + new
        spp += k
        index += 1
        image = frame = sums.develop()
        current = estimator.prepare(image)
        raw = estimator.estimate(current, prev, spp_before=spp_before, pass_spp=k)
        if settings.decay_guard:
            raw = decay_guard(raw, estimate, spp_before=spp_before, spp_after=spp)
        estimate = None if raw is None else float(raw)
        prev = current
        passes.append(PassRecord(spp, k, dt, estimate))
        if on_pass is not None:
            t_obs = clock()
            on_pass(passes[-1], image, t_obs - start - observer_s)
            observer_s += clock() - t_obs
        if checkpoint_path is not None:
            Checkpoint(sums, spp, index, tuple(passes), int(seed), key).save(checkpoint_path)
        if progress is not None:
            target = predicted_spp(settings, spp, estimate)
            progress(ProgressEvent(spp, index, estimate, settings.threshold, settings.max_spp,
                                   target, clock() - start,
                                   (target - spp) * seconds_per_spp))

    if sums is None:
        image = np.zeros((renderer.height, renderer.width, renderer.channels), np.float32)
    else:
        image = sums.develop()
    regions = None
    if len(passes) >= 2 and previous_frame is not None:
        last = passes[-1]
        regions = tile_errors(estimator, prev, estimator.prepare(previous_frame),
                              correction=math.sqrt((last.spp_total - last.pass_spp) / last.pass_spp))
    result = RenderResult(image=image, spp=spp, stop_reason=reason, estimated_error=estimate,
                          passes=tuple(passes), settings=settings, seed=int(seed), ppd=ppd,
                          wall_s=clock() - start - observer_s, render_s=render_s, variant=variant,
                          resumed_from_spp=resumed_from, tile_errors=regions)
    if progress is not None:
        progress(ProgressEvent(spp, index, estimate, settings.threshold, settings.max_spp, spp,
                               result.wall_s, 0.0, done=True, stop_reason=reason))
    return result
