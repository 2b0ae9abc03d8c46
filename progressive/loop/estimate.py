"""The error estimate that drives the stop, for the whole frame and per region.

Let ``I_N`` be the mean of N samples. A pass of k more samples changes the image by an RMS of
``sigma sqrt(k / (N (N + k)))``, while the remaining error of ``I_(N+k)`` is
``sigma / sqrt(N + k)``: their ratio is ``sqrt(k / N)``. So the change between the frames
before and after a pass, times ``sqrt(N / k)``, estimates the remaining error of the newer frame.
With the default doubling schedule (k = N) the factor is 1 and this is the half-buffer estimator
of production renderers [Dammertz2010] (and Blender Cycles' adaptive sampling). With fixed passes the
uncorrected change falls like 1/N, twice as fast as the error, and would stop far too early.
This turns the closing section of [Rushmeier1995] ("the metric tells when to stop") into a stopping rule.

The change is measured in the settings' unit, by the unit's own frame estimator
(:meth:`progressive.units.Unit.estimator`): ``jod`` (:mod:`progressive.units.jod`, the presets':
the frame's JOD, estimated from the frame and the scaled change of its last pass), ``visibility``
(:mod:`progressive.units.visibility`: the frame difference as contrast at the newer frame's
adaptation, filtered by Daly's CSF [Daly1993], in multiples of the detection threshold) or
``relative`` (:mod:`progressive.units.relative`: the CSF-filtered difference relative to the
frame's energy, then :func:`signal_relative`). The error units' estimates are multiplied by
``settings.calibration`` (measured against references in the benchmarks).

References
----------
[Rushmeier1995], [Dammertz2010], [Daly1993] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import metric_core

from ..renderer import Renderer
from ..settings import Settings
from ..units import DECAY_GUARD_SLACK, FrameEstimator, decay_guard, get_unit
from ..units.relative import signal_relative

__all__ = [
    "DECAY_GUARD_SLACK",
    "ErrorEstimator",
    "decay_guard",
    "effective_settings",
    "session",
    "signal_relative",
    "tile_errors",
]


def effective_settings(settings: Settings, renderer: Renderer) -> Settings:
    """The settings as this renderer's film uses them.

    Fills in the life-size field of view from the sensor where the settings leave it to it, and
    clamps a region (``tile_px``) larger than the film to the film's longer side: the tiling is
    the same (one region), and nothing downstream sizes a buffer by a tile the film cannot hold.
    """
    if settings.viewing == "life-size" and not settings.fov_deg > 0:
        if renderer.fov_x_deg is None:
            raise ValueError(
                "the sensor has no field of view (not a perspective camera): set "
                'fov_deg, or viewing = "display" with ppd'
            )
        settings = settings.replace(fov_deg=float(renderer.fov_x_deg))
    longer_px = max(int(renderer.width), int(renderer.height))
    if settings.tile_px > longer_px:
        settings = settings.replace(tile_px=max(longer_px, 4))
    return settings


def adjustment_notes(requested: Settings, used: Settings, renderer: Renderer) -> list[str]:
    """What :func:`effective_settings` changed that the user should hear of, one sentence each."""
    notes = []
    if requested.adaptive and used.tile_px != requested.tile_px:
        notes.append(
            f"tile_px {requested.tile_px} is larger than the film ({renderer.width} x "
            f"{renderer.height} pixels): clamped to {used.tile_px}, so the whole frame "
            f"is one region and the adaptive render samples it as a whole"
        )
    return notes


def ErrorEstimator(settings: Settings) -> FrameEstimator:  # noqa: N802 (the name callers know)
    """The frame estimator of ``settings.unit`` (:meth:`progressive.units.Unit.estimator`)."""
    return get_unit(settings.unit).estimator(settings)


def session(renderer: Renderer, settings: Settings, *, seed: int, scene_key: str):
    """The estimator, pixels per degree and checkpoint key of one run (both loops)."""
    estimator = ErrorEstimator(settings)
    ppd = metric_core.ViewingGeometry.resolve(width_px=renderer.width, **settings.view_kwargs()).ppd
    key = f"{settings.sampling_hash()}:{scene_key}:{renderer.width}x{renderer.height}:{int(seed)}"
    return estimator, ppd, key


def tile_errors(estimator: FrameEstimator, current, previous, *, correction=1.0):
    """Each region's estimate, in the threshold's unit (None until two frames can be judged).

    ``correction`` is the ``sqrt(N / k)`` factor, a scalar or one value per region.
    """
    return estimator.tile_estimates(current, previous, correction=correction)
