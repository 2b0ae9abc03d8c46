"""Film channels beyond RGB: AOVs and alpha kept, luminance films written as Y.

Real Mitsuba renders of the small test scene with an ``aov`` integrator (albedo and depth around
a path tracer), a ``moment`` integrator, an RGBA film and a luminance film; through the
renderer, the API, the plugin and the CLI (a subprocess), reading the EXR back with
OpenImageIO. The stop rule judges the colour channels only.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SMALL = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli", "render"]
PATH = '<integrator type="path">'
AOV = '<integrator type="aov"><string name="aovs" value="albedo:albedo,dd:depth"/>' + PATH


def variant_of(
    tmp_path: Path,
    *,
    integrator: str | None = None,
    pixel_format: str | None = None,
    name="scene.xml",
) -> Path:
    xml = SMALL.read_text()
    if integrator == "aov":
        xml = xml.replace(PATH, AOV, 1).replace("</integrator>", "</integrator></integrator>", 1)
    elif integrator == "moment":
        xml = xml.replace(PATH, '<integrator type="moment">' + PATH, 1).replace(
            "</integrator>", "</integrator></integrator>", 1
        )
    if pixel_format:
        xml = xml.replace(
            '<film type="hdrfilm">',
            f'<film type="hdrfilm"><string name="pixel_format" value="{pixel_format}"/>',
            1,
        )
    path = tmp_path / name
    path.write_text(xml)
    return path


def exr_channels(path: Path) -> tuple[tuple[str, ...], np.ndarray]:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    try:
        return tuple(inp.spec().channelnames), np.asarray(inp.read_image("float"))
    finally:
        inp.close()


@pytest.fixture(scope="module")
def mi():
    from progressive.mitsuba import mitsuba_module, select_variant

    select_variant("auto")
    return mitsuba_module()


def test_renderer_keeps_aovs_in_every_path(mi, tmp_path):
    from progressive.mitsuba import MitsubaRenderer

    r = MitsubaRenderer(str(variant_of(tmp_path, integrator="aov")))
    assert r.extra_channels[-4:] == ("albedo.R", "albedo.G", "albedo.B", "dd.T")
    full = r.render_pass(16, 1)
    n = r.width * r.height
    pix = r.render_pixels(np.arange(n), np.full(n, 16), 2)
    for sums in (full, pix):
        assert sums.extra.shape == (r.height, r.width, len(r.extra_channels))
        extra = sums.develop_extra()
        albedo, depth = extra[..., -4:-1], extra[..., -1]
        assert np.isfinite(extra).all() and 0 <= albedo.min() and albedo.max() <= 1
        assert depth.max() > 1  # metres to the floor and sphere
    # The two ways of rendering agree on the AOVs (same estimator, independent samples).
    a, b = full.develop_extra()[..., -4:], pix.develop_extra()[..., -4:]
    assert np.abs(a - b).mean() < 0.05 * np.abs(a).mean()
    # A plain path tracer has none.
    plain = MitsubaRenderer(str(SMALL))
    assert plain.extra_channels == () and plain.render_pass(4, 0).extra is None


def test_cli_writes_a_multichannel_exr_and_stops_on_colour(tmp_path):
    scene = variant_of(tmp_path, integrator="aov")
    out, plain_out = tmp_path / "aov.exr", tmp_path / "plain.exr"
    for s, o in ((scene, out), (SMALL, plain_out)):
        proc = subprocess.run(
            [*CLI, str(s), "-o", str(o), "--max-spp", "32", "-q", "--seed", "3"],
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert proc.returncode == 0, proc.stderr
        assert "warning" not in proc.stderr
    names, pixels = exr_channels(out)
    assert names[:3] == ("R", "G", "B")
    assert names[-4:] == ("albedo.R", "albedo.G", "albedo.B", "dd.T")
    meta = json.loads(out.with_suffix(".json").read_text())
    assert tuple(meta["extra_channels"]) == names[3:]
    assert pixels.shape == (32, 48, len(names))
    # The colour is judged alone: its estimate is in the same range as the plain render's.
    plain = json.loads(plain_out.with_suffix(".json").read_text())
    assert meta["estimated_error"] == pytest.approx(plain["estimated_error"], rel=0.5)


def test_moment_and_alpha_channels_are_kept(mi, tmp_path):
    import progressive

    result = progressive.render(
        str(variant_of(tmp_path, integrator="moment", pixel_format="rgba")),
        max_spp=8,
        progress=False,
    )
    assert result.extra_channels[0] == "A"
    assert any(n.startswith("m2_") for n in result.extra_channels)
    image, names = result.film_image()
    assert names[:4] == ("R", "G", "B", "A") and image.shape[-1] == len(names)
    alpha = image[..., 3]
    assert 0 <= alpha.min() and alpha.max() <= 1 + 1e-6
    # The second moments are non-negative, and the stop rule judged the colour alone.
    second = [i for i, n in enumerate(names) if n.startswith("m2_")]
    assert (image[..., second] >= 0).all()
    assert result.estimated_error is not None


def test_luminance_film_is_written_as_y(mi, tmp_path):
    mono = tmp_path / "mono.exr"
    rgb = tmp_path / "rgb.exr"
    for scene, out in (
        (variant_of(tmp_path, pixel_format="luminance", name="y.xml"), mono),
        (SMALL, rgb),
    ):
        proc = subprocess.run(
            [*CLI, str(scene), "-o", str(out), "--max-spp", "16", "-q"],
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert proc.returncode == 0, proc.stderr
    names, y = exr_channels(mono)
    assert names == ("Y",) and y.shape == (32, 48, 1)
    _, colour = exr_channels(rgb)
    # Same seed, same colour passes: Y is exactly the Rec. 709 luminance of the RGB render.
    expected = colour @ np.array([0.212671, 0.715160, 0.072169], np.float32)
    np.testing.assert_allclose(y[..., 0], expected, rtol=1e-6, atol=1e-7)


def test_plugin_returns_every_film_channel(mi, tmp_path):
    # The channels of the film's bitmap, what the `mitsuba` command writes: colour, then the
    # aov integrator's (mi.render's own develop() leaves out the nested integrator's copy of
    # the colour, so it has 4 fewer here).
    scene = mi.load_file(str(variant_of(tmp_path, integrator="aov")))
    mi.render(scene, spp=4)
    bitmap_names = [f.name for f in scene.sensors()[0].film().bitmap(raw=False).struct_()]
    integrator = mi.load_dict({"type": "perceptual", "nested": scene.integrator(), "max_spp": 8})
    ours = np.array(mi.render(scene, integrator=integrator))
    image, names = integrator.last_result.film_image()
    assert list(names) == bitmap_names and ours.shape == (32, 48, len(names))
    np.testing.assert_array_equal(ours, image)
    mono = mi.load_file(str(variant_of(tmp_path, pixel_format="luminance", name="y.xml")))
    integ = mi.load_dict({"type": "perceptual", "max_spp": 4})
    assert (
        np.array(mi.render(mono, integrator=integ)).shape
        == np.array(mi.render(mono, spp=4)).shape
        == (32, 48, 1)
    )
