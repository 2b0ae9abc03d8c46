"""Pooling and the JOD regression of the JOD model.

Pooling (Mantiuk et al. 2024, Sect. 3, pooling), with ``N_p(x) = (sum P(x, p))^(1/p)`` built on
the model's differentiable power ``P(x, p) = (x + eps)^p - eps^p`` (``eps = 1e-5``; the root is
``P(., 1/p)`` too, so ``N_p(0) = 0``):

1. over the pixels of band ``b`` of channel ``c``, normalised by their number ``n``:
   ``Q[c, b] = P(sum P(D, beta) / n, 1 / beta)``, ``beta = 2``;
2. over bands, the base band weighted by ``baseband_weight[c]``, the chromatic channels by
   ``ch_chrom_w``: ``Q_c = N_4(w_c w_b Q[c, :])``;
3. over channels: ``Q = image_int N_4(Q_c)``; ``image_int`` corrects for a still image's
   integration (a single frame).

The JOD regression maps the pooled ``Q`` to the just-objectionable-difference scale:
``JOD = 10 - a Q^e`` (``a = jod_a``, ``e = jod_exp``); below ``Q = 0.1`` it is the tangent line
``10 - a 0.1^(e-1) Q``, so that it has a finite slope at 0. 10 JOD is no visible difference;
each JOD below it is a step that 75% of observers would choose against.

References
----------
.. [1] Mantiuk, R. K., Hanji, P., Ashraf, M., Asano, Y., & Chapiro, A. (2024). ColorVideoVDP: A
   visual difference predictor for image, video and display distortions. ACM Transactions on
   Graphics 43(4), 129. https://doi.org/10.1145/3658144
"""

from __future__ import annotations

import math

import numpy as np

from . import pyramid
from .masking import safe_power
from .parameters import JOD_LINEAR_BELOW_Q, Parameters, default_parameters


def pixel_pool(d: np.ndarray, beta: float) -> np.ndarray:
    """Step 1 for a C x h x w band: ``Q[c]`` per channel, float64 (C,)."""
    flat = d.reshape(d.shape[0], -1)
    out = np.empty(d.shape[0], dtype=np.float64)
    for c in range(d.shape[0]):
        # float32 powers as the model computes them, summed in float64.
        mean = safe_power(flat[c], beta).sum(dtype=np.float64) / flat.shape[1]
        out[c] = _safe_power_scalar(mean, 1.0 / beta)
    return out


def _safe_power_scalar(x: float, p: float) -> float:
    eps = float(np.float32(1e-5))
    return (x + eps) ** p - eps ** p


def norm(x: np.ndarray, p: float, axis: int) -> np.ndarray:
    """``N_p`` along ``axis`` (no normalisation), float64."""
    eps = float(np.float32(1e-5))
    s = (((np.asarray(x, dtype=np.float64) + eps) ** p) - eps ** p).sum(axis=axis)
    return (s + eps) ** (1.0 / p) - eps ** (1.0 / p)


def band_weights(n_channels: int, n_bands: int, params: Parameters) -> np.ndarray:
    """``w_c w_b``: C x B weights of steps 2-3 (chromatic channels, base band)."""
    w = np.ones((n_channels, n_bands))
    w[1:, :] *= params.ch_chrom_w
    w[:, -1] *= np.asarray(params.baseband_weight[:n_channels])
    return w


def pool(q_per_band: np.ndarray, params: Parameters) -> float:
    """Steps 2-3: the pooled ``Q`` of a C x B table of per-band values."""
    w = band_weights(*q_per_band.shape, params)
    q_channel = norm(q_per_band * w, params.beta_sch, axis=1)
    return float(norm(q_channel, params.beta_tch, axis=0)) * params.image_int


def jod_from_q(q, params: Parameters | None = None):
    """The JOD of a pooled ``Q`` (scalar or array, float64); default: the shipped parameters."""
    params = params or default_parameters()
    q = np.asarray(q, dtype=np.float64)
    qt = JOD_LINEAR_BELOW_Q
    slope = params.jod_a * qt ** (params.jod_exp - 1.0)
    out = np.where(q <= qt, 10.0 - slope * q, 10.0 - params.jod_a * np.maximum(q, qt) ** params.jod_exp)
    return float(out) if out.ndim == 0 else out


def q_from_jod(jod: float, params: Parameters | None = None) -> float:
    """The pooled ``Q`` that gives ``jod`` (the inverse of :func:`jod_from_q`; ``jod <= 10``)."""
    params = params or default_parameters()
    deficit = 10.0 - float(jod)
    if not math.isfinite(deficit) or deficit < 0:
        raise ValueError(f"jod must be a finite number at most 10, got {jod!r}")
    qt = JOD_LINEAR_BELOW_Q
    slope = params.jod_a * qt ** (params.jod_exp - 1.0)
    if deficit <= slope * qt:
        return deficit / slope
    return (deficit / params.jod_a) ** (1.0 / params.jod_exp)


def difference_map(d_bands: list, params: Parameters) -> np.ndarray:
    """Per-pixel JOD deficit from the masked differences of every band (3 x h x w each).

    ColorVideoVDP's difference map: each band's ``D`` is pooled across channels at each pixel
    with the weights of steps 2-3 (``N_4``), the bands are recombined as a Laplacian pyramid
    (undoing the doubling of the middle bands), and the result goes through the JOD regression:
    the map is ``10 - JOD`` per pixel, H x W float32.
    """
    n = len(d_bands)
    w = band_weights(d_bands[0].shape[0], n, params) * params.image_int
    p = np.float32(params.beta_tch)
    eps = np.float32(1e-5)
    pooled = []
    for k, d in enumerate(d_bands):
        acc = np.zeros(d.shape[1:], dtype=np.float32)
        for c in range(d.shape[0]):
            acc += safe_power(d[c] * np.float32(w[c, k]), p)
        acc += eps
        np.power(acc, np.float32(1.0) / p, out=acc)
        acc -= np.power(eps, np.float32(1.0) / p)
        acc /= np.float32(pyramid.band_multiplier(k, n))
        pooled.append(acc[None])
    q = pyramid.reconstruct(pooled)[0]
    return (10.0 - jod_from_q(q, params)).astype(np.float32)
