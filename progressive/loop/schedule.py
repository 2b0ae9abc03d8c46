"""Pass sizes and seeds: how many samples the next pass takes, and which random numbers.

The sizes follow from error ~ 1/sqrt(N), the Monte Carlo rate; the seeds make every pass
independent and reproducible from the base seed.
"""

from __future__ import annotations

import math

import numpy as np

from ..renderer import PassSums, Renderer
from ..settings import Settings


def as_int_seed(seed) -> int:
    """A Python int from a seed that Mitsuba may hand over as a JIT ``UInt32`` (one lane)."""
    try:
        return int(seed)
    except TypeError:
        return int(np.asarray(seed).ravel()[0])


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
    is the doubling schedule. Exact doubling overshoots the need by up to 2x. Scalars or arrays
    (one value per adaptive region: regions in the dilation ring, already below the threshold,
    get the quarter).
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
        # Below min_spp the stop cannot trigger: go straight there (at most doubling, so every
        # pass still gives an estimate) instead of in quarter top-ups.
        short = min(settings.min_spp - spp_so_far, spp_so_far)
        return max(1, short, predicted_pass_spp(spp_so_far, estimate, settings.threshold))
    return settings.increment_spp


def predicted_spp(settings: Settings, spp: int, estimate: float | None) -> int:
    """spp at which the error should reach the threshold, from error ~ 1/sqrt(spp)."""
    if estimate is None or not math.isfinite(estimate):
        return settings.max_spp
    need = spp * (estimate / settings.threshold) ** 2
    return int(min(max(math.ceil(need), spp), settings.max_spp))
