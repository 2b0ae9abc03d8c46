"""Tests of progressive.mitsuba against the real Mitsuba (small films, low spp).

Statistical tests use fixed seeds, so they are deterministic; their tolerances are several
standard errors (or robust medians) wide so that a correct estimator passes by a large margin
and a wrong weighting (e.g. averaging developed passes with a wide filter) would not.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import progressive.mitsuba as ma
from progressive.renderer import PassSums, Renderer
from progressive.settings import DEFAULT_PRESET
from progressive.units.jod import STOP_MARGIN_JOD

REPO = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def variant():
    name, message = ma.select_variant("auto")
    # This environment ships libLLVM 23 in the venv; without a GPU, auto must find it.
    assert name in ("llvm_ad_rgb", "cuda_ad_rgb"), message
    return name


@pytest.fixture(scope="session")
def mi(variant):
    return ma._mi()


@pytest.fixture(scope="session")
def dr(variant):
    return ma._dr()


def assert_unbiased(images, reference):
    """The mean over seeds of ``images`` (k x H x W x 3) matches ``reference``.

    Pixels showing the light are left out: their partial-coverage noise is so heavy-tailed that
    a spread estimated from a dozen seeds understates it.
    """
    k = images.shape[0]
    mask = np.broadcast_to((reference.mean(-1) < 1.0)[..., None], reference.shape)
    err = images.mean(0)[mask] - reference[mask]
    se2 = images.var(0, ddof=1)[mask] / k
    z = err.mean() / math.sqrt(se2.mean() / err.size)
    assert abs(z) < 4, z
    assert abs(images.mean(0)[mask].mean() / reference[mask].mean() - 1) < 0.02


def rank_correlation(a, b):
    """Spearman correlation: robust to the few huge values near the light."""
    ra = np.argsort(np.argsort(np.ravel(a))).astype(float)
    rb = np.argsort(np.argsort(np.ravel(b))).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


def cornell(resolution=32, *, box=True):
    d = ma.default_scene_dict(resolution)
    if not box:
        d["sensor"]["film"]["rfilter"] = {"type": "gaussian"}
    return d


@pytest.fixture(scope="session")
def box_renderer(variant):
    return ma.MitsubaRenderer(cornell(32))


@pytest.fixture(scope="session")
def gauss_renderer(variant):
    return ma.MitsubaRenderer(cornell(32, box=False))


@pytest.fixture(scope="session")
def box_reference(box_renderer):
    """A 2048 spp image of the box-filtered scene: near-noiseless at 32 x 32."""
    return box_renderer.render_pass(2048, 424242).develop().astype(np.float64)


SCENE_XML = """<scene version="3.0.0">
    <default name="spp" value="4"/>
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="24"/><integer name="height" value="16"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="constant"/>
    <shape type="sphere"/>
</scene>
"""


@pytest.fixture
def scene_xml(tmp_path):
    path = tmp_path / "scene.xml"
    path.write_text(SCENE_XML)
    return path


# ----------------------------------------------------------------------------- libLLVM, variants


def test_import_does_not_import_mitsuba():
    code = (
        "import sys, progressive.mitsuba; "
        "bad = [m for m in ('mitsuba', 'drjit') if m in sys.modules]; "
        "sys.exit(1 if bad else 0)"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, timeout=60)
    assert done.returncode == 0


@pytest.mark.parametrize(
    "name, major",
    [
        ("libLLVM.so.23.1", 23),
        ("libLLVM-19.so.1", 19),
        ("libLLVM.so.19.1", 19),
        ("libLLVM-14.0.6.so.1", 14),
        ("libLLVM-15.so", 15),
        ("libLLVM-17.so", 17),
        ("libLLVM.so.16", 16),
        ("libLLVMSupport.so.19", None),
        ("libfoo.so", None),
    ],
)
def test_parse_llvm_major(name, major):
    assert ma.parse_llvm_major(name) == major


def test_parse_llvm_major_unversioned_in_llvm_dir(tmp_path):
    d = tmp_path / "llvm-18" / "lib"
    d.mkdir(parents=True)
    (d / "libLLVM.so").write_bytes(b"")
    assert ma.parse_llvm_major(d / "libLLVM.so") == 18


def test_find_libllvm_finds_the_venv_library(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    lib = ma.find_libllvm()
    assert lib is not None
    assert os.path.realpath(lib).startswith(os.path.realpath(sys.prefix))
    assert ma.parse_llvm_major(lib) >= ma.MIN_LLVM_MAJOR


def test_find_libllvm_rejects_llvm_15(tmp_path, monkeypatch):
    fake = tmp_path / "libLLVM.so.15"
    fake.write_bytes(b"not a library")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(fake))
    found = ma.find_libllvm()
    assert found is not None and found != str(fake)
    assert ma.find_libllvm([tmp_path]) is None
    good = tmp_path / "libLLVM-19.so.1"
    good.write_bytes(b"")
    assert ma.find_libllvm([tmp_path]) == str(good)
    assert ma.find_libllvm([tmp_path], min_major=20) is None


FALLBACK_SCRIPT = r"""
import numpy as np
import progressive.mitsuba as ma

