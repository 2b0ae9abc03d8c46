"""Batch runs: many scenes, presets, thresholds, seeds and ``-D`` values, on Dask.

``progressive batch JOBS.toml`` and :func:`run_batch` render a list of :class:`Job` s. The
engine is ``dask.distributed``: by default an embedded ``LocalCluster`` on this machine, or an
existing cluster given by its scheduler address (``tcp://HOST:PORT``), with no other change.
``workers=0`` runs the same jobs in a plain loop in this process, without Dask.

Every job writes what ``progressive render --checkpoint`` writes: ``OUT.exr``, ``OUT.json`` (the
:class:`~progressive.result.RenderResult` without the image, plus ``settings_hash`` and the job)
and ``OUT.ckpt.npz`` after every pass, each to a temporary file renamed over the target. A rerun
of the same job list skips a job whose JSON has the same ``settings_hash`` and a finished stop
reason, and resumes an interrupted one from its checkpoint. A job that raises is retried
``retries`` times, then reported with its one-line error while the others go on; a job whose
worker dies is run again elsewhere by the scheduler (and resumes from its last checkpoint).

Worker/thread split (measured in ``benchmarks/RESULTS.md``, "Batch throughput"): the local
cluster has :func:`default_workers` worker *processes* (half the cores, and 2 on a 2- or 3-core
machine) with **one Dask thread each**, so a process renders one job at a time, and Dr.Jit's own
LLVM thread pool is left at its default (one thread per core) in every process. A job is not only
kernels: loading the scene, launching kernels, the CSF metric, the EXR and checkpoint writes are
mostly serial, and a second process fills the cores meanwhile; the oversubscription while both
are in kernels cost nothing measurable (2 workers: 1.13x the throughput of 1 on 1.2 s jobs, on a
2-core machine already loaded by other work; never slower beyond noise). Dr.Jit's pool is not
shrunk to one thread per process: ``set_thread_count(1)`` followed by an EXR write hangs here.
Two Dask threads in one process render concurrently in one Mitsuba, which showed a rare
transient failure (retried): ``threads_per_worker`` > 1 is possible, not the default. The engine
costs about 0.1 s per job against a plain loop (dispatch, checkpoints) and 1-2 s of start-up.

This module imports neither Mitsuba nor Dask at import time: Dask is imported when a batch
starts, Mitsuba inside the job (through :mod:`progressive.api` and the adapter).
"""

from __future__ import annotations

import dataclasses
import difflib
import glob as globmod
import hashlib
import itertools
import json
import logging
import os
import re
import threading
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from . import settings as settings_mod

__all__ = [
    "BatchResult", "DEFAULT_RETRIES", "Job", "JobResult", "default_workers", "expand_jobs",
    "load_jobs", "map_jobs", "run_batch", "run_job",
]

#: Retries of a job that raised, after its first attempt.
DEFAULT_RETRIES = 2
#: Seconds to wait for the first worker of an external cluster.
WORKER_WAIT_S = 60.0
#: A job's JSON with one of these stop reasons is finished: a rerun skips it.
FINISHED_REASONS = ("converged", "max_spp", "time_limit")
#: Name of the summary written beside the outputs (or where ``summary_path`` says).
SUMMARY_NAME = "batch.json"

_PLACEHOLDERS = ("scene", "scene_dir", "preset", "threshold", "seed", "defines", "sensor",
                 "index")
_GROUP_KEYS = ("scenes", "scene", "presets", "preset", "thresholds", "threshold", "seeds",
               "seed", "defines", "config", "output", "sensor")
_TOP_KEYS = _GROUP_KEYS + ("job", "variant", "retries", "summary")
#: Settings fields that may be given in a job file (``preset`` and ``threshold`` are job keys).
_SETTINGS_KEYS = tuple(f.name for f in dataclasses.fields(settings_mod.Settings)
                       if f.name not in ("preset", "threshold"))


# --------------------------------------------------------------------------------------------
# Jobs
# --------------------------------------------------------------------------------------------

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
    preset: str | None = "preview"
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
        return settings_mod.resolve(preset=self.preset, config=self.config,
                                    **dict(self.overrides))

    def settings_hash(self) -> str:
        """What decides the finished image: settings, scene file and defines, seed, sensor.

        Unlike :meth:`Settings.sampling_hash` it includes the threshold and the caps: a rerun
        with a stricter threshold is not skipped (it resumes from the checkpoint instead).
        """
        from .api import scene_key

        data = {"settings": self.settings().as_dict(),
                "scene": scene_key(self.scene, dict(self.defines)), "seed": int(self.seed),
                "sensor": int(self.sensor), "variant": self.variant}
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    def as_dict(self) -> dict:
        return {"name": self.name, "scene": self.scene, "output": self.output,
                "preset": self.preset, "config": self.config, "seed": self.seed,
                "defines": dict(self.defines), "overrides": dict(self.overrides),
                "sensor": self.sensor, "variant": self.variant}


def _closest(key: str, valid: Sequence[str]) -> str:
    hint = difflib.get_close_matches(key, list(valid), n=1)
    return f"; did you mean '{hint[0]}'?" if hint else ""


