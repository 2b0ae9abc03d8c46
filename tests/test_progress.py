"""What a user sees while a render runs: a steady total, no ``inf``, one final line."""

from __future__ import annotations

import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
from fake_renderer import FakeRenderer

from progressive import loop
from progressive.progress import LINE_INTERVAL_S, ProgressBar
from progressive.result import ProgressEvent
from progressive.settings import Settings

SCENE = Path(__file__).parent / "data" / "small.xml"


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class TTY(io.StringIO):
    def isatty(self):
        return True


def _events(predictions, errors, max_spp=4096):
    spp = 0
    for i, (pred, err) in enumerate(zip(predictions, errors)):
        spp = 2 if spp == 0 else spp * 2
        yield ProgressEvent(spp, i + 1, err, 0.15, max_spp, pred, 0.1 * i, None)
    yield ProgressEvent(
        spp,
        len(errors),
        errors[-1],
        0.15,
        max_spp,
        spp,
        1.0,
        0.0,
        done=True,
        stop_reason="converged",
    )


# Predictions as they come from a noisy estimate: they jump by 2-4x between passes.
PREDICTIONS = [4096, 278, 328, 161, 640, 150, 300, 256]
ERRORS = [None, math.inf, 1.2, 0.5, 0.4, 0.21, 0.2, 0.15]


def test_plain_lines_when_not_a_terminal_and_one_final_line():
    out, clock = io.StringIO(), FakeClock()
    bar = ProgressBar(stream=out, clock=clock)
    for event in _events(PREDICTIONS, ERRORS):
        clock.now += 1.0
        bar(event)
    lines = out.getvalue().splitlines()
    # A line at the first pass, then one per LINE_INTERVAL_S, and the final one exactly once.
    assert len(lines) == 1 + (len(PREDICTIONS) - 1) // int(LINE_INTERVAL_S) + 1
    assert sum("converged" in ln for ln in lines) == 1 and "converged" in lines[-1]
    assert "\r" not in out.getvalue() and "inf" not in out.getvalue()


def test_the_total_is_steady():
    out = TTY()
    bar = ProgressBar(stream=out)
    totals = []
    for event in _events(PREDICTIONS, ERRORS):
        bar(event)
        if not event.done:
            totals.append(bar._bar.total)
    # Raw predictions jump up to 4x from one pass to the next; once the first estimate has
    # replaced the cap, the shown total moves less.
    first = next(i for i, e in enumerate(ERRORS) if e is not None and math.isfinite(e))
    assert totals[:first] == [4096] * first and totals[first] == PREDICTIONS[first]
    totals = totals[first:]
    steps = [max(a, b) / min(a, b) for a, b in zip(totals, totals[1:])]
    raw = [max(a, b) / min(a, b) for a, b in zip(PREDICTIONS[2:], PREDICTIONS[3:])]
    assert max(steps) < 2.0 < max(raw), (totals, steps)
    text = out.getvalue()
    assert "inf" not in text and "noise" in text
    assert text.count("converged") == 1  # the final state is drawn once


def test_a_render_with_stderr_in_a_file_writes_a_few_plain_lines(tmp_path):
    log = tmp_path / "log.txt"
    with open(log, "w") as err:
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "progressive.cli",
                "render",
                str(SCENE),
                "-o",
                str(tmp_path / "o.exr"),
                "--max-spp",
                "64",
                "--threshold",
                "0.01",
            ],  # strict: it runs to the cap
            stderr=err,
            stdout=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    assert done.returncode == 0
    text = log.read_text()
    assert "\r" not in text and "inf" not in text
    assert sum(ln.startswith("render: ") for ln in text.splitlines()) <= 3
    assert "render: 64/64 spp" in text


def test_progress_callback_events_have_no_jumps_past_the_cap():
    seen = []
    fake = FakeRenderer(np.full((32, 32, 3), 0.5), sigma=0.2)
    loop.run(
        fake,
        Settings(model="fft", threshold=0.01, max_spp=512, luminance_scale=1.0, fov_deg=40.0),
        progress=seen.append,
    )
    assert all(e.predicted_spp <= 512 for e in seen) and seen[-1].done
