"""What the ``perceptual`` plugin says about itself: the preset the run actually uses."""

from __future__ import annotations

import pytest

import progressive.mitsuba as ma


@pytest.fixture(scope="module")
def mi():
    ma.select_variant("auto")
    return ma.mitsuba_module()


def _scene(**params):
    d = ma.default_scene_dict(resolution=16)
    d["integrator"] = {"type": "perceptual", "max_spp": 4, **params}
    return ma.load_scene(d)


def test_to_string_names_the_default_preset_before_and_after_a_run(mi):
    scene = _scene()
    assert "preset='preview'" in str(scene.integrator())
    mi.render(scene)
    assert "preset='preview'" in str(scene.integrator())
    assert scene.integrator().last_result.settings.preset == "preview"


def test_to_string_names_the_preset_given(mi):
    scene = _scene(preset="DRAFT")  # names match case-insensitively; the run says the real one
    mi.render(scene)
    text = str(scene.integrator())
    assert "preset='draft'" in text and "max_spp=4" in text
