"""The stages of Table 1 of [Rushmeier1995]: from the raw pixel MSE to the FFT of Model 1.

Table 1 builds Model 1 up one step at a time, each row adding one idea to the one before:

``mse``
    ``(1/N) sum_ij (L_X,ij - L_Y,ij)^2`` on the raw luminance ``L`` (any unit).
``norm``
    The same on ``L / L_m``, each image divided by its own mean luminance ``L_m`` (adaptation).
``cube_root``
    The same on ``(L / L_m)^(1/3)``, the nonlinearity of perception (eq. (1) of
    [MannosSakrison1974] as the paper uses it).
``fft``
    eq. (2) on the FFT magnitudes of ``(L / L_m)^(1/3)``, without a CSF: Model 1
    (:mod:`metric_core.model1`) before its filter.

References
----------
[Rushmeier1995], [MannosSakrison1974] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

from ._features import Metric, magnitude_distance, pixel_features, pixel_mse, spectral_features

#: What the normalised stages' input means.
RELATIVE_LUMINANCE = "relative luminance (each image divided by its own mean)"


def raw_luminance(lum: np.ndarray) -> np.ndarray:
    """``L`` itself: the MSE row's response."""
    return lum


def mean_normalised(lum: np.ndarray) -> np.ndarray:
    """``L / L_m``: each image divided by its own mean luminance."""
    # float64 mean: a float32 running sum over megapixels loses digits.
    return lum * np.float32(1.0 / lum.mean(dtype=np.float64))


def cube_root_response(lum: np.ndarray) -> np.ndarray:
    """``(L / L_m)^(1/3)``: Model 1's response, eq. (1) of [Rushmeier1995]."""
    return np.cbrt(mean_normalised(lum))


MSE = Metric(
    "mse",
    "pixel-by-pixel MSE of raw luminance",
    "Table 1, MSE row",
    "luminance, any unit",
    divides_by_mean=False,
    spectral=False,
    uses_csf=False,
    default_csf=None,
    response=raw_luminance,
    features=pixel_features,
    distance=pixel_mse,
)
NORM = Metric(
    "norm",
    "MSE of L / L_mean",
    "Table 1, NORM row",
    RELATIVE_LUMINANCE,
    divides_by_mean=True,
    spectral=False,
    uses_csf=False,
    default_csf=None,
    response=mean_normalised,
    features=pixel_features,
    distance=pixel_mse,
)
CUBE_ROOT = Metric(
    "cube_root",
    "MSE of (L / L_mean)^(1/3)",
    "Table 1, CUBE ROOT row",
    RELATIVE_LUMINANCE,
    divides_by_mean=True,
    spectral=False,
    uses_csf=False,
    default_csf=None,
    response=cube_root_response,
    features=pixel_features,
    distance=pixel_mse,
)
FFT = Metric(
    "fft",
    "MSE of the FFT magnitudes of (L / L_mean)^(1/3), no CSF",
    "Table 1, FFT row",
    RELATIVE_LUMINANCE,
    divides_by_mean=True,
    spectral=True,
    uses_csf=True,
    default_csf=None,
    response=cube_root_response,
    features=spectral_features,
    distance=magnitude_distance,
)
