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
from progressive import interrupts
from progressive import loop
from progressive.settings import Settings

SCENE = Path(__file__).parent / "data" / "small.xml"
REPO = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "progressive.cli"]


def _settings(**kw):
    base = dict(unit="relative", model="fft", threshold=1e-9, min_spp=1, max_spp=4096,
                initial_spp=2,
                luminance_scale=1.0, fov_deg=40.0)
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
    return subprocess.Popen([*CLI, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.0, 0.5, 1.5])
def test_a_ctrl_c_at_any_moment_exits_130_without_a_traceback(tmp_path, delay_s):
    out = tmp_path / "i.exr"
    proc = _start(["render", SCENE, "-o", out, "--threshold", "1e-6", "--max-spp", "1000000",
                   "--schedule", "fixed", "-q"])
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


def _checkpoint_spp(path: Path) -> float:
    try:
        with np.load(path) as ckpt:
            return float(ckpt["weight"].mean())  # box filter: the samples per pixel so far
    except (OSError, KeyError, ValueError):
        return 0.0  # renamed over, or not yet whole: read the next one


def _double_ctrl_c_once(proc, folder: Path, pattern: str, *, min_spp: float = 0.0) -> None:
    """Two SIGINTs 0.2 s apart, once a checkpoint shows that passes are running.

    With ``min_spp``, once a checkpoint holds that many samples per pixel: the pass that has
    just begun is then as large (doubling), long enough on any machine, busy or idle, for the
    second SIGINT to find it running.
    """
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        found = list(folder.glob(pattern))
        if found and max(_checkpoint_spp(p) for p in found) >= min_spp:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)


@pytest.mark.slow
def test_a_second_ctrl_c_saves_the_passes_before_it(tmp_path):
    out = tmp_path / "i.exr"
    proc = _start(["render", SCENE, "-o", out, "--threshold", "1e-6", "--max-spp", "1000000",
                   "--checkpoint", "-q"])
    _double_ctrl_c_once(proc, out.parent, "i.ckpt.npz")
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["stop_reason"] == "interrupted" and meta["spp"] >= 2


@pytest.mark.slow
def test_batch_double_ctrl_c_writes_the_summary(tmp_path):
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f'scenes = ["{SCENE}"]\nseeds = [0, 1, 2]\nthreshold = 1e-6\n'
                    f'max_spp = 1000000\noutput = "{tmp_path}/out/{{seed}}.exr"\n')
    proc = _start(["batch", jobs, "--workers", "0", "-q"])
    _double_ctrl_c_once(proc, tmp_path / "out", "*.ckpt.npz")
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "nothing was rendered" not in stderr
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert summary["interrupted"] is True
    assert [j["status"] for j in summary["jobs"]][0] == "interrupted"


SCALAR_SCRIPT = r"""
import os, signal, sys, threading
import progressive.mitsuba as pm
pm.select_variant("scalar_rgb")
signal.signal(signal.SIGINT, lambda s, f: None)  # record nothing, raise nothing
r = pm.MitsubaRenderer(pm.default_scene_dict(48))
threading.Timer(0.4, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    sums = r.render_pass(4096, 1)
    print("kept", sums.weight.mean())
except KeyboardInterrupt:
    print("abandoned")
print("next", r.render_pass(2, 2).weight.mean())
"""


@pytest.mark.slow
def test_a_scalar_pass_cut_short_by_mitsuba_is_never_kept():
    # Mitsuba's own SIGINT handler winds a scalar render down and returns part of the film.
    done = subprocess.run([sys.executable, "-c", SCALAR_SCRIPT], capture_output=True, text=True,
                          cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr
    # (Mitsuba's own warning may share the line: it ends in a colour code, not a newline.)
    lines = [ln.split("\x1b[0m")[-1] for ln in done.stdout.splitlines()]
    lines = [ln for ln in lines if ln.startswith(("kept", "abandoned", "next"))]
    assert lines == ["abandoned", "next 2.0"], done.stdout


@pytest.mark.slow
def test_batch_on_a_local_cluster_double_ctrl_c_writes_the_summary(tmp_path):
    args = ["batch", SCENE, "-D", "width=240", "-D", "height=180", "--max-spp", "100000",
            "--threshold", "1e-6", "--workers", "2", "-q",
            "--output", f"{tmp_path}/out/{{seed}}.exr"]
    for seed in range(4):
        args += ["--seed", str(seed)]
    proc = _start(args)
    try:
        _double_ctrl_c_once(proc, tmp_path / "out", "*.ckpt.npz", min_spp=1024)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "nothing was rendered" not in stderr
    assert "abandoning the running passes" in stderr
    summary = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert summary["interrupted"] is True
    assert set(j["status"] for j in summary["jobs"]) <= {"interrupted", "cancelled"}
