"""Mitsuba 3 behind the :class:`~progressive.renderer.Renderer` boundary.

Importing this package never imports Mitsuba; :mod:`~progressive.mitsuba.backend` does, lazily,
after pointing Dr.Jit at a usable libLLVM. The modules, bottom up:

- :mod:`~progressive.mitsuba.backend`: libLLVM discovery (:func:`find_libllvm`,
  :func:`parse_llvm_major`), :func:`select_variant`, :func:`mitsuba_version`;
- :mod:`~progressive.mitsuba.scene`: :func:`load_scene`, :func:`parse_defines`,
  :func:`default_scene_dict`, :func:`fov_x_deg_from_axis`;
- :mod:`~progressive.mitsuba.renderer`: :class:`MitsubaRenderer` (full-frame passes and, from
  :mod:`~progressive.mitsuba.pixels`, per-pixel adaptive sampling, as raw sums), with
  :mod:`~progressive.mitsuba.splat` below it
  (bit-reproducible passes through non-box filters); :mod:`~progressive.mitsuba.albedo`:
  :func:`render_albedo`;
- :mod:`~progressive.mitsuba.plugin`: the ``perceptual`` integrator (:func:`register_plugin`),
  registered for every variant that :func:`select_variant` sets.

The name does not shadow the real ``mitsuba``: every import in the project is absolute.
"""

# _mi and _dr stay reachable here for the tests, which drive Mitsuba directly.
from .albedo import render_albedo
from .backend import (
    MIN_LLVM_MAJOR,
    _dr,  # noqa: F401
    _mi,  # noqa: F401
    check_variant_name,
    check_variant_usable,
    find_libllvm,
    log_to_stderr,
    mitsuba_module,
    mitsuba_version,
    on_variant_set,
    parse_llvm_major,
    select_variant,
)
from .plugin import plugin_class, register_plugin
from .renderer import MitsubaRenderer
from .scene import (
    check_defines,
    check_scene_file,
    default_scene_dict,
    fov_x_deg_from_axis,
    load_scene,
    parse_defines,
)

__all__ = [
    "MIN_LLVM_MAJOR",
    "MitsubaRenderer",
    "check_defines",
    "check_scene_file",
    "check_variant_name",
    "check_variant_usable",
    "default_scene_dict",
    "find_libllvm",
    "fov_x_deg_from_axis",
    "load_scene",
    "log_to_stderr",
    "mitsuba_module",
    "mitsuba_version",
    "on_variant_set",
    "parse_defines",
    "parse_llvm_major",
    "plugin_class",
    "register_plugin",
    "render_albedo",
    "select_variant",
]
