"""Batch runs (``progressive batch``, ``progressive.batch``) with real parts.

Real Mitsuba renders of the small test scene, a real ``LocalCluster`` with 2 worker processes, a
real ``dask scheduler`` + ``dask worker`` on loopback used through ``--scheduler``, a worker
process SIGKILLed mid-job, a Ctrl-C (SIGINT) to the batch, reruns that skip finished jobs, a
broken scene among good ones, and bad job files (one line, exit code 2).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from metric_core import read_image
from progressive import batch, cli
from progressive.batch import worker

SCENE = Path(__file__).parent / "data" / "small.xml"
REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
CLI = [sys.executable, "-m", "progressive.cli", "batch"]
BROKEN_XML = '<scene version="3.0.0"><shape type="no_such_plugin"/></scene>\n'

distributed = pytest.importorskip("distributed", reason="needs the [batch] extra")


def write_jobs(folder: Path, text: str, name: str = "jobs.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


#: The viewing and stop of the presets before issue 11.
OLD_VIEWING = {"viewing": "life-size", "unit": "relative", "threshold": 0.15}


def tiny(folder: Path, **extra) -> dict:
    """A job group of the small scene: 2 seeds, max 16 spp."""
    return {
        "scenes": [str(SCENE)],
        "seeds": [0, 1],
        "max_spp": 16,
        "output": "out/{seed}.exr",
        **extra,
    }


def assert_valid_outputs(job: batch.Job, shape=(32, 48, 3)) -> dict:
    """The job's EXR reads back whole and finite; its JSON is the finished record."""
    image = read_image(job.output)
    assert image.shape == shape
    assert np.isfinite(image).all() and image.mean() > 0
    data = json.loads(job.json_path.read_text())
    assert data["settings_hash"] == job.settings_hash()
    assert data["stop_reason"] in batch.FINISHED_REASONS
    assert (data["height_px"], data["width_px"]) == shape[:2]
    leftovers = [p.name for p in Path(job.output).parent.iterdir() if ".tmp" in p.name]
    assert leftovers == [], leftovers
    return data


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- job lists: expansion and validation (no renders) --------------------------------------------


def test_import_needs_neither_dask_nor_mitsuba():
    code = (
        "import sys, progressive.batch, progressive.cli.batch; "
        "print(sorted(m for m in ('dask', 'distributed', 'mitsuba', 'drjit') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO
    ).stdout
    assert out.strip() == "[]"


def test_expansion_is_the_product_with_deterministic_outputs(tmp_path):
    (tmp_path / "scenes").mkdir()
    for name in ("a", "b"):
        (tmp_path / "scenes" / f"{name}.xml").write_text(SCENE.read_text())
    spec = {
        "scenes": ["scenes/*.xml"],
        "presets": ["draft", "preview"],
        "seeds": [0, 1, 2],
        "defines": {"width": ["48", "64"], "height": "32"},
        "max_spp": 16,
    }
    jobs = batch.expand_jobs(spec, base_dir=tmp_path)
    assert len(jobs) == 2 * 2 * 2 * 3
    assert jobs == batch.expand_jobs(spec, base_dir=tmp_path)  # same order, same paths
    first = jobs[0]
    assert first.name == "out/a/width-48_height-32/draft-seed0"
    assert first.output == str(tmp_path / "out/a/width-48_height-32/draft-seed0.exr")
    assert first.checkpoint_path.name == "draft-seed0.ckpt.npz"
    assert first.defines == (("width", "48"), ("height", "32"))
    assert dict(first.overrides) == {"max_spp": 16}
    assert len({j.output for j in jobs}) == len(jobs)


def test_thresholds_ranges_and_define_placeholders(tmp_path):
    spec = {
        "scene": str(SCENE),
        "thresholds": [0.1, 0.05],
        "seed": 3,
        "defines": {"max_depth": {"start": 2, "stop": 5}},
        "output": "frames/{scene}-d{max_depth}-t{threshold}-s{seed}.exr",
    }
    jobs = batch.expand_jobs(spec, base_dir=tmp_path)
    assert [Path(j.output).name for j in jobs[:2]] == [
        "small-d2-t0.1-s3.exr",
        "small-d2-t0.05-s3.exr",
    ]
    assert len(jobs) == 3 * 2
    assert {j.threshold for j in jobs} == {0.1, 0.05}
    assert all(j.preset == "preview" for j in jobs)
    # the default pattern names the threshold when there are thresholds
    auto = batch.expand_jobs({"scenes": [str(SCENE)], "thresholds": [0.2]}, base_dir=tmp_path)
    assert auto[0].name == "out/small/preview-t0.2-seed0"