def _check_known(values: Mapping, valid: Sequence[str], source: str) -> None:
    for key in values:
        if key not in valid:
            raise ValueError(f"{source}: unknown key '{key}'{_closest(key, valid)} (valid: "
                             f"{', '.join(valid)})")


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
            raise ValueError(f"{source}: define '{key}' must be a value, a list, or "
                             f"{{start = A, stop = B, step = C}} (stop required)")
        parts = [v.get("start", 0), v["stop"], v.get("step", 1)]
        if any(isinstance(p, bool) or not isinstance(p, int) for p in parts) or parts[2] == 0:
            raise ValueError(f"{source}: define '{key}': start, stop and step must be integers "
                             f"(step not 0)")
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
            raise ValueError(f"{source}: 'defines' must be a table (key = value) or a list of "
                             f"tables, got {table!r}")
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
            matches = sorted(Path(m) for m in globmod.glob(str(full), recursive=True)
                             if Path(m).is_file())
            if not matches:
                raise ValueError(f"{source}: scene glob '{pattern}' matches no file "
                                 f"(relative to {base})")
            out.extend(matches)
        else:
            if not full.exists():
                raise FileNotFoundError(f"{source}: scene not found: {pattern} "
                                        f"(looked at {full})")
            if not full.is_file():
                raise ValueError(f"{source}: scene is not a file: {full}")
            out.append(full)
    return [p.resolve() for p in out]


def _default_output(*, thresholds: bool, defines: bool) -> str:
    return ("out/{scene}" + ("/{defines}" if defines else "") + "/{preset}"
            + ("-t{threshold}" if thresholds else "") + "-seed{seed}.exr")


def _format_output(pattern: str, values: dict, source: str) -> str:
    try:
        text = pattern.format_map(values)
    except KeyError as exc:
        key = str(exc).strip("'\"")
        extra = sorted(set(values) - set(_PLACEHOLDERS))
        raise ValueError(f"{source}: output pattern '{pattern}' has unknown placeholder "
                         f"'{{{key}}}'{_closest(key, list(values))} (valid: "
                         f"{', '.join(_PLACEHOLDERS + tuple(extra))})") from None
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{source}: bad output pattern '{pattern}': {exc}") from None
    if not text.lower().endswith(".exr"):
        raise ValueError(f"{source}: output pattern '{pattern}' must end in .exr")
    return text


def _pick(group: dict, plural: str, singular: str, source: str):
    if plural in group and singular in group:
        raise ValueError(f"{source}: give '{plural}' or '{singular}', not both")
    return group.get(plural, group.get(singular))


def expand_jobs(spec: Mapping[str, Any], *, base_dir=".", source: str = "jobs",
                variant: str = "auto") -> list[Job]:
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
        raise ValueError(f"{source}: no scenes: give scenes = [\"path/or/*.xml\", ...]")
    scene_paths = _scene_paths(_as_list(scenes, "scenes", (str,), source), base, source)
    presets = _pick(group, "presets", "preset", source)
    thresholds = _pick(group, "thresholds", "threshold", source)
    seeds = _pick(group, "seeds", "seed", source)
    config = group.get("config")
    if config is not None:
        if not isinstance(config, str):
            raise ValueError(f"{source}: 'config' must be a path string, got {config!r}")
        config_path = Path(config).expanduser()
        config = str((config_path if config_path.is_absolute() else base / config_path)
                     .resolve())
    preset_list = _as_list(presets, "presets", (str,), source) if presets is not None else \
        [None if config else "preview"]
    threshold_list = _as_list(thresholds, "thresholds", (int, float), source) \
        if thresholds is not None else [None]
    seed_list = _as_list(seeds, "seeds", (int,), source) if seeds is not None else [0]
    define_sets = _define_sets(group.get("defines"), source)
    sensor = group.get("sensor", 0)
    if isinstance(sensor, bool) or not isinstance(sensor, int) or sensor < 0:
        raise ValueError(f"{source}: 'sensor' must be an integer >= 0, got {sensor!r}")
    settings_over = {k: v for k, v in group.items() if k in _SETTINGS_KEYS}
    pattern = group.get("output") or _default_output(
        thresholds=thresholds is not None, defines=any(define_sets))
    if not isinstance(pattern, str):
        raise ValueError(f"{source}: 'output' must be a string pattern, got {pattern!r}")

    jobs = []
    for scene, defines, preset, threshold, seed in itertools.product(
            scene_paths, define_sets, preset_list, threshold_list, seed_list):
        overrides = dict(settings_over)
        if threshold is not None:
            overrides["threshold"] = float(threshold)
        try:
            s = settings_mod.resolve(preset=preset, config=config, **overrides)
        except ValueError as exc:
            raise ValueError(f"{source}: {str(exc).splitlines()[0]}") from None
        label = preset if preset is not None else Path(config).stem
        values = {"scene": scene.stem, "scene_dir": scene.parent.name, "preset": label,
                  "threshold": f"{s.threshold:g}", "seed": seed, "defines": _defines_tag(defines),
                  "sensor": sensor, "index": len(jobs), **dict(defines)}
        out = Path(_format_output(pattern, values, source)).expanduser()
        out = (out if out.is_absolute() else base / out).resolve()
        name = str(out.with_suffix(""))
        for root in (base.resolve(), Path.cwd().resolve()):
            if out.is_relative_to(root):
                name = str(out.relative_to(root).with_suffix(""))
                break
        jobs.append(Job(name=name, scene=str(scene), output=str(out), preset=preset,
                        config=config, seed=int(seed), defines=tuple(defines),
                        overrides=tuple(sorted(overrides.items())), sensor=int(sensor),
                        variant=variant))
    return jobs


def _check_unique(jobs: list[Job], source: str) -> None:
    seen: dict[str, Job] = {}
    for job in jobs:
        if job.output in seen:
            raise ValueError(f"{source}: two jobs write {job.output}: add {{preset}}, "
                             f"{{threshold}}, {{seed}}, {{defines}}, {{scene_dir}} or {{index}} "
                             f"to the output pattern")
        seen[job.output] = job


