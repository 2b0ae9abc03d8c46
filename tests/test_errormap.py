"""Error maps: where the visible difference is, and its pooling per tile."""

from __future__ import annotations

import numpy as np
import pytest

import metric_core as mc

SPECTRAL = ["fft", "model1", "model3"]


@pytest.mark.parametrize("model", list(mc.MODELS))
def test_identical_images_give_a_zero_map(model, hdr_lum):
    m = mc.error_map(hdr_lum, hdr_lum, model=model, fov_deg=35)
    assert m.shape == hdr_lum.shape and m.dtype == np.float32
    np.testing.assert_allclose(m, 0.0, atol=1e-12)


@pytest.mark.parametrize("model", SPECTRAL)
@pytest.mark.parametrize("pair", ["hdr_pair", "odd_pair"])  # even 72 and odd 53 widths
def test_map_mean_is_the_difference_energy(model, pair, request):
    # Parseval: the mean over the frame of the squared CSF-filtered difference is
    # sum_k |G_a - G_b|^2 (metrics.difference_energy).
    a, b = request.getfixturevalue(pair)
    pa, pb = (mc.prepare(x, model=model, fov_deg=35) for x in (a, b))
    m = mc.error_map_prepared(pa, pb, boundary="periodic")
    assert m.shape == a.shape
    assert m.min() >= 0
    assert float(m.mean(dtype=np.float64)) == pytest.approx(mc.difference_energy(pa, pb), rel=1e-4)


def test_pixel_stage_maps_are_squared_differences(hdr_pair):
    # float32 inside: squared differences of nearly equal values carry an absolute error of
    # ~1e-7 of the values, hence the tolerance relative to the map's maximum.
    a, b = (x.astype(np.float64) for x in hdr_pair)
    cube = lambda x: np.cbrt(x / x.mean())
    hand = {
        "mse": (a - b) ** 2,
        "norm": (a / a.mean() - b / b.mean()) ** 2,
        "cube_root": (cube(a) - cube(b)) ** 2,
    }
    for model, expected in hand.items():
        np.testing.assert_allclose(
            mc.error_map(a, b, model=model, fov_deg=35),
            expected,
            rtol=1e-4,
            atol=1e-5 * expected.max(),
        )


def test_model2_map_is_the_unfiltered_norm_difference(hdr_pair):
    # Model 2 has no linear CSF-weighted spectrum (its features are log magnitudes), so its map
    # is the squared difference of L / L_mean: the NORM stage's map.
    a, b = hdr_pair
    norm = mc.error_map(a, b, model="norm", fov_deg=35)
    np.testing.assert_allclose(
        mc.error_map(a, b, model="model2", fov_deg=35),
        norm,
        rtol=1e-4,
        atol=1e-4 * float(norm.max()),
    )


@pytest.mark.parametrize("model", list(mc.MODELS))
def test_error_map_function_equals_prepared(model, odd_pair):
    a, b = odd_pair
    prepared = mc.error_map_prepared(
        mc.prepare(a, model=model, fov_deg=35), mc.prepare(b, model=model, fov_deg=35)
    )
    np.testing.assert_array_equal(mc.error_map(a, b, model=model, fov_deg=35), prepared)


@pytest.mark.parametrize("model", ["mse", "cube_root", "model1", "model3"])
def test_map_locates_a_local_difference(model, scene):
    ref = scene(64, 96)
    test = ref.copy()
    test[40:48, 16:24] *= 1.5  # one 8 x 8 patch, in tile (5, 2) of an 8 px tiling
    pooled = mc.pool_tiles(mc.error_map(ref, test, model=model, fov_deg=35), tile_px=8)
    assert pooled.shape == (8, 12)
    assert np.unravel_index(np.argmax(pooled), pooled.shape) == (5, 2)
    far = pooled[:, 7:]  # half a frame away
    assert far.max() < 0.05 * pooled.max()


def test_model1_map_filters_invisible_frequencies():
    # Same RMS amplitude, different frequency, 256 px over 4 deg (64 px/deg): a 1-pixel
    # checkerboard sits at 32 cycles/deg per axis (45 radial), where eq. (1) with 0.144 gives
    # ~0.007; a grating of 10.24 px period (6.25 cycles/deg, 25 whole periods) sits at the CSF
    # peak (0.981). Without a CSF (fft) their map energies are equal; with it (model1) not.
    h, w = 64, 256
    ref = np.full((h, w), 100.0, np.float32)
    yy, xx = np.mgrid[:h, :w]
    checker = ref * (1 + 0.05 * (-1.0) ** (xx + yy)).astype(np.float32)
    grating = ref * (1 + 0.05 * np.sqrt(2) * np.cos(2 * np.pi * xx / 10.24)).astype(np.float32)
    e = {
        m: [float(mc.error_map(ref, t, model=m, fov_deg=4).mean()) for t in (checker, grating)]
        for m in ("fft", "model1")
    }
    assert e["fft"][0] == pytest.approx(e["fft"][1], rel=0.05)
    assert e["model1"][0] < 1e-3 * e["model1"][1]


