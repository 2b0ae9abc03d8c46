"""An absolute visible error in multiples of the detection threshold: the visibility unit.

The unit
--------
The difference of two images is taken as *contrast* against the luminance the eye is adapted to,
``c(x) = (L_b(x) - L_a(x)) / L_adapt(x)`` (Weber contrast), and filtered by the contrast
sensitivity function of [Daly1993] at that adaptation luminance,

    ``v = F^-1[ S(rho; l, i) F[c] ]``,

``S(rho; l, i) = P ((3.23 (rho^2 i^2)^-0.3)^5 + 1)^-0.2 A_l eps rho exp(-B_l eps rho)
sqrt(1 + 0.06 exp(B_l eps rho))``, ``A_l = 0.801 (1 + 0.7 / l)^-0.2``,
``B_l = 0.3 (1 + 100 / l)^0.15``, ``eps = 0.9``, ``P = 250`` (the CSF of the visible differences
predictor of [Daly1993]; :func:`metric_core.csf.daly`). ``S`` is the reciprocal of the threshold
contrast of a grating of frequency ``rho`` cycles/deg at luminance ``l`` cd/m^2 seen on an image of
``i`` degrees, so ``v`` is in multiples of the threshold: a grating with ``|v| = 1`` is just
visible. A frame's error is the RMS of ``v`` over its pixels (or a Minkowski norm or the maximum
over regions, :func:`pool_regions`); 1 means "at the threshold of visibility".

How it differs from Model 3 ([Rushmeier1995], Sect. 2, eq. (4)) and the relative unit of
:func:`metric_core.relative_error`: eq. (4) is Daly's CSF frozen at 50 cd/m^2 for a 35 deg image,
applied to the amplitude nonlinearity ``L / (L + 12.6 L^0.63)``, and the relative unit divides by
the image's own filtered energy. Here the CSF is evaluated at the adaptation luminance of the
frame or of each pixel (``A_l`` and ``B_l`` fall with ``l``: the eye loses sensitivity, most of
it at high frequencies, in dim light) on contrast, and nothing is normalised, so the same
relative noise is less visible in a dim image, as it is to an observer.

Adaptation (``adaptation=``):

``"frame"``
    One level for the whole frame: its mean displayed luminance (Daly's VDP adapts to the image
    mean).
``"local"``
    Each pixel's own level, a Gaussian average of the displayed luminance of standard deviation
    ``adaptation_sigma_deg`` degrees. The CSF depends on ``l``, so the contrast is filtered at a
    bank of levels half a decade apart spanning the frame's range and each pixel interpolates
    between the two levels around its own, linearly in ``log10 l`` (the approach of Daly's VDP
    for spatially varying adaptation).

Display. The luminance is what a display shows: ``clip(L, black, peak) + reflected``, with the
protocol's display of :mod:`benchmarks.judge` by default (1000 cd/m^2 peak, contrast 1e5, 10 lux
ambient on a screen of reflectivity 0.005). The black level keeps the contrast of black pixels
finite.

Contrast masking (``masking=True``, optional): the signal's own visible contrast raises the
threshold. Its local energy ``m`` (the RMS of the CSF-filtered signal contrast over a Gaussian
window of ``masking_sigma_px``) elevates the threshold by Daly's function
``T_e = (1 + (k1 (k2 m)^s)^b)^(1/b)`` with ``b = 4`` and ``s = 0.7``; for a mask already in
threshold units ``k1 k2^s = 1`` (Daly's 0.0153 x 392.5^0.7 = 1.0006), so ``T_e = (1 + m^(s b))^(1/b)``
and ``v`` is divided by it.

As a frame-to-frame estimate (the progressive loop). Everything above is linear in the
difference ``L_b - L_a`` once the first image's adaptation (and mask) is fixed. So, exactly as for
the relative unit, the error between the frames before and after a pass of ``k`` samples on ``N``,
times ``sqrt(N / k)``, estimates the newer frame's remaining error in this unit
(:func:`visible_error` between two :func:`prepare_visibility` results, newer frame first; per
region :func:`visible_region_error`, then :func:`pool_regions`). No signal correction is needed:
the unit is not relative to the frame's energy.

References
----------
[Daly1993], [Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.fft

from ._features import FFT_WORKERS
from ._validation import as_float_image, check_positive, check_same_shape
from .boundary import mirror_extend
from .csf import daly
from .errormap import pool_tiles
from .geometry import ViewingGeometry, rfft_frequencies
from .luminance import luminance

ADAPTATIONS = ("frame", "local")
POOLINGS = ("rms", "minkowski", "max")

#: Spacing of the adaptation levels of the ``local`` CSF bank, decades.
LEVEL_STEP_DECADES = 0.5
#: Daly's (1993) masking-function exponents: the learning slope s (0.65-1; 0.7 makes his
#: constants k1 k2^s = 1 for a threshold-scaled mask) and the steepness b.
MASKING_SLOPE = 0.7
MASKING_STEEPNESS = 4.0


@dataclass(frozen=True)
class Display:
    """The display the image is seen on: peak, black level and reflected ambient light.

    Attributes
    ----------
    peak_cd_m2 : float
        Peak luminance, cd/m^2; brighter pixels are clipped to it.
    contrast : float
        Peak over black level (black = ``peak_cd_m2 / contrast``).
    ambient_lux : float
        Illuminance of the room on the screen, lux.
    reflectivity : float
        Share of the ambient light the screen reflects (``ambient_lux / pi * reflectivity``
        cd/m^2 is added everywhere).

    The defaults are the protocol of :mod:`benchmarks.judge` (``vvdp_display_photo_eotf(Y_peak=
    1000, contrast=1e5, E_ambient=10)``, ``k_refl = 0.005``).
    """

    peak_cd_m2: float = 1000.0
    contrast: float = 1e5
    ambient_lux: float = 10.0
    reflectivity: float = 0.005

    def __post_init__(self):
        for key in ("peak_cd_m2", "contrast"):
            check_positive(getattr(self, key), name=key)
        for key in ("ambient_lux", "reflectivity"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{key} must be 0 or a positive number, got {value!r}")

    @property
    def black_cd_m2(self) -> float:
        return self.peak_cd_m2 / self.contrast

    @property
    def reflected_cd_m2(self) -> float:
        return self.ambient_lux / math.pi * self.reflectivity

    def show(self, lum_cd_m2: np.ndarray) -> np.ndarray:
        """The luminance the display emits and reflects for scene luminance ``lum_cd_m2``."""
        shown = np.clip(lum_cd_m2, self.black_cd_m2, self.peak_cd_m2)
        return (shown + np.float32(self.reflected_cd_m2)).astype(np.float32)

    def as_dict(self) -> dict:
        return {
            "peak_cd_m2": self.peak_cd_m2,
            "contrast": self.contrast,
            "ambient_lux": self.ambient_lux,
            "reflectivity": self.reflectivity,
        }


@dataclass(frozen=True, eq=False)
class VisibilityFrame:
    """One image prepared for the threshold-scaled error (:func:`prepare_visibility`).

    Attributes
    ----------
    shape : tuple of int
        (H, W).
    geometry : ViewingGeometry
    options : tuple
        Sorted (key, value) pairs of the options used; two frames are comparable only with equal
        options.
    displayed_cd_m2 : ndarray
        H x W float32, the luminance the display shows.
    adaptation_cd_m2 : ndarray
        H x W float32, the adaptation luminance at each pixel (constant for ``"frame"``).
    elevation : ndarray or None
        H x W float32 threshold elevation by contrast masking, or None without masking.
    """

    shape: tuple
    geometry: ViewingGeometry
    options: tuple
    displayed_cd_m2: np.ndarray = field(repr=False)
    adaptation_cd_m2: np.ndarray = field(repr=False)
    elevation: np.ndarray | None = field(default=None, repr=False)

    @property
    def mean_adaptation_cd_m2(self) -> float:
        return float(self.adaptation_cd_m2.mean(dtype=np.float64))


def _choice(name: str, value: str, valid: tuple) -> str:
    if value not in valid:
        raise ValueError(f"unknown {name} '{value}' (valid: {', '.join(valid)})")
    return value


@lru_cache(maxsize=64)
def _daly_grid(shape: tuple, ppd: float, image_deg: float, level_cd_m2: float) -> np.ndarray:
    """Daly's CSF on the rfft2 grid of ``shape`` (float32, read-only)."""
    f_cpd, _ = rfft_frequencies(shape, ppd)
    grid = daly(f_cpd, image_deg=image_deg, adaptation_cd_m2=level_cd_m2).astype(np.float32)
    grid.setflags(write=False)
    return grid


