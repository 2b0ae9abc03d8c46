"""Running a batch: skip the finished jobs, run the rest in process or on Dask, retry, summarise."""

from __future__ import annotations

import functools
import os
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path

from ..errors import USER_ERRORS, one_line
from ..interrupts import check_event
from .engine import _check_engine_options, _Engine
from .jobs import Job, _check_unique, load_job_file
from .progress import _stderr_log, _Tracker
from .results import DEFAULT_RETRIES, BatchResult, JobResult, _summary_path, _write_summary
from .worker import (
    _forget_batch,
    _job_task,
    _plugin_class,
    _record,
    _stop_batch,
    finished_record,
    run_job,
)


def _skipped_record(job: Job, rec: dict) -> dict:
    return _record(
        job,
        "skipped",
        spp=rec.get("spp"),
        stop_reason=rec.get("stop_reason"),
        estimated_error=rec.get("estimated_error"),
        render_wall_s=rec.get("wall_s"),
        job_s=0.0,
        settings_hash=rec.get("settings_hash"),
        resumed_from_spp=rec.get("resumed_from_spp", 0),
        worker=rec.get("worker"),
    )


def run_batch(
    jobs,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    threads_per_worker: int | None = None,
    retries: int | None = None,
    summary_path=None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    on_start: Callable[[dict], None] | None = None,
    on_event: Callable[[dict], None] | None = None,
    stop_event: threading.Event | None = None,
    abandon_event: threading.Event | None = None,
) -> BatchResult:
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
        Setting it stops the batch as a Ctrl-C does (the CLI's signal guard sets it).
    abandon_event : threading.Event, optional
        Setting it while stopping abandons the running passes, as a second Ctrl-C does.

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
    jobs, options = _job_list(jobs)
    retries = _retries(options.get("retries", DEFAULT_RETRIES) if retries is None else retries)
    _check_engine_options(scheduler, workers, threads_per_worker)
    check_event(stop_event, name="stop_event")
    check_event(abandon_event, name="abandon_event")
    summary = _summary_path(
        jobs, summary_path if summary_path is not None else options.get("summary")
    )
    _check_before_start(jobs, summary)
    if log is None and progress:
        log = _stderr_log
    t_start = time.perf_counter()
    started_at = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    batch = _BatchRun(
        jobs,
        retries=retries,
        progress=progress,
        log=log,
        on_event=on_event,
        stop_event=stop_event,
        abandon_event=abandon_event,
        threads_per_worker=threads_per_worker,
    )
    try:
        if batch.todo and workers == 0:
            batch.run_in_process()
        elif batch.todo:
            batch.run_on_engine(
                scheduler=scheduler,
                workers=workers,
                threads_per_worker=threads_per_worker,
                on_start=on_start,
            )
    finally:
        batch.close()
    result = batch.result(wall_s=time.perf_counter() - t_start, summary=summary)
    _write_summary(
        summary, result, {"started": started_at, "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    )
    return result


def _job_list(jobs) -> tuple[list[Job], dict]:
    """The jobs (read from the job file when given a path) and the file's run options."""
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
    return jobs, options


def _retries(retries) -> int:
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    return retries


def _check_before_start(jobs: list[Job], summary: Path | None) -> None:
    """Bad input fails here, before any engine starts or any job renders: settings, seeds,
    output locations, the summary's location, the variant, and each scene file with each of
    its ``-D`` sets as Mitsuba's parser reads it (a value its tag cannot take, a define the
    scene does not use, a malformed file; once per pair, without loading anything)."""
    from ..loop.schedule import as_int_seed
    from ..mitsuba import check_scene_file
    from ..outputs import check_output

    for job in jobs:
        job.settings()
        as_int_seed(job.seed)
        check_output(job.output, create=False)
    for scene, defines in dict.fromkeys((j.scene, j.defines) for j in jobs):
        if isinstance(scene, (str, os.PathLike)):
            check_scene_file(scene, dict(defines))
    if summary is not None:
        _check_summary_path(summary)
    if named := {j.variant for j in jobs} - {"auto"}:
        from ..mitsuba import check_variant_usable

        for name in sorted(named):
            check_variant_usable(name)  # a name this Mitsuba has, and a backend that works


class _BatchRun:
    """One batch's state: the records of the jobs that ended, attempts, errors, the tracker;
    and the two ways to run the rest (in this process, or on a Dask engine)."""

    def __init__(
        self,
        jobs: list[Job],
        *,
        retries: int,
        progress: bool,
        log,
        on_event,
        stop_event: threading.Event | None,
        abandon_event: threading.Event | None,
        threads_per_worker: int | None,
    ):
        self.jobs = jobs
        self.retries = retries
        self.stop_event = stop_event if stop_event is not None else threading.Event()
        self.abandon_event = abandon_event if abandon_event is not None else threading.Event()
        # Finished outputs that this machine can see are skipped without starting anything.
        self.records: dict[str, dict] = {}
        self.todo: list[Job] = []
        for job in jobs:
            rec = finished_record(job)
            if rec is not None:
                self.records[job.name] = _skipped_record(job, rec)
            else:
                self.todo.append(job)
        self.tracker = _Tracker(
            len(jobs), progress, log, initial=len(self.records), on_event=on_event
        )
        self.tracker.counts["skipped"] = len(self.records)
        self.attempts: dict[str, int] = {}
        self.errors: dict[str, list] = {}
        self.interrupted = False
        self.engine: _Engine | None = None
        self.meta = {
            "engine": "none",
            "scheduler": None,
            "n_workers": 0,
            "startup_s": 0.0,
            "threads_per_worker": threads_per_worker,
            "dashboard_link": None,
        }

    def run_in_process(self) -> None:
        self.meta.update(engine="in-process", n_workers=1, threads_per_worker=1)
        self.interrupted = _run_in_process(self)
        if self.interrupted:
            self.tracker.message(
                "stopped: the running job saved its last pass (a rerun resumes it)"
            )

    def run_on_engine(self, *, scheduler, workers, threads_per_worker, on_start) -> None:
        t_engine = time.perf_counter()
        self.engine = engine = _Engine(
            scheduler=scheduler,
            workers=workers,
            threads_per_worker=threads_per_worker,
            variant=self.jobs[0].variant,
            log=self.tracker.message,
        )
        self.meta.update(
            engine="scheduler" if scheduler else "local",
            startup_s=time.perf_counter() - t_engine,
            scheduler=engine.address,
            n_workers=engine.n_workers,
            threads_per_worker=engine.threads_per_worker,
            dashboard_link=engine.dashboard_link,
        )
        self._announce_dashboard()
        if on_start is not None:
            on_start(
                {
                    **self.meta,
                    "dashboard_has_bokeh": engine.dashboard_has_bokeh,
                    "worker_pids": engine.worker_pids(),
                }
            )
        self.interrupted = _DaskRun(self, engine).run()

    def _announce_dashboard(self) -> None:
        engine, message = self.engine, self.tracker.message
        if engine.dashboard_link and engine.dashboard_has_bokeh:
            message(f"Dask dashboard: {engine.dashboard_link}")
        elif engine.dashboard_link:
            message(
                f"Dask dashboard: {engine.dashboard_link} (empty: bokeh>=3.1 "
                f"is not installed where the scheduler runs)"
            )
        else:
            message("Dask dashboard: none (the scheduler serves none)")

    def close(self) -> None:
        self.tracker.close()
        if self.engine is not None:
            self.meta["n_workers"] = max(self.meta["n_workers"], self.engine.n_workers)
            self.engine.close()

    def result(self, *, wall_s: float, summary: Path | None) -> BatchResult:
        """How every job ended (a job that never ran is ``cancelled``)."""
        results = []
        for job in self.jobs:
            rec = self.records.get(job.name) or _record(job, "cancelled")
            results.append(
                JobResult.from_record(
                    rec,
                    attempts=self.attempts.get(job.name, 0),
                    starts=self.tracker.starts.get(job.name, 0),
                    errors=tuple(self.errors.get(job.name, ())),
                )
            )
        meta = self.meta
        return BatchResult(
            jobs=tuple(results),
            wall_s=wall_s,
            engine=meta["engine"],
            startup_s=meta["startup_s"],
            scheduler=meta["scheduler"],
            n_workers=meta["n_workers"],
            threads_per_worker=meta["threads_per_worker"],
            dashboard_link=meta["dashboard_link"],
            summary_path=str(summary) if summary else None,
            interrupted=self.interrupted,
            retries=self.retries,
        )


def _check_summary_path(path: Path) -> None:
    from ..outputs import check_writable_folder

    if path.is_dir():
        raise IsADirectoryError(f"summary {path} is a folder: give a .json file name")
    check_writable_folder(
        path.parent,
        what=f"the summary cannot be written to {path} (--summary, or summary in the job file)",
    )


def _deterministic(exc: BaseException) -> bool:
    """A job error that another attempt would repeat: bad input (a broken scene, ...)."""
    return isinstance(exc, USER_ERRORS)


def _run_in_process(batch: _BatchRun) -> bool:
    """The plain loop: the same jobs one after the other in this process, without Dask; True
    when it was stopped."""
    for job in batch.todo:
        if _run_one_in_process(batch, job) == "interrupted":
            return True
        batch.tracker.refresh()
        if batch.stop_event.is_set():
            return True
    return False


def _run_one_in_process(batch: _BatchRun, job: Job) -> str | None:
    """One job, with its retries: how it ended (None if the batch was stopped first)."""
    tracker, records, attempts = batch.tracker, batch.records, batch.attempts
    while not batch.stop_event.is_set():
        attempts[job.name] = attempts.get(job.name, 0) + 1
        tracker.started(
            {
                "op": "start",
                "job": job.name,
                "worker": "local",
                "pid": os.getpid(),
                "attempt": attempts[job.name],
            }
        )
        try:
            rec = run_job(job, attempt=attempts[job.name], stop_event=batch.stop_event)
        except KeyboardInterrupt:
            # A Ctrl-C with no handler lands here only outside a pass (the render loop
            # turns one during a pass into stop_reason "interrupted").
            records[job.name] = _record(job, "interrupted", error="interrupted")
            tracker.finished(job.name, "interrupted")
            return "interrupted"
        except Exception as exc:  # any failure of a job is its record, never the batch's
            batch.errors.setdefault(job.name, []).append(one_line(exc))
            if attempts[job.name] <= batch.retries and not _deterministic(exc):
                continue
            records[job.name] = _record(
                job, "failed", error=one_line(exc), worker="local", attempt=attempts[job.name]
            )
            tracker.finished(job.name, "failed")
            if tracker.bar is not None:
                tracker.message(f"failed: {job.name}: {records[job.name]['error']}")
            return "failed"
        records[job.name] = rec
        tracker.finished(job.name, rec["status"])
        return rec["status"]
    return None


class _DaskRun:
    """The jobs of a batch on a Dask engine: submit each, collect each result as it comes
    (retrying failures), and stop on request (a first Ctrl-C lets running jobs save their
    pass, a second abandons them)."""

    def __init__(self, batch: _BatchRun, engine: _Engine):
        self.batch = batch
        self.client = engine.client
        self.batch_id = uuid.uuid4().hex[:12]
        self.topic = f"progressive-batch-{self.batch_id}"
        self.pending: dict = {}  # future -> job
        self.stopping = False
        self.stop_plugin: str | None = None

    def run(self) -> bool:
        """Every job to its end; True when the batch was stopped."""
        batch = self.batch
        self.client.subscribe_topic(self.topic, batch.tracker.started)
        try:
            try:
                for job in batch.todo:
                    if batch.stop_event.is_set():  # stopped while the engine started
                        break
                    self.submit(job)
                self.drain(0.05)
            except KeyboardInterrupt:
                batch.stop_event.set()
            if not batch.stop_event.is_set() and not self.pending:
                return False
            self.stop()
            return True
        finally:
            self.tidy()

    def tidy(self) -> None:
        """Tidy a scheduler that may outlive the batch; one that is gone has nothing to tidy."""
        client = self.client
        for step in (
            functools.partial(client.unsubscribe_topic, self.topic),
            self._unregister_stop,
            functools.partial(client.run, _forget_batch, self.batch_id),
        ):
            try:
                step()
            except Exception:  # noqa: BLE001 (a closed connection, a gone scheduler: Dask raises
                pass  # several types, and the batch's own outcome is already decided)

    def _unregister_stop(self) -> None:
        if self.stop_plugin:
            self.client.unregister_worker_plugin(self.stop_plugin)

    def submit(self, job: Job) -> None:
        attempts = self.batch.attempts
        attempts[job.name] = attempts.get(job.name, 0) + 1
        n = attempts[job.name]
        fut = self.client.submit(
            _job_task,
            job,
            batch_id=self.batch_id,
            attempt=n,
            topic=self.topic,
            key=f"progressive-batch-{self.batch_id}-{job.name}-a{n}",
            pure=False,
        )
        self.pending[fut] = job

    def collect(self, fut) -> None:
        """Take one finished future in: the job's record, or its retry."""
        from distributed import KilledWorker

        batch = self.batch
        job = self.pending.pop(fut)
        rec = None
        again = True
        if fut.status == "finished":
            rec = fut.result()
            if rec["status"] != "error":
                batch.records[job.name] = rec
                batch.tracker.finished(job.name, rec["status"])
                return
            message = rec["error"]
            again = not rec.get("deterministic")  # bad input: another attempt would repeat it
        elif fut.status == "cancelled":
            batch.records[job.name] = _record(job, "cancelled")
            batch.tracker.finished(job.name, "cancelled")
            return
        else:
            exc = fut.exception()
            if isinstance(exc, KilledWorker):
                # The scheduler already ran it on several workers, and each one died.
                message = (
                    "its worker died on every attempt (killed, out of memory, or a "
                    "crash in the renderer)"
                )
                batch.attempts[job.name] = batch.retries + 1  # no more: it would kill more
            else:
                message = one_line(exc)
        batch.errors.setdefault(job.name, []).append(message)
        if again and batch.attempts[job.name] <= batch.retries and not self.stopping:
            with batch.tracker.lock:
                batch.tracker.running.discard(job.name)
            self.submit(job)
            return
        batch.records[job.name] = {
            **(rec or _record(job, "failed")),
            "status": "failed",
            "error": message,
        }
        batch.tracker.finished(job.name, "failed")
        if batch.tracker.bar is not None:
            batch.tracker.message(f"failed: {job.name}: {message}")

    def drain(self, poll_s: float) -> None:
        """Collect results until none is pending, or a stop is asked for."""
        batch = self.batch
        while self.pending:
            if batch.stop_event.is_set() and not self.stopping:
                return
            if self.stopping and batch.abandon_event.is_set():
                raise KeyboardInterrupt  # the second Ctrl-C, recorded by the CLI's guard
            ready = [f for f in list(self.pending) if f.done()]
            for fut in ready:
                self.collect(fut)
            batch.tracker.refresh()
            if not ready:
                time.sleep(poll_s)

    def stop(self) -> None:
        """Let the running jobs finish their pass and save; abandon them on a second Ctrl-C."""
        batch = self.batch
        self.stopping = True
        self.stop_plugin = _broadcast_stop(self.client, self.batch_id)
        batch.tracker.message(
            "stopping: running jobs finish their current pass and save (Ctrl-C again abandons them)"
        )
        try:
            # Jobs that have not started see the flag at once and return without rendering.
            self.drain(0.1)
        except KeyboardInterrupt:
            batch.tracker.message(
                "abandoning the running passes (finished outputs and the "
                "checkpoints of earlier passes are kept)"
            )
            self.client.cancel(list(self.pending))
            for job in list(self.pending.values()):
                batch.records[job.name] = _record(job, "interrupted", error="abandoned mid-pass")
                batch.tracker.finished(job.name, "interrupted")
            self.pending.clear()


def _broadcast_stop(client, batch_id: str) -> str | None:
    """Stop the batch on every worker, those that join later included; the plugin's name.

    The scheduler keeps the plugin before it tells the running workers, and gives it to every
    worker that registers afterwards before that worker takes a task, so a worker restarted
    after a death (or one still starting at the Ctrl-C) starts no queued job. A worker that
    dies while being told makes the broadcast raise (the scheduler keeps the plugin all the
    same): the workers still alive are then told directly, each failure ignored.
    """
    name = f"progressive-batch-stop-{batch_id}"
    try:
        client.register_plugin(_plugin_class("BatchStop")(batch_id), name=name)
    except Exception:  # a worker that died mid-broadcast (CommClosedError, ...): see above
        try:
            client.run(_stop_batch, batch_id, on_error="ignore")
        except Exception:  # the scheduler itself is gone: no job can start anywhere
            pass
    return name
