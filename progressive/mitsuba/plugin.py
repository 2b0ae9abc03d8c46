"""The ``perceptual`` Mitsuba integrator plugin: ``mi.render(scene)`` renders progressively.

A leaf: it reads and checks its parameters once, turns them into settings overrides, and runs
:func:`progressive.loop.run.render_renderer` (never :mod:`progressive.api`) on a
:class:`progressive.mitsuba.renderer.MitsubaRenderer` of the scene it is asked to render. It
registers itself with :func:`progressive.mitsuba.backend.on_variant_set`, so that every variant
set through :func:`~progressive.mitsuba.backend.select_variant` has it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from metric_core import closest_name
from progressive.loop.run import render_renderer
from progressive.loop.schedule import as_int_seed
from progressive.mitsuba.backend import _mi, _mitsuba_imported, check_llvm_variant, on_variant_set
from progressive.mitsuba.renderer import MitsubaRenderer
from progressive.settings import (
    ALIASES,
    DEFAULT_PRESET,
    choices,
    coerce,
    field_doc,
    field_names,
    field_type,
    from_aliases,
    resolve,
    with_scene_settings,
)

_REGISTERED_VARIANTS: set[str] = set()
_PLUGIN_CLASSES: dict[str, type] = {}

#: The plugin's parameters: every setting (:class:`progressive.settings.Settings`), under its
#: field name or its public alias (``time_limit``), and one nested integrator.
_PLUGIN_PARAMS = (*field_names(), *ALIASES)
#: Mitsuba's name of each settings type, for the parameter table.
_MITSUBA_TYPES = {str: "|string|", float: "|float|", int: "|int|", bool: "|bool|"}


# --------------------------------------------------------------------------------------------
# The `perceptual` integrator plugin
# --------------------------------------------------------------------------------------------

_PLUGIN_DOC = """Progressive rendering that stops when the perceptual error is low enough.

    Wraps another integrator and renders it in passes through :mod:`progressive.loop`, stopping
    when the CSF-based error estimate falls below ``threshold`` (or a sample or time limit is
    reached). Only the parameters given are passed on; the others keep the preset's values.
    Every setting of :class:`progressive.settings.Settings` is a parameter (the table below is
    made from its declaration); ``mi.render(..., spp=N)`` with N > 0 sets ``max_spp`` to N.

    .. pluginparameters::

     * - (nested integrator)
       - |integrator|
       - The integrator that renders the passes, given as an unnamed child (XML) or any key
         (dict, e.g. ``'nested'``). (Default: ``path``)
{settings_rows}

    Attributes
    ----------
    nested : mitsuba.Integrator
        The wrapped integrator.
    overrides : dict
        The given parameters other than ``preset``, as :class:`progressive.settings.Settings`
        fields (``time_limit`` becomes ``time_limit_s``), as passed to ``render_renderer``.
    preset : str or None
    last_result : progressive.api.RenderResult or None
        The result of the latest ``render`` call.
    """


def _settings_rows() -> str:
    """The ``pluginparameters`` rows of the settings, from their declaration."""
    aliases = {field: alias for alias, field in ALIASES.items()}
    rows = []
    for name in field_names():
        doc = field_doc(name)
        try:
            doc += " (" + ", ".join(f"``{c}``" for c in choices(name)) + ")"
        except KeyError:  # no fixed set of values
            pass
        shown = f"{name} (or {aliases[name]})" if name in aliases else name
        rows.append(
            f"     * - {shown}\n       - {_MITSUBA_TYPES[field_type(name)]}\n       - {doc}"
        )
    return "\n".join(rows)


def _read_plugin_props(mi, props) -> tuple[Any, dict[str, Any]]:
    """Nested integrator and typed parameters of a ``perceptual`` Properties object (their
    ranges are the settings' to check, with the same messages as every entry point)."""
    nested = None
    out: dict[str, Any] = {}
    for key in list(props.keys()):
        value = props[key]
        if isinstance(value, mi.Integrator):
            if nested is not None:
                raise ValueError("perceptual: give one nested integrator, got several")
            nested = value
            continue
        if key not in _PLUGIN_PARAMS:
            raise ValueError(
                f"perceptual: unknown parameter '{key}'"
                f"{closest_name(key, _PLUGIN_PARAMS)} (valid: "
                f"{', '.join(_PLUGIN_PARAMS)}, and one nested integrator)"
            )
        out[key] = coerce(ALIASES.get(key, key), value, "perceptual")
    if nested is None:
        nested = mi.load_dict({"type": "path"})
    return nested, out


def _make_plugin_class(mi):
    # Built per variant: the base class (mi.SamplingIntegrator) is the variant's own.
    class PerceptualIntegrator(mi.SamplingIntegrator):
        __doc__ = _PLUGIN_DOC.replace("{settings_rows}", _settings_rows())
        _progressive_perceptual = True

        def __init__(self, props):
            super().__init__(props)
            nested, params = _read_plugin_props(mi, props)
            self.nested = nested
            self.preset: str | None = params.pop("preset", None)
            self.overrides: dict[str, Any] = from_aliases(params)
            # An unknown preset or a bad combination is an error when the scene loads, not at
            # the first mi.render.
            try:
                resolve(preset=self.preset, **self.overrides)
            except (ValueError, TypeError) as exc:
                raise ValueError(f"perceptual: {exc}") from None
            self.last_result = None

        def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
            if not develop:
                raise ValueError(
                    "the perceptual integrator returns developed images only: "
                    "call render with develop=True"
                )
            check_llvm_variant(mi.variant())
            renderer = MitsubaRenderer(scene, sensor=sensor, integrator=self.nested)
            # Its own parameters, under mi.render's spp (the precedence of progressive.render).
            preset, overrides = with_scene_settings(
                overrides={"max_spp": int(spp)} if int(spp) > 0 else None, scene=self
            )
            result = render_renderer(
                renderer,
                preset=preset,
                seed=as_int_seed(seed),
                overrides=overrides,
                live_name="mi.render",
            )
            self.last_result = result
            # Every channel of the film's bitmap (what the `mitsuba` command writes): Y for a
            # luminance film, else RGB; then alpha and the AOVs of an aov/moment integrator.
            image = np.ascontiguousarray(result.film_image()[0], dtype=np.float32)
            if image.ndim == 2:
                image = image[..., None]
            return mi.TensorXf(image)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            # Lets the plugin sit inside e.g. an `aov` integrator: one sample is the nested one's.
            return self.nested.sample(scene, sampler, ray, medium, active)

        def aov_names(self):
            return self.nested.aov_names()

        def to_string(self):
            # The preset the run uses: the last run's, else the one given, else the default.
            if self.last_result is not None:
                preset = self.last_result.settings.preset
            else:
                preset = self.preset if self.preset is not None else DEFAULT_PRESET
            given = "".join(f", {k}={v!r}" for k, v in self.overrides.items())
            return f"PerceptualIntegrator[preset={preset!r}{given}, nested={self.nested}]"

    return PerceptualIntegrator


def register_plugin(mi=None) -> None:
    """Register the ``perceptual`` integrator for the current variant (idempotent).

    After this, ``<integrator type="perceptual">`` in XML and ``{'type': 'perceptual'}`` in
    dicts load a :class:`PerceptualIntegrator`, and ``mi.render(scene)`` renders progressively.
    ``mi`` is the mitsuba module with a variant set (the backend's hook passes it).
    """
    if mi is None:
        mi = _mitsuba_imported()
    if mi is None or mi.variant() is None:
        mi = _mi()
    variant = mi.variant()
    # `import progressive` after mi.set_variant("llvm_...") on a too old libLLVM: say so here,
    # rather than let the first kernel abort the process.
    check_llvm_variant(variant)
    if variant in _REGISTERED_VARIANTS:
        return
    cls = _PLUGIN_CLASSES.get(variant)
    if cls is None:
        cls = _PLUGIN_CLASSES[variant] = _make_plugin_class(mi)
    mi.register_integrator("perceptual", lambda props: cls(props))
    _REGISTERED_VARIANTS.add(variant)


def plugin_class():
    """The ``PerceptualIntegrator`` class for the current variant (for isinstance checks)."""
    mi = _mi()
    register_plugin()
    return _PLUGIN_CLASSES[mi.variant()]


on_variant_set(register_plugin)
