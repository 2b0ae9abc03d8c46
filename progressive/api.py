"""The Python API: ``progressive.render``, a drop-in for ``mi.render`` that decides the spp.

:func:`render` loads the scene with Mitsuba (:mod:`progressive.mitsuba`) and runs the loop
(:mod:`progressive.loop`) on it; :func:`render_renderer` (from :mod:`progressive.loop.run`)
runs the loop on any renderer;
:func:`measure_error` is the true error of an image, in the unit of the stop.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import hashlib
import threading
import warnings
from pathlib import Path

import numpy as np

from . import interrupts
from . import settings as settings_mod
from .loop.run import render_renderer
from .loop.schedule import as_int_seed
from .mitsuba import MitsubaRenderer, check_defines, load_scene, select_variant
from .result import RenderResult
from .settings import Settings
from .units import get_unit


def scene_key(scene, defines=None) -> str:
    """A short identity of a scene argument, for refusing checkpoints of another scene."""
    h = hashlib.sha256()
    if isinstance(scene, (str, Path)):
        path = Path(scene)
        h.update(path.read_bytes() if path.is_file() else str(path).encode())
    elif isinstance(scene, dict):
        h.update(repr(sorted(scene.items(), key=lambda kv: kv[0])).encode())
    else:
        h.update(type(scene).__name__.encode())
    h.update(repr(sorted((defines or {}).items())).encode())
    return h.hexdigest()[:16]


def render(
    scene,
    *,
    sensor=0,
    preset: str | None = settings_mod.PRESET_NOT_GIVEN,
    threshold=None,
    model=None,
    seed=0,
    min_spp=None,
    max_spp=None,
    time_limit=None,
    luminance_scale=None,
    progress=True,
    config=None,
    variant: str = "auto",
    defines=None,
    checkpoint=None,
    resume: bool = False,
    stop_event: threading.Event | None = None,
    live_name: str | None = None,
    **settings_overrides,
) -> RenderResult:
    """Render ``scene`` until the estimated visible error is below the threshold.

    A drop-in for ``mi.render(scene, sensor=..., seed=...)`` that chooses the spp itself.

    Parameters
    ----------
    scene : mi.Scene, str, Path or dict
        A loaded scene, a path to a scene XML file, or a scene dict.
    sensor : int
        Index of the sensor to render.
    preset : str or None
        A shipped preset (``draft``, ``preview``, ``final``, ``paper``; see
        :func:`progressive.preset_names`). Left out: the preset of the scene's own
        ``perceptual`` integrator if it names one, else ``preview`` (none with ``config``).
        ``None``: no preset, the built-in defaults of :class:`Settings`.
    threshold : float
        Relative perceptual RMS error at which to stop (unitless; 0.05 = 5%).
    model : str
        ``model3`` (Daly, absolute luminance) or ``model1`` (Mannos–Sakrison).
    seed : int
        Base seed; every pass derives its own.
    min_spp, max_spp : int
    time_limit : float
        Seconds of wall-clock time, 0 or None for no limit: the public spelling of the
        ``time_limit_s`` setting (either may be given, not both).
    luminance_scale : float
        cd/m^2 per render unit.
    progress : bool or callable
        Show a progress bar, or call this with each :class:`progressive.ProgressEvent`.
    config : path
        A TOML settings file, applied over the preset.
    variant : str
        Mitsuba variant, or ``auto`` (CUDA, then LLVM, then scalar).
    defines : dict
        ``-D`` style parameters for an XML scene.
    checkpoint : path
        Write a checkpoint there after every pass; with ``resume=True`` continue from it.
    live_name : str
        The render's image name in the live view (with ``tev="HOST:PORT"``, a setting: every
        pass is sent to that running tev viewer); default the scene file's name, or
        ``progressive.render`` for a dict or a loaded scene.
    **settings_overrides
        Any other :class:`Settings` field (``schedule``, ``viewing``, ``ppd``, ...), e.g.
        ``denoise="oidn"``: the stop judges the OIDN-denoised frame and ``image`` is that frame
        (``noisy_image``, ``albedo``, ``normal`` and ``denoise`` hold the rest).

    A scene whose integrator is ``perceptual`` brings its own settings (``preset``,
    ``threshold``, ``max_spp``, ...), as for ``progressive render``: the keyword arguments
    given here win over them, and they over the preset's (or ``config``'s) values; a
    ``threshold`` or ``quality`` given here replaces the scene's target, whichever it is. A
    bad value in the scene is a ``ValueError`` when it loads, before any rendering.
    ``result.settings`` holds what was used.

    A fallback to the slow ``scalar_rgb`` variant (``variant="auto"`` without a usable libLLVM
    or GPU) is a ``RuntimeWarning`` and the first of ``result.notes``.

    Returns
    -------
    RenderResult
        The image is H x W x C float32. A Ctrl-C anywhere in the call returns what has been
        rendered so far, with ``stop_reason == "interrupted"`` (the first one lets the running
        pass finish, a second abandons it; see :mod:`progressive.interrupts`).
    """
    as_int_seed(seed)  # misuse fails here, before Mitsuba loads
    check_defines(defines)
    interrupts.check_event(stop_event)
    if not (isinstance(progress, bool) or progress is None or callable(progress)):
        raise TypeError(
            f"progress must be True, False or a callable taking a ProgressEvent, got {progress!r}"
        )
    overrides = settings_mod.from_aliases(
        dict(
            threshold=threshold,
            model=model,
            min_spp=min_spp,
            max_spp=max_spp,
            time_limit=time_limit,
            luminance_scale=luminance_scale,
            **settings_overrides,
        )
    )
    # A Ctrl-C while Mitsuba loads is held until the loop, which then returns at once.
    with interrupts.guard(stop_event) as g:
        chosen, fallback = select_variant(variant)
        if fallback:
            # The CLI prints it; a caller of the library gets it as a warning, and in the
            # result's notes with what else was done differently from what was asked.
            warnings.warn(fallback, RuntimeWarning, stacklevel=2)
        loaded = load_scene(scene, defines=defines)
        renderer = MitsubaRenderer(loaded, sensor=sensor)
        if fallback:
            renderer.notes.insert(0, fallback)
        # The scene's own <integrator type="perceptual"> settings, under the arguments.
        preset, overrides = settings_mod.with_scene_settings(
            preset=preset, config=config, overrides=overrides, scene=renderer.perceptual
        )
        return render_renderer(
            renderer,
            preset=preset,
            config=config,
            seed=seed,
            overrides=overrides,
            progress=progress,
            stop_event=stop_event or g.stop_event,
            checkpoint=checkpoint,
            resume=resume,
            scene_id=scene_key(scene, defines),
            variant=chosen,
            live_name=live_name or _live_name(scene),
        )


def _live_name(scene) -> str:
    return Path(scene).name if isinstance(scene, (str, Path)) else "progressive.render"


def _undershoot(values, name: str, clip: bool):
    """``values`` with negative pixels clipped to 0 when ``clip``; else a ValueError naming them."""
    array = np.asarray(values)
    if array.dtype.kind != "f":
        return array  # metric_core refuses other kinds, naming the argument
    negative = array < 0
    if not negative.any():
        return array
    if not clip:
        first = np.unravel_index(int(np.argmax(negative)), negative.shape)
        raise ValueError(
            f"{name} has {int(negative.sum())} negative values (first at row "
            f"{first[0]}, column {first[1]}, value {float(array[first]):.4g}): "
            f"pass clip_negative=True to read them as black, as the stop does "
            f"with filter undershoot (Mitchell, Lanczos), or clamp them first"
        )
    return np.maximum(array, 0)


def measure_error(image, reference, *, settings: Settings, clip_negative: bool = False) -> float:
    """The true error of ``image`` against ``reference``, in the unit of the threshold.

    Under ``settings`` (a result's ``.settings``), the quantity that ``estimated_error``
    estimates, as the unit defines it (:meth:`progressive.units.Unit.measure`). With ``unit =
    "visibility"``: :func:`metric_core.visible_error` with the reference's adaptation, in
    multiples of the detection threshold. With ``unit = "relative"``: ``sqrt(D(image,
    reference) / E(reference))``, the visible error over the visible signal; ``D`` is the energy
    of the CSF-filtered difference (``estimator = "complex"``) or the paper's magnitude distance
    (``"magnitude"``); ``E`` the reference's perceptual energy.

    Negative pixels (a reconstruction filter's undershoot) are refused unless
    ``clip_negative``, which reads them as black, as the stop's estimator does.
    """
    if not isinstance(settings, Settings):
        raise TypeError(
            f"settings must be a progressive.Settings (a result's .settings), got "
            f"{type(settings).__name__}"
        )
    if not isinstance(clip_negative, bool):
        raise TypeError(f"clip_negative must be True or False, got {clip_negative!r}")
    image = _undershoot(image, "image", clip_negative)
    reference = _undershoot(reference, "reference", clip_negative)
    if settings.viewing == "life-size" and not settings.fov_deg > 0:
        raise ValueError(
            "settings.fov_deg is 0: pass a result's .settings, which hold the field "
            "of view used, or set fov_deg"
        )
    return get_unit(settings.unit).measure(image, reference, settings=settings)
