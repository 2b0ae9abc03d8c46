"""The ``relative`` unit (the paper's): the relative perceptual RMS error of Models 1 and 3 [Rushmeier1995].

The energy of the CSF-filtered difference of two frames over the energy of the CSF-filtered
image, square-rooted (0.05 = 5%); :func:`metric_core.relative_error` for two frames of a run,
then :func:`signal_relative`, so that the estimate is relative to the *signal*, as the true error
against a reference is. The settings' ``model``, ``estimator`` and ``csf`` choose the metric.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

import metric_core
from metric_core.geometry import half_spectrum_weights

from ._base import FrameEstimator, Unit, register_unit


def signal_relative(raw):
    """Turn an error relative to the frame's energy into one relative to the signal's.

    ``raw^2 = D / E(cur)``, and the noisy frame's energy is signal plus noise,
    ``E(cur) = E_signal + D``, so ``D / E_signal = raw^2 / (1 - raw^2)``. This keeps the estimate
    in the unit of :func:`progressive.measure_error`, which divides by the reference's energy,
    instead of saturating near 1 when noise dominates. Scalars or arrays; >= 1 means the frame
    is all noise (infinite relative error).
    """
    raw = np.asarray(raw, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(raw < 1, raw / np.sqrt(np.maximum(1 - raw**2, 0)), np.inf)
    return float(out) if out.ndim == 0 else out


class RelativeEstimator(FrameEstimator):
    """The frame-to-frame change relative to the frame's energy, times ``sqrt(N / k)``, then
    relative to the signal (:func:`signal_relative`) and times the settings' ``calibration``.

    ``kwargs`` are the :func:`metric_core.prepare` arguments (``Settings.metric_kwargs()``).
    """

    #: Above 1 the frame is more noise than signal, and the estimate itself mostly noise.
    noise_ceiling = 1.0

    def __init__(self, settings):
        super().__init__(settings)
        self.kwargs = settings.metric_kwargs()
        self.divides_by_mean = metric_core.get_model(settings.model).divides_by_mean

    def _prepare(self, image):
        return metric_core.prepare(image, **self.kwargs)

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int) -> float | None:
        if current is None or previous is None:
            return None
        correction = math.sqrt(spp_before / pass_spp)
        if current.energy == 0:
            return 0.0 if metric_core.difference_energy(current, previous) == 0 else math.inf
        raw = metric_core.relative_error(current, previous, estimator=self.settings.estimator)
        return self.settings.calibration * signal_relative(raw * correction)

    def tile_estimates(self, current, previous, *, correction=1.0):
        if current is None or previous is None:
            return None
        tile_px = self.settings.tile_px
        if current.energy == 0:
            shape = tuple(-(-n // tile_px) for n in current.shape)
            return np.zeros(shape)
        raw = metric_core.relative_tile_error(current, previous, tile_px=tile_px)
        raw = raw * correction
        # Every region is judged against the whole signal: remove the frame's noise energy from
        # the denominator once, with the pooled estimate (see signal_relative).
        pooled = float(np.sqrt(np.mean(raw**2)))
        return (
            self.settings.calibration
            * raw
            * (
                signal_relative(pooled) / pooled
                if 0 < pooled < 1
                else (1.0 if pooled == 0 else np.inf)
            )
        )


class RelativeEnergy:
    """The energy form of the unit, for the denoised estimators (:mod:`progressive.denoise`;
    ``progressive.denoise.SpectralUnit`` is this class): ``sqrt(D / E(reference))``, ``D`` the
    energy of the CSF-weighted spectrum of the difference of the transformed images (Models 1
    and 3 [Rushmeier1995]; the metric's ``difference_energy``), complex estimator.

    Parameters
    ----------
    **metric_kwargs
        Keyword arguments of :func:`metric_core.prepare` (a ``Settings.metric_kwargs()``).
    """

    def __init__(self, **metric_kwargs):
        self.metric_kwargs = dict(metric_kwargs)
        if not metric_core.get_model(self.metric_kwargs.get("model", "model3")).spectral:
            raise ValueError(
                f"model '{self.metric_kwargs.get('model')}' has no linear "
                "CSF-filtered spectrum: use model1, model3 or fft"
            )

    def prepare(self, image):
        # Undershoot of negative-lobed filters (and of probes) is black to the eye.
        return metric_core.prepare(np.maximum(image, 0.0), **self.metric_kwargs)

    def difference(self, a, b) -> np.ndarray:
        return (a.spectrum - b.spectrum).ravel()

    def difference_image(self, a, b) -> np.ndarray:
        """The visible difference in image space, H x W (periodic, as the metric's own FFT):
        its mean square is :meth:`difference`'s energy (Parseval), so tiles of its products
        split every energy and inner product of the estimators by region."""
        diff = (a.spectrum - b.spectrum) / np.sqrt(half_spectrum_weights(a.shape[1]))
        return scipy.fft.irfft2(diff, s=a.shape, norm="forward")

    def error(self, energy: float, reference) -> float:
        return math.sqrt(max(energy, 0.0) / self._signal(reference))

    def tile_error(self, mean_square: np.ndarray, reference) -> np.ndarray:
        """Per-region errors from the region means of ``difference_image``'s squares."""
        return np.sqrt(np.maximum(mean_square, 0.0) / self._signal(reference))

    @staticmethod
    def _signal(reference) -> float:
        if not reference.energy > 0:
            raise ValueError(
                "the reference frame has no perceptual energy (black under this "
                "model); check the exposure or luminance_scale"
            )
        return reference.energy


class Relative(Unit):
    """The registry entry of ``unit = "relative"``."""

    name = "relative"
    description = (
        "relative perceptual RMS error of the paper's Models 1/3: RMS of the "
        "CSF-filtered error over that of the image (0.05 = 5%)"
    )
    label = "relative perceptual RMS error"

    def title(self, settings) -> str:
        return settings.model

    def estimator(self, settings) -> RelativeEstimator:
        return RelativeEstimator(settings)

    def energy(self, settings) -> RelativeEnergy:
        return RelativeEnergy(**settings.metric_kwargs())

    def measure(self, image, reference, *, settings) -> float:
        """``sqrt(D(image, reference) / E(reference))``, the visible error over the visible
        signal; ``D`` is the energy of the CSF-filtered difference (``estimator = "complex"``)
        or the paper's magnitude distance (``"magnitude"``); ``E`` the reference's perceptual
        energy."""
        kwargs = settings.metric_kwargs()
        current = metric_core.prepare(image, name="image", **kwargs)
        ref = metric_core.prepare(reference, name="reference", **kwargs)
        if current.shape != ref.shape:
            raise ValueError(f"image {current.shape} and reference {ref.shape} differ in size")
        if settings.estimator == "magnitude":
            d = metric_core.compare(current, ref)
        else:
            d = metric_core.difference_energy(current, ref)
        if not ref.energy > 0:
            raise ValueError(
                "the reference has no perceptual energy (it is black under this "
                "model); check its exposure or luminance_scale"
            )
        return float(np.sqrt(d / ref.energy))


register_unit(Relative())
