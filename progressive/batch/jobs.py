"""The job-file language of ``progressive batch``: a TOML file (or scene paths) expanded into jobs.

A job file lists scenes (globs), presets, thresholds, seeds and ``-D`` sets; their product is the
job list. Every :class:`Job` names its outputs, so that a rerun finds what an earlier run made.
"""

from __future__ import annotations

import dataclasses
import glob as globmod
import hashlib
import itertools
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from metric_core import closest_name

from .. import settings as settings_mod
from .pattern import output_path

_GROUP_KEYS = (
    "scenes",
    "scene",
    "presets",
    "preset",
    "thresholds",
    "threshold",
    "seeds",
    "seed",
    "defines",
    "config",
    "output",
    "sensor",
)
_TOP_KEYS = _GROUP_KEYS + ("job", "variant", "retries", "summary")
#: Settings fields that may be given in a job file (``preset`` and ``threshold`` are job keys).
_SETTINGS_KEYS = tuple(
    f.name
    for f in dataclasses.fields(settings_mod.Settings)
    if f.name not in ("preset", "threshold")
)


@dataclass(frozen=True)
class Job:
    """One render of a batch: a scene, its settings, a seed and where the outputs go.

    Attributes
    ----------
    name : str
        Unique within a batch: the output path without ``.exr``, relative to the job file's
        folder (or else the current folder) when it is inside it.
    scene : str
        Absolute path of the scene XML file.
    output : str
        Absolute path of ``OUT.exr``; ``OUT.json`` and ``OUT.ckpt.npz`` go beside it.
    preset, config : str or None
        The preset name and/or a TOML settings file, as for ``progressive render``.
    seed : int
    defines : tuple of (str, str)
        ``-D`` values for the XML file.
    overrides : tuple of (str, value)
        :class:`~progressive.settings.Settings` fields over the preset (``threshold``, ...).
    sensor : int
    variant : str
        Mitsuba variant, ``auto`` by default (the same for a whole batch).
    """

    name: str
    scene: str
    output: str
    preset: str | None = settings_mod.DEFAULT_PRESET
    config: str | None = None
    seed: int = 0
    defines: tuple = ()
    overrides: tuple = ()
    sensor: int = 0
    variant: str = "auto"

    @property
    def json_path(self) -> Path:
        return Path(self.output).with_suffix(".json")

    @property
    def checkpoint_path(self) -> Path:
        return Path(self.output).with_suffix(".ckpt.npz")

    @property
    def threshold(self) -> float:
        return self.settings().threshold

    def settings(self) -> settings_mod.Settings:
        """The requested settings (before the sensor's field of view is filled in)."""
        return settings_mod.resolve(preset=self.preset, config=self.config, **dict(self.overrides))

    def settings_hash(self) -> str:
        """What decides the finished image: settings, scene file and defines, seed, sensor.

        Unlike :meth:`Settings.sampling_hash` it includes the threshold and the caps: a rerun
        with a stricter threshold is not skipped (it resumes from the checkpoint instead).
        """
        from ..api import scene_key

        data = {
            "settings": self.settings().output_items(),
            "scene": scene_key(self.scene, dict(self.defines)),
            "seed": int(self.seed),
            "sensor": int(self.sensor),
            "variant": self.variant,
        }
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "scene": self.scene,
            "output": self.output,
            "preset": self.preset,
            "config": self.config,
            "seed": self.seed,
            "defines": dict(self.defines),
            "overrides": dict(self.overrides),
            "sensor": self.sensor,
            "variant": self.variant,
        }


def _check_known(values: Mapping, valid: Sequence[str], source: str) -> None:
    for key in values:
        if key not in valid:
            raise ValueError(
                f"{source}: unknown key '{key}'{closest_name(key, valid)} (valid: "
                f"{', '.join(valid)})"
            )


def _as_list(value, key: str, kinds: tuple, source: str) -> list:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise ValueError(f"{source}: '{key}' is an empty list")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise ValueError(f"{source}: '{key}' must be {names} (or a list of them), got {v!r}")
    return values


