"""Scene input: XML files with ``-D`` parameters, dicts, loaded scenes; the sensor's field of view."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from progressive.mitsuba.backend import _mi, _mitsuba_module_unset, _short_message, _variant_ready

# --------------------------------------------------------------------------------------------
# Scene input
# --------------------------------------------------------------------------------------------


def parse_defines(items: Iterable[str] | None) -> dict[str, str]:
    """Turn command-line ``-D key=value`` strings into a dict for :func:`load_scene`.

    Parameters
    ----------
    items : iterable of str, or None
        Strings of the form ``key=value``; the value may contain ``=`` and may be empty.

    Returns
    -------
    dict of str to str

    Raises
    ------
    ValueError
        For an item without ``=`` or with an empty or non-identifier key.
    """
    out: dict[str, str] = {}
    for item in items or ():
        if not isinstance(item, str) or "=" not in item:
            raise ValueError(f"bad -D {item!r}: expected key=value")
        key, value = item.split("=", 1)
        key = key.strip()
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(
                f"bad -D {item!r}: expected key=value with key a name (letters, digits, _)"
            )
        out[key] = value
    return out


#: How :func:`load_scene` calls Mitsuba's loader. Shape merging (``optimize=True``, Mitsuba's
#: default) groups meshes in a hash table keyed by object addresses, so the order of the merged
#: shapes, and with it the order of the scene's emitters, changes from load to load (measured:
#: the two tube lights of the ``indirect_fluorescent`` room swapped in 12% of loads). Emitters
#: are sampled by index, so the same seed then gives another image. Not merging keeps the
#: file's order on every load; on the benchmark rooms (15 merged shapes against 30) a pass
#: took the same time either way (ratio 0.99-1.00, 64 spp at 128 x 90).
LOAD_OPTIONS = {"optimize": False}


#: A scene parameter where Mitsuba substitutes it: ``$name`` in an attribute value.
_PARAMETER = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")


def _xml_parameters(path: Path) -> list[str]:
    """The ``$name`` parameters an XML scene uses (for error messages)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return []
    names = set(_PARAMETER.findall(text))
    names |= set(re.findall(r"<default\s+name\s*=\s*\"([^\"]+)\"", text))
    return sorted(names)


def _unused_defines(state, defines: Mapping[str, str]) -> list[str]:
    """The defines that no file of a parsed scene substitutes.

    The parse state (``mi.parser.parse_file``) lists every file the scene reads, includes too;
    a define none of them names as ``$name`` is unused. Mitsuba's own check raises a
    RuntimeError whose text is all it says, which this replaces. A file that cannot be read
    again is left to the loader, whose message says why.
    """
    used: set[str] = set()
    for file in state.files:
        try:
            used |= set(_PARAMETER.findall(Path(str(file)).read_text(errors="replace")))
        except OSError:
            return []
    return sorted(set(defines) - used)


def check_defines(defines) -> dict[str, str]:
    """``defines`` as a dict of parameter name to string value; a TypeError or ValueError naming
    the problem for anything else (a list of ``-D`` strings, a non-name key, a nested value).

    Does not import Mitsuba, so callers check before it loads.
    """
    if defines is None:
        return {}
    if not isinstance(defines, Mapping):
        hint = (
            " (for 'name=value' strings, use progressive.mitsuba.parse_defines)"
            if isinstance(defines, (list, tuple))
            else ""
        )
        raise TypeError(
            f"defines must be a dict of scene parameter name to value, got "
            f"{type(defines).__name__}{hint}"
        )
    out = {}
    for key, value in defines.items():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"defines: bad parameter name {key!r} (letters, digits, _)")
        if isinstance(value, (dict, list, tuple, set)) or value is None:
            raise TypeError(f"defines: {key} must be a string or a number, got {value!r}")
        out[key] = str(value).lower() if isinstance(value, bool) else str(value)
    return out


