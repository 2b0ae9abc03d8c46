"""Denoisers with known behaviour, for the logic of the estimators and the stop (in addition to
real OIDN): a Gaussian blur (linear, so Stein's identity holds exactly), the identity, and an
oracle that returns the clean image plus a known bias."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter


class BlurDenoiser:
    """A separable Gaussian blur of ``sigma_px`` pixels; feature buffers are ignored."""

    name = "blur"
    version = "test"

    def __init__(self, sigma_px: float = 1.0):
        self.sigma_px = float(sigma_px)
        self.calls = 0

    def settings(self) -> dict:
        return {"sigma_px": self.sigma_px}

    def denoise(self, color, *, albedo=None, normal=None):
        self.calls += 1
        color = np.asarray(color, np.float32)
        return gaussian_filter(color, (self.sigma_px, self.sigma_px, 0), mode="reflect")


class IdentityDenoiser(BlurDenoiser):
    """Returns its input: the denoised error is the noisy one, with no bias."""

    name = "identity"

    def denoise(self, color, *, albedo=None, normal=None):
        self.calls += 1
        return np.array(color, np.float32)


class OracleDenoiser(BlurDenoiser):
    """Returns ``clean * (1 + gain)`` whatever the input: no noise left, a known bias."""

    name = "oracle"

    def __init__(self, clean, *, gain: float = 0.0):
        super().__init__(0.0)
        self.clean = np.asarray(clean, np.float32)
        self.gain = float(gain)

    def denoise(self, color, *, albedo=None, normal=None):
        self.calls += 1
        return (self.clean * (1 + self.gain)).astype(np.float32)
