"""Denoisers behind one small protocol, and Intel Open Image Denoise through ``pyoidn``.

The loop and the error estimators see only :class:`Denoiser`: a colour image and optional
feature buffers (albedo and normal of the first visible surface) in, a denoised colour image
out, plus a name, a version and the settings used, which every result records (FLIP's habit of
returning the parameters next to the result). Logic tests use a Gaussian blur instead
(``tests/fake_denoiser.py``); nothing in this module needs Mitsuba.

OIDN [Afra2024] is a convolutional U-Net trained on path-traced images; ``hdr=True`` tells it
the colour is linear HDR (``pyoidn.denoise`` defaults to LDR, which clips). ``clean_aux=True``
says the feature buffers are noise free, so it does not prefilter them: right only where they
have converged (many samples per pixel, no depth of field or motion blur).

References
----------
[Afra2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import dataclasses
import difflib
import threading
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import DenoiserUnavailable

#: OIDN's quality modes, fastest last (``high`` is its offline, final-frame mode).
OIDN_QUALITIES = ("high", "balanced", "fast")


class DenoiserError(RuntimeError):
    """The denoiser itself failed on valid input (OIDN reported an error)."""


@runtime_checkable
class Denoiser(Protocol):
    """Colour (+ albedo, normal) in, denoised colour out.

    Attributes
    ----------
    name : str
        Registry name (``"oidn"``).
    version : str
        Version of the library doing the work.
    """

    name: str
    version: str

    def settings(self) -> dict:
        """The parameters in effect, JSON-ready (recorded with every result)."""
        ...

    def denoise(
        self,
        color: np.ndarray,
        *,
        albedo: np.ndarray | None = None,
        normal: np.ndarray | None = None,
    ) -> np.ndarray:
        """The denoised image, H x W x 3 float32, from linear HDR ``color`` (H x W x 3).

        ``albedo`` (reflectance in [0, 1]) and ``normal`` (in [-1, 1]) are optional feature
        buffers of the same shape; both or albedo alone.
        """
        ...


def check_rgb(image, *, name: str, like: np.ndarray | None = None) -> np.ndarray:
    """``image`` as contiguous H x W x 3 float32 with finite values, or ValueError."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or min(arr.shape[:2]) == 0:
        raise ValueError(f"{name} must be an H x W x 3 RGB image, got shape {arr.shape}")
    if like is not None and arr.shape != like.shape:
        raise ValueError(f"{name} has shape {arr.shape} but the colour image has {like.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has NaN or infinite values; denoisers need finite input")
    return arr


@dataclass(frozen=True)
class OIDNDenoiser:
    """Intel Open Image Denoise's ``RT`` filter on the CPU, through ``pyoidn``.

    Parameters
    ----------
    quality : str
        ``high`` (the final frame), ``balanced`` or ``fast`` (cheap enough for estimates
        between passes).
    clean_aux : bool
        The feature buffers are noise free: OIDN then skips prefiltering them. Only where they
        have converged.
    num_threads : int
        Worker threads, 0 for OIDN's default (every core). The ``OIDN_NUM_THREADS``
        environment variable overrides it, as in OIDN itself.
    pad_px : int
        Mirror the frame by this many pixels on every side before denoising, and crop after.
        OIDN alters the outermost pixels of a frame: on the 96-pixel Cornell box of the suite,
        denoising a 2048-spp reference moved it by 0.040 in the stop's unit (Model 3, 60 ppd),
        almost all of it in the border rows and columns; mirrored by 8 pixels, by 0.011 (16:
        0.010). The cost is the padded area: 1.35x at 128 x 90, 1.03x at 1024 x 1024.

    Each instance owns its OIDN device (made on first use), so two instances with different
    thread counts do not share one silently. HDR input is always declared (``hdr=True``).
    """

    quality: str = "high"
    clean_aux: bool = False
    num_threads: int = 0
    pad_px: int = 8
    name: str = dataclasses.field(default="oidn", init=False)

    def __post_init__(self):
        if self.quality not in OIDN_QUALITIES:
            hint = difflib.get_close_matches(str(self.quality), OIDN_QUALITIES, n=1)
            did = f"; did you mean '{hint[0]}'?" if hint else ""
            raise ValueError(
                f"unknown OIDN quality '{self.quality}'{did} (valid: {', '.join(OIDN_QUALITIES)})"
            )
        if (
            isinstance(self.num_threads, bool)
            or not isinstance(self.num_threads, int)
            or self.num_threads < 0
        ):
            raise ValueError(
                f"num_threads must be 0 (all cores) or a positive integer, got {self.num_threads!r}"
            )
        if isinstance(self.pad_px, bool) or not isinstance(self.pad_px, int) or self.pad_px < 0:
            raise ValueError(
                f"pad_px must be 0 or a positive number of pixels, got {self.pad_px!r}"
            )
        if not isinstance(self.clean_aux, bool):
            raise ValueError(f"clean_aux must be true or false, got {self.clean_aux!r}")
        _pyoidn()  # fail at construction, before any rendering, when the package is missing

    @property
    def version(self) -> str:
        return _pyoidn().version.oidn_version

    def settings(self) -> dict:
        return {
            "quality": self.quality,
            "hdr": True,
            "clean_aux": self.clean_aux,
            "num_threads": self.num_threads,
            "pad_px": self.pad_px,
        }

    def replace(self, **changes) -> OIDNDenoiser:
        """A copy with other settings (``quality="fast"`` for estimates); it gets its own device."""
        return dataclasses.replace(self, **changes)

    def denoise(self, color, *, albedo=None, normal=None) -> np.ndarray:
        color = check_rgb(color, name="color")
        if np.any(color < 0):
            # Filters with negative lobes can undershoot; OIDN's HDR mode expects >= 0.
            color = np.maximum(color, 0.0)
        if normal is not None and albedo is None:
            raise ValueError("OIDN takes a normal buffer only together with an albedo buffer")
        images = {"color": color}
        if albedo is not None:
            images["albedo"] = check_rgb(albedo, name="albedo", like=color)
        if normal is not None:
            images["normal"] = check_rgb(normal, name="normal", like=color)
        h, w = color.shape[:2]
        # Mirroring needs a pad smaller than the frame.
        p = min(self.pad_px, h - 1, w - 1)
        if p > 0:
            images = {
                k: np.ascontiguousarray(np.pad(v, ((p, p), (p, p), (0, 0)), mode="reflect"))
                for k, v in images.items()
            }
        output = np.empty_like(images["color"])
        images["output"] = output
        _execute(self, images)
        return np.ascontiguousarray(output[p : p + h, p : p + w])