ma.backend.find_libllvm = lambda *args, **kwargs: None   # as on a machine without LLVM >= 16
name, message = ma.select_variant("auto")
assert name == "scalar_rgb", name
assert "karellen-llvm-core" in message and "libllvm19" in message, message
for bad in ("llvm_ad_rgb", "cuda_ad_rgb"):
    try:
        ma.select_variant(bad)
    except ValueError as exc:
        assert bad in str(exc)
    else:
        assert bad.startswith("cuda"), bad   # only a machine with a GPU gets here
        ma.select_variant("scalar_rgb")
r = ma.MitsubaRenderer(ma.default_scene_dict(6))
assert (r.render_pass(2, 1).weight == 2).all()
sums = r.render_pixels(np.array([3, 20]), np.array([2, 0]), 1)
assert sums.weight.ravel()[3] == 2 and sums.weight.sum() == 2
print("ok")
"""


def test_scalar_fallback_without_llvm():
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")
    done = subprocess.run(
        [sys.executable, "-c", FALLBACK_SCRIPT],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-2000:]


def test_select_variant_auto_is_stable(variant):
    assert ma.select_variant("auto") == (variant, None)
    assert ma.select_variant() == (variant, None)
    assert ma.select_variant(variant) == (variant, None)


def test_select_variant_unknown_names_closest(variant):
    with pytest.raises(ValueError, match="did you mean 'llvm_ad_rgb'") as info:
        ma.select_variant("llvm_ad_rbg")
    assert "scalar_rgb" in str(info.value)
    with pytest.raises(TypeError):
        ma.select_variant(3)
    assert ma.select_variant() == (variant, None)


def test_mitsuba_version(variant):
    assert ma.mitsuba_version().startswith("3.")


# ----------------------------------------------------------------------------- scene loading


def test_parse_defines():
    assert ma.parse_defines(["spp=16", "name=a=b", "empty="]) == {
        "spp": "16",
        "name": "a=b",
        "empty": "",
    }
    assert ma.parse_defines(None) == {}
    for bad in ("xyz", "=3", "a b=1"):
        with pytest.raises(ValueError, match="bad -D"):
            ma.parse_defines([bad])


def test_load_scene_dict_path_and_scene(mi, scene_xml):
    from_dict = ma.load_scene(cornell(16))
    assert isinstance(from_dict, mi.Scene)
    assert ma.load_scene(from_dict) is from_dict
    from_file = ma.load_scene(scene_xml)
    assert isinstance(from_file, mi.Scene)
    assert from_file.sensors()[0].sampler().sample_count() == 4
    defined = ma.load_scene(str(scene_xml), defines={"spp": "7"})
    assert defined.sensors()[0].sampler().sample_count() == 7


def test_load_scene_errors(variant, tmp_path, scene_xml):
    missing = tmp_path / "nope.xml"
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        ma.load_scene(missing)
    broken = tmp_path / "broken.xml"
    broken.write_text('<scene version="3.0.0"><shape type="sphere"></scene>')
    with pytest.raises(ValueError, match=r"could not load scene .*broken.xml.*mismatch") as info:
        ma.load_scene(broken)
    assert "\n" not in str(info.value) and len(str(info.value)) < 400
    unknown = tmp_path / "unknown.xml"
    unknown.write_text('<scene version="3.0.0"><shape type="sphre"/></scene>')
    with pytest.raises(ValueError, match="sphre"):
        ma.load_scene(unknown)
    with pytest.raises(ValueError, match=r"-D sppp.*no such parameter.*uses: spp"):
        ma.load_scene(scene_xml, defines={"sppp": "3"})
    with pytest.raises(ValueError, match=r"^-D optimize: Mitsuba's loader takes this name"):
        ma.load_scene(scene_xml, defines={"optimize": "true"})
    with pytest.raises(ValueError, match="could not load scene dict"):
        ma.load_scene({"type": "scene", "s": {"type": "sphere", "radius": "x"}})
    with pytest.raises(ValueError, match="not a scene"):
        ma.load_scene({"type": "sphere"})
    with pytest.raises(TypeError):
        ma.load_scene(42)


def test_default_scene_dict(mi):
    d = ma.default_scene_dict(48)
    assert d["sensor"]["film"]["width"] == d["sensor"]["film"]["height"] == 48
    assert d["sensor"]["film"]["rfilter"] == {"type": "box"}
    assert d["sensor"]["sampler"]["type"] == "independent"
    with pytest.raises(ValueError):
        ma.default_scene_dict(0)


# ----------------------------------------------------------------------------- field of view


def perspective_scene(fov_axis, width=48, height=32, fov=40.0, **film_extra):
    return {
        "type": "scene",
        "integrator": {"type": "path"},
        "sensor": {
            "type": "perspective",
            "fov": fov,
            "fov_axis": fov_axis,
            "film": {
                "type": "hdrfilm",
                "width": width,
                "height": height,
                "rfilter": {"type": "box"},
                **film_extra,
            },
        },
    }


@pytest.mark.parametrize("axis", ["x", "y", "smaller", "larger", "diagonal"])
def test_fov_x_matches_mitsuba(variant, axis):
    r = ma.MitsubaRenderer(perspective_scene(axis))
    expected = ma.fov_x_deg_from_axis(40.0, axis, 48, 32)
    assert r.fov_x_deg == pytest.approx(expected, rel=1e-5)


def test_fov_x_conversion_values():
    y_to_x = math.degrees(2 * math.atan(math.tan(math.radians(20)) * 1.5))
    assert ma.fov_x_deg_from_axis(40, "x", 48, 32) == 40
    assert ma.fov_x_deg_from_axis(40, "y", 48, 32) == pytest.approx(y_to_x)
    assert ma.fov_x_deg_from_axis(40, "smaller", 48, 32) == pytest.approx(y_to_x)  # y is smaller
    assert ma.fov_x_deg_from_axis(40, "smaller", 32, 48) == 40  # portrait: x is smaller
    assert ma.fov_x_deg_from_axis(40, "larger", 48, 32) == 40
    with pytest.raises(ValueError):
        ma.fov_x_deg_from_axis(40, "z", 48, 32)


def test_fov_of_crop_and_orthographic(variant):
    cropped = ma.MitsubaRenderer(perspective_scene("x", crop_width=24, crop_offset_x=12))
    assert (cropped.width, cropped.height) == (24, 32)
    half = math.degrees(2 * math.atan(math.tan(math.radians(20)) * 0.5))
    assert cropped.fov_x_deg == pytest.approx(half, rel=1e-5)
    ortho = perspective_scene("x")
    ortho["sensor"] = {"type": "orthographic", "film": ortho["sensor"]["film"]}
    assert ma.MitsubaRenderer(ortho).fov_x_deg is None


# ----------------------------------------------------------------------------- render_pass


def test_renderer_attributes(box_renderer, gauss_renderer, variant):
    assert isinstance(box_renderer, Renderer)
    assert (box_renderer.width, box_renderer.height, box_renderer.channels) == (32, 32, 3)
    assert box_renderer.variant == variant
    assert box_renderer.filter_is_box and not gauss_renderer.filter_is_box
    assert box_renderer.fov_x_deg == pytest.approx(39.3077, rel=1e-4)


def test_render_pass_gives_exactly_the_spp_asked(box_renderer):
    sampler = box_renderer.sensor.sampler()
    before = sampler.sample_count()
    for spp in (4, 1, 3, 4):
        sums = box_renderer.render_pass(spp, seed=spp)
        assert isinstance(sums, PassSums)
        assert sums.weighted.shape == (32, 32, 3) and sums.weight.shape == (32, 32)
        assert sums.weighted.dtype == np.float64 and sums.weight.dtype == np.float64
        np.testing.assert_array_equal(sums.weight, spp)
    # The override must not leak into a later plain mi.render(scene).
    assert sampler.sample_count() == before
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError):
            box_renderer.render_pass(bad, 0)


def test_render_pass_with_gaussian_spreads_weight(gauss_renderer, mi):
    # Not mi.render(seed=3)'s random numbers (a non-box pass is traced, then splatted class by
    # class, for bit-reproducibility): the same estimator, tested in test_splat.py.
    ref = np.array(mi.render(gauss_renderer.scene, spp=8, seed=3))
    sums = gauss_renderer.render_pass(8, seed=3)
    assert sums.develop().shape == ref.shape
    assert abs(sums.develop().mean() / ref.mean() - 1) < 0.05
    # The gaussian spreads each sample's unit weight over neighbours: not an integer count.
    assert not np.allclose(sums.weight, np.round(sums.weight))
    # Mitsuba's gaussian is not normalised, but total weight still grows with the sample count.
    longer = gauss_renderer.render_pass(16, seed=4)
    assert longer.weight.mean() / sums.weight.mean() == pytest.approx(2.0, rel=0.03)


def test_render_pass_sums_of_two_passes_equal_one_longer_pass(gauss_renderer):
    """Two 8 spp passes, added as raw sums, are distributed like one 16 spp pass."""
    r = gauss_renderer
    k = 12
    reference = r.render_pass(1024, 777).develop().astype(np.float64)
    two = np.stack(
        [(r.render_pass(8, 2 * i) + r.render_pass(8, 2 * i + 1)).develop() for i in range(k)]
    ).astype(np.float64)
    one = np.stack([r.render_pass(16, 1000 + i).develop() for i in range(k)]).astype(np.float64)
    # Means: the filter correlates neighbouring pixels, so a per-pixel z (assert_unbiased)
    # understates the spread of a frame average. Each image is one independent draw: compare
    # the two sets' frame means over the unlit pixels with Welch's t, whose spread is measured.
    unlit = reference.mean(-1) < 1.0
    m_two, m_one = two[:, unlit].mean((1, 2)), one[:, unlit].mean((1, 2))
    t = (m_two.mean() - m_one.mean()) / math.sqrt(m_two.var(ddof=1) / k + m_one.var(ddof=1) / k)
    assert abs(t) < 4, t
    for images in (two, one):
        assert abs(images[:, unlit].mean() / reference[unlit].mean() - 1) < 0.02
    # Variance: per-pixel variances agree (median of the ratio of two F(11, 11) samples is 1).
    var_two, var_one = two.var(0, ddof=1), one.var(0, ddof=1)
    ok = (var_one > 0) & (var_two > 0)
    ratio = np.median(var_two[ok] / var_one[ok])
    assert 0.85 < ratio < 1.18, ratio


def test_seeds_give_independent_passes(box_renderer, box_reference):
    a = box_renderer.render_pass(4, 11)
    again = box_renderer.render_pass(4, 11)
    b = box_renderer.render_pass(4, 12)
    np.testing.assert_array_equal(a.weighted, again.weighted)
    assert not np.array_equal(a.weighted, b.weighted)
    big = box_renderer.render_pass(4, 2**40 + 11)  # large Python ints are accepted
    noise = [(s.develop() - box_reference).ravel() for s in (a, b, big)]
    assert abs(rank_correlation(noise[0], noise[1])) < 0.1
    assert abs(rank_correlation(noise[0], noise[2])) < 0.1
    assert rank_correlation(noise[0], (again.develop() - box_reference)) == pytest.approx(1.0)


# ----------------------------------------------------------------------------- render_pixels


def test_render_pixels_equals_render_pass_in_stream_zero(box_renderer):
    """Same sampler seed and sample layout as Mitsuba's own render: the same samples."""
    n = 32 * 32
    via_pixels = box_renderer._render_pixels_u32(np.arange(n), np.full(n, 4), 5)
    via_pass = box_renderer.render_pass(4, 5)
    np.testing.assert_array_equal(via_pixels.weight, via_pass.weight)
    np.testing.assert_allclose(via_pixels.weighted, via_pass.weighted, rtol=1e-5, atol=1e-5)


