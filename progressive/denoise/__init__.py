"""Denoising, and the visible error of a denoised frame estimated without a reference.

- :class:`Denoiser`, the protocol; :class:`OIDNDenoiser`, Intel Open Image Denoise through
  ``pyoidn``; :func:`get_denoiser` by name.
- :mod:`progressive.denoise._estimators`: estimates of the remaining visible error of a
  *denoised* frame from two independent half-buffers, generic over the error unit (SURE with
  the denoiser as a black box, the difference of two denoised halves, and a bias term), over
  a unit's energy form (:class:`progressive.units.EnergyUnit`; ``SpectralUnit`` and
  ``VisibilityUnit`` here are the relative and visibility units' own).

Nothing here imports Mitsuba: the inputs are numpy images.
"""

from ._denoiser import (
    DENOISERS,
    OIDN_QUALITIES,
    Denoiser,
    DenoiserError,
    DenoiserUnavailable,
    OIDNDenoiser,
    get_denoiser,
)
from ._judge import PLAUSIBLE_GAIN, STOP_MIN_SPP, DenoisedJudge, DenoiseRecord

# The jod unit's denoised judge registers itself with the unit registry on import.
from ._jod import PLAUSIBLE_GAIN_JOD, JodDenoisedJudge  # noqa: E402  (isort: skip)

# The units' energy forms under their names here (the units own them: progressive.units).
from ..units.relative import RelativeEnergy as SpectralUnit
from ..units.visibility import VisibilityEnergy as VisibilityUnit
from ._estimators import (
    ESTIMATORS,
    DenoisedError,
    ErrorUnit,
    bias_error,
    half_buffer_error,
    noise_error,
    sure_error,
)

__all__ = [
    "DENOISERS",
    "ESTIMATORS",
    "JodDenoisedJudge",
    "OIDN_QUALITIES",
    "PLAUSIBLE_GAIN",
    "PLAUSIBLE_GAIN_JOD",
    "STOP_MIN_SPP",
    "DenoiseRecord",
    "DenoisedError",
    "DenoisedJudge",
    "Denoiser",
    "DenoiserError",
    "DenoiserUnavailable",
    "ErrorUnit",
    "OIDNDenoiser",
    "SpectralUnit",
    "VisibilityUnit",
    "bias_error",
    "get_denoiser",
    "half_buffer_error",
    "noise_error",
    "sure_error",
]
