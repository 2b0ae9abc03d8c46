"""The contrast pyramid of the JOD model: a decimated Laplacian pyramid of Weber contrast.

Decomposition ([BurtAdelson1983], the pyramid ColorVideoVDP uses; [Mantiuk2024], Sect. 3,
multi-scale decomposition). Each Gaussian level is the one above blurred by the 5-tap
kernel ``w = (1/4 - a/2, 1/4, a, 1/4, 1/4 - a/2)``, ``a = 0.4``, along rows then columns, and
kept at every second sample (``reduce``); ``expand`` is the transpose: zeros interleaved, the
same kernel times 2. Band ``k`` is ``G_k - expand(G_{k+1})``; the last band is the coarsest
Gaussian level itself (the base band): cvvdp 0.5.7 ``lpyr_dec.get_kernels``,
``gausspyr_reduce``, ``gausspyr_expand``, ``laplacian_pyramid_dec``. The frame's edges are
mirrored about the edge sample's outer side (``x[-1] = x[0]``, ``x[-2] = x[1]``; cvvdp 0.5.7
code, the padding of ``gausspyr_reduce`` and ``interleave_zeros_and_pad``).

Bands and frequencies. Band ``k`` is read at ``rho_k`` cycles/deg: ``rho_0 = ppd / 2`` and
``rho_k = 0.3228 ppd / 2^k`` for the others, as many bands as have ``rho > 0.2`` cycles/deg
(plus one), at most ``floor(log2(min(H, W)))`` in all (cvvdp 0.5.7 ``lpyr_dec.__init__``); the
base band is read at 0.1 cycles/deg (cvvdp 0.5.7 ``process_block_of_frames``).

Contrast (ColorVideoVDP's ``weber_g1``). Every band of every channel is divided by the
achromatic luminance of the same image blurred one level coarser, ``L_bkg = max(expand(G_{k+1})
achromatic, 0.01)``, and clamped at 1000; the base band is divided by the mean of its own
achromatic level. Test and reference each use their own background; the CSF reads the
reference's (:mod:`.csf`): cvvdp 0.5.7 ``weber_contrast_pyr.decompose``. The bands between the
first and the base band are then doubled: ColorVideoVDP reads a decimated band at twice its
amplitude there (cvvdp 0.5.7 ``lpyr_dec.get_band``).

cvvdp 0.5.7's edge rule, reproduced (cvvdp 0.5.7 code, ``gausspyr_reduce``). Along columns,
ColorVideoVDP's ``reduce`` picks the right-edge term by the parity of the *row* count, not the
column count. Where the two parities differ (e.g. a 240 x 135 level of a 1920 x 1080 image) the last
column of the next level is weighted 1.25 (odd rows, even columns) or 0.75 (even rows, odd columns)
instead of 1. The difference is the same for test and reference and small, but it is part of the
numbers this model must match, so :func:`reduce` keeps it (``cvvdp_edge=False`` gives the symmetric
rule).

References
----------
[BurtAdelson1983], [Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np

from .parameters import BACKGROUND_MIN_CD_M2, CONTRAST_MAX

#: Burt & Adelson's kernel parameter ``a`` (0.4: close to a Gaussian).
KERNEL_A = 0.4
KERNEL = np.array(
    [0.25 - KERNEL_A / 2, 0.25, KERNEL_A, 0.25, 0.25 - KERNEL_A / 2], dtype=np.float32
)
#: Bands read below this frequency (cycles/deg) are not decomposed further.
MIN_FREQUENCY_CPD = 0.2
#: Frequency of the second band relative to ``ppd / 2``.
BAND_STEP = 0.3228
#: The frequency the base band is read at, cycles/deg.
BASEBAND_FREQUENCY_CPD = 0.1


def band_count(height_px: int, width_px: int, ppd: float) -> int:
    """How many bands (base band included) the pyramid of an image has."""
    # cvvdp 0.5.7 lpyr_dec.__init__: bands down to MIN_FREQUENCY_CPD, one more, within the levels.
    max_levels = int(math.floor(math.log2(min(height_px, width_px)))) - 1
    freqs = np.concatenate([[1.0], BAND_STEP * 2.0 ** -np.arange(14.0)]) * ppd / 2.0
    low = np.nonzero(freqs <= MIN_FREQUENCY_CPD)[0]
    max_band = max_levels if low.size == 0 else int(low[0])
    return int(np.clip(max_band + 1, 0, max_levels)) + 1


def band_frequencies_cpd(height_px: int, width_px: int, ppd: float) -> tuple:
    """The frequency each band is read at, cycles/deg, finest first; the last is the base band."""
    n = band_count(height_px, width_px, ppd)
    freqs = [ppd / 2.0] + [BAND_STEP * 2.0**-k * ppd / 2.0 for k in range(n - 2)]
    return tuple(freqs) + (BASEBAND_FREQUENCY_CPD,)


def _along(axis: int, sl: slice) -> tuple:
    """An index that slices ``axis`` of a C x H x W stack."""
    return (slice(None),) * axis + (sl,)


def _reduce_axis(x: np.ndarray, axis: int, last_odd: bool) -> np.ndarray:
    """Blur by :data:`KERNEL` and keep every second sample along ``axis`` (1 or 2 of C x H x W).

    ``last_odd`` selects the right-edge mirror: for an odd length it mirrors ``x[n] = x[n-1]``,
    ``x[n+1] = x[n-2]``; for an even one ``x[n] = x[n-1]``. It is the length's own parity except
    where cvvdp's edge rule is reproduced (module docstring).
    """
    n = x.shape[axis]
    m = (n + 1) // 2
    shape = list(x.shape)
    shape[axis] = n + 4
    xp = np.zeros(shape, dtype=np.float32)
    at = lambda sl: _along(axis, sl)  # noqa: E731
    xp[at(slice(2, n + 2))] = x
    xp[at(slice(1, 2))] = x[at(slice(0, 1))]
    xp[at(slice(0, 1))] = x[at(slice(1, 2))]
    extra = None
    if last_odd and n % 2:
        xp[at(slice(n + 2, n + 3))] = x[at(slice(n - 1, n))]
        xp[at(slice(n + 3, n + 4))] = x[at(slice(n - 2, n - 1))]
    elif last_odd:  # even length read as odd: cvvdp adds K3 x[n-1] + K4 x[n-2] to the last sample
        xp[at(slice(n + 2, n + 3))] = x[at(slice(n - 2, n - 1))]
        extra = KERNEL[3] * x[at(slice(n - 1, n))]
    elif n % 2:  # odd length read as even: cvvdp adds K4 x[n-1] alone
        xp[at(slice(n + 3, n + 4))] = x[at(slice(n - 1, n))]
    else:
        xp[at(slice(n + 2, n + 3))] = x[at(slice(n - 1, n))]
    tap = lambda k: xp[at(slice(k, k + 2 * m - 1, 2))]  # noqa: E731
    # The kernel is symmetric (K0 = K4, K1 = K3): two adds save two multiplies.
    y = tap(0) + tap(4)
    y *= KERNEL[0]
    y += KERNEL[2] * tap(2)
    odd = tap(1) + tap(3)
    odd *= KERNEL[1]
    y += odd
    if extra is not None:
        y[at(slice(m - 1, m))] += extra
    return y


def reduce(x: np.ndarray, *, cvvdp_edge: bool = True) -> np.ndarray:
    """The next Gaussian level of a C x H x W float32 stack: C x ceil(H/2) x ceil(W/2)."""
    rows_odd = bool(x.shape[1] % 2)
    y = _reduce_axis(x, 1, rows_odd)
    # The columns' edge mirror follows the row parity: cvvdp 0.5.7 code (module docstring).
    return _reduce_axis(y, 2, rows_odd if cvvdp_edge else bool(x.shape[2] % 2))


def _expand_axis(x: np.ndarray, n: int, axis: int) -> np.ndarray:
    """Upsample ``x`` to length ``n`` along ``axis``: interleaved zeros, filtered by 2 x KERNEL.

    In polyphase form, with the coarse samples mirrored (``x[-1] = x[0]``, ``x[m] = x[m-1]``):
    ``y[2i] = 2 (K0 x[i-1] + K2 x[i] + K4 x[i+1])``, ``y[2i+1] = 2 (K1 x[i] + K3 x[i+1])``.
    """
    m = x.shape[axis]
    at = lambda sl: _along(axis, sl)  # noqa: E731
    shape = list(x.shape)
    shape[axis] = m + 2
    xe = np.empty(shape, dtype=np.float32)
    xe[at(slice(1, m + 1))] = x
    xe[at(slice(0, 1))] = x[at(slice(0, 1))]
    xe[at(slice(m + 1, m + 2))] = x[at(slice(m - 1, m))]
    k2 = 2 * KERNEL
    shape[axis] = n
    out = np.empty(shape, dtype=np.float32)
    n_even, n_odd = (n + 1) // 2, n // 2
    even = out[at(slice(0, None, 2))]
    np.add(xe[at(slice(0, n_even))], xe[at(slice(2, n_even + 2))], out=even)
    even *= k2[0]  # K0 = K4
    even += k2[2] * xe[at(slice(1, n_even + 1))]
    odd = out[at(slice(1, None, 2))]
    np.add(xe[at(slice(1, n_odd + 1))], xe[at(slice(2, n_odd + 2))], out=odd)
    odd *= k2[1]  # K1 = K3
    return out


def expand(x: np.ndarray, shape: tuple) -> np.ndarray:
    """Expand a C x h x w level to C x H x W (``shape`` = (H, W); h = ceil(H/2), w = ceil(W/2))."""
    return _expand_axis(_expand_axis(x, shape[0], 1), shape[1], 2)


def gaussian_pyramid(x: np.ndarray, levels: int) -> list:
    """``levels`` Gaussian levels of a C x H x W stack, the image itself first."""
    pyr = [x]
    for _ in range(levels - 1):
        pyr.append(reduce(pyr[-1]))
    return pyr


def laplacian_pyramid(x: np.ndarray, levels: int) -> list:
    """The Laplacian bands of a C x H x W stack (finest first, the base band last)."""
    g = gaussian_pyramid(x, levels)
    # [BurtAdelson1983]: band k = G_k - expand(G_{k+1}); the coarsest Gaussian level is the base.
    return [g[k] - expand(g[k + 1], g[k].shape[1:]) for k in range(levels - 1)] + [g[-1]]


def reconstruct(bands: list) -> np.ndarray:
    """The image whose Laplacian bands are ``bands`` (the inverse of :func:`laplacian_pyramid`)."""
    image = bands[-1]
    for band in reversed(bands[:-1]):
        image = expand(image, band.shape[1:]) + band
    return image


def band_multiplier(k: int, n_bands: int) -> float:
    """2 for the bands between the first and the base band, 1 for those two (module docstring)."""
    return 1.0 if k in (0, n_bands - 1) else 2.0


def _channel_levels(x: np.ndarray, n_bands: int) -> tuple:
    """One channel's Laplacian layers and the blurred levels they are taken against."""
    g = gaussian_pyramid(x, n_bands)
    blurred = [expand(g[k + 1], g[k].shape[1:]) for k in range(n_bands - 1)]
    layers = [g[k] - blurred[k] for k in range(n_bands - 1)] + [g[-1]]
    return layers, blurred


