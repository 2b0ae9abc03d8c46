"""``RunningSum``: the loop's total of pass sums, added in place (``progressive.renderer``).

It must give exactly ``a + b + ...`` and never write into a part it was handed: a renderer, a
checkpoint or a test may keep the arrays of the sums it returned.
"""

from __future__ import annotations

import functools

import hypothesis.strategies as st
import numpy as np
from hypothesis import given, settings

import progressive
from progressive.renderer import PassSums, RunningSum
from tests.fake_renderer import FakeRenderer


def _sums(rng, shape=(3, 4), *, features=True, extra=False, dtype=np.float64) -> PassSums:
    h, w = shape
    return PassSums(
        rng.standard_normal((h, w, 3)).astype(dtype),
        rng.uniform(1, 2, (h, w)).astype(dtype),
        rng.standard_normal((h, w, 6)).astype(dtype) if features else None,
        rng.standard_normal((h, w, 2)).astype(dtype) if extra else None,
    )


def _copy(s: PassSums) -> PassSums:
    return PassSums(
        *(None if a is None else a.copy() for a in (s.weighted, s.weight, s.features, s.extra))
    )


def _same(a: PassSums, b: PassSums) -> bool:
    pairs = zip(
        (a.weighted, a.weight, a.features, a.extra), (b.weighted, b.weight, b.features, b.extra)
    )
    return all(
        (x is None and y is None)
        or (x is not None and y is not None and x.dtype == y.dtype and np.array_equal(x, y))
        for x, y in pairs
    )


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    layout=st.lists(
        st.tuples(st.booleans(), st.booleans(), st.sampled_from([np.float64, np.float32])),
        min_size=1,
        max_size=6,
    ),
)
def test_the_total_is_the_plain_sum_bit_for_bit_and_no_part_is_written(seed, layout):
    """Any sequence of parts, with channels that come and go and narrower types among them."""
    rng = np.random.default_rng(seed)
    parts = [_sums(rng, features=f, extra=e, dtype=t) for f, e, t in layout]
    kept = [_copy(p) for p in parts]
    running = RunningSum()
    for p in parts:
        total = running.add(p)
    assert _same(total, functools.reduce(lambda a, b: a + b, kept))
    assert all(_same(p, k) for p, k in zip(parts, kept))


def test_after_the_first_copy_it_adds_into_the_same_arrays():
    rng = np.random.default_rng(1)
    running = RunningSum(_sums(rng))
    first = running.add(_sums(rng))
    second = running.add(_sums(rng))
    assert second.weighted is first.weighted and second.weight is first.weight


def test_a_checkpoints_sums_it_starts_from_are_not_written():
    rng = np.random.default_rng(2)
    start = _sums(rng)
    kept = _copy(start)
    running = RunningSum(start)
    for _ in range(3):
        running.add(_sums(rng))
    assert _same(start, kept)


def test_the_loop_never_writes_into_the_sums_a_renderer_returned(tmp_path):
    """A whole render to the ``final`` preset on a renderer that keeps what it handed out, with
    a checkpoint: every pass's sums are as the renderer made them, and the result's frame is
    their plain sum developed."""

    class Keeping(FakeRenderer):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.handed: list[tuple[PassSums, PassSums]] = []

        def render_pass(self, spp, seed):
            out = super().render_pass(spp, seed)
            self.handed.append((out, _copy(out)))
            return out

    clean = np.full((24, 32, 3), 0.4)
    renderer = Keeping(clean, sigma=0.3)
    result = progressive.render_renderer(
        renderer,
        preset="draft",
        seed=3,
        checkpoint=tmp_path / "ckpt.npz",
        overrides={"unit": "jod", "max_spp": 64},
    )
    assert len(renderer.handed) >= 3
    assert all(_same(out, kept) for out, kept in renderer.handed)
    total = functools.reduce(lambda a, b: a + b, (k for _, k in renderer.handed))
    np.testing.assert_array_equal(result.image, total.develop())
