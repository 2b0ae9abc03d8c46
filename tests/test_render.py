"""The controller with real Mitsuba: API, plugin (XML and dict), presets, caps, determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import progressive
from progressive import mitsuba as adapter

SCENE = Path(__file__).parent / "data" / "small.xml"


@pytest.fixture(scope="module")
def mi():
    adapter.select_variant("auto")
    return adapter._mi()


def small_dict(mi, size=32):
    d = adapter.default_scene_dict(resolution=size)
    return d


def test_render_from_xml_path_returns_a_full_result(mi):
    r = progressive.render(SCENE, preset="draft", max_spp=64, progress=False)
    assert isinstance(r, progressive.RenderResult)
    assert r.image.shape == (32, 48, 3) and r.image.dtype == np.float32
    assert r.stop_reason in ("converged", "max_spp")
    assert r.spp == r.passes[-1].spp_total <= 64
    assert sum(p.pass_spp for p in r.passes) == r.spp
    # The default viewing (issue 11): a display at 60 pixels per degree, whatever the sensor.
    assert r.settings.viewing == "display" and r.ppd == pytest.approx(60.0)
    assert r.variant.startswith(("llvm", "scalar", "cuda"))
    assert r.image.mean() > 0
    life = progressive.render(SCENE, preset="draft", viewing="life-size", max_spp=4, progress=False)
    assert life.settings.fov_deg == pytest.approx(40.0)  # fov_axis x: the sensor's own
    assert life.ppd == pytest.approx(48 / 40.0)


def test_render_from_dict_and_loaded_scene(mi):
    d = small_dict(mi)
    a = progressive.render(d, preset="draft", max_spp=16, progress=False)
    b = progressive.render(mi.load_dict(d), preset="draft", max_spp=16, progress=False)
    assert a.image.shape == b.image.shape == (32, 32, 3)
    np.testing.assert_allclose(a.image, b.image, rtol=1e-5, atol=1e-6)


def test_same_seed_same_image_other_seed_other_image(mi):
    a = progressive.render(SCENE, preset="draft", max_spp=32, seed=3, progress=False)
    b = progressive.render(SCENE, preset="draft", max_spp=32, seed=3, progress=False)
    c = progressive.render(SCENE, preset="draft", max_spp=32, seed=4, progress=False)
    np.testing.assert_array_equal(a.image, b.image)
    assert a.spp == b.spp
    assert not np.array_equal(a.image, c.image)


def test_max_spp_is_honoured(mi):
    r = progressive.render(SCENE, threshold=1e-4, max_spp=24, progress=False)
    assert r.stop_reason == "max_spp" and r.spp == 24
    assert [p.pass_spp for p in r.passes] == [2, 2, 4, 8, 8]


def test_time_limit_is_honoured(mi):
    r = progressive.render(SCENE, threshold=1e-6, max_spp=1 << 20, time_limit=1.5, progress=False)
    assert r.stop_reason == "time_limit"
    # How close to the limit is measured under load in benchmarks.time_limit, not asserted here
    # (a busy machine must not fail a test); tests/test_time_limit.py checks it on a fake clock.


def test_min_spp_is_honoured(mi):
    r = progressive.render(SCENE, threshold=10.0, min_spp=16, progress=False)
    assert r.stop_reason == "converged" and r.spp == 16


@pytest.mark.parametrize("preset", progressive.preset_names())
def test_every_preset_renders(mi, preset):
    r = progressive.render(SCENE, preset=preset, max_spp=8, min_spp=1, progress=False)
    assert r.settings.preset == preset and r.spp <= 8


def test_estimate_is_near_the_true_error(mi):
    # The doubling estimate against a 1024-spp reference, at 64 spp: within a factor 1.5 on a
    # 48 x 32 frame (it is a noisy estimate on so few pixels; the benchmarks measure it properly).
    renderer = adapter.MitsubaRenderer(adapter.load_scene(SCENE))
    ref = sum(
        (renderer.render_pass(256, 1000 + i) for i in range(4)), start=renderer.render_pass(1, 999)
    ).develop()
    r = progressive.render(SCENE, threshold=1e-6, max_spp=64, progress=False, seed=11)
    true = progressive.measure_error(r.image, ref, settings=r.settings)
    assert 1 / 1.5 < r.estimated_error / true < 1.5


def test_measure_error_needs_a_field_of_view(mi):
    # Life-size settings that were never filled in by a render (display viewing needs none).
    with pytest.raises(ValueError, match="fov_deg is 0"):
        progressive.measure_error(
            np.ones((16, 16)),
            np.ones((16, 16)),
            settings=progressive.resolve_settings(viewing="life-size"),
        )


def test_progress_callback_sees_every_pass(mi):
    events = []
    r = progressive.render(SCENE, preset="draft", max_spp=16, progress=events.append)
    assert [e.spp for e in events if not e.done] == [p.spp_total for p in r.passes]
    assert events[-1].done


def test_plugin_from_xml_runs_the_loop(mi, tmp_path):
    xml = SCENE.read_text().replace(
        '<integrator type="path">\n        <integer name="max_depth" value="$max_depth"/>\n    </integrator>',
        '<integrator type="perceptual">\n        <integrator type="path"><integer name="max_depth" value="4"/></integrator>\n'
        '        <float name="threshold" value="0.5"/>\n        <integer name="max_spp" value="16"/>\n'
        '        <string name="preset" value="draft"/>\n    </integrator>',
    )
    assert 'type="perceptual"' in xml
    path = tmp_path / "perceptual.xml"
    path.write_text(xml)
    scene = mi.load_file(str(path))
    image = np.array(mi.render(scene))
    assert image.shape == (32, 48, 3) and image.mean() > 0
    result = scene.integrator().last_result
    assert result.settings.threshold == 0.5 and result.spp <= 16


def test_plugin_from_dict_runs_the_loop(mi):
    d = small_dict(mi)
    d["integrator"] = {
        "type": "perceptual",
        "nested": {"type": "path", "max_depth": 4},
        "threshold": 0.5,
        "max_spp": 8,
    }
    scene = mi.load_dict(d)
    image = np.array(mi.render(scene, seed=5))
    assert image.shape == (32, 32, 3)
    assert scene.integrator().last_result.spp <= 8
    assert scene.integrator().last_result.seed == 5
