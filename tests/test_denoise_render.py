"""Denoised renders end to end: real Mitsuba (feature buffers from the aov integrator), real OIDN,
real EXR files, the CLI as a subprocess, and its bad inputs (one line, exit code 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_errors import one_line_error

from metric_core import read_image

pytest.importorskip("pyoidn", reason="needs pyoidn (pip install pyoidn)")

SCENE = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli", "render"]


def run_cli(*args, env=None, timeout=180):
    return subprocess.run(
        [*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env
    )


@pytest.fixture(scope="module")
def mi_renderer():
    from progressive import mitsuba as adapter

    adapter.select_variant("auto")
    return adapter


def test_feature_buffers_come_with_the_same_samples(mi_renderer):
    adapter = mi_renderer
    r = adapter.MitsubaRenderer(adapter.load_scene(str(SCENE)))
    plain = r.render_pass(4, 7)
    r.enable_features()
    sums = r.render_pass(4, 7)
    # The aov integrator wraps the same integrator: the same seed gives the same colour.
    np.testing.assert_allclose(sums.weighted, plain.weighted, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(sums.weight, plain.weight)
    albedo, normal = (sums + r.render_pass(4, 8)).develop_features()
    assert albedo.shape == normal.shape == (32, 48, 3)
    # The red sphere's albedo (0.7, 0.3, 0.2) is in the frame, and the floor faces up (+y).
    assert np.isclose(albedo.reshape(-1, 3), [0.7, 0.3, 0.2], atol=0.02).all(-1).any()
    assert normal[-1, :, 1].mean() > 0.9


@pytest.mark.slow
def test_render_with_denoise_returns_the_denoised_frame(mi_renderer):
    import progressive

    kw = dict(
        preset="preview",
        viewing="display",
        ppd=30.0,
        threshold=0.08,
        max_spp=256,
        progress=False,
        seed=2,
    )
    plain = progressive.render(str(SCENE), **kw)
    den = progressive.render(str(SCENE), denoise="oidn", **kw)
    assert den.noisy_image.shape == den.image.shape == (32, 48, 3)
    assert den.denoise["denoiser"] == "oidn" and den.denoise["version"]
    assert den.denoise["settings"]["hdr"] is True and den.denoise["seconds"] > 0
    assert den.settings.denoise == "oidn" and plain.denoise is None
    if den.denoise["output"] == "denoised":
        assert not np.array_equal(den.image, den.noisy_image)
    assert den.spp <= plain.spp


@pytest.mark.slow
def test_cli_denoise_writes_denoised_noisy_and_aux(tmp_path):
    out = tmp_path / "d.exr"
    proc = run_cli(
        SCENE,
        "-o",
        out,
        "--denoise",
        "oidn",
        "--aux",
        "--max-spp",
        16,
        "--ppd",
        30,
        "--plot",
        "-q",
        "--unit",
        "visibility",
    )
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["denoise"]["denoiser"] == "oidn" and meta["settings"]["denoise"] == "oidn"
    assert set(meta["files"]) == {"noisy", "albedo", "normal"}
    for kind in ("noisy", "albedo", "normal"):
        assert read_image(out.with_suffix(f".{kind}.exr")).shape == (32, 48, 3)
    image, noisy = read_image(out), read_image(out.with_suffix(".noisy.exr"))
    assert image.shape == (32, 48, 3) and np.isfinite(image).all()
    if meta["denoise"]["output"] == "denoised":
        assert not np.array_equal(image, noisy)
    assert out.with_suffix(".png").stat().st_size > 1000
    # In the visibility unit, the preset's JOD target holds the denoised frame to the stricter
    # denoised table, and the summary line says so (the jod unit judges the denoised frame's
    # JOD itself: tests/test_jod_stop.py).
    den = meta["denoise"]
    assert den["margin"] > 1.0
    assert den["threshold"] == pytest.approx(meta["settings"]["threshold"] / den["margin"])
    assert f"the denoised frame {den['threshold']:.4g}" in proc.stderr


def test_cli_refuses_adaptive_with_denoise(tmp_path):
    one_line_error(
        run_cli(SCENE, "-o", tmp_path / "a.exr", "--denoise", "oidn", "--adaptive"),
        "adaptive = true cannot be combined with denoise",
    )


def test_cli_names_the_fix_when_pyoidn_is_missing(tmp_path):
    # A directory whose pyoidn module fails to import, first on the path.
    blocker = tmp_path / "block"
    blocker.mkdir()
    (blocker / "pyoidn.py").write_text("raise ImportError('blocked for the test')\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(blocker)}
    proc = run_cli(SCENE, "-o", tmp_path / "a.exr", "--denoise", "oidn", env=env)
    one_line_error(proc, "pip install pyoidn")
    assert not (tmp_path / "a.exr").exists()


def test_cli_refuses_a_scene_without_surfaces(tmp_path):
    scene = tmp_path / "empty.xml"
    scene.write_text("""<scene version="3.0.0">
        <integrator type="path"/>
        <sensor type="perspective">
            <film type="hdrfilm"><integer name="width" value="16"/>
                <integer name="height" value="16"/><rfilter type="box"/></film>
        </sensor>
        <emitter type="constant"/>
    </scene>""")
    one_line_error(
        run_cli(scene, "-o", tmp_path / "e.exr", "--denoise", "oidn"), "the scene has no shapes"
    )
    assert not (tmp_path / "e.exr").exists()


@pytest.mark.slow
def test_plugin_denoise_property(mi_renderer, tmp_path):
    mi = mi_renderer._mi()
    import progressive

    progressive.register()
    xml = (
        SCENE.read_text()
        .replace(
            '<integrator type="path">',
            '<integrator type="perceptual"><string name="denoise" value="oidn"/>'
            '<integer name="max_spp" value="16"/><integrator type="path">',
        )
        .replace("</integrator>", "</integrator></integrator>", 1)
    )
    path = tmp_path / "plugin.xml"
    path.write_text(xml)
    scene = mi.load_file(str(path))
    image = np.array(mi.render(scene))
    result = scene.integrator().last_result
    assert result.settings.denoise == "oidn" and result.denoise["denoiser"] == "oidn"
    np.testing.assert_allclose(image, result.image, rtol=1e-6)


@pytest.mark.slow
def test_denoise_with_a_gaussian_filter(mi_renderer):
    """Feature buffers are raw weighted sums too, so a non-box filter develops them right."""
    import progressive

    scene = mi_renderer.default_scene_dict(48)
    film = scene["sensor"]["film"]
    film["rfilter"] = {"type": "gaussian"}
    r = progressive.render(
        scene, denoise="oidn", viewing="display", ppd=60.0, max_spp=16, progress=False
    )
    assert np.isfinite(r.image).all() and r.denoise["calls"] >= 1
    assert 0.0 <= r.albedo.min() and r.albedo.max() <= 1.0
    # The red and green walls' albedo is where a Cornell box has it.
    assert r.albedo[24, 2, 0] > r.albedo[24, 2, 1] and r.albedo[24, -3, 1] > r.albedo[24, -3, 0]
