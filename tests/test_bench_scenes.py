"""The benchmark scene suite (benchmarks/scenes): every scene builds, loads and renders, the
variants do what they say, and the special scenes are what they claim to be.

Real Mitsuba renders at tiny sizes (24 x 17 and similar, a few spp), so the whole file takes a
few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import metric_core as mc
from benchmarks.scenes import DEFAULT_MAX_DEPTH, ROOM_SCENES, SCENES, VIEWS, BenchScene, scene_dict
from progressive import mitsuba as adapter

W, H = 24, 17


@pytest.fixture(scope="module", autouse=True)
def _variant():
    adapter.select_variant("auto")


def render(
    name: str, *, spp: int = 2, seed: int = 7, width: int = W, height: int = H, **variant
) -> np.ndarray:
    """One pass of a suite scene, loaded as ``progressive`` loads scenes."""
    scene = adapter.load_scene(scene_dict(name, width=width, height=height, **variant))
    return adapter.MitsubaRenderer(scene).render_pass(spp, seed).develop()


def albedo(name: str, *, seed: int = 3, width: int = 32, height: int = 23, **variant):
    return adapter.render_albedo(
        scene_dict(name, width=width, height=height, **variant), spp=4, seed=seed
    )


def mean_abs(a, b) -> float:
    return float(np.mean(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


# --- the API ---------------------------------------------------------------------------------


def test_suite_has_the_required_scenes_in_order():
    required = {
        "downlights",
        "wall_washers",
        "indirect_fluorescent",
        "cornell_box",
        "glossy_metal",
        "textured",
        "dim",
        "caustic",
    }
    assert len(SCENES) >= 8
    assert required <= set(SCENES)
    assert list(SCENES)[:3] == list(ROOM_SCENES)
    for name, s in SCENES.items():
        assert isinstance(s, BenchScene) and s.name == name
        assert s.difficulty in ("easy", "medium", "hard")
        assert s.description and "\n" not in s.description
        assert s.width > 0 and s.height > 0 and callable(s.build)
        assert s.build.__doc__ and len(s.build.__doc__) > 200, f"{name} needs a docstring"
    assert SCENES["caustic"].difficulty == "hard"
    for name in ROOM_SCENES:
        assert (SCENES[name].width, SCENES[name].height) == (128, 90)  # the paper's aspect


def test_bench_scene_is_frozen_and_checks_difficulty():
    s = SCENES["downlights"]
    with pytest.raises(AttributeError):
        s.width = 1  # type: ignore[misc]
    with pytest.raises(ValueError, match="difficulty"):
        BenchScene("x", "y", "trivial", 8, 8, lambda w, h: {})
    assert "build" not in repr(s)


@pytest.mark.parametrize("name", list(SCENES))
def test_scene_dict_is_complete(name):
    s = SCENES[name]
    d = scene_dict(name)
    assert d["type"] == "scene"
    assert d["integrator"] == {"type": "path", "max_depth": DEFAULT_MAX_DEPTH[name]}
    sensor = d["sensor"]
    assert sensor["type"] == "perspective" and sensor["fov_axis"] == "x"
    assert 10 < sensor["fov"] < 90
    film = sensor["film"]
    assert film["type"] == "hdrfilm" and film["rfilter"] == {"type": "box"}
    assert (film["width"], film["height"]) == (s.width, s.height)
    assert sensor["sampler"]["type"] == "independent"
    sized = scene_dict(name, width=40, height=30)["sensor"]["film"]
    assert (sized["width"], sized["height"]) == (40, 30)


def test_scene_dict_size_defaults_and_errors():
    film = scene_dict("downlights", width=64)["sensor"]["film"]
    assert (film["width"], film["height"]) == (64, 45)
    film = scene_dict("downlights", height=45)["sensor"]["film"]
    assert (film["width"], film["height"]) == (64, 45)
    with pytest.raises(KeyError, match="valid: downlights"):
        scene_dict("downlight")
    with pytest.raises(ValueError, match="view"):
        scene_dict("downlights", view="top")
    with pytest.raises(ValueError, match="view"):
        scene_dict("caustic", view="up")
    with pytest.raises(ValueError, match="max_depth"):
        scene_dict("downlights", max_depth=0)
    with pytest.raises(ValueError, match="camera_shift_frac"):
        scene_dict("textured", camera_shift_frac=math.nan)
    with pytest.raises(ValueError, match="width"):
        scene_dict("dim", width=0, height=10)
    with pytest.raises(TypeError):
        scene_dict("dim", colour="red")


def test_the_room_uses_the_papers_field_of_view():
    for name in ROOM_SCENES:
        r = adapter.MitsubaRenderer(scene_dict(name, width=W, height=H))
        assert r.fov_x_deg == pytest.approx(35.0)
        assert r.filter_is_box


# --- rendering -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SCENES))
def test_every_scene_renders(name):
    image = render(name)
    assert image.shape == (H, W, 3)
    assert np.isfinite(image).all()
    assert (image >= 0).all()
    assert mc.luminance(image).mean() > 1e-4
    # Not black anywhere large: at least half the pixels receive light.
    assert np.mean(mc.luminance(image) > 0) > 0.5


@pytest.mark.parametrize("name", ["downlights", "textured"])
def test_builds_are_deterministic(name):
    a, b = scene_dict(name, view="left"), scene_dict(name, view="left")
    assert repr(a) == repr(b)  # the reference cache keys on this
    assert np.array_equal(render(name, seed=11, view="left"), render(name, seed=11, view="left"))


def test_textured_key_carries_the_texture_hash():
    keys = [k for k in scene_dict("textured") if k.startswith(("back_wall_tex_", "box_tex_"))]
    assert len(keys) == 2 and keys[0].split("_")[-1] == keys[1].split("_")[-1]


@pytest.mark.parametrize("name", ["downlights", "glossy_metal"])
def test_views_differ_and_camera_shift_is_slight(name):
    views = {v: albedo(name, view=v) for v in VIEWS}
    view_diffs = [
        mean_abs(views[a], views[b])
        for a, b in [("left", "middle"), ("middle", "right"), ("left", "right")]
    ]
    assert min(view_diffs) > 0.01
    same = albedo(name, view="middle")
    assert np.array_equal(same, views["middle"])
    shifted = albedo(name, view="middle", camera_shift_frac=0.01)
    shift_diff = mean_abs(shifted, views["middle"])
    # Slight: well below a ten times larger shift (and, in the room, below a change of view).
    assert (
        0
        < shift_diff
        < 0.5 * mean_abs(albedo(name, view="middle", camera_shift_frac=0.1), views["middle"])
    )
    if name in ROOM_SCENES:
        assert shift_diff < 0.5 * min(view_diffs)
    # Shifting the camera to the right moves the content left: shifted[:, x] ~ base[:, x + d].
    lum_s, lum_b = mc.luminance(shifted), mc.luminance(views["middle"])
    assert mean_abs(lum_s[:, :-1], lum_b[:, 1:]) < mean_abs(lum_s[:, 1:], lum_b[:, :-1])


def test_max_depth_changes_the_image():
    full = mc.luminance(render("indirect_fluorescent", spp=4)).mean()
    one_bounce = mc.luminance(render("indirect_fluorescent", spp=4, max_depth=3)).mean()
    direct = mc.luminance(render("indirect_fluorescent", spp=4, max_depth=2)).mean()
    # Lit from the ceiling: direct light alone reaches almost nothing the camera sees.
    assert direct < 0.05 * full
    assert direct < one_bounce < full
    assert scene_dict("caustic", max_depth=5)["integrator"]["max_depth"] == 5


def test_dim_scene_is_dim():
    lum = mc.luminance(render("dim", spp=16, width=32, height=23)).mean()
    # About 1 cd/m^2 at 100 cd/m^2 per unit: a mean pixel near 0.01.
    assert 0.003 < lum < 0.03
    room = mc.luminance(render("downlights", spp=4, width=32, height=23)).mean()
    assert lum < 0.1 * room


def test_caustic_scene_has_a_small_bright_region():
    lum = mc.luminance(render("caustic", spp=4, width=48, height=34))
    median = float(np.median(lum))
    bright = lum > 20 * median
    assert bright.any()
    assert bright.mean() < 0.01  # a few pixels
    assert lum.max() > 100 * median


# --- the room's modelling-error variants (issue 13) ----------------------------------------------

from benchmarks.scenes import room  # noqa: E402


@pytest.mark.parametrize("name", ROOM_SCENES)
def test_neutral_model_error_is_the_unperturbed_room(name):
    # Factors of 1 and zero tilts must give the very same dict: the reference cache keys on it.
    n = room.LUMINAIRES[name]
    neutral = scene_dict(
        name,
        view="left",
        light_scale=[1.0] * n,
        aim_deg=None if name == "indirect_fluorescent" else [(0.0, 0.0)] * n,
        albedo_scale={k: 1.0 for k in room.ALBEDO},
    )
    assert repr(neutral) == repr(scene_dict(name, view="left"))


@pytest.mark.parametrize("name", ROOM_SCENES)
def test_light_scale_is_linear(name):
    # Light transport is linear in the emitters: every luminaire twice as bright, same seed,
    # gives the same image twice as bright.
    n = room.LUMINAIRES[name]
    base = render(name, spp=4)
    double = render(name, spp=4, light_scale=[2.0] * n)
    np.testing.assert_allclose(double, 2.0 * base, rtol=1e-4, atol=1e-6)
    one = render(name, spp=4, light_scale=[2.0] + [1.0] * (n - 1))
    assert mean_abs(one, base) > 0 and mean_abs(one, double) > 0


def test_emitters_keep_their_order_on_every_load():
    # Mitsuba's shape merging ordered the room's two tube lights by object address: they
    # swapped in about 1 load in 8, and the same seed then sampled the other tube (this test's
    # neighbour above failed about once in four suite runs). load_scene does not merge.
    shapes = room.LUMINAIRES["indirect_fluorescent"]
    orders = set()
    for _ in range(16):
        scene = adapter.load_scene(scene_dict("indirect_fluorescent", width=W, height=H))
        orders.add(tuple(e.get_shape().id() for e in scene.emitters()))
    assert orders == {tuple(f"tube_{i}" for i in range(shapes))}


def test_aim_and_albedo_change_the_image():
    base = render("wall_washers", spp=8)
    tilted = render("wall_washers", spp=8, aim_deg=[(2.0, -2.0)] * 6)
    assert mean_abs(tilted, base) > 0.01 * float(np.mean(base))
    darker = albedo("downlights", albedo_scale={"far_wall": 0.9})
    plain = albedo("downlights")
    assert np.all(darker <= plain + 1e-6) and float(np.sum(plain - darker)) > 0
    capped = scene_dict("downlights", albedo_scale={"ceiling": 2.0})
    assert capped["ceiling"]["bsdf"]["material"]["reflectance"]["value"] == [room.MAX_ALBEDO] * 3


@pytest.mark.parametrize(
    "variant, message",
    [
        (
            {"light_scale": [1.0] * 5},
            r"^downlights has 6 luminaires: give light_scale and aim_deg 6 "
            r"values each, got 5 and 6$",
        ),
        ({"light_scale": [1.0] * 5 + [-1.0]}, r"^light_scale must be finite and >= 0"),
        ({"aim_deg": [(0.0, float("nan"))] * 6}, r"^aim_deg must be \(x_deg, z_deg\) pairs"),
        (
            {"albedo_scale": {"wall": 1.1}},
            r"^unknown surfaces \['wall'\] in albedo_scale \(valid: ",
        ),
        ({"albedo_scale": {"floor": float("inf")}}, r"^albedo_scale values must be finite"),
    ],
)
def test_model_error_variants_are_checked(variant, message):
    with pytest.raises(ValueError, match=message):
        scene_dict("downlights", **variant)
    with pytest.raises(ValueError, match=r"^the indirect fluorescents have no aim to tilt"):
        scene_dict("indirect_fluorescent", aim_deg=[(1.0, 0.0)] * 2)