def test_job_file_groups_inherit_top_level_keys(tmp_path):
    path = write_jobs(
        tmp_path,
        f"""
        scenes = ["{SCENE}"]
        max_spp = 16
        retries = 1
        output = "out/{{preset}}-{{seed}}.exr"
        [[job]]
        presets = ["draft"]
        seeds = [0, 1]
        [[job]]
        preset = "final"
        max_spp = 32
    """,
    )
    jobs, options = batch.load_job_file(path)
    assert options == {"variant": "auto", "retries": 1}
    assert [j.name for j in jobs] == ["out/draft-0", "out/draft-1", "out/final-0"]
    assert dict(jobs[2].overrides) == {"max_spp": 32}
    assert jobs[0].scene == str(SCENE.resolve())
    # the command line's flags replace a key in every group
    over, _ = batch.load_job_file(path, overrides={"seeds": [5]})
    assert [j.name for j in over] == ["out/draft-5", "out/final-5"]
    with pytest.raises(ValueError, match="two jobs write .*out/paper-5.exr"):
        batch.load_job_file(path, overrides={"seeds": [5], "presets": ["paper"]})


def test_example_job_file_parses():
    jobs = batch.load_jobs(REPO / "configs" / "jobs" / "example.toml")
    assert len(jobs) == 2 * 2 * 2 + 3
    assert all(Path(j.scene).is_file() for j in jobs)
    assert "jobs" not in __import__("progressive").preset_names()


def test_settings_hash_tracks_what_decides_the_image(tmp_path):
    job = batch.expand_jobs(tiny(tmp_path), base_dir=tmp_path)[0]
    same = batch.expand_jobs(
        {**tiny(tmp_path), "output": "elsewhere/{seed}.exr"}, base_dir=tmp_path
    )[0]
    assert job.settings_hash() == same.settings_hash()
    import dataclasses

    for change in (
        {"seed": 7},
        {"overrides": (("max_spp", 32),)},
        {"defines": (("width", "64"),)},
        {"preset": "draft"},
    ):
        assert dataclasses.replace(job, **change).settings_hash() != job.settings_hash()
    copy = tmp_path / "copy.xml"
    copy.write_text(SCENE.read_text().replace("0.6, 0.6, 0.6", "0.5, 0.5, 0.5"))
    assert dataclasses.replace(job, scene=str(copy)).settings_hash() != job.settings_hash()


BAD_JOB_FILES = {
    "unknown key": (
        'scenes = ["{scene}"]\nmax_sp = 16\n',
        "unknown key 'max_sp'; did you mean 'max_spp'?",
    ),
    "unknown key in a group": (
        '[[job]]\nscenes = ["{scene}"]\nseed = 1\nthreshhold = 0.1\n',
        "unknown key 'threshhold'; did you mean 'threshold'?",
    ),
    "missing scene": ('scenes = ["nope/missing.xml"]\n', "scene not found: nope/missing.xml"),
    "empty glob": ('scenes = ["nothing/*.xml"]\n', "scene glob 'nothing/*.xml' matches no file"),
    "no scenes": ("seeds = [1]\n", "no scenes"),
    "bad toml": ("scenes = [\n", "is not valid TOML"),
    "unknown preset": (
        'scenes = ["{scene}"]\npreset = "fianl"\n',
        "unknown preset 'fianl'; did you mean 'final'?",
    ),
    "bad placeholder": (
        'scenes = ["{scene}"]\noutput = "out/{{sede}}.exr"\n',
        "unknown placeholder '{{sede}}'; did you mean 'seed'?",
    ),
    "same output twice": (
        'scenes = ["{scene}"]\nseeds = [0, 1]\noutput = "out/x.exr"\n',
        "two jobs write",
    ),
    "bad type": ('scenes = ["{scene}"]\nseeds = ["one"]\n', "'seeds' must be int"),
}


@pytest.mark.parametrize("case", sorted(BAD_JOB_FILES))
def test_bad_job_file_is_one_line_and_exit_2(tmp_path, capsys, case):
    text, expected = BAD_JOB_FILES[case]
    path = write_jobs(tmp_path, text.format(scene=SCENE))
    assert cli.main(["batch", str(path), "-q"]) == 2
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("progressive batch: error: ")
    assert expected.replace("{{", "{").replace("}}", "}") in lines[0]
    assert "Traceback" not in captured.err and captured.out == ""


