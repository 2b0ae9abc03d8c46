"""The unit study's analysis (benchmarks/unit_study.py) on hand-made points: no renders, no judge."""

from __future__ import annotations

import math

import pytest

from benchmarks import unit_study as us


def _curve(scene, ppd, lum, spp_jod_units):
    """Points of one (scene, display) curve: (spp, jod, {unit: value})."""
    return [
        {
            "scene": scene,
            "ppd": ppd,
            "luminance": lum,
            "luminance_scale": 100.0,
            "spp": n,
            "jod": j,
            "units": u,
            "estimates": u,
        }
        for n, j, u in spp_jod_units
    ]


def test_crossing_interpolates_the_unit_in_log_between_rungs():
    # JOD 8 at unit 20, JOD 9 at unit 10: 8.5 JOD is crossed at sqrt(20 * 10).
    pts = _curve(
        "a", 60.0, "normal", [(1, 7.0, {"u": 40.0}), (2, 8.0, {"u": 20.0}), (4, 9.0, {"u": 10.0})]
    )
    (c,) = us.crossings(pts, "u", 8.5)
    assert c["value"] == pytest.approx(math.sqrt(200.0))
    assert us.crossings(pts, "u", 9.5) == []  # never reached: left out
    assert us.crossings(pts, "u", 6.5) == []  # above it from the first rung: left out


def test_analysis_prefers_the_unit_whose_crossings_agree():
    # Two curves: unit "good" crosses every JOD at the same value on both, "bad" at values a
    # factor 4 apart; the analysis must choose "good", and its table must hold that value.
    good = lambda j: 10 ** ((10.0 - j) / 2)  # JOD = 10 - 2 log10(unit), on both curves
    rows = []
    for scene, scale in (("a", 1.0), ("b", 4.0)):
        rows += _curve(
            scene,
            60.0,
            "normal",
            [
                (2**i, j, {"good": good(j), "bad": scale * good(j), "relative": scale * good(j)})
                for i, j in enumerate((7.0, 7.5, 8.0, 8.5, 9.0, 9.5, 9.8))
            ],
        )
    rows += _curve(
        "c",
        60.0,
        "normal",
        [
            (2**i, j, {"good": good(j), "bad": 2 * good(j), "relative": 2 * good(j)})
            for i, j in enumerate((7.0, 7.5, 8.0, 8.5, 9.0, 9.5, 9.8))
        ],
    )
    data = {
        "points": rows,
        "references": [],
        "scenes": ["a", "b", "c"],
        "width_px": 64,
        "protocol": {},
    }
    saved = dict(us.CANDIDATES)
    try:
        us.CANDIDATES.clear()
        us.CANDIDATES.update(
            {"relative": ("relative", {}), "good": ("visibility", {}), "bad": ("visibility", {})}
        )
        analysis = us.analyse(data)
    finally:
        us.CANDIDATES.clear()
        us.CANDIDATES.update(saved)
    assert analysis["chosen"] == "good"
    assert analysis["candidates"]["good"]["at"]["9.0"]["max_over_min"] == pytest.approx(1.0)
    assert analysis["candidates"]["bad"]["at"]["9.0"]["max_over_min"] == pytest.approx(4.0)
    assert analysis["candidates"]["good"]["fit"]["rms_jod_residual"] == pytest.approx(0, abs=1e-9)
    row = next(r for r in analysis["mapping"] if r["jod"] == 9.0)
    assert row["min"] == pytest.approx(good(9.0)) and row["curves"] == 3


def test_noisy_references_are_left_out():
    rows = _curve("a", 30.0, "normal", [(1, 7.0, {"relative": 1.0}), (2, 9.0, {"relative": 0.5})])
    data = {
        "points": rows,
        "references": [
            {
                "scene": "a",
                "ppd": 30.0,
                "luminance": "normal",
                "halves_jod": us.REFERENCE_MIN_JOD - 0.1,
                "residual": {},
            }
        ],
    }
    saved = dict(us.CANDIDATES)
    try:
        us.CANDIDATES.clear()
        us.CANDIDATES.update({"relative": ("relative", {})})
        analysis = us.analyse(data)
    finally:
        us.CANDIDATES.clear()
        us.CANDIDATES.update(saved)
    assert analysis["excluded"] == [["a", "normal"]]