def check_scene_file(scene, defines: Mapping[str, Any] | None = None) -> None:
    """Refuse an XML scene file that cannot load with these defines, found by Mitsuba's parser
    (``mi.parser``: the XML and every file it includes read, no plugin made, no mesh or texture
    loaded; well under a millisecond for a small file) instead of by loading it.

    What it finds: a missing file, a folder, a define Mitsuba's loader takes for its own option,
    a define the scene does not use, and anything the parser refuses (a malformed file, a value
    that is not the number or boolean its tag wants, as ``-D spp=abc`` for an ``<integer>``).
    A plugin name Mitsuba does not know is found only when the scene loads. Imports Mitsuba
    without setting a variant, so a batch checks every job's scene before any job renders.

    Raises
    ------
    FileNotFoundError
        If the path does not exist.
    ValueError
        For the rest (the message carries Mitsuba's reason).
    """
    defines = check_defines(defines)
    path = Path(scene).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"scene file not found: {path}")
    if not path.is_file():
        raise ValueError(f"scene path is not a file: {path}")
    taken = sorted(set(defines) & {"parallel", "optimize"})
    if taken:
        raise ValueError(
            f"-D {', '.join(taken)}: Mitsuba's loader takes this name for its "
            f"own option, so a scene parameter of that name cannot be set; "
            f"rename ${taken[0]} in {path}"
        )
    mi = _mitsuba_module_unset()
    # The parser's config wants a variant's name; parsing reads text into typed properties the
    # same way in every variant (colours become spectra only when plugins are made).
    config = mi.parser.ParserConfig(mi.variant() or "scalar_rgb")
    config.unused_parameters = mi.LogLevel.Debug  # reported below, in one line
    try:
        state = mi.parser.parse_file(config, str(path), **defines)
    except Exception as exc:  # Mitsuba reports every parse problem as RuntimeError
        # With defines, the fix is often one of them: say which were given (the file's line
        # and Mitsuba's reason are in its message).
        given = "; -D " + " ".join(f"{k}={v}" for k, v in defines.items()) if defines else ""
        raise ValueError(f"could not load scene {path}: {_short_message(exc)}{given}") from exc
    unused = _unused_defines(state, defines)
    if unused:
        used = _xml_parameters(path)
        raise ValueError(
            f"-D {', '.join(unused)}: scene {path} has no such parameter "
            f"(it uses: {', '.join(used) if used else 'none'}); drop the "
            f"define or check its spelling"
        )


def load_scene(scene: Any, *, defines: Mapping[str, Any] | None = None):
    """Load a Mitsuba scene from a file, a dict, or pass a loaded one through.

    Parameters
    ----------
    scene : mitsuba.Scene, str, path-like or dict
        A loaded scene (returned as is), the path of a Mitsuba XML file, or a scene dict as
        accepted by ``mi.load_dict``.
    defines : dict of str to str, optional
        Values for the XML file's ``$name`` parameters (as ``mitsuba -D name=value``).

    Returns
    -------
    mitsuba.Scene
        Files and dicts are loaded without Mitsuba's shape merging (:data:`LOAD_OPTIONS`), so
        that one seed gives one image on every load; a loaded scene is used as it is (load it
        with ``optimize=False`` for the same guarantee).

    Raises
    ------
    FileNotFoundError
        If the path does not exist.
    ValueError
        If Mitsuba cannot load the file or dict (the message carries Mitsuba's reason), a define
        names a parameter the scene does not use, or defines are given for a non-file scene.
    TypeError
        For any other kind of ``scene``.
    """
    defines = check_defines(defines)
    mi = _mi()
    # A variant set with mi.set_variant directly has not run the hooks: the scene may name
    # the perceptual integrator.
    _variant_ready(mi)
    if isinstance(scene, mi.Scene):
        if defines:
            raise ValueError("defines only apply to XML scene files, not to a loaded scene")
        return scene
    if isinstance(scene, Mapping):
        if defines:
            raise ValueError("defines only apply to XML scene files; put the values in the dict")
        try:
            loaded = mi.load_dict(dict(scene), **LOAD_OPTIONS)
        except Exception as exc:  # Mitsuba reports every parse problem as RuntimeError
            raise ValueError(f"could not load scene dict: {_short_message(exc)}") from exc
        if not isinstance(loaded, mi.Scene):
            raise ValueError(
                f"the dict describes a {type(loaded).__name__}, not a scene: give "
                f"it 'type': 'scene' at the top level"
            )
        return loaded
    if isinstance(scene, (str, os.PathLike)):
        path = Path(scene).expanduser()
        check_scene_file(path, defines)
        kwargs = dict(defines)
        try:
            loaded = mi.load_file(str(path), **LOAD_OPTIONS, **kwargs)
        except Exception as exc:  # Mitsuba reports every load problem as RuntimeError
            raise ValueError(f"could not load scene {path}: {_short_message(exc)}") from exc
        if not isinstance(loaded, mi.Scene):
            raise ValueError(f"{path} describes a {type(loaded).__name__}, not a <scene>")
        return loaded
    raise TypeError(
        f"scene must be a mitsuba.Scene, an XML path or a scene dict, got {type(scene).__name__}"
    )