def test_bad_input_through_the_real_command(tmp_path):
    path = write_jobs(tmp_path, f'scenes = ["{SCENE}"]\nmax_sp = 16\n')
    for args in (
        [str(path)],
        [str(tmp_path / "missing.toml")],
        [str(SCENE), "--workers", "-1"],
        [str(SCENE), "--scheduler", "localhost:8786"],
        [],
    ):
        proc = subprocess.run(
            [*CLI, *args, "-q"], capture_output=True, text=True, timeout=60, cwd=tmp_path
        )
        assert proc.returncode == 2, (args, proc.stderr)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and "error:" in lines[0], (args, proc.stderr)


# --- rendering without Dask: the job itself, skip and resume ------------------------------------


def test_in_process_batch_writes_skips_and_resumes(tmp_path):
    # Life-size and the relative unit (the defaults before issue 11): the small scene must not
    # converge within 4 spp, or the higher cap below would have nothing to refine.
    jobs = batch.expand_jobs(
        tiny(
            tmp_path, max_spp=4, time_limit_s=60.0, schedule="fixed", model="model1", **OLD_VIEWING
        ),
        base_dir=tmp_path,
    )
    first = batch.run_batch(jobs, workers=0, progress=False)
    assert first.ok and first.engine == "in-process"
    assert [j.status for j in first.jobs] == ["done", "done"]
    records = [assert_valid_outputs(j) for j in jobs]
    assert records[0]["settings"]["time_limit_s"] == 60.0  # every Settings key reaches the render
    assert records[0]["settings"]["model"] == "model1"
    summary = json.loads(Path(first.summary_path).read_text())
    assert Path(first.summary_path) == tmp_path / "out" / "batch.json"
    assert [j["status"] for j in summary["jobs"]] == ["done", "done"]

    again = batch.run_batch(jobs, workers=0, progress=False)
    assert [j.status for j in again.jobs] == ["skipped", "skipped"]
    assert again.engine == "none"  # nothing left to render: no engine started
    assert [j.spp for j in again.jobs] == [r["spp"] for r in records]

    # A higher cap (or a stricter threshold) is another job: it resumes from the checkpoint.
    stricter = batch.expand_jobs(
        tiny(
            tmp_path, max_spp=16, time_limit_s=60.0, schedule="fixed", model="model1", **OLD_VIEWING
        ),
        base_dir=tmp_path,
    )
    third = batch.run_batch(stricter, workers=0, progress=False)
    assert [j.status for j in third.jobs] == ["done", "done"]
    for old, new in zip(first.jobs, third.jobs):
        assert new.resumed_from_spp == old.spp and new.spp > old.spp


def test_summary_table_has_a_row_per_job(tmp_path):
    jobs = batch.expand_jobs(tiny(tmp_path), base_dir=tmp_path)
    result = batch.BatchResult(
        jobs=(
            batch.JobResult(
                jobs[0].name,
                jobs[0].scene,
                jobs[0].output,
                "done",
                spp=16,
                stop_reason="max_spp",
                estimated_error=0.31,
                job_s=1.25,
                attempts=1,
            ),
            batch.JobResult(
                jobs[1].name,
                jobs[1].scene,
                jobs[1].output,
                "failed",
                error="could not load scene x",
                attempts=3,
            ),
        ),
        wall_s=2.0,
        engine="local",
        scheduler="tcp://127.0.0.1:1",
        n_workers=2,
        threads_per_worker=1,
        dashboard_link=None,
        summary_path=None,
    )
    from progressive.cli.batch import summary_table

    lines = summary_table(result).splitlines()
    assert lines[0].split() == [
        "job",
        "status",
        "spp",
        "stop",
        "est.",
        "error",
        "time",
        "s",
        "attempts",
    ]
    assert lines[2].split() == ["out/0", "done", "16", "max_spp", "0.3100", "1.2", "1"]
    assert lines[3].split()[:2] == ["out/1", "failed"]
    assert lines[-1] == "failed: out/1: could not load scene x"


def test_map_jobs_in_process():
    assert batch.map_jobs(abs, [-1, 2, -3], workers=0, progress=False) == [1, 2, 3]
    with pytest.raises(ValueError):
        batch.map_jobs(int, ["1", "x"], workers=0, progress=False)


def test_default_workers():
    assert [batch.default_workers(c) for c in (1, 2, 3, 4, 8, 16)] == [1, 2, 2, 2, 4, 8]