def test_render_pixels_bias_and_variance(box_renderer, box_reference):
    r = box_renderer
    n, k, spp = 32 * 32, 16, 4
    all_pixels = np.arange(n)
    pixels = np.stack(
        [r.render_pixels(all_pixels, np.full(n, spp), i).develop() for i in range(k)]
    ).astype(np.float64)
    passes = np.stack([r.render_pass(spp, 500 + i).develop() for i in range(k)]).astype(np.float64)
    assert_unbiased(pixels, box_reference)
    var_px, var_rp = pixels.var(0, ddof=1), passes.var(0, ddof=1)
    ok = (var_px > 0) & (var_rp > 0)
    median_ratio = np.median(var_px[ok] / var_rp[ok])
    assert 0.85 < median_ratio < 1.18, median_ratio
    # Pooled over the pixels off the light (whose coverage noise is too heavy-tailed to pool).
    off_light = np.broadcast_to((box_reference.mean(-1) < 1.0)[..., None], var_px.shape)
    assert 0.8 < var_px[off_light].mean() / var_rp[off_light].mean() < 1.25
    # Independent of render_pass with the same seed.
    noise_px = r.render_pixels(all_pixels, np.full(n, spp), 9).develop() - box_reference
    noise_rp = r.render_pass(spp, 9).develop() - box_reference
    assert abs(rank_correlation(noise_px, noise_rp)) < 0.1


