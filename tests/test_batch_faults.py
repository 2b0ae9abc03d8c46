"""A batch under real faults: a Dask worker killed, then Ctrl-C; a worker killed as the cluster starts.

Real parts only: a real ``LocalCluster`` of two worker processes, a real SIGKILL to a worker
process, a real SIGINT to this process through the command's own signal guard, and the real
command as a subprocess. Nothing waits for a time to pass: the order of events is what the
tests arrange and check (the kill comes after a job has started; the Ctrl-C after the kill; a
job "started after the Ctrl-C" is one whose worker-side start time is later than the moment the
batch said it was stopping, which it says once every worker, present or future, has the stop).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from progressive import batch
from progressive.interrupts import InterruptGuard

pytest.importorskip("distributed", reason="needs the [batch] extra")
psutil = pytest.importorskip("psutil", reason="comes with dask.distributed")

SCENE = Path(__file__).parent / "data" / "small.xml"
REPO = Path(__file__).resolve().parent.parent

#: Jobs that never end on their own (a pass of one sample at a time, up to 100000 spp, towards
#: a threshold no render reaches): only the Ctrl-C ends them.
ENDLESS = {
    "scenes": [str(SCENE)],
    "max_spp": 100000,
    "threshold": 1e-9,
    "schedule": "fixed",
    "initial_spp": 1,
    "increment_spp": 1,
    "output": "out/{seed}.exr",
}


@pytest.mark.slow
def test_ctrl_c_after_a_worker_died_starts_no_job(tmp_path):
    jobs = batch.expand_jobs({**ENDLESS, "seeds": list(range(12))}, base_dir=tmp_path)
    starts: list[dict] = []
    stopping: list[float] = []
    killed: dict = {}

    def kill_then_ctrl_c(pid: int) -> None:
        os.kill(pid, signal.SIGKILL)  # a worker dies mid-job; its nanny starts another
        killed["pid"] = pid
        os.kill(os.getpid(), signal.SIGINT)  # and the user presses Ctrl-C

    def on_event(event):  # Dask's event thread: nothing here may block
        if event["op"] != "start":
            return
        starts.append(event)
        if not killed.get("armed"):
            killed["armed"] = True
            threading.Thread(target=kill_then_ctrl_c, args=(event["pid"],), daemon=True).start()

    def log(text):
        if text.startswith("stopping:"):
            stopping.append(time.time())

    guard = InterruptGuard(signals=(signal.SIGINT,)).install()
    try:
        result = batch.run_batch(
            jobs,
            workers=2,
            progress=False,
            on_event=on_event,
            log=log,
            stop_event=guard.stop_event,
            abandon_event=guard.abandon_event,
        )
    finally:
        guard.uninstall()

    assert "pid" in killed and result.interrupted and len(stopping) == 1
    late = [e["job"] for e in starts if e["t"] > stopping[0]]
    assert late == [], f"{len(late)} jobs started after the batch said it was stopping"
    statuses = {j.name: j.status for j in result.jobs}
    assert set(statuses.values()) <= {"interrupted", "cancelled"}, statuses
    for job, record in zip(jobs, result.jobs):
        # A job reached only after the stop never says it started (the killed worker's job
        # started once, before: it is cancelled where it would have run again).
        assert record.starts == sum(e["job"] == job.name for e in starts)
        if record.status == "cancelled":
            assert not Path(job.output).exists()
        elif record.spp:  # it was running at the Ctrl-C: it stopped after its pass, saved
            assert json.loads(job.json_path.read_text())["stop_reason"] == "interrupted"
        else:  # it was still in its first pass: nothing to save
            assert not job.json_path.exists()
    assert list(statuses.values()).count("cancelled") >= len(jobs) - 3
    summary = json.loads(Path(result.summary_path).read_text())
    assert summary["interrupted"] is True


def _kill_first_worker_process(parent: psutil.Process, proc: subprocess.Popen) -> int | None:
    """SIGKILL the first worker process the command spawns (as soon as it exists, long before
    it can register with the scheduler); its pid, or None if the command ended first."""
    while proc.poll() is None:
        for child in parent.children(recursive=True):
            try:
                if "spawn_main" in " ".join(child.cmdline()):
                    child.kill()
                    return child.pid
            except psutil.Error:  # gone, or not yet readable: look again
                pass
        time.sleep(0.001)  # a poll, not a wait for anything: the spawn takes far longer
    return None


@pytest.mark.slow
def test_a_worker_killed_while_the_local_cluster_starts(tmp_path):
    # It ended in 55 lines and "RuntimeError: Nanny failed to start." with exit code 1.
    cmd = [
        sys.executable,
        "-m",
        "progressive.cli",
        "batch",
        str(SCENE),
        "--seed",
        "0",
        "--seed",
        "1",
        "--max-spp",
        "4",
        "--workers",
        "2",
        "-q",
        "-o",
        f"{tmp_path}/out/{{seed}}.exr",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO
    )
    try:
        killed = _kill_first_worker_process(psutil.Process(proc.pid), proc)
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert killed is not None
    assert "Traceback" not in stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    # Every line is the command's own: a note that the cluster is started again, the dashboard,
    # the summary; or, if the second start failed too, the one error line.
    assert all(ln.startswith("progressive batch: ") for ln in lines), stderr
    if proc.returncode == 0:
        summary = json.loads((tmp_path / "out" / "batch.json").read_text())
        assert [j["status"] for j in summary["jobs"]] == ["done", "done"]
    else:
        assert proc.returncode == 1 and len(lines) == 1 and "did not start" in lines[0], stderr
