"""Passes through non-box filters (progressive.mitsuba.splat): layout, footprint, estimator.

The layout helpers are plain numpy and tested by hand calculation. The footprint bound is
checked against Mitsuba's own image block, and the estimator against Mitsuba's own render of
the same scene and filter. Bit-reproducibility itself is in ``test_exactness.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from progressive.mitsuba.splat import (
    MAX_SLOT_LANES,
    MAX_TILE_LANES,
    _chunks,
    footprint_px,
    tile_classes,
    tile_lanes,
    tile_px,
)

# -- layout (no Mitsuba) -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "radius, expected",
    [
        # Coalesced put: floor(pos) + [-n, n], n = ceil(r - 1/2), floor(pos) in {p, p + 1}: 2n + 2.
        (2.0, 6),  # gaussian (4 stddev of 0.5), mitchell, catmullrom: n = 2
        (1.0, 4),  # tent: n = 1
        (3.0, 8),  # lanczos with 3 lobes: n = 3
        # General put: ceil(p - 1/2 - r) .. floor(p + 1/2 + r) is 2 floor(r + 1/2) + 1 = 5 here,
        # the coalesced span 2 ceil(1) + 2 = 4: the wider one wins.
        (1.5, 5),
    ],
)
def test_footprint_by_hand(radius, expected):
    assert footprint_px(radius) == expected


def test_tile_side_is_a_power_of_two_covering_the_footprint():
    assert [tile_px(r) for r in (1.0, 1.5, 2.0, 3.0, 4.0)] == [4, 8, 8, 8, 16]


def test_tile_classes_partition_the_frame_and_keep_their_reach_apart():
    width, height, tile = 23, 14, 8
    span = footprint_px(2.0)  # 6 <= 8
    classes = tile_classes(width, height, tile)
    assert len(classes) == 4 and all(c.shape[1] == tile * tile for c in classes)
    every = np.concatenate([c.ravel() for c in classes])
    every = np.sort(every[every >= 0])
    np.testing.assert_array_equal(every, np.arange(width * height))  # each pixel once
    for tiles in classes:
        # The pixels each tile's samples can reach (its footprint-wide dilation) are disjoint.
        reach = np.zeros((height + 2 * span, width + 2 * span), int)
        for pixels in tiles:
            y, x = np.divmod(pixels[pixels >= 0], width)
            box = np.zeros_like(reach, bool)
            box[y.min() : y.max() + span, x.min() : x.max() + span] = True
            reach += box
        assert reach.max() == 1
    # A frame of one tile has one class; edge tiles are padded with -1.
    (only,) = tile_classes(3, 2, 4)
    assert only.tolist() == [[0, 1, 2, -1, 3, 4, 5, -1] + [-1] * 8]


def test_tile_lanes_layout():
    tiles = np.array([[5, -1], [9, 2]])  # two 2-pixel "tiles" (the layout does not care)
    index, valid = tile_lanes(tiles, 3, workers=1)
    # 3 samples take a 4-lane slot; 2 tiles is a multiple of 2 x 1 worker.
    assert index.dtype == np.uint32 and index.shape == valid.shape == (16,)
    np.testing.assert_array_equal(
        index.reshape(4, 4), [[15, 16, 17, 0], [0, 0, 0, 0], [27, 28, 29, 0], [6, 7, 8, 0]]
    )
    np.testing.assert_array_equal(valid.reshape(4, 4).sum(1), [3, 0, 3, 3])
    # One sample of one 1-pixel tile on one worker still launches MIN_LANES lanes.
    index, valid = tile_lanes(np.array([[7]]), 1, workers=1)
    assert index.size == 4 and valid.tolist() == [True, False, False, False]
    with pytest.raises(ValueError, match="do not fit a splat kernel"):
        tile_lanes(tiles, MAX_SLOT_LANES + 1, workers=2)
    with pytest.raises(ValueError, match="do not fit a splat kernel"):
        tile_lanes(np.zeros((1, 64), int), 512, workers=2)  # 64 x 512 lanes > 16384


@pytest.mark.parametrize("workers", [1, 2, 3, 16])
def test_tiles_never_straddle_a_work_block(workers):
    # Dr.Jit's LLVM launch heuristic (drjit-core LLVMThreadState::launch), with 2 x workers
    # blocks in its middle regime (and `workers` blocks in older releases).
    def block_size(size, packet, cores, n_blocks_mid):
        packets = -(-size // packet)
        if cores <= 1:
            return size
        if packets <= cores:
            return packet
        if size <= 16384 * cores * 2:
            return -(-packets // n_blocks_mid) * packet
        return 16384

    rng = np.random.default_rng(1)
    for _ in range(200):
        tile = int(rng.choice([4, 8, 16]))
        n_tiles = int(rng.integers(1, 400))
        samples = int(rng.integers(1, MAX_TILE_LANES // tile**2 + 1))
        unit = tile * tile * (1 << (samples - 1).bit_length())
        index, _valid = tile_lanes(np.zeros((n_tiles, tile * tile), int), samples, workers)
        assert index.size % unit == 0
        for packet in (4, 8, 16):
            for mid in (workers, 2 * workers):
                block = block_size(index.size, packet, workers, mid)
                # Every block boundary is a tile boundary, or every tile fills whole blocks.
                assert block % unit == 0 or unit % block == 0, (n_tiles, samples, packet, mid)


@pytest.mark.parametrize("workers", [1, 2, 3, 16])
def test_native_calls_flagged_safe_keep_each_pixel_in_one_block(workers):
    # The same launch heuristic, applied to Mitsuba's own layout (pixel p: lanes p*spp ...).
    from progressive.mitsuba.lanes import native_blocks_keep_pixels

    def blocks_keep_pixels(n_pixels, spp, packet, n_blocks_mid):
        size = n_pixels * spp
        packets = -(-size // packet)
        if workers <= 1:
            return True
        if packets <= workers:
            block = packet
        elif size <= 16384 * workers * 2:
            block = -(-packets // n_blocks_mid) * packet
        else:
            block = 16384
        return block % spp == 0 or block >= size

    rng = np.random.default_rng(2)
    flagged = 0
    for _ in range(500):
        n_pixels, spp = int(rng.integers(1, 5000)), 1 << int(rng.integers(0, 11))
        if native_blocks_keep_pixels(n_pixels, spp, workers):
            flagged += 1
            for packet in (4, 8, 16):
                for mid in (workers, 2 * workers):
                    assert blocks_keep_pixels(n_pixels, spp, packet, mid), (n_pixels, spp)
    assert flagged > 250  # most layouts stay native
    # The measured failure: 33 x 33 pixels at 32 spp on 2 workers is not safe.
    assert not native_blocks_keep_pixels(33 * 33, 32, 2) and native_blocks_keep_pixels(
        48 * 32, 32, 2
    )


def test_chunks_cover_the_pass():
    assert _chunks(13, 1536, 8) == [13]
    assert _chunks(600, 1536, 8) == [256, 256, 88]  # 64-pixel tiles: 256 samples a pixel
    assert _chunks(1500, 1536, 4) == [1024, 476]  # 16-pixel tiles: the 1024 cap a pixel
    big = _chunks(5, 1 << 21, 8)  # 4M samples per chunk: two samples a pixel
    assert big == [2, 2, 1] and sum(big) == 5


# -- Mitsuba -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mi():
    from progressive.mitsuba import mitsuba_module, select_variant

    select_variant("auto")
    return mitsuba_module()


@pytest.mark.parametrize("rfilter", ["gaussian", "tent", "mitchell", "lanczos"])
@pytest.mark.parametrize("p", [-2, 0, 37, 63], ids=["ring", "first", "inner", "last"])
def test_footprint_bounds_mitsubas_own_image_block(mi, rfilter, p):
    """Samples at a pixel's extreme positions, splatted by Mitsuba, stay within footprint_px.

    Pixel 37 is inside a 64-pixel-wide block, far enough from 0 that ``p + u`` with u just
    below 1 rounds to ``p + 1`` in float32; 0 and 63 are the frame's first and last columns (a
    footprint cut there must not wrap into another row), -2 is in the ring that an hdrfilm with
    ``sample_border`` also samples.
    """
    width, height, row = 64, 9, 4
    film = mi.load_dict(
        {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": rfilter}}
    )
    film.prepare([])
    span = footprint_px(float(film.rfilter().radius()))
    below_one = float(np.float32(1.0) - np.float32(2.0**-24))
    offsets = [0.0, 0.25, 0.5, 0.75, 0.999, below_one, 1.0]
    xs = mi.Float(np.float32([p + u for u in offsets for _ in offsets]))
    ys = mi.Float(np.float32([row + v for _ in offsets for v in offsets]))
    cols, rows = set(), set()
    for coalesce in (True, False):
        block = mi.ImageBlock(
            film.crop_size(), [0, 0], 4, rfilter=film.rfilter(), coalesce=coalesce
        )
        block.put(mi.Point2f(xs, ys), [mi.Float(1.0)] * 4)
        weight = np.array(block.tensor())[..., 3]
        r, c = np.nonzero(weight)
        cols.update(c.tolist())
        rows.update(r.tolist())
    if not cols:  # a ring pixel beyond this filter's reach (tent: radius 1 px)
        assert p < 0 and p + 1 + float(film.rfilter().radius()) <= 0.5
        return
    assert max(cols) - min(cols) + 1 <= span and max(rows) - min(rows) + 1 <= span
    assert p - span < min(cols) and max(cols) < p + span, sorted(cols)  # no wrap-around
    assert row - span < min(rows) and max(rows) < row + span, sorted(rows)
    if p == 37:  # ... and the bound is tight up to the float32 rounding case
        assert max(cols) - min(cols) + 1 >= span - 1


def _welch_t(a: np.ndarray, b: np.ndarray) -> float:
    """Welch's two-sample t statistic of per-pass scalars (independent passes)."""
    se = math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    return float((a.mean() - b.mean()) / se)