def test_render_pixels_subset_repeats_and_zero_spp(box_renderer):
    r = box_renderer
    sums = r.render_pixels(np.array([396, 7, 7, 100, 1023]), np.array([3, 0, 2, 1, 0]), 1)
    expected = np.zeros(32 * 32)
    expected[[396, 7, 100]] = [3, 2, 1]
    np.testing.assert_array_equal(sums.weight.ravel(), expected)
    weighted = sums.weighted.reshape(-1, 3)
    assert np.all(weighted[expected == 0] == 0)
    assert weighted[396].sum() > 0  # pixel (12, 12) sees the lit back wall
    empty = r.render_pixels(np.array([], dtype=np.int64), np.array([], dtype=np.int64), 0)
    assert not empty.weight.any() and not empty.weighted.any()
    one = r.render_pixels(np.array([528]), np.array([1]), 2)
    assert one.weight.sum() == 1


def test_render_pixels_in_several_launches(box_renderer, box_reference, monkeypatch):
    """Large requests are cut into launches at pixel boundaries, with the same result."""
    monkeypatch.setattr(ma.pixels, "_MAX_SAMPLES_PER_LAUNCH", 700)
    n, k = 32 * 32, 8
    spp = np.full(n, 4)
    spp[100] = 900  # more than one launch holds: goes alone
    first = box_renderer.render_pixels(np.arange(n), spp, 0)
    np.testing.assert_array_equal(first.weight.ravel(), spp)
    images = np.stack(
        [box_renderer.render_pixels(np.arange(n), np.full(n, 4), i).develop() for i in range(k)]
    ).astype(np.float64)
    assert_unbiased(images, box_reference)


