"""Bit-reproducible full-frame passes through a non-box reconstruction filter.

Mitsuba's image block spreads each sample over the pixels its filter reaches with float32
atomic adds. Dr.Jit's LLVM backend runs a kernel in work blocks on a thread pool, and the
samples of neighbouring pixels sit in different blocks, so the order of the adds into a pixel
followed thread timing: two runs with the same seed agreed only to about 1e-6. Here a pass is
rendered in two steps:

1. **Trace**: one kernel per chunk of samples computes every sample's film position and values
   (colour, alpha, AOVs) and stores them; it writes nothing shared.
2. **Splat**: the frame is cut into square tiles of ``T`` pixels, ``T`` a power of two at
   least as wide as the span of pixels that one pixel's samples can reach
   (:func:`footprint_px`; ``T = 8`` for the gaussian), and the tiles into four classes by
   (tile column mod 2, tile row mod 2): two tiles of one class are a whole tile apart, so no
   pixel is reached from both. Per class, one kernel gathers that class's samples and puts them
   into a fresh image block with Mitsuba's own ``ImageBlock.put`` (the film's filter weights),
   evaluated before the next class. A tile's samples take consecutive lanes (pixel by pixel,
   each pixel's samples in a power-of-two slot), laid out so that no Dr.Jit work block boundary
   cuts a tile (:func:`tile_lanes`): every pixel of the frame then receives its adds from one
   thread, in lane order, in one kernel at a time.

Step 2 is laid out for the LLVM backend's work blocks and thread-local copies; on scalar
variants (a replaced sampler only) samples are put one at a time, in a fixed order, instead.

The estimator is Mitsuba's ``render()`` (a uniform position in each pixel, the integrator's
``sample()``, the film's filter), with an independent sampler and its own per-pass seeds: the
same image in expectation, not the same random numbers as ``mi.render(seed=...)``.

Only :mod:`progressive.mitsuba.backend` imports Mitsuba; this module reaches it through
``_mi()``/``_dr()``. The renderer passed in supplies the scene, film and tracing
(:class:`~progressive.mitsuba.renderer.MitsubaRenderer`); this module does not import it.

References
----------
[Jakob2022Mitsuba] (``ImageBlock::put``, ``SamplingIntegrator::render``), [Jakob2022DrJit] (the
LLVM backend's work blocks) (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np

from progressive.mitsuba.backend import _dr, _mi
from progressive.mitsuba.lanes import MIN_LANES, aligned, seed_u32

__all__ = [
    "MAX_SLOT_LANES",
    "MAX_TILE_LANES",
    "footprint_px",
    "splat_pass",
    "tile_classes",
    "tile_lanes",
    "tile_px",
]

#: Most samples of one pixel in one splat kernel (a power of two).
MAX_SLOT_LANES = 1 << 10
#: Most lanes of one tile: a tile must fit in one of Dr.Jit's LLVM work blocks, 16384 lanes by
#: default (``jit_llvm_block_size``; a smaller one set by hand would break the layout).
MAX_TILE_LANES = 1 << 14

# Samples traced per kernel: bounds the stored per-sample values (5 floats each, more with
# alpha and AOVs: up to about 200 MB).
_MAX_SAMPLES_PER_CHUNK = 1 << 22


def footprint_px(radius_px: float) -> int:
    """Width in pixels of the span that the samples of one pixel can reach through the filter.

    A sample of pixel ``p`` lies at ``p + u`` with ``u`` in ``[0, 1]`` (closed: ``p + u`` is
    rounded to float32, and ``u`` just below 1 can round to ``p + 1``). Mitsuba's coalesced
    ``ImageBlock.put`` (its LLVM default) visits ``floor(pos) + [-n, n]`` with
    ``n = ceil(radius - 1/2)``, so pixels ``p - n`` to ``p + 1 + n``; the general one visits the
    pixels whose centre lies within the radius, ``ceil(pos - 1/2 - radius)`` to
    ``floor(pos - 1/2 + radius)``. The wider of the two spans, so either method is covered.

    Parameters
    ----------
    radius_px : float
        The filter's radius in pixels (``rfilter.radius()``; 2 for Mitsuba's gaussian).
    """
    n = math.ceil(radius_px - 0.5)
    coalesced = 2 * n + 2
    general = math.floor(1.0 - 0.5 + radius_px) - math.ceil(-0.5 - radius_px) + 1
    return max(coalesced, general, 1)


def tile_px(radius_px: float) -> int:
    """Side in pixels of the splat's tiles: the power of two at or above :func:`footprint_px`."""
    return 1 << (footprint_px(radius_px) - 1).bit_length()