@pytest.mark.parametrize(
    "rfilter, sample_border",
    [
        ("gaussian", False),
        ("tent", False),
        ("gaussian", True),
    ],
    ids=["gaussian", "tent", "gaussian-sample_border"],
)
def test_same_estimator_as_mitsubas_render(mi, rfilter, sample_border):
    """Passes match Mitsuba's own render() of the same filter, inside the frame and at its rim.

    Each pass is reduced to a few region sums (raw weighted RGB and filter weight, over the
    interior and over the 2-pixel rim where the footprint is cut by the frame). Passes are
    independent, so each region sum is compared with a two-sample t test over the passes: its
    spread is measured, neighbouring pixels' correlation included. 8 statistics; |t| < 4.5
    for all of them holds with probability ~0.9996 under the null. It can fail: a box filter in
    place of the gaussian, rescaled to the same total weight, moves the rim's weight by about
    100 standard errors (measured with these seeds). With ``sample_border`` Mitsuba also
    samples a ring of pixels outside the frame, whose splats reach into the rim.
    """
    from progressive.mitsuba import MitsubaRenderer, default_scene_dict

    d = default_scene_dict(resolution=48)
    d["sensor"]["film"]["height"] = 32
    d["sensor"]["film"]["rfilter"] = {"type": rfilter}
    d["sensor"]["film"]["sample_border"] = sample_border
    r = MitsubaRenderer(d)
    k, spp = 24, 8
    rim = np.zeros((32, 48), bool)
    rim[:2], rim[-2:], rim[:, :2], rim[:, -2:] = True, True, True, True

    def stats(sums):
        out = []
        for region in (rim, ~rim):
            out += list(sums.weighted[region].sum(0)) + [sums.weight[region].sum()]
        return out

    ours = np.array([stats(r.render_pass(spp, 100 + i)) for i in range(k)])
    # Mitsuba's own render call (integrator.render, develop=False: the film's raw block).
    theirs = np.array([stats(r.native_pass(spp, 500 + i)) for i in range(k)])
    t = [_welch_t(ours[:, j], theirs[:, j]) for j in range(ours.shape[1])]
    assert max(abs(v) for v in t) < 4.5, t
    # Without sample_border the rim really is cut: its outermost pixels get less filter weight
    # than interior ones; with it, about as much.
    last = r.render_pass(spp, 99).weight
    edge = last[0, 4:-4].mean() / last[4:-4, 4:-4].mean()
    assert (0.95 < edge < 1.05) if sample_border else (edge < 0.9), edge


