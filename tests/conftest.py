"""Shared fixtures for the metric_core tests: seeded RNGs and small synthetic HDR images.

Everything random here is seeded, so a failure reproduces exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

#: The seed of every fixture RNG.
SEED = 20250101


def make_hdr(rng: np.random.Generator, shape, *, sigma: float = 1.0, median: float = 50.0):
    """A float32 HDR image with lognormal values (median ``median`` cd/m^2, log-sd ``sigma``)."""
    return (median * rng.lognormal(0.0, sigma, size=shape)).astype(np.float32)


def smooth_scene(
    height: int,
    width: int,
    *,
    fov_deg: float = 35.0,
    contrast: float = 0.3,
    perturbation: float = 0.0,
) -> np.ndarray:
    """An analytic scene in cd/m^2, sampled at pixel centres of an H x W frame of ``fov_deg``.

    Low-frequency sinusoids with whole periods across the frame (so the scene is smooth on the
    torus the FFT sees, and has no wrap-around edge) plus a Gaussian blob well inside the frame
    (sigma 3 deg, at least 4.6 sigma from every border). ``contrast`` scales the main grating;
    ``perturbation`` multiplies the scene by ``1 + p sin(2 pi (x / W_deg + 2 y / H_deg))``.
    The same content at any resolution, because it is defined in degrees.
    """
    width_deg = fov_deg
    height_deg = fov_deg * height / width
    y = (np.arange(height) + 0.5) / height * height_deg
    x = (np.arange(width) + 0.5) / width * width_deg
    yy, xx = np.meshgrid(y, x, indexing="ij")
    lum = 100.0 * (
        1.0
        + contrast * np.sin(2 * np.pi * 2 * xx / width_deg) * np.cos(2 * np.pi * yy / height_deg)
        + 0.2 * np.cos(2 * np.pi * 3 * xx / width_deg)
    )
    lum += 80.0 * np.exp(
        -((xx - 0.4 * width_deg) ** 2 + (yy - 0.6 * height_deg) ** 2) / (2 * 3.0**2)
    )
    lum *= 1.0 + perturbation * np.sin(2 * np.pi * (xx / width_deg + 2 * yy / height_deg))
    return lum.astype(np.float32)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh, seeded generator for each test."""
    return np.random.default_rng(SEED)


@pytest.fixture
def hdr_lum(rng) -> np.ndarray:
    """A 48 x 72 lognormal luminance image (cd/m^2), float32."""
    return make_hdr(rng, (48, 72))


@pytest.fixture
def hdr_pair(rng) -> tuple[np.ndarray, np.ndarray]:
    """A reference and a noisy version of it (multiplicative noise, up to +-20%), 48 x 72."""
    ref = make_hdr(rng, (48, 72))
    test = ref * rng.uniform(0.8, 1.2, size=ref.shape).astype(np.float32)
    return ref, test


@pytest.fixture
def hdr_rgb(rng) -> np.ndarray:
    """A 40 x 56 x 3 lognormal linear-RGB image, float32."""
    return make_hdr(rng, (40, 56, 3), sigma=0.7, median=0.5)


@pytest.fixture
def odd_pair(rng) -> tuple[np.ndarray, np.ndarray]:
    """A non-square, odd-sized (37 x 53) reference and a noisy version of it."""
    ref = make_hdr(rng, (37, 53))
    return ref, ref * rng.uniform(0.8, 1.2, size=ref.shape).astype(np.float32)


@pytest.fixture
def scene():
    """The :func:`smooth_scene` factory."""
    return smooth_scene


@pytest.fixture
def make_image():
    """The :func:`make_hdr` factory (pass it a generator and a shape)."""
    return make_hdr