def parse_job_file(data: Mapping[str, Any], *, base_dir=".", source: str = "jobs",
                   overrides: Mapping[str, Any] | None = None) -> tuple[list[Job], dict]:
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
        for plural, singular in (("scenes", "scene"), ("presets", "preset"),
                                 ("thresholds", "threshold"), ("seeds", "seed")):
            # A group's own key replaces the top level's, in either spelling.
            if plural in group or singular in group:
                merged.pop(singular if plural in group else plural, None)
        for key, value in (overrides or {}).items():
            if value is None:
                continue
            for alias in {"presets": ["preset"], "thresholds": ["threshold"],
                          "seeds": ["seed"], "scenes": ["scene"]}.get(key, []):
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
    return parse_job_file(data, base_dir=path.resolve().parent, source=str(path),
                          overrides=overrides)


def jobs_from_scenes(scenes: Iterable[str], *, presets=None, thresholds=None, seeds=None,
                     defines: Mapping[str, str] | None = None, output: str | None = None,
                     variant: str = "auto", base_dir=".", **settings) -> list[Job]:
    """Jobs for a plain list of scene paths or globs (the command line without a job file)."""
    spec: dict[str, Any] = {"scenes": list(scenes)}
    for key, value in (("presets", presets), ("thresholds", thresholds), ("seeds", seeds),
                       ("output", output)):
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


# --------------------------------------------------------------------------------------------
# One job (runs on a worker)
# --------------------------------------------------------------------------------------------

#: Per-process state of a worker: the variant set up, and each batch's stop flag.
_READY: dict[str, str] = {}
_READY_LOCK = threading.Lock()
_STOP_FLAGS: dict[str, threading.Event] = {}


def _setup_process(variant: str = "auto") -> str:
    """Set up Mitsuba's variant (and with it libLLVM) once per process; returns the variant."""
    with _READY_LOCK:
        if variant in _READY:
            return _READY[variant]
        from . import mitsuba_adapter as adapter

        chosen, _warning = adapter.select_variant(variant)
        _READY[variant] = chosen
        return chosen


def _stop_flag(batch_id: str | None) -> threading.Event:
    if batch_id is None:
        return threading.Event()
    return _STOP_FLAGS.setdefault(batch_id, threading.Event())


def _stop_batch(batch_id: str) -> bool:
    """Run on every worker by Ctrl-C: running jobs of the batch stop after their pass."""
    _stop_flag(batch_id).set()
    return True


def _forget_batch(batch_id: str) -> bool:
    _STOP_FLAGS.pop(batch_id, None)
    return True


def one_line(exc: BaseException) -> str:
    """An exception as one line: the message, with the type for non-input errors."""
    from .cli import USER_ERRORS

    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    text = lines[0] if lines else ""
    if isinstance(exc, KeyError):
        text = text.strip("'\"")
    if not isinstance(exc, USER_ERRORS) or not text:
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text


def _clean_temporaries(job: Job) -> None:
    """Remove the temporary files of an attempt that died mid-write (atomic_write's names)."""
    out = Path(job.output)
    rand = "?" * 8  # tempfile.mkstemp's random part
    patterns = [f".{out.stem}.{rand}.tmp.exr", f".{job.json_path.stem}.{rand}.tmp.json",
                f".{job.checkpoint_path.name}.{rand}.tmp"]
    for pattern in patterns:
        for tmp in out.parent.glob(pattern):
            try:
                tmp.unlink()
            except OSError:
                pass


def finished_record(job: Job, settings_hash: str | None = None) -> dict | None:
    """The job's JSON if its outputs are finished under the same settings hash, else None."""
    path = job.json_path
    if not path.is_file() or not Path(job.output).is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    wanted = settings_hash or job.settings_hash()
    if data.get("settings_hash") != wanted or data.get("stop_reason") not in FINISHED_REASONS:
        return None
    return data


def _record(job: Job, status: str, **values) -> dict:
    return {"name": job.name, "scene": job.scene, "output": job.output, "status": status,
            "preset": job.preset, "seed": job.seed, "defines": dict(job.defines), **values}


def _worker_identity() -> tuple[str, Callable[[str, dict], None] | None]:
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return "local", None
    return worker.address, worker.log_event


