"""Region-adaptive sampling: the allocation rule on a fake renderer with known per-region noise,
and real Mitsuba on a scene with a small hard feature."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fake_renderer import FakeRenderer

import metric_core as mc
from progressive import loop as controller
from progressive.loop import adaptive, schedule
from progressive.settings import Settings
from progressive.units import get_unit

SIZE, TILE = 128, 16  # 8 x 8 regions of 256 pixels


def _settings(**kw):
    # The relative unit, life-size viewing and doubling: the mechanics these tests check by hand
    # (the defaults changed to the visibility unit, a 60-ppd display and predictive in issue 11).
    base = dict(
        unit="relative",
        viewing="life-size",
        schedule="doubling",
        model="fft",
        threshold=0.01,
        min_spp=1,
        max_spp=4096,
        initial_spp=2,
        luminance_scale=1.0,
        fov_deg=40.0,
        adaptive=True,
        tile_px=TILE,
        region_min_spp=16,
    )
    base.update(kw)
    return Settings(**base)


def _sigma_for_spp(n_star, value=0.5, threshold=0.01):
    # Model "fft" on a flat image (see test_controller): a region's error is
    # sigma_Y / (3 L_m sqrt(N)), so the threshold is reached at N* = (sigma_Y / (3 L_m T))^2.
    y = math.sqrt(0.2126**2 + 0.7152**2 + 0.0722**2)
    return 3 * value * threshold * math.sqrt(n_star) / y


def test_dilate_grows_by_one_region():
    mask = np.zeros((5, 5), bool)
    mask[2, 2] = True
    grown = adaptive.dilate(mask)
    assert grown.sum() == 9 and grown[1:4, 1:4].all()
    corner = np.zeros((3, 3), bool)
    corner[0, 0] = True
    assert adaptive.dilate(corner).sum() == 4


def test_allocation_follows_known_per_region_noise():
    # One noisy region (N* = 90) in a quiet frame (N* = 4: done after the 16-spp start). The
    # noisy region tops up to about what it needs (more than N*, less than the 128 that plain
    # doubling would give); the dilated ring around it gets quarter top-ups while it is active;
    # every other region stays at 16.
    sigma = np.full((SIZE, SIZE), _sigma_for_spp(4))
    r0, c0 = 3 * TILE, 4 * TILE
    sigma[r0 : r0 + TILE, c0 : c0 + TILE] = _sigma_for_spp(90)
    fake = FakeRenderer(np.full((SIZE, SIZE, 3), 0.5), sigma=sigma)
    result = controller.run(fake, _settings())
    assert result.stop_reason == "converged"
    tiles = result.spp_map[::TILE, ::TILE]
    assert 90 <= tiles[3, 4] < 128
    noisy = np.zeros(tiles.shape, bool)
    noisy[3, 4] = True
    ring = adaptive.dilate(noisy) & ~noisy
    assert (tiles[ring] > 16).all() and (tiles[ring] < tiles[3, 4]).all()
    assert (tiles[~adaptive.dilate(noisy)] == 16).all()
    # Each region's estimate uses its own samples: the noisy one reads its own predicted error.
    y = math.sqrt(0.2126**2 + 0.7152**2 + 0.0722**2)
    predicted = _sigma_for_spp(90) * y / (3 * 0.5 * math.sqrt(tiles[3, 4]))
    assert result.tile_errors[3, 4] == pytest.approx(predicted, rel=0.15)
    assert (result.tile_errors <= 0.01).all()
    assert result.spp == round(result.spp_map.mean())


def test_region_pass_size_rule():
    n = np.array([16, 16, 16, 64, 64])
    e = np.array([4.0, 1.2, 0.5, 1.1, np.inf]) * 0.1
    k = schedule.predicted_pass_spp(n, e, 0.1, unit=get_unit("visibility"))
    # need = N * 1.1 * (e/T)^2 - N, clipped to [N/4, N] (an error unit's power law)
    assert k.tolist() == [16, 10, 4, 22, 64]


def test_pooled_regions_agree_with_the_whole_frame_estimate():
    # With a flat CSF the mirror-boundary map is the squared difference itself, so the RMS over
    # regions must equal the whole-frame controller's estimate at the same pass exactly. (The
    # decay guard works per region in one and on the pooled value in the other, so it is off.)
    fake_a = FakeRenderer(np.full((SIZE, SIZE, 3), 0.5), sigma=0.05)
    fake_b = FakeRenderer(np.full((SIZE, SIZE, 3), 0.5), sigma=0.05)
    whole = controller.run(
        fake_a, _settings(adaptive=False, threshold=1e-9, max_spp=16, decay_guard=False)
    )
    regions = controller.run(fake_b, _settings(threshold=1e-9, max_spp=16, decay_guard=False))
    assert len(regions.passes) == len(whole.passes) == 4
    for a, b in zip(whole.passes[1:], regions.passes[1:]):
        assert b.estimated_error == pytest.approx(a.estimated_error, rel=1e-6)


def test_max_spp_caps_every_region():
    sigma = np.full((SIZE, SIZE), _sigma_for_spp(10000))
    result = controller.run(
        FakeRenderer(np.full((SIZE, SIZE, 3), 0.5), sigma=sigma), _settings(max_spp=64)
    )
    assert result.stop_reason == "max_spp" and result.spp_map.max() == 64


def test_quiet_frame_stops_after_the_start():
    result = controller.run(FakeRenderer(np.full((SIZE, SIZE, 3), 0.5), sigma=1e-5), _settings())
    assert result.stop_reason == "converged" and (result.spp_map == 16).all()


def test_only_active_pixels_are_rendered():
    sigma = np.full((SIZE, SIZE), _sigma_for_spp(4))
    sigma[:TILE, :TILE] = _sigma_for_spp(200)
    fake = FakeRenderer(np.full((SIZE, SIZE, 3), 0.5), sigma=sigma)
    controller.run(fake, _settings())
    assert fake.pixel_calls, "after the start, passes go through render_pixels"
    for index, spp, _ in fake.pixel_calls:
        rows, cols = np.divmod(index, SIZE)
        assert rows.max() < 2 * TILE and cols.max() < 2 * TILE  # the region and its ring
        assert (spp > 0).all()


def test_adaptive_checkpoint_resume_is_exact(tmp_path):
    import threading

    sigma = np.full((SIZE, SIZE), _sigma_for_spp(4))
    sigma[:TILE, :TILE] = _sigma_for_spp(200)
    clean = np.full((SIZE, SIZE, 3), 0.5)
    full = controller.run(FakeRenderer(clean, sigma=sigma), _settings())
    assert len(full.passes) >= 7
    ckpt = tmp_path / "a.ckpt.npz"
    stop = threading.Event()
    part = controller.run(
        FakeRenderer(clean, sigma=sigma),
        _settings(),
        checkpoint_path=ckpt,
        stop_event=stop,
        progress=lambda ev: stop.set() if ev.pass_index == 5 else None,
    )
    assert part.stop_reason == "interrupted" and len(part.passes) == 5
    rest = controller.run(
        FakeRenderer(clean, sigma=sigma), _settings(), checkpoint_path=ckpt, resume=True
    )
    assert [p.spp_total for p in rest.passes] == [p.spp_total for p in full.passes]
    np.testing.assert_array_equal(rest.spp_map, full.spp_map)
    np.testing.assert_array_equal(rest.image, full.image)


# --- real Mitsuba -------------------------------------------------------------------------------

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def mi():
    from progressive import mitsuba as mitsuba_adapter

    mitsuba_adapter.select_variant("auto")
    return mitsuba_adapter._mi()


@pytest.mark.slow
def test_the_hard_region_ends_with_more_spp(mi):
    import progressive

    # Life-size (the viewing before issue 11): there the caustic stays above the relative
    # threshold 0.5 up to the cap, which is what this allocation check needs.
    r = progressive.render(
        DATA / "hard.xml",
        threshold=0.5,
        adaptive=True,
        max_spp=512,
        viewing="life-size",
        progress=False,
        seed=2,
    )
    tiles = r.spp_map[::16, ::16]
    assert tiles.shape == (4, 8)
    # The caustic under the glass sphere (lower right) against the plainly lit far corner.
    hard = tiles[2:, 5:].max()
    assert hard == 512
    assert tiles[0, 0] * 2 <= hard
    assert r.spp < 512 and r.spp == round(r.spp_map.mean())
    assert r.tile_errors.shape == (4, 8)


def test_pooled_map_agrees_with_the_whole_frame_estimate_on_a_render(mi):
    from progressive import mitsuba as mitsuba_adapter

    renderer = mitsuba_adapter.MitsubaRenderer(mitsuba_adapter.load_scene(DATA / "small.xml"))
    first = renderer.render_pass(16, 1)
    prev, cur = first.develop(), (first + renderer.render_pass(16, 2)).develop()
    for model in ("model1", "model3"):
        kw = dict(model=model, fov_deg=40.0, luminance_scale=100.0)
        a, b = mc.prepare(cur, **kw), mc.prepare(prev, **kw)
        tiles = mc.relative_tile_error(a, b, tile_px=16)
        assert float(np.sqrt(np.mean(tiles**2))) == pytest.approx(mc.relative_error(a, b), rel=0.1)


def test_adaptive_needs_a_box_filter(mi):
    import progressive
    from progressive import mitsuba as mitsuba_adapter

    d = mitsuba_adapter.default_scene_dict(resolution=32)
    d["sensor"]["film"]["rfilter"] = {"type": "gaussian"}
    with pytest.raises(ValueError, match="needs a box reconstruction filter"):
        progressive.render(d, adaptive=True, progress=False, max_spp=32)


def test_adaptive_plugin_from_dict(mi):
    from progressive import mitsuba as mitsuba_adapter

    d = mitsuba_adapter.default_scene_dict(resolution=32)
    d["integrator"] = {
        "type": "perceptual",
        "nested": {"type": "path"},
        "threshold": 0.5,
        "max_spp": 64,
        "adaptive": True,
        "tile_px": 8,
    }
    scene = mi.load_dict(d)
    image = np.array(mi.render(scene))
    result = scene.integrator().last_result
    assert image.shape == (32, 32, 3)
    assert result.settings.adaptive and result.spp_map.shape == (32, 32)
    assert result.spp_map.min() >= 16
