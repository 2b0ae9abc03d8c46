"""Ctrl-C and SIGTERM wherever they land: in the loop (fake renderer), the CLI and a batch.

The first signal stops after the running pass, a second abandons it; the passes before come back
as ``stop_reason = "interrupted"``, never as a traceback, and an acknowledged signal exits 130.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fake_renderer import FakeRenderer

from progressive import interrupts, loop
from progressive.settings import Settings

SCENE = Path(__file__).parent / "data" / "small.xml"
REPO = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "progressive.cli"]


@pytest.fixture(autouse=True)
def _sigint_default():
    """Start from Python's own SIGINT handler. A test run started in the background inherits
    SIGINT ignored (the shell's convention for background jobs, which the guard respects: an
    ignored signal stays ignored); these tests send themselves SIGINT, so they set it."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def _settings(**kw):
    base = dict(
        unit="relative",
        model="fft",
        threshold=1e-9,
        min_spp=1,
        max_spp=4096,
        initial_spp=2,
        luminance_scale=1.0,
        fov_deg=40.0,
    )
    base.update(kw)
    return Settings(**base)


class SignallingRenderer(FakeRenderer):
    """Sends itself ``signals`` SIGINTs inside the renderer call of pass ``at_pass`` (0-based)."""

    def __init__(self, *, at_pass: int, signals: int):
        super().__init__(np.full((32, 32, 3), 0.5), sigma=0.1)
        self.at_pass, self.signals = at_pass, signals

    def render_pass(self, spp, seed):
        sums = super().render_pass(spp, seed)
        if len(self.calls) - 1 == self.at_pass:
            for _ in range(self.signals):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)  # the handler runs between bytecodes, in this thread
        return sums


def test_ctrl_c_outside_the_renderer_returns_an_interrupted_result():
    def on_pass(record, image, elapsed_s):
        if record.spp_total >= 8:
            os.kill(os.getpid(), signal.SIGINT)  # lands in the loop's own code, not a render
            time.sleep(0.01)

    fake = FakeRenderer(np.full((32, 32, 3), 0.5), sigma=0.1)
    result = loop.run(fake, _settings(max_spp=1024), on_pass=on_pass)
    assert result.stop_reason == "interrupted" and result.spp == 8
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_first_ctrl_c_in_a_pass_keeps_that_pass():
    fake = SignallingRenderer(at_pass=2, signals=1)
    result = loop.run(fake, _settings(max_spp=1024))
    assert result.stop_reason == "interrupted"
    assert [p.pass_spp for p in result.passes] == [2, 2, 4]


def test_second_ctrl_c_in_a_pass_abandons_only_that_pass():
    fake = SignallingRenderer(at_pass=2, signals=2)
    result = loop.run(fake, _settings(max_spp=1024))
    assert result.stop_reason == "interrupted"
    assert [p.pass_spp for p in result.passes] == [2, 2]
    assert result.spp == 4


def test_a_callers_own_handler_is_left_alone():
    seen = []
    previous = signal.signal(signal.SIGINT, lambda s, f: seen.append(s))
    try:
        fake = SignallingRenderer(at_pass=1, signals=1)
        result = loop.run(fake, _settings(max_spp=16))
        assert seen == [signal.SIGINT]
        assert result.stop_reason == "max_spp"  # the caller's handler decided: carry on
    finally:
        signal.signal(signal.SIGINT, previous)


def test_guard_phases():
    with pytest.raises(ValueError, match="unknown phase 'later'"):
        with interrupts.InterruptGuard(), interrupts.phase("later"):
            pass
    with interrupts.InterruptGuard() as g:
        with interrupts.phase("saving"):
            for _ in range(3):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)
        assert g.count == 3 and g.stop_event.is_set() and not g.abandon_event.is_set()
        with pytest.raises(KeyboardInterrupt):  # a second signal before the loop: give up
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# ----------------------------------------------------------------------- the CLI, for real


def _start(args, **kw):
    return subprocess.Popen(
        [*CLI, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        **kw,
    )


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.0, 0.5, 1.5])
def test_a_ctrl_c_at_any_moment_exits_130_without_a_traceback(tmp_path, delay_s):
    out = tmp_path / "i.exr"
    proc = _start(
        [
            "render",
            SCENE,
            "-o",
            out,
            "--threshold",
            "1e-6",
            "--max-spp",
            "1000000",
            "--schedule",
            "fixed",
            "-q",
        ]
    )
    # Before the interpreter runs our first line nothing can be caught; NumPy being mapped
    # means the command's guard is in place and its heavy imports are under way.
    maps = Path(f"/proc/{proc.pid}/maps")
    deadline = time.time() + 60
    while proc.poll() is None and time.time() < deadline:
        try:
            if "numpy" in maps.read_text():
                break
        except OSError:
            pass
        time.sleep(0.005)
    time.sleep(delay_s)  # imports, variant choice, scene load or the first passes
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert stdout == ""  # Mitsuba's "Received interrupt signal" goes to stderr, if anywhere
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "interrupted" in lines[-1] or "interrupted" in stderr, stderr


#: Settings whose second pass no machine finishes before the test's two Ctrl-Cs: a first pass
#: of 2 spp, then passes of 2**31 spp (6.6e12 samples at 48 x 32; hours even on a GPU), cut
#: into renderer calls of 2**24 samples, each a point where a second Ctrl-C abandons the pass.
ENDLESS_SECOND_PASS = {
    "schedule": "fixed",
    "initial_spp": 2,
    "increment_spp": 2**31,
    "max_spp": 2**32 - 1,
    "min_spp": 1,
    "threshold": 1e-9,
}


