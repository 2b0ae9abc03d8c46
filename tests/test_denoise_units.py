"""The study of which unit agrees with the judge on denoised frames (benchmarks/denoise_units.py),
on hand-made data: its crossings, their spread and the perfect-estimate stop.

The run itself needs ColorVideoVDP and minutes of rendering; these tests need neither.
"""

from __future__ import annotations

import math

import pytest

from benchmarks import denoise_units as du

UNITS = (*du.CANDIDATES, *du.EXTRA)
RUNGS = (4, 8, 16, 32, 64, 128, 256, 512, 1024)


def _scene(name, *, raw_scale, oidn_scale, raw_slope=0.25, oidn_slope=0.5):
    """Every unit reads ``scale / sqrt(spp)``; the judge says ``10 - slope * unit``."""
    rungs = []
    for n in RUNGS:
        raw, oidn = raw_scale / math.sqrt(n), oidn_scale / math.sqrt(n)
        jod, units = {}, {}
        for ppd in du.PPDS:
            jod[f"raw|{ppd:g}"] = 10 - raw_slope * raw
            jod[f"oidn|{ppd:g}"] = 10 - oidn_slope * oidn
            for c in UNITS:
                units[f"raw|{ppd:g}|{c}"] = raw
                units[f"oidn|{ppd:g}|{c}"] = oidn
        rungs.append({"spp": n, "jod": jod, "units": units})
    return {"scene": name, "rungs": rungs}


def test_perfect_stop_takes_the_smallest_crossing_and_the_first_rung_under_it():
    # Raw crosses 9 JOD at unit 4 (64 spp), the denoised frame at unit 2 (64 spp too).
    data = {"scenes": [_scene("a", raw_scale=32.0, oidn_scale=16.0)]}
    stop = du.perfect_stop(data, 60.0, "abs-local", 9.0)
    assert stop["threshold"] == pytest.approx(2.0)
    # Plain: raw under 2 from 256 spp. Denoised: the denoised frame is under 2 at 64.
    assert (stop["plain_spp"], stop["denoised_spp"]) == (256, 64)
    assert stop["ratio"] == pytest.approx(4.0)
    assert stop["met_plain"] == 1.0 and stop["met_denoised"] == 1.0


def test_a_denoised_frame_read_high_by_the_unit_costs_the_denoised_stop_its_saving():
    # The judge forgives the denoised frame 4x more unit error than it is read at: it crosses
    # 9 JOD at unit 8, where the raw frame needs 4; the threshold is the raw one.
    data = {"scenes": [_scene("a", raw_scale=32.0, oidn_scale=64.0, oidn_slope=0.125)]}
    analysis = du.analyse(data)
    row = analysis["60|abs-local"]["9"]
    assert row["raw"]["a+raw"] == pytest.approx(4.0)
    assert row["oidn"]["a+oidn"] == pytest.approx(8.0)
    assert row["all_spread"] == pytest.approx(2.0)
    stop = row["perfect_stop"]
    assert stop["threshold"] == pytest.approx(4.0)
    # The denoised frame is under 4 only at 256 spp, the raw frame at 64: the stop takes 64.
    assert (stop["plain_spp"], stop["denoised_spp"]) == (64, 64)
    assert "| 60 | abs-local | 9 |" in du.markdown(data, analysis)


def test_two_scenes_spread_and_a_scene_that_never_gets_there_is_capped():
    data = {
        "scenes": [
            _scene("a", raw_scale=32.0, oidn_scale=16.0),
            _scene("b", raw_scale=128.0, oidn_scale=64.0),
        ]
    }
    row = du.analyse(data)["60|abs-local"]["9"]
    assert row["raw_spread"] == pytest.approx(1.0)  # both cross at unit 4 (64, 1024 spp)
    # Scene b's raw frame is under the threshold (2) only beyond the ladder: capped; its
    # denoised frame gets there at the top rung.
    stop = row["perfect_stop"]
    assert stop["per_scene"]["b"]["plain"][2] == "cap"
    assert stop["plain_spp"] == 256 + du.TOP_SPP
    assert stop["denoised_spp"] == 64 + 1024
