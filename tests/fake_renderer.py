"""A renderer with known noise, for unit tests of the stop logic (in addition to real Mitsuba)."""

from __future__ import annotations

import numpy as np

from progressive.renderer import PassSums


class FakeRenderer:
    """Every sample of pixel p is ``clean[p] + sigma * N(0, 1)``; passes are seeded.

    The sum of k samples is drawn directly: ``k clean + sqrt(k) sigma N(0, 1)``.
    """

    channels = 3

    def __init__(self, clean: np.ndarray, *, sigma: float, fov_x_deg: float | None = 40.0,
                 seconds_per_spp: float = 0.0, clock=None):
        self.clean = np.asarray(clean, dtype=np.float64)
        self.height, self.width = self.clean.shape[:2]
        self.sigma = sigma
        self.fov_x_deg = fov_x_deg
        self.seconds_per_spp = seconds_per_spp
        self.clock = clock
        self.calls: list[tuple[int, int]] = []

    def render_pass(self, spp: int, seed: int) -> PassSums:
        self.calls.append((spp, seed))
        if self.clock is not None:
            self.clock.advance(spp * self.seconds_per_spp)
        rng = np.random.default_rng(seed)
        noise = rng.standard_normal(self.clean.shape) * self.sigma * np.sqrt(spp)
        weighted = spp * self.clean + noise
        return PassSums(weighted, np.full(self.clean.shape[:2], float(spp)))

    def render_pixels(self, pixel_index, spp, seed):
        raise NotImplementedError


class FakeClock:
    """A clock the fake renderer advances, so time-limit tests need no real time."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds
