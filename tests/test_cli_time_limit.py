"""The command's time limit before its first pass (issue 9): the start-up deadline.

What is timed here is only "already past" or "never": the deadline is tested with a start time
in the past (it must fire at once: the test joins its timer thread) and after a pass (it must
not fire), with the process exit caught; and the real command with a limit shorter than any
start-up. No test waits for an amount of time. How close the command ends
to its limit is measured in ``benchmarks/time_limit.py``, never asserted.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

from progressive.cli import render as cli_render
from progressive.result import ProgressEvent


@pytest.fixture
def exits(monkeypatch):
    """The deadline's process exit, caught: the codes it asked for, and an event per call."""
    calls, fired = [], threading.Event()

    def fake_exit(code):
        calls.append(code)
        fired.set()

    monkeypatch.setattr(cli_render.os, "_exit", fake_exit)
    return calls, fired


def _event(spp):
    return ProgressEvent(
        spp=spp,
        pass_index=1,
        estimated_error=None,
        threshold=0.1,
        max_spp=64,
        predicted_spp=64,
        elapsed_s=0.5,
        eta_s=None,
    )


def test_a_limit_already_past_ends_the_process_with_the_one_line(exits, capsys):
    calls, fired = exits
    deadline = cli_render._StartupDeadline(time.perf_counter() - 10.0, enabled=True)
    deadline.arm(2.0)
    deadline._timer.join()  # due at once: the handshake is the timer thread's end
    assert fired.is_set() and calls == [cli_render.EXIT_NOTHING_RENDERED]
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "progressive render: the time limit (2 s, counted from the command's start) "
        "ran out before the first pass; nothing written"
    ]


def test_a_finished_pass_disarms_it(exits):
    calls, _ = exits
    deadline = cli_render._StartupDeadline(time.perf_counter() + 3600.0, enabled=True)
    deadline.arm(1.0)
    seen = []
    deadline.hook(seen.append)(_event(2))
    assert [e.spp for e in seen] == [2]  # forwarded to the progress bar
    deadline._fire()  # as if the timer ran now: a pass exists, so nothing happens
    assert calls == []


def test_an_event_without_samples_does_not_disarm_it(exits):
    calls, _ = exits
    deadline = cli_render._StartupDeadline(time.perf_counter() + 3600.0, enabled=True)
    deadline.arm(1.0)
    deadline.hook(None)(_event(0))
    deadline._fire()
    assert calls == [cli_render.EXIT_NOTHING_RENDERED]
    deadline.cancel()


def test_disabled_or_without_a_limit_it_never_arms(exits):
    calls, fired = exits
    before = set(threading.enumerate())
    for enabled, limit_s in ((False, 2.0), (True, 0.0)):
        deadline = cli_render._StartupDeadline(time.perf_counter() - 10.0, enabled=enabled)
        deadline.arm(limit_s)
        assert deadline._timer is None
    # Not "nothing fired within a while": no timer thread exists that could ever fire (a
    # limit already past would have started one, due at once).
    assert set(threading.enumerate()) - before == set()
    assert not fired.is_set() and calls == []


def test_the_command_with_a_limit_shorter_than_its_start_up(tmp_path):
    out = tmp_path / "o.exr"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "progressive.cli",
            "render",
            "-o",
            str(out),
            "--time-limit",
            "0.01",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == cli_render.EXIT_NOTHING_RENDERED, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == [
        "progressive render: the time limit (0.01 s, counted from the command's "
        "start) ran out before the first pass; nothing written"
    ]
    assert not list(tmp_path.iterdir())
