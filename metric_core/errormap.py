"""Where the error is: a per-pixel map of visible difference, and its pooling per region.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from ._features import FFT_WORKERS, Prepared, check_prepared, csf_weights
from ._validation import as_float_image, check_same_shape, lookup
from .boundary import mirror_extend
from .geometry import half_spectrum_weights
from .metrics import get_model, prepare

BOUNDARIES = ("mirror", "periodic")


def error_map_prepared(a: Prepared, b: Prepared, *, boundary: str = "mirror") -> np.ndarray:
    """Per-pixel energy of the CSF-filtered difference of two prepared images, float32 H x W.

    The CSF weighting is linear, so filtering the *difference* of the two transformed images
    (cube root for Model 1, Daly's amplitude nonlinearity for Model 3) with the CSF gives the
    visible difference in image space; its square is the map. Model 2 has no linear filter: its
    map is that of the normalised images (the NORM stage). Pixel-domain stages give the squared
    pixel difference.

    Parameters
    ----------
    boundary : str
        ``"mirror"`` (default): the difference is extended by mirror images of itself to 2H x 2W
        before filtering, so the periodic FFT sees no jump where the frame wraps and the borders
        show no false error. ``"periodic"``: the frame wraps as the metric's own FFT does; the
        map's mean then equals :func:`metric_core.difference_energy` exactly (Parseval). With
        ``"mirror"`` it agrees to within the edge effects.
    """
    check_prepared(a, b)
    boundary = lookup(boundary, {name: name for name in BOUNDARIES}, "boundary")
    metric = get_model(a.model)
    metric.compare(a, b)  # the shared compatibility check
    if a.pixels is not None:
        return np.square(a.pixels - b.pixels)
    if not metric.spectral:  # a CSF but no linear filter (Model 2): the normalised images
        return np.square(a.transformed - b.transformed)
    if boundary == "periodic":
        if dict(a.options)["boundary"] != "periodic":
            raise ValueError(
                f"a periodic map needs images prepared with boundary='periodic', "
                f"not {dict(a.options)['boundary']!r}: prepare them again or use "
                f"boundary='mirror'"
            )
        diff = (a.spectrum - b.spectrum) / np.sqrt(half_spectrum_weights(a.shape[1]))
        image = scipy.fft.irfft2(diff, s=a.shape, norm="forward", workers=FFT_WORKERS)
        return np.square(image).astype(np.float32)
    h, w = a.shape
    d = a.transformed - b.transformed
    extended = mirror_extend(d)
    csf_name = dict(a.options)["csf"]
    grid = csf_weights(
        (2 * h, 2 * w), a.geometry.ppd, csf_name, dict(a.options)["adaptation_cd_m2"]
    )
    grid = grid / np.sqrt(half_spectrum_weights(2 * w))
    spectrum = scipy.fft.rfft2(extended, norm="forward", workers=FFT_WORKERS)
    spectrum *= grid
    filtered = scipy.fft.irfft2(spectrum, s=extended.shape, norm="forward", workers=FFT_WORKERS)
    return np.square(filtered[:h, :w]).astype(np.float32)


def relative_tile_error(
    a: Prepared, b: Prepared, *, tile_px: int, boundary: str = "mirror"
) -> np.ndarray:
    """Each tile's visible error in the unit of the threshold: ``sqrt(tile mean / E(a))``.

    ``E(a)`` is the whole frame's perceptual energy (:attr:`Prepared.energy`), so the root mean
    square over tiles of the squared values is the whole-frame relative error, and a frame whose
    tiles are all below a threshold is below it as a whole.
    """
    check_prepared(a, b)
    if not a.energy > 0:
        raise ValueError(
            "the image has no perceptual energy (it is black under this model); "
            "check the exposure or luminance_scale"
        )
    pooled = pool_tiles(error_map_prepared(a, b, boundary=boundary), tile_px=tile_px)
    return np.sqrt(pooled / a.energy)


def error_map(
    reference,
    test,
    *,
    model: str = "model3",
    fov_deg=None,
    ppd=None,
    luminance_scale: float = 1.0,
    csf: str | None = None,
    boundary: str = "mirror",
) -> np.ndarray:
    """Per-pixel visible-difference energy between two images (see :func:`error_map_prepared`)."""
    reference = as_float_image(reference, name="reference")
    test = as_float_image(test, name="test")
    check_same_shape(reference, test)
    kwargs = dict(model=model, fov_deg=fov_deg, ppd=ppd, luminance_scale=luminance_scale, csf=csf)
    return error_map_prepared(
        prepare(reference, name="reference", **kwargs),
        prepare(test, name="test", **kwargs),
        boundary=boundary,
    )


def pool_tiles(values: np.ndarray, *, tile_px: int) -> np.ndarray:
    """Mean of ``values`` over square tiles of ``tile_px``; edge tiles average what they hold.

    A tile larger than the map is one region (the whole map's mean): the sums are taken over
    the pixels there are, never over a padded ``tile_px``-square buffer.
    """
    if isinstance(tile_px, bool) or not isinstance(tile_px, (int, np.integer)) or tile_px < 1:
        raise ValueError(f"tile_px must be a positive integer, got {tile_px!r}")
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"pool_tiles takes a 2-D map, got shape {values.shape}")
    h, w = values.shape
    rows = np.arange(0, h, tile_px)
    cols = np.arange(0, w, tile_px)
    sums = np.add.reduceat(np.add.reduceat(values, rows, axis=0), cols, axis=1)
    counts = np.outer(np.minimum(rows + tile_px, h) - rows, np.minimum(cols + tile_px, w) - cols)
    return sums / counts
