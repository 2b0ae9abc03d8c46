"""Viewing geometry: how many pixels fall in one degree of the viewer's visual field.

Every CSF takes spatial frequency in cycles per degree, so every spectral metric needs to know the
angle the *displayed* image subtends at the eye. Two conventions are supported, and exactly one of
them must be given:

``fov_deg``
    Life-size viewing, the paper's convention ([Rushmeier1995], Sect. 1.1: 512 x 360 images
    with a 35 deg horizontal field of view, so 1 pixel = 0.068 deg). The image is seen under the
    camera's own horizontal field of view, so ``ppd = width_px / fov_deg``.
``ppd``
    A display condition: pixels per degree of a monitor at a viewing distance. FLIP's default of
    67 ppd is a 0.7 m wide 4K monitor seen from 0.7 m. A 192-pixel-wide render at 45 deg has only
    4.3 ppd life-size, which puts its pixel noise near the eye's peak sensitivity; on a 67 ppd
    monitor the same noise sits far above it. The choice changes scores a lot.

Frequencies of an FFT bin: bin ``(ky, kx)`` of an H x W image has
``kx / width_deg`` cycles/deg horizontally and ``ky / height_deg`` vertically, with square pixels
``height_deg = width_deg * H / W``. Both equal ``k / n_px * ppd``, which is what is computed here.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.fft

from ._validation import check_positive


@dataclass(frozen=True)
class ViewingGeometry:
    """Pixels per degree of the displayed image, and how that number was chosen.

    Attributes
    ----------
    ppd : float
        Pixels per degree of visual angle.
    convention : str
        ``"fov"`` (life-size, from a horizontal field of view) or ``"ppd"`` (display condition).
    fov_deg : float or None
        The horizontal field of view in degrees, where the convention is ``"fov"``.
    """

    ppd: float
    convention: str
    fov_deg: float | None = None

    @classmethod
    def resolve(cls, *, width_px: int, fov_deg=None, ppd=None) -> ViewingGeometry:
        """Build the geometry from exactly one of ``fov_deg`` and ``ppd``."""
        if (fov_deg is None) == (ppd is None):
            raise ValueError(
                "give exactly one of fov_deg (life-size viewing, the camera's horizontal field "
                "of view in degrees; the paper uses 35) and ppd (pixels per degree of a display; "
                "FLIP uses 67)" + (", not both" if fov_deg is not None else "")
            )
        if fov_deg is not None:
            fov = check_positive(fov_deg, name="fov_deg")
            if fov >= 360:
                raise ValueError(f"fov_deg must be below 360 degrees, got {fov_deg!r}")
            return cls(ppd=width_px / fov, convention="fov", fov_deg=fov)
        return cls(ppd=check_positive(ppd, name="ppd"), convention="ppd")

    def image_size_deg(self, shape: tuple[int, int]) -> tuple[float, float]:
        """(height_deg, width_deg) of an H x W image under this geometry."""
        return shape[0] / self.ppd, shape[1] / self.ppd

    def as_dict(self) -> dict:
        return {"ppd": self.ppd, "convention": self.convention, "fov_deg": self.fov_deg}


@lru_cache(maxsize=64)
def _frequency_grids(height: int, width: int, ppd: float) -> tuple[np.ndarray, np.ndarray]:
    fy = (scipy.fft.fftfreq(height) * ppd).astype(np.float64)
    fx = (scipy.fft.rfftfreq(width) * ppd).astype(np.float64)
    radial = np.hypot(fy[:, None], fx[None, :])
    angle = np.arctan2(fy[:, None], fx[None, :])
    radial.setflags(write=False)
    angle.setflags(write=False)
    return radial, angle


def rfft_frequencies(shape: tuple[int, int], ppd: float) -> tuple[np.ndarray, np.ndarray]:
    """Radial frequency (cycles/deg) and orientation (radians) of every ``rfft2`` bin.

    Returns two read-only float64 arrays of shape ``(H, W // 2 + 1)``: the layout of
    ``scipy.fft.rfft2`` on an H x W image. Orientation 0 is a horizontal frequency (vertical bars).
    """
    return _frequency_grids(int(shape[0]), int(shape[1]), float(ppd))


@lru_cache(maxsize=64)
def half_spectrum_weights(width: int) -> np.ndarray:
    """Multiplicity of each ``rfft2`` column in the full spectrum of a real W-wide image.

    ``rfft2`` keeps columns 0 .. W//2. Column j stands for itself and its conjugate W - j, except
    column 0 and, for even W, column W/2, which are their own conjugates. A sum over the full
    spectrum of a conjugation-symmetric quantity is therefore ``sum(weight * half)``.
    """
    weights = np.full(width // 2 + 1, 2.0, dtype=np.float32)
    weights[0] = 1.0
    if width % 2 == 0:
        weights[-1] = 1.0
    weights.setflags(write=False)
    return weights
