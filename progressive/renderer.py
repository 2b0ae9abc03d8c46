"""The renderer boundary: what the loop needs from a renderer, and nothing of Mitsuba.

The loop only ever sees :class:`Renderer`. The Mitsuba implementation lives in
:mod:`progressive.mitsuba` (whose backend is the one module that imports Mitsuba); unit tests use a fake
renderer with known noise.

A renderer returns *accumulable sums*, never developed images: with a non-box reconstruction
filter, the average of developed passes is not one longer render, but the sum of the raw weighted
sums divided by the sum of the weights is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class PassSums:
    """Raw sums of one pass (or of many, once added).

    Attributes
    ----------
    weighted : float64 array, H x W x C
        Sum over samples of ``filter_weight * radiance``, per pixel and channel.
    weight : float64 array, H x W
        Sum over samples of ``filter_weight``. With a box filter this is the sample count.
    """

    weighted: np.ndarray
    weight: np.ndarray

    def __add__(self, other: "PassSums") -> "PassSums":
        return PassSums(self.weighted + other.weighted, self.weight + other.weight)

    def develop(self) -> np.ndarray:
        """The image these sums stand for: weighted sum over weight, float32, H x W x C."""
        safe = np.where(self.weight > 0, self.weight, 1.0)
        return (self.weighted / safe[..., None]).astype(np.float32)


@runtime_checkable
class Renderer(Protocol):
    """One scene and sensor, rendered in independent passes.

    Attributes
    ----------
    width, height : int
        Film size in pixels.
    channels : int
        Channels of the developed image (3 for RGB).
    fov_x_deg : float or None
        Horizontal field of view of the sensor in degrees (the paper's life-size viewing
        convention), or None where the sensor has none (orthographic, ...).
    """

    width: int
    height: int
    channels: int
    fov_x_deg: float | None

    def render_pass(self, spp: int, seed: int) -> PassSums:
        """Render ``spp`` samples in every pixel with the given seed; return the raw sums."""
        ...

    def render_pixels(self, pixel_index: np.ndarray, spp: np.ndarray, seed: int) -> PassSums:
        """Render ``spp[i]`` samples for flat pixel index ``pixel_index[i]`` (row-major, y * W + x).

        Pixels not listed get zero sums. Returns full-frame sums (H x W x C and H x W).
        """
        ...
