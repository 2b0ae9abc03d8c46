"""Where settings come from: the shipped presets, user config files, a scene's own settings and
the caller's overrides, in that order of precedence (lowest first: the built-in defaults, the
preset or ``--config FILE``, the scene's, then explicit arguments or command-line flags).

The presets are package data, ``progressive/presets/*.toml``, read with :mod:`importlib.resources`
so that a wheel or a plain ``pip install`` has them too; each key is documented inline there.
"""

from __future__ import annotations

import importlib.resources
import os
import tomllib
from pathlib import Path

from metric_core import closest_name

from ._declared import Settings, _check_keys, check_value, coerce

#: Folder of the shipped presets, inside the package (a Traversable; a Path when installed).
PRESET_DIR = importlib.resources.files("progressive") / "presets"

#: The preset used when none is named (``progressive.render``, the CLI, the plugin).
DEFAULT_PRESET = "preview"


def _preset_files() -> dict:
    return {p.name[: -len(".toml")]: p for p in PRESET_DIR.iterdir() if p.name.endswith(".toml")}


def preset_names() -> list[str]:
    """The shipped presets' names, sorted."""
    return sorted(_preset_files())


def read_toml(path, *, kind: str = "config file") -> dict:
    """A TOML file as a dict; a missing or malformed file is a one-line error naming ``kind``."""
    if isinstance(path, (str, os.PathLike)):
        path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{kind} {path} is a folder: give a TOML file")
    if not path.is_file():
        raise FileNotFoundError(f"{kind} not found: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{kind} {path} is not valid TOML: {exc}") from None


def load_file(path, *, source: str | None = None) -> dict:
    """Read one TOML settings file: its keys, types and each value's own range (the rules
    between settings are checked on use, with the other values)."""
    values = read_toml(path)
    source = source or str(path)
    _check_keys(values, source=source)
    values = {k: coerce(k, v, source) for k, v in values.items()}
    for key, value in values.items():
        try:
            check_value(key, value)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None
    return values


def load_preset(name: str) -> dict:
    """The values of a shipped preset, by name (case-insensitive)."""
    files = _preset_files()
    names = sorted(files)
    for candidate in names:
        if candidate.lower() == str(name).lower():
            return {**load_file(files[candidate]), "preset": candidate}
    raise ValueError(
        f"unknown preset '{name}'{closest_name(str(name), names)} (valid: {', '.join(names)})"
    )


#: Public spellings outside :class:`Settings`, each for one field: ``progressive.render``'s
#: ``time_limit=`` keyword and the plugin's ``time_limit`` parameter (docs/python-api.md and docs/plugin.md).
ALIASES = {"time_limit": "time_limit_s"}


def from_aliases(values: dict) -> dict:
    """``values`` with every alias renamed to its field; giving both spellings is a TypeError."""
    out = dict(values)
    for alias, name in ALIASES.items():
        if alias not in out:
            continue
        value = out.pop(alias)
        if value is not None and out.get(name) is not None:
            raise TypeError(f"give {alias} or {name}, not both")
        if value is not None or name not in out:
            out[name] = value
    return out


class _PresetNotGiven:
    """The type of :data:`PRESET_NOT_GIVEN` (one instance; its repr is what a signature shows)."""

    def __repr__(self) -> str:
        return f"<the scene's preset, else {DEFAULT_PRESET!r}>"


#: ``preset`` left out by the caller, told apart from an explicit ``None`` (no preset: the
#: built-in defaults): the scene's own ``perceptual`` preset is then used, else
#: :data:`DEFAULT_PRESET`.
PRESET_NOT_GIVEN = _PresetNotGiven()

#: The stop's target, given as either key: the caller's replaces the scene's, whichever key
#: each used (one target, never both).
_TARGET_KEYS = ("threshold", "quality")


def with_scene_settings(
    *, preset=PRESET_NOT_GIVEN, config=None, overrides: dict | None = None, scene=None
) -> tuple[str | None, dict]:
    """The ``preset`` and ``overrides`` of a render whose scene carries settings of its own.

    ``scene`` is the scene's ``perceptual`` integrator (anything with ``preset``, a name or
    None, and ``overrides``, a dict of :class:`Settings` fields), or None. Precedence, lowest
    first: the built-in defaults; the caller's ``preset`` (else, without a ``config``, the
    scene's, else :data:`DEFAULT_PRESET`) or ``config`` file; the scene's overrides; the
    caller's ``overrides`` (``None`` values count as not given). A target the caller gives
    (``threshold`` or ``quality``) replaces the scene's, whichever of the two it is. The
    result goes to :func:`resolve` (or ``render_renderer``) unchanged. The one rule of
    ``progressive.render``, ``progressive render`` and the plugin's ``mi.render``.
    """
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    scene_preset = getattr(scene, "preset", None)
    scene_overrides = dict(getattr(scene, "overrides", None) or {})
    if preset is PRESET_NOT_GIVEN:
        preset = None if config is not None else scene_preset or DEFAULT_PRESET
    if any(k in given for k in _TARGET_KEYS):
        for key in _TARGET_KEYS:
            scene_overrides.pop(key, None)
    return preset, {**scene_overrides, **given}


def resolve(*, preset: str | None = DEFAULT_PRESET, config=None, **overrides) -> Settings:
    """Defaults, then the preset or the config file, then the overrides (``None`` = not given),
    under the rules between settings (:meth:`Settings.from_layers`). Each file is read once."""
    file_values = load_file(config) if config is not None else {}
    if preset is not None:
        base = {**load_preset(preset), **file_values}
    elif config is not None:
        base = {**file_values, "preset": Path(config).name}
    else:
        base = {}
    given = {k: v for k, v in overrides.items() if v is not None}
    _check_keys(given, source="arguments")
    given = {k: coerce(k, v, "arguments") for k, v in given.items()}
    return Settings.from_layers(base, {**file_values, **given}, given)