def _levels(adaptation: np.ndarray) -> np.ndarray:
    """Adaptation levels of the CSF bank: half-decade steps covering the map's range."""
    lo, hi = (math.log10(float(v)) for v in (adaptation.min(), adaptation.max()))
    k0 = math.floor(lo / LEVEL_STEP_DECADES)
    k1 = max(math.ceil(hi / LEVEL_STEP_DECADES), k0 + 1)
    return 10.0 ** (np.arange(k0, k1 + 1) * LEVEL_STEP_DECADES)


def _csf_filtered(contrast: np.ndarray, frame: VisibilityFrame) -> np.ndarray:
    """``F^-1[S(rho; l(x), i) F[c]]`` at each pixel's adaptation level, H x W float32.

    A constant adaptation is one filter; a varying one is the bank of :func:`_levels`, each
    pixel weighted by hat functions in ``log10 l`` (linear interpolation between the two levels
    around its own).
    """
    h, w = frame.shape
    # Mirror-extended, so the periodic FFT sees no jump at the frame's edges.
    ext = mirror_extend(contrast)
    spectrum = scipy.fft.rfft2(ext, norm="forward", workers=FFT_WORKERS)
    ppd = frame.geometry.ppd
    image_deg = float(np.sqrt(h * w)) / ppd
    adapt = frame.adaptation_cd_m2
    lo, hi = float(adapt.min()), float(adapt.max())
    if hi <= lo * (1 + 1e-6):
        grid = _daly_grid(ext.shape, ppd, image_deg, lo)
        return scipy.fft.irfft2(spectrum * grid, s=ext.shape, norm="forward", workers=FFT_WORKERS)[
            :h, :w
        ].astype(np.float32)
    levels = _levels(adapt)
    position = (np.log10(adapt) - math.log10(levels[0])) / LEVEL_STEP_DECADES
    out = np.zeros((h, w), dtype=np.float32)
    for j, level in enumerate(levels):
        weight = np.maximum(0.0, 1.0 - np.abs(position - j)).astype(np.float32)
        if not weight.any():
            continue
        grid = _daly_grid(ext.shape, ppd, image_deg, float(level))
        band = scipy.fft.irfft2(spectrum * grid, s=ext.shape, norm="forward", workers=FFT_WORKERS)[
            :h, :w
        ]
        out += weight * band.astype(np.float32)
    return out


