"""The equal-halves study (``benchmarks.equal_halves``): every pass rendered as two parts with
seeds of their own, the halves kept within a sample of each other whatever the schedule, their
difference scaled to the frame's error, and its unit running the real stop. The judged trace is a
benchmark."""

from __future__ import annotations

import math

import numpy as np
import pytest

import progressive
from benchmarks import equal_halves as eh
from benchmarks import stop_trace
from tests.fake_renderer import FakeRenderer


class _Spy:
    """A renderer whose pass is its spp in every pixel, recording the seeds it was given."""

    width, height, channels = 4, 3, 3

    def __init__(self):
        self.seeds = []

    def render_pass(self, spp, seed):
        self.seeds.append(seed)
        w = np.full((3, 4, 3), float(spp) * (1 + (seed % 5)), np.float64)
        return progressive.PassSums(w, np.full((3, 4), float(spp)))


def test_each_pass_is_two_parts_with_their_own_seeds_and_the_halves_stay_equal():
    spy = _Spy()
    r = eh.HalvesRenderer(spy)
    total = 0
    for k, seed in zip((1, 1, 2, 4, 8, 3, 5, 16, 7), range(100, 109)):
        before = len(spy.seeds)
        out = r.render_pass(k, seed)
        total += k
        parts = len(spy.seeds) - before
        assert parts == (1 if k < 2 else 2)
        assert len(set(spy.seeds[before:])) == parts and spy.seeds[before] == seed
        assert out.weight[0, 0] == k  # the pass the loop gets is both parts
        assert sum(r.spp) == total and abs(r.spp[0] - r.spp[1]) <= 1
    assert r.halves[0].total.weight[0, 0] == r.spp[0]


def test_the_halves_difference_is_scaled_to_the_frames_error():
    r = eh.HalvesRenderer(_Spy())
    r.reset()
    r._add(0, progressive.PassSums(np.full((3, 4, 3), 6.0), np.full((3, 4), 3.0)), 3)
    r._add(1, progressive.PassSums(np.full((3, 4, 3), 1.0), np.full((3, 4), 1.0)), 1)
    d = r.difference(4)
    assert d == pytest.approx(np.full((3, 4, 3), (2.0 - 1.0) * math.sqrt(3) / 4))
    assert r.difference(5) is None  # the halves are not that frame


def test_its_unit_reads_gaussian_noise_as_the_shipped_one_does():
    """A render to ``final`` on a fake renderer of Gaussian noise, through the two-part passes:
    the halves' estimate and the shipped one stop within a pass of each other and read the same
    JOD within 0.15 (equal halves and the frame before against its pass have the same noise)."""
    clean = np.full((32, 48, 3), 0.3)

    def render(unit):
        renderer = eh.HalvesRenderer(FakeRenderer(clean, sigma=0.2))
        return progressive.render_renderer(
            renderer, preset="final", seed=0, overrides={"unit": unit}
        )

    with stop_trace.registered([eh.HalvesJod()]):
        mine = render(eh.HalvesJod.name)
    shipped = render("jod")
    assert mine.settings.unit == eh.HalvesJod.name and mine.stop_reason == "converged"
    assert mine.estimated_jod == pytest.approx(shipped.estimated_jod, abs=0.15)
    assert 0.5 <= mine.spp / shipped.spp <= 2.0
