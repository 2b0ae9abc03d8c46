"""progressive: render with Mitsuba 3 until the eye would see no more noise.

``progressive.render(scene)`` is a drop-in for ``mi.render`` that decides the spp itself.
Importing this package also registers the ``perceptual`` integrator plugin for the Mitsuba
variant already set, if any; :func:`progressive.register` does it for a variant set later.
"""

import sys

from .api import measure_error, render, render_renderer
from .controller import ProgressEvent, pass_seed
from .renderer import PassSums, Renderer
from .result import PassRecord, RenderResult
from .settings import Settings, preset_names, resolve as resolve_settings

__all__ = [
    "PassRecord", "PassSums", "ProgressEvent", "RenderResult", "Renderer", "Settings",
    "measure_error", "pass_seed", "preset_names", "register", "render", "render_renderer",
    "resolve_settings",
]


def register() -> None:
    """Register the ``perceptual`` integrator for the current Mitsuba variant."""
    from .mitsuba_adapter import register_plugin

    register_plugin()


def _register_if_variant_set() -> None:
    # Only when Mitsuba is already imported with a variant: importing it here would pin the
    # variant (and its libLLVM) before the user chose one.
    mi = sys.modules.get("mitsuba")
    if mi is not None and getattr(mi, "variant", lambda: None)() is not None:
        register()


_register_if_variant_set()