def prepare_visibility(
    image,
    *,
    ppd=None,
    fov_deg=None,
    luminance_scale: float = 1.0,
    adaptation: str = "local",
    adaptation_sigma_deg: float = 0.1,
    masking: bool = False,
    masking_sigma_px: float = 2.0,
    display: Display | None = None,
    name: str = "image",
) -> VisibilityFrame:
    """Check an image and prepare it for :func:`visible_error`, once.

    Parameters
    ----------
    image : array_like
        H x W luminance (image units) or H x W x 3 linear RGB (Rec. 709 primaries).
    ppd, fov_deg : float
        Exactly one: pixels per degree of the display, or the life-size horizontal field of view
        in degrees (:class:`metric_core.ViewingGeometry`).
    luminance_scale : float
        cd/m^2 per image unit (this unit is absolute: it matters).
    adaptation : str
        ``"local"`` (default) or ``"frame"`` (see the module docstring).
    adaptation_sigma_deg : float
        Standard deviation of the local adaptation's Gaussian, degrees of visual angle.
    masking : bool
        Divide the visible difference by the threshold elevation of the signal's own contrast.
    masking_sigma_px : float
        Standard deviation of the window over which the mask's energy is averaged, pixels.
    display : Display, optional
        The display model (default :class:`Display`, the judge's protocol).
    """
    lum = luminance(image, luminance_scale=luminance_scale, name=name)
    geometry = ViewingGeometry.resolve(width_px=lum.shape[1], fov_deg=fov_deg, ppd=ppd)
    _choice("adaptation", adaptation, ADAPTATIONS)
    display = Display() if display is None else display
    sigma_deg = check_positive(adaptation_sigma_deg, name="adaptation_sigma_deg")
    mask_sigma = check_positive(masking_sigma_px, name="masking_sigma_px")
    # Imported here, not at the top: only this unit filters in space, and scipy.ndimage's
    # import (0.05 s idle, 0.13 s loaded) counts against a CLI time limit in the other unit too.
    import scipy.ndimage

    shown = display.show(lum)
    if adaptation == "frame":
        adapt = np.full_like(shown, np.float32(shown.mean(dtype=np.float64)))
    else:
        adapt = scipy.ndimage.gaussian_filter(shown, sigma_deg * geometry.ppd, mode="reflect")
        # Gaussian weights are positive, so this only guards rounding below the black level.
        adapt = np.maximum(adapt, np.float32(display.black_cd_m2 + display.reflected_cd_m2))
    options = tuple(
        sorted(
            {
                "adaptation": adaptation,
                "adaptation_sigma_deg": sigma_deg,
                "masking": bool(masking),
                "masking_sigma_px": mask_sigma,
                "display": tuple(sorted(display.as_dict().items())),
            }.items()
        )
    )
    frame = VisibilityFrame(lum.shape, geometry, options, shown, adapt.astype(np.float32))
    if not masking:
        return frame
    signal = _csf_filtered((shown - frame.adaptation_cd_m2) / frame.adaptation_cd_m2, frame)
    energy = scipy.ndimage.gaussian_filter(np.square(signal), mask_sigma, mode="reflect")
    m = np.sqrt(np.maximum(energy, 0.0))
    # Daly's threshold elevation with k1 k2^s = 1 (module docstring).
    s, b = MASKING_SLOPE, MASKING_STEEPNESS
    elevation = np.power(1.0 + np.power(m, s * b), 1.0 / b).astype(np.float32)
    return VisibilityFrame(lum.shape, geometry, options, shown, frame.adaptation_cd_m2, elevation)