def check_sensor_finite(sensor) -> None:
    """Refuse a sensor with a NaN or infinite parameter (field of view, clip planes, transform).

    Mitsuba loads such a sensor and renders an all-zero image from it, which the stop would call
    converged: found here, before any pass, as one line naming the parameter.
    """
    mi = _mi()
    params = mi.traverse(sensor)
    for key in params.keys():
        value = params[key]
        value = getattr(value, "matrix", value)  # a transform: its matrix
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            continue  # not a number (a bitmap, a string): not ours to judge
        if not np.isfinite(array).all():
            shown = array.ravel()[0] if array.size == 1 else "not finite"
            raise ValueError(
                f"the sensor's {key} is {shown}: Mitsuba would render a black image "
                f"from it; give the sensor finite values (check its fov, clip "
                f"planes and transforms, and the scene's -D values)"
            )


def default_scene_dict(resolution: int = 256) -> dict:
    """Mitsuba's Cornell box, square, with a box filter and an independent sampler.

    The box reconstruction filter makes passes about twice as fast as the default gaussian and
    lets :meth:`MitsubaRenderer.render_pixels` be used.

    Parameters
    ----------
    resolution : int
        Film width and height in pixels.

    Returns
    -------
    dict
        A scene dict for :func:`load_scene`.
    """
    if (
        isinstance(resolution, bool)
        or not isinstance(resolution, (int, np.integer))
        or resolution < 1
    ):
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    mi = _mi()
    d = mi.cornell_box()
    film = d["sensor"]["film"]
    film["width"] = int(resolution)
    film["height"] = int(resolution)
    film["rfilter"] = {"type": "box"}
    count = d["sensor"].get("sampler", {}).get("sample_count", 64)
    d["sensor"]["sampler"] = {"type": "independent", "sample_count": count}
    return d


# --------------------------------------------------------------------------------------------
# Field of view
# --------------------------------------------------------------------------------------------


def fov_x_deg_from_axis(fov_deg: float, fov_axis: str, width: int, height: int) -> float:
    """Horizontal field of view of a perspective camera, as Mitsuba's ``fov_axis`` defines it.

    Parameters
    ----------
    fov_deg : float
        The camera's ``fov`` in degrees.
    fov_axis : {"x", "y", "diagonal", "smaller", "larger"}
        The axis ``fov`` is measured along.
    width, height : int
        Film size in pixels (its aspect ratio matters).

    Returns
    -------
    float
        Horizontal field of view in degrees.
    """
    if not (0.0 < fov_deg < 180.0):
        raise ValueError(f"fov must be in (0, 180) degrees, got {fov_deg}")
    if width <= 0 or height <= 0:
        raise ValueError(f"film size must be positive, got {width} x {height}")
    aspect = width / height
    axis = fov_axis.lower()
    if axis == "smaller":
        axis = "y" if aspect > 1 else "x"
    elif axis == "larger":
        axis = "x" if aspect > 1 else "y"
    half_tan = math.tan(math.radians(fov_deg) / 2)
    if axis == "x":
        return float(fov_deg)
    if axis == "y":
        return math.degrees(2 * math.atan(half_tan * aspect))
    if axis == "diagonal":
        # The diagonal's half-extent on the unit-distance image plane is half_tan.
        half_w = half_tan * aspect / math.sqrt(1 + aspect * aspect)
        return math.degrees(2 * math.atan(half_w))
    raise ValueError(f"fov_axis must be one of x, y, diagonal, smaller, larger; got {fov_axis!r}")
