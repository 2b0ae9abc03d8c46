"""``progressive render`` as a subprocess: outputs, signals, resume after SIGKILL, bad input."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_errors import one_line_error

from metric_core import read_image
from progressive.units.jod import STOP_MARGIN_JOD

SCENE = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli", "render"]


def run(*args, timeout=120):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def test_render_writes_exr_json_and_plot(tmp_path):
    out = tmp_path / "nested" / "small.exr"
    proc = run(SCENE, "-o", out, "--preset", "draft", "--max-spp", 32, "--plot")
    assert proc.returncode == 0, proc.stderr
    image = read_image(out)
    assert image.shape == (32, 48, 3) and np.isfinite(image).all()
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["spp"] <= 32 and meta["stop_reason"] in ("converged", "max_spp")
    assert meta["settings"]["preset"] == "draft"
    # The sidecar records the display and the target in both units (issue 11).
    assert meta["display"]["viewing"] == "display" and meta["display"]["ppd"] == 60.0
    assert meta["display"]["ppd_used"] == pytest.approx(60.0)
    # The presets' unit is the JOD itself: the target is the quality, no table between (the
    # stop waits for the unit's margin above it).
    assert meta["target"] == {
        "quality_jod": 8.0,
        "threshold": 8.0 + STOP_MARGIN_JOD,
        "unit": "jod",
        "quality_given": True,
    }
    assert meta["target"]["threshold"] == meta["settings"]["threshold"]
    assert len(meta["passes"]) >= 2 and "image" not in meta
    assert out.with_suffix(".png").stat().st_size > 1000
    assert "spp" in proc.stderr  # the progress bar and the summary go to stderr
    assert not list(out.parent.glob(".*tmp*"))


def test_progress_bar_shows_error_against_threshold(tmp_path):
    proc = run(SCENE, "-o", tmp_path / "a.exr", "--threshold", 0.2, "--max-spp", 16)
    assert proc.returncode == 0
    assert "err " in proc.stderr and "/0.2" in proc.stderr


def test_flags_override_config(tmp_path):
    cfg = tmp_path / "mine.toml"
    cfg.write_text('threshold = 0.9\nmax_spp = 64\nmodel = "model1"\n')
    out = tmp_path / "c.exr"
    proc = run(SCENE, "-o", out, "--config", cfg, "--max-spp", 8, "-q")
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["settings"]["threshold"] == 0.9 and meta["settings"]["max_spp"] == 8
    assert meta["settings"]["model"] == "model1"


def test_defines_reach_the_scene(tmp_path):
    out = tmp_path / "d.exr"
    proc = run(SCENE, "-o", out, "-D", "width=40", "-D", "height=24", "--max-spp", 4, "-q")
    assert proc.returncode == 0, proc.stderr
    assert read_image(out).shape == (24, 40, 3)


def test_existing_output_is_replaced_whole(tmp_path):
    out = tmp_path / "e.exr"
    out.write_bytes(b"old")
    assert run(SCENE, "-o", out, "--max-spp", 4, "-q").returncode == 0
    assert read_image(out).shape == (32, 48, 3)


def _wait_for(path: Path, proc, timeout=60.0, min_spp=1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            try:
                with np.load(path) as data:
                    meta = json.loads(bytes(data["meta"]).decode())
                if meta["spp"] >= min_spp:
                    return meta["spp"]
            except Exception:
                pass  # caught between writes; the rename makes this rare
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.01)
    raise AssertionError(f"{path} did not appear")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_saves_the_image_and_exits_130(tmp_path, sig):
    out = tmp_path / "i.exr"
    proc = subprocess.Popen(
        [
            *CLI,
            str(SCENE),
            "-o",
            str(out),
            "--threshold",
            "1e-6",
            "--max-spp",
            "1000000",
            "--schedule",
            "fixed",
            "--checkpoint",
            "-q",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for(out.with_suffix(".ckpt.npz"), proc, min_spp=8)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["stop_reason"] == "interrupted" and meta["spp"] >= 8
    assert read_image(out).shape == (32, 48, 3)


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_uninterrupted_image(tmp_path):
    args = [
        str(SCENE),
        "--threshold",
        "1e-6",
        "--max-spp",
        "4096",
        "-D",
        "width=96",
        "-D",
        "height=64",
        "-q",
        "--seed",
        "5",
    ]
    straight = tmp_path / "straight.exr"
    assert run(*args, "-o", straight).returncode == 0

    out = tmp_path / "killed.exr"
    proc = subprocess.Popen(
        [*CLI, *args, "-o", str(out), "--resume"], stderr=subprocess.PIPE, text=True
    )
    killed_at = _wait_for(out.with_suffix(".ckpt.npz"), proc, min_spp=64)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists() and killed_at < 4096

    resumed = run(*args, "-o", out, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    ref = json.loads(straight.with_suffix(".json").read_text())
    assert meta["resumed_from_spp"] >= killed_at
    assert meta["spp"] == ref["spp"] == 4096
    np.testing.assert_array_equal(read_image(out), read_image(straight))


def test_checkpoint_from_other_settings_is_refused(tmp_path):
    out = tmp_path / "k.exr"
    assert run(SCENE, "-o", out, "--max-spp", 8, "--checkpoint", "-q").returncode == 0
    one_line_error(
        run(SCENE, "-o", out, "--max-spp", 16, "--resume", "--model", "model1", "-q"),
        "other settings or another scene",
    )


def test_bad_scene_inputs(tmp_path):
    one_line_error(run(tmp_path / "missing.xml", "-o", tmp_path / "x.exr"), "missing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<scene version='3.0.0'><shape type='nosuchshape'/></scene>")
    one_line_error(run(broken, "-o", tmp_path / "x.exr"), "could not load scene")
    one_line_error(run(SCENE, "-o", tmp_path / "x.exr", "-D", "width"), "bad -D")


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--preset", "nope"], "unknown preset 'nope'"),
        (["--model", "modl3"], "did you mean 'model3'"),
        (["-m", "llvm_ad_rbg"], "llvm_ad_rgb"),
        (["--threshold", "0"], "threshold must be positive"),
        (["--threshold", "-0.5"], "threshold must be positive"),
        (["--min-spp", "64", "--max-spp", "8"], "min_spp (64) is larger than max_spp (8)"),
        (["--frobnicate"], "unrecognized arguments"),
        (["--quality", "10.5"], "quality must be a JOD between"),
        (["--quality", "9", "--threshold", "0.1"], "not allowed with argument"),
    ],
)
def test_bad_flags(tmp_path, flags, message):
    one_line_error(run(SCENE, "-o", tmp_path / "x.exr", *flags), message)


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    one_line_error(run(SCENE, "-o", blocker / "x.exr"), "output folder")


def test_output_must_be_exr(tmp_path):
    one_line_error(run(SCENE, "-o", tmp_path / "x.png"), "must end in .exr")


def test_adaptive_render_writes_the_spp_and_error_maps(tmp_path):
    out = tmp_path / "ad.exr"
    # A relative threshold strict enough at the default 60 ppd display for regions to part ways.
    proc = run(
        SCENE, "-o", out, "--adaptive", "--tile", 8, "--threshold", 0.08, "--max-spp", 64, "--plot"
    )
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["settings"]["adaptive"] is True
    assert len(meta["spp_map_tiles"]) == 4 and len(meta["spp_map_tiles"][0]) == 6
    assert meta["spp_min"] >= 16 and meta["spp_max"] <= 64
    assert len(meta["tile_errors"]) == 4
    assert read_image(out.with_suffix(".spp.png")).shape[:2] == (32, 48)
    assert read_image(out.with_suffix(".error.png")).shape[:2] == (32, 48)
    assert "active" in proc.stderr  # the progress bar shows the share still sampled


def test_quality_flag_sets_the_target_in_both_units(tmp_path):
    out = tmp_path / "q.exr"
    proc = run(SCENE, "-o", out, "--quality", "9.5", "--ppd", "90", "--max-spp", "16", "-q")
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["target"]["quality_jod"] == 9.5 and meta["target"]["unit"] == "jod"
    assert meta["display"]["ppd"] == 90.0 and meta["settings"]["viewing"] == "display"
    # The summary speaks JOD: "16 spp, 9.61 JOD estimated, target 9.5 JOD at 90 ppd, ...".
    assert re.search(r"\d+ spp, \d\.\d\d JOD estimated, target 9\.5 JOD at 90 ppd", proc.stderr), (
        proc.stderr
    )
    # The JSON's estimate is the estimated JOD, and each pass's estimate is one (or null while
    # not yet known: the first pair, and below min_spp, where the model does not run).
    assert meta["estimated_jod"] == meta["estimated_error"]
    assert 0 < meta["estimated_jod"] <= 10
    floor = meta["settings"]["min_spp"]
    early = [p for p in meta["passes"] if p["spp_total"] < floor]
    assert len(early) >= 2 and all(p["estimated_error"] is None for p in early)
    late = [p for p in meta["passes"] if p["spp_total"] >= floor]
    assert late and all(0 < p["estimated_error"] <= 10 for p in late)
    assert meta["estimator"]["model_evaluations"] >= 1


def test_a_number_after_an_option_is_its_value_even_when_it_starts_with_a_minus():
    """``--threshold -inf`` / ``-1e3`` parse as ``--threshold=...``; a flag keeps its meaning
    (a number after it stays a positional) and nothing after ``--`` is rewritten."""
    from progressive.cli._common import _Parser

    p = _Parser(prog="t")
    p.add_argument("--threshold", type=float)
    p.add_argument("--plot", action="store_true")
    p.add_argument("rest", nargs="*")
    group = p.add_argument_group("in a group")
    group.add_argument("--quality", type=float)
    ns = p.parse_args(["--threshold", "-inf", "--quality", "-1e3"])
    assert ns.threshold == float("-inf") and ns.quality == -1000.0
    ns = p.parse_args(["--plot", "-1"])
    assert ns.plot and ns.rest == ["-1"]
    ns = p.parse_args(["--", "--threshold", "-inf"])
    assert ns.threshold is None and ns.rest == ["--threshold", "-inf"]


def test_an_abbreviated_option_reads_a_negative_number_as_its_value():
    """``--thr -inf`` is ``--threshold=-inf`` as argparse's abbreviations read it; a prefix of
    two options, or of a flag, is left to argparse (``--t -5``: "ambiguous", or "expected one
    argument"; either way exit 2)."""
    from progressive.cli._common import _Parser

    p = _Parser(prog="t")
    p.add_argument("--threshold", type=float)
    p.add_argument("--time-limit", type=float)
    p.add_argument("--plot", action="store_true")
    p.add_argument("rest", nargs="*")
    ns = p.parse_args(["--thr", "-inf", "--time", "-1e3"])
    assert ns.threshold == float("-inf") and ns.time_limit == -1000.0
    ns = p.parse_args(["--pl", "-1"])
    assert ns.plot and ns.rest == ["-1"]
    with pytest.raises(SystemExit) as exc:  # "--t" could be either: argparse says so
        p.parse_args(["--t=-5"])
    assert exc.value.code == 2
    strict = _Parser(prog="t", allow_abbrev=False)
    strict.add_argument("--threshold", type=float)
    with pytest.raises(SystemExit):
        strict.parse_args(["--thr", "-inf"])
