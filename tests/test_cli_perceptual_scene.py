"""``progressive render`` of a scene whose integrator is already ``perceptual``.

The scene's own settings (preset, threshold, caps, schedule, ...) are the render's, under the
command-line flags; a bad setting in the scene (an unknown preset) is a one-line error, exit 2,
before any rendering. Real CLI subprocesses on the small test scene.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SMALL = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli", "render"]
PATH_INTEGRATOR = """    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>"""


def wrapped(tmp_path: Path, params: str) -> Path:
    xml = SMALL.read_text()
    assert PATH_INTEGRATOR in xml
    xml = xml.replace(
        PATH_INTEGRATOR,
        f"""    <integrator type="perceptual">
        <integrator type="path">
            <integer name="max_depth" value="$max_depth"/>
        </integrator>
{params}
    </integrator>""",
    )
    path = tmp_path / "wrapped.xml"
    path.write_text(xml)
    return path


def run(*args):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=180)


def test_the_scenes_perceptual_settings_are_used(tmp_path):
    scene = wrapped(
        tmp_path,
        """        <string name="preset" value="draft"/>
        <float name="threshold" value="0.25"/>
        <integer name="max_spp" value="24"/>
        <string name="schedule" value="fixed"/>""",
    )
    out = tmp_path / "a.exr"
    proc = run(scene, "-o", out, "-q")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(out.with_suffix(".json").read_text())["settings"]
    assert (s["preset"], s["threshold"], s["max_spp"], s["schedule"]) == (
        "draft",
        0.25,
        24,
        "fixed",
    )


def test_flags_override_the_scenes_settings(tmp_path):
    scene = wrapped(
        tmp_path,
        """        <string name="preset" value="draft"/>
        <float name="threshold" value="0.25"/>
        <integer name="max_spp" value="24"/>""",
    )
    out = tmp_path / "b.exr"
    proc = run(
        scene, "-o", out, "-q", "--threshold", "0.4", "--max-spp", "8", "--preset", "preview"
    )
    assert proc.returncode == 0, proc.stderr
    s = json.loads(out.with_suffix(".json").read_text())["settings"]
    assert (s["preset"], s["threshold"], s["max_spp"]) == ("preview", 0.4, 8)


@pytest.mark.parametrize(
    "params, message",
    [
        ('<string name="preset" value="finall"/>', "unknown preset 'finall'"),
        ('<float name="threshold" value="-1"/>', "threshold must be positive"),
        (
            '<integer name="min_spp" value="64"/><integer name="max_spp" value="8"/>',
            "min_spp (64) is larger than max_spp (8)",
        ),
    ],
)
def test_bad_settings_in_the_scene_are_one_line_errors(tmp_path, params, message):
    out = tmp_path / "c.exr"
    proc = run(wrapped(tmp_path, "        " + params), "-o", out, "-q")
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert message in lines[0] and "perceptual" in lines[0], lines[0]
    assert not out.exists()


def test_a_threshold_flag_replaces_the_scenes_quality(tmp_path):
    # The scene's target is a quality, the flag's a threshold: the flag's is the one target.
    scene = wrapped(
        tmp_path,
        """        <float name="quality" value="8.5"/>
        <integer name="max_spp" value="8"/>""",
    )
    out = tmp_path / "d.exr"
    proc = run(scene, "-o", out, "-q", "--threshold", "0.3")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(out.with_suffix(".json").read_text())["settings"]
    assert (s["threshold"], s["quality"], s["max_spp"]) == (0.3, 0.0, 8)


def test_a_flag_that_clashes_with_the_scene_is_a_one_line_error(tmp_path):
    # Each valid alone: the scene caps at 8 spp, the flag asks for 64 before the stop.
    scene = wrapped(tmp_path, '        <integer name="max_spp" value="8"/>')
    out = tmp_path / "e.exr"
    proc = run(scene, "-o", out, "-q", "--min-spp", "64")
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "min_spp (64) is larger than max_spp (8)" in lines[0], lines[0]
    assert not out.exists() and not out.with_suffix(".json").exists()