# --- Dask: a real LocalCluster ------------------------------------------------------------------


@pytest.mark.slow
def test_local_cluster_two_workers_broken_scene_and_rerun(tmp_path):
    (tmp_path / "broken.xml").write_text(BROKEN_XML)
    path = write_jobs(
        tmp_path,
        f"""
        max_spp = 16
        output = "out/{{scene}}-{{seed}}.exr"
        [[job]]
        scenes = ["{SCENE}"]
        seeds = [0, 1, 2, 3]
        [[job]]
        scene = "broken.xml"
    """,
    )
    events = []
    first = batch.run_batch(path, workers=2, retries=1, progress=False, on_event=events.append)
    assert first.engine == "local" and first.n_workers == 2
    assert first.scheduler.startswith("tcp://127.0.0.1:")
    by_name = {j.name: j for j in first.jobs}
    good = [j for j in first.jobs if j.name != "out/broken-0"]
    assert [j.status for j in good] == ["done"] * 4
    assert len({j.worker for j in good}) == 2  # both worker processes rendered
    broken = by_name["out/broken-0"]
    # A broken scene is bad input: another attempt would fail the same way, so none is made.
    assert broken.status == "failed" and broken.attempts == 1
    assert broken.error.startswith("could not load scene ") and "\n" not in broken.error
    assert "no_such_plugin" in broken.error and len(broken.errors) == 1
    assert not first.ok and first.failed == (broken,)
    jobs = batch.load_jobs(path)
    for job in jobs[:4]:
        assert_valid_outputs(job)
    assert not Path(broken.output).exists()
    summary = json.loads(Path(first.summary_path).read_text())
    assert summary["counts"] == {
        "done": 4,
        "skipped": 0,
        "failed": 1,
        "interrupted": 0,
        "cancelled": 0,
    }
    assert {j["name"]: j["error"] for j in summary["jobs"]}["out/broken-0"] == broken.error
    assert {e["job"] for e in events if e["op"] == "start"} == set(by_name)

    # Rerun: the finished jobs are skipped (their files untouched), the broken one fails again.
    mtimes = {j.output: os.stat(j.output).st_mtime_ns for j in jobs[:4]}
    second = batch.run_batch(path, workers=2, retries=0, progress=False)
    assert [j.status for j in second.jobs] == ["skipped"] * 4 + ["failed"]
    assert {j.output: os.stat(j.output).st_mtime_ns for j in jobs[:4]} == mtimes


