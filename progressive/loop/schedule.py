"""Pass sizes and seeds: how many samples the next pass takes, and which random numbers.

The sizes follow from error ~ 1/sqrt(N), the Monte Carlo rate; the seeds make every pass
independent and reproducible from the base seed.
"""

from __future__ import annotations

import math

import numpy as np

from ..renderer import PassSums, Renderer, RunningSum
from ..settings import Settings
from ..units import Unit, get_unit

#: Seeds are 32-bit, as Mitsuba's samplers take them: a larger one would wrap silently.
SEED_LIMIT = 1 << 32


def as_int_seed(seed) -> int:
    """A seed as a Python int in [0, 2**32), also from a JIT ``UInt32`` (one lane) of Mitsuba.

    Raises TypeError for what is not an integer (``"x"``, ``1.5``, ``True``) and ValueError for
    an integer out of range.
    """
    if isinstance(seed, (bool, np.bool_, str, bytes, float, np.floating)):
        raise TypeError(f"seed must be an integer in [0, 2**32), got {seed!r}")
    try:
        value = int(seed)
    except TypeError:
        try:
            value = int(np.asarray(seed).ravel()[0])
        except (TypeError, ValueError, IndexError):
            raise TypeError(f"seed must be an integer in [0, 2**32), got {seed!r}") from None
    if not 0 <= value < SEED_LIMIT:
        raise ValueError(f"seed must be in [0, 2**32) (seeds are 32-bit), got {value}")
    return value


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
    total, done, j = RunningSum(), 0, 0
    while done < spp:
        k = min(chunk, spp - done)
        part = renderer.render_pass(k, pass_seed(seed, j))
        total.add(part)
        done += k
        j += 1
    return total.total


#: Under a time limit no renderer call is planned longer than this share of the limit (and
#: :data:`MIN_SLICE_S`): the deadline is checked between calls, so the last pass overshoots by
#: at most about one call, even when the machine slows down mid-pass.
TIME_SLICE_SHARE = 0.02
MIN_SLICE_S = 0.1
#: Under a time limit, the spp of a pass's first call when no speed has been measured yet (the
#: first pass, or the first after a resume, whose doubling may be thousands of spp): that call
#: also compiles the kernel, so nothing can size it; the presets' ``initial_spp``.
FIRST_CALL_SPP = 2


def _slice_spp(seconds_per_spp: float, deadline: float, clock, by_samples: int) -> int:
    """The spp of one call that fits in a time slice, from the measured speed."""
    slice_s = max(MIN_SLICE_S, TIME_SLICE_SHARE * max(deadline - clock(), 0.0))
    return min(by_samples, max(1, math.floor(slice_s / seconds_per_spp)))


def render_pass_timed(
    renderer: Renderer,
    spp: int,
    seed: int,
    *,
    seconds_per_spp: float | None,
    deadline: float,
    clock,
) -> tuple[PassSums, int, float | None]:
    """Up to ``spp`` samples, in calls short enough to stop near ``deadline``.

    Returns the sums, the spp actually rendered (fewer when the deadline came first; always at
    least one call's worth) and the latest measured seconds per spp. Without a measured speed
    (``seconds_per_spp`` None) the first call takes at most :data:`FIRST_CALL_SPP`, and the
    rest of the pass is sized from its speed, the deadline checked right after it. The calls
    take a power of two spp each, so their kernels are compiled once and reused by later
    passes; call ``j`` of a split pass has seed ``pass_seed(seed, j)``, as in
    :func:`render_pass_chunked`.
    """
    by_samples = max(1, CHUNK_SAMPLES // (renderer.width * renderer.height))
    unmeasured = seconds_per_spp is None or seconds_per_spp <= 0
    if unmeasured:
        chunk = min(by_samples, FIRST_CALL_SPP)
    else:
        chunk = _slice_spp(seconds_per_spp, deadline, clock, by_samples)
    if spp <= chunk:
        t0 = clock()
        sums = renderer.render_pass(spp, seed)
        return sums, spp, max((clock() - t0) / spp, 1e-12)
    chunk = 1 << (chunk.bit_length() - 1)
    total, done, j = RunningSum(), 0, 0
    while done < spp:
        k = min(chunk, spp - done)
        if done and clock() + k * seconds_per_spp > deadline:
            break
        t0 = clock()
        part = renderer.render_pass(k, pass_seed(seed, j))
        # The latest call's speed: a machine that gets busier is seen within the pass.
        seconds_per_spp = max((clock() - t0) / k, 1e-12)
        if unmeasured:  # the first call of an unsized pass: size the others from it
            chunk = 1 << (_slice_spp(seconds_per_spp, deadline, clock, by_samples).bit_length() - 1)
            unmeasured = False
        total.add(part)
        done += k
        j += 1
    return total.total, done, seconds_per_spp


def render_pass_sized(
    renderer: Renderer,
    spp: int,
    seed: int,
    *,
    seconds_per_spp: float | None,
    deadline: float | None,
    clock,
) -> tuple[PassSums, int, float | None]:
    """One pass of up to ``spp`` samples: :func:`render_pass_chunked` without a deadline
    (``(sums, spp, None)``), else :func:`render_pass_timed` (the spp done and the measured
    seconds per spp)."""
    if deadline is None:
        return render_pass_chunked(renderer, spp, seed), spp, None
    return render_pass_timed(
        renderer, spp, seed, seconds_per_spp=seconds_per_spp, deadline=deadline, clock=clock
    )


#: Margin on a predicted need, so that noise in the estimate rarely leaves the image just above
#: the threshold (one more pass) after a top-up.
NEED_MARGIN = 1.1


def predicted_pass_spp(spp, errors, threshold: float, *, unit: Unit | None = None):
    """Samples per pixel to add so that an error ``errors`` at ``spp`` reaches ``threshold``.

    The unit predicts the need (:meth:`progressive.units.Unit.spp_needed`; default the
    settings' default unit). For an error falling like 1/sqrt(N), the Monte Carlo rate, an image
    (or region) at error e after N samples needs about ``N (e / T)^2`` in all; this returns that
    (times :data:`NEED_MARGIN`) minus what it has, but at least a quarter and at most all of what
    it has. The floor keeps the pass's own change large enough to estimate from (the
    ``sqrt(N / k)`` correction handles any size); the ceiling is the doubling schedule. Exact
    doubling overshoots the need by up to 2x. Scalars or arrays (one value per adaptive region:
    regions in the dilation ring, already below the threshold, get the quarter).
    """
    unit = get_unit(Settings.unit) if unit is None else unit
    spp = np.asarray(spp, dtype=np.float64)
    need = np.ceil(unit.spp_needed(spp, errors, threshold, margin=NEED_MARGIN)) - spp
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
        return max(
            1,
            short,
            predicted_pass_spp(
                spp_so_far, estimate, settings.threshold, unit=get_unit(settings.unit)
            ),
        )
    return settings.increment_spp


def predicted_spp(settings: Settings, spp: int, estimate: float | None) -> int:
    """spp at which the estimate should reach the threshold, as the unit predicts it
    (:meth:`progressive.units.Unit.spp_needed`: error ~ 1/sqrt(spp) for the error units)."""
    if estimate is None or not math.isfinite(estimate):
        return settings.max_spp
    need = get_unit(settings.unit).spp_needed(spp, estimate, settings.threshold)
    return int(min(max(math.ceil(need), spp), settings.max_spp))
