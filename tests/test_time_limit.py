"""The time limit under a machine that slows down: the deadline is checked between short calls.

No real time here: the fake renderer advances a fake clock, so these tests cannot fail because
the machine is busy. The real thing under real load is measured in ``benchmarks.time_limit``.
"""

from __future__ import annotations

import numpy as np
import pytest
from fake_renderer import FakeClock, FakeRenderer

from progressive import loop
from progressive.loop import schedule
from progressive.settings import Settings


def _settings(**kw):
    base = dict(
        unit="relative",
        model="fft",
        threshold=1e-9,
        min_spp=1,
        max_spp=1 << 20,
        initial_spp=2,
        luminance_scale=1.0,
        fov_deg=40.0,
    )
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


def test_a_pass_with_no_measured_speed_starts_with_one_small_call():
    # 1024 spp at 10 ms per spp is 10 s: without a speed, only the first call is unsized, and
    # the deadline (0.5 s away) is checked right after it.
    clock = FakeClock()
    fake = LoadedRenderer(clock, seconds_per_spp=1e-2, slowdown=1.0, at_call=0)
    sums, done, measured = schedule.render_pass_timed(
        fake, 1024, 7, seconds_per_spp=None, deadline=0.5, clock=clock
    )
    assert fake.calls[0][0] == schedule.FIRST_CALL_SPP
    assert 0 < done < 1024 and done == sum(n for n, _ in fake.calls)
    assert clock.now <= 0.5 + 0.2 and measured == pytest.approx(1e-2)
    assert len({s for _, s in fake.calls}) == len(fake.calls)  # every call its own seed
    # A first pass no larger than that is one call with the pass's own seed, as before.
    small = LoadedRenderer(FakeClock(), seconds_per_spp=1e-2, slowdown=1.0, at_call=0)
    schedule.render_pass_timed(
        small, 2, 7, seconds_per_spp=None, deadline=0.5, clock=small.fake_clock
    )
    assert small.calls == [(2, 7)]


@pytest.mark.parametrize("adaptive", [False, True])
def test_the_first_pass_after_a_resume_keeps_the_time_limit(tmp_path, adaptive):
    # Resumed at 512 spp, the next pass doubles to 512 spp (5 s here), and no speed has been
    # measured in this process: it must still stop near the 1 s limit.
    ckpt = tmp_path / "run.ckpt.npz"
    extra = dict(adaptive=True, region_min_spp=1024) if adaptive else {}
    first = loop.run(
        LoadedRenderer(FakeClock(), seconds_per_spp=1e-2, slowdown=1.0, at_call=0),
        _settings(max_spp=512, schedule="doubling", **extra),
        checkpoint_path=ckpt,
        clock=FakeClock(),
    )
    assert first.spp == 512
    clock = FakeClock()
    fake = LoadedRenderer(clock, seconds_per_spp=1e-2, slowdown=1.0, at_call=0)
    result = loop.run(
        fake,
        _settings(time_limit_s=1.0, schedule="doubling", **extra),
        checkpoint_path=ckpt,
        resume=True,
        clock=clock,
    )
    assert result.resumed_from_spp == 512 and result.stop_reason == "time_limit"
    assert clock.now <= 1.0 + 0.2, (clock.now, fake.calls)
    assert fake.calls[0][0] <= schedule.FIRST_CALL_SPP


class LoadedPixelRenderer(LoadedRenderer):
    """Also per-pixel calls cost time: ``seconds_per_spp`` per frame's worth of samples."""

    def render_pixels(self, pixel_index, spp, seed):
        self.fake_clock.advance(np.sum(spp) / (self.width * self.height) * self.base_s)
        return super().render_pixels(pixel_index, spp, seed)


def test_the_first_per_pixel_pass_after_a_resume_keeps_the_time_limit(tmp_path):
    # The left half is noiseless, so its regions stop and the resumed run's first pass is a
    # per-pixel one over the right half: 512 spp more there is 2.56 s, with no speed measured.
    sigma = np.zeros((64, 64))
    sigma[:, 32:] = 0.5

    def renderer(clock):
        r = LoadedPixelRenderer(clock, seconds_per_spp=1e-2, slowdown=1.0, at_call=0)
        r.clean = np.full((64, 64, 3), 0.5)
        r.height, r.width = 64, 64
        r.sigma = np.broadcast_to(sigma[..., None], r.clean.shape)
        return r

    ckpt = tmp_path / "run.ckpt.npz"
    extra = dict(
        adaptive=True,
        region_min_spp=16,
        tile_px=16,
        threshold=1e-3,
        unit="relative",
        schedule="doubling",
    )
    first = loop.run(
        renderer(FakeClock()),
        _settings(max_spp=512, **extra),
        checkpoint_path=ckpt,
        clock=FakeClock(),
    )
    assert first.spp < 512  # the left regions stopped early
    clock = FakeClock()
    fake = renderer(clock)
    result = loop.run(
        fake, _settings(time_limit_s=1.0, **extra), checkpoint_path=ckpt, resume=True, clock=clock
    )
    assert result.stop_reason == "time_limit" and fake.pixel_calls, (result.stop_reason, fake.calls)
    assert clock.now <= 1.0 + 0.2, (clock.now, [c[1].max() for c in fake.pixel_calls])
    assert fake.pixel_calls[0][1].max() <= schedule.FIRST_CALL_SPP
