"""The test protocol of [Rushmeier1995] (Sect. 3): random and flat images, and distance ratios.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ._validation import as_float_image, check_positive
from .metrics import distance

#: Ratio names of Tables 1–3 and the image each puts over the good simulation S.
RATIO_IMAGES = {"R/S": "random", "F/S": "flat", "W/S": "warped", "VB/S": "very_bad", "B/S": "bad"}


def random_image(measured, *, seed: int) -> np.ndarray:
    """Pixels drawn at random with the measured image's mean and standard deviation.

    The paper's "random image" (Sect. 3.1). Drawn from a gamma distribution, which has exactly
    that mean and variance and is never negative (a normal draw would need clipping, which moves
    the mean). Per channel for RGB input; seeded so tables are reproducible.
    """
    image = as_float_image(measured, name="measured")
    rng = np.random.default_rng(seed)
    channels = image[..., None] if image.ndim == 2 else image
    out = np.empty_like(channels)
    for c in range(channels.shape[2]):
        mean = float(channels[..., c].mean(dtype=np.float64))
        std = float(channels[..., c].std(dtype=np.float64))
        if mean <= 0 or std == 0:
            out[..., c] = mean
            continue
        shape = (mean / std) ** 2
        out[..., c] = rng.gamma(shape, std**2 / mean, size=channels.shape[:2])
    return out[..., 0] if image.ndim == 2 else out


def flat_image(albedo, *, ambient: float) -> np.ndarray:
    """The paper's "flat image": the scene under uniform ambient light, ``albedo * ambient``.

    Parameters
    ----------
    albedo : array_like
        Reflectance per pixel (e.g. Mitsuba's ``albedo`` AOV), H x W or H x W x 3.
    ambient : float
        The ambient constant, luminance units per unit albedo. Most models normalise by the mean,
        so only Model 3 depends on it; choose it to match the measured image's mean.
    """
    image = as_float_image(albedo, name="albedo")
    return image * np.float32(check_positive(ambient, name="ambient"))


def ratios(images: Mapping[str, np.ndarray], *, model: str, **metric_kwargs) -> dict[str, float]:
    """R/S, F/S, W/S, VB/S and B/S for whichever of those images are given.

    Parameters
    ----------
    images : mapping
        Must hold ``"measured"`` and ``"simulated"`` (the good simulation S); may hold
        ``"random"``, ``"flat"``, ``"warped"``, ``"very_bad"`` and ``"bad"``.
    model : str
        The metric; ``metric_kwargs`` go to :func:`metric_core.distance`.

    Returns
    -------
    dict
        Ratio name -> ``M(measured; X) / M(measured; simulated)``.
    """
    missing = [k for k in ("measured", "simulated") if k not in images]
    if missing:
        raise ValueError(f"ratios need the images {missing}: pass them in the mapping")
    unknown = set(images) - {"measured", "simulated", *RATIO_IMAGES.values()}
    if unknown:
        raise ValueError(
            f"unknown image names {sorted(unknown)} (valid: measured, simulated, "
            f"{', '.join(RATIO_IMAGES.values())})"
        )
    measured = images["measured"]
    s = distance(measured, images["simulated"], model=model, **metric_kwargs)
    if s == 0:
        raise ValueError(
            "the simulation equals the measured image under this model, so every "
            "ratio divides by zero: pass a simulation that differs from it"
        )
    return {
        ratio: distance(measured, images[name], model=model, **metric_kwargs) / s
        for ratio, name in RATIO_IMAGES.items()
        if name in images
    }