def contrast_pyramid(dkl: np.ndarray, n_bands: int, *, log_background: bool = True) -> tuple:
    """Weber-contrast bands of a 3 x H x W DKL image, and each band's log10 background.

    Returns
    -------
    bands : list of ndarray
        ``n_bands`` arrays, 3 x h_k x w_k float32: each channel's band over the achromatic
        background, clamped at 1000, times :func:`band_multiplier`.
    log_background : list or None
        log10 of the achromatic background, cd/m^2: h_k x w_k float32 per band, and for the base
        band a 0-d array (the mean of its level); None unless ``log_background``.
    """
    from ._parallel import run_all

    # The channels decompose independently (one task each); they meet at the background.
    levels = run_all(lambda c: _channel_levels(dkl[c : c + 1], n_bands), range(dkl.shape[0]))
    background = [np.maximum(b[0], np.float32(BACKGROUND_MIN_CD_M2)) for b in levels[0][1]]
    base = levels[0][0][-1][0]
    mean = np.float32(np.maximum(base, np.float32(BACKGROUND_MIN_CD_M2)).mean(dtype=np.float64))

    shapes = [layer.shape[1:] for layer in levels[0][0]]
    bands = [np.empty((dkl.shape[0],) + shape, dtype=np.float32) for shape in shapes]

    def contrast(c: int) -> None:
        # Weber contrast, clamped, doubled in the middle bands (module docstring; cvvdp 0.5.7
        # weber_contrast_pyr.decompose, lpyr_dec.get_band).
        for k, layer in enumerate(levels[c][0]):
            last = k == n_bands - 1
            band = bands[k][c]
            np.divide(layer[0], mean if last else background[k], out=band)
            np.minimum(band, np.float32(CONTRAST_MAX), out=band)
            mul = band_multiplier(k, n_bands)
            if mul != 1.0:
                band *= np.float32(mul)

    run_all(contrast, range(dkl.shape[0]))
    if not log_background:
        return bands, None
    log_bkg = [np.log10(b) for b in background]
    log_bkg.append(np.log10(np.asarray(mean, dtype=np.float32)))
    return bands, log_bkg