def tile_classes(width: int, height: int, tile: int) -> list[np.ndarray]:
    """The frame's ``tile x tile`` tiles in four classes, (tile column mod 2, tile row mod 2).

    Each class is an integer array of shape (tiles, tile * tile): the flat indices
    (``y * width + x``) of each tile's pixels, row by row, and -1 where a tile at the right or
    bottom edge has no pixel. Tiles of one class are a tile apart, so with
    ``tile >= footprint_px(radius)`` no pixel is reached from two of them. Empty classes (a
    frame of one tile) are left out.
    """
    local = np.arange(tile * tile)
    ly, lx = np.divmod(local, tile)
    ty, tx = np.meshgrid(np.arange(-(-height // tile)), np.arange(-(-width // tile)), indexing="ij")
    classes = []
    for cy in (0, 1):
        for cx in (0, 1):
            x = tx[cy::2, cx::2].reshape(-1, 1) * tile + lx
            y = ty[cy::2, cx::2].reshape(-1, 1) * tile + ly
            if x.size:
                classes.append(np.where((x < width) & (y < height), y * width + x, -1))
    return classes


def tile_lanes(tiles: np.ndarray, samples: int, workers: int) -> tuple[np.ndarray, np.ndarray]:
    """Gather indices and a validity mask for one class's splat kernel.

    Sample ``k`` of pixel ``p`` is stored at ``p * samples + k`` (the trace kernel's layout).
    A tile takes ``tile * tile * slot`` consecutive lanes, pixel by pixel, ``slot`` the power
    of two at or above ``samples``; lanes past ``samples``, and those of pixels outside the frame
    (-1 in ``tiles``), are masked off. The number of tiles is padded to a multiple of
    ``2 * workers`` (``workers``: Dr.Jit's thread count), which keeps every tile inside one work
    block: Dr.Jit's LLVM launch (drjit-core ``LLVMThreadState::launch``) cuts a kernel into one
    block per SIMD packet (few packets), or ``B = 2 * workers`` blocks of ``ceil(packets / B)``
    packets (up to 2 x 16384 lanes per worker; older releases used ``B = workers``), or blocks
    of 16384 lanes. Packets and 16384 are powers of two, and so is a tile's lane count ``U``
    (at most :data:`MAX_TILE_LANES`); with ``m * 2 * workers`` tiles each of those block sizes is
    a multiple of ``U``, or a power of two that ``U`` is a multiple of (a tile larger than a
    packet never meets the one-packet regime: it has more packets than blocks). Measured: with
    one pixel per unit, padding to ``workers`` only left 97 x 61 pixels at 64 spp unequal.

    Returns
    -------
    (array of uint32, array of bool)
        Gather index and validity per lane (at least ``MIN_LANES`` lanes).
    """
    tiles = np.asarray(tiles, np.int64)
    slot = 1 << (max(1, samples) - 1).bit_length()
    if samples < 1 or samples > MAX_SLOT_LANES or tiles.shape[1] * slot > MAX_TILE_LANES:
        raise ValueError(
            f"{samples} samples of {tiles.shape[1]}-pixel tiles do not fit a "
            f"splat kernel: at most {MAX_SLOT_LANES} a pixel and "
            f"{MAX_TILE_LANES} lanes a tile"
        )
    step = 2 * max(1, int(workers))
    units = -(-len(tiles) // step) * step
    while units * tiles.shape[1] * slot < MIN_LANES:
        units += step
    pixel = np.full((units, tiles.shape[1]), -1, np.int64)
    pixel[: len(tiles)] = tiles
    lane = np.arange(slot, dtype=np.int64)
    index = pixel[:, :, None] * samples + lane
    valid = (pixel[:, :, None] >= 0) & (lane < samples)
    index[~valid] = 0
    return index.astype(np.uint32).ravel(), valid.ravel()


def _chunks(spp: int, n_pixels: int, tile: int) -> list[int]:
    """Samples per pixel of each trace kernel: a tile's slots fit a work block, and a bounded
    lane count."""
    room = max(
        1, min(MAX_SLOT_LANES, MAX_TILE_LANES // (tile * tile), _MAX_SAMPLES_PER_CHUNK // n_pixels)
    )
    cap = 1 << (room.bit_length() - 1)
    full, rest = divmod(spp, cap)
    return [cap] * full + ([rest] if rest else [])


def splat_pass(renderer, spp: int, seed: int):
    """``spp`` samples in every pixel splatted through the film's filter, bit-reproducibly.

    Parameters
    ----------
    renderer : MitsubaRenderer
        Supplies the film, the sampling integrator (with the feature AOVs once enabled), the
        independent sampler and the per-sample tracing (``_trace``).
    spp : int
        Samples per pixel, >= 1 (any count).
    seed : int
        32-bit base seed of the pass; each trace kernel after the first derives its own.

    Returns
    -------
    PassSums
        The film's raw sums, as :meth:`MitsubaRenderer.render_pass` returns them.
    """
    mi, dr = _mi(), _dr()
    film = renderer._film
    film.prepare(renderer._sampling_integrator().aov_names())
    rfilter = film.rfilter()
    # With sample_border, Mitsuba also samples a ring of border_size pixels around the frame,
    # whose splats reach into it.
    border = int(rfilter.border_size()) if film.sample_border() else 0
    grid_w, grid_h = renderer.width + 2 * border, renderer.height + 2 * border
    n_grid = grid_w * grid_h
    tile = tile_px(float(rfilter.radius()))
    classes = tile_classes(grid_w, grid_h, tile)
    alpha = bool(mi.has_flag(film.flags(), mi.FilmFlags.Alpha))
    offset = mi.ScalarVector2f(film.crop_offset())
    sampler = renderer._sampler()
    if renderer.variant.startswith("scalar"):
        _splat_scalar(renderer, sampler, n_grid, spp, seed, border, alpha, offset)
        return renderer._raw_sums()
    with dr.suspend_grad():
        for i, samples in enumerate(_chunks(spp, n_grid, tile)):
            chunk_seed = seed if i == 0 else seed_u32(seed, i)
            stored = _trace_chunk(
                renderer, sampler, n_grid, samples, spp, chunk_seed, border, alpha
            )
            n_colour = 3 + alpha
            for tiles in classes:
                index, valid = tile_lanes(tiles, samples, dr.thread_count())
                lanes = mi.UInt32(aligned(index))
                active = mi.Bool(aligned(valid))
                got = [dr.gather(mi.Float, ch, lanes, active) for ch in stored]
                pos = mi.Point2f(got[0], got[1]) + offset
                values = got[2 : 2 + n_colour] + [mi.Float(1.0)] + got[2 + n_colour :]
                # A fresh block per class: on a small target Dr.Jit's LLVM scatter-add keeps one
                # copy of it per thread (ReduceMode.Expand) and sums the copies afterwards, so
                # adds into a block that already holds values would start from the old value
                # or from 0 depending on which thread ran them. From 0 in every copy, and one
                # thread per pixel, the copies sum exactly.
                block = film.create_block()
                block.put(pos, values, active)
                # One kernel per class: inside one kernel, neighbouring tiles' adds would race.
                dr.eval(block.tensor())
                film.put_block(block)  # an elementwise add, in class order
            del stored
    return renderer._raw_sums()


def _trace_chunk(renderer, sampler, n_grid, samples, spp, seed, border, alpha) -> list:
    """Trace ``samples`` samples of every pixel of the sample grid; return their stored values.

    Lane ``pixel * samples + k`` holds sample ``k`` of grid pixel ``pixel``: x, y (film position
    relative to the crop window), R, G, B, [A], then the integrator's AOVs.
    """
    mi, dr = _mi(), _dr()
    n = n_grid * samples
    n_lanes = max(n, MIN_LANES)
    # Opaque seed, counts and spp: one compiled kernel for every pass and chunk.
    sampler.seed(dr.opaque(mi.UInt32, seed), n_lanes)
    lane = dr.arange(mi.UInt32, n_lanes)
    active = lane < dr.opaque(mi.UInt32, n)
    pixel = lane // dr.opaque(mi.UInt32, samples)
    rgb, pos, aovs, valid_alpha = renderer._trace(
        sampler, pixel, dr.opaque(mi.Float, spp), active, border=border
    )
    stored = [pos.x, pos.y, rgb.x, rgb.y, rgb.z] + ([valid_alpha] if alpha else []) + list(aovs)
    stored = [mi.Float(v) for v in stored]
    dr.eval(stored)
    # Drop the sampler's references to this chunk's graph.
    sampler.seed(0, 1)
    return stored


def _splat_scalar(renderer, sampler, n_grid, spp, seed, border, alpha, offset) -> None:
    """Scalar variants: one sample at a time from one random stream, in a fixed order."""
    film = renderer._film
    block = film.create_block()
    sampler.seed(seed, 1)
    for pixel in range(n_grid):
        for _ in range(spp):
            rgb, pos, aovs, valid_alpha = renderer._trace(
                sampler, pixel, float(spp), True, border=border
            )
            values = [rgb[0], rgb[1], rgb[2]] + ([valid_alpha] if alpha else [])
            block.put(pos + offset, values + [1.0] + [float(v) for v in aovs])
    film.put_block(block)
