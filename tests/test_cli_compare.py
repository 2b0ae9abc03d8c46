"""``progressive compare`` run as a subprocess: output, JSON, maps, and one-line errors."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest

import metric_core as mc

EXIT_BAD_INPUT = 2


def run(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "progressive.cli", "compare", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.fixture
def files(tmp_path, rng):
    """EXR files: a 40 x 60 RGB reference, a noisy test, a smaller one and one with NaN/Inf."""
    ref = (0.5 * rng.lognormal(0, 0.5, (40, 60, 3))).astype(np.float32)
    test = ref * rng.uniform(0.9, 1.1, ref.shape).astype(np.float32)
    nan = test.copy()
    nan[3, 4, 1] = np.nan
    nan[5, 5, 0] = np.inf
    paths = {
        "ref": tmp_path / "ref.exr",
        "test": tmp_path / "test.exr",
        "small": tmp_path / "small.exr",
        "nan": tmp_path / "nan.exr",
        "corrupt": tmp_path / "corrupt.exr",
        "bmp": tmp_path / "image.bmp",
    }
    mc.write_exr(paths["ref"], ref)
    mc.write_exr(paths["test"], test)
    mc.write_exr(paths["small"], ref[:30])
    mc.write_exr(paths["nan"], nan)
    paths["corrupt"].write_bytes(bytes(range(256)) * 2)
    paths["bmp"].write_bytes(b"BM" + b"\0" * 64)
    return paths


def test_prints_the_score(files, tmp_path):
    result = run(files["ref"], files["test"], "--fov", 35, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    expected = mc.distance(
        mc.read_image(files["ref"]), mc.read_image(files["test"]), model="model3", fov_deg=35
    )
    assert float(lines[0]) == pytest.approx(expected, rel=1e-5)  # printed with 6 digits
    assert expected > 0


def test_identical_images_score_zero(files, tmp_path):
    result = run(files["ref"], files["ref"], "--fov", 35, "--model", "model1", cwd=tmp_path)
    assert result.returncode == 0
    assert float(result.stdout) == 0.0


def test_json_has_score_and_parameters(files, tmp_path):
    result = run(
        files["ref"],
        files["test"],
        "--model",
        "MODEL1",
        "--ppd",
        20,
        "--luminance-scale",
        100,
        "--csf",
        "mannos_sakrison_1974",
        "--json",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    expected = mc.distance(
        mc.read_image(files["ref"]),
        mc.read_image(files["test"]),
        model="model1",
        ppd=20,
        luminance_scale=100,
        csf="mannos_sakrison_1974",
    )
    assert data["score"] == pytest.approx(expected, rel=1e-9)
    assert data["model"] == "model1"
    assert data["ppd"] == 20.0 and data["convention"] == "ppd" and data["fov_deg"] is None
    assert data["luminance_scale"] == 100.0
    assert data["csf"] == "mannos_sakrison_1974"
    assert data["adaptation_cd_m2"] == 50.0
    assert (data["height_px"], data["width_px"]) == (40, 60)
    assert data["reference"] == str(files["ref"]) and data["test"] == str(files["test"])
    assert data["map"] is None and data["tile_px"] is None


def test_json_with_fov(files, tmp_path):
    result = run(files["ref"], files["test"], "--fov", 35, "--json", cwd=tmp_path)
    data = json.loads(result.stdout)
    assert data["convention"] == "fov" and data["fov_deg"] == 35.0
    assert data["ppd"] == pytest.approx(60 / 35)
    assert data["model"] == "model3" and data["csf"] == "daly_paper"
    assert math.isfinite(data["score"])


@pytest.mark.parametrize("tile", [16, 7])
def test_map_writes_a_png(tile, files, tmp_path):
    out = tmp_path / "map.png"
    result = run(
        files["ref"],
        files["test"],
        "--fov",
        35,
        "--map",
        out,
        "--tile",
        tile,
        "--json",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["map"] == str(out)
    inp = oiio.ImageInput.open(str(out))
    spec = inp.spec()
    inp.close()
    # One scale_px block per tile: ceil(60 / tile) x ceil(40 / tile) tiles.
    assert (spec.width, spec.height) == (-(-60 // tile) * tile, -(-40 // tile) * tile)
    assert spec.nchannels == 3
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".png") == ["map.png"]


@pytest.mark.parametrize("boundary", ["periodic", "mirror", "window"])
def test_boundary_flag_is_the_library_option(boundary, files, tmp_path):
    result = run(
        files["ref"],
        files["test"],
        "--fov",
        35,
        "--model",
        "model1",
        "--boundary",
        boundary.upper(),
        "--json",
        "--map",
        "map.png",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["boundary"] == boundary
    ref, test = mc.read_image(files["ref"]), mc.read_image(files["test"])
    expected = mc.distance(ref, test, model="model1", fov_deg=35, boundary=boundary)
    assert out["score"] == pytest.approx(expected, rel=1e-6)
    if boundary != "periodic":  # the option changes the score: it reached the metric
        periodic = mc.distance(ref, test, model="model1", fov_deg=35)
        assert abs(out["score"] - periodic) > 1e-3 * periodic
    assert (tmp_path / "map.png").is_file()


def test_list_models(tmp_path):
    result = run("--list-models", cwd=tmp_path)
    assert result.returncode == 0
    names = [line.split()[0] for line in result.stdout.splitlines()[:7]]
    assert names == list(mc.MODELS)
    for csf_name in mc.CSFS:
        assert csf_name in result.stdout


BAD_INPUT = {
    "missing file": (["{ref}", "{missing}", "--fov", "35"], r"image file not found: .*absent\.exr"),
    "unknown model": (
        ["{ref}", "{test}", "--fov", "35", "--model", "modl1"],
        r"unknown model 'modl1'; did you mean 'model1'\? \(valid: mse, norm, "
        r"cube_root, fft, model1, model2, model3\)",
    ),
    "fov and ppd": (
        ["{ref}", "{test}", "--fov", "35", "--ppd", "67"],
        r"argument --ppd: not allowed with argument --fov",
    ),
    "no geometry": (["{ref}", "{test}"], r"give the viewing geometry: --fov DEG"),
    "shape mismatch": (
        ["{ref}", "{small}", "--fov", "35"],
        r"images differ in shape: reference \(40, 60, 3\) vs test \(30, 60, 3\)",
    ),
    "nan image": (
        ["{ref}", "{nan}", "--fov", "35"],
        r"test .*nan\.exr has 2 NaN/Inf values \(first at row 3, column 4\)",
    ),
    "corrupt file": (["{corrupt}", "{test}", "--fov", "35"], r"cannot read .*corrupt\.exr: "),
    "unsupported format": (["{bmp}", "{test}", "--fov", "35"], r"unsupported image format '\.bmp'"),
    "one image": (["{ref}", "--fov", "35"], r"compare needs two images"),
    "negative fov": (["{ref}", "{test}", "--fov", "-3"], r"fov_deg must be a positive finite"),
    "fov not a number": (
        ["{ref}", "{test}", "--fov", "wide"],
        r"argument --fov: invalid float value: 'wide'",
    ),
    "csf without a model csf": (
        ["{ref}", "{test}", "--fov", "35", "--model", "mse", "--csf", "daly"],
        r"model 'mse' has no CSF",
    ),
    "map to missing folder": (
        ["{ref}", "{test}", "--fov", "35", "--map", "{missing_dir}/m.png"],
        r"output folder does not exist",
    ),
    "unknown boundary": (
        ["{ref}", "{test}", "--fov", "35", "--boundary", "mirorr"],
        r"unknown boundary 'mirorr'; did you mean 'mirror'\? \(valid: periodic, "
        r"mirror, window\)$",
    ),
    "map not a png": (
        ["{ref}", "{test}", "--fov", "35", "--map", "m.txt"],
        r"--map writes a PNG heat map: m\.txt must end in \.png$",
    ),
    "zero tile": (
        ["{ref}", "{test}", "--fov", "35", "--map", "m.png", "--tile", "0"],
        r"tile_px must be a positive integer, got 0",
    ),
}


@pytest.mark.parametrize("case", BAD_INPUT)
def test_bad_input_is_one_line_and_exit_2(case, files, tmp_path):
    template, pattern = BAD_INPUT[case]
    names = {k: str(v) for k, v in files.items()}
    names["missing"] = str(tmp_path / "absent.exr")
    names["missing_dir"] = str(tmp_path / "no_such_folder")
    result = run(*[a.format(**names) for a in template], cwd=tmp_path)
    assert result.returncode == EXIT_BAD_INPUT, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("progressive compare: error: ")
    assert result.stdout == ""
    assert re.search(pattern, lines[0]), lines[0]