def _toml(values: dict) -> str:
    return "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())


def _interrupted_twice(args, folder: Path, pattern: str, acknowledgement: str):
    """Run the command; Ctrl-C once a checkpoint shows the first pass saved (the endless second
    one running), then again once the command has said, on stderr, that it heard the first: a
    handshake, so the second always lands inside the second pass, on a machine of any speed.
    Returns the exit code and the whole of stderr."""
    proc = _start(args)
    heard = []
    try:
        while proc.poll() is None and not list(folder.glob(pattern)):
            time.sleep(0.02)  # polls for the file; nothing here depends on how long it takes
        proc.send_signal(signal.SIGINT)
        for line in proc.stderr:  # blocks until the command speaks (or ends)
            heard.append(line)
            if acknowledgement in line:
                break
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, "".join(heard) + rest


def _endless_jobs(folder: Path, seeds) -> Path:
    jobs = folder / "jobs.toml"
    jobs.write_text(
        f'scenes = ["{SCENE}"]\nseeds = {list(seeds)}\n'
        + _toml(ENDLESS_SECOND_PASS)
        + f'output = "{folder}/out/{{seed}}.exr"\n'
    )
    return jobs


@pytest.mark.slow
def test_a_second_ctrl_c_saves_the_passes_before_it(tmp_path):
    out = tmp_path / "i.exr"
    config = tmp_path / "endless.toml"
    config.write_text(_toml(ENDLESS_SECOND_PASS))
    code, stderr = _interrupted_twice(
        ["render", SCENE, "-o", out, "--config", config, "--checkpoint", "-q"],
        tmp_path,
        "i.ckpt.npz",
        "press Ctrl-C again to abandon the pass",
    )
    assert code == 130, stderr
    assert "Traceback" not in stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    # The second pass was abandoned: what is saved is the first one, whole.
    assert meta["stop_reason"] == "interrupted" and meta["spp"] == 2
    assert [p["pass_spp"] for p in meta["passes"]] == [2]


@pytest.mark.slow
def test_batch_double_ctrl_c_writes_the_summary(tmp_path):
    code, stderr = _interrupted_twice(
        ["batch", _endless_jobs(tmp_path, range(3)), "--workers", "0", "-q"],
        tmp_path / "out",
        "*.ckpt.npz",
        "Ctrl-C again abandons the pass",
    )
    assert code == 130, stderr
    assert "Traceback" not in stderr and "nothing was rendered" not in stderr
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert summary["interrupted"] is True
    assert [j["status"] for j in summary["jobs"]] == ["interrupted", "cancelled", "cancelled"]
    assert summary["jobs"][0]["spp"] == 2


SCALAR_SCRIPT = r"""
import os, signal, threading
import progressive.mitsuba as pm
pm.select_variant("scalar_rgb")
import mitsuba as mi
signal.signal(signal.SIGINT, lambda s, f: None)  # record nothing, raise nothing
MAIN = threading.main_thread().ident

class Tripwire(mi.SamplingIntegrator):
    # A path tracer whose first sample sends SIGINT to the thread running the render, while
    # the render (and Mitsuba's own SIGINT handler) runs, on a machine of any speed.
    def __init__(self, props):
        super().__init__(props)
        self.inner = mi.load_dict({"type": "path", "max_depth": 3})
        self.tripped = 0

    def sample(self, scene, sampler, ray, medium=None, active=True):
        if not self.tripped:
            self.tripped = 1
            signal.pthread_kill(MAIN, signal.SIGINT)
        return self.inner.sample(scene, sampler, ray, medium, active)

    def aov_names(self):
        return []

mi.register_integrator("tripwire", lambda props: Tripwire(props))
scene = pm.default_scene_dict(48)
scene["integrator"] = {"type": "tripwire"}
r = pm.MitsubaRenderer(scene)
try:
    sums = r.render_pass(64, 1)
    print("kept", sums.weight.mean())
except KeyboardInterrupt:
    print("abandoned")
print("signalled", r.integrator.tripped)
print("next", r.render_pass(2, 2).weight.mean())
"""


@pytest.mark.slow
def test_a_scalar_pass_cut_short_by_mitsuba_is_never_kept():
    # Mitsuba's own SIGINT handler winds a scalar render down and returns part of the film.
    done = subprocess.run(
        [sys.executable, "-c", SCALAR_SCRIPT], capture_output=True, text=True, cwd=REPO, timeout=300
    )
    assert done.returncode == 0, done.stderr
    # (Mitsuba's own warning may share the line: it ends in a colour code, not a newline.)
    lines = [ln.split("\x1b[0m")[-1] for ln in done.stdout.splitlines()]
    lines = [ln for ln in lines if ln.startswith(("kept", "abandoned", "signalled", "next"))]
    assert lines == ["abandoned", "signalled 1", "next 2.0"], done.stdout


@pytest.mark.slow
def test_batch_on_a_local_cluster_double_ctrl_c_writes_the_summary(tmp_path):
    # The batch says it is stopping once every worker has the stop.
    code, stderr = _interrupted_twice(
        ["batch", _endless_jobs(tmp_path, range(4)), "--workers", "2", "-q"],
        tmp_path / "out",
        "*.ckpt.npz",
        "stopping: running jobs finish",
    )
    assert code == 130, stderr
    assert "Traceback" not in stderr and "nothing was rendered" not in stderr
    assert "abandoning the running passes" in stderr
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert summary["interrupted"] is True
    assert set(j["status"] for j in summary["jobs"]) <= {"interrupted", "cancelled"}
