"""The estimator study's split table (``benchmarks.jod_estimator_report.split_report``): one frame's
estimate from its 1:1 and its 3:1 split, paired by scene, seed, display and rung."""

from __future__ import annotations

from benchmarks.jod_estimator_report import split_report


def _row(scene, split, spp, true, est, seed=0, ppd=60.0):
    return {
        "scene": scene,
        "seed": seed,
        "ppd": ppd,
        "spp": spp,
        "split": split,
        "true": true,
        "deflated_2": est,
    }


def test_the_split_table_pairs_one_frames_two_splits_per_scene():
    rows = [
        _row("a", "1:1", 16, 8.0, 8.1),
        _row("a", "3:1", 16, 8.0, 8.5),
        _row("a", "1:1", 32, 8.5, 8.5),
        _row("a", "3:1", 32, 8.5, 8.7),
        _row("b", "1:1", 16, 9.0, 8.9),
        _row("b", "3:1", 16, 9.0, 9.0),
        _row("b", "1:1", 64, 9.9, 9.9),  # judged above the range: left out
        _row("b", "3:1", 64, 9.9, 9.5),
        _row("c", "1:1", 16, 8.0, 8.0),  # no 3:1 of the same frame: left out
    ]
    text = split_report({"rows": rows})
    lines = {ln.split(" | ")[0]: ln for ln in text.splitlines() if ln.startswith("| ")}
    assert lines["| a"] == "| a | 2 | +0.05, +0.09 | +0.35, +0.47 |"
    assert lines["| b"] == "| b | 1 | -0.10, -0.10 | +0.00, +0.00 |"
    assert "| c" not in lines
    assert lines["| all"].startswith("| all | 3 | +0.00, ")
