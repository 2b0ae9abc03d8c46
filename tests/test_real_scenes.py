"""A small real-world-style scene with every Mitsuba sampler, through the CLI and the plugin.

The scene (``tests/data/real``, written by its ``make_scene.py``) is what a user brings: a PLY
and an OBJ mesh, a rough-metal and a diffuse material, an environment map read from an EXR and a
thin-lens camera. Each sampler's copy is rendered by ``progressive render`` (a subprocess) and
by ``mi.render`` with the ``perceptual`` plugin. The independent sampler is used as is; the
others are replaced by independent samples before the first pass, said once (a warning line on
stderr, a RuntimeWarning in Python) and recorded in the result's ``notes`` and the JSON.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from metric_core import read_image

REAL = Path(__file__).parent / "data" / "real"
SAMPLERS = {
    "independent": "IndependentSampler",
    "stratified": "StratifiedSampler",
    "multijitter": "MultijitterSampler",
    "orthogonal": "OrthogonalSampler",
    "ldsampler": "LowDiscrepancySampler",
}
CLI = [sys.executable, "-m", "progressive.cli", "render"]


@pytest.fixture(scope="module")
def mi():
    from progressive.mitsuba import mitsuba_module, select_variant

    select_variant("auto")
    return mitsuba_module()


def test_committed_scene_files_are_what_the_generator_writes(tmp_path, monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_scene", REAL / "make_scene.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    monkeypatch.setattr(gen, "HERE", tmp_path)
    gen.main()
    for name in ("torus.ply", "blob.obj", *(f"{s}.xml" for s in SAMPLERS)):
        assert (tmp_path / name).read_bytes() == (REAL / name).read_bytes(), name
    np.testing.assert_array_equal(read_image(tmp_path / "sky.exr"), read_image(REAL / "sky.exr"))


@pytest.mark.parametrize("sampler", list(SAMPLERS))
def test_cli_renders_the_real_scene_with_every_sampler(tmp_path, sampler):
    out = tmp_path / f"{sampler}.exr"
    proc = subprocess.run(
        [
            *CLI,
            str(REAL / f"{sampler}.xml"),
            "-o",
            str(out),
            "--threshold",
            "0.3",
            "--max-spp",
            "16",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    image = read_image(out)
    assert image.shape == (32, 48, 3) and np.isfinite(image).all() and image.mean() > 0.05
    meta = json.loads(out.with_suffix(".json").read_text())
    if meta["settings"]["viewing"] == "life-size":
        assert meta["settings"]["fov_deg"] == pytest.approx(40, rel=1e-4)  # the thin lens's
    assert 4 <= meta["spp"] <= 16
    warned = [ln for ln in proc.stderr.splitlines() if "warning:" in ln]
    if sampler == "independent":
        assert meta["notes"] == [] and warned == []
    else:
        assert len(meta["notes"]) == 1 and SAMPLERS[sampler] in meta["notes"][0]
        assert len(warned) == 1 and SAMPLERS[sampler] in warned[0]  # said once, not per pass
        assert "replaced by independent" in warned[0]


@pytest.mark.parametrize("sampler", list(SAMPLERS))
def test_plugin_renders_the_real_scene_with_every_sampler(mi, sampler):
    scene = mi.load_file(str(REAL / f"{sampler}.xml"))
    integrator = mi.load_dict({"type": "perceptual", "threshold": 0.3, "max_spp": 16})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        image = np.array(mi.render(scene, integrator=integrator))
    result = integrator.last_result
    ours = [w for w in caught if "replaced by independent" in str(w.message)]
    assert image.shape == (32, 48, 3) and np.isfinite(image).all()
    np.testing.assert_array_equal(image, result.image)
    assert result.spp <= 16 and len(result.passes) >= 2
    if sampler == "independent":
        assert result.notes == () and ours == []
    else:
        assert len(ours) == 1 and ours[0].category is RuntimeWarning
        assert result.notes == (str(ours[0].message),)
    # The scene's own sampler count is untouched for a later plain render.
    assert scene.sensors()[0].sampler().sample_count() in (16, 25)  # orthogonal rounds to 25


@pytest.mark.parametrize("sampler", ["stratified", "ldsampler"])
def test_a_replaced_sampler_renders_the_same_image_in_expectation(mi, sampler):
    from progressive.mitsuba import MitsubaRenderer

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        replaced = MitsubaRenderer(str(REAL / f"{sampler}.xml"))
    native = MitsubaRenderer(str(REAL / "independent.xml"))
    a = replaced.render_pass(256, 1)
    b = native.render_pass(256, 2)
    np.testing.assert_array_equal(a.weight, 256)  # exactly the spp asked, any count
    np.testing.assert_array_equal(replaced.render_pass(7, 3).weight, 7)
    img_a, img_b = a.develop(), b.develop()
    # Same scene, independent estimates: the frame means agree to well within their noise.
    assert abs(img_a.mean() - img_b.mean()) < 0.02 * img_b.mean()
    # Per pixel, the difference is noise: no structure above 4 standard errors on average.
    assert np.abs(img_a - img_b).mean() < 0.1 * img_b.mean()


def _gaussian_scene(mi, sampler):
    xml = (
        (REAL / f"{sampler}.xml")
        .read_text()
        .replace('<rfilter type="box"/>', '<rfilter type="gaussian"/>')
    )
    for name in ("sky.exr", "torus.ply", "blob.obj"):
        xml = xml.replace(f'value="{name}"', f'value="{REAL / name}"')
    return mi.load_string(xml)


def test_replaced_sampler_with_a_gaussian_filter_splats_like_mitsuba(mi):
    from progressive.mitsuba import MitsubaRenderer

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        replaced = MitsubaRenderer(_gaussian_scene(mi, "stratified"))
    native = MitsubaRenderer(_gaussian_scene(mi, "independent"))
    a, b = replaced.render_pass(64, 5), native.render_pass(64, 6)
    # Each sample's weight is spread over the filter's footprint by Mitsuba's own image block,
    # the same way in both: the weight sums (about 1.56 a sample here) agree in the interior.
    wa, wb = a.weight[4:-4, 4:-4], b.weight[4:-4, 4:-4]
    assert abs(wa.mean() / wb.mean() - 1) < 0.01
    assert abs(a.develop().mean() - b.develop().mean()) < 0.03 * b.develop().mean()


def test_a_replaced_sampler_gives_the_denoiser_its_features(mi):
    # The replaced sampler's passes (per-pixel sampling) carry the albedo and normal the
    # denoiser needs, like native passes do: the two accumulated albedos agree.
    import progressive

    results = {}
    for sampler in ("stratified", "independent"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            results[sampler] = progressive.render(
                str(REAL / f"{sampler}.xml"),
                denoise="oidn",
                max_spp=32,
                threshold=0.2,
                progress=False,
            )
    a, b = results["stratified"], results["independent"]
    assert a.albedo is not None and a.normal is not None and a.denoise is not None
    assert len(a.notes) == 1 and b.notes == ()
    assert abs(a.albedo.mean() - b.albedo.mean()) < 0.02 * b.albedo.mean()
    assert np.abs(a.normal - b.normal).mean() < 0.1