def test_rgb_input(hdr_rgb):
    m = mc.error_map(hdr_rgb, hdr_rgb * np.float32(1.1), model="model3", fov_deg=35)
    assert m.shape == hdr_rgb.shape[:2]


# --- pool_tiles --------------------------------------------------------------------------------


def test_pool_tiles_by_hand():
    values = np.arange(4 * 6, dtype=np.float64).reshape(4, 6)
    pooled = mc.pool_tiles(values, tile_px=2)
    expected = [[values[r : r + 2, c : c + 2].mean() for c in (0, 2, 4)] for r in (0, 2)]
    np.testing.assert_allclose(pooled, expected)


def test_pool_tiles_edge_tiles_average_what_they_hold():
    values = np.arange(5 * 7, dtype=np.float64).reshape(5, 7)
    pooled = mc.pool_tiles(values, tile_px=3)
    assert pooled.shape == (2, 3)
    assert pooled[1, 2] == pytest.approx(values[3:5, 6:7].mean())  # a 2 x 1 corner tile
    assert pooled[0, 2] == pytest.approx(values[0:3, 6:7].mean())
    assert pooled[1, 0] == pytest.approx(values[3:5, 0:3].mean())


def test_pool_tiles_trivial_sizes(rng):
    values = rng.random((9, 13))
    np.testing.assert_allclose(mc.pool_tiles(values, tile_px=1), values)
    np.testing.assert_allclose(mc.pool_tiles(values, tile_px=100), [[values.mean()]])


@pytest.mark.parametrize("model", ["model1", "model3"])
def test_mirror_boundary_pools_to_the_whole_frame_estimate(model, rng):
    # A smooth scene plus independent noise in each frame: the pooled mirror-boundary map must
    # agree with the whole-frame (periodic) difference energy; only the edges differ.
    y, x = np.mgrid[0:96, 0:128] / 96.0
    clean = 50 + 30 * np.sin(2 * np.pi * x) * np.cos(np.pi * y)
    a = clean * (1 + 0.1 * rng.standard_normal(clean.shape))
    b = clean * (1 + 0.1 * rng.standard_normal(clean.shape))
    pa, pb = (mc.prepare(np.maximum(v, 0), model=model, fov_deg=20) for v in (a, b))
    mirror = float(mc.error_map_prepared(pa, pb).mean(dtype=np.float64))
    assert mirror == pytest.approx(mc.difference_energy(pa, pb), rel=0.05)


@pytest.mark.parametrize("model", ["model1", "model3"])
def test_mirror_boundary_shows_no_false_error_at_the_opposite_border(model):
    # The difference sits in the left quarter only, and has zero mean, so Model 1's mean
    # normalisation sees no change elsewhere. Periodic filtering wraps it round to the right
    # border; the mirror boundary must leave the right border clean.
    ref = np.full((64, 96), 40.0)
    test = ref.copy()
    test[:, :24] += 10.0 * (-1.0) ** (np.arange(24) // 3)[None, :]
    pa, pb = (mc.prepare(v, model=model, fov_deg=10) for v in (ref, test))
    periodic = mc.error_map_prepared(pa, pb, boundary="periodic")
    mirror = mc.error_map_prepared(pa, pb)
    right = slice(88, 96)
    assert mirror[:, right].mean() < 0.05 * periodic[:, right].mean()
    assert mirror[:, :24].mean() > 100 * mirror[:, right].mean()


def test_relative_tile_error_pools_to_the_relative_error(rng):
    clean = np.full((64, 64), 30.0) + 10 * np.add.outer(np.arange(64), np.arange(64)) / 64
    a = clean * (1 + 0.05 * rng.standard_normal(clean.shape))
    b = clean * (1 + 0.05 * rng.standard_normal(clean.shape))
    pa, pb = (mc.prepare(v, model="model3", fov_deg=15) for v in (a, b))
    tiles = mc.relative_tile_error(pa, pb, tile_px=16, boundary="periodic")
    assert tiles.shape == (4, 4)
    assert float(np.sqrt(np.mean(tiles**2))) == pytest.approx(mc.relative_error(pa, pb), rel=1e-4)


def test_unknown_boundary(hdr_pair):
    a, b = hdr_pair
    pa, pb = (mc.prepare(x, model="model3", fov_deg=35) for x in (a, b))
    with pytest.raises(ValueError, match="unknown boundary 'wrap'.*mirror, periodic"):
        mc.error_map_prepared(pa, pb, boundary="wrap")
    # Case-insensitive, as every registry name: the map is the default mirror one.
    np.testing.assert_array_equal(
        mc.error_map_prepared(pa, pb, boundary="MIRROR"), mc.error_map_prepared(pa, pb)
    )
