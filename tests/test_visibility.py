"""The threshold-scaled visible error (metric_core.visibility): hand values, properties, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

import metric_core as mc
from metric_core import visibility

H, W = 48, 64


def _grating(L0, contrast, k, *, shape=(H, W)):
    """``L0 (1 + contrast cos(pi k (x + 1/2) / W))``: a whole-sample-symmetric cosine, so its
    mirror extension to 2W is exactly one DFT bin, at ``k / (2 W)`` cycles per pixel."""
    h, w = shape
    x = np.arange(w)
    row = L0 * (1 + contrast * np.cos(np.pi * k * (x + 0.5) / w))
    return np.repeat(row[None, :], h, axis=0).astype(np.float32)


def _scene(shape=(H, W)):
    h, w = shape
    y, x = np.mgrid[0:h, 0:w]
    return (0.5 + 0.3 * np.sin(x / 5.0) * np.cos(y / 7.0)).astype(np.float32)


def _noisy(ref, rng, sd):
    return np.maximum(ref * (1 + sd * rng.standard_normal(ref.shape)), 0).astype(np.float32)


@pytest.mark.parametrize("k, ppd", [(8, 60.0), (20, 30.0), (40, 90.0)])
def test_grating_hand_value(k, ppd):
    # A grating of contrast c at f = k ppd / (2 W) cycles/deg on a uniform field of L0 cd/m^2:
    # v is S(f; l, i) c L0 / l_shown times the cosine, whose RMS is 1/sqrt(2); l_shown is L0
    # plus the display's reflected light (10 lux / pi x 0.005), i = sqrt(H W) / ppd degrees.
    L0, c = 100.0, 0.01
    ref, test = np.full((H, W), L0, np.float32), _grating(L0, c, k)
    shown = L0 + 10.0 / math.pi * 0.005
    s = mc.csf.daly(k * ppd / (2 * W), image_deg=math.sqrt(H * W) / ppd, adaptation_cd_m2=shown)
    expected = s * c * L0 / shown / math.sqrt(2)
    for adaptation in ("frame", "local"):  # uniform reference: local = frame
        got = mc.visible_difference(ref, test, ppd=ppd, adaptation=adaptation)
        assert got == pytest.approx(expected, rel=1e-4)


def test_threshold_grating_scores_one():
    # The unit's meaning: a grating at Daly's threshold contrast 1 / S has amplitude 1, RMS
    # 1/sqrt(2); its largest sample is at x = 0, cos(pi k / (2 W)).
    L0, k, ppd = 50.0, 8, 60.0
    display = mc.Display(ambient_lux=0.0)  # no reflected light: l = L0 exactly
    s = mc.csf.daly(k * ppd / (2 * W), image_deg=math.sqrt(H * W) / ppd, adaptation_cd_m2=L0)
    a = mc.prepare_visibility(np.full((H, W), L0, np.float32), ppd=ppd, display=display)
    b = mc.prepare_visibility(_grating(L0, 1.0 / s, k), ppd=ppd, display=display)
    v = mc.visible_contrast(a, b)
    assert float(np.abs(v).max()) == pytest.approx(math.cos(math.pi * k / (2 * W)), rel=1e-4)
    assert mc.visible_error(a, b) == pytest.approx(1 / math.sqrt(2), rel=1e-4)


@pytest.mark.parametrize("adaptation", ["frame", "local"])
@pytest.mark.parametrize("masking", [False, True])
def test_identical_frames_give_zero(adaptation, masking):
    img = _scene()
    a = mc.prepare_visibility(
        img, ppd=60, luminance_scale=100, adaptation=adaptation, masking=masking
    )
    assert mc.visible_error(a, a) == 0.0
    assert np.all(mc.visible_region_error(a, a) == 0.0)
    for pooling in ("minkowski", "max"):
        assert mc.visible_error(a, a, pooling=pooling) == 0.0


@pytest.mark.parametrize("adaptation", ["frame", "local"])
def test_scales_with_noise_amplitude(adaptation, rng):
    # Fixed adaptation (from the reference), the unit is linear in the difference.
    ref = _scene()
    noise = rng.standard_normal(ref.shape).astype(np.float32) * 0.01
    a = mc.prepare_visibility(ref, ppd=60, luminance_scale=100, adaptation=adaptation)
    e1, e3 = (
        mc.visible_error(
            a,
            mc.prepare_visibility(
                ref + s * noise, ppd=60, luminance_scale=100, adaptation=adaptation
            ),
        )
        for s in (1.0, 3.0)
    )
    assert e3 == pytest.approx(3 * e1, rel=1e-4)


@pytest.mark.parametrize("pooling", ["rms", "minkowski", "max"])
def test_monotone_in_noise(pooling, rng):
    ref = _scene()
    noise = rng.standard_normal(ref.shape).astype(np.float32)
    errors = [
        mc.visible_difference(
            ref,
            np.maximum(ref * (1 + sd * noise), 0),
            ppd=60,
            luminance_scale=100,
            pooling=pooling,
            tile_px=16,
        )
        for sd in (0.01, 0.02, 0.05, 0.1)
    ]
    assert all(x < y for x, y in zip(errors, errors[1:]))


@pytest.mark.parametrize("adaptation", ["frame", "local"])
def test_dim_image_hides_equal_relative_noise(adaptation, rng):
    # Same relative noise at 100 and at 5 cd/m^2 per unit: at the lower adaptation luminance
    # Daly's A_l and B_l lower the sensitivity, so the dim image's error is smaller.
    ref = _scene()
    test = _noisy(ref, rng, 0.05)
    bright, dim = (
        mc.visible_difference(ref, test, ppd=60, luminance_scale=s, adaptation=adaptation)
        for s in (100.0, 5.0)
    )
    assert dim < 0.6 * bright


def test_local_adaptation_sees_less_in_the_dark_half(rng):
    # Half the frame 20x darker, the same relative noise everywhere: with local adaptation the
    # dark half's regions show less visible noise than the bright half's.
    ref = _scene((64, 64))
    ref[:, :32] *= 0.05
    test = _noisy(ref, rng, 0.05)
    a = mc.prepare_visibility(ref, ppd=60, luminance_scale=100, adaptation="local")
    b = mc.prepare_visibility(test, ppd=60, luminance_scale=100, adaptation="local")
    regions = mc.visible_region_error(a, b, tile_px=16)
    dark, bright = regions[:, :2].mean(), regions[:, 2:].mean()
    assert dark < 0.5 * bright


def test_higher_ppd_hides_pixel_noise(rng):
    ref = _scene()
    test = _noisy(ref, rng, 0.05)
    e30, e60, e90 = (
        mc.visible_difference(ref, test, ppd=p, luminance_scale=100) for p in (30, 60, 90)
    )
    assert e30 > e60 > e90


def test_masking_lowers_the_error_on_textured_signal(rng):
    ref = _scene()
    ref *= (1 + 0.5 * np.sign(np.sin(np.arange(W) / 1.5)))[None, :].astype(np.float32)
    test = _noisy(ref, rng, 0.05)
    plain, masked = (
        mc.visible_difference(ref, test, ppd=60, luminance_scale=100, masking=m)
        for m in (False, True)
    )
    assert 0 < masked < plain


def test_frame_to_frame_estimate_matches_the_true_error(rng):
    # The loop's use: frames of N and 2N samples of a noisy estimator; with k = N the change
    # between them (sqrt(N/k) = 1) estimates the newer frame's error against the truth.
    truth = _scene((96, 128))
    n, sigma = 8, 0.4
    samples = truth[None] * (1 + sigma * rng.standard_normal((2 * n,) + truth.shape))
    prev = np.maximum(samples[:n].mean(axis=0), 0).astype(np.float32)
    cur = np.maximum(samples.mean(axis=0), 0).astype(np.float32)
    kw = dict(ppd=30, luminance_scale=100)
    p_cur, p_prev = (mc.prepare_visibility(x, **kw) for x in (cur, prev))
    estimate = mc.visible_error(p_cur, p_prev) * math.sqrt(n / n)
    true = mc.visible_difference(truth, cur, **kw)
    assert estimate == pytest.approx(true, rel=0.1)


def test_region_pooling_orders_rms_minkowski_max(rng):
    ref = _scene((64, 64))
    test = ref.copy()
    test[:16, :16] = _noisy(ref[:16, :16], rng, 0.2)  # noise in one region only
    test[16:, :] = _noisy(ref[16:, :], rng, 0.02)
    a, b = (mc.prepare_visibility(x, ppd=60, luminance_scale=100) for x in (ref, test))
    regions = mc.visible_region_error(a, b, tile_px=16)
    assert regions.shape == (4, 4)
    rms, mink, worst = (mc.pool_regions(regions, pooling=p) for p in ("rms", "minkowski", "max"))
    assert rms < mink < worst == pytest.approx(float(regions.max()))
    # Equal regions: the RMS over regions is the frame's RMS.
    assert mc.visible_error(a, b) == pytest.approx(rms, rel=1e-5)


def test_display_clips_and_floors():
    d = mc.Display(peak_cd_m2=200.0, contrast=1000.0, ambient_lux=0.0)
    shown = d.show(np.array([0.0, 0.1, 50.0, 1e4], np.float32))
    np.testing.assert_allclose(shown, [0.2, 0.2, 50.0, 200.0])
    # Noise on a clipped light is invisible.
    ref = np.full((H, W), 20.0, np.float32)  # 2000 cd/m^2 at scale 100: above the peak
    test = ref * (1 + 0.1 * np.random.default_rng(0).standard_normal(ref.shape)).astype(np.float32)
    assert mc.visible_difference(ref, np.maximum(test, 10.1), ppd=60, luminance_scale=100) == 0.0


def test_black_frames_are_fine():
    black = np.zeros((H, W), np.float32)
    assert mc.visible_difference(black, black, ppd=60) == 0.0


def test_bad_input_messages():
    img = _scene()
    with pytest.raises(ValueError, match="unknown adaptation 'global'.*frame, local"):
        mc.prepare_visibility(img, ppd=60, adaptation="global")
    with pytest.raises(ValueError, match="unknown pooling 'mean'"):
        mc.visible_difference(img, img, ppd=60, pooling="mean")
    with pytest.raises(ValueError, match="give exactly one of fov_deg"):
        mc.prepare_visibility(img)
    with pytest.raises(ValueError, match="adaptation_sigma_deg must be a positive"):
        mc.prepare_visibility(img, ppd=60, adaptation_sigma_deg=0)
    with pytest.raises(ValueError, match="ambient_lux must be 0 or a positive"):
        mc.Display(ambient_lux=-1)
    a = mc.prepare_visibility(img, ppd=60)
    with pytest.raises(ValueError, match="different viewing geometry or options"):
        mc.visible_error(a, mc.prepare_visibility(img, ppd=30))
    with pytest.raises(ValueError, match="differ in shape"):
        mc.visible_error(a, mc.prepare_visibility(img[:, :32], ppd=60))
    with pytest.raises(TypeError, match="prepare_visibility"):
        mc.visible_error(a, mc.prepare(img, model="model3", ppd=60))
    with pytest.raises(ValueError, match="negative values"):
        mc.prepare_visibility(img - 1, ppd=60)


def test_levels_cover_the_adaptation_range():
    levels = visibility._levels(np.array([0.03, 700.0]))
    assert levels[0] <= 0.03 and levels[-1] >= 700.0
    np.testing.assert_allclose(np.diff(np.log10(levels)), 0.5)