def _check_pair(a: VisibilityFrame, b: VisibilityFrame) -> None:
    if not (isinstance(a, VisibilityFrame) and isinstance(b, VisibilityFrame)):
        raise TypeError("pass two frames made by metric_core.prepare_visibility")
    if a.shape != b.shape:
        raise ValueError(f"images differ in shape: {a.shape} vs {b.shape}; resample one first")
    if a.geometry != b.geometry or a.options != b.options:
        raise ValueError(
            "frames were prepared with different viewing geometry or options: "
            "prepare both with the same ppd/fov_deg, adaptation, masking and display"
        )


def visible_contrast(a: VisibilityFrame, b: VisibilityFrame) -> np.ndarray:
    """The signed threshold-scaled difference ``v`` of ``b`` from ``a``, H x W float32.

    ``a``'s adaptation (and mask) is used: pass the reference, or the newer frame, first.
    """
    _check_pair(a, b)
    contrast = (b.displayed_cd_m2 - a.displayed_cd_m2) / a.adaptation_cd_m2
    v = _csf_filtered(contrast, a)
    return v if a.elevation is None else v / a.elevation


def visible_error_map(a: VisibilityFrame, b: VisibilityFrame) -> np.ndarray:
    """``v^2`` at each pixel (threshold units squared), H x W float32; its mean is the RMS^2."""
    return np.square(visible_contrast(a, b))


def visible_region_error(
    a: VisibilityFrame, b: VisibilityFrame, *, tile_px: int = 16
) -> np.ndarray:
    """Each region's RMS visible difference, threshold units (``tile_px`` square regions)."""
    return np.sqrt(pool_tiles(visible_error_map(a, b), tile_px=tile_px))


def pool_regions(region_errors, *, pooling: str = "rms", minkowski_p: float = 4.0) -> float:
    """One number from per-region errors (threshold units).

    ``"rms"``: the root mean square over regions (the frame's RMS for equal regions);
    ``"minkowski"``: ``(mean e^p)^(1/p)``, between the RMS (p = 2) and the worst region
    (p -> inf); ``"max"``: the worst region.
    """
    _choice("pooling", pooling, POOLINGS)
    e = np.asarray(region_errors, dtype=np.float64).ravel()
    if pooling == "max":
        return float(e.max())
    p = 2.0 if pooling == "rms" else check_positive(minkowski_p, name="minkowski_p")
    return float(np.mean(e**p) ** (1.0 / p))


def visible_error(
    a: VisibilityFrame,
    b: VisibilityFrame,
    *,
    pooling: str = "rms",
    tile_px: int = 16,
    minkowski_p: float = 4.0,
) -> float:
    """The visible difference of two prepared frames, in multiples of the threshold.

    ``"rms"`` pools every pixel; ``"minkowski"`` and ``"max"`` pool ``tile_px`` regions
    (:func:`pool_regions`). ``a`` supplies the adaptation: the reference, or the newer frame.
    """
    _choice("pooling", pooling, POOLINGS)
    if pooling == "rms":
        return float(np.sqrt(np.mean(visible_error_map(a, b), dtype=np.float64)))
    return pool_regions(
        visible_region_error(a, b, tile_px=tile_px), pooling=pooling, minkowski_p=minkowski_p
    )


def visible_difference(
    reference,
    test,
    *,
    ppd=None,
    fov_deg=None,
    luminance_scale: float = 1.0,
    pooling: str = "rms",
    tile_px: int = 16,
    **options,
) -> float:
    """Threshold-scaled visible difference of ``test`` from ``reference`` (1 = at threshold).

    ``options`` go to :func:`prepare_visibility` (``adaptation``, ``masking``, ``display``...).
    """
    reference = as_float_image(reference, name="reference")
    test = as_float_image(test, name="test")
    check_same_shape(reference, test)
    kwargs = dict(ppd=ppd, fov_deg=fov_deg, luminance_scale=luminance_scale, **options)
    return visible_error(
        prepare_visibility(reference, name="reference", **kwargs),
        prepare_visibility(test, name="test", **kwargs),
        pooling=pooling,
        tile_px=tile_px,
    )