def test_render_pixels_input_errors(box_renderer, gauss_renderer, variant):
    r = box_renderer
    with pytest.raises(ValueError, match="out of range"):
        r.render_pixels(np.array([1024]), np.array([1]), 0)
    with pytest.raises(ValueError, match=">= 0"):
        r.render_pixels(np.array([1]), np.array([-1]), 0)
    with pytest.raises(ValueError, match="equal length"):
        r.render_pixels(np.array([1, 2]), np.array([1]), 0)
    with pytest.raises(ValueError, match="integers"):
        r.render_pixels(np.array([1.5]), np.array([1]), 0)
    with pytest.raises(ValueError, match="box reconstruction filter"):
        gauss_renderer.render_pixels(np.array([1]), np.array([1]), 0)
    lenient = ma.MitsubaRenderer(gauss_renderer.scene, treat_filter_as_box=True)
    assert lenient.render_pixels(np.array([1]), np.array([2]), 0).weight.sum() == 2


def test_render_pixels_compiles_once(box_renderer, dr):
    """Different subsets and sample counts reuse one kernel (no per-call compilation)."""
    rng = np.random.default_rng(3)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clears
        box_renderer.render_pixels(np.arange(1024), np.full(1024, 2), 0)
        first = {k["hash"] for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT}
        later = set()
        for i, n in enumerate([1, 2, 3, 17, 300, 1024]):
            pixels = rng.choice(1024, n, replace=False)
            box_renderer.render_pixels(pixels, rng.integers(1, 9, n), i + 1)
            later |= {k["hash"] for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT}
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert later <= first, (first, later)