@pytest.mark.slow
def test_worker_killed_mid_job_reruns_elsewhere_and_resumes(tmp_path):
    # Job 1 repeats job 0 (same seed and settings, another output): after the kill it must
    # resume from its checkpoint and still give job 0's image.
    spec = {
        "scenes": [str(SCENE)],
        "seeds": [1, 1, 2],
        "max_spp": 16,
        "threshold": 1e-6,
        "schedule": "fixed",
        "initial_spp": 1,
        "increment_spp": 1,
        "defines": {"width": "320", "height": "240"},
        "output": "out/{index}-{seed}.exr",
    }
    jobs = batch.expand_jobs(spec, base_dir=tmp_path)
    target = jobs[1]
    kill = {}

    def killer(pid):
        while not target.checkpoint_path.exists():  # it is mid-job: one pass saved
            time.sleep(0.002)
        kill["finished_before"] = target.json_path.exists()
        os.kill(pid, signal.SIGKILL)
        kill["pid"] = pid

    def on_event(event):
        if event["op"] == "start" and event["job"] == target.name and "started" not in kill:
            kill["started"] = event["pid"]
            threading.Thread(target=killer, args=(event["pid"],), daemon=True).start()

    result = batch.run_batch(jobs, workers=2, progress=False, on_event=on_event)
    assert kill.get("pid") == kill["started"] and kill["finished_before"] is False
    assert result.ok, [(j.name, j.status, j.error) for j in result.jobs]
    done = {j.name: j for j in result.jobs}
    assert done[target.name].starts == 2  # ran again after its worker died
    assert done[target.name].resumed_from_spp >= 1  # from the checkpoint of the killed run
    assert done[target.name].attempts == 1  # a death is not a failed attempt
    for job in jobs:
        data = assert_valid_outputs(job, shape=(240, 320, 3))
        assert data["spp"] == 16
    np.testing.assert_allclose(
        read_image(target.output), read_image(jobs[0].output), rtol=1e-5, atol=1e-6
    )


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_finished_outputs(tmp_path):
    # The first job never ends on its own (one sample a pass, towards a threshold no render
    # reaches), so once its first pass is saved it is running at the Ctrl-C, on a machine of
    # any speed; the others are short, and the Ctrl-C comes once one of them has finished too.
    path = write_jobs(
        tmp_path,
        f"""
        output = "out/{{seed}}.exr"
        defines = {{width = "480", height = "360"}}
        [[job]]
        scenes = ["{SCENE}"]
        seed = 9
        threshold = 1e-9
        schedule = "fixed"
        initial_spp = 1
        increment_spp = 1
        max_spp = 100000
        [[job]]
        scenes = ["{SCENE}"]
        seeds = [0, 1, 2, 3]
        threshold = 1e-6
        max_spp = 16
    """,
    )
    proc = subprocess.Popen(
        [*CLI, str(path), "--workers", "2", "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        out_dir = tmp_path / "out"
        while proc.poll() is None and not (
            (out_dir / "9.ckpt.npz").exists() and list(out_dir.glob("*.json"))
        ):
            time.sleep(0.02)  # polls for the files; nothing depends on how long they take
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert summary["interrupted"] is True
    statuses = {j["name"]: j["status"] for j in summary["jobs"]}
    assert statuses["out/9"] == "interrupted", statuses
    assert "done" in statuses.values(), statuses
    assert set(statuses.values()) <= {"done", "interrupted", "cancelled"}
    for job in batch.load_jobs(path):
        if statuses[job.name] == "done":
            assert_valid_outputs(job, shape=(360, 480, 3))
        elif job.json_path.exists():  # stopped after a pass: saved as interrupted
            assert json.loads(job.json_path.read_text())["stop_reason"] == "interrupted"
            assert read_image(job.output).shape == (360, 480, 3)
    assert "Traceback" not in err


# --- Dask: a real `dask scheduler` and `dask worker` on loopback ---------------------------------


@pytest.fixture
def dask_cluster():
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [
        subprocess.Popen(
            [
                str(BIN / "dask"),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--dashboard-address",
                "127.0.0.1:0",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.time() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if time.time() > deadline or procs[0].poll() is not None:
                    raise RuntimeError("dask scheduler did not start") from None
                time.sleep(0.1)
        procs.append(
            subprocess.Popen(
                [
                    str(BIN / "dask"),
                    "worker",
                    address,
                    "--host",
                    "127.0.0.1",
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                ],
                cwd=REPO,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_scheduler_address_with_dask_cli_processes(tmp_path, dask_cluster):
    (tmp_path / "broken.xml").write_text(BROKEN_XML)
    path = write_jobs(
        tmp_path,
        f"""
        max_spp = 16
        output = "out/{{scene}}-{{seed}}.exr"
        [[job]]
        scenes = ["{SCENE}"]
        seeds = [0, 1]
        [[job]]
        scene = "broken.xml"
    """,
    )
    proc = subprocess.run(
        [*CLI, str(path), "--scheduler", dask_cluster, "--retries", "0", "-q"],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=tmp_path,
    )
    assert proc.returncode == 1, proc.stderr  # one job failed, the others finished
    dashboard = [ln for ln in proc.stderr.splitlines() if "Dask dashboard: http://127.0.0.1:" in ln]
    assert len(dashboard) == 1, proc.stderr
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert summary["engine"] == "scheduler" and summary["scheduler"] == dask_cluster
    assert [j["status"] for j in summary["jobs"]] == ["done", "done", "failed"]
    jobs = batch.load_jobs(path)
    for job in jobs[:2]:
        assert_valid_outputs(job)
    rows = proc.stdout.splitlines()
    # The table shows each job's spp (at the default 60-ppd display the small scene converges
    # before the 16-spp cap, so the number is the job's own, not the cap).
    assert rows[2].split()[:3] == ["out/small-0", "done", str(summary["jobs"][0]["spp"])]
    assert 0 < summary["jobs"][0]["spp"] <= 16
    assert rows[-1].startswith("failed: out/broken-0: could not load scene")

    # The same cluster runs any picklable callable (the benchmarks' way in); workers are set up.
    variants = batch.map_jobs(
        worker._setup_process, ["auto", "auto"], scheduler=dask_cluster, progress=False
    )
    assert variants[0] == variants[1] and variants[0].endswith("_rgb")
    with pytest.raises(ValueError):
        batch.map_jobs(int, ["x"], scheduler=dask_cluster, progress=False)
