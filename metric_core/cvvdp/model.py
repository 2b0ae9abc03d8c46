"""The JOD model: ColorVideoVDP's still-image path, prepared once per reference.

One judgement, stage by stage (each stage's module cites its part of [Mantiuk2024]):

1. :mod:`.display`: linear RGB times ``luminance_scale`` -> the light the display shows, cd/m^2;
2. :mod:`.colour`: -> DKL achromatic, red-green and yellow-violet channels;
3. :mod:`.pyramid`: -> Weber-contrast bands of a Laplacian pyramid;
4. :mod:`.csf`: castleCSF sensitivity of each band at the reference's local background;
5. :mod:`.masking`: -> the masked difference ``D`` of each band and channel;
6. :mod:`.pooling`: -> per-band values ``Q[c, b]``, the pooled ``Q``, and the JOD.

Everything up to the reference's CSF-weighted contrast depends on the reference alone, so
:meth:`JodModel.prepare` does it once and :meth:`JodModel.score` scores any number of test images
against it (the progressive loop scores a new frame at every pass).

References
----------
[Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _parallel, colour, csf, masking, pooling, pyramid, tiles
from .display import Display, check_ppd, check_scale, displayed_rgb, image_rgb
from .parameters import Parameters, default_parameters

#: Rows of a band per task: strips small enough to stay in a core's cache, large enough that
#: the blur's halo (6 rows either side) costs little. Fixed, so results do not depend on threads.
ROWS_PER_STRIP = 64


@dataclass(frozen=True)
class JodResult:
    """One judged pair: the JOD and what it was pooled from, with every parameter used.

    Attributes
    ----------
    jod : float
        Quality in JOD: 10 is no visible difference from the reference, each unit below one
        just-objectionable difference.
    q : float
        The pooled difference before the JOD regression (``jod = jod_from_q(q)``); 0 for
        identical images.
    q_per_band : ndarray
        3 x B, read-only: each channel's (achromatic, red-green, yellow-violet) pooled difference
        per band, finest first, the base band last, before the band and channel weights.
    band_frequencies_cpd : tuple of float
        The frequency each band was read at, cycles/deg (the base band's is 0.1).
    height_px, width_px : int
    ppd : float
        Pixels per visual degree.
    luminance_scale : float
        cd/m^2 per image unit.
    display : Display
        The display photometry (peak, contrast, ambient, reflectivity).
    parameters : Parameters
        The calibrated model (``cvvdp_mult_mutual`` of cvvdp 0.5.7 by default).
    difference_map : ndarray or None
        H x W float32 JOD deficit per pixel (0 = no visible difference there), when asked for.
    tile_jod : ndarray or None
        rows x cols float64: the JOD of each ``tile_px`` square region, pooled over its own
        coefficients (:mod:`metric_core.cvvdp.tiles`), when asked for.
    band_differences : tuple of ndarray or None
        Per band (finest first, the base band last), the C x h x w masked difference ``D`` the
        scores were pooled from, when kept (``keep_differences=True``): :meth:`tile_jods` pools
        them region by region later, only if someone asks.
    """

    jod: float
    q: float
    q_per_band: np.ndarray = field(repr=False)
    band_frequencies_cpd: tuple
    height_px: int
    width_px: int
    ppd: float
    luminance_scale: float
    display: Display
    parameters: Parameters = field(repr=False)
    difference_map: np.ndarray | None = field(default=None, repr=False)
    tile_jod: np.ndarray | None = field(default=None, repr=False)
    band_differences: tuple | None = field(default=None, repr=False)

    def tile_jods(self, tile_px: int) -> np.ndarray:
        """The JOD of each ``tile_px`` square region (as ``score(..., tile_px=tile_px)``
        gives), from the kept band differences."""
        if self.band_differences is None:
            raise ValueError(
                "this result kept no band differences: score with keep_differences=True"
            )
        return _frozen(
            tiles.tile_jods(
                list(self.band_differences),
                self.parameters,
                height_px=self.height_px,
                width_px=self.width_px,
                tile_px=tile_px,
            )
        )

    def as_dict(self) -> dict:
        """JSON-ready: the scores, the per-band table and every parameter (not the map)."""
        return {
            "jod": self.jod,
            "q": self.q,
            "q_per_band": self.q_per_band.tolist(),
            "band_frequencies_cpd": list(self.band_frequencies_cpd),
            "height_px": self.height_px,
            "width_px": self.width_px,
            "ppd": self.ppd,
            "luminance_scale": self.luminance_scale,
            "display": self.display.as_dict(),
            "model": self.parameters.label,
            "parameters": self.parameters.as_dict(),
        }


@dataclass(frozen=True, eq=False)
class PreparedReference:
    """A reference image prepared by :meth:`JodModel.prepare` (read-only arrays).

    Attributes
    ----------
    model : JodModel
        The model that prepared it; only that model's :meth:`~JodModel.score` takes it.
    height_px, width_px : int
    band_frequencies_cpd : tuple of float
    sensitivity : tuple of ndarray
        Per band, 3 x h x w castleCSF sensitivity at the reference's background (3 for the
        base band).
    weighted : tuple of ndarray
        Per band but the base band, the reference's CSF-weighted contrast ``R S g``.
    weighted_abs : tuple of ndarray
        ``|R S g|`` of the same bands.
    baseband : ndarray
        The reference's base-band contrast, 3 x h x w.
    """

    model: JodModel
    height_px: int
    width_px: int
    band_frequencies_cpd: tuple
    sensitivity: tuple = field(repr=False)
    weighted: tuple = field(repr=False)
    weighted_abs: tuple = field(repr=False)
    baseband: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class ContrastPyramid:
    """A test image's Weber-contrast bands (:meth:`JodModel.contrast`), for scoring it without
    computing them again (:meth:`JodModel.score` takes it in place of the image).

    Attributes
    ----------
    model : JodModel
        The model that computed it.
    bands : tuple of ndarray
        3 x h x w per band, finest first, the base band last (read-only).
    """

    model: JodModel
    bands: tuple = field(repr=False)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class JodModel:
    """ColorVideoVDP's image path at one display: prepare a reference, score test images.

    Parameters
    ----------
    ppd : float
        Pixels per visual degree of the display (60: a desktop monitor at arm's length).
        Required: the JOD of the same pair changes with it.
    luminance_scale : float
        cd/m^2 per image unit (the display's ``exposure``): 100 shows an image value of 1 as
        100 cd/m^2, a diffuse white on an HDR display.
    display : Display
        The display photometry; the default is the benchmarks' judge, a linear HDR display of
        1000 cd/m^2 peak, contrast 1e5, in 10 lux (:mod:`metric_core.cvvdp.display`).
    parameters : Parameters
        The calibrated model; the default is ``cvvdp_mult_mutual`` of cvvdp 0.5.7.

    >>> import numpy as np
    >>> model = JodModel(ppd=60)
    >>> ref = np.full((32, 32, 3), 0.5, dtype=np.float32)
    >>> model.score(model.prepare(ref), ref).jod
    10.0
    """

    ppd: float
    luminance_scale: float = 100.0
    display: Display = Display()
    parameters: Parameters = field(default_factory=default_parameters, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "ppd", check_ppd(self.ppd))
        object.__setattr__(self, "luminance_scale", check_scale(self.luminance_scale))
        if not isinstance(self.display, Display):
            raise TypeError(
                f"display must be a metric_core.Display, got {type(self.display).__name__}"
            )
        if not isinstance(self.parameters, Parameters):
            raise TypeError(
                f"parameters must be metric_core.cvvdp.Parameters, got "
                f"{type(self.parameters).__name__}"
            )

    # -- the stages shared by reference and test ------------------------------------------
    def _contrast(self, image, name: str, *, log_background: bool) -> tuple:
        rgb = image_rgb(image, name=name)
        dkl = colour.rgb_to_dkl(
            displayed_rgb(rgb, luminance_scale=self.luminance_scale, display=self.display)
        )
        n = pyramid.band_count(dkl.shape[1], dkl.shape[2], self.ppd)
        return pyramid.contrast_pyramid(dkl, n, log_background=log_background)

    def prepare(self, reference, *, masker: bool = True) -> PreparedReference:
        """Everything of the judgement that depends on the reference alone.

        ``reference`` is H x W (grey), H x W x 1, H x W x 3 or H x W x 4 (alpha ignored) linear
        Rec. 709 float; at least 8 x 8 pixels, finite and non-negative. ``masker=False`` leaves
        out the masking contrast ``weighted_abs`` (an empty tuple), for a caller that puts its
        own in its place (:func:`metric_core.prepare_noisy`).
        """
        bands, log_bkg = self._contrast(reference, "reference", log_background=True)
        h, w = bands[0].shape[1:]
        freqs = pyramid.band_frequencies_cpd(h, w, self.ppd)
        corr = self.parameters.sensitivity_correction_db
        sens, weighted, weighted_abs = [], [], []
        for k, band in enumerate(bands):
            s = csf.sensitivity(freqs[k], log_bkg[k], correction_db=corr)
            sens.append(_frozen(s))
            if k < len(bands) - 1:
                r_w = masking.weighted_contrast(band, s)
                weighted.append(_frozen(r_w))
                if masker:
                    weighted_abs.append(_frozen(np.abs(r_w)))
        return PreparedReference(
            model=self,
            height_px=h,
            width_px=w,
            band_frequencies_cpd=freqs,
            sensitivity=tuple(sens),
            weighted=tuple(weighted),
            weighted_abs=tuple(weighted_abs),
            baseband=_frozen(bands[-1]),
        )

    def contrast(self, image) -> ContrastPyramid:
        """``image``'s contrast bands as :meth:`score` computes them for a test image (to score
        the same image more than once, or to use its bands elsewhere first)."""
        bands, _ = self._contrast(image, "test", log_background=False)
        return ContrastPyramid(self, tuple(_frozen(b) for b in bands))

    def score(
        self,
        prepared: PreparedReference,
        test,
        *,
        difference_map: bool = False,
        tile_px: int | None = None,
        keep_differences: bool = False,
    ) -> JodResult:
        """The JOD of ``test`` against a reference prepared by this model's :meth:`prepare`.

        ``test`` is an image, or its :meth:`contrast` from this model. ``difference_map=True``
        also returns the per-pixel JOD deficit map (costs one more pyramid reconstruction);
        ``tile_px`` also the JOD of each square region of that many pixels
        (:mod:`metric_core.cvvdp.tiles`); ``keep_differences=True`` keeps every band's masked
        difference in the result, for :meth:`JodResult.tile_jods` later.
        """
        if not isinstance(prepared, PreparedReference):
            raise TypeError(
                "score takes the PreparedReference that prepare(reference) returned, "
                f"got {type(prepared).__name__}"
            )
        if prepared.model != self:
            raise ValueError(
                "this reference was prepared by another JodModel (other ppd, "
                "luminance scale, display or parameters): prepare it with this one"
            )
        if len(prepared.weighted_abs) != len(prepared.weighted):
            raise ValueError(
                "this reference was prepared without its masker (prepare(..., masker=False)): "
                "prepare it with masker=True, or through metric_core.prepare_noisy"
            )
        if isinstance(test, ContrastPyramid):
            if test.model != self:
                raise ValueError(
                    "this contrast was computed by another JodModel: compute it with this one"
                )
            bands = test.bands
        else:
            bands, _ = self._contrast(test, "test", log_background=False)
        if bands[0].shape[1:] != (prepared.height_px, prepared.width_px):
            raise ValueError(
                f"images differ in size: reference {prepared.height_px}x"
                f"{prepared.width_px}, test {bands[0].shape[1]}x{bands[0].shape[2]}"
                " pixels; resample one to the other's size first"
            )
        p = self.parameters
        n = len(bands)
        q = np.empty((3, n))
        maps = [] if difference_map or tile_px is not None or keep_differences else None
        for k in range(n - 1):
            q[:, k], d = self._band(prepared, k, bands[k], keep=maps is not None)
            if maps is not None:
                maps.append(d)
        d = masking.baseband_difference(bands[-1], prepared.baseband, prepared.sensitivity[-1])
        q[:, -1] = pooling.pixel_pool(d, p.beta)
        q_pooled = pooling.pool(q, p)
        dmap = tiles_jod = None
        if maps is not None:
            maps.append(d)
            if difference_map:
                dmap = _frozen(pooling.difference_map(maps, p))
            if tile_px is not None:
                tiles_jod = _frozen(
                    tiles.tile_jods(
                        maps,
                        p,
                        height_px=prepared.height_px,
                        width_px=prepared.width_px,
                        tile_px=tile_px,
                    )
                )
        q.setflags(write=False)
        kept = tuple(_frozen(m) for m in maps) if keep_differences else None
        return JodResult(
            jod=float(pooling.jod_from_q(q_pooled, p)),
            q=q_pooled,
            q_per_band=q,
            band_frequencies_cpd=prepared.band_frequencies_cpd,
            height_px=prepared.height_px,
            width_px=prepared.width_px,
            ppd=self.ppd,
            luminance_scale=self.luminance_scale,
            display=self.display,
            parameters=p,
            difference_map=dmap,
            tile_jod=tiles_jod,
            band_differences=kept,
        )

    def _band(self, prepared: PreparedReference, k: int, t_band: np.ndarray, *, keep: bool):
        """Band ``k``'s per-channel Q (and its D map when ``keep``), in row strips on threads."""
        p = self.parameters
        blur = masking.blurs(t_band.shape, p)
        s, r_w, r_abs = prepared.sensitivity[k], prepared.weighted[k], prepared.weighted_abs[k]

        d_band = np.empty(t_band.shape, dtype=np.float32) if keep else None

        def strip(rows):
            out = None if d_band is None else d_band[:, rows[0] : rows[1]]
            d = masking.masked_difference(t_band, s, r_w, r_abs, p, rows=rows, blur=blur, out=out)
            return pooling.power_sums(d, p.beta)

        parts = _parallel.run_all(strip, _parallel.strips(t_band.shape[1], ROWS_PER_STRIP))
        sums = parts[0].copy()
        for part in parts[1:]:
            sums += part
        q = pooling.pixel_pool_from_sums(sums, t_band.shape[1] * t_band.shape[2], p.beta)
        return q, d_band

    def judge(self, test, reference, *, difference_map: bool = False) -> JodResult:
        """Prepare ``reference`` and score ``test`` against it (one pair)."""
        return self.score(self.prepare(reference), test, difference_map=difference_map)

    def as_dict(self) -> dict:
        return {
            "ppd": self.ppd,
            "luminance_scale": self.luminance_scale,
            "display": self.display.as_dict(),
            "model": self.parameters.label,
        }


def jod(
    test, reference, *, ppd: float, luminance_scale: float = 100.0, display: Display = Display()
) -> float:
    """ColorVideoVDP's JOD of ``test`` against ``reference`` (10 = no visible difference).

    Parameters
    ----------
    test, reference : array_like
        H x W (grey), H x W x 1, H x W x 3 or H x W x 4 (alpha ignored) linear Rec. 709 float,
        the same size, at least 8 x 8, finite and non-negative.
    ppd : float
        Pixels per visual degree of the display (60: a desktop monitor at arm's length).
    luminance_scale : float
        cd/m^2 per image unit.
    display : Display
        The display photometry; default: 1000 cd/m^2 peak, contrast 1e5, 10 lux ambient.

    >>> import numpy as np
    >>> ref = np.full((16, 16, 3), 0.5, dtype=np.float32)
    >>> jod(ref, ref, ppd=60)
    10.0
    """
    return (
        JodModel(ppd=ppd, luminance_scale=luminance_scale, display=display)
        .judge(test, reference)
        .jod
    )


def jod_map(
    test, reference, *, ppd: float, luminance_scale: float = 100.0, display: Display = Display()
) -> np.ndarray:
    """Per-pixel JOD deficit of ``test`` against ``reference``, H x W float32 (0 = invisible).

    Each pixel's value is ``10 - JOD`` of the difference pooled across channels at that pixel and
    recombined across bands (ColorVideoVDP's difference map); arguments as :func:`jod`.
    """
    return (
        JodModel(ppd=ppd, luminance_scale=luminance_scale, display=display)
        .judge(test, reference, difference_map=True)
        .difference_map
    )