# ----------------------------------------------------------------------------- albedo


def test_render_albedo(variant):
    albedo = ma.render_albedo(cornell(16), spp=8, seed=1)
    assert albedo.shape == (16, 16, 3) and albedo.dtype == np.float32
    assert 0 <= albedo.min() and albedo.max() <= 1
    # The centre of the Cornell box image is its white back wall.
    np.testing.assert_allclose(albedo[8, 8], [0.885809, 0.698859, 0.666422], atol=0.02)


# ----------------------------------------------------------------------------- plugin


@dataclass(frozen=True)
class FakeResult:
    image: np.ndarray

    def film_image(self):
        return self.image, ("R", "G", "B")


@pytest.fixture
def fake_api(monkeypatch):
    """Stand-in for the loop entry the plugin calls: one pass of max_spp (default 4) samples."""
    calls = []

    def render_renderer(renderer, *, preset=None, seed=0, overrides=None, live_name=""):
        calls.append(
            {
                "renderer": renderer,
                "preset": preset,
                "seed": seed,
                "overrides": dict(overrides or {}),
                "live_name": live_name,
            }
        )
        spp = (overrides or {}).get("max_spp", 4)
        return FakeResult(renderer.render_pass(spp, seed).develop())

    monkeypatch.setattr(ma.plugin, "render_renderer", render_renderer)
    return calls


def test_plugin_from_dict_with_mi_render(mi, fake_api):
    d = cornell(16)
    d["integrator"] = {
        "type": "perceptual",
        "nested": {"type": "path", "max_depth": 2},
        "threshold": 0.05,
        "preset": "draft",
        "min_spp": 2,
        "max_spp": 8,
        "ppd": 30,
        "schedule": "doubling",
    }
    scene = ma.load_scene(d)
    integrator = scene.integrator()
    assert isinstance(integrator, ma.plugin_class())
    image = mi.render(scene, seed=3)
    assert isinstance(image, mi.TensorXf) and image.shape == (16, 16, 3)
    call = fake_api[-1]
    assert call["preset"] == "draft" and call["seed"] == 3
    assert call["live_name"] == "mi.render"  # its image's name in the live view
    # The plugin hands its parameters on as they are; the rule "a ppd means a display" is the
    # settings' (Settings.from_layers), for every entry point.
    assert call["overrides"] == {
        "threshold": 0.05,
        "min_spp": 2,
        "max_spp": 8,
        "ppd": 30.0,
        "schedule": "doubling",
    }
    assert call["renderer"].integrator is integrator.nested
    assert integrator.last_result is not None
    # The passes ran with the nested integrator (max_depth 2), not a default path tracer.
    direct = ma.MitsubaRenderer(scene, integrator=integrator.nested).render_pass(8, 3)
    np.testing.assert_allclose(np.array(image), direct.develop(), rtol=1e-5, atol=1e-6)
    # mi.render(spp=N) caps the samples; a JIT seed is turned into an int.
    mi.render(scene, seed=mi.UInt32(5), spp=2)
    assert fake_api[-1]["overrides"]["max_spp"] == 2 and fake_api[-1]["seed"] == 5


