"""How a spectral model's FFT treats the frame's edges: ``periodic``, ``mirror`` or ``window``.

The paper's eq. (2) takes the DFT of the frame as it is [Rushmeier1995], which treats the frame
as a torus: where its left and right (or top and bottom) edges differ, the FFT sees a jump, whose
spectrum (a 1/f streak along the axes) is part of every distance and grows with the resolution.
``mirror`` and ``window`` remove the jump; ``periodic`` stays the default everywhere.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ._validation import lookup


@dataclass(frozen=True)
class Boundary:
    """How a spectral model's FFT treats the frame's edges (see :data:`BOUNDARIES`).

    Attributes
    ----------
    name : str
    description : str
    extend : callable
        ``extend(values) -> array``: the H x W transformed image -> the array the FFT sees.
    factor : int
        The FFT's array is ``factor`` times the image in each direction.
    """

    name: str
    description: str
    extend: Callable = field(repr=False)
    factor: int = 1

    def spectrum_shape(self, shape: tuple) -> tuple:
        return (self.factor * shape[0], self.factor * shape[1])


def mirror_extend(values: np.ndarray) -> np.ndarray:
    """``values`` and its mirror images, 2H x 2W: a frame whose periodic extension is continuous.

    The periodic DFT of eq. (2) of [Rushmeier1995] treats the frame as a torus, so a frame whose
    left and right (or top and bottom) edges differ gets a jump at the wrap, and the jump's
    spectrum (a 1/f streak along the axes) is part of every distance. Mirroring removes the jump
    (the DCT idea), at four times the FFT's size.
    """
    return np.block([[values, values[:, ::-1]], [values[::-1, :], values[::-1, ::-1]]])


#: Fraction of each axis inside the cosine taper of :func:`tukey_window` (half at each edge).
TUKEY_ALPHA = 0.25


@lru_cache(maxsize=8)
def _tukey_grid(shape: tuple) -> np.ndarray:
    """The separable Tukey window of :func:`tukey_window`, RMS 1, float32, read-only."""
    # Imported here, not at the top: scipy.signal takes ~0.5 s to import (most of the CLI's
    # start-up, which a CLI time limit counts), and only boundary="window" needs it.
    import scipy.signal.windows

    window = np.outer(
        scipy.signal.windows.tukey(shape[0], TUKEY_ALPHA),
        scipy.signal.windows.tukey(shape[1], TUKEY_ALPHA),
    )
    window = (window / np.sqrt(np.mean(np.square(window)))).astype(np.float32)
    window.setflags(write=False)
    return window


def tukey_window(values: np.ndarray) -> np.ndarray:
    """``mean + (values - mean) w / rms(w)``, w a separable Tukey window (:data:`TUKEY_ALPHA`).

    The frame fades to its own mean at the edges, so the wrap has no jump; dividing by the
    window's RMS keeps the expected energy of stationary content, and a constant shift puts the
    mean (the DC bin) back where it was. The taper is a fixed fraction of the frame, so it covers
    the same angle at any resolution. The price: content near the edges counts less.
    """
    mean = values.mean(dtype=np.float64)
    faded = (values - mean) * _tukey_grid(values.shape)
    return (faded + (mean - faded.mean(dtype=np.float64))).astype(np.float32)


#: Boundary treatments of the spectral models' FFT. ``periodic`` is the paper's (eq. 2, a plain
#: DFT of the frame) and the default everywhere.
BOUNDARIES: dict[str, Boundary] = {
    b.name: b
    for b in (
        Boundary("periodic", "the frame as a torus, the paper's DFT (eq. 2)", lambda v: v),
        Boundary(
            "mirror",
            "the frame and its mirror images, 2H x 2W (no jump at the wrap)",
            mirror_extend,
            factor=2,
        ),
        Boundary(
            "window",
            "the frame faded to its mean by a Tukey window (no jump at the wrap)",
            tukey_window,
        ),
    )
}


def get_boundary(name: str) -> Boundary:
    """The registered boundary of that name (case-insensitive); the error lists valid names."""
    return lookup(name, BOUNDARIES, "boundary")
