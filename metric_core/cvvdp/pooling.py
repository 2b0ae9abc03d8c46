"""Pooling and the JOD regression of the JOD model.

Pooling ([Mantiuk2024], Sect. 3, pooling), with ``N_p(x) = (sum P(x, p))^(1/p)`` built on
the model's differentiable power ``P(x, p) = (x + eps)^p - eps^p`` (``eps = 1e-5``; the root is
``P(., 1/p)`` too, so ``N_p(0) = 0``; cvvdp 0.5.7 code, ``lp_norm`` with a tensor exponent):

1. over the pixels of band ``b`` of channel ``c``, normalised by their number ``n``:
   ``Q[c, b] = P(sum P(D, beta) / n, 1 / beta)``, ``beta = 2`` (cvvdp 0.5.7
   ``process_block_of_frames``);
2. over bands, the base band weighted by ``baseband_weight[c]``, the chromatic channels by
   ``ch_chrom_w``: ``Q_c = N_4(w_c w_b Q[c, :])``;
3. over channels: ``Q = image_int N_4(Q_c)``; ``image_int`` corrects for a still image's
   integration (a single frame). Steps 2-3: cvvdp 0.5.7 ``do_pooling_and_jods``.

The JOD regression maps the pooled ``Q`` to the just-objectionable-difference scale:
``JOD = 10 - a Q^e`` (``a = jod_a``, ``e = jod_exp``; cvvdp 0.5.7 ``met2jod``). Below ``Q = 0.1``
it is the chord ``10 - a 0.1^(e-1) Q`` from 10 at ``Q = 0`` to the power law at ``Q = 0.1``
(cvvdp 0.5.7 code), so that its slope at 0 is finite; the chord is continuous with the power law
but not its tangent (its slope is ``1/e``, 1.08 times the power law's at 0.1). 10 JOD is no
visible difference;
each JOD below it is a step that 75% of observers would choose against.

References
----------
[Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np

from . import pyramid
from .masking import safe_power
from .parameters import JOD_LINEAR_BELOW_Q, Parameters, default_parameters


def power_sums(d: np.ndarray, beta: float) -> np.ndarray:
    """Per channel, ``sum P(D, beta)`` over the pixels of a C x h x w array (float64 (C,)).

    Step 1's sum, which strips of a band add up; ``P`` in float32 as the model computes it.
    """
    flat = d.reshape(d.shape[0], -1)
    return np.array([safe_power(flat[c], beta).sum(dtype=np.float64) for c in range(flat.shape[0])])


def pixel_pool_from_sums(sums: np.ndarray, n_pixels: int, beta: float) -> np.ndarray:
    """Step 1 from :func:`power_sums` over ``n_pixels``: ``Q[c] = P(sum / n, 1 / beta)``."""
    return np.array([safe_power_scalar(v / n_pixels, 1.0 / beta) for v in sums])


def pixel_pool(d: np.ndarray, beta: float) -> np.ndarray:
    """Step 1 for a C x h x w band: ``Q[c]`` per channel, float64 (C,)."""
    return pixel_pool_from_sums(power_sums(d, beta), d.shape[1] * d.shape[2], beta)


def safe_power_scalar(x: float, p: float) -> float:
    """``P(x, p) = (x + eps)^p - eps^p`` of one number, float64 (eps the float32 1e-5)."""
    eps = float(np.float32(1e-5))
    return (x + eps) ** p - eps**p


def norm(x: np.ndarray, p: float, axis: int) -> np.ndarray:
    """``N_p`` along ``axis`` (no normalisation), float64."""
    eps = float(np.float32(1e-5))
    s = (((np.asarray(x, dtype=np.float64) + eps) ** p) - eps**p).sum(axis=axis)
    return (s + eps) ** (1.0 / p) - eps ** (1.0 / p)


def band_weights(n_channels: int, n_bands: int, params: Parameters) -> np.ndarray:
    """``w_c w_b``: C x B weights of steps 2-3 (chromatic channels, base band)."""
    w = np.ones((n_channels, n_bands))
    w[1:, :] *= params.ch_chrom_w
    w[:, -1] *= np.asarray(params.baseband_weight[:n_channels])
    return w


def pool(q_per_band: np.ndarray, params: Parameters) -> float:
    """Steps 2-3: the pooled ``Q`` of a C x B table of per-band values."""
    # Steps 2-3 (module docstring; cvvdp 0.5.7 do_pooling_and_jods).
    w = band_weights(*q_per_band.shape, params)
    q_channel = norm(q_per_band * w, params.beta_sch, axis=1)
    return float(norm(q_channel, params.beta_tch, axis=0)) * params.image_int


def jod_from_q(q, params: Parameters | None = None):
    """The JOD of a pooled ``Q`` (scalar or array, float64); default: the shipped parameters."""
    params = params or default_parameters()
    q = np.asarray(q, dtype=np.float64)
    # The regression and its chord below JOD_LINEAR_BELOW_Q (module docstring; cvvdp 0.5.7 met2jod).
    qt = JOD_LINEAR_BELOW_Q
    slope = params.jod_a * qt ** (params.jod_exp - 1.0)
    above = 10.0 - params.jod_a * np.maximum(q, qt) ** params.jod_exp
    out = np.where(q <= qt, 10.0 - slope * q, above)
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
    the map is ``10 - JOD`` per pixel, H x W float32 (cvvdp 0.5.7 ``process_block_of_frames``
    with ``heatmap="raw"``, which stores ``(10 - JOD) / 10``).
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
