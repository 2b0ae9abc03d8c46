"""What a render was, kept inside its image: the ``progressive:*`` attributes of OUT.exr's header.

An EXR copied away from its JSON sidecar still says how it was made: spp, why it stopped, the
estimated error against the target in the stop's unit, the display it was judged for, preset,
seed, variant, the Mitsuba and project versions, the scene and its hash, and the full settings
(as JSON, so that :func:`progressive.measure_error` can be given them again). They are written
through OpenImageIO (:func:`metric_core.io.write_exr`) by :func:`progressive.outputs.write_render`,
anew on every write, so a resumed render's file holds the resumed totals; ``progressive info
OUT.exr`` prints them (:func:`read`, :func:`describe`).

Numbers are EXR ``int`` (32-bit) or ``float`` (32-bit: OpenImageIO 3.2's Python binding writes no
doubles), texts ``string``; a value that is unknown (no estimate yet) is left out.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

#: Every attribute this module writes starts with it.
PREFIX = "progressive:"


def _unit(name: str):
    """The registry's entry for ``name``, or None for a unit this install does not know (a
    file written by another version): its facts are still shown, from what the file says."""
    from .units import get_unit

    try:
        return get_unit(name)
    except ValueError:
        return None


def unit_label(unit: str) -> str:
    """What a value in ``unit`` is, in words (the unit's label)."""
    entry = _unit(unit)
    return entry.label if entry is not None else unit


def format_value(value, unit: str) -> str:
    """A value in ``unit`` for people (the unit's format: ``0.8123``, ``9.52 JOD``), ``n/a``
    when unknown."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    entry = _unit(unit)
    return entry.format(float(value)) if entry is not None else f"{float(value):.4g}"


def project_version() -> str:
    """This project's installed version (its package metadata), else metric_core's."""
    from importlib import metadata

    try:
        return metadata.version("perceptual-progressive")
    except metadata.PackageNotFoundError:
        import metric_core

        return metric_core.__version__


def _int_or_text(value: int):
    # EXR ints are 32-bit; a larger seed stays exact as text.
    return int(value) if -(2**31) <= int(value) < 2**31 else str(int(value))


def attributes(result, *, scene: str = "", mitsuba: str = "") -> dict:
    """The header attributes for ``result`` (a :class:`progressive.RenderResult`), by name.

    ``scene`` is the scene as given (a path, or a description of a built-in one); ``mitsuba``
    the Mitsuba version that rendered it ("" for another renderer).
    """
    s = result.settings
    target = s.target()
    estimate = result.estimated_error
    denoise = result.denoise or {}
    facts = {
        "version": project_version(),
        "mitsuba": mitsuba,
        "variant": result.variant,
        "spp": int(result.spp),
        "stop_reason": result.stop_reason,
        "estimated_error": None if estimate is None or math.isnan(estimate) else float(estimate),
        "unit": s.unit,
        "unit_label": unit_label(s.unit),
        "target": float(target["threshold"]),
        "target_quality_jod": (
            None if target["quality_jod"] is None else float(target["quality_jod"])
        ),
        "quality_given": int(bool(target["quality_given"])),
        "viewing": s.viewing,
        "ppd": float(result.ppd),
        "fov_deg": float(s.fov_deg) if s.viewing == "life-size" else None,
        "luminance_scale_cd_m2": float(s.luminance_scale),
        "preset": s.preset,
        "seed": _int_or_text(result.seed),
        "scene": str(scene),
        "scene_hash": result.scene_key,
        "resumed_from_spp": int(result.resumed_from_spp),
        "passes": len(result.passes),
        "wall_s": float(result.wall_s),
        "denoise": (
            f"{denoise.get('denoiser', s.denoise)}, output {denoise.get('output', '?')}"
            if s.denoise != "none"
            else None
        ),
        "settings": json.dumps(s.as_dict(), sort_keys=True),
        "sampling_hash": s.sampling_hash(),
    }
    out = {PREFIX + k: v for k, v in facts.items() if v is not None and v != ""}
    software = f"perceptual-progressive {facts['version']}"
    if mitsuba:
        software += f" (Mitsuba {mitsuba}, {result.variant})"
    out["Software"] = software
    return out


def read(path) -> dict:
    """The ``progressive:*`` attributes of an image file, without the prefix; ``settings``
    parsed back to a dict. Empty for a file that has none."""
    from metric_core.io import read_exr_attributes

    raw = read_exr_attributes(path, prefix=PREFIX)
    facts = {name[len(PREFIX) :]: value for name, value in raw.items()}
    if isinstance(facts.get("settings"), str):
        try:
            facts["settings"] = json.loads(facts["settings"])
        except ValueError:
            pass  # not ours to repair: shown as it is
    return facts


def from_sidecar(data: dict) -> dict:
    """The same facts from a render's JSON sidecar (a render written before the attributes)."""
    s = data.get("settings") or {}
    target = data.get("target") or {}
    display = data.get("display") or {}
    facts = {
        "spp": data.get("spp"),
        "stop_reason": data.get("stop_reason"),
        "estimated_error": data.get("estimated_error"),
        "unit": s.get("unit"),
        "target": target.get("threshold", s.get("threshold")),
        "target_quality_jod": target.get("quality_jod"),
        "viewing": display.get("viewing"),
        "ppd": display.get("ppd_used"),
        "fov_deg": display.get("fov_deg"),
        "luminance_scale_cd_m2": display.get("luminance_scale_cd_m2"),
        "preset": s.get("preset"),
        "seed": data.get("seed"),
        "variant": data.get("variant"),
        "scene": data.get("scene"),
        "scene_hash": data.get("scene_key"),
        "resumed_from_spp": data.get("resumed_from_spp"),
        "passes": len(data["passes"]) if isinstance(data.get("passes"), list) else None,
        "wall_s": data.get("wall_s"),
        "settings": s or None,
    }
    if facts["unit"]:
        facts["unit_label"] = unit_label(facts["unit"])
    return {k: v for k, v in facts.items() if v is not None and v != ""}


def sidecar_path(path) -> Path:
    """OUT.json beside OUT.exr."""
    return Path(path).with_suffix(".json")


def describe(facts: dict) -> list[tuple[str, str]]:
    """The facts as (label, text) lines for people, in a fixed order; unknown ones left out."""
    lines = []

    def add(label, text):
        if text:
            lines.append((label, text))

    parts = [f"perceptual-progressive {facts['version']}"] if "version" in facts else []
    if facts.get("mitsuba") or facts.get("variant"):
        mitsuba = f"Mitsuba {facts.get('mitsuba', '')}".rstrip()
        parts.append(f"{mitsuba} ({facts['variant']})" if facts.get("variant") else mitsuba)
    add("rendered by", ", ".join(parts))
    scene = str(facts.get("scene", ""))
    if facts.get("scene_hash"):
        scene = f"{scene} (hash {facts['scene_hash']})".strip()
    add("scene", scene)
    if "spp" in facts:
        spp = f"{facts['spp']} spp"
        if facts.get("resumed_from_spp"):
            spp += f" (resumed from {facts['resumed_from_spp']})"
        if facts.get("passes") is not None:
            spp += f", {facts['passes']} passes"
        if facts.get("wall_s") is not None:
            spp += f", {float(facts['wall_s']):.1f} s"
        add("samples", spp)
    add("stopped", str(facts.get("stop_reason", "")))
    unit = str(facts.get("unit", ""))
    if unit:
        label = facts.get("unit_label") or unit_label(unit)
        add("estimate", f"{format_value(facts.get('estimated_error'), unit)} {label}")
        target = format_value(facts.get("target"), unit)
        jod = facts.get("target_quality_jod")
        entry = _unit(unit)
        if entry is not None and entry.jod_of(1.0) is not None:
            # The target is a JOD already: the quality asked for ("9.50 JOD"; the stop waited
            # for its margin above it), not "9.55 JOD (quality 9.5 JOD)".
            if jod is not None:
                target = format_value(float(jod), unit)
            jod = None
        if jod is not None:
            target += (
                f" (quality {float(jod):.3g} JOD)"
                if facts.get("quality_given", 1)
                else f" (about {float(jod):.3g} JOD by the calibration)"
            )
        add("target", target)
    ppd = f"{float(facts['ppd']):.3g} ppd" if facts.get("ppd") is not None else ""
    if facts.get("viewing") == "life-size":
        fov = facts.get("fov_deg")
        display = "life-size" + (f", {float(fov):.3g} deg field of view" if fov else "")
        display += f" ({ppd})" if ppd else ""
    elif facts.get("viewing"):
        display = f"a {facts['viewing']} at {ppd}" if ppd else str(facts["viewing"])
    else:
        display = ppd
    if facts.get("luminance_scale_cd_m2") is not None:
        display += f", {float(facts['luminance_scale_cd_m2']):g} cd/m^2 per unit"
    add("viewed on", display.strip(", "))
    if facts.get("preset") or facts.get("seed") is not None:
        add("preset", f"{facts.get('preset') or '(none)'}, seed {facts.get('seed', '?')}")
    add("denoise", str(facts.get("denoise", "")))
    return lines
