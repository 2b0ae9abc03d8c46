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

This package imports neither Mitsuba nor Dask at import time: Dask is imported when a batch
starts, Mitsuba inside the job (through :mod:`progressive.api`).

Modules: :mod:`~progressive.batch.jobs` (the job-file language), :mod:`~progressive.batch.worker`
(one job on a worker), :mod:`~progressive.batch.results` (how jobs ended, the summary),
:mod:`~progressive.batch.engine` (the Dask engine, :func:`map_jobs`),
:mod:`~progressive.batch.runner` (:func:`run_batch`).
"""

from .engine import WORKER_WAIT_S, default_workers, map_jobs
from .jobs import Job, expand_jobs, jobs_from_scenes, load_job_file, load_jobs, parse_job_file
from .results import DEFAULT_RETRIES, SUMMARY_NAME, BatchResult, JobResult
from .runner import run_batch
from .worker import FINISHED_REASONS, finished_record, run_job

__all__ = [
    "BatchResult",
    "DEFAULT_RETRIES",
    "FINISHED_REASONS",
    "Job",
    "JobResult",
    "SUMMARY_NAME",
    "WORKER_WAIT_S",
    "default_workers",
    "expand_jobs",
    "finished_record",
    "jobs_from_scenes",
    "load_job_file",
    "load_jobs",
    "map_jobs",
    "parse_job_file",
    "run_batch",
    "run_job",
]
