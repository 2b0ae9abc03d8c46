"""``progressive compare OUT.exr REF.exr --like OUT.json``: the error in the threshold's unit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import progressive
import progressive.units
from metric_core import read_image

SCENE = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli"]


def run(*args):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def render_and_reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("like")
    out, ref = folder / "out.exr", folder / "ref.exr"
    assert run("render", SCENE, "-o", out, "--max-spp", "8", "-q").returncode == 0
    assert (
        run(
            "render",
            SCENE,
            "-o",
            ref,
            "--max-spp",
            "256",
            "--threshold",
            "1e-6",
            "--seed",
            "7",
            "-q",
        ).returncode
        == 0
    )
    return out, ref


def test_like_prints_measure_error_with_the_renders_settings(render_and_reference):
    out, ref = render_and_reference
    data = json.loads(out.with_suffix(".json").read_text())
    expected = progressive.measure_error(
        read_image(out), read_image(ref), settings=progressive.Settings(**data["settings"])
    )
    for order in ((out, ref), (ref, out)):  # the JSON names the render, whatever the order
        proc = run("compare", *order, "--like", out.with_suffix(".json"))
        assert proc.returncode == 0, proc.stderr
        assert float(proc.stdout) == pytest.approx(expected, rel=1e-5)
    proc = run("compare", out, ref, "--like", out.with_suffix(".json"), "--json")
    report = json.loads(proc.stdout)
    assert report["error"] == pytest.approx(expected, rel=1e-5)
    assert report["threshold"] == data["settings"]["threshold"]
    # The render's own unit (the presets': jod), named as the registry names it; whether the
    # image meets the target is the unit's (a JOD at or above it).
    assert report["unit"] == data["settings"]["unit"] == "jod"
    assert report["unit_label"] == progressive.units.get_unit("jod").label
    assert report["below_threshold"] == (expected >= data["settings"]["threshold"])
    assert report["image"] == str(out)


def test_like_refuses_its_own_settings_twice(render_and_reference, tmp_path):
    out, ref = render_and_reference
    for flags, message in [
        (["--model", "model1"], "drop --model"),
        (["--fov", "40"], "drop --fov"),
        (["--boundary", "mirror"], "drop --boundary"),
    ]:
        proc = run("compare", out, ref, "--like", out.with_suffix(".json"), *flags)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    proc = run("compare", out, ref, "--like", bad)
    assert proc.returncode == 2 and "is not a render's JSON sidecar" in proc.stderr
    assert "Traceback" not in proc.stderr