def test_plugin_from_xml_file(mi, fake_api, tmp_path):
    xml = SCENE_XML.replace(
        '<integrator type="path"><integer name="max_depth" value="3"/></integrator>',
        '<integrator type="perceptual"><integrator type="path"/>'
        '<float name="threshold" value="0.1"/><integer name="max_spp" value="4"/>'
        '<float name="time_limit" value="2.5"/><string name="model" value="model1"/>'
        "</integrator>",
    )
    path = tmp_path / "perceptual.xml"
    path.write_text(xml)
    scene = ma.load_scene(path)
    image = mi.render(scene)
    assert image.shape == (16, 24, 3)
    call = fake_api[-1]
    # No preset in the scene: the default one, named (what render_renderer would take).
    assert call["preset"] == DEFAULT_PRESET
    assert call["overrides"] == {
        "threshold": 0.1,
        "max_spp": 4,
        "time_limit_s": 2.5,
        "model": "model1",
    }
    assert type(scene.integrator().nested).__name__ != "PerceptualIntegrator"


def test_plugin_defaults_and_errors(mi, variant):
    ma.register_plugin()
    ma.register_plugin()  # idempotent
    d = cornell(8)
    d["integrator"] = {"type": "perceptual"}
    integrator = ma.load_scene(d).integrator()
    assert "PathIntegrator" in str(integrator.nested) and integrator.overrides == {}
    # A renderer built on a scene whose integrator is perceptual uses the wrapped one.
    assert ma.MitsubaRenderer(d).integrator is not None
    for bad, match in [
        ({"threshhold": 0.1}, "did you mean 'threshold'"),
        ({"min_spp": 2.5}, "perceptual: 'min_spp' must be int, got 2.5"),
        ({"threshold": -1.0}, "perceptual: threshold must be positive"),
        ({"min_spp": 8, "max_spp": 4}, "perceptual: min_spp .8. is larger than max_spp .4."),
        ({"a": {"type": "path"}, "b": {"type": "path"}}, "one nested"),
    ]:
        d["integrator"] = {"type": "perceptual", **bad}
        with pytest.raises(ValueError, match=match):
            ma.load_scene(d)


def test_plugin_with_the_real_api(mi):
    """The plugin's parameter names reach progressive's Settings (time_limit, ppd mapped)."""
    d = cornell(16)
    d["integrator"] = {
        "type": "perceptual",
        "threshold": 0.5,
        "max_spp": 4,
        "min_spp": 2,
        "time_limit": 30.0,
        "ppd": 40.0,
        "preset": "draft",
    }
    scene = ma.load_scene(d)
    image = np.array(mi.render(scene, seed=2))
    assert image.shape == (16, 16, 3) and image.mean() > 0
    settings = scene.integrator().last_result.settings
    assert settings.time_limit_s == 30.0 and settings.viewing == "display"
    assert settings.ppd == 40.0 and settings.preset == "draft"


def test_plugin_quality_and_unit_reach_the_settings(mi):
    """``quality`` (JOD) is the jod unit's target; a ``threshold`` with ``unit`` keeps it."""
    d = cornell(16)
    d["integrator"] = {"type": "perceptual", "quality": 9.5, "max_spp": 4, "min_spp": 2}
    scene = ma.load_scene(d)
    mi.render(scene, seed=1)
    s = scene.integrator().last_result.settings
    assert (s.unit, s.quality, s.viewing, s.ppd) == ("jod", 9.5, "display", 60.0)
    assert s.threshold == 9.5 + STOP_MARGIN_JOD  # the quality and the jod unit's margin
    d["integrator"] = {
        "type": "perceptual",
        "threshold": 3.0,
        "unit": "visibility",
        "max_spp": 4,
        "min_spp": 2,
    }
    scene = ma.load_scene(d)
    mi.render(scene, seed=1)
    s = scene.integrator().last_result.settings
    assert (s.unit, s.quality, s.threshold) == ("visibility", 0.0, 3.0)


