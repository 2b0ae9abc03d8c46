"""The time limit under a machine that slows down: the deadline is checked between short calls.

No real time here: the fake renderer advances a fake clock, so these tests cannot fail because
the machine is busy. The real thing under real load is measured in ``benchmarks.time_limit``.
"""

from __future__ import annotations

import numpy as np
import pytest

from fake_renderer import FakeClock, FakeRenderer
from progressive import loop
from progressive.settings import Settings


def _settings(**kw):
    base = dict(model="fft", threshold=1e-9, min_spp=1, max_spp=1 << 20, initial_spp=2,
                luminance_scale=1.0, fov_deg=40.0)
    base.update(kw)
    return Settings(**base)


class LoadedRenderer(FakeRenderer):
    """Each call costs ``seconds_per_spp`` per spp, times ``slowdown`` from call ``at_call`` on."""

    def __init__(self, clock, *, seconds_per_spp, slowdown, at_call):
        super().__init__(np.full((16, 16, 3), 0.5), sigma=0.1, clock=None)
        self.fake_clock, self.base_s = clock, seconds_per_spp
        self.slowdown, self.at_call = slowdown, at_call

    def render_pass(self, spp, seed):
        factor = self.slowdown if len(self.calls) >= self.at_call else 1.0
        self.fake_clock.advance(spp * self.base_s * factor)
        return super().render_pass(spp, seed)


@pytest.mark.parametrize("limit_s", [1.0, 2.0, 10.0])
@pytest.mark.parametrize("slowdown, at_call", [(1.0, 0), (3.0, 6), (3.0, 9), (6.0, 7)])
def test_time_limit_holds_when_the_machine_slows_down(limit_s, slowdown, at_call):
    clock = FakeClock()
    fake = LoadedRenderer(clock, seconds_per_spp=1e-3, slowdown=slowdown, at_call=at_call)
    result = loop.run(fake, _settings(time_limit_s=limit_s), clock=clock)
    assert result.stop_reason == "time_limit"
    assert clock.now <= limit_s + max(0.1 * limit_s, 0.2), (clock.now, result.passes)
    # And it does not give up early: the time is used.
    assert clock.now >= 0.8 * limit_s


def test_the_last_pass_is_cut_at_the_deadline_into_a_smaller_pass():
    clock = FakeClock()
    fake = LoadedRenderer(clock, seconds_per_spp=1e-3, slowdown=4.0, at_call=9)
    result = loop.run(fake, _settings(time_limit_s=2.0), clock=clock)
    last = result.passes[-1]
    assert last.pass_spp < result.passes[-2].spp_total  # shorter than its doubling
    assert result.spp == sum(p.pass_spp for p in result.passes)
    assert sum(n for n, _ in fake.calls) == result.spp  # every call's samples are kept


def test_without_a_time_limit_passes_are_not_split():
    fake = FakeRenderer(np.full((16, 16, 3), 0.5), sigma=0.1)
    result = loop.run(fake, _settings(max_spp=256))
    assert [n for n, _ in fake.calls] == [p.pass_spp for p in result.passes]


def test_start_s_counts_the_time_before_the_loop():
    clock = FakeClock()
    clock.advance(0.9)  # a command that spent 0.9 s in imports and the scene load
    fake = LoadedRenderer(clock, seconds_per_spp=1e-3, slowdown=1.0, at_call=0)
    result = loop.run(fake, _settings(time_limit_s=1.0), clock=clock, start_s=0.0)
    assert result.stop_reason == "time_limit" and clock.now <= 1.0 + 0.2
    assert result.wall_s == pytest.approx(clock.now)
