"""Resolution independence of the spectral models on the room, per FFT boundary.

:func:`resolution_study` compares each spectral model's distance between image pairs at full
resolution and at half (the same 35 deg), under every :data:`metric_core.BOUNDARIES`.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

import metric_core as mc
from benchmarks.paper_findings import MODELS, SETUPS, VIEWS, metric_kwargs

#: The pairs of the resolution study: (label, first image, second image) per view.
RESOLUTION_PAIRS = (
    ("M;S", "measured", "simulated"),
    ("M;F", "measured", "flat"),
    ("M;W", "measured", "warped"),
    ("M;VB", "measured", "very_bad"),
    ("M;B", "measured", "bad"),
)


def _half_resolution(image: np.ndarray) -> np.ndarray:
    """2 x 2 box average: the same content (the same 35 deg) in half the pixels."""
    h, w = image.shape[0] // 2 * 2, image.shape[1] // 2 * 2
    x = image[:h, :w]
    return (0.25 * (x[0::2, 0::2] + x[1::2, 0::2] + x[0::2, 1::2] + x[1::2, 1::2])).astype(
        np.float32
    )


def _double_resolution(image: np.ndarray) -> np.ndarray:
    """Cubic-spline 2 x upsampling: the same content in twice the pixels, nothing added above
    the half-resolution Nyquist (clipped at 0: the spline overshoots at the sharpest edges)."""
    import scipy.ndimage

    factors = (2, 2) + (1,) * (image.ndim - 2)
    up = scipy.ndimage.zoom(image, factors, order=3, mode="grid-mirror", grid_mode=True)
    return np.maximum(up, 0.0).astype(np.float32)


#: The resolution studies: how the pair at the lower resolution is made from the full one, and
#: which pair it is compared with.
RESOLUTION_STUDIES = {
    "box": "full-resolution render vs its 2 x 2 box average (the lower resolution drops the "
    "content above its Nyquist)",
    "band_limited": "the 2 x 2 box average vs its cubic-spline 2 x upsampling (the same "
    "band-limited content at both resolutions)",
}


def resolution_study(images: dict) -> dict:
    """Each spectral model's distance at half the resolution over at full, per boundary.

    The modelling experiment's images are smooth (high spp, denoised); the room's frame does not
    wrap (its left and right edges differ). For every pair of :data:`RESOLUTION_PAIRS` in every
    view, and the Table 4 pairs (SDL; SWW) and (MDL; MWW), ``d(half) / d(full)`` under each
    :data:`metric_core.BOUNDARIES`, in both :data:`RESOLUTION_STUDIES`; 1 is
    resolution-independent. Only the band-limited study holds the content fixed; the box study
    also shows what the lower resolution cannot represent.
    """
    pairs = []
    for setup in SETUPS:
        for view in VIEWS:
            im = images[setup][view]
            for label, x, y in RESOLUTION_PAIRS:
                if x in im and y in im:
                    pairs.append((f"{setup}/{view} {label}", im[x], im[y]))
    for view in VIEWS:
        for kind, tag in (("simulated", "SDL;SWW"), ("measured", "MDL;MWW")):
            pairs.append(
                (
                    f"{view} {tag}",
                    images["downlights"][view][kind],
                    images["wall_washers"][view][kind],
                )
            )
    half = [(_half_resolution(a), _half_resolution(b)) for _, a, b in pairs]
    full = {
        "box": [(a, b) for _, a, b in pairs],
        "band_limited": [(_double_resolution(a), _double_resolution(b)) for a, b in half],
    }
    out: dict = {
        "pairs": [p[0] for p in pairs],
        "full_px": list(pairs[0][1].shape[:2]),
        "half_px": list(half[0][0].shape[:2]),
        "studies": {},
    }
    for study, full_pairs in full.items():
        res = out["studies"][study] = {
            "description": RESOLUTION_STUDIES[study],
            "ratios": {},
            "summary": {},
        }
        for model in ("fft", *MODELS):
            res["ratios"][model], res["summary"][model] = {}, {}
            for boundary in mc.BOUNDARIES:
                kw = metric_kwargs(boundary)
                r = [
                    mc.distance(a2, b2, model=model, **kw) / mc.distance(a, b, model=model, **kw)
                    for (a, b), (a2, b2) in zip(full_pairs, half)
                ]
                dev = np.abs(np.log(r))
                res["ratios"][model][boundary] = r
                res["summary"][model][boundary] = {
                    "median_abs_change": float(np.expm1(np.median(dev))),
                    "max_abs_change": float(np.expm1(np.max(dev))),
                    "median_ratio": float(np.median(r)),
                }
    return out
