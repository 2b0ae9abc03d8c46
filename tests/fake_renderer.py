"""A renderer with known noise, for unit tests of the stop logic (in addition to real Mitsuba)."""

from __future__ import annotations

import numpy as np

from progressive.renderer import PassSums


class FakeRenderer:
    """Every sample of pixel p is ``clean[p] + sigma * N(0, 1)``; passes are seeded.

    The sum of k samples is drawn directly: ``k clean + sqrt(k) sigma N(0, 1)``.
    """

    channels = 3

    def __init__(
        self,
        clean: np.ndarray,
        *,
        sigma,
        fov_x_deg: float | None = 40.0,
        seconds_per_spp: float = 0.0,
        clock=None,
    ):
        self.clean = np.asarray(clean, dtype=np.float64)
        self.height, self.width = self.clean.shape[:2]
        # A scalar, or one value per pixel (H x W) for known per-region noise.
        self.sigma = np.broadcast_to(
            np.asarray(sigma, dtype=np.float64)[..., None] if np.ndim(sigma) == 2 else sigma,
            self.clean.shape,
        )
        self.fov_x_deg = fov_x_deg
        self.seconds_per_spp = seconds_per_spp
        self.clock = clock
        self.calls: list[tuple[int, int]] = []
        self.pixel_calls: list = []
        self.features_enabled = False

    def enable_features(self) -> None:
        """Feature buffers from then on: albedo 0.5 grey, normal facing the camera."""
        self.features_enabled = True

    def render_pass(self, spp: int, seed: int) -> PassSums:
        self.calls.append((spp, seed))
        if self.clock is not None:
            self.clock.advance(spp * self.seconds_per_spp)
        rng = np.random.default_rng(seed)
        noise = rng.standard_normal(self.clean.shape) * self.sigma * np.sqrt(spp)
        weighted = spp * self.clean + noise
        features = None
        if self.features_enabled:
            one = np.broadcast_to(
                np.array([0.5, 0.5, 0.5, 0.0, 0.0, 1.0]), self.clean.shape[:2] + (6,)
            )
            features = spp * one
        return PassSums(weighted, np.full(self.clean.shape[:2], float(spp)), features)

    def render_pixels(self, pixel_index, spp, seed):
        self.pixel_calls.append((np.asarray(pixel_index).copy(), np.asarray(spp).copy(), seed))
        rng = np.random.default_rng(seed)
        n = np.zeros(self.clean.shape[0] * self.clean.shape[1])
        np.add.at(n, np.asarray(pixel_index), np.asarray(spp, dtype=np.float64))
        n = n.reshape(self.clean.shape[:2])
        noise = rng.standard_normal(self.clean.shape) * self.sigma * np.sqrt(n)[..., None]
        return PassSums(n[..., None] * self.clean + noise, n)


class FakeClock:
    """A clock the fake renderer advances, so time-limit tests need no real time."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds
