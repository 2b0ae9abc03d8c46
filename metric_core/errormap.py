"""Where the error is: a per-pixel map of visible difference, and its pooling per region."""

from __future__ import annotations

import numpy as np
import scipy.fft

from ._validation import as_float_image, check_same_shape
from .geometry import half_spectrum_weights
from .metrics import FFT_WORKERS, Prepared, get_model, prepare


def error_map_prepared(a: Prepared, b: Prepared) -> np.ndarray:
    """Per-pixel energy of the CSF-filtered difference of two prepared images, float32 H x W.

    The CSF weighting is linear, so the inverse FFT of the CSF-weighted difference spectrum is
    the visible difference in image space; its square, averaged over the frame, equals
    :func:`metric_core.difference_energy` (Parseval). The FFT is periodic: the frame wraps, so a
    difference at one border leaks a little into the opposite one. Pixel-domain stages give the
    squared pixel difference.
    """
    metric = get_model(a.model)
    metric.compare(a, b)  # the shared compatibility check
    if a.pixels is not None:
        return np.square(a.pixels - b.pixels)
    diff = a.spectrum - b.spectrum
    if metric.name != "model2":
        diff = diff / np.sqrt(half_spectrum_weights(a.shape[1]))
    image = scipy.fft.irfft2(diff, s=a.shape, norm="forward", workers=FFT_WORKERS)
    return np.square(image).astype(np.float32)


def error_map(reference, test, *, model: str = "model3", fov_deg=None, ppd=None,
              luminance_scale: float = 1.0, csf: str | None = None) -> np.ndarray:
    """Per-pixel visible-difference energy between two images (see :func:`error_map_prepared`)."""
    reference = as_float_image(reference, name="reference")
    test = as_float_image(test, name="test")
    check_same_shape(reference, test)
    kwargs = dict(model=model, fov_deg=fov_deg, ppd=ppd, luminance_scale=luminance_scale, csf=csf)
    return error_map_prepared(prepare(reference, name="reference", **kwargs),
                              prepare(test, name="test", **kwargs))


def pool_tiles(values: np.ndarray, *, tile_px: int) -> np.ndarray:
    """Mean of ``values`` over square tiles of ``tile_px``; edge tiles average what they hold."""
    if int(tile_px) < 1:
        raise ValueError(f"tile_px must be a positive integer, got {tile_px!r}")
    h, w = values.shape
    ty, tx = -(-h // tile_px), -(-w // tile_px)
    padded = np.zeros((ty * tile_px, tx * tile_px), dtype=np.float64)
    padded[:h, :w] = values
    counts = np.zeros_like(padded)
    counts[:h, :w] = 1.0
    shape = (ty, tile_px, tx, tile_px)
    return padded.reshape(shape).sum(axis=(1, 3)) / counts.reshape(shape).sum(axis=(1, 3))
