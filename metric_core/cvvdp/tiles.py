"""The JOD of each square region of an image: ColorVideoVDP's pooling, region by region.

ColorVideoVDP pools a band's masked differences ``D`` over the pixels as a mean of ``D^beta``
(the per-band ``Q[c, b]``), then across bands and channels, and maps the pooled ``Q`` to JOD
([Mantiuk2024, Sect. 3]). Pooling the same ``D`` over the coefficients of one region only gives
the JOD that region would score judged alone, with the masking, CSF and contrast of the whole
image: what the region-adaptive loop needs to stop a region when its own JOD reaches the target.

A coefficient of band ``k`` (``2^k`` pixels apart) belongs to every region its footprint
``[i 2^k, (i + 1) 2^k)`` overlaps, so coarse bands, whose coefficients are larger than a region,
count in each region they cover.
"""

from __future__ import annotations

import numpy as np

from . import pooling
from .masking import safe_power
from .parameters import POWER_EPSILON, Parameters


def tile_grid(height_px: int, width_px: int, tile_px: int) -> tuple[int, int]:
    """Regions down and across an image (the last ones may be smaller)."""
    return -(-height_px // tile_px), -(-width_px // tile_px)


def _ranges(n_coefficients: int, n_tiles: int, step_px: int, tile_px: int) -> tuple:
    """Per region along one axis, the coefficients ``[lo, hi)`` whose footprints overlap it."""
    t = np.arange(n_tiles)
    lo = np.minimum((t * tile_px) // step_px, n_coefficients - 1)
    hi = np.minimum(-(-((t + 1) * tile_px) // step_px), n_coefficients)
    return lo, np.maximum(hi, lo + 1)


def tile_means(
    d: np.ndarray, beta: float, *, step_px: int, tile_px: int, grid: tuple[int, int]
) -> np.ndarray:
    """Mean of ``D^beta`` per channel and region, C x rows x cols (float64).

    ``d`` is one band's C x h x w masked difference, its coefficients ``step_px`` pixels apart.
    """
    powered = safe_power(np.asarray(d, np.float32), beta)
    r0, r1 = _ranges(powered.shape[1], grid[0], step_px, tile_px)
    c0, c1 = _ranges(powered.shape[2], grid[1], step_px, tile_px)
    count = (r1 - r0)[:, None] * (c1 - c0)[None, :]
    if _partition(r0, r1, powered.shape[1]) and _partition(c0, c1, powered.shape[2]):
        # The fine bands (coefficients no wider than a region): every coefficient in exactly
        # one region, so block sums in one pass (float64 accumulation), no summed-area table.
        rows = np.add.reduceat(powered, r0, axis=1, dtype=np.float64)
        return np.add.reduceat(rows, c0, axis=2) / count
    # Coarse bands overlap several regions: a summed-area table, each sum from four corners.
    s = np.zeros((powered.shape[0], powered.shape[1] + 1, powered.shape[2] + 1))
    s[:, 1:, 1:] = powered.astype(np.float64).cumsum(axis=1).cumsum(axis=2)
    total = s[:, r1][:, :, c1] - s[:, r0][:, :, c1] - s[:, r1][:, :, c0] + s[:, r0][:, :, c0]
    return total / count


def _partition(lo: np.ndarray, hi: np.ndarray, n: int) -> bool:
    """Whether the ranges ``[lo, hi)`` cover ``0 .. n`` once, in order, without overlap."""
    return bool(lo[0] == 0 and hi[-1] == n and np.array_equal(hi[:-1], lo[1:]))


def tile_q(means: np.ndarray, beta: float) -> np.ndarray:
    """``Q`` per region from the means of :func:`tile_means` (pixel pooling's last step)."""
    eps = float(np.float32(POWER_EPSILON))
    return (means + eps) ** (1.0 / beta) - eps ** (1.0 / beta)


def pool_tiles(q_tiles: np.ndarray, params: Parameters) -> np.ndarray:
    """The pooled ``Q`` of each region from its C x B per-band table (``... x C x B``)."""
    c, b = q_tiles.shape[-2:]
    w = pooling.band_weights(c, b, params)
    q_channel = pooling.norm(q_tiles * w, params.beta_sch, axis=-1)
    return pooling.norm(q_channel, params.beta_tch, axis=-1) * params.image_int


def tile_jods(
    band_differences: list, params: Parameters, *, height_px: int, width_px: int, tile_px: int
) -> np.ndarray:
    """Each region's JOD, rows x cols, from every band's masked difference (finest first, the
    base band last), as :meth:`metric_core.JodModel.score` computes them."""
    if not (isinstance(tile_px, int) and tile_px >= 1):
        raise ValueError(f"tile_px must be a positive whole number of pixels, got {tile_px!r}")
    grid = tile_grid(height_px, width_px, tile_px)
    q = np.empty(grid + (len(band_differences[0]), len(band_differences)))
    for k, d in enumerate(band_differences):
        # Band k is the pyramid's level k: its coefficients are 2^k pixels apart.
        means = tile_means(d, params.beta, step_px=2**k, tile_px=tile_px, grid=grid)
        q[..., k] = np.moveaxis(tile_q(means, params.beta), 0, -1)
    return pooling.jod_from_q(pool_tiles(q, params), params)
