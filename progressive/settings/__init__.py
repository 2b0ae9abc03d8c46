"""Render settings: every key declared once, and where a render's settings come from.

- :mod:`._declared`: the keys (type, default, documentation, checks), the frozen
  :class:`Settings` that every result carries, and the rules between keys;
- :mod:`._layers`: the shipped presets, user config files, a scene's own settings and the
  caller's overrides, layered in that order (:func:`resolve`).

Everything is imported from here (``progressive.settings``); the two modules are its parts.
"""

from ._declared import (
    _FIELDS,  # noqa: F401 (the tests read the declaration table)
    BARE_THRESHOLD_UNIT,
    CONTROLLER_MODELS,
    DEFAULT_QUALITY_JOD,
    DENOISE_CHOICES,
    ESTIMATORS,
    QUALITY_UNIT,
    SCHEDULES,
    SPP_LIMIT,
    UNITS,
    VIEW_ONLY,
    VIEWINGS,
    Settings,
    check_value,
    choices,
    coerce,
    field_doc,
    field_names,
    field_type,
    setting,
    settings_table,
    validate,
)
from ._layers import (
    ALIASES,
    DEFAULT_PRESET,
    PRESET_DIR,
    PRESET_NOT_GIVEN,
    from_aliases,
    load_file,
    load_preset,
    preset_names,
    read_toml,
    resolve,
    with_scene_settings,
)

__all__ = [
    "ALIASES",
    "BARE_THRESHOLD_UNIT",
    "CONTROLLER_MODELS",
    "DEFAULT_PRESET",
    "DEFAULT_QUALITY_JOD",
    "DENOISE_CHOICES",
    "ESTIMATORS",
    "PRESET_DIR",
    "PRESET_NOT_GIVEN",
    "QUALITY_UNIT",
    "SCHEDULES",
    "SPP_LIMIT",
    "UNITS",
    "VIEWINGS",
    "VIEW_ONLY",
    "Settings",
    "check_value",
    "choices",
    "coerce",
    "field_doc",
    "field_names",
    "field_type",
    "from_aliases",
    "load_file",
    "load_preset",
    "preset_names",
    "read_toml",
    "resolve",
    "setting",
    "settings_table",
    "validate",
    "with_scene_settings",
]