def _define_value(v, key: str, source: str) -> list[str]:
    """A define's values: a scalar, a list, or a range table ``{start, stop, step}``."""
    if isinstance(v, dict):
        unknown = set(v) - {"start", "stop", "step"}
        if unknown or "stop" not in v:
            raise ValueError(
                f"{source}: define '{key}' must be a value, a list, or "
                f"{{start = A, stop = B, step = C}} (stop required)"
            )
        parts = [v.get("start", 0), v["stop"], v.get("step", 1)]
        if any(isinstance(p, bool) or not isinstance(p, int) for p in parts) or parts[2] == 0:
            raise ValueError(
                f"{source}: define '{key}': start, stop and step must be integers (step not 0)"
            )
        out = [str(i) for i in range(*parts)]
        if not out:
            raise ValueError(f"{source}: define '{key}': the range {parts} is empty")
        return out
    values = v if isinstance(v, list) else [v]
    if not values:
        raise ValueError(f"{source}: define '{key}' is an empty list")
    for x in values:
        if isinstance(x, (dict, list)):
            raise ValueError(f"{source}: define '{key}' must hold strings or numbers, got {x!r}")
    return [str(x).lower() if isinstance(x, bool) else str(x) for x in values]


def _define_sets(value, source: str) -> list[tuple]:
    """``defines`` as a list of (key, value) tuples: a table (lists multiply) or a list of them."""
    if value is None:
        return [()]
    tables = value if isinstance(value, list) else [value]
    if not tables:
        raise ValueError(f"{source}: 'defines' is an empty list")
    out = []
    for table in tables:
        if not isinstance(table, dict):
            raise ValueError(
                f"{source}: 'defines' must be a table (key = value) or a list of "
                f"tables, got {table!r}"
            )
        keys = list(table)
        for key in keys:
            if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
                raise ValueError(f"{source}: bad define name '{key}' (letters, digits, _)")
        choices = [_define_value(table[k], k, source) for k in keys]
        for combo in itertools.product(*choices):
            out.append(tuple(zip(keys, combo)))
    return out


def _defines_tag(defines: tuple) -> str:
    return "_".join(f"{k}-{v}" for k, v in defines) or "default"


def _scene_paths(patterns: list[str], base: Path, source: str) -> list[Path]:
    out: list[Path] = []
    for pattern in patterns:
        p = Path(pattern).expanduser()
        full = p if p.is_absolute() else base / p
        if any(ch in pattern for ch in "*?["):
            matches = sorted(
                Path(m) for m in globmod.glob(str(full), recursive=True) if Path(m).is_file()
            )
            if not matches:
                raise ValueError(
                    f"{source}: scene glob '{pattern}' matches no file (relative to {base})"
                )
            out.extend(matches)
        else:
            if not full.exists():
                raise FileNotFoundError(f"{source}: scene not found: {pattern} (looked at {full})")
            if not full.is_file():
                raise ValueError(f"{source}: scene is not a file: {full}")
            out.append(full)
    return [p.resolve() for p in out]


def _default_output(*, thresholds: bool, defines: bool) -> str:
    return (
        "out/{scene}"
        + ("/{defines}" if defines else "")
        + "/{preset}"
        + ("-t{threshold}" if thresholds else "")
        + "-seed{seed}.exr"
    )


def _pick(group: dict, plural: str, singular: str, source: str):
    if plural in group and singular in group:
        raise ValueError(f"{source}: give '{plural}' or '{singular}', not both")
    return group.get(plural, group.get(singular))


