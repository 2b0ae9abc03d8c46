"""What every model of [Rushmeier1995] shares: an image's features, a model's registry entry,
the normalised DFT and the paper's two distances.

Each model is a per-pixel *response* (the paper's transform of the luminance ``L``: ``L``,
``L / L_m``, ``(L / L_m)^(1/3)`` or Daly's ``b(L)``), *features* of the response (its pixels, or
its CSF-weighted spectrum ``g``) and a *distance* between two images' features. The models
themselves are :mod:`metric_core.table1`, :mod:`~metric_core.model1`, :mod:`~metric_core.model2`
and :mod:`~metric_core.model3`; :mod:`metric_core.metrics` holds their registry.

Normalisation (stated once, used everywhere)
--------------------------------------------
The spectral metrics use the forward-normalised DFT, ``F_k = (1/N) sum_x x e^(-2 pi i k.x / n)``,
and sum over all N bins of the full spectrum: ``M = sum_k (g_X,k - g_Y,k)^2``. This equals
eq. (2) of [Rushmeier1995], ``(1/N) sum_k (...)^2``, computed with the unitary DFT; by Parseval,
for a flat CSF it is the pixel MSE. A bin's coefficient is then the amplitude of that sinusoid
whatever the resolution, and bins sit every ``1 / width_deg`` cycles/deg, so at a fixed viewing
angle the same content scores the same at any resolution. ``scipy.fft.rfft2`` keeps half the
spectrum; each kept column is weighted by its multiplicity
(:func:`metric_core.geometry.half_spectrum_weights`), folded into the stored features as
``sqrt(weight)`` so that a distance is one squared norm.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.fft

from ._validation import check_positive, check_positive_mean
from .boundary import get_boundary
from .csf import get_csf
from .geometry import ViewingGeometry, half_spectrum_weights, rfft_frequencies

#: Threads for the FFT; the metric runs between render passes, so it may use every core.
FFT_WORKERS = os.cpu_count() or 1


@dataclass(frozen=True, eq=False)
class Prepared:
    """The features of one image under one metric, computed once and reusable.

    Attributes
    ----------
    model : str
        The metric that made these features.
    shape : tuple of int
        (H, W) of the image.
    geometry : ViewingGeometry
        The viewing geometry used for the frequency axis.
    options : tuple
        The metric options used (adaptation luminance, boundary, CSF name), as sorted key/value
        pairs.
    pixels : ndarray or None
        Pixel-domain values (the MSE, NORM and CUBE ROOT stages).
    spectrum : ndarray or None
        CSF-weighted forward rFFT of the transformed image, complex64, columns scaled by the
        square root of their half-spectrum multiplicity.
    magnitude : ndarray or None
        ``abs(spectrum)``, float32 (Model 2: ``log1p`` of the magnitude density).
    energy : float
        ``sum_k |g_k|^2`` over the full spectrum (pixel stages: ``mean(x^2)``): the image's own
        perceptual energy, the denominator of the relative error.
    transformed : ndarray or None
        The image after the model's per-pixel nonlinearity, before the FFT (spectral models),
        for error maps with a non-periodic boundary.
    spectrum_shape : tuple of int
        (H, W) of the array the FFT saw: ``shape``, or twice it with ``boundary="mirror"``.
    """

    model: str
    shape: tuple
    geometry: ViewingGeometry
    options: tuple
    pixels: np.ndarray | None = field(default=None, repr=False)
    spectrum: np.ndarray | None = field(default=None, repr=False)
    magnitude: np.ndarray | None = field(default=None, repr=False)
    energy: float = 0.0
    transformed: np.ndarray | None = field(default=None, repr=False)

    @property
    def spectrum_shape(self) -> tuple:
        return get_boundary(dict(self.options)["boundary"]).spectrum_shape(self.shape)


#: ``features(model_name, response, geometry, csf_name, adaptation_cd_m2, options) -> Prepared``:
#: an image's features from its per-pixel response (H x W float32).
Features = Callable[[str, np.ndarray, ViewingGeometry, "str | None", float, tuple], Prepared]


@dataclass(frozen=True)
class Metric:
    """A registered metric and its metadata.

    Attributes
    ----------
    name : str
    description : str
    reproduces : str
        What in the paper it reproduces.
    input_domain : str
        What the luminance input means to it.
    divides_by_mean : bool
        Whether each image is normalised by its own mean (so a black image is refused).
    spectral : bool
        Whether its features are the (CSF-weighted) spectrum itself, linear in the transformed
        image, so the difference of two spectra is a linear error estimate (and an error map).
    uses_csf : bool
        Whether a CSF weights its spectrum, so ``csf=`` may override ``default_csf``. Model 2
        uses one but is not ``spectral``: it logs the filtered magnitudes.
    default_csf : str or None
    response : callable
        The paper's per-pixel transform of the luminance, ``L -> response`` (H x W float32).
    features : callable
        The features of a response (:data:`Features`): its pixels, or its CSF-weighted spectrum.
    distance : callable
        ``distance(a, b) -> float`` between two images' features.
    """

    name: str
    description: str
    reproduces: str
    input_domain: str
    divides_by_mean: bool
    spectral: bool
    uses_csf: bool
    default_csf: str | None
    response: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    features: Features = field(repr=False)
    distance: Callable[[Prepared, Prepared], float] = field(repr=False)

    def prepare(
        self,
        lum_cd_m2: np.ndarray,
        geometry: ViewingGeometry,
        *,
        csf: str | None = None,
        adaptation_cd_m2: float = 50.0,
        boundary: str = "periodic",
        name: str = "image",
    ) -> Prepared:
        """Features of a checked, float32 H x W luminance image (cd/m^2)."""
        boundary_name = get_boundary(boundary).name
        csf_name = None
        if self.uses_csf:
            csf_name = get_csf(csf).name if csf is not None else self.default_csf
        elif csf is not None:
            raise ValueError(f"model '{self.name}' has no CSF; drop csf={csf!r}")
        adaptation = check_positive(adaptation_cd_m2, name="adaptation_cd_m2")
        if self.divides_by_mean:
            check_positive_mean(lum_cd_m2, name=name, model=self.name)
        options = (("adaptation_cd_m2", adaptation), ("boundary", boundary_name), ("csf", csf_name))
        return self.features(
            self.name, self.response(lum_cd_m2), geometry, csf_name, adaptation, options
        )

    def compare(self, a: Prepared, b: Prepared) -> float:
        """Distance between two images prepared by this metric (same shape and geometry)."""
        check_compatible(self, a, b)
        return float(self.distance(a, b))


def check_prepared(a, b, *, names=("a", "b")) -> None:
    """Both are :class:`Prepared` (made by ``prepare``); else a TypeError naming the argument
    (``names``) and the fix."""
    for name, value in zip(names, (a, b)):
        if not isinstance(value, Prepared):
            raise TypeError(
                f"{name} is a {type(value).__name__}, not a prepared image: pass "
                f"metric_core.prepare(image, ...) results, or compare arrays with "
                f"metric_core.distance(reference, test, ...)"
            )


def check_compatible(metric: Metric, a: Prepared, b: Prepared) -> None:
    """Refuse two prepared images that ``metric`` cannot compare, saying how to prepare them."""
    check_prepared(a, b)
    if a.model != metric.name or b.model != metric.name:
        raise ValueError(
            f"prepared images come from models '{a.model}' and '{b.model}', not "
            f"'{metric.name}': prepare both with the same model"
        )
    if a.shape != b.shape:
        raise ValueError(f"images differ in shape: {a.shape} vs {b.shape}; resample one first")
    ba, bb = dict(a.options)["boundary"], dict(b.options)["boundary"]
    if ba != bb:
        raise ValueError(
            f"prepared images use different boundaries ('{ba}' and '{bb}'): "
            f"prepare both with the same boundary"
        )
    if a.geometry != b.geometry or a.options != b.options:
        raise ValueError(
            "prepared images use different viewing geometry or options: prepare "
            "both with the same fov_deg/ppd, CSF and adaptation_cd_m2"
        )


# --- the spectrum ------------------------------------------------------------------------------


def forward_rfft(values: np.ndarray) -> np.ndarray:
    """The forward-normalised real DFT of the module docstring."""
    return scipy.fft.rfft2(values, norm="forward", workers=FFT_WORKERS)


@lru_cache(maxsize=32)
def csf_weights(
    shape: tuple, ppd: float, csf_name: str | None, adaptation_cd_m2: float
) -> np.ndarray:
    """The CSF ``A(r)`` on the rFFT grid times sqrt(column multiplicity), float32, read-only."""
    sqrt_w = np.sqrt(half_spectrum_weights(shape[1]))
    if csf_name is None:
        grid = np.broadcast_to(sqrt_w, (shape[0], sqrt_w.size)).astype(np.float32)
    else:
        f_cpd, theta = rfft_frequencies(shape, ppd)
        image_deg = float(np.sqrt(shape[0] * shape[1])) / ppd
        grid = get_csf(csf_name).evaluate(f_cpd, theta, image_deg, adaptation_cd_m2) * sqrt_w
        grid = grid.astype(np.float32)
    grid.setflags(write=False)
    return grid


def fft_input(response: np.ndarray, options: tuple) -> np.ndarray:
    """The array the FFT sees: the response extended as the options' boundary says."""
    return get_boundary(dict(options)["boundary"]).extend(response)


