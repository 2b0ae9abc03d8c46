"""Bad input that used to get through: each is one line, exit code 2, found before rendering.

CLI inputs are tried through the real command (a subprocess); Python API misuse raises a
TypeError or ValueError at the call, naming the argument.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_errors import one_line_error

import progressive
from progressive import batch

SCENE = Path(__file__).parent / "data" / "small.xml"
BROKEN_XML = '<scene version="3.0.0"><shape type="no_such_plugin"/></scene>\n'
CLI = [sys.executable, "-m", "progressive.cli"]


def run(*args, timeout=120):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--threshold", "inf"], "threshold must be a finite number"),
        (["--threshold", "nan"], "threshold must be a finite number"),
        (["--time-limit", "nan"], "time_limit_s must be a finite number"),
        (["--time-limit", "inf"], "time_limit_s must be a finite number"),
        (["--seed", "-1"], "seed must be in [0, 2**32)"),
        (["--seed", str(1 << 32)], "seed must be in [0, 2**32)"),
        (["-D", "width=0"], "the film is 0 x 32 pixels"),
        (["-D", "width=60000", "-D", "height=60000"], "a pass can hold"),
        (["-D", "optimize=false"], "-D optimize: Mitsuba's loader takes this name"),
    ],
)
def test_render_refuses_before_rendering(tmp_path, flags, message):
    out = tmp_path / "o.exr"
    proc = run("render", SCENE, "-o", out, "-q", *flags)
    one_line_error(proc, message)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_nan_in_a_config_file_is_refused(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("fov_deg = nan\n")
    one_line_error(
        run("render", SCENE, "-o", tmp_path / "o.exr", "--config", config),
        "fov_deg must be a finite number",
    )


def test_folders_are_named_as_folders(tmp_path):
    folder = tmp_path / "f.exr"
    folder.mkdir()
    one_line_error(run("render", SCENE, "-o", folder), f"output {folder} is a folder")
    one_line_error(
        run("render", SCENE, "-o", tmp_path / "o.exr", "--config", tmp_path),
        "is a folder: give a TOML file",
    )
    one_line_error(run("compare", tmp_path, tmp_path, "--fov", "40"), "is a folder")


@pytest.fixture(scope="module")
def image_pair(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pair")
    from metric_core import write_exr

    rng = np.random.default_rng(1)
    a = rng.uniform(0.1, 1.0, (24, 32, 3)).astype(np.float32)
    write_exr(folder / "a.exr", a)
    write_exr(folder / "b.exr", a * 1.1)
    return folder / "a.exr", folder / "b.exr"


def test_compare_tile_larger_than_the_image(image_pair, tmp_path):
    a, b = image_pair
    one_line_error(
        run("compare", a, b, "--fov", "40", "--map", tmp_path / "m.png", "--tile", "100000"),
        "--tile 100000 is larger than the image (32 x 24 pixels)",
    )
    assert not (tmp_path / "m.png").exists()


def test_compare_into_a_closed_pipe_is_quiet(image_pair):
    a, b = image_pair
    proc = subprocess.Popen(
        [*CLI, "compare", str(a), str(b), "--fov", "40", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # as `| head -c0` does
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, 141), err  # 0 if it wrote before the pipe closed
    assert b"Broken pipe" not in err and b"Traceback" not in err


def test_batch_unknown_variant_fails_at_once(tmp_path):
    proc = run(
        "batch", SCENE, "-o", f"{tmp_path}/{{seed}}.exr", "-m", "nope", "--workers", "0", "-q"
    )
    one_line_error(proc, "unknown Mitsuba variant 'nope'")
    assert not list(tmp_path.iterdir())


def test_batch_summary_location_is_checked_first(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = f"{tmp_path}/out/{{seed}}.exr"
    one_line_error(
        run("batch", SCENE, "-o", out, "--summary", blocker / "s.json", "--workers", "0", "-q"),
        "the summary cannot be written",
    )
    (tmp_path / "sdir").mkdir()
    one_line_error(
        run("batch", SCENE, "-o", out, "--summary", tmp_path / "sdir", "--workers", "0", "-q"),
        "is a folder",
    )
    assert not (tmp_path / "out").exists()


def test_batch_output_that_is_a_folder(tmp_path):
    (tmp_path / "0.exr").mkdir()
    one_line_error(
        run("batch", SCENE, "-o", f"{tmp_path}/{{seed}}.exr", "--workers", "0", "-q"), "is a folder"
    )


def test_batch_does_not_retry_a_deterministic_failure(tmp_path):
    broken = tmp_path / "broken.xml"
    broken.write_text(BROKEN_XML)
    jobs = batch.jobs_from_scenes([str(broken)], output=str(tmp_path / "{scene}.exr"))
    result = batch.run_batch(jobs, workers=0, retries=2, progress=False)
    (job,) = result.jobs
    assert job.status == "failed" and job.attempts == 1
    assert "no_such_plugin" in job.error


@pytest.mark.parametrize(
    "kwargs, kind, message",
    [
        (dict(seed="x"), TypeError, "seed must be an integer"),
        (dict(seed=1.5), TypeError, "seed must be an integer"),
        (dict(seed=-3), ValueError, "seed must be in"),
        (dict(seed=1 << 40), ValueError, "seed must be in"),
        (dict(progress="yes"), TypeError, "progress must be True, False or a callable"),
    ],
)
def test_api_misuse_fails_at_the_call(kwargs, kind, message):
    with pytest.raises(kind, match=message.replace("[", r"\[").replace("(", r"\(")):
        progressive.render(str(SCENE), **kwargs)


def test_measure_error_needs_settings():
    image = np.ones((16, 16, 3), np.float32)
    with pytest.raises(TypeError, match="settings must be a progressive.Settings"):
        progressive.measure_error(image, image, settings=None)


def test_loop_misuse_fails_at_the_call():
    from fake_renderer import FakeRenderer

    from progressive import loop

    fake = FakeRenderer(np.full((16, 16, 3), 0.5), sigma=0.1)
    with pytest.raises(TypeError, match="settings must be a progressive.Settings"):
        loop.run(fake, None)
    with pytest.raises(TypeError, match="progress must be a callable"):
        loop.run(fake, progressive.Settings(fov_deg=40.0), progress="yes")
