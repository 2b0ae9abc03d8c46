"""The display of the JOD model: what light a linear HDR image becomes, and how large a pixel looks.

Photometry. ColorVideoVDP judges the light a display emits and reflects, not pixel values
([Mantiuk2024], Sect. 3, display model). For linear input (``EOTF = linear``, colour space
``BT.709-linear``) each RGB channel ``V`` becomes

    ``L = clip(V * luminance_scale, max(0.005, L_black), L_peak) + L_refl``  cd/m^2,

with ``L_black = L_peak / contrast`` and the reflected ambient light
``L_refl = E_ambient / pi * k_refl`` (a matte screen of reflectivity ``k_refl`` in a room of
``E_ambient`` lux): cvvdp 0.5.7 ``vvdp_display_photo_eotf.forward`` (its ``linear`` EOTF) and
``get_black_level``. The 0.005 cd/m^2 floor is the lowest luminance of ColorVideoVDP's CSF table
(cvvdp 0.5.7 code).
The display's parameters are those of :class:`metric_core.Display`; its defaults are the
benchmarks' judge (``benchmarks/judge.py``): ``vvdp_display_photo_eotf(Y_peak=1000,
contrast=1e5, source_colorspace="BT.709-linear", E_ambient=10)``, ``k_refl = 0.005``, the family
ColorVideoVDP calls ``standard_hdr_linear``.

Geometry. Only the angular resolution matters for a still image at the centre of gaze: ``ppd``,
pixels per visual degree (60 is a desktop monitor at arm's length; 30 a laptop seen closer).

References
----------
[Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_float_image, check_positive
from ..visibility import Display

#: The input colour space of the model: linear Rec. 709 primaries, D65 white.
SOURCE_COLORSPACE = "BT.709-linear"
#: ColorVideoVDP's name for this display family.
DISPLAY_NAME = "standard_hdr_linear"
#: The luminance floor of a linear display, cd/m^2 (the lowest level of the CSF table).
LINEAR_FLOOR_CD_M2 = 0.005

__all__ = [
    "DISPLAY_NAME",
    "Display",
    "SOURCE_COLORSPACE",
    "check_ppd",
    "check_scale",
    "displayed_rgb",
    "image_rgb",
]


def check_ppd(ppd) -> float:
    """A positive finite pixels-per-degree, or ValueError naming the fix."""
    try:
        value = float(ppd)
    except (TypeError, ValueError):
        raise TypeError(f"ppd must be a number (pixels per visual degree), got {ppd!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(
            f"ppd must be a positive number of pixels per visual degree (60 is a "
            f"desktop monitor at arm's length), got {ppd!r}"
        )
    return value


def check_scale(luminance_scale) -> float:
    """A positive finite cd/m^2 per image unit, or ValueError naming the fix."""
    return check_positive(luminance_scale, name="luminance_scale (cd/m^2 per image unit)")


def image_rgb(image, *, name: str) -> np.ndarray:
    """A checked H x W x 3 float32 linear-RGB view of ``image``.

    ``image`` is H x W (grey: R = G = B), H x W x 1, H x W x 3 or H x W x 4 (alpha ignored);
    NaN, infinite and negative values are refused
    (:func:`metric_core._validation.as_float_image`).
    """
    array = as_float_image(image, name=name)
    if array.ndim == 2:
        array = array[..., None]
    if array.shape[2] == 4:
        array = array[..., :3]
    if array.shape[2] == 1:
        array = np.broadcast_to(array, array.shape[:2] + (3,))
    return array


def displayed_rgb(rgb: np.ndarray, *, luminance_scale: float, display: Display) -> np.ndarray:
    """The light of each RGB channel as the display shows it, cd/m^2, 3 x H x W float32.

    ``rgb`` is H x W x 3 linear Rec. 709 in image units; ``luminance_scale`` cd/m^2 per unit.
    """
    # The photometry of the module docstring (cvvdp 0.5.7 vvdp_display_photo_eotf.forward).
    low = np.float32(max(LINEAR_FLOOR_CD_M2, display.black_cd_m2))
    out = np.empty((3,) + rgb.shape[:2], dtype=np.float32)
    scale = np.float32(luminance_scale)
    for c in range(3):
        np.multiply(rgb[..., c], scale, out=out[c])
    np.clip(out, low, np.float32(display.peak_cd_m2), out=out)
    out += np.float32(display.reflected_cd_m2)
    return out
