"""What a render was, inside its EXR: header attributes through OpenImageIO, and ``progressive info``.

The attributes are read back with OpenImageIO itself (not through the code that wrote them), and
``progressive info`` runs as a subprocess on real renders of tests/data/small.xml.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from cli_errors import one_line_error
from fake_renderer import FakeRenderer

from metric_core.io import read_exr_attributes, write_exr
from progressive import provenance
from progressive import settings as settings_mod
from progressive.loop import run
from progressive.outputs import write_render
from progressive.units.jod import STOP_MARGIN_JOD

SCENE = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli"]


def header(path) -> dict:
    """Every header attribute, read by OpenImageIO directly."""
    inp = oiio.ImageInput.open(str(path))
    try:
        return {a.name: a.value for a in inp.spec().extra_attribs}
    finally:
        inp.close()


def info(*args, timeout=120):
    return subprocess.run(
        [*CLI, "info", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def fake_result(**overrides):
    clean = np.full((24, 32, 3), 0.4)
    s = settings_mod.resolve(preset="draft", **{"max_spp": 32, **overrides})
    return run(FakeRenderer(clean, sigma=0.2), s, seed=7, scene_key="abc123", variant="")


# -- metric_core.io ---------------------------------------------------------------------------


def test_header_attributes_round_trip_through_openimageio(tmp_path):
    path = tmp_path / "a.exr"
    values = {
        "test:int": 42,
        "test:neg": -7,
        "test:float": 0.1234567,
        "test:text": "ünï code",
        "test:flag": True,
        "test:npint": np.int64(5),
        "test:npfloat": np.float32(2.5),
        "test:none": None,
        "test:empty": "",
    }
    write_exr(path, np.zeros((2, 3, 3)), attributes=values)
    got = header(path)
    assert got["test:int"] == 42 and got["test:neg"] == -7
    # A 32-bit float: OpenImageIO's Python binding writes no doubles.
    assert got["test:float"] == pytest.approx(float(np.float32(0.1234567)), abs=0)
    assert got["test:text"] == "ünï code"
    assert got["test:flag"] == 1 and got["test:npint"] == 5 and got["test:npfloat"] == 2.5
    assert "test:none" not in got and "test:empty" not in got
    assert read_exr_attributes(path, prefix="test:") == {
        k: got[k] for k in got if k.startswith("test:")
    }


def test_a_bad_attribute_fails_before_any_file(tmp_path):
    with pytest.raises(TypeError, match="attribute 'test:list' must be an int, float or str"):
        write_exr(tmp_path / "a.exr", np.zeros((2, 2, 3)), attributes={"test:list": [1, 2]})
    with pytest.raises(ValueError, match="does not fit an EXR int"):
        write_exr(tmp_path / "a.exr", np.zeros((2, 2, 3)), attributes={"test:big": 2**40})
    assert not list(tmp_path.iterdir())


# -- progressive.provenance --------------------------------------------------------------------


def test_a_render_writes_its_facts_into_the_exr(tmp_path):
    result = fake_result()
    out = tmp_path / "r.exr"
    write_render(out, result, {"scene": "scenes/box.xml"})
    got = header(out)
    p = provenance.PREFIX
    assert got[p + "spp"] == result.spp and got[p + "stop_reason"] == result.stop_reason
    assert got[p + "estimated_error"] == pytest.approx(result.estimated_error, rel=1e-6)
    assert got[p + "unit"] == "jod"  # the presets' unit
    assert got[p + "unit_label"] == "estimated quality (JOD, ColorVideoVDP)"
    # The stop's own target: the quality and the jod unit's margin (the quality beside it).
    assert got[p + "target"] == pytest.approx(result.settings.threshold, rel=1e-6)
    assert result.settings.threshold == pytest.approx(8.0 + STOP_MARGIN_JOD)
    assert got[p + "target_quality_jod"] == pytest.approx(8.0)  # the draft preset's
    assert got[p + "viewing"] == "display" and got[p + "ppd"] == pytest.approx(60.0)
    assert got[p + "luminance_scale_cd_m2"] == pytest.approx(100.0)
    assert got[p + "preset"] == "draft" and got[p + "seed"] == 7
    assert got[p + "scene"] == "scenes/box.xml" and got[p + "scene_hash"] == "abc123"
    assert got[p + "passes"] == len(result.passes)
    assert got[p + "resumed_from_spp"] == 0
    assert got[p + "version"] == provenance.project_version()
    # Not a Mitsuba render: no Mitsuba version, no variant.
    assert p + "mitsuba" not in got and p + "variant" not in got
    assert got["Software"].startswith("perceptual-progressive ")
    # The settings come back whole: the true error can be measured in the stop's own unit.
    again = settings_mod.Settings(**json.loads(got[p + "settings"]))
    assert again == result.settings
    assert provenance.read(out)["settings"] == result.settings.as_dict()


def test_a_big_seed_stays_exact_as_text(tmp_path):
    clean = np.full((8, 8, 3), 0.4)
    result = run(FakeRenderer(clean, sigma=0.2), settings_mod.resolve(max_spp=8), seed=2**32 - 1)
    write_render(tmp_path / "s.exr", result, {})  # seeds are 32-bit unsigned, EXR ints signed
    assert header(tmp_path / "s.exr")[provenance.PREFIX + "seed"] == str(2**32 - 1)


# -- progressive info --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A real render of small.xml to 8 spp (a target it cannot meet by then), checkpointed."""
    folder = tmp_path_factory.mktemp("info")
    out = folder / "small.exr"
    proc = subprocess.run(
        [
            *CLI,
            "render",
            str(SCENE),
            "-o",
            str(out),
            "--preset",
            "draft",
            "--quality",
            "9.95",
            "--max-spp",
            "8",
            "--checkpoint",
            "-q",
            "--seed",
            "3",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return out


def test_info_prints_what_the_render_was(rendered):
    from progressive.mitsuba import mitsuba_version

    proc = info(rendered)
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(rendered.with_suffix(".json").read_text())
    text = proc.stdout
    assert text.splitlines()[0] == str(rendered)
    assert f"{meta['spp']} spp" in text and f"{len(meta['passes'])} passes" in text
    assert f"stopped      {meta['stop_reason']}" in text
    assert f"estimate     {meta['estimated_error']:.2f} JOD estimated quality" in text
    assert "target       9.95 JOD\n" in text  # the jod unit's target is the quality itself
    assert "a display at 60 ppd, 100 cd/m^2 per unit" in text
    assert f"Mitsuba {mitsuba_version()} ({meta['variant']})" in text
    assert f"{SCENE} (hash " in text and "preset       draft, seed 3" in text
    assert f"sidecar      {rendered.with_suffix('.json')}" in text
    assert "another render" not in text


def test_info_json_agrees_with_the_sidecar(rendered):
    proc = info(rendered, "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    meta = json.loads(rendered.with_suffix(".json").read_text())
    h = data["header"]
    assert data["sidecar_data"] == meta
    assert h["spp"] == meta["spp"] and h["stop_reason"] == meta["stop_reason"]
    assert h["seed"] == meta["seed"] == 3 and h["variant"] == meta["variant"]
    assert h["scene_hash"] == meta["scene_key"] and h["scene"] == str(SCENE)
    assert h["estimated_error"] == pytest.approx(meta["estimated_error"], rel=1e-6)
    assert h["settings"] == meta["settings"]


def test_the_header_travels_without_the_sidecar(rendered, tmp_path):
    copy = tmp_path / "copied.exr"
    shutil.copy(rendered, copy)  # the EXR alone, as it is mailed around
    proc = info(copy)
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(rendered.with_suffix(".json").read_text())
    assert f"{meta['spp']} spp" in proc.stdout and "sidecar" not in proc.stdout


def test_a_sidecar_of_another_render_is_named_so(rendered, tmp_path):
    copy = tmp_path / "x.exr"
    shutil.copy(rendered, copy)
    meta = json.loads(rendered.with_suffix(".json").read_text())
    meta["spp"] = meta["spp"] * 4
    copy.with_suffix(".json").write_text(json.dumps(meta))
    proc = info(copy)
    assert proc.returncode == 0, proc.stderr
    assert f"(another render: spp {meta['spp'] // 4} here, {meta['spp']} there)" in proc.stdout


def test_an_exr_without_attributes_is_read_from_its_sidecar(rendered, tmp_path):
    from metric_core import read_image

    old = tmp_path / "old.exr"
    write_exr(old, read_image(rendered))  # as renders before the attributes were written
    shutil.copy(rendered.with_suffix(".json"), old.with_suffix(".json"))
    proc = info(old)
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(old.with_suffix(".json").read_text())
    assert "(no header attributes: from its sidecar)" in proc.stdout
    assert f"{meta['spp']} spp" in proc.stdout and "preset       draft, seed 3" in proc.stdout


def test_a_resumed_render_updates_the_header(rendered, tmp_path):
    out = tmp_path / "small.exr"
    for path in (rendered, rendered.with_suffix(".json"), rendered.with_suffix(".ckpt.npz")):
        shutil.copy(path, tmp_path / path.name)
    before = header(out)[provenance.PREFIX + "spp"]
    proc = subprocess.run(
        [
            *CLI,
            "render",
            str(SCENE),
            "-o",
            str(out),
            "--preset",
            "draft",
            "--quality",
            "9.95",
            "--max-spp",
            "16",
            "--resume",
            "-q",
            "--seed",
            "3",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    after = header(out)
    p = provenance.PREFIX
    assert after[p + "resumed_from_spp"] == before == 8
    assert after[p + "spp"] == json.loads(out.with_suffix(".json").read_text())["spp"] > 8
    assert after[p + "passes"] > header(rendered)[p + "passes"]
    assert f"(resumed from {before})" in info(out).stdout


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: d / "missing.exr", "image file not found"),
        (lambda d: d, "is a folder"),
    ],
)
def test_info_bad_paths_are_one_line(tmp_path, make, message):
    one_line_error(info(make(tmp_path)), message)


def test_info_refuses_an_exr_that_no_render_wrote(tmp_path):
    plain = tmp_path / "plain.exr"
    write_exr(plain, np.zeros((4, 4, 3)))
    one_line_error(info(plain), "holds no render facts")


def test_info_refuses_a_broken_sidecar(tmp_path):
    plain = tmp_path / "p.exr"
    write_exr(plain, np.zeros((4, 4, 3)))
    plain.with_suffix(".json").write_text("{not json")
    one_line_error(info(plain), "is not readable JSON")


def test_info_refuses_a_file_that_is_no_image(tmp_path):
    junk = tmp_path / "junk.exr"
    junk.write_text("not an EXR")
    one_line_error(info(junk), "cannot read")
