"""The ``visibility`` unit (the presets'): RMS visible difference in multiples of the detection
threshold (:mod:`metric_core.visibility`).

The difference of two frames is taken as *contrast* against the adaptation luminance, filtered by
Daly's CSF at that luminance [Daly1993], and pooled over the pixels; 1 = at the threshold of
visibility. It is linear in the difference once the adaptation is fixed, so the ``sqrt(N / k)``
correction of the frame-to-frame change holds as it stands, and it is not relative to the frame's
energy, so no signal correction is needed. Its options (adaptation, pooling) are those of the
quality calibration (:mod:`progressive.quality`), so the loop measures exactly the unit that was
calibrated.

References
----------
[Rushmeier1995], [Daly1993] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import metric_core

from .. import quality as quality_mod
from ._base import FrameEstimator, Unit, register_unit


def visibility_kwargs(settings) -> dict:
    """Keyword arguments for :func:`metric_core.prepare_visibility` under ``settings``: the
    viewing, the luminance scale and the calibrated unit's options (not its pooling)."""
    options = {k: v for k, v in quality_mod.calibration().unit_options if k != "pooling"}
    return dict(luminance_scale=settings.luminance_scale, **options, **settings.view_kwargs())


def pooling() -> str:
    """How the calibrated unit pools the pixels (``rms`` unless the calibration says else)."""
    return dict(quality_mod.calibration().unit_options).get("pooling", "rms")


class VisibilityEstimator(FrameEstimator):
    """The frame-to-frame change as visible contrast, times ``sqrt(N / k)`` and the settings'
    ``calibration``."""

    # Nothing saturates in this unit (it is not relative to the frame), so no estimate is
    # "mostly noise" in the relative unit's sense.
    noise_ceiling = math.inf
    divides_by_mean = True  # a black frame has nothing to judge yet

    def __init__(self, settings):
        super().__init__(settings)
        self.pooling = pooling()
        self.visibility_kwargs = visibility_kwargs(settings)

    def _prepare(self, image):
        return metric_core.prepare_visibility(image, **self.visibility_kwargs)

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int) -> float | None:
        if current is None or previous is None:
            return None
        correction = math.sqrt(spp_before / pass_spp)
        raw = metric_core.visible_error(
            current, previous, pooling=self.pooling, tile_px=self.settings.tile_px
        )
        return self.settings.calibration * raw * correction

    def tile_estimates(self, current, previous, *, correction=1.0):
        if current is None or previous is None:
            return None
        # Linear in the difference: each region's RMS times its own correction.
        return (
            self.settings.calibration
            * correction
            * metric_core.visible_region_error(current, previous, tile_px=self.settings.tile_px)
        )


class VisibilityEnergy:
    """The energy form of the unit, for the denoised estimators (:mod:`progressive.denoise`;
    ``progressive.denoise.VisibilityUnit`` is this class).

    The visible difference of two frames is the CSF-filtered contrast image ``v``
    (:func:`metric_core.visible_contrast`), linear in their difference once the adaptation is
    fixed (the first frame's), so its squared norm adds like a variance and every estimator
    applies. The unit is absolute: an energy becomes ``sqrt(energy / pixels)`` whatever the
    reference.

    Parameters
    ----------
    **visibility_kwargs
        Keyword arguments of :func:`metric_core.prepare_visibility` (a
        ``Settings.visibility_kwargs()``).
    """

    def __init__(self, **visibility_kwargs):
        self.visibility_kwargs = dict(visibility_kwargs)
        self._anchor = None

    def prepare(self, image):
        return metric_core.prepare_visibility(np.maximum(image, 0.0), **self.visibility_kwargs)

    def anchored(self, frame) -> VisibilityEnergy:
        """This unit with every difference taken at ``frame``'s adaptation (and mask).

        :func:`metric_core.visible_contrast` divides by its first frame's adaptation. Left to
        each pair, the estimators' terms would sit at different adaptations: ``Q(y - d)`` at
        the noisy ``y``'s, ``Q(a - b)`` at a half's (noisier still; its local adaptation is a
        6-pixel blur at 60 ppd), the probes' at ``y + b``'s, while the true error is taken at
        the reference's. Noise in a dark region inflates or deflates contrast through its own
        adaptation, so the energies no longer cancel as Stein's identity needs. One adaptation
        for all of them, the denoised frame's (the closest to the reference the run has),
        keeps every term linear in the same difference.
        """
        unit = type(self)(**self.visibility_kwargs)
        unit._anchor = frame
        return unit

    def difference_image(self, a, b) -> np.ndarray:
        """The visible difference ``v`` in threshold units, H x W (float64), at ``a``'s
        adaptation, or at the anchor's (:meth:`anchored`)."""
        if self._anchor is not None:
            a = dataclasses.replace(self._anchor, displayed_cd_m2=a.displayed_cd_m2)
        return metric_core.visible_contrast(a, b).astype(np.float64)

    def difference(self, a, b) -> np.ndarray:
        return self.difference_image(a, b).ravel()

    def error(self, energy: float, reference) -> float:
        return math.sqrt(max(energy, 0.0) / (reference.shape[0] * reference.shape[1]))

    def tile_error(self, mean_square: np.ndarray, reference) -> np.ndarray:
        return np.sqrt(np.maximum(mean_square, 0.0))


class Visibility(Unit):
    """The registry entry of ``unit = "visibility"``."""

    name = "visibility"
    description = (
        "RMS visible difference in multiples of the detection threshold (Daly's CSF "
        "on contrast; 1 = just visible)"
    )
    label = "visible error (multiples of the detection threshold)"

    def title(self, settings) -> str:
        return "visibility (Daly CSF on contrast)"

    def estimator(self, settings) -> VisibilityEstimator:
        return VisibilityEstimator(settings)

    def energy(self, settings) -> VisibilityEnergy:
        return VisibilityEnergy(**visibility_kwargs(settings))

    def measure(self, image, reference, *, settings) -> float:
        """:func:`metric_core.visible_error` at the reference's adaptation, in multiples of the
        detection threshold."""
        kwargs = visibility_kwargs(settings)
        ref = metric_core.prepare_visibility(np.maximum(reference, 0), name="reference", **kwargs)
        current = metric_core.prepare_visibility(np.maximum(image, 0), name="image", **kwargs)
        if current.shape != ref.shape:
            raise ValueError(f"image {current.shape} and reference {ref.shape} differ in size")
        return metric_core.visible_error(ref, current, pooling=pooling(), tile_px=settings.tile_px)


register_unit(Visibility())
