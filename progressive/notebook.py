"""A render in a Jupyter notebook: the result shows itself, and the progress is a notebook bar.

``RenderResult._repr_html_`` (:func:`result_html`) is what a notebook shows for a result left
as a cell's value: the tonemapped image as a downscaled PNG (at most :data:`THUMBNAIL_PX` on its
long side: a notebook keeps every output it shows, so never the full frame), the spp and why it
stopped, the estimate against the target in the stop's unit, and the convergence curve (the one
``progressive render --plot`` writes, smaller). The notebook bar is
:class:`progressive.progress.ProgressBar`'s (:func:`progressive.progress.in_notebook`).
"""

from __future__ import annotations

import base64
import html
import io
import math

import numpy as np

from . import provenance
from .units import get_unit

#: Long side of the image a notebook shows, pixels (a 256 x 256 PNG is at most 192 KiB).
THUMBNAIL_PX = 256

#: The convergence curve's size in a notebook: inches at this many dots per inch.
CURVE_SIZE_IN = (4.0, 2.5)
CURVE_DPI = 80


def thumbnail(image: np.ndarray, *, max_px: int = THUMBNAIL_PX) -> np.ndarray:
    """``image`` (H x W x C linear, or H x W) shrunk to at most ``max_px`` on its long side by
    averaging whole blocks of pixels (edge blocks average what they hold), then tonemapped to
    sRGB in [0, 1] by plain exposure and clip, as tev shows it at exposure 0."""
    from metric_core import pool_tiles, tonemap_srgb

    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 2:
        img = img[..., None]
    img = np.nan_to_num(img[..., :3], nan=0.0, posinf=0.0, neginf=0.0)
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    factor = max(1, math.ceil(max(img.shape[:2]) / max_px))
    if factor > 1:
        img = np.stack([pool_tiles(img[..., c], tile_px=factor) for c in range(3)], axis=-1)
    return tonemap_srgb(img)


def _png(pixels_01: np.ndarray) -> bytes:
    from matplotlib.image import imsave

    buffer = io.BytesIO()
    imsave(buffer, np.clip(pixels_01, 0.0, 1.0), format="png")
    return buffer.getvalue()


def _curve_png(result) -> bytes:
    from .figures import convergence_figure

    fig = convergence_figure(result, figsize=CURVE_SIZE_IN, dpi=CURVE_DPI, compact=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()


def _img(data: bytes, alt: str) -> str:
    encoded = base64.b64encode(data).decode("ascii")
    return f'<img src="data:image/png;base64,{encoded}" alt="{html.escape(alt)}"/>'


def summary(result) -> list[str]:
    """The facts a notebook prints beside the image, one line each."""
    s = result.settings
    target = s.target()
    lines = [
        f"{result.spp} spp, {result.stop_reason}, {len(result.passes)} passes in "
        f"{result.wall_s:.1f} s"
        + (f" (resumed from {result.resumed_from_spp} spp)" if result.resumed_from_spp else "")
    ]
    estimate = provenance.format_value(result.estimated_error, s.unit)
    goal = provenance.format_value(target["threshold"], s.unit)
    if target["quality_jod"] is not None and get_unit(s.unit).jod_of(1.0) is None:
        goal += f" ({float(target['quality_jod']):.3g} JOD)"  # an error unit's JOD target
    lines.append(f"estimate {estimate} against target {goal}: {provenance.unit_label(s.unit)}")
    if s.viewing == "life-size":
        lines.append(
            f"viewed life-size ({result.ppd:.3g} ppd), {s.luminance_scale:g} cd/m^2 per unit"
        )
    else:
        lines.append(
            f"viewed on a display at {result.ppd:.3g} ppd, {s.luminance_scale:g} cd/m^2 per unit"
        )
    if result.denoise:
        lines.append(
            f"denoised ({result.denoise.get('denoiser', s.denoise)}): the "
            f"{result.denoise.get('output', '?')} frame is the image"
        )
    if result.variant:
        lines.append(f"preset {s.preset or '(none)'}, seed {result.seed}, {result.variant}")
    else:
        lines.append(f"preset {s.preset or '(none)'}, seed {result.seed}")
    return lines


def result_html(result) -> str:
    """The HTML a notebook shows for a :class:`progressive.RenderResult`."""
    h, w = result.image.shape[:2]
    picture = _img(_png(thumbnail(result.image)), f"the render, {w} x {h}")
    text = "<br/>".join(html.escape(line) for line in summary(result))
    curve = _img(_curve_png(result), "estimated error against spp") if result.passes else ""
    return (
        '<div style="display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start">'
        f"<div>{picture}</div>"
        f'<div><div style="font-family:monospace;font-size:90%">'
        f"<b>RenderResult</b> {w} x {h}<br/>{text}</div>{curve}</div></div>"
    )
