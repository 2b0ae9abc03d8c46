"""Contrast masking of the JOD model: ColorVideoVDP's mutual, cross-channel masking.

For one band (Mantiuk et al. 2024, Sect. 3, cross-channel masking; model ``mult-mutual``):

1. CSF-weighted contrast, per channel ``c``: ``T'_c = T_c S_c g_c``, ``R'_c = R_c S_c g_c``, with
   ``S`` from :mod:`.csf` (at the reference's background) and the channel gains
   ``g = (1, 1.45, 1)``. ``T'`` and ``R'`` are in multiples of the detection threshold.
2. Mutual mask: what test and reference share, ``min(|T'_c|, |R'_c|)``, blurred by a Gaussian of
   ``pu_dilate = 3`` pixels of the band (phase uncertainty: a mask is felt over a neighbourhood,
   not at its zero crossings) and scaled by ``10^mask_c``: ``M_mm,c``. Bands of 6 pixels or fewer
   on a side are not blurred.
3. Cross-channel pooling: ``M_c = sum_k W[k, c] P(M_mm,k, q_k)``, ``W = 2^xcm_weights`` (4 x 4,
   the first three rows and columns used: achromatic, red-green, yellow-violet).
4. Masked difference: ``D_u,c = P(|T'_c - R'_c|, p) / (1 + M_c)``, soft-clamped:
   ``D_c = D_max D_u,c / (D_max + D_u,c)``, ``D_max = 10^d_max``.

``P(x, p) = (x + eps)^p - eps^p`` with ``eps = 1e-5`` is the model's differentiable power
(calibrated with it, so it is kept). The base band is not masked: ``D_c = |T_c - R_c| S_c``.

The Gaussian is ColorVideoVDP's: 13 taps (``int(4 sigma) + 1``), ``exp(-x^2 / (2 sigma^2))``
normalised, the band's edges mirrored without repeating the edge sample.

References
----------
.. [1] Mantiuk, R. K., Hanji, P., Ashraf, M., Asano, Y., & Chapiro, A. (2024). ColorVideoVDP: A
   visual difference predictor for image, video and display distortions. ACM Transactions on
   Graphics 43(4), 129. https://doi.org/10.1145/3658144
.. [2] Daly, S. (1993). The visible differences predictor: an algorithm for the assessment of
   image fidelity. In A. B. Watson (Ed.), Digital Images and Human Vision (pp. 179-206). MIT
   Press. (Masking on perceptually normalised contrast; phase uncertainty.)
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.ndimage

from .parameters import CHANNEL_GAIN, POWER_EPSILON, Parameters

EPS = np.float32(POWER_EPSILON)


def safe_power(x: np.ndarray, p: float, *, out: np.ndarray | None = None) -> np.ndarray:
    """``(x + eps)^p - eps^p`` for ``x >= 0`` (in place into ``out`` when given)."""
    p32 = np.float32(p)
    y = np.add(x, EPS, out=out)
    np.power(y, p32, out=y)
    y -= np.power(EPS, p32)
    return y


@lru_cache(maxsize=8)
def gaussian_kernel(sigma_px: float) -> np.ndarray:
    """ColorVideoVDP's phase-uncertainty kernel: ``int(4 sigma) + 1`` taps, normalised."""
    size = int(sigma_px * 4) + 1
    half = (size - 1) / 2.0
    x = np.linspace(-half, half, size, dtype=np.float32)
    k = np.exp(np.float32(-0.5) * (x / np.float32(sigma_px)) ** 2)
    k = (k / k.sum()).astype(np.float32)
    k.setflags(write=False)
    return k


def phase_uncertainty(m: np.ndarray, params: Parameters) -> np.ndarray:
    """Step 2's blur and gain, in place on a C x h x w float32 stack (returned)."""
    sigma = params.pu_dilate_px
    pad = int(sigma * 2)
    if sigma > 0 and m.shape[1] > pad and m.shape[2] > pad:
        k = gaussian_kernel(sigma)
        for c in range(m.shape[0]):
            # "mirror": d c b | a b c d | c b a, the reflection that does not repeat the edge.
            tmp = scipy.ndimage.correlate1d(m[c], k, axis=0, mode="mirror")
            scipy.ndimage.correlate1d(tmp, k, axis=1, mode="mirror", output=m[c])
    m *= np.float32(10.0 ** params.mask_c)
    return m


def cross_channel_weights(params: Parameters, n_channels: int = 3) -> np.ndarray:
    """``W[k, c] = 2^xcm_weights[4k + c]``: how much channel ``k`` masks channel ``c``."""
    w = 2.0 ** np.asarray(params.xcm_weights_log2, dtype=np.float64).reshape(4, 4)
    return w[:n_channels, :n_channels].astype(np.float32)


def weighted_contrast(band: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Step 1: ``band_c S_c g_c``, 3 x h x w float32 (a new array)."""
    out = band * s
    for c, g in enumerate(CHANNEL_GAIN):
        if g != 1.0:
            out[c] *= np.float32(g)
    return out


def masked_difference(t_w: np.ndarray, r_w: np.ndarray, r_abs: np.ndarray,
                      params: Parameters) -> np.ndarray:
    """Steps 2-4 for one band: the soft-clamped masked difference ``D``, 3 x h x w float32.

    ``t_w``, ``r_w`` are the CSF-weighted contrasts of test and reference (step 1) and ``r_abs``
    is ``|r_w|`` (kept with a prepared reference). ``t_w`` is overwritten.
    """
    n = t_w.shape[0]
    diff = np.subtract(t_w, r_w)
    np.abs(diff, out=diff)
    np.abs(t_w, out=t_w)
    mutual = np.minimum(t_w, r_abs, out=t_w)
    phase_uncertainty(mutual, params)
    np.abs(mutual, out=mutual)
    for c in range(n):
        safe_power(mutual[c], params.mask_q[c], out=mutual[c])
    w = cross_channel_weights(params, n)
    mask = np.empty_like(mutual)
    for c in range(n):
        np.multiply(mutual[0], w[0, c], out=mask[c])
        for k in range(1, n):
            mask[c] += w[k, c] * mutual[k]
    del mutual
    d = safe_power(diff, params.mask_p, out=diff)
    mask += np.float32(1.0)
    d /= mask
    return soft_clamp(d, params, out=d)


def soft_clamp(d: np.ndarray, params: Parameters, *, out: np.ndarray | None = None) -> np.ndarray:
    """Step 4's clamp ``D_max d / (D_max + d)``, ``D_max = 10^d_max``."""
    d_max = np.float32(10.0 ** params.d_max_log10)
    denom = np.add(d, d_max)
    out = np.multiply(d, d_max, out=out)
    out /= denom
    return out


def baseband_difference(t: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The base band's unmasked difference ``|T - R| S`` (S per channel, broadcast)."""
    d = np.abs(t - r)
    d *= s.reshape((-1,) + (1,) * (d.ndim - 1)) if s.ndim == 1 else s
    return d
