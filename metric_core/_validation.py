"""Shared input checks. Each raises with a message that names the problem and the fix."""

from __future__ import annotations

import difflib
import numbers
from collections.abc import Iterable

import numpy as np

MIN_SIZE_PX = 8


def closest_name(name: str, valid: Iterable[str]) -> str:
    """A ``did you mean`` hint for an unknown name (case-insensitive), or ``''``."""
    valid = list(valid)
    lowered = {v.lower(): v for v in valid}
    match = difflib.get_close_matches(name.lower(), list(lowered), n=1, cutoff=0.5)
    return f"; did you mean '{lowered[match[0]]}'?" if match else ""


def lookup(name: str, registry: dict, kind: str):
    """Case-insensitive registry look-up; the error lists the valid names and the closest."""
    if not isinstance(name, str):
        raise TypeError(f"{kind} must be a name (str), got {type(name).__name__}")
    for key, value in registry.items():
        if key.lower() == name.lower():
            return value
    raise ValueError(
        f"unknown {kind} '{name}'{closest_name(name, registry)} (valid: {', '.join(registry)})"
    )


def _first_index(mask: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(mask)), mask.shape))


def as_float_image(image, *, name: str = "image") -> np.ndarray:
    """Check an H x W or H x W x C image and return it as a float32 array.

    Integer images are refused: their range (8-bit? 16-bit? linear or sRGB?) is not stated, and
    guessing it would silently change every score.
    """
    array = np.asarray(image)
    if array.dtype == bool or np.issubdtype(array.dtype, np.integer):
        raise TypeError(
            f"{name} has integer dtype {array.dtype} with no stated range: convert it to linear "
            "float first (e.g. read the file with metric_core.read_image, which decodes sRGB)"
        )
    if not np.issubdtype(array.dtype, np.floating):
        raise TypeError(f"{name} has dtype {array.dtype}: pass a float array (H x W or H x W x 3)")
    if array.ndim not in (2, 3):
        raise ValueError(
            f"{name} is {array.ndim}-D with shape {array.shape}: pass an H x W luminance or "
            "H x W x 3 linear-RGB array"
        )
    if array.ndim == 3 and array.shape[2] not in (1, 3, 4):
        raise ValueError(
            f"{name} has {array.shape[2]} channels: pass 1 (luminance), 3 (RGB) or 4 (RGBA)"
        )
    height, width = array.shape[:2]
    if height < MIN_SIZE_PX or width < MIN_SIZE_PX:
        raise ValueError(
            f"{name} is {height}x{width} pixels: images must be at least "
            f"{MIN_SIZE_PX}x{MIN_SIZE_PX} for a meaningful spectrum"
        )
    array = array.astype(np.float32, copy=False)
    finite = np.isfinite(array)
    if not finite.all():
        bad = ~finite
        where = _first_index(bad)
        raise ValueError(
            f"{name} has {int(bad.sum())} NaN/Inf values (first at row {where[0]}, column "
            f"{where[1]}): fix the render or mask those pixels before comparing"
        )
    negative = array < 0
    if negative.any():
        where = _first_index(negative)
        raise ValueError(
            f"{name} has {int(negative.sum())} negative values (first at row {where[0]}, column "
            f"{where[1]}, value {float(array[where]):.4g}): luminance cannot be negative; clamp "
            "denoiser or filter undershoot to 0"
        )
    return array


def check_same_shape(reference: np.ndarray, test: np.ndarray) -> None:
    if reference.shape != test.shape:
        raise ValueError(
            f"images differ in shape: reference {reference.shape} vs test {test.shape}; "
            "resample one to the other's size first"
        )


def check_positive_mean(luminance: np.ndarray, *, name: str, model: str) -> float:
    mean = float(luminance.mean(dtype=np.float64))
    if not mean > 0:
        raise ValueError(
            f"{name} has zero mean luminance, and model '{model}' divides by the mean: "
            "the image is black; check the exposure or use model 'mse'"
        )
    return mean


def check_positive(value, *, name: str) -> float:
    # A string or a bool would convert (float("60") is 60.0): refuse what is not a number.
    if isinstance(value, (str, bytes, bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number
