"""The Dask engine of a batch: a local cluster or an external scheduler, and ``map_jobs``.

Worker/thread split: see :func:`default_workers` and the package docstring.
"""

from __future__ import annotations

import logging
import os
import re
import time
import uuid
import warnings
from collections.abc import Callable, Iterable

from ..errors import ClusterStartFailed, one_line
from .worker import _plugin_class

#: Seconds to wait for the first worker of an external cluster.
WORKER_WAIT_S = 60.0


def default_workers(cores: int | None = None) -> int:
    """Worker processes of the local cluster: half the cores, and 2 on a 2- or 3-core machine.

    Each has one Dask thread (one job at a time) and Dr.Jit's default pool; see the module
    docstring of :mod:`progressive.batch` and ``benchmarks/RESULTS.md`` for the measurement.
    """
    if cores is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:  # not Linux
            cores = os.cpu_count() or 1
    return max(1, min(cores, max(2, cores // 2)))


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ImportError(
            "batch runs on Dask need dask.distributed: pip install -e "
            '".[batch]" (or --workers 0 / workers=0: a plain loop in this '
            "process)"
        ) from None
    return distributed


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _check_engine_options(scheduler, workers, threads_per_worker) -> None:
    for name, value in (("workers", workers), ("threads_per_worker", threads_per_worker)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise TypeError(f"{name} must be an integer, got {value!r}")
    if workers is not None and workers < 0:
        raise ValueError(
            f"--workers must be at least 1 (or 0: a plain loop without Dask), got {workers}"
        )
    if threads_per_worker is not None and threads_per_worker < 1:
        raise ValueError(f"--threads-per-worker must be at least 1, got {threads_per_worker}")
    if scheduler is not None:
        if workers == 0:
            raise ValueError(
                "--workers 0 runs the jobs in this process; it cannot be used with --scheduler"
            )
        if workers is not None:
            raise ValueError(
                "--workers sets the size of the local cluster; with --scheduler "
                "the cluster's own workers run the jobs"
            )
        if threads_per_worker is not None:
            raise ValueError(
                "--threads-per-worker sets up the local cluster; with --scheduler "
                "the cluster's workers have their own"
            )
        if not isinstance(scheduler, str) or not re.fullmatch(
            r"(tcp|tls|inproc|ucx|ws|wss)://\S+", scheduler
        ):
            raise ValueError(f"bad scheduler address '{scheduler}': expected tcp://HOST:PORT")


#: Starts of the local cluster before giving up: a worker process that dies while the cluster
#: starts (killed, out of memory) fails the whole start, and a second start usually succeeds.
CLUSTER_STARTS = 2


def _start_local_cluster(distributed, dask, n_workers: int, threads_per_worker: int, log):
    """A LocalCluster of ``n_workers`` processes, started again if a start fails.

    A failed start has closed what it had started (distributed's SpecCluster does so); after
    :data:`CLUSTER_STARTS` of them this raises :class:`~progressive.errors.ClusterStartFailed`,
    one line.
    """
    attempt = 1
    while True:
        try:
            with (
                warnings.catch_warnings(),
                dask.config.set(
                    {
                        # Hand a job to a worker only when it has a free thread: jobs are long and
                        # unequal, so none should wait in a busy worker's queue.
                        "distributed.scheduler.worker-saturation": 1.0,
                        # A job whose worker dies is run again elsewhere (and resumes); after this
                        # many deaths it is reported as failed.
                        "distributed.scheduler.allowed-failures": 3,
                    }
                ),
            ):
                warnings.simplefilter("ignore", UserWarning)  # "port 8787 is already in use"
                return distributed.LocalCluster(
                    n_workers=n_workers,
                    threads_per_worker=threads_per_worker,
                    processes=True,
                    silence_logs=logging.CRITICAL,
                    dashboard_address="127.0.0.1:8787",
                )
        except (RuntimeError, OSError, TimeoutError) as exc:
            # Dask wraps the cause ("Nanny failed to start."): the innermost says what happened.
            reason = one_line(exc.__cause__ or exc)
            if attempt >= CLUSTER_STARTS:
                raise ClusterStartFailed(
                    f"the local Dask cluster did not start ({reason}; tried {attempt} times): "
                    f"check the machine's memory and process limits, use fewer --workers, or "
                    f"--workers 0 (a plain loop in this process)"
                ) from None
            if log is not None:
                log(f"warning: the local Dask cluster did not start ({reason}); starting it again")
            attempt += 1


class _Engine:
    """A Dask client on the local cluster it started, or on an existing scheduler."""

    def __init__(
        self,
        *,
        scheduler: str | None,
        workers: int | None,
        threads_per_worker: int | None,
        variant: str,
        log: Callable[[str], None] | None = None,
    ):
        distributed = _import_distributed()
        import dask

        self.cluster = None
        _check_engine_options(scheduler, workers, threads_per_worker)
        if scheduler is not None:
            try:
                self.client = distributed.Client(scheduler, timeout=10, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ConnectionError(
                    f"cannot reach the Dask scheduler at {scheduler}: {one_line(exc)}"
                ) from None
            try:
                self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except (TimeoutError, OSError):
                self.client.close()
                raise ConnectionError(
                    f"the Dask scheduler at {scheduler} has no workers "
                    f"(waited {WORKER_WAIT_S:g} s): start some with "
                    f"'dask worker {scheduler}'"
                ) from None
            self.address = scheduler
            self.threads_per_worker = None
        else:
            n = workers or default_workers()
            tpw = threads_per_worker or 1
            self.cluster = _start_local_cluster(distributed, dask, n, tpw, log)
            self.client = distributed.Client(self.cluster, set_as_default=False)
            self.address = self.cluster.scheduler_address
            self.threads_per_worker = tpw
        try:
            plugin = _plugin_class()(variant, ignore_sigint=self.cluster is not None)
            self.client.register_plugin(plugin, name="progressive-batch-setup")
            self.dashboard_link = self._dashboard()
            self.dashboard_has_bokeh = bool(
                self.dashboard_link and self.client.run_on_scheduler(_has_bokeh)
            )
        except BaseException:  # any failure, Ctrl-C included: close what started, then re-raise
            self.close()
            raise

    def _dashboard(self) -> str | None:
        try:
            if "dashboard" not in self.client.scheduler_info().get("services", {}):
                return None
            return self.client.dashboard_link
        except Exception:  # noqa: BLE001 (a nicety: whatever the scheduler answers, or how it
            # fails to, a batch runs without a dashboard link; Dask raises several types here)
            return None

    @property
    def n_workers(self) -> int:
        try:
            return len(self.client.nthreads())
        except Exception:  # noqa: BLE001 (for the summary only: a lost scheduler is 0 workers,
            # and the jobs' own results say what happened to them)
            return 0

    def worker_pids(self) -> dict:
        """Worker address -> process id."""
        try:
            return self.client.run(os.getpid)
        except Exception:  # noqa: BLE001 (for on_start's observer only: none known is {})
            return {}

    def close(self) -> None:
        # Closing runs in `finally` blocks, often after a failure or Ctrl-C: a client or cluster
        # that is already gone (a closed event loop, a dead scheduler: Dask raises several
        # types) must not replace the error that is on its way out.
        try:
            self.client.close()
        except Exception:  # noqa: BLE001 (see above)
            pass
        if self.cluster is not None:
            try:
                self.cluster.close()
            except Exception:  # noqa: BLE001 (see above)
                pass


# --------------------------------------------------------------------------------------------
# Any callable on the same engine (the benchmarks)
# --------------------------------------------------------------------------------------------


def map_jobs(
    func: Callable,
    items: Iterable,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    threads_per_worker: int | None = None,
    retries: int = 0,
    progress: bool = True,
    desc: str = "jobs",
    variant: str = "auto",
) -> list:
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
                    except Exception:  # the item's own failure, whatever it is: retried, then
                        if attempt == retries:  # raised as it was (as Dask's retries do)
                            raise
                if bar is not None:
                    bar.update(1)
            return out
        if not items:
            return []
        engine = _Engine(
            scheduler=scheduler,
            workers=workers,
            threads_per_worker=threads_per_worker,
            variant=variant,
        )
        try:
            tag = uuid.uuid4().hex[:12]
            futures = engine.client.map(
                func,
                items,
                retries=retries,
                pure=False,
                key=[f"progressive-map-{tag}-{i}" for i in range(len(items))],
            )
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
