"""The splat-reference study (``benchmarks.splat_reference``): it finds a splat one half of a
pass has and the other lacks, widens it by the filter's reach, takes it out of the reference and
of ``d``, finds nothing in Gaussian noise or in a small light both halves see, and its unit runs
the real stop. The judged trace and the ladders' table are benchmarks."""

from __future__ import annotations

import numpy as np
import pytest

import progressive
from benchmarks import splat_reference as sr
from tests.fake_renderer import FakeRenderer


def _halves(rng, shape=(48, 64), level=0.3, sigma=0.02):
    """The frame before a pass (8 spp) and the pass alone (8 spp): Gaussian noise only."""
    before = level + sigma * rng.standard_normal((*shape, 3))
    alone = level + sigma * rng.standard_normal((*shape, 3))
    return before.astype(np.float32), alone.astype(np.float32)


def _y(image):
    return image @ np.array([0.2126, 0.7152, 0.0722], np.float32)


def _split(before, alone):
    frame = ((before + alone) / 2).astype(np.float32)
    d = (before - frame).astype(np.float32)
    return frame, d, sr.split(frame, before, d, 1.0)


def test_gaussian_noise_has_no_splat():
    before, alone = _halves(np.random.default_rng(0))
    frame, d, out = _split(before, alone)
    assert out is None
    mask, _ = sr.find(_y(frame), _y(before), 1.0)
    assert mask is None


def test_a_splat_of_one_half_is_widened_and_taken_out_of_reference_and_d():
    before, alone = _halves(np.random.default_rng(1))
    alone[24, 32] += 40.0  # one sample of the pass found a bright path
    frame, d, out = _split(before, alone)
    assert out is not None
    mask, _ = sr.find(_y(frame), _y(before), 1.0)
    # The splat and its four neighbours (a filter's reach), nothing else.
    assert sorted(zip(*np.nonzero(mask))) == [(23, 32), (24, 31), (24, 32), (24, 33), (25, 32)]
    reference, d_rest = out
    assert np.all(d_rest[mask] == 0)
    assert np.array_equal(d_rest[~mask], d[~mask])
    # The reference has the darker half at the splat, plus the excess spread thin around it:
    # it sums to the frame's light there, and far from it is the frame itself.
    assert reference[24, 32, 0] < 1.0 < 10.0 < frame[24, 32, 0]
    assert reference.sum() == pytest.approx(frame.sum(), rel=1e-4)
    far = (slice(0, 4), slice(0, 8))
    assert np.array_equal(reference[far], frame[far])
    assert reference[24, 40].sum() > frame[24, 40].sum()  # some of the light spread there


def test_a_small_light_both_halves_see_is_no_splat_however_noisy():
    rng = np.random.default_rng(2)
    before, alone = _halves(rng)
    for half in (before, alone):  # a 3 x 3 light, each half's samples of it noisy
        half[20:23, 30:33] += 40.0 + 4 * rng.standard_normal((3, 3, 3)).astype(np.float32)
    assert _split(before, alone)[2] is None


def test_block_medians_are_each_pixels_blocks_own():
    y = np.arange(16 * 24, dtype=np.float32).reshape(16, 24)
    at = (np.array([0, 9, 15]), np.array([0, 20, 23]))
    expect = [np.median(y[0:8, 0:8]), np.median(y[8:16, 16:24]), np.median(y[8:16, 16:24])]
    assert np.allclose(sr.block_medians(y, at), expect)


def test_the_unit_runs_the_real_stop_as_the_shipped_one_on_gaussian_noise():
    """A render to ``draft`` on a fake renderer in the study's unit stops where the shipped unit
    stops, with the same estimate: Gaussian noise has no splat."""
    clean = np.full((32, 48, 3), 0.3)

    def render(unit):
        return progressive.render_renderer(
            FakeRenderer(clean, sigma=0.2), preset="draft", seed=0, overrides={"unit": unit}
        )

    with sr.stop_trace.registered([sr.SplatJod()]):
        mine = render(sr.SplatJod.name)
    shipped = render("jod")
    assert mine.settings.unit == sr.SplatJod.name and mine.stop_reason == "converged"
    assert (mine.spp, mine.estimated_jod) == (shipped.spp, shipped.estimated_jod)