def _pyoidn():
    try:
        import pyoidn
    except ImportError:
        raise DenoiserUnavailable(
            'denoise = "oidn" needs the pyoidn package (Intel Open Image Denoise): '
            "pip install pyoidn"
        ) from None
    return pyoidn


#: OIDN devices, one per thread count (a device costs ~50 ms to make), and their filters, one
#: per quality and set of inputs: changing the quality of a committed filter rebuilds its
#: network, so the fast estimate filter and the high-quality output filter are kept apart.
_DEVICES: dict = {}
_LOCK = threading.Lock()


def _execute(den: OIDNDenoiser, images: dict) -> None:
    pyoidn = _pyoidn()
    with _LOCK:
        if den.num_threads not in _DEVICES:
            device = pyoidn.Device(pyoidn.OIDN_DEVICE_TYPE_CPU)
            if den.num_threads:
                device.set_int("numThreads", den.num_threads)
            device.commit()
            _raise_device_error(device, "device creation")
            _DEVICES[den.num_threads] = (device, {})
        device, filters = _DEVICES[den.num_threads]
        key = (den.quality, den.clean_aux, "albedo" in images, "normal" in images)
        if key not in filters:
            flt = pyoidn.Filter(device, pyoidn.OIDN_FILTER_TYPE_RT)
            flt.set_bool("hdr", True)
            flt.set_bool("cleanAux", den.clean_aux)
            flt.set_quality(
                {
                    "high": pyoidn.OIDN_QUALITY_HIGH,
                    "balanced": pyoidn.OIDN_QUALITY_BALANCED,
                    "fast": pyoidn.OIDN_QUALITY_FAST,
                }[den.quality]
            )
            filters[key] = flt
        flt = filters[key]
        for slot, array in images.items():
            flt.set_image(slot, array, pyoidn.OIDN_FORMAT_FLOAT3)
        flt.commit()
        flt.execute()
        _raise_device_error(device, "denoising")


def _raise_device_error(device, operation: str) -> None:
    message = device.get_error()
    if message:
        raise DenoiserError(f"OIDN {operation} failed: {message}")


#: Denoisers by name (``denoise = "..."`` setting); ``"none"`` means no denoising.
DENOISERS = {"oidn": OIDNDenoiser}


def get_denoiser(name: str, **settings) -> Denoiser:
    """The denoiser registered as ``name`` (case-insensitive), made with ``settings``."""
    key = str(name).lower()
    if key not in DENOISERS:
        valid = list(DENOISERS)
        hint = difflib.get_close_matches(key, valid, n=1)
        did = f"; did you mean '{hint[0]}'?" if hint else ""
        raise ValueError(f"unknown denoiser '{name}'{did} (valid: {', '.join(valid)})")
    return DENOISERS[key](**settings)
