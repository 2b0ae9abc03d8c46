"""Contrast sensitivity functions, each a function of spatial frequency in cycles per degree.

The registry :data:`CSFS` maps a method name to a :class:`CSF` entry; :func:`contrast_sensitivity`
dispatches on it (case-insensitive). Each entry names its source: the Mannos–Sakrison CSF
``A_M`` of Model 1 (eq. (1) of [Rushmeier1995], after [MannosSakrison1974]), Daly's CSF ``A_D``
of Model 3 (eq. (4), after [Daly1993]) and his general form, and Model 2's anisotropic stand-in
for the data of [Campbell1966]. In the paper the argument is written ``r = u^2 + v^2`` and used
as ``sqrt(r)``; here the argument is the radial frequency itself, ``f_cpd = sqrt(u^2 + v^2)``.

References
----------
[Rushmeier1995], [MannosSakrison1974], [Daly1993], [Campbell1966] (entries in
:mod:`metric_core.references`)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ._validation import check_positive, lookup

#: The constant printed in the paper's eq. (1).
MANNOS_SAKRISON_C_PAPER = 0.144
#: The constant of [MannosSakrison1974]; peak 0.981 at about 7.9 cycles/deg.
MANNOS_SAKRISON_C_1974 = 0.114

#: Daly's oblique-effect constant [Daly1993]: sensitivity on the diagonals.
DALY_OBLIQUE = 0.78


def mannos_sakrison(f_cpd, c: float = MANNOS_SAKRISON_C_PAPER):
    """The Mannos–Sakrison CSF ``A_M`` of eq. (1) of [Rushmeier1995].

    ``A_M(f) = 2.6 (0.0192 + c f) exp(-(c f)^1.1)``.

    Parameters
    ----------
    f_cpd : array_like
        Radial spatial frequency, cycles per degree.
    c : float
        Frequency constant, degrees per cycle. The paper prints 0.144 (the default here, so that
        :func:`metric_core.distance` reproduces the paper as written); Mannos & Sakrison's own
        value is 0.114, which peaks at 0.981 near 7.9 cycles/deg instead of 6.25.

    Returns
    -------
    ndarray
        Relative sensitivity (dimensionless, peak 0.981).
    """
    f = np.asarray(f_cpd, dtype=np.float64)
    cf = c * f
    return 2.6 * (0.0192 + cf) * np.exp(-(cf**1.1))


def daly_paper(f_cpd):
    """Daly's CSF ``A_D`` as printed in eq. (4) of [Rushmeier1995], for 35 deg, 50 cd/m^2 images.

    ``A_D = (0.008 / r^1.5 + 1)^-0.2 * 1.42 sqrt(r) exp(-0.3 sqrt(r)) sqrt(1 + 0.06 exp(0.3 sqrt(r)))``
    with ``sqrt(r) = f_cpd`` (reading ``r = rho^2`` makes the first factor Daly's low-frequency
    term for i = 35 deg, [Daly1993]). Kept verbatim, including the constants 1.42 and 0.3 that do
    not follow from Daly's general formula (see :func:`daly`). Zero at f = 0.

    Parameters
    ----------
    f_cpd : array_like
        Radial spatial frequency, cycles per degree.
    """
    f = np.asarray(f_cpd, dtype=np.float64)
    with np.errstate(divide="ignore"):
        low = np.where(f > 0, (0.008 / np.where(f > 0, f, 1.0) ** 3 + 1.0) ** -0.2, 0.0)
    return low * 1.42 * f * np.exp(-0.3 * f) * np.sqrt(1.0 + 0.06 * np.exp(0.3 * f))


def daly(f_cpd, *, image_deg: float, adaptation_cd_m2: float, peak_gain: float = 250.0):
    """Daly's general CSF [Daly1993], on axis and without the orientation term.

    ``S(rho) = P ((3.23 (rho^2 i^2)^-0.3)^5 + 1)^-0.2  A_l eps rho exp(-B_l eps rho)
    sqrt(1 + 0.06 exp(B_l eps rho))`` with ``A_l = 0.801 (1 + 0.7 / l)^-0.2``,
    ``B_l = 0.3 (1 + 100 / l)^0.15``, ``eps = 0.9`` and peak gain ``P = 250`` (the CSF of the
    visible differences predictor, [Daly1993]).

    Parameters
    ----------
    f_cpd : array_like
        Radial spatial frequency rho, cycles per degree.
    image_deg : float
        Image size i in degrees of visual angle (``i^2`` is the image area in deg^2; for a
        non-square image pass ``sqrt(width_deg * height_deg)``).
    adaptation_cd_m2 : float
        Adaptation luminance l, cd/m^2.
    peak_gain : float
        Daly's peak sensitivity P. It scales every score alike.
    """
    i = check_positive(image_deg, name="image_deg")
    lum = check_positive(adaptation_cd_m2, name="adaptation_cd_m2")
    f = np.asarray(f_cpd, dtype=np.float64)
    a_l = 0.801 * (1.0 + 0.7 / lum) ** -0.2
    b_l = 0.3 * (1.0 + 100.0 / lum) ** 0.15
    eps = 0.9
    safe = np.where(f > 0, f, 1.0)
    low = np.where(f > 0, ((3.23 * (safe**2 * i**2) ** -0.3) ** 5 + 1.0) ** -0.2, 0.0)
    return (
        peak_gain
        * low
        * a_l
        * eps
        * f
        * np.exp(-b_l * eps * f)
        * np.sqrt(1.0 + 0.06 * np.exp(b_l * eps * f))
    )


def daly_orientation_factor(theta_rad, *, oblique: float = DALY_OBLIQUE):
    """Daly's orientation term ``r_theta = (1 - ob)/2 cos(4 theta) + (1 + ob)/2``.

    1 on the horizontal and vertical axes, ``ob`` on the diagonals. A CSF evaluated at
    ``f / r_theta`` is the same CSF shifted to lower frequencies on the diagonals: the oblique
    effect.
    """
    theta = np.asarray(theta_rad, dtype=np.float64)
    return (1.0 - oblique) / 2.0 * np.cos(4.0 * theta) + (1.0 + oblique) / 2.0


def mannos_sakrison_oblique(
    f_cpd, theta_rad, *, c: float = MANNOS_SAKRISON_C_1974, oblique: float = DALY_OBLIQUE
):
    """Anisotropic CSF for Model 2: radial Mannos–Sakrison x Daly's oblique-effect term.

    The paper's Model 2 uses "a spline fit" to the data of [Campbell1966], which we do not
    have. This is a stand-in for that data, not a fit of it: Mannos–Sakrison
    (c = 0.114) evaluated at ``f / r_theta`` (:func:`daly_orientation_factor`), so sensitivity at
    high frequencies is lowest on the diagonals.

    Parameters
    ----------
    f_cpd : array_like
        Radial spatial frequency, cycles per degree.
    theta_rad : array_like
        Orientation of the frequency vector, radians.
    """
    return mannos_sakrison(
        np.asarray(f_cpd) / daly_orientation_factor(theta_rad, oblique=oblique), c=c
    )


@dataclass(frozen=True)
class CSF:
    """A registered CSF: how to evaluate it on a frequency grid, and where it comes from.

    ``evaluate(f_cpd, theta_rad, image_deg, adaptation_cd_m2)`` returns the sensitivity.
    """

    name: str
    evaluate: Callable = field(repr=False)
    source: str
    isotropic: bool = True


CSFS: dict[str, CSF] = {
    "mannos_sakrison_paper": CSF(
        "mannos_sakrison_paper",
        lambda f_cpd, theta_rad, image_deg, adaptation_cd_m2: mannos_sakrison(
            f_cpd, c=MANNOS_SAKRISON_C_PAPER
        ),
        "Rushmeier et al. 1995 eq. (1), constant 0.144 as printed",
    ),
    "mannos_sakrison_1974": CSF(
        "mannos_sakrison_1974",
        lambda f_cpd, theta_rad, image_deg, adaptation_cd_m2: mannos_sakrison(
            f_cpd, c=MANNOS_SAKRISON_C_1974
        ),
        "Mannos & Sakrison 1974, constant 0.114 (peak 0.981 at 7.9 cycles/deg)",
    ),
    "daly_paper": CSF(
        "daly_paper",
        lambda f_cpd, theta_rad, image_deg, adaptation_cd_m2: daly_paper(f_cpd),
        "Rushmeier et al. 1995 eq. (4), verbatim (Daly for 35 deg at 50 cd/m^2)",
    ),
    "daly": CSF(
        "daly",
        lambda f_cpd, theta_rad, image_deg, adaptation_cd_m2: daly(
            f_cpd, image_deg=image_deg, adaptation_cd_m2=adaptation_cd_m2
        ),
        "Daly 1993 general CSF for the actual image size and adaptation luminance",
    ),
    "mannos_sakrison_oblique": CSF(
        "mannos_sakrison_oblique",
        lambda f_cpd, theta_rad, image_deg, adaptation_cd_m2: mannos_sakrison_oblique(
            f_cpd, theta_rad
        ),
        "radial CSF x oblique-effect model (Mannos-Sakrison 0.114 x Daly's r_theta, ob = 0.78), "
        "standing in for the Campbell et al. 1966 data",
        isotropic=False,
    ),
}


def get_csf(name: str) -> CSF:
    """The registered CSF of that name (case-insensitive)."""
    return lookup(name, CSFS, "CSF")


def contrast_sensitivity(
    f_cpd,
    *,
    method: str = "daly_paper",
    theta_rad=0.0,
    image_deg: float = 35.0,
    adaptation_cd_m2: float = 50.0,
):
    """Evaluate a registered CSF by name: ``contrast_sensitivity(f, method="daly")``."""
    return get_csf(method).evaluate(f_cpd, theta_rad, image_deg, adaptation_cd_m2)