def expand_jobs(
    spec: Mapping[str, Any], *, base_dir=".", source: str = "jobs", variant: str = "auto"
) -> list[Job]:
    """Expand one job group into jobs: scenes x presets x thresholds x seeds x defines.

    Parameters
    ----------
    spec : mapping
        Keys: ``scenes`` (paths or globs, relative to ``base_dir``; or ``scene``), ``presets``
        (or ``preset``), ``thresholds`` (or ``threshold``), ``seeds`` (or ``seed``),
        ``defines`` (a table, where a list of values or ``{start, stop, step}`` multiplies, or a
        list of tables), ``config`` (a TOML settings file), ``output`` (the pattern),
        ``sensor``, and any :class:`~progressive.settings.Settings` field (``max_spp``, ...).
    base_dir : path
        Folder that relative scene, config and output paths start from.
    source : str
        Named in error messages.

    Returns
    -------
    list of Job
        In a deterministic order (scene, defines, preset, threshold, seed).

    Raises
    ------
    ValueError, FileNotFoundError
        One-line messages: unknown keys (with the closest), wrong types, a missing scene, an
        empty glob, a bad output pattern, bad settings.
    """
    base = Path(base_dir)
    group = dict(spec)
    _check_known(group, _GROUP_KEYS + _SETTINGS_KEYS, source)
    scenes = _pick(group, "scenes", "scene", source)
    if scenes is None:
        raise ValueError(f'{source}: no scenes: give scenes = ["path/or/*.xml", ...]')
    scene_paths = _scene_paths(_as_list(scenes, "scenes", (str,), source), base, source)
    presets = _pick(group, "presets", "preset", source)
    thresholds = _pick(group, "thresholds", "threshold", source)
    seeds = _pick(group, "seeds", "seed", source)
    config = group.get("config")
    if config is not None:
        if not isinstance(config, str):
            raise ValueError(f"{source}: 'config' must be a path string, got {config!r}")
        config_path = Path(config).expanduser()
        config = str((config_path if config_path.is_absolute() else base / config_path).resolve())
    preset_list = (
        _as_list(presets, "presets", (str,), source)
        if presets is not None
        else [None if config else settings_mod.DEFAULT_PRESET]
    )
    threshold_list = (
        _as_list(thresholds, "thresholds", (int, float), source)
        if thresholds is not None
        else [None]
    )
    seed_list = _as_list(seeds, "seeds", (int,), source) if seeds is not None else [0]
    define_sets = _define_sets(group.get("defines"), source)
    sensor = group.get("sensor", 0)
    if isinstance(sensor, bool) or not isinstance(sensor, int) or sensor < 0:
        raise ValueError(f"{source}: 'sensor' must be an integer >= 0, got {sensor!r}")
    settings_over = {k: v for k, v in group.items() if k in _SETTINGS_KEYS}
    pattern = (
        group["output"]
        if "output" in group
        else _default_output(thresholds=thresholds is not None, defines=any(define_sets))
    )
    if not isinstance(pattern, str):
        raise ValueError(f"{source}: 'output' must be a string pattern, got {pattern!r}")

    jobs = []
    for scene, defines, preset, threshold, seed in itertools.product(
        scene_paths, define_sets, preset_list, threshold_list, seed_list
    ):
        overrides = dict(settings_over)
        if threshold is not None:
            overrides["threshold"] = float(threshold)
        try:
            s = settings_mod.resolve(preset=preset, config=config, **overrides)
        except ValueError as exc:
            raise ValueError(f"{source}: {str(exc).splitlines()[0]}") from None
        label = preset if preset is not None else Path(config).stem
        values = {
            "scene": scene.stem,
            "scene_dir": scene.parent.name,
            "preset": label,
            "threshold": f"{s.threshold:g}",
            "seed": seed,
            "defines": _defines_tag(defines),
            "sensor": sensor,
            "index": len(jobs),
            **dict(defines),
        }
        out = output_path(pattern, values, base=base, source=source).resolve()
        name = str(out.with_suffix(""))
        for root in (base.resolve(), Path.cwd().resolve()):
            if out.is_relative_to(root):
                name = str(out.relative_to(root).with_suffix(""))
                break
        jobs.append(
            Job(
                name=name,
                scene=str(scene),
                output=str(out),
                preset=preset,
                config=config,
                seed=int(seed),
                defines=tuple(defines),
                overrides=tuple(sorted(overrides.items())),
                sensor=int(sensor),
                variant=variant,
            )
        )
    return jobs


def _check_unique(jobs: list[Job], source: str) -> None:
    seen: dict[str, Job] = {}
    for job in jobs:
        if job.output in seen:
            raise ValueError(
                f"{source}: two jobs write {job.output}: add {{preset}}, "
                f"{{threshold}}, {{seed}}, {{defines}}, {{scene_dir}} or {{index}} "
                f"to the output pattern"
            )
        seen[job.output] = job


