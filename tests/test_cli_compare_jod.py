"""``progressive compare --jod`` as a subprocess: the JOD of metric_core.cvvdp, JSON, the map,
and one-line errors (exit 2)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest
from cli_errors import one_line_error

import metric_core as mc


def run(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "progressive.cli", "compare", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.fixture
def files(tmp_path, rng):
    ref = (0.5 * rng.lognormal(0, 0.5, (40, 60, 3))).astype(np.float32)
    test = ref * rng.uniform(0.9, 1.1, ref.shape).astype(np.float32)
    paths = {"ref": tmp_path / "ref.exr", "test": tmp_path / "test.exr"}
    mc.write_exr(paths["ref"], ref)
    mc.write_exr(paths["test"], test)
    return paths


def test_prints_the_jod(files, tmp_path):
    result = run(files["ref"], files["test"], "--jod", "--ppd", 60, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    (line,) = result.stdout.splitlines()
    expected = mc.jod(mc.read_image(files["test"]), mc.read_image(files["ref"]), ppd=60)
    assert float(line) == pytest.approx(expected, rel=1e-5)
    assert 5 < expected < 10
    same = run(files["ref"], files["ref"], "--jod", "--ppd", 60, cwd=tmp_path)
    assert float(same.stdout) == 10.0


def test_json_carries_the_display_and_model(files, tmp_path):
    result = run(
        files["ref"],
        files["test"],
        "--jod",
        "--ppd",
        30,
        "--luminance-scale",
        5,
        "--json",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["ppd"] == 30 and data["luminance_scale"] == 5
    assert data["display"] == {
        "peak_cd_m2": 1000.0,
        "contrast": 1e5,
        "ambient_lux": 10.0,
        "reflectivity": 0.005,
    }
    assert data["model"] == "cvvdp_mult_mutual (cvvdp 0.5.7)"
    assert data["jod"] == pytest.approx(
        mc.jod(
            mc.read_image(files["test"]), mc.read_image(files["ref"]), ppd=30, luminance_scale=5
        ),
        rel=1e-9,
    )


def test_map_writes_the_difference_map(files, tmp_path):
    out = tmp_path / "map.png"
    result = run(
        files["ref"], files["test"], "--jod", "--ppd", 60, "--map", out, "--tile", 8, cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    spec = oiio.ImageInput.open(str(out)).spec()
    assert (spec.width, spec.height) == (64, 40)  # 8 x 5 regions of 8 pixels


@pytest.mark.parametrize(
    "args,pattern",
    [
        (("--ppd", 0), "ppd must be a positive number"),
        (("--ppd", "nan"), "ppd must be a positive number"),
        (("--ppd", 60, "--luminance-scale", "nan"), "luminance_scale"),
        (("--ppd", 60, "--luminance-scale", "inf"), "luminance_scale"),
        (("--ppd", 60, "--luminance-scale", 0), "luminance_scale"),
        ((), "--jod needs the display's pixels per degree"),
        (("--fov", 35), "drop --fov"),
        (("--ppd", 60, "--model", "model1"), "drop --model"),
        (("--ppd", 60, "--map", "map.exr"), "must end in .png"),
    ],
)
def test_bad_input_is_one_line_exit_2(files, tmp_path, args, pattern):
    result = run(files["ref"], files["test"], "--jod", *args, cwd=tmp_path)
    one_line_error(result, pattern)


def test_like_and_jod_together_are_refused(files, tmp_path):
    like = tmp_path / "out.json"
    like.write_text("{}")
    one_line_error(
        run(files["ref"], files["test"], "--jod", "--like", like, cwd=tmp_path), "drop --jod"
    )
