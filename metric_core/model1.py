"""Model 1 of [Rushmeier1995], after [MannosSakrison1974]: eqs. (1)-(2).

Each image's luminance ``L`` is divided by its mean ``L_m``, cube-rooted and Fourier
transformed; the magnitudes ``f_uv`` are filtered by the Mannos–Sakrison CSF ``A_M(r)``
(:func:`metric_core.csf.mannos_sakrison`) and two images compared by their mean squared
difference:

    ``g_uv = f_uv(||(L / L_m)^(1/3)||) A_M(r(u, v))``   (eq. (1)),
    ``M(X; Y) = (1/N) sum_uv (g_X,uv - g_Y,uv)^2``   (eq. (2))

(eq. (2); the normalisation is that of :mod:`metric_core._features`). The paper prints the
CSF's constant as 0.144 and that is the default (``mannos_sakrison_paper``); Mannos & Sakrison's
own 0.114 is ``csf="mannos_sakrison_1974"``. Table 1's ``fft`` row is this model without its CSF
(:data:`metric_core.table1.FFT`).

References
----------
[Rushmeier1995], [MannosSakrison1974] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from ._features import Metric, magnitude_distance, spectral_features
from .table1 import RELATIVE_LUMINANCE, cube_root_response

MODEL1 = Metric(
    "model1",
    "Model 1 (after Mannos & Sakrison): MSE of CSF-filtered FFT magnitudes "
    "of (L / L_mean)^(1/3); CSF constant 0.144 as printed in eq. (1)",
    "eq. (1)-(2); Table 1 Filt FFT row; Tables 2-4 Model 1",
    RELATIVE_LUMINANCE,
    divides_by_mean=True,
    spectral=True,
    uses_csf=True,
    default_csf="mannos_sakrison_paper",
    response=cube_root_response,
    features=spectral_features,
    distance=magnitude_distance,
)