def parse_job_file(
    data: Mapping[str, Any],
    *,
    base_dir=".",
    source: str = "jobs",
    overrides: Mapping[str, Any] | None = None,
) -> tuple[list[Job], dict]:
    """Jobs and run options (``variant``, ``retries``, ``summary``) of a parsed job file.

    The top-level keys are the defaults of every ``[[job]]`` table; with no ``[[job]]``, the top
    level is the one job group. ``overrides`` (the command line's ``presets``, ``thresholds``,
    ``seeds``, ``output``, ``max_spp``, ``defines``) replace those keys in every group.
    """
    data = dict(data)
    _check_known(data, _TOP_KEYS + _SETTINGS_KEYS, source)
    options = {}
    variant = data.pop("variant", "auto")
    if not isinstance(variant, str):
        raise ValueError(f"{source}: 'variant' must be a string, got {variant!r}")
    options["variant"] = variant
    if "retries" in data:
        retries = data.pop("retries")
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"{source}: 'retries' must be an integer >= 0, got {retries!r}")
        options["retries"] = retries
    if "summary" in data:
        summary = data.pop("summary")
        if not isinstance(summary, str):
            raise ValueError(f"{source}: 'summary' must be a path string, got {summary!r}")
        if not summary.strip():
            raise ValueError(
                f"{source}: the summary's path is empty: give a file name such as "
                f"out/batch.json, or leave it out for batch.json beside the outputs"
            )
        p = Path(summary).expanduser()
        options["summary"] = str(p if p.is_absolute() else Path(base_dir) / p)
    groups = data.pop("job", None)
    if groups is None:
        groups = [{}]
    elif not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
        raise ValueError(f"{source}: 'job' must be an array of tables ([[job]])")
    elif not groups:
        raise ValueError(f"{source}: no [[job]] tables")
    jobs: list[Job] = []
    for i, group in enumerate(groups):
        where = source if len(groups) == 1 and not group else f"{source} [[job]] #{i + 1}"
        merged = {**data, **group}
        for plural, singular in (
            ("scenes", "scene"),
            ("presets", "preset"),
            ("thresholds", "threshold"),
            ("seeds", "seed"),
        ):
            # A group's own key replaces the top level's, in either spelling.
            if plural in group or singular in group:
                merged.pop(singular if plural in group else plural, None)
        for key, value in (overrides or {}).items():
            if value is None:
                continue
            for alias in {
                "presets": ["preset"],
                "thresholds": ["threshold"],
                "seeds": ["seed"],
                "scenes": ["scene"],
            }.get(key, []):
                merged.pop(alias, None)
            merged[key] = value
        jobs.extend(expand_jobs(merged, base_dir=base_dir, source=where, variant=variant))
    _check_unique(jobs, source)
    return jobs, options


def load_jobs(path, *, overrides: Mapping[str, Any] | None = None) -> list[Job]:
    """The jobs of a TOML job file (see ``configs/jobs/example.toml``).

    Relative scene, config, output and summary paths start at the job file's folder, so a rerun
    from any folder finds the same outputs.

    Raises
    ------
    FileNotFoundError, ValueError
        A missing file, invalid TOML, and everything :func:`expand_jobs` refuses; each in one
        line that names the file.
    """
    return load_job_file(path, overrides=overrides)[0]


def load_job_file(path, *, overrides: Mapping[str, Any] | None = None) -> tuple[list[Job], dict]:
    """:func:`load_jobs` and the file's run options (``variant``, ``retries``, ``summary``)."""
    path = Path(path)
    data = settings_mod.read_toml(path, kind="job file")
    return parse_job_file(
        data, base_dir=path.resolve().parent, source=str(path), overrides=overrides
    )


def jobs_from_scenes(
    scenes: Iterable[str],
    *,
    presets=None,
    thresholds=None,
    seeds=None,
    defines: Mapping[str, str] | None = None,
    output: str | None = None,
    variant: str = "auto",
    base_dir=".",
    **settings,
) -> list[Job]:
    """Jobs for a plain list of scene paths or globs (the command line without a job file)."""
    spec: dict[str, Any] = {"scenes": list(scenes)}
    for key, value in (
        ("presets", presets),
        ("thresholds", thresholds),
        ("seeds", seeds),
        ("output", output),
    ):
        if value is not None:
            spec[key] = value
    if defines:
        spec["defines"] = dict(defines)
    spec.update({k: v for k, v in settings.items() if v is not None})
    if not spec["scenes"]:
        raise ValueError("no scenes given: progressive batch JOBS.toml, or a list of scene files")
    jobs = expand_jobs(spec, base_dir=base_dir, source="arguments", variant=variant)
    _check_unique(jobs, "arguments")
    return jobs
