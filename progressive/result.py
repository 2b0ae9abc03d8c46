"""What a render returns (the image and everything needed to trust it), and its progress events."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .settings import Settings


@dataclass(frozen=True)
class ProgressEvent:
    """Sent after every pass (and once at the end, with ``done=True``)."""

    spp: int
    pass_index: int
    estimated_error: float | None
    threshold: float
    max_spp: int
    predicted_spp: int
    elapsed_s: float
    eta_s: float | None
    active_share: float = 1.0
    done: bool = False
    stop_reason: str | None = None
    #: The stop's unit (``settings.unit``): how the estimate and the threshold are written.
    unit: str = ""
    #: The JOD asked for (``settings.quality``; 0 when the target was given as a threshold).
    #: In the ``jod`` unit the stop waits for ``threshold``, a margin above it.
    quality: float = 0.0


class PassRecord(NamedTuple):
    """One pass: spp so far (after it), its own spp, its render seconds, and the estimate then."""

    spp_total: int
    pass_spp: int
    seconds: float
    estimated_error: float | None


@dataclass(frozen=True, eq=False)
class RenderResult:
    """A finished (or stopped) progressive render.

    Attributes
    ----------
    image : ndarray
        H x W x C float32, linear, the render's own units.
    spp : int
        Samples per pixel in ``image``.
    stop_reason : str
        One of ``converged``, ``max_spp``, ``time_limit``, ``interrupted``.
    estimated_error : float or None
        The estimate of ``image`` in the unit of ``settings.threshold`` (``settings.unit``): the
        remaining visible error in an error unit, the estimated JOD in the ``jod`` unit; None
        when fewer than two passes ran (or, in the ``jod`` unit, while not yet known).
    estimated_jod : float or None
        The JOD a person would give ``image`` against the converged render at the settings'
        display, estimated without a reference (ColorVideoVDP's scale: 10 = no visible
        difference); the ``jod`` unit's estimate, None in the error units.
    passes : tuple of PassRecord
    settings : Settings
        The effective settings, with the field of view actually used filled in.
    seed : int
        Base seed; pass i uses :func:`progressive.loop.pass_seed`.
    ppd : float
        Pixels per degree the metric used.
    wall_s, render_s : float
        Wall-clock seconds of the whole call, and of the renderer's passes alone.
    variant : str
        The Mitsuba variant ("" for other renderers).
    resumed_from_spp : int
        spp loaded from a checkpoint (0 if none).
    spp_map : ndarray or None
        Samples per pixel, H x W int (adaptive renders; uniform ones have ``spp`` everywhere).
        ``spp`` is then its mean, rounded.
    tile_errors : ndarray or None
        The final estimate per region (``settings.tile_px`` square), in the threshold's unit
        (of the denoised frame when ``image`` is the denoised one).
    noisy_image : ndarray or None
        With ``settings.denoise``: the raw accumulation, H x W x 3 float32 (``image`` is then the
        frame the stop judged: the denoised one, or the raw one where the denoiser made it
        worse, as ``denoise["output"]`` says).
    albedo, normal : ndarray or None
        With ``settings.denoise``: the accumulated feature buffers, H x W x 3 float32 each.
    denoise : dict or None
        With ``settings.denoise``: the denoiser's name, version and settings, the estimator,
        which frame was returned (``output``: ``denoised`` or ``raw``), seconds and calls spent
        denoising, and each judged pass's denoised and raw estimate.
    extra_image : ndarray or None
        H x W x K float32: the film's other channels (alpha, AOVs), developed like ``image``;
        None when the film has none. The stop rule never looks at them.
    extra_channels : tuple of str
        Their names (``A``, ``albedo.R``, ``nested.X``, ...).
    film_format : str
        ``"rgb"``, or ``"luminance"`` for a luminance film: :meth:`film_image` is then Y.
    notes : tuple of str
        What the renderer did differently from the scene, decided before the first pass (a
        replaced sampler, a colour format written as RGB), one sentence each; the renderer's
        ``notes`` attribute.
    estimator : dict or None
        What the unit's estimator records of the run (the ``jod`` unit: its JOD model's
        evaluations and their seconds, and its constants); None where it records nothing.
    scene_key : str
        A short hash of the scene argument and its defines (what a checkpoint is bound to;
        :func:`progressive.api.scene_key`), "" when the caller gave none.
    """

    image: np.ndarray = field(repr=False)
    spp: int
    stop_reason: str
    estimated_error: float | None
    passes: tuple
    settings: Settings
    seed: int
    ppd: float
    wall_s: float
    render_s: float
    variant: str = ""
    resumed_from_spp: int = 0
    spp_map: np.ndarray | None = field(default=None, repr=False)
    tile_errors: np.ndarray | None = field(default=None, repr=False)
    noisy_image: np.ndarray | None = field(default=None, repr=False)
    albedo: np.ndarray | None = field(default=None, repr=False)
    normal: np.ndarray | None = field(default=None, repr=False)
    denoise: dict | None = None
    extra_image: np.ndarray | None = field(default=None, repr=False)
    extra_channels: tuple = ()
    film_format: str = "rgb"
    notes: tuple = ()
    estimated_jod: float | None = None
    estimator: dict | None = None
    scene_key: str = ""

    def film_image(self) -> tuple[np.ndarray, tuple[str, ...]]:
        """The image as the film would store it, and its channel names (what OUT.exr holds).

        RGB, or for a luminance film the luminance Y = 0.212671 R + 0.715160 G + 0.072169 B
        (linear Rec. 709 / sRGB primaries, BT.709-6 [ITU2015], the weights Mitsuba's own
        luminance film uses); then the extra channels.
        """
        image = np.asarray(self.image, dtype=np.float32)
        if self.film_format == "luminance" and image.ndim == 3 and image.shape[-1] == 3:
            y = image @ np.array([0.212671, 0.715160, 0.072169], np.float32)
            colour, names = y[..., None], ("Y",)
        else:
            colour = image if image.ndim == 3 else image[..., None]
            names = ("R", "G", "B")[: colour.shape[-1]]
        if self.extra_image is None or not self.extra_channels:
            return colour, names
        return (
            np.concatenate([colour, self.extra_image.astype(np.float32)], axis=-1),
            names + tuple(self.extra_channels),
        )

    def _repr_html_(self) -> str:
        """What a notebook shows: the image (downscaled), spp, estimate against target, curve."""
        from .notebook import result_html

        return result_html(self)

    @property
    def overhead_s(self) -> float:
        """Seconds spent outside the renderer (metric, accumulation, bookkeeping)."""
        return max(self.wall_s - self.render_s, 0.0)

    def to_json_dict(self) -> dict:
        """Everything but the image, JSON-ready (the CLI's sidecar)."""
        skip = ("image", "spp_map", "tile_errors", "noisy_image", "albedo", "normal", "extra_image")
        out = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in skip
        }
        out["settings"] = self.settings.as_dict()
        # What the stop promised and for which viewing: the target in JOD and in the stop's
        # unit, and the display (issue 11).
        out["target"] = self.settings.target()
        out["display"] = {**self.settings.display(), "ppd_used": self.ppd}
        if self.spp_map is not None:
            t = self.settings.tile_px
            out["spp_map_tiles"] = self.spp_map[::t, ::t].tolist()
            out["spp_min"], out["spp_max"] = int(self.spp_map.min()), int(self.spp_map.max())
            out["spp_mean"] = float(self.spp_map.mean())
        if self.tile_errors is not None:
            out["tile_errors"] = np.round(self.tile_errors, 6).tolist()
        out["passes"] = [p._asdict() for p in self.passes]
        out["notes"] = list(self.notes)
        out["extra_channels"] = list(self.extra_channels)
        out["overhead_s"] = self.overhead_s
        out["height_px"], out["width_px"] = self.image.shape[:2]
        return out
