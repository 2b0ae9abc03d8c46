"""The colour channels of the JOD model: displayed linear RGB to DKL opponent channels.

ColorVideoVDP compares images in three channels of the Derrington-Krauskopf-Lennie (DKL) space
[Derrington1984] with a D65 white ([Mantiuk2024], Sect. 3, colour channels): an achromatic
channel (L + M cone responses, in cd/m^2 for the D65 white), a red-green channel (L - 2.31 M)
and a yellow-violet channel (S - (L + M), S scaled by 50.98). The cone responses are the CIE 2006 LMS
fundamentals [CIE2006] computed from CIE 1931 XYZ.

    ``DKL = M_DKL M_LMS M_RGB->XYZ RGB``

(the chain of cvvdp 0.5.7 ``vvdp_display_photometry.linear_2_target_colorspace``, target
``DKLd65``).

The three matrices are data (their values as published in cvvdp 0.5.7, ``display_model.py``
and ``vvdp_data/color_spaces.json``, MIT licence): ``M_RGB->XYZ`` is the Rec. 709 / sRGB matrix
with the D65 white (IEC 61966-2-1), ``M_LMS`` the CIE 2006 2-degree LMS from XYZ fit, ``M_DKL``
the DKL axes for D65.

References
----------
[Mantiuk2024], [Derrington1984], [CIE2006] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

#: Linear Rec. 709 RGB (D65) to CIE 1931 XYZ (cvvdp 0.5.7 ``color_spaces.json``, "BT.709-linear").
RGB709_TO_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)
#: CIE 1931 XYZ to CIE 2006 LMS cone responses (cvvdp 0.5.7 ``XYZ_to_LMS2006``).
XYZ_TO_LMS2006 = np.array(
    [
        [0.187596268556126, 0.585168649077728, -0.026384263306304],
        [-0.133397430663221, 0.405505777260049, 0.034502127690364],
        [0.000244379021663, -0.000542995890619, 0.019406849066323],
    ]
)
#: CIE 2006 LMS to DKL with the D65 white (cvvdp 0.5.7 ``LMS2006_to_DKLd65``).
LMS2006_TO_DKL_D65 = np.array(
    [[1.0, 1.0, 0.0], [1.0, -2.311130179947035, 0.0], [-1.0, -1.0, 50.977571328718781]]
)
#: The whole chain, displayed linear RGB to DKL (float32, as the model computes).
RGB709_TO_DKL = (LMS2006_TO_DKL_D65 @ XYZ_TO_LMS2006 @ RGB709_TO_XYZ).astype(np.float32)

#: Channel names in the model's order.
CHANNELS = ("achromatic", "red-green", "yellow-violet")


def rgb_to_dkl(rgb_cd_m2: np.ndarray) -> np.ndarray:
    """DKL channels (3 x H x W float32) of displayed linear RGB (3 x H x W, cd/m^2)."""
    from ._parallel import run_all

    m = RGB709_TO_DKL
    out = np.empty_like(rgb_cd_m2, dtype=np.float32)

    def channel(c: int) -> None:
        # DKL = M RGB (module docstring). Three scaled adds per channel: no H x W x 3
        # temporaries, no transposes.
        np.multiply(rgb_cd_m2[0], m[c, 0], out=out[c])
        out[c] += m[c, 1] * rgb_cd_m2[1]
        out[c] += m[c, 2] * rgb_cd_m2[2]

    run_all(channel, range(3))
    return out
