"""One job on a worker: set the process up once, render (or skip, or resume) the job, write it.

This is the code that runs inside a Dask worker process (or in this process with ``workers=0``).
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

from ..errors import USER_ERRORS, CheckpointError, one_line
from .jobs import Job

#: A job's JSON with one of these stop reasons is finished: a rerun skips it.
FINISHED_REASONS = ("converged", "max_spp", "time_limit")


#: Per-process state of a worker: the variant set up, and each batch's stop flag.
_READY: dict[str, str] = {}
_READY_LOCK = threading.Lock()
_STOP_FLAGS: dict[str, threading.Event] = {}


def _setup_process(variant: str = "auto") -> str:
    """Set up Mitsuba's variant (and with it libLLVM) once per process; returns the variant."""
    with _READY_LOCK:
        if variant in _READY:
            return _READY[variant]
        from ..mitsuba import log_to_stderr, select_variant

        chosen, _warning = select_variant(variant)
        log_to_stderr()  # a local cluster's workers share the terminal's stdout
        _READY[variant] = chosen
        return chosen


def _stop_flag(batch_id: str | None) -> threading.Event:
    if batch_id is None:
        return threading.Event()
    return _STOP_FLAGS.setdefault(batch_id, threading.Event())


def _stop_batch(batch_id: str) -> bool:
    """Set the batch's stop flag in this worker: its running jobs stop after their pass."""
    _stop_flag(batch_id).set()
    return True


def _forget_batch(batch_id: str) -> bool:
    _STOP_FLAGS.pop(batch_id, None)
    return True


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
    return {
        "name": job.name,
        "scene": job.scene,
        "output": job.output,
        "status": status,
        "preset": job.preset,
        "seed": job.seed,
        "defines": dict(job.defines),
        **values,
    }


def _worker_identity() -> tuple[str, Callable[[str, dict], None] | None]:
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return "local", None
    return worker.address, worker.log_event


def run_job(
    job: Job,
    *,
    batch_id: str | None = None,
    attempt: int = 1,
    stop_event: threading.Event | None = None,
    topic: str | None = None,
) -> dict:
    """Render one job (or skip it), writing its outputs atomically; returns its record.

    This is what a worker runs. Skips a job whose JSON is finished under the same settings hash;
    resumes from ``OUT.ckpt.npz`` when it exists (starting over if it was made with other
    sampling settings). Raises what the render raises (a missing or broken scene, ...).
    """
    t0 = time.perf_counter()
    worker, log_event = _worker_identity()
    common = {"worker": worker, "pid": os.getpid(), "attempt": attempt}
    stop = stop_event if stop_event is not None else _stop_flag(batch_id)
    if stop.is_set():
        # The batch is stopping: a job it reaches before it begins never starts (and says
        # nothing that would count as a start).
        return _record(job, "cancelled", job_s=time.perf_counter() - t0, **common)
    if log_event is not None and topic is not None:
        try:
            # ``t``: when the job began, on this machine's clock (after the stop check).
            log_event(
                topic,
                {
                    "op": "start",
                    "job": job.name,
                    "worker": worker,
                    "pid": os.getpid(),
                    "attempt": attempt,
                    "t": time.time(),
                },
            )
        except Exception:  # visibility only: never fail a job over it
            pass
    settings_hash = job.settings_hash()
    done = finished_record(job, settings_hash)
    if done is not None:
        return _record(
            job,
            "skipped",
            spp=done.get("spp"),
            stop_reason=done.get("stop_reason"),
            estimated_error=done.get("estimated_error"),
            render_wall_s=done.get("wall_s"),
            job_s=time.perf_counter() - t0,
            resumed_from_spp=done.get("resumed_from_spp", 0),
            settings_hash=settings_hash,
            **common,
        )
    from .. import api
    from ..outputs import remove_temporaries, write_render

    variant = _setup_process(job.variant)
    out = Path(job.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_temporaries(out)
    ckpt = job.checkpoint_path
    overrides = dict(job.overrides)
    kwargs = dict(
        sensor=job.sensor,
        preset=job.preset,
        config=job.config,
        seed=job.seed,
        progress=False,
        variant=variant,
        defines=dict(job.defines) or None,
        checkpoint=ckpt,
        stop_event=stop,
        live_name=str(out),
        **overrides,
    )
    discarded = False
    try:
        result = api.render(job.scene, resume=ckpt.exists(), **kwargs)
    except CheckpointError:
        if not ckpt.exists():
            raise
        # A checkpoint of other sampling settings (the job file changed): it cannot be
        # continued, and this job's outputs will replace it.
        discarded = True
        result = api.render(job.scene, resume=False, **kwargs)
    values = dict(
        spp=result.spp,
        stop_reason=result.stop_reason,
        estimated_error=result.estimated_error,
        render_wall_s=result.wall_s,
        resumed_from_spp=result.resumed_from_spp,
        settings_hash=settings_hash,
        variant=result.variant,
        checkpoint_discarded=discarded,
        **common,
    )
    if result.spp == 0:
        return _record(job, "interrupted", job_s=time.perf_counter() - t0, written=False, **values)
    write_render(
        out,
        result,
        {
            "scene": job.scene,
            "output": str(out),
            "checkpoint": str(ckpt),
            "settings_hash": settings_hash,
            "job": job.as_dict(),
            "worker": worker,
            "attempt": attempt,
        },
    )
    status = "interrupted" if result.stop_reason == "interrupted" else "done"
    return _record(job, status, job_s=time.perf_counter() - t0, written=True, **values)


def _job_task(job: Job, **kwargs) -> dict:
    """:func:`run_job` as a Dask task: an error becomes a record (retried by the client)."""
    try:
        return run_job(job, **kwargs)
    except Exception as exc:
        worker, _ = _worker_identity()
        return _record(
            job,
            "error",
            error=one_line(exc),
            worker=worker,
            pid=os.getpid(),
            attempt=kwargs.get("attempt", 1),
            deterministic=isinstance(exc, USER_ERRORS),
        )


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

    return WorkerSetup


def _batch_stop_class():
    """The WorkerPlugin that stops a batch on a worker (defined when Dask is imported)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class BatchStop(WorkerPlugin):
        """Sets the batch's stop flag on every worker, and on every worker that joins later.

        Registered with the scheduler at the batch's Ctrl-C, it is set up on the workers then
        running and, before they take any task, on those that start afterwards (the nanny's
        replacement of a worker that died): a flag set by a one-off ``client.run`` would miss
        them, and they would start the queued jobs.
        """

        def __init__(self, batch_id: str):
            self.batch_id = batch_id

        def setup(self, worker):
            _stop_batch(self.batch_id)

        def teardown(self, worker):
            _STOP_FLAGS.pop(self.batch_id, None)

    return BatchStop


#: Plugin classes by name, each defined only when first asked (they need Dask).
_PLUGIN_FACTORIES = {"WorkerSetup": _worker_setup_class, "BatchStop": _batch_stop_class}


def _plugin_class(name: str = "WorkerSetup"):
    cls = globals().get(name)
    if cls is None:
        cls = _PLUGIN_FACTORIES[name]()
        cls.__module__ = __name__
        cls.__qualname__ = name
        globals()[name] = cls
    return cls


def __getattr__(name):
    # Pickle finds the plugin classes by name on the workers; they are defined only when asked,
    # so that importing this module never imports Dask.
    if name in _PLUGIN_FACTORIES:
        return _plugin_class(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