def run_job(job: Job, *, batch_id: str | None = None, attempt: int = 1,
            stop_event: threading.Event | None = None, topic: str | None = None) -> dict:
    """Render one job (or skip it), writing its outputs atomically; returns its record.

    This is what a worker runs. Skips a job whose JSON is finished under the same settings hash;
    resumes from ``OUT.ckpt.npz`` when it exists (starting over if it was made with other
    sampling settings). Raises what the render raises (a missing or broken scene, ...).
    """
    t0 = time.perf_counter()
    worker, log_event = _worker_identity()
    if log_event is not None and topic is not None:
        try:
            log_event(topic, {"op": "start", "job": job.name, "worker": worker,
                              "pid": os.getpid(), "attempt": attempt})
        except Exception:  # visibility only: never fail a job over it
            pass
    common = {"worker": worker, "pid": os.getpid(), "attempt": attempt}
    settings_hash = job.settings_hash()
    done = finished_record(job, settings_hash)
    if done is not None:
        return _record(job, "skipped", spp=done.get("spp"), stop_reason=done.get("stop_reason"),
                       estimated_error=done.get("estimated_error"),
                       render_wall_s=done.get("wall_s"), job_s=time.perf_counter() - t0,
                       resumed_from_spp=done.get("resumed_from_spp", 0),
                       settings_hash=settings_hash, **common)
    stop = stop_event if stop_event is not None else _stop_flag(batch_id)
    if stop.is_set():  # the batch is stopping: do not start
        return _record(job, "cancelled", job_s=time.perf_counter() - t0, **common)
    from metric_core.io import write_exr

    from . import api
    from .cli_render import write_json

    variant = _setup_process(job.variant)
    out = Path(job.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    _clean_temporaries(job)
    ckpt = job.checkpoint_path
    overrides = dict(job.overrides)
    if "time_limit_s" in overrides:  # progressive.render's name for it
        overrides["time_limit"] = overrides.pop("time_limit_s")
    kwargs = dict(sensor=job.sensor, preset=job.preset, config=job.config, seed=job.seed,
                  progress=False, variant=variant, defines=dict(job.defines) or None,
                  checkpoint=ckpt, stop_event=stop, **overrides)
    discarded = False
    try:
        result = api.render(job.scene, resume=ckpt.exists(), **kwargs)
    except ValueError as exc:
        if not (ckpt.exists() and str(exc).startswith(f"checkpoint {ckpt}")):
            raise
        # A checkpoint of other sampling settings (the job file changed): it cannot be
        # continued, and this job's outputs will replace it.
        discarded = True
        result = api.render(job.scene, resume=False, **kwargs)
    values = dict(spp=result.spp, stop_reason=result.stop_reason,
                  estimated_error=result.estimated_error, render_wall_s=result.wall_s,
                  resumed_from_spp=result.resumed_from_spp, settings_hash=settings_hash,
                  variant=result.variant, checkpoint_discarded=discarded, **common)
    if result.spp == 0:
        return _record(job, "interrupted", job_s=time.perf_counter() - t0, written=False,
                       **values)
    write_exr(out, result.image)
    sidecar = {**result.to_json_dict(), "scene": job.scene, "output": str(out),
               "checkpoint": str(ckpt), "settings_hash": settings_hash, "job": job.as_dict(),
               "worker": worker, "attempt": attempt}
    write_json(job.json_path, sidecar)
    status = "interrupted" if result.stop_reason == "interrupted" else "done"
    return _record(job, status, job_s=time.perf_counter() - t0, written=True, **values)


def _job_task(job: Job, **kwargs) -> dict:
    """:func:`run_job` as a Dask task: an error becomes a record (retried by the client)."""
    try:
        return run_job(job, **kwargs)
    except Exception as exc:
        worker, _ = _worker_identity()
        return _record(job, "error", error=one_line(exc), worker=worker, pid=os.getpid(),
                       attempt=kwargs.get("attempt", 1))


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class JobResult:
    """How one job of a batch ended.

    ``status``: ``done`` (rendered now), ``skipped`` (finished by an earlier run), ``failed``
    (raised on every attempt; ``error`` says why, ``errors`` lists every attempt's error, also
    of attempts that a retry made good), ``interrupted`` (stopped by Ctrl-C: its
    outputs say ``stop_reason = "interrupted"``, or none were written if it had not finished a
    pass; a rerun resumes it) or ``cancelled`` (never started before Ctrl-C).
    """

    name: str
    scene: str
    output: str
    status: str
    spp: int | None = None
    stop_reason: str | None = None
    estimated_error: float | None = None
    job_s: float | None = None
    render_wall_s: float | None = None
    attempts: int = 0
    starts: int = 0
    worker: str | None = None
    resumed_from_spp: int = 0
    error: str | None = None
    errors: tuple = ()
    settings_hash: str | None = None
    preset: str | None = None
    seed: int | None = None
    defines: dict = field(default_factory=dict)

    @classmethod
    def from_record(cls, record: dict, **extra) -> "JobResult":
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in {**record, **extra}.items() if k in names}
        return cls(**values)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class BatchResult:
    """A finished (or stopped) batch; ``summary_path`` is its ``batch.json``.

    ``engine`` is ``local`` (an embedded LocalCluster), ``scheduler`` (an existing cluster),
    ``in-process`` (``workers=0``) or ``none`` (every job was skipped); ``scheduler`` is the
    address. ``startup_s`` is the part of ``wall_s`` spent starting the engine.
    """

    jobs: tuple
    wall_s: float
    engine: str
    scheduler: str | None
    n_workers: int
    threads_per_worker: int | None
    dashboard_link: str | None
    summary_path: str | None
    interrupted: bool = False
    retries: int = DEFAULT_RETRIES
    startup_s: float = 0.0

    def count(self, status: str) -> int:
        return sum(1 for j in self.jobs if j.status == status)

    @property
    def failed(self) -> tuple:
        return tuple(j for j in self.jobs if j.status == "failed")

    @property
    def ok(self) -> bool:
        """Every job is done or skipped."""
        return all(j.status in ("done", "skipped") for j in self.jobs)

    def counts(self) -> dict:
        return {s: self.count(s) for s in ("done", "skipped", "failed", "interrupted",
                                            "cancelled")}

    def as_dict(self) -> dict:
        return {"wall_s": self.wall_s, "startup_s": self.startup_s, "engine": self.engine,
                "scheduler": self.scheduler, "n_workers": self.n_workers,
                "threads_per_worker": self.threads_per_worker,
                "dashboard_link": self.dashboard_link, "interrupted": self.interrupted,
                "retries": self.retries, "counts": self.counts(),
                "jobs": [j.as_dict() for j in self.jobs]}


def _summary_path(jobs: Sequence[Job], summary_path) -> Path | None:
    if summary_path is not None:
        return Path(summary_path)
    if not jobs:
        return None
    parents = [str(Path(j.output).parent) for j in jobs]
    return Path(os.path.commonpath(parents)) / SUMMARY_NAME


def _write_summary(path: Path | None, result: BatchResult, extra: dict) -> None:
    if path is None:
        return
    from .cli_render import write_json

    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, {**result.as_dict(), **extra})


# --------------------------------------------------------------------------------------------
# The engine
# --------------------------------------------------------------------------------------------