def spectral_features(
    model: str,
    response: np.ndarray,
    geometry: ViewingGeometry,
    csf_name: str | None,
    adaptation_cd_m2: float,
    options: tuple,
) -> Prepared:
    """``g = A(r) |F[response]|``: the CSF-weighted spectrum of eq. (2) of [Rushmeier1995]."""
    extended = fft_input(response, options)
    spectrum = forward_rfft(extended)
    spectrum *= csf_weights(extended.shape, geometry.ppd, csf_name, adaptation_cd_m2)
    magnitude = np.abs(spectrum)
    flat = magnitude.ravel()
    return Prepared(
        model,
        response.shape,
        geometry,
        options,
        spectrum=spectrum,
        magnitude=magnitude,
        energy=float(np.dot(flat, flat)),
        transformed=response,
    )


def pixel_features(
    model: str,
    response: np.ndarray,
    geometry: ViewingGeometry,
    csf_name: str | None,
    adaptation_cd_m2: float,
    options: tuple,
) -> Prepared:
    """The response itself, pixel by pixel (Table 1's first stages; no CSF, no spectrum)."""
    flat = response.ravel()
    return Prepared(
        model,
        response.shape,
        geometry,
        options,
        pixels=response,
        energy=float(np.dot(flat, flat)) / flat.size,
    )


# --- the distances -----------------------------------------------------------------------------


def _squared_norm(a: np.ndarray, b: np.ndarray) -> float:
    d = (a - b).ravel()
    return float(np.dot(d, d))


def pixel_mse(a: Prepared, b: Prepared) -> float:
    """The mean squared difference of two responses, pixel by pixel (Table 1's MSE rows)."""
    return _squared_norm(a.pixels, b.pixels) / a.pixels.size


def magnitude_distance(a: Prepared, b: Prepared) -> float:
    """``M = sum_k (g_X,k - g_Y,k)^2`` on the spectral magnitudes: eq. (2) of [Rushmeier1995]."""
    return _squared_norm(a.magnitude, b.magnitude)
