"""The files a render leaves: strict JSON, and no temporary left behind by a killed writer."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from progressive.outputs import remove_temporaries, strict_json, write_json
from progressive.result import PassRecord, RenderResult
from progressive.settings import Settings

SCENE = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli", "render"]


def _reject_constant(name):
    raise ValueError(f"not strict JSON: {name}")


def test_json_is_strict_and_null_stands_for_missing_or_infinite(tmp_path):
    result = RenderResult(
        image=np.zeros((4, 4, 3), np.float32),
        spp=4,
        stop_reason="max_spp",
        estimated_error=math.inf,
        passes=(PassRecord(2, 2, 0.1, None), PassRecord(4, 2, 0.1, math.inf)),
        settings=Settings(fov_deg=40.0),
        seed=0,
        ppd=1.0,
        wall_s=1.0,
        render_s=0.5,
        tile_errors=np.array([[np.nan, 0.5]]),
    )
    path = write_json(
        tmp_path / "r.json",
        {**result.to_json_dict(), "x": np.float32("nan"), "n": np.int64(3), "ok": np.bool_(True)},
    )
    data = json.loads(path.read_text(), parse_constant=_reject_constant)
    assert data["estimated_error"] is None
    assert [p["estimated_error"] for p in data["passes"]] == [None, None]
    assert data["tile_errors"] == [[None, 0.5]] and data["x"] is None
    assert data["n"] == 3 and data["ok"] is True
    assert strict_json({"a": (1.0, -math.inf)}) == {"a": [1.0, None]}


def test_remove_temporaries_takes_only_the_writers_leftovers(tmp_path):
    out = tmp_path / "i.exr"
    left = [
        tmp_path / ".i.ckpt.ab12cd34.tmp.npz",
        tmp_path / ".i.k9_xq0ww.tmp.exr",
        tmp_path / ".i.zzzzzzzz.tmp.json",
    ]
    kept = [
        tmp_path / "i.ckpt.npz",
        tmp_path / ".other.ab12cd34.tmp.exr",
        tmp_path / ".i.short.tmp.exr",
    ]
    for p in left + kept:
        p.write_bytes(b"x")
    assert sorted(remove_temporaries(out)) == sorted(left)
    assert all(p.exists() for p in kept) and not any(p.exists() for p in left)


@pytest.mark.slow
def test_resume_cleans_what_a_sigkill_left_mid_write(tmp_path):
    out = tmp_path / "i.exr"
    stale = tmp_path / ".i.ckpt.q1w2e3r4.tmp.npz"  # as a SIGKILL during np.savez leaves it
    stale.write_bytes(b"half a checkpoint")
    proc = subprocess.run(
        [*CLI, str(SCENE), "-o", str(out), "--max-spp", "4", "--resume", "-q"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert not stale.exists()
    assert out.exists() and out.with_suffix(".ckpt.npz").exists()
    json.loads(out.with_suffix(".json").read_text(), parse_constant=_reject_constant)
