"""Model 2 of [Rushmeier1995], after [Gervais1984]: log magnitudes and phases, eq. (3).

Each image's luminance is divided by its mean, ``L / L_m``, and Fourier transformed into
magnitudes ``f_uv`` and phases ``p_uv``. The magnitudes are filtered by an anisotropic CSF,
``g_uv``, and two images are compared by

    ``M(X; Y) = (1/N) sum_uv (((log g_X,uv + 1) - (log g_Y,uv + 1)) (1 + p_X,uv - p_Y,uv))^2``
    (eq. (3)).

The readings chosen, each where it is coded below: the log is ``log(g + 1)`` (as printed the +1
cancels); ``g`` is the magnitude *density*, so it does not change with resolution; the phase
difference is wrapped to (-pi, pi]; the CSF is a stand-in for the spline fit to
[Campbell1966] that the paper used (:func:`metric_core.csf.mannos_sakrison_oblique`).

References
----------
[Rushmeier1995], [Gervais1984], [Campbell1966] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

from ._features import Metric, Prepared, csf_weights, fft_input, forward_rfft
from .geometry import ViewingGeometry, half_spectrum_weights
from .table1 import RELATIVE_LUMINANCE, mean_normalised


def log_magnitude_and_phase(
    model: str,
    response: np.ndarray,
    geometry: ViewingGeometry,
    csf_name: str | None,
    adaptation_cd_m2: float,
    options: tuple,
) -> Prepared:
    """``log(g + 1)`` of the CSF-filtered magnitude density of ``L / L_m``, and its spectrum.

    Magnitudes are filtered by the anisotropic CSF and turned into a density, ``g = |F| A *
    area_deg2`` (the forward DFT times the image area approximates the continuous Fourier
    transform, so g does not change with resolution), then logged as ``log(g + 1)``: eq. (3)
    prints ``log g + 1``, whose +1 cancels in the difference; ``log(g + 1)`` is the plausible
    intent and keeps log 0 away. The phases ``p_uv`` are kept as the complex spectrum.
    """
    extended = fft_input(response, options)
    spectrum = forward_rfft(extended)
    area_deg2 = extended.size / geometry.ppd**2
    csf = csf_weights(extended.shape, geometry.ppd, csf_name, adaptation_cd_m2) / np.sqrt(
        half_spectrum_weights(extended.shape[1])
    )
    log_g = np.log1p(np.abs(spectrum) * (csf * np.float32(area_deg2)))
    return Prepared(
        model,
        response.shape,
        geometry,
        options,
        spectrum=spectrum,
        magnitude=log_g,
        energy=float(np.sum(half_spectrum_weights(extended.shape[1]) * log_g**2)),
        transformed=response,
    )


def model2_distance(a: Prepared, b: Prepared) -> float:
    """Eq. (3) with the phase difference wrapped to (-pi, pi], over the full spectrum.

    A kept column's conjugate partner has the same log-magnitude difference and the opposite
    phase difference, so the pair contributes ``dl^2 ((1 + dp)^2 + (1 - dp)^2)``; columns that
    are their own conjugates contribute ``dl^2 (1 + dp)^2`` for each bin. The sum over bins times
    the bin area ``1 / area_deg2`` approximates an integral over frequency, which keeps it
    resolution-independent. Wrapping uses ``angle(F_X conj(F_Y))``, which is in [-pi, pi]; the
    self-conjugate (real) bins, where only the sign of a zero decides between pi and -pi, use
    ``|dp|``.
    """
    h, w = a.spectrum_shape
    dl2 = np.square(a.magnitude - b.magnitude)
    dp = np.angle(a.spectrum * np.conj(b.spectrum))
    paired = half_spectrum_weights(w) == 2
    if dict(a.options)["boundary"] == "periodic":
        term = np.where(paired, 2.0 + 2.0 * dp**2, (1.0 + dp) ** 2)
    else:
        # A mirrored frame's DFT is real up to a known linear phase, so every sign change puts
        # dp on the branch cut, where rounding picks +pi or -pi. In the unpaired columns (DC,
        # Nyquist) a bin's conjugate partner is in the same column; their pair average
        # 1 + dp^2 is the same sum and does not depend on that rounding.
        term = np.where(paired, 2.0 + 2.0 * dp**2, 1.0 + dp**2)
    # Self-conjugate bins (DC and Nyquist) are real, so their phase difference is 0 or pi, and
    # rounding picks the sign of pi; pi and -pi are the same difference, so take |dp| (the
    # (-pi, pi] convention, robust to that sign). Otherwise M(A;B) != M(B;A) on even sizes.
    rows = [0] + ([h // 2] if h % 2 == 0 else [])
    cols = [0] + ([w // 2] if w % 2 == 0 else [])
    self_conjugate = np.ix_(rows, cols)
    term[self_conjugate] = (1.0 + np.abs(dp[self_conjugate])) ** 2
    area_deg2 = h * w / a.geometry.ppd**2
    return float(np.sum(dl2 * term, dtype=np.float64)) / area_deg2


MODEL2 = Metric(
    "model2",
    "Model 2 (after Gervais et al.): log magnitudes and wrapped phases of "
    "the anisotropically filtered spectrum of L / L_mean",
    "eq. (3); Tables 2-4 Model 2",
    RELATIVE_LUMINANCE,
    divides_by_mean=True,
    spectral=False,
    uses_csf=True,
    default_csf="mannos_sakrison_oblique",
    response=mean_normalised,
    features=log_magnitude_and_phase,
    distance=model2_distance,
)
