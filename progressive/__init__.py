"""progressive: render with Mitsuba 3 until the eye would see no more noise.

``progressive.render(scene)`` is a drop-in for ``mi.render`` that decides the spp itself.
Importing this package also registers the ``perceptual`` integrator plugin for the Mitsuba
variant already set, if any; :func:`progressive.register` does it for a variant set later.

The package, bottom up: :mod:`~progressive.settings` (presets shipped as package data),
:mod:`~progressive.result`, :mod:`~progressive.renderer` (the renderer protocol),
:mod:`~progressive.checkpoint`, :mod:`~progressive.loop` (the loop and its stop rule),
:mod:`~progressive.mitsuba` (the one place Mitsuba is used), :mod:`~progressive.api`,
:mod:`~progressive.outputs`, :mod:`~progressive.batch`, and :mod:`~progressive.cli` on top.

References
----------
.. [1] Rushmeier, H., Ward, G., Piatko, C., Sanders, P. & Rust, B. (1995). Comparing real and
    synthetic images: some ideas about metrics. In *Rendering Techniques '95* (Proc. 6th
    Eurographics Rendering Workshop, Dublin), pp. 82-91. Springer, Vienna.
"""

import sys

from .api import measure_error, render, render_renderer
from .errors import CheckpointError, CheckpointMismatch, CheckpointUnreadable
from .loop import pass_seed
from .renderer import PassSums, Renderer
from .result import PassRecord, ProgressEvent, RenderResult
from .settings import Settings, preset_names, resolve as resolve_settings

__all__ = [
    "CheckpointError", "CheckpointMismatch", "CheckpointUnreadable", "PassRecord", "PassSums", "ProgressEvent", "RenderResult", "Renderer", "Settings",
    "measure_error", "pass_seed", "preset_names", "register", "render", "render_renderer",
    "resolve_settings",
]


def register() -> None:
    """Register the ``perceptual`` integrator for the current Mitsuba variant."""
    from .mitsuba import register_plugin

    register_plugin()


def _register_if_variant_set() -> None:
    # Only when Mitsuba is already imported with a variant: importing it here would pin the
    # variant (and its libLLVM) before the user chose one.
    mi = sys.modules.get("mitsuba")
    if mi is not None and getattr(mi, "variant", lambda: None)() is not None:
        register()


_register_if_variant_set()
