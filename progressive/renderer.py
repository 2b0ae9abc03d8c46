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
    features : float64 array, H x W x 6, or None
        Sum over the same samples of ``filter_weight * (albedo R, G, B, normal X, Y, Z)`` of the
        first visible surface (0 where the ray escapes), for a denoiser; None unless the
        renderer was asked for features (``enable_features``).
    extra : float64 array, H x W x K, or None
        The same sums for the film's other channels (alpha, the AOVs of an ``aov`` or
        ``moment`` integrator), in the renderer's ``extra_channels`` order; None when the film
        has none. They ride along: the stop rule judges the colour channels only.
    """

    weighted: np.ndarray
    weight: np.ndarray
    features: np.ndarray | None = None
    extra: np.ndarray | None = None

    def __add__(self, other: PassSums) -> PassSums:
        def both(x, y):
            return None if x is None or y is None else x + y

        return PassSums(
            self.weighted + other.weighted,
            self.weight + other.weight,
            both(self.features, other.features),
            both(self.extra, other.extra),
        )

    def develop_features(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Albedo (in [0, 1]) and shading normal (in [-1, 1]), H x W x 3 float32 each, or None.

        Averaged like the colour, so antialiased edges blend both sides, as denoisers expect.
        """
        if self.features is None:
            return None
        safe = np.where(self.weight > 0, self.weight, 1.0)[..., None]
        f = self.features / safe
        return (
            np.clip(f[..., :3], 0, 1).astype(np.float32),
            np.clip(f[..., 3:6], -1, 1).astype(np.float32),
        )

    def develop_extra(self) -> np.ndarray | None:
        """The extra channels developed like the colour (over the weight), or None."""
        if self.extra is None:
            return None
        safe = np.where(self.weight > 0, self.weight, 1.0)
        return (self.extra / safe[..., None]).astype(np.float32)

    def develop(self) -> np.ndarray:
        """The image these sums stand for: weighted sum over weight, float32, H x W x C."""
        safe = np.where(self.weight > 0, self.weight, 1.0)
        # Divided in float64 and rounded once into float32, as (a / b).astype(float32) would,
        # without the float64 image in between (half the memory traffic of every pass).
        out = np.empty(self.weighted.shape, dtype=np.float32)
        np.divide(self.weighted, safe[..., None], out=out, casting="same_kind")
        return out


class RunningSum:
    """The running total of many :class:`PassSums`, added in place into arrays it owns.

    ``a + b`` allocates a new set of float64 sums for every pass: at 1920 x 1080 about 66 MB,
    whose fresh pages cost 0.09-0.12 s on a pass's first addition (profiled on the Cornell box:
    ``benchmarks/RESULTS.md``), more than the addition itself. The total is copied once, at the
    second :meth:`add` (its first part may be an array its maker keeps: a renderer's cache, a
    checkpoint, a test's constant), and every later part is added into that copy; a part with
    other channels or a wider type than the total goes through ``+``, new arrays again. So the
    parts are never written, and the :attr:`total` returned is overwritten by the next :meth:`add`:
    whoever keeps sums past the next pass keeps a copy (the loop's checkpoints are written
    before it).
    """

    def __init__(self, start: PassSums | None = None) -> None:
        self.total: PassSums | None = start
        self._owned = False

    def add(self, part: PassSums) -> PassSums:
        """Add ``part`` to the total and return the total."""
        if self.total is None:
            self.total = part
        elif not self._owned or not _fits(self.total, part):
            # ``+``'s new arrays, this total's own from now on (and its rule for a channel one
            # side lacks: dropped from the total).
            self.total = self.total + part
            self._owned = True
        else:
            t = self.total
            for mine, theirs in (
                (t.weighted, part.weighted),
                (t.weight, part.weight),
                (t.features, part.features),
                (t.extra, part.extra),
            ):
                if mine is not None:
                    np.add(mine, theirs, out=mine)
        return self.total


def _fits(total: PassSums, part: PassSums) -> bool:
    """Whether ``part`` adds into ``total``'s arrays exactly as ``+`` would (the same channels,
    shapes, and no wider type)."""
    return all(
        (a is None) == (b is None)
        and (a is None or (a.shape == b.shape and np.result_type(a, b) == a.dtype))
        for a, b in (
            (total.weighted, part.weighted),
            (total.weight, part.weight),
            (total.features, part.features),
            (total.extra, part.extra),
        )
    )


@runtime_checkable
class Renderer(Protocol):
    """One scene and sensor, rendered in independent passes.

    Attributes
    ----------
    width, height : int
        Film size in pixels.
    channels : int
        Channels of the developed image (3 for RGB).
    extra_channels : tuple of str, optional
        Names of the film's other channels carried in :attr:`PassSums.extra` (none if absent).
    film_format : str, optional
        ``"rgb"`` (default) or ``"luminance"``: how the output file stores the colour.
    notes : list of str, optional
        What the renderer does differently from the scene, one sentence each (in the result).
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

    # Optional: ``enable_features()`` makes every later ``render_pass`` also return
    # ``PassSums.features`` (albedo and normal of the first hit, from the same samples), or
    # raises :class:`progressive.errors.FeaturesUnavailable`. The denoised stop needs it.
