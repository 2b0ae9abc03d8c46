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
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

import importlib
import sys

#: Public name -> the submodule that defines it. Imported on first use (PEP 562), so that
#: ``import progressive.cli`` is quick and the command can take over Ctrl-C before NumPy,
#: SciPy and Mitsuba load.
_EXPORTS = {
    "measure_error": "api",
    "render": "api",
    "render_renderer": "api",
    "CheckpointError": "errors",
    "CheckpointMismatch": "errors",
    "CheckpointUnreadable": "errors",
    "LibLLVMUnusable": "errors",
    "pass_seed": "loop",
    "PassSums": "renderer",
    "Renderer": "renderer",
    "PassRecord": "result",
    "ProgressEvent": "result",
    "RenderResult": "result",
    "Settings": "settings",
    "preset_names": "settings",
    "resolve_settings": "settings",
}
_RENAMED = {"resolve_settings": "resolve"}

__all__ = sorted([*_EXPORTS, "register"])


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), _RENAMED.get(name, name))
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


def register() -> None:
    """Register the ``perceptual`` integrator for the current Mitsuba variant."""
    from .mitsuba import register_plugin

    register_plugin()


def _prepare_libllvm() -> None:
    # Before Mitsuba is imported, point Dr.Jit at this environment's libLLVM >= 16 (it reads
    # the variable only when first imported): then `import progressive` first, `import mitsuba`
    # second works even without the progressive_libllvm.pth start-up hook, and a value naming
    # an LLVM 14/15 is replaced. The light start-up module, not progressive.mitsuba (which
    # loads NumPy): importing this package stays quick.
    if "drjit" in sys.modules:
        return
    try:
        import _progressive_libllvm
    except ImportError:  # a source tree on sys.path, not installed
        return
    _progressive_libllvm.set_env(replace_old=True)


def _register_if_variant_set() -> None:
    # Only when Mitsuba is already imported with a variant: importing it here would pin the
    # variant (and its libLLVM) before the user chose one.
    mi = sys.modules.get("mitsuba")
    if mi is not None and getattr(mi, "variant", lambda: None)() is not None:
        register()


_prepare_libllvm()
_register_if_variant_set()
