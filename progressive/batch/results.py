"""How the jobs of a batch ended: a :class:`JobResult` each, the :class:`BatchResult`, the summary."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..outputs import write_json
from .jobs import Job

#: Retries of a job that raised, after its first attempt.
DEFAULT_RETRIES = 2

#: Name of the summary written beside the outputs (or where ``summary_path`` says).
SUMMARY_NAME = "batch.json"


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
    def from_record(cls, record: dict, **extra) -> JobResult:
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
        return {s: self.count(s) for s in ("done", "skipped", "failed", "interrupted", "cancelled")}

    def as_dict(self) -> dict:
        return {
            "wall_s": self.wall_s,
            "startup_s": self.startup_s,
            "engine": self.engine,
            "scheduler": self.scheduler,
            "n_workers": self.n_workers,
            "threads_per_worker": self.threads_per_worker,
            "dashboard_link": self.dashboard_link,
            "interrupted": self.interrupted,
            "retries": self.retries,
            "counts": self.counts(),
            "jobs": [j.as_dict() for j in self.jobs],
        }


def _summary_path(jobs: Sequence[Job], summary_path) -> Path | None:
    if summary_path is not None:
        if not isinstance(summary_path, (str, os.PathLike)):
            raise TypeError(f"summary_path must be a path, got {summary_path!r}")
        if not str(summary_path).strip():
            raise ValueError(
                "the summary's path is empty: give a file name such as "
                "out/batch.json, or leave it out for batch.json beside the outputs"
            )
        return Path(summary_path)
    if not jobs:
        return None
    parents = [str(Path(j.output).parent) for j in jobs]
    return Path(os.path.commonpath(parents)) / SUMMARY_NAME


def _write_summary(path: Path | None, result: BatchResult, extra: dict) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, {**result.as_dict(), **extra})
