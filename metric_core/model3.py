"""Model 3 of [Rushmeier1995], after [Daly1993]: the amplitude nonlinearity and eq. (4).

Each luminance ``L`` (absolute, cd/m^2) is transformed pixel by pixel to Daly's "amplitude
nonlinearity value"

    ``b = L / (L + 12.6 L^0.63)``,

which folds adaptation and the nonlinearity of perception into one step; ``b`` is Fourier
transformed, its magnitudes filtered by Daly's CSF as printed in eq. (4) (``A_D``,
:func:`metric_core.csf.daly_paper`), and two images compared with eq. (2),
``M = (1/N) sum_uv (g_uv(X) - g_uv(Y))^2``. Unlike Models 1 and 2 nothing is divided by the image's
mean, so Model 3 depends on the absolute luminance (``luminance_scale``).

References
----------
[Rushmeier1995], [Daly1993] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

from ._features import Metric, magnitude_distance, spectral_features

#: Daly's amplitude nonlinearity constants (Sect. 2 of [Rushmeier1995], Model 3), L in cd/m^2.
DALY_NONLINEARITY_C = 12.6
DALY_NONLINEARITY_EXPONENT = 0.63


def daly_amplitude_nonlinearity(lum_cd_m2: np.ndarray) -> np.ndarray:
    """Model 3's ``b = L / (L + 12.6 L^0.63)``, L in cd/m^2 ([Rushmeier1995] Sect. 2, after
    [Daly1993]).

    Written as ``1 / (1 + 12.6 L^-0.37)``: one power instead of two, and b(0) = 0 (its limit)
    without a 0/0.
    """
    with np.errstate(divide="ignore"):
        t = np.power(lum_cd_m2, np.float32(DALY_NONLINEARITY_EXPONENT - 1.0), dtype=np.float32)
    t *= np.float32(DALY_NONLINEARITY_C)
    t += np.float32(1.0)
    return np.reciprocal(t, out=t)


MODEL3 = Metric(
    "model3",
    "Model 3 (after Daly): MSE of CSF-filtered FFT magnitudes of the "
    "amplitude nonlinearity L / (L + 12.6 L^0.63); CSF eq. (4)",
    "eq. (4) and Sect. 2; Tables 2-4 Model 3",
    "absolute luminance, cd/m^2",
    divides_by_mean=False,
    spectral=True,
    uses_csf=True,
    default_csf="daly_paper",
    response=daly_amplitude_nonlinearity,
    features=spectral_features,
    distance=magnitude_distance,
)
