"""Contrast masking of the JOD model: ColorVideoVDP's mutual, cross-channel masking.

For one band ([Mantiuk2024], Sect. 3, cross-channel masking; model ``mult-mutual``, cvvdp 0.5.7
``apply_masking_model``):

1. CSF-weighted contrast, per channel ``c``: ``T'_c = T_c S_c g_c``, ``R'_c = R_c S_c g_c``, with
   ``S`` from :mod:`.csf` (at the reference's background) and the channel gains
   ``g = (1, 1.45, 1)`` (cvvdp 0.5.7 code: the gains are in ``apply_masking_model``, not in the
   parameter file). ``T'`` and ``R'`` are in multiples of the detection threshold (masking on
   threshold-scaled contrast, as in the VDP of [Daly1993]).
2. Mutual mask: what test and reference share, ``min(|T'_c|, |R'_c|)``, blurred by a Gaussian of
   ``pu_dilate = 3`` pixels of the band (phase uncertainty: a mask is felt over a neighbourhood,
   not at its zero crossings) and scaled by ``10^mask_c``: ``M_mm,c`` (cvvdp 0.5.7
   ``phase_uncertainty``). Bands of 6 pixels or fewer on a side are not blurred (cvvdp 0.5.7
   code).
3. Cross-channel pooling: ``M_c = sum_k W[k, c] P(M_mm,k, q_k)``, ``W = 2^xcm_weights`` (4 x 4,
   the first three rows and columns used: achromatic, red-green, yellow-violet; cvvdp 0.5.7
   ``mask_pool``).
4. Masked difference: ``D_u,c = P(|T'_c - R'_c|, p) / (1 + M_c)``, soft-clamped:
   ``D_c = D_max D_u,c / (D_max + D_u,c)``, ``D_max = 10^d_max`` (cvvdp 0.5.7 ``clamp_diffs``,
   type ``soft``).

``P(x, p) = (x + eps)^p - eps^p`` with ``eps = 1e-5`` is the model's differentiable power
(cvvdp 0.5.7 code, ``safe_pow``; calibrated with it, so it is kept). The base band is not
masked: ``D_c = |T_c - R_c| S_c`` (cvvdp 0.5.7 ``process_block_of_frames``).

The Gaussian is ColorVideoVDP's: 13 taps (``int(4 sigma) + 1``), ``exp(-x^2 / (2 sigma^2))``
normalised, the band's edges mirrored without repeating the edge sample (cvvdp 0.5.7 code: the
torchvision ``GaussianBlur`` made in ``load_config``).

References
----------
[Mantiuk2024], [Daly1993] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .parameters import CHANNEL_GAIN, POWER_EPSILON, Parameters

EPS = np.float32(POWER_EPSILON)


def safe_power(x: np.ndarray, p: float, *, out: np.ndarray | None = None) -> np.ndarray:
    """``(x + eps)^p - eps^p`` for ``x >= 0`` (in place into ``out`` when given).

    The softened power ``P`` of the module docstring (cvvdp 0.5.7 code, ``safe_pow``).
    """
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


def blurs(shape: tuple, params: Parameters) -> bool:
    """Whether a band of ``shape`` (C x h x w) gets the phase-uncertainty blur (step 2)."""
    pad = int(params.pu_dilate_px * 2)
    return params.pu_dilate_px > 0 and shape[1] > pad and shape[2] > pad


def phase_uncertainty(
    m: np.ndarray, params: Parameters, *, blur: bool | None = None, rows: slice = slice(None)
) -> np.ndarray:
    """Step 2's blur and gain of a C x h x w stack; returns the rows ``rows`` of the result.

    ``blur`` defaults to :func:`blurs` of ``m``'s shape; a strip of a band passes the band's
    answer, and ``rows`` its own rows within the strip and its halo (the vertical blur reads
    ``len(kernel) // 2`` rows either side).
    """
    if blur is None:
        blur = blurs(m.shape, params)
    gain = np.float32(10.0**params.mask_c)
    if not blur:
        return m[:, rows] * gain
    # Here, not at the top: importing metric_core stays free of scipy.ndimage (a plain render
    # with the relative unit never loads it; tests/test_cli_startup_imports.py).
    import scipy.ndimage

    k = gaussian_kernel(params.pu_dilate_px)
    out = np.empty_like(m[:, rows])
    for c in range(m.shape[0]):
        # "mirror": d c b | a b c d | c b a, the reflection that does not repeat the edge.
        tmp = scipy.ndimage.correlate1d(m[c], k * gain, axis=0, mode="mirror")[rows]
        scipy.ndimage.correlate1d(tmp, k, axis=1, mode="mirror", output=out[c])
    return out


def cross_channel_weights(params: Parameters, n_channels: int = 3) -> np.ndarray:
    """``W[k, c] = 2^xcm_weights[4k + c]``: how much channel ``k`` masks channel ``c``."""
    w = 2.0 ** np.asarray(params.xcm_weights_log2, dtype=np.float64).reshape(4, 4)
    return w[:n_channels, :n_channels].astype(np.float32)


def weighted_contrast(band: np.ndarray, s: np.ndarray, *, channel: int | None = None) -> np.ndarray:
    """Step 1: ``band_c S_c g_c``, 3 x h x w float32 (a new array); with ``channel``, of that
    channel alone (``band`` and ``s`` h x w)."""
    out = band * s
    if channel is not None:
        if CHANNEL_GAIN[channel] != 1.0:
            out *= np.float32(CHANNEL_GAIN[channel])
        return out
    for c, g in enumerate(CHANNEL_GAIN):
        if g != 1.0:
            out[c] *= np.float32(g)
    return out


def masked_difference(
    t_band: np.ndarray,
    s: np.ndarray,
    r_w: np.ndarray,
    r_abs: np.ndarray,
    params: Parameters,
    *,
    rows: tuple | None = None,
    blur: bool | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Steps 1-4 for one band: the soft-clamped masked difference ``D``, 3 x h x w float32.

    ``t_band`` is the test's contrast band, ``s`` the CSF sensitivity, ``r_w`` the reference's
    CSF-weighted contrast (step 1) and ``r_abs`` its ``|r_w|`` (kept with a prepared reference).
    ``rows = (a, b)`` computes the rows ``a:b`` only (a strip; ``blur`` then says whether the
    whole band is blurred), reading the ``len(kernel) // 2`` rows either side it needs. ``out``
    (3 x (b - a) x w float32), when given, receives ``D``.
    """
    h = t_band.shape[1]
    a, b = (0, h) if rows is None else rows
    if blur is None:
        blur = blurs(t_band.shape, params)
    halo = len(gaussian_kernel(params.pu_dilate_px)) // 2 if blur else 0
    a0, b0 = max(0, a - halo), min(h, b + halo)
    inner = slice(a - a0, b - a0)
    t_w = weighted_contrast(t_band[:, a0:b0], s[:, a0:b0])
    diff = np.subtract(t_w[:, inner], r_w[:, a:b], out=out)
    np.abs(diff, out=diff)
    np.abs(t_w, out=t_w)
    # Step 2, the mutual mask min(|T'|, |R'|), blurred (cvvdp 0.5.7 apply_masking_model).
    mutual = np.minimum(t_w, r_abs[:, a0:b0], out=t_w)
    mutual = phase_uncertainty(mutual, params, blur=blur, rows=inner)
    n = mutual.shape[0]
    for c in range(n):
        safe_power(mutual[c], params.mask_q[c], out=mutual[c])
    # Step 3, cross-channel pooling of the mask (cvvdp 0.5.7 mask_pool).
    w = cross_channel_weights(params, n)
    mask = np.empty_like(mutual)
    for c in range(n):
        np.multiply(mutual[0], w[0, c], out=mask[c])
        for k in range(1, n):
            mask[c] += w[k, c] * mutual[k]
    del mutual
    # Step 4, the masked difference and its soft clamp (cvvdp 0.5.7 apply_masking_model).
    d = safe_power(diff, params.mask_p, out=diff)
    mask += np.float32(1.0)
    d /= mask
    return soft_clamp(d, params, out=d)


def soft_clamp(d: np.ndarray, params: Parameters, *, out: np.ndarray | None = None) -> np.ndarray:
    """Step 4's clamp ``D_max d / (D_max + d)``, ``D_max = 10^d_max``."""
    d_max = np.float32(10.0**params.d_max_log10)
    denom = np.add(d, d_max)
    out = np.multiply(d, d_max, out=out)
    out /= denom
    return out


def baseband_difference(t: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The base band's unmasked difference ``|T - R| S`` (S per channel, broadcast)."""
    d = np.abs(t - r)
    d *= s.reshape((-1,) + (1,) * (d.ndim - 1)) if s.ndim == 1 else s
    return d