def default_workers(cores: int | None = None) -> int:
    """Worker processes of the local cluster: half the cores, and 2 on a 2- or 3-core machine.

    Each has one Dask thread (one job at a time) and Dr.Jit's default pool; see the module
    docstring and ``benchmarks/RESULTS.md`` for the measurement behind it.
    """
    if cores is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:  # not Linux
            cores = os.cpu_count() or 1
    return max(1, min(cores, max(2, cores // 2)))


def _worker_setup_class():
    """The WorkerPlugin that sets a worker process up once (defined when Dask is imported)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class WorkerSetup(WorkerPlugin):
        """Sets Mitsuba's variant (and libLLVM) up when a worker starts, once per process.

        On the workers of the embedded local cluster it also moves the process out of the
        terminal's process group and ignores SIGINT: a Ctrl-C is the client's to handle (it asks
        the jobs to stop after their pass, then closes the cluster). Otherwise it would reach
        every worker, and Mitsuba's own handler would cut the running pass short. The workers
        still exit with the client: the nanny watches its parent.
        """

        def __init__(self, variant: str = "auto", ignore_sigint: bool = False):
            self.variant = variant
            self.ignore_sigint = ignore_sigint

        def setup(self, worker):
            if self.ignore_sigint:
                try:
                    os.setpgid(0, 0)
                except (AttributeError, OSError):  # not POSIX, or a session leader
                    pass
                if threading.current_thread() is threading.main_thread():
                    import signal

                    signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                _setup_process(self.variant)
            except Exception:  # the jobs set up again, and fail with the one-line error
                pass

    WorkerSetup.__module__ = __name__
    WorkerSetup.__qualname__ = "WorkerSetup"
    return WorkerSetup


def _plugin_class():
    cls = globals().get("WorkerSetup")
    if cls is None:
        cls = globals()["WorkerSetup"] = _worker_setup_class()
    return cls


def __getattr__(name):
    # Pickle finds the plugin class by name on the workers; it is defined only when asked, so
    # that importing this module never imports Dask.
    if name == "WorkerSetup":
        return _plugin_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ImportError("batch runs on Dask need dask.distributed: pip install -e "
                          "\".[batch]\" (or --workers 0 / workers=0: a plain loop in this "
                          "process)") from None
    return distributed


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _check_engine_options(scheduler, workers, threads_per_worker) -> None:
    for name, value in (("workers", workers), ("threads_per_worker", threads_per_worker)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise TypeError(f"{name} must be an integer, got {value!r}")
    if workers is not None and workers < 0:
        raise ValueError(f"--workers must be at least 1 (or 0: a plain loop without Dask), got "
                         f"{workers}")
    if threads_per_worker is not None and threads_per_worker < 1:
        raise ValueError(f"--threads-per-worker must be at least 1, got {threads_per_worker}")
    if scheduler is not None:
        if workers == 0:
            raise ValueError("--workers 0 runs the jobs in this process; it cannot be used with "
                             "--scheduler")
        if workers is not None:
            raise ValueError("--workers sets the size of the local cluster; with --scheduler "
                             "the cluster's own workers run the jobs")
        if threads_per_worker is not None:
            raise ValueError("--threads-per-worker sets up the local cluster; with --scheduler "
                             "the cluster's workers have their own")
        if not isinstance(scheduler, str) or not re.fullmatch(
                r"(tcp|tls|inproc|ucx|ws|wss)://\S+", scheduler):
            raise ValueError(f"bad scheduler address '{scheduler}': expected tcp://HOST:PORT")


class _Engine:
    """A Dask client on the local cluster it started, or on an existing scheduler."""

    def __init__(self, *, scheduler: str | None, workers: int | None,
                 threads_per_worker: int | None, variant: str):
        distributed = _import_distributed()
        import dask

        self.cluster = None
        _check_engine_options(scheduler, workers, threads_per_worker)
        if scheduler is not None:
            try:
                self.client = distributed.Client(scheduler, timeout=10, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ConnectionError(f"cannot reach the Dask scheduler at {scheduler}: "
                                      f"{one_line(exc)}") from None
            try:
                self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except (TimeoutError, OSError):
                self.client.close()
                raise ConnectionError(f"the Dask scheduler at {scheduler} has no workers "
                                      f"(waited {WORKER_WAIT_S:g} s): start some with "
                                      f"'dask worker {scheduler}'") from None
            self.address = scheduler
            self.threads_per_worker = None
        else:
            n = workers or default_workers()
            tpw = threads_per_worker or 1
            with warnings.catch_warnings(), dask.config.set({
                    # Hand a job to a worker only when it has a free thread: jobs are long and
                    # unequal, so none should wait in a busy worker's queue.
                    "distributed.scheduler.worker-saturation": 1.0,
                    # A job whose worker dies is run again elsewhere (and resumes); after this
                    # many deaths it is reported as failed.
                    "distributed.scheduler.allowed-failures": 3}):
                warnings.simplefilter("ignore", UserWarning)  # "port 8787 is already in use"
                self.cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=tpw, processes=True,
                    silence_logs=logging.CRITICAL, dashboard_address="127.0.0.1:8787")
            self.client = distributed.Client(self.cluster, set_as_default=False)
            self.address = self.cluster.scheduler_address
            self.threads_per_worker = tpw
        try:
            plugin = _plugin_class()(variant, ignore_sigint=self.cluster is not None)
            self.client.register_plugin(plugin, name="progressive-batch-setup")
            self.dashboard_link = self._dashboard()
            self.dashboard_has_bokeh = bool(
                self.dashboard_link and self.client.run_on_scheduler(_has_bokeh))
        except BaseException:
            self.close()
            raise

    def _dashboard(self) -> str | None:
        try:
            if "dashboard" not in self.client.scheduler_info().get("services", {}):
                return None
            return self.client.dashboard_link
        except Exception:
            return None

    @property
    def n_workers(self) -> int:
        try:
            return len(self.client.nthreads())
        except Exception:
            return 0

    def worker_pids(self) -> dict:
        """Worker address -> process id."""
        try:
            return self.client.run(os.getpid)
        except Exception:
            return {}

    def close(self) -> None:
        try:
            self.client.close()
        except Exception:
            pass
        if self.cluster is not None:
            try:
                self.cluster.close()
            except Exception:
                pass


class _Tracker:
    """Job counts for the progress bar, fed by the workers' start events (from any thread)."""

    def __init__(self, total: int, progress: bool, log, initial: int = 0, on_event=None):
        self.on_event = on_event
        self.lock = threading.Lock()
        self.running: set[str] = set()
        self.ended: set[str] = set()
        self.starts: dict[str, int] = {}
        self.counts = {"done": 0, "skipped": 0, "failed": 0, "interrupted": 0, "cancelled": 0}
        self.log = log
        self.bar = None
        if progress:
            from tqdm.auto import tqdm

            # Jobs skipped before the start count as done at once, not in the rate (ETA).
            self.bar = tqdm(total=total, initial=initial, desc="batch", unit="job",
                            dynamic_ncols=True)
            self.counts["skipped"] = initial
            self.refresh()

    def message(self, text: str) -> None:
        if self.log is None:
            return
        if self.bar is None:
            self.log(text)
            return
        from tqdm.auto import tqdm

        with tqdm.external_write_mode():
            self.log(text)

    def started(self, event) -> None:
        msg = event[1] if isinstance(event, tuple) else event
        if not isinstance(msg, dict) or msg.get("op") != "start":
            return
        with self.lock:
            if msg["job"] not in self.ended:  # events may come after the job's result
                self.running.add(msg["job"])
            self.starts[msg["job"]] = self.starts.get(msg["job"], 0) + 1
        self._emit(msg)

    def _emit(self, msg: dict) -> None:
        if self.on_event is not None:
            try:
                self.on_event(dict(msg))
            except Exception:  # an observer never stops the batch
                pass

    def finished(self, name: str, status: str) -> None:
        with self.lock:
            self.running.discard(name)
            self.ended.add(name)
            self.counts[status] += 1
        self._emit({"op": "finished", "job": name, "status": status})
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)

    def _postfix(self) -> None:
        with self.lock:
            c = self.counts
            post = (f"done {c['done']}, skipped {c['skipped']}, running {len(self.running)}, "
                    f"failed {c['failed']}")
        self.bar.set_postfix_str(post, refresh=False)

    def refresh(self) -> None:
        if self.bar is not None:
            self._postfix()
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.refresh()
            self.bar.close()


def _stderr_log(text: str) -> None:
    import sys

    print(text, file=sys.stderr, flush=True)


def _skipped_record(job: Job, rec: dict) -> dict:
    return _record(job, "skipped", spp=rec.get("spp"), stop_reason=rec.get("stop_reason"),
                   estimated_error=rec.get("estimated_error"), render_wall_s=rec.get("wall_s"),
                   job_s=0.0, settings_hash=rec.get("settings_hash"),
                   resumed_from_spp=rec.get("resumed_from_spp", 0), worker=rec.get("worker"))


def run_batch(jobs, *, scheduler: str | None = None, workers: int | None = None,
              threads_per_worker: int | None = None, retries: int | None = None,
              summary_path=None, progress: bool = True,
              log: Callable[[str], None] | None = None,
              on_start: Callable[[dict], None] | None = None,
              on_event: Callable[[dict], None] | None = None,
              stop_event: threading.Event | None = None) -> BatchResult:
    """Render every job on Dask, skipping finished ones; returns how each ended.

    Parameters
    ----------
    jobs : list of Job, or a path
        Jobs (:func:`load_jobs`, :func:`jobs_from_scenes`, :func:`expand_jobs`), or the path
        of a TOML job file (whose ``retries`` and ``summary`` then apply).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler; None starts an embedded
        ``LocalCluster``.
    workers : int, optional
        Worker processes of the local cluster (default :func:`default_workers`); 0 runs the
        jobs in a plain loop in this process, without Dask.
    threads_per_worker : int, optional
        Dask threads per local worker (default 1: one job at a time per process).
    retries : int, optional
        Further attempts of a job that raised (default :data:`DEFAULT_RETRIES`). A job whose
        worker died is rerun by the scheduler (up to 3 deaths) and does not count here.
    summary_path : path, optional
        Where ``batch.json`` goes (default: the deepest folder that holds every output).
    progress : bool
        A progress bar over jobs on stderr (done, skipped, running, failed, ETA).
    log : callable, optional
        Receives one-line messages (the dashboard address, failures, "stopping ..."); by default
        they go to stderr when ``progress`` is on, and nowhere when it is off.
    on_start : callable, optional
        Called once the engine runs, with ``{"scheduler", "n_workers", "threads_per_worker",
        "dashboard_link", "dashboard_has_bokeh", "worker_pids"}``.
    on_event : callable, optional
        Called with ``{"op": "start", "job", "worker", "pid", "attempt"}`` when a job starts on
        a worker (again if its worker died and it runs elsewhere) and ``{"op": "finished",
        "job", "status"}`` when it ends; from Dask's event thread, so it must not block.
    stop_event : threading.Event, optional
        Setting it stops the batch as a Ctrl-C does (the CLI's signal handler sets it).

    Returns
    -------
    BatchResult
        Also written to ``batch.json``. A Ctrl-C (KeyboardInterrupt, or ``stop_event``) asks the
        running jobs to stop after their current pass (they write their outputs with
        ``stop_reason = "interrupted"``, and a rerun resumes them), starts no other, and returns
        with ``interrupted=True``; a KeyboardInterrupt while stopping abandons the running
        passes (their checkpoints of the pass before are kept).

    Raises
    ------
    ValueError, FileNotFoundError, ConnectionError, ImportError
        Bad jobs or options, an unreachable scheduler, no Dask. A failing job never raises: it is
        a ``failed`` JobResult.
    """
    options: dict = {}
    if isinstance(jobs, (str, os.PathLike)):
        jobs, options = load_job_file(jobs)
    jobs = list(jobs)
    if not jobs:
        raise ValueError("no jobs to run")
    if not all(isinstance(j, Job) for j in jobs):
        raise TypeError("jobs must be progressive.batch.Job objects (see load_jobs)")
    _check_unique(jobs, "jobs")
    if len({j.variant for j in jobs}) > 1:
        raise ValueError("all jobs of a batch must use the same variant")
    retries = options.get("retries", DEFAULT_RETRIES) if retries is None else retries
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    _check_engine_options(scheduler, workers, threads_per_worker)
    summary = _summary_path(jobs, summary_path if summary_path is not None
                            else options.get("summary"))
    if log is None and progress:
        log = _stderr_log
    for job in jobs:
        job.settings()  # bad settings fail here, before any engine starts
    stop_event = stop_event if stop_event is not None else threading.Event()
    t_start = time.perf_counter()
    started_at = time.strftime("%Y-%m-%dT%H:%M:%S%z")

    # Finished outputs that this machine can see are skipped without starting anything.
    records: dict[str, dict] = {}
    todo = []
    for job in jobs:
        rec = finished_record(job)
        if rec is not None:
            records[job.name] = _skipped_record(job, rec)
        else:
            todo.append(job)

    tracker = _Tracker(len(jobs), progress, log, initial=len(records), on_event=on_event)
    tracker.counts["skipped"] = len(records)
    attempts: dict[str, int] = {}
    errors: dict[str, list] = {}
    interrupted = False
    engine = None
    meta = {"engine": "none", "scheduler": None, "n_workers": 0, "startup_s": 0.0,
            "threads_per_worker": threads_per_worker, "dashboard_link": None}
    try:
        if todo and workers == 0:
            meta.update(engine="in-process", n_workers=1, threads_per_worker=1)
            interrupted = _run_in_process(todo, records, attempts, retries, tracker, stop_event,
                                          errors)
            if interrupted:
                tracker.message("stopped: the running job saved its last pass (a rerun "
                                "resumes it)")
        elif todo:
            t_engine = time.perf_counter()
            engine = _Engine(scheduler=scheduler, workers=workers,
                             threads_per_worker=threads_per_worker, variant=jobs[0].variant)
            meta.update(engine="scheduler" if scheduler else "local",
                        startup_s=time.perf_counter() - t_engine,
                        scheduler=engine.address, n_workers=engine.n_workers,
                        threads_per_worker=engine.threads_per_worker,
                        dashboard_link=engine.dashboard_link)
            if engine.dashboard_link and engine.dashboard_has_bokeh:
                tracker.message(f"Dask dashboard: {engine.dashboard_link}")
            elif engine.dashboard_link:
                tracker.message(f"Dask dashboard: {engine.dashboard_link} (empty: bokeh>=3.1 "
                                f"is not installed where the scheduler runs)")
            else:
                tracker.message("Dask dashboard: none (the scheduler serves none)")
            if on_start is not None:
                on_start({**meta, "dashboard_has_bokeh": engine.dashboard_has_bokeh,
                          "worker_pids": engine.worker_pids()})
            interrupted = _run_on_dask(engine, todo, records, attempts, retries, tracker,
                                       stop_event, errors)
    finally:
        tracker.close()
        if engine is not None:
            meta["n_workers"] = max(meta["n_workers"], engine.n_workers)
            engine.close()

    results = []
    for job in jobs:
        rec = records.get(job.name) or _record(job, "cancelled")
        results.append(JobResult.from_record(rec, attempts=attempts.get(job.name, 0),
                                             starts=tracker.starts.get(job.name, 0),
                                             errors=tuple(errors.get(job.name, ()))))
    result = BatchResult(jobs=tuple(results), wall_s=time.perf_counter() - t_start,
                         engine=meta["engine"], startup_s=meta["startup_s"],
                         scheduler=meta["scheduler"], n_workers=meta["n_workers"],
                         threads_per_worker=meta["threads_per_worker"],
                         dashboard_link=meta["dashboard_link"],
                         summary_path=str(summary) if summary else None,
                         interrupted=interrupted, retries=retries)
    _write_summary(summary, result, {"started": started_at,
                                     "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    return result


def _run_in_process(todo, records, attempts, retries, tracker, stop_event, errors) -> bool:
    """The plain loop: the same jobs one after the other in this process, without Dask."""
    for job in todo:
        while not stop_event.is_set():
            attempts[job.name] = attempts.get(job.name, 0) + 1
            tracker.started({"op": "start", "job": job.name, "worker": "local",
                             "pid": os.getpid(), "attempt": attempts[job.name]})
            try:
                rec = run_job(job, attempt=attempts[job.name], stop_event=stop_event)
            except KeyboardInterrupt:
                # A Ctrl-C with no handler lands here only outside a pass (the render loop
                # turns one during a pass into stop_reason "interrupted").
                records[job.name] = _record(job, "interrupted", error="interrupted")
                tracker.finished(job.name, "interrupted")
                return True
            except Exception as exc:
                errors.setdefault(job.name, []).append(one_line(exc))
                if attempts[job.name] <= retries:
                    continue
                records[job.name] = _record(job, "failed", error=one_line(exc), worker="local",
                                            attempt=attempts[job.name])
                tracker.finished(job.name, "failed")
                if tracker.bar is not None:
                    tracker.message(f"failed: {job.name}: {records[job.name]['error']}")
                break
            records[job.name] = rec
            tracker.finished(job.name, rec["status"])
            if rec["status"] == "interrupted":
                return True
            break
        tracker.refresh()
        if stop_event.is_set():
            return True
    return False


def _run_on_dask(engine: _Engine, todo, records, attempts, retries, tracker, stop_event,
                 errors) -> bool:
    from distributed import KilledWorker

    client = engine.client
    batch_id = uuid.uuid4().hex[:12]
    topic = f"progressive-batch-{batch_id}"
    client.subscribe_topic(topic, tracker.started)
    pending: dict = {}
    stopping = False

    def submit(job: Job) -> None:
        attempts[job.name] = attempts.get(job.name, 0) + 1
        n = attempts[job.name]
        fut = client.submit(_job_task, job, batch_id=batch_id, attempt=n, topic=topic,
                            key=f"progressive-batch-{batch_id}-{job.name}-a{n}", pure=False)
        pending[fut] = job

    def collect(fut) -> None:
        job = pending.pop(fut)
        rec = None
        if fut.status == "finished":
            rec = fut.result()
            if rec["status"] != "error":
                records[job.name] = rec
                tracker.finished(job.name, rec["status"])
                return
            message = rec["error"]
        elif fut.status == "cancelled":
            records[job.name] = _record(job, "cancelled")
            tracker.finished(job.name, "cancelled")
            return
        else:
            exc = fut.exception()
            if isinstance(exc, KilledWorker):
                # The scheduler already ran it on several workers, and each one died.
                message = ("its worker died on every attempt (killed, out of memory, or a "
                           "crash in the renderer)")
                attempts[job.name] = retries + 1  # no more: it would kill more workers
            else:
                message = one_line(exc)
        errors.setdefault(job.name, []).append(message)
        if attempts[job.name] <= retries and not stopping:
            with tracker.lock:
                tracker.running.discard(job.name)
            submit(job)
            return
        records[job.name] = {**(rec or _record(job, "failed")), "status": "failed",
                             "error": message}
        tracker.finished(job.name, "failed")
        if tracker.bar is not None:
            tracker.message(f"failed: {job.name}: {message}")

    def drain(poll_s: float) -> None:
        while pending:
            if stop_event.is_set() and not stopping:
                return
            ready = [f for f in list(pending) if f.done()]
            for fut in ready:
                collect(fut)
            tracker.refresh()
            if not ready:
                time.sleep(poll_s)

    try:
        try:
            for job in todo:
                if stop_event.is_set():  # stopped while the engine started
                    break
                submit(job)
            drain(0.05)
        except KeyboardInterrupt:
            stop_event.set()
        if not stop_event.is_set() and not pending:
            return False
        stopping = True
        tracker.message("stopping: running jobs finish their current pass and save (Ctrl-C "
                        "again abandons them)")
        try:
            # Jobs that have not started see the flag at once and return without rendering.
            client.run(_stop_batch, batch_id)
            drain(0.1)
        except KeyboardInterrupt:
            tracker.message("abandoning the running passes (finished outputs and the "
                            "checkpoints of earlier passes are kept)")
            client.cancel(list(pending))
            for job in list(pending.values()):
                records[job.name] = _record(job, "interrupted", error="abandoned mid-pass")
                tracker.finished(job.name, "interrupted")
            pending.clear()
        return True
    finally:
        try:
            client.unsubscribe_topic(topic)
            client.run(_forget_batch, batch_id)
        except Exception:
            pass


# --------------------------------------------------------------------------------------------
# Any callable on the same engine (the benchmarks)
# --------------------------------------------------------------------------------------------

def map_jobs(func: Callable, items: Iterable, *, scheduler: str | None = None,
             workers: int | None = None, threads_per_worker: int | None = None,
             retries: int = 0, progress: bool = True, desc: str = "jobs",
             variant: str = "auto") -> list:
    """``[func(item) for item in items]`` on the batch engine, in the order of ``items``.

    ``func`` and the items must be picklable (a module-level function of an importable module).
    Workers are set up as for :func:`run_batch` (Mitsuba's variant once per process);
    ``workers=0`` is a plain loop in this process. An item that still raises after ``retries``
    further attempts cancels the rest, and its exception is raised here. A worker that dies
    mid-item has the item run again elsewhere.
    """
    items = list(items)
    _check_engine_options(scheduler, workers, threads_per_worker)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(items), desc=desc, unit="job", dynamic_ncols=True)
    try:
        if workers == 0:
            out = []
            for item in items:
                for attempt in range(retries + 1):
                    try:
                        out.append(func(item))
                        break
                    except Exception:
                        if attempt == retries:
                            raise
                if bar is not None:
                    bar.update(1)
            return out
        if not items:
            return []
        engine = _Engine(scheduler=scheduler, workers=workers,
                         threads_per_worker=threads_per_worker, variant=variant)
        try:
            tag = uuid.uuid4().hex[:12]
            futures = engine.client.map(func, items, retries=retries, pure=False,
                                        key=[f"progressive-map-{tag}-{i}"
                                             for i in range(len(items))])
            left = set(futures)
            while left:
                ready = [f for f in left if f.done()]
                for f in ready:
                    left.discard(f)
                    if f.status != "finished":
                        engine.client.cancel(list(left))
                        f.result()  # raises the item's exception
                    if bar is not None:
                        bar.update(1)
                if not ready:
                    time.sleep(0.05)
            return engine.client.gather(futures)
        finally:
            engine.close()
    finally:
        if bar is not None:
            bar.close()