API_FALLBACK_SCRIPT = r"""
import json, sys, warnings
import progressive
import progressive.mitsuba as ma

ma.backend.find_libllvm = lambda *args, **kwargs: None   # as on a machine without LLVM >= 16
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    result = progressive.render(sys.argv[1], max_spp=2, min_spp=1, progress=False)
print(json.dumps({"variant": result.variant, "notes": list(result.notes),
                  "warnings": [str(w.message) for w in seen if w.category is RuntimeWarning],
                  "where": [w.filename for w in seen if w.category is RuntimeWarning]}))
"""


def test_the_apis_scalar_fallback_reaches_the_caller():
    # As the CLI prints it: a warning, and the first of the result's notes (issue 21).
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")
    scene = Path(__file__).parent / "data" / "small.xml"
    done = subprocess.run(
        [sys.executable, "-c", API_FALLBACK_SCRIPT, str(scene)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.splitlines()[-1])
    assert out["variant"] == "scalar_rgb"
    assert out["notes"][0].startswith("Mitsuba is using the slow 'scalar_rgb' variant")
    assert out["warnings"] == [out["notes"][0]]
    assert out["where"] == ["<string>"]  # the caller's line, not the library's


def _scene_with_an_include(folder):
    """``main.xml`` (the test scene) including ``part.xml``, whose sphere's radius is ``$r``
    (default 0.5): a parameter used only in an included file."""
    (folder / "part.xml").write_text(
        '<scene version="3.0.0"><shape type="sphere"><float name="radius" value="$r"/>'
        "</shape></scene>"
    )
    main = folder / "main.xml"
    main.write_text(
        SCENE_XML.replace(
            "</scene>", '<default name="r" value="0.5"/><include filename="part.xml"/></scene>'
        )
    )
    return main


def test_a_define_is_checked_in_every_file_the_scene_reads(variant, tmp_path):
    # Found through Mitsuba's parser (the files it reads), not its message: a parameter used
    # only in an included file is one the scene has.
    main = _scene_with_an_include(tmp_path)
    scene = ma.load_scene(main, defines={"r": "0.25"})
    assert len(scene.shapes()) >= 2
    with pytest.raises(
        ValueError,
        match=r"^-D bogus, rr: scene .*main.xml has no such "
        r"parameter",
    ):
        ma.load_scene(main, defines={"r": "0.25", "rr": "1", "bogus": "2"})


CHECK_SCENE_SCRIPT = r"""
import json, sys
import progressive.mitsuba as ma
problems = {}
for name, defines in [("good", {"r": "0.25"}), ("value", {"r": "wide"}), ("unused", {"q": "1"})]:
    try:
        ma.check_scene_file(sys.argv[1], defines)
        problems[name] = None
    except ValueError as exc:
        problems[name] = str(exc)
try:
    ma.check_scene_file(sys.argv[2])
    problems["plugin"] = None
except ValueError as exc:
    problems["plugin"] = str(exc)
import mitsuba
print(json.dumps({"problems": problems, "variant": mitsuba.variant()}))
"""


def test_a_scene_file_is_checked_by_the_parser_without_a_variant(tmp_path):
    # What a batch does before any job renders: a value the included file's <float> cannot
    # take and an unused define are refused; a plugin Mitsuba does not know is the loader's
    # to find (nothing is made); and no variant is set in the checking process.
    main = _scene_with_an_include(tmp_path)
    plugin = tmp_path / "plugin.xml"
    plugin.write_text('<scene version="3.0.0"><shape type="no_such_plugin"/></scene>')
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run(
        [sys.executable, "-c", CHECK_SCENE_SCRIPT, str(main), str(plugin)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.splitlines()[-1])
    problems = out["problems"]
    assert problems["good"] is None and problems["plugin"] is None
    assert problems["value"].startswith(f"could not load scene {main}: ")
    assert 'could not parse floating point value "wide"' in problems["value"]
    assert "part.xml" in problems["value"] and "\n" not in problems["value"]
    assert problems["value"].endswith("; -D r=wide")  # the defines given, for the fix
    assert problems["unused"].startswith(f"-D q: scene {main} has no such parameter")
    assert out["variant"] is None