_SCALAR_SCRIPT = """
import warnings
import numpy as np
from progressive.mitsuba import MitsubaRenderer, default_scene_dict, select_variant
select_variant("scalar_rgb")
d = default_scene_dict(resolution=12)
d["sensor"]["film"]["height"] = 8
d["sensor"]["film"]["rfilter"] = {"type": "gaussian"}
d["sensor"]["sampler"] = {"type": "stratified", "sample_count": 4}
warnings.simplefilter("ignore", RuntimeWarning)
r = MitsubaRenderer(d)
a, b, c = r.render_pass(4, 1), r.render_pass(4, 1), r.render_pass(4, 2)
assert np.array_equal(a.weighted, b.weighted) and np.array_equal(a.weight, b.weight)
assert not np.array_equal(a.weighted, c.weighted)
assert not np.allclose(a.weight, np.round(a.weight))
d["sensor"]["sampler"] = {"type": "independent", "sample_count": 4}
native = MitsubaRenderer(d)  # Mitsuba's own scalar render of the same film and filter
ours = np.mean([r.render_pass(4, 10 + i).weight.sum() for i in range(10)])
theirs = np.mean([native.render_pass(4, 10 + i).weight.sum() for i in range(10)])
print("ok", ours / theirs)
"""


def test_a_replaced_sampler_with_a_gaussian_filter_on_a_scalar_variant():
    # The scalar variants splat one sample at a time, in a fixed order (a separate process:
    # the tests' own variant is an LLVM one).
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", _SCALAR_SCRIPT], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    # The filter weight per sample (Mitsuba's gaussian is not normalised, and on a film this
    # small much of it falls past the edges) is Mitsuba's own scalar render's. Measured: 1.005.
    ratio = float(proc.stdout.split()[-1])
    assert abs(ratio - 1) < 0.03, ratio
