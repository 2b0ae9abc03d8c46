"""The firefly-deficit study (``benchmarks.firefly_deficit``): its term finds a firefly one side
of a pass found and spreads its light, finds nothing in Gaussian noise or in a bright light both
sides see, and its units run the real stop. The judged trace itself is a benchmark."""

from __future__ import annotations

import numpy as np
import pytest

import progressive
from benchmarks import firefly_deficit as ff
from tests.fake_renderer import FakeRenderer

ALL, PER_HIT = ff.VARIANTS


def _pair(rng, shape=(48, 64), level=0.3, sigma=0.02):
    """A frame before a pass (8 spp) and the frame after it (16 spp), Gaussian noise only."""
    before = level + sigma * rng.standard_normal((*shape, 3))
    alone = level + sigma * rng.standard_normal((*shape, 3))
    return before.astype(np.float32), ((before + alone) / 2).astype(np.float32)


def test_gaussian_noise_has_no_spike():
    before, frame = _pair(np.random.default_rng(0))
    low, count = ff.deficit(frame, before, spp_before=8, pass_spp=8, variant=ALL)
    assert low is None and count == 0


def test_a_bright_light_both_sides_see_is_no_spike_whatever_its_noise():
    rng = np.random.default_rng(1)
    before, frame = _pair(rng)
    light = (slice(20, 23), slice(30, 33))
    before[light] += 400.0 + 40 * rng.standard_normal((3, 3, 3)).astype(np.float32)
    frame[light] += 400.0 + 40 * rng.standard_normal((3, 3, 3)).astype(np.float32)
    low, count = ff.deficit(frame, before, spp_before=8, pass_spp=8, variant=ALL)
    assert low is None and count == 0


def test_a_firefly_of_the_pass_alone_is_spread_as_the_light_a_typical_frame_lacks():
    before, frame = _pair(np.random.default_rng(2))
    frame[24, 32] += 50.0  # one sample of the pass found a bright path (half the frame's weight)
    low, count = ff.deficit(frame, before, spp_before=8, pass_spp=8, variant=ALL)
    assert count == 1
    # The excess over the side that missed it, spread: its sum is the excess (about 50).
    assert np.sum(low) == pytest.approx(np.sum(frame[24, 32] - before[24, 32]), rel=0.02)
    assert low[24, 32].sum() > low[24, 40].sum() > low[24, 60].sum() >= 0


def test_per_hit_takes_one_hits_worth_from_a_footprint_with_many():
    before, frame = _pair(np.random.default_rng(3))
    for dx in range(0, 8, 2):
        frame[24, 28 + dx] += 50.0
    low_all, n_all = ff.deficit(frame, before, spp_before=8, pass_spp=8, variant=ALL)
    low_hit, n_hit = ff.deficit(frame, before, spp_before=8, pass_spp=8, variant=PER_HIT)
    assert n_all == n_hit == 4
    assert np.sum(low_hit) < 0.5 * np.sum(low_all)


@pytest.mark.parametrize("variant", ff.VARIANTS, ids=lambda v: v.name)
def test_each_variant_is_a_unit_the_real_stop_runs(variant):
    """A render to ``draft`` on a fake renderer in the variant's unit stops where the shipped
    unit stops, with the same estimate: Gaussian noise has no firefly, so the term is silent."""
    clean = np.full((32, 48, 3), 0.3)

    def render(unit):
        renderer = FakeRenderer(clean, sigma=0.2)
        return progressive.render_renderer(
            renderer, preset="draft", seed=0, overrides={"unit": unit}
        )

    with ff.registered():
        mine = render(variant.unit)
    shipped = render("jod")
    assert mine.settings.unit == variant.unit and mine.stop_reason == "converged"
    assert (mine.spp, mine.estimated_jod) == (shipped.spp, shipped.estimated_jod)
