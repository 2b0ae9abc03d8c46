"""The judged benchmark of the JOD stop (issue 20, part 5): its peers and goals on hand-made data,
the second judge's display, the stops given on the command line, and a CI-sized real run.

The CI-sized run renders real Mitsuba scenes (tiny frames, few spp); ColorVideoVDP and
FovVideoVDP judge it where they are installed, and the judge's tests are skipped where they are
not (CI does not install them).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from benchmarks import jod_bench as jb
from benchmarks import jod_bench_report as rep
from benchmarks import toolkit as tk

JUDGED = tk.judge_available() and tk.fov_judge_available()


# --- hand-made data: the peers and the goals ----------------------------------------------------


def _rungs(curve, changes=None):
    changes = changes or [None] + [1.0 / n for n, _ in curve[1:]]
    return [
        {
            "spp": n,
            "relative_change": c,
            "jod": {"cvvdp": {"60.0": j}, "fvvdp": {"60.0": j}},
            "denoised_jod": {
                "cvvdp": {"60.0": min(j + 0.5, 10)},
                "fvvdp": {"60.0": min(j + 0.5, 10)},
            },
        }
        for (n, j), c in zip(curve, changes)
    ]


def _data(ladders, runs, *, certified=None, group=None):
    """Two judges, one display (60 ppd), presets as shipped (targets 8 / 9 / 9.5)."""
    certified = certified or {}
    group = group or {}
    scenes = [{"name": s, "group": group.get(s, "suite"), "size": [8, 8]} for s in ladders]
    return {
        "scale": {
            "ppds": [60.0],
            "name": "hand",
            "width": 8,
            "widths": {},
            "seeds": [0],
            "ladder_seeds": [0],
            "run_max_spp": 1024,
        },
        "variant": "hand",
        "mitsuba": "-",
        "code": "-",
        "seconds": 0.0,
        "complete": True,
        "judges": {"available": True, "missing": ""},
        "targets": {"draft": 8.0, "preview": 9.0, "final": 9.5},
        "presets": {p: {"min_spp": 4, "max_spp": 1024} for p in ("draft", "preview", "final")},
        "arms": {
            "jod": {"overrides": {"unit": "jod"}, "about": "", "unavailable": None},
            "jod+oidn": {"overrides": {}, "about": "", "unavailable": None},
        },
        "scenes": scenes,
        "references": {
            s: {
                "spp": 64,
                "half_jod": {"cvvdp": {"60.0": 9.95}, "fvvdp": {"60.0": 9.97}},
                "certified": {"60.0": certified.get(s, True)},
            }
            for s in ladders
        },
        "ladders": {s: {"seeds": {"0": _rungs(c)}} for s, c in ladders.items()},
        "runs": runs,
    }


def _run(scene, spp, jod, *, preset="draft", arm="jod", estimate=None, group="suite"):
    return {
        "arm": arm,
        "scene": scene,
        "group": group,
        "ppd": 60.0,
        "preset": preset,
        "seed": 0,
        "spp": spp,
        "stop_reason": "converged",
        "unit": "jod",
        "estimate": estimate,
        "jod": {"cvvdp": jod, "fvvdp": jod + 0.2},
        "passes": [[max(spp // 2, 1), None], [spp, estimate]],
    }


LADDERS = {"a": [(1, 6.0), (4, 8.0), (16, 9.6)], "b": [(1, 5.0), (4, 6.0), (16, 8.0), (64, 9.6)]}


def test_oracle_fixed_and_saving_by_hand():
    # draft (8 JOD): a reaches it at 4 spp, b at 16: the oracle totals 20, the fixed spp is 16
    # on each scene (32), the oracle itself saves 1 - 20/32.
    data = _data(LADDERS, [_run("a", 8, 8.1, estimate=8.2), _run("b", 16, 8.0, estimate=7.9)])
    out = rep.analyse(data)
    rows = {r["method"]: r for r in out["rows"] if r["preset"] == "draft"}
    assert rows["oracle"]["total_spp"] == pytest.approx(20)
    assert rows["fixed"]["fixed_spp"] == pytest.approx(16) and rows["fixed"]["total_spp"] == 32
    assert rows["oracle"]["saved"] == pytest.approx(1 - 20 / 32)
    jod = rows["jod"]
    assert jod["met"] == 1.0 and jod["total_spp"] == 24
    assert jod["oracle_ratio"] == pytest.approx(24 / 20)
    assert jod["saved"] == pytest.approx(1 - 24 / 32)
    # Per scene, both oracles (4, 16) are at or above min_spp 4 only for b (4 is not above 4).
    assert jod["scene_ratios"] == {"b": pytest.approx(1.0)}
    assert jod["scene_geomean"] == pytest.approx(1.0) and jod["scene_worst_name"] == "b"
    # |estimate - judged|: 0.1 and 0.1.
    assert jod["est_abs_median"] == pytest.approx(0.1) and jod["est_bias"] == pytest.approx(0.0)


def test_goals_read_the_ratios_to_every_peer_and_the_denoised_saving():
    runs = [
        _run("a", 8, 8.1),
        _run("b", 16, 8.0),
        _run("a", 2, 8.3, arm="jod+oidn"),
        _run("b", 4, 7.0, arm="jod+oidn"),
    ]
    out = rep.analyse(_data(LADDERS, runs))
    g = {x["arm"]: x for x in out["goals"] if x["preset"] == "draft"}
    assert g["jod"]["vs"]["fixed"] == pytest.approx(24 / 32)
    assert "oracle" not in g["jod"]["vs"] and g["jod"]["vs"]["jod+oidn"] == pytest.approx(24 / 6)
    assert g["jod+oidn"]["fewer_than_plain"] == pytest.approx(24 / 6)
    assert g["jod+oidn"]["met"] == 0.5  # b at 7.0 misses 8
    # The denoised stop is measured against the denoised ladder's oracle (0.5 JOD higher here).
    d_orc = {
        s: rep.oracle_spp(_data(LADDERS, [])["ladders"][s], 60.0, 8.0, kind="denoised_jod")
        for s in LADDERS
    }
    assert g["jod+oidn"]["oracle_ratio"] == pytest.approx(6 / sum(d_orc.values()))
    text = rep.markdown(_data(LADDERS, runs))
    assert "### Goals" in text and "| jod+oidn | suite | 60 | draft | 50% ✗" in text


def test_a_scene_whose_reference_is_not_certified_is_left_out_and_named():
    data = _data(LADDERS, [_run("a", 8, 8.1), _run("b", 16, 8.0)], certified={"b": False})
    out = rep.analyse(data)
    row = next(r for r in out["rows"] if r["method"] == "jod" and r["preset"] == "draft")
    assert row["scenes"] == 1 and row["total_spp"] == 8
    assert out["excluded"] == [{"group": "suite", "ppd": 60.0, "scene": "b", "half_jod": 9.95}]
    assert "Left out of the goals" in rep.markdown(data)


def test_the_goal_of_saving_is_called_out_of_reach_where_the_scenes_are_alike():
    alike = {"a": [(1, 6.0), (8, 8.0), (64, 9.9)], "b": [(1, 6.0), (8, 8.0), (64, 9.9)]}
    data = _data(alike, [_run("a", 8, 8.0), _run("b", 8, 8.0)])
    g = next(x for x in rep.analyse(data)["goals"] if x["preset"] == "draft")
    assert g["oracle_saved"] == pytest.approx(0.0) and g["saved"] == pytest.approx(0.0)
    assert "| jod | suite | 60 | draft | 100% ✓ (100%) | 1.00 ✓ | 0% (n/a) (0%)" in rep.markdown(
        data
    )


def test_cycles_peer_takes_the_largest_threshold_that_meets_the_target_on_the_suite():
    # Changes 1/spp: a stop at tau stops at the first rung from min_spp 4 on with 1/spp <= tau.
    data = _data(LADDERS, [])
    runs = [data["ladders"][s]["seeds"]["0"] for s in LADDERS]
    # draft: a meets 8 at 4 spp (change 0.25), b only at 16 (0.0625): tau = 1/16.
    assert rep.tune_cycles(data, list(LADDERS), 60.0, "draft") == pytest.approx(1 / 16)
    assert [rep.cycles_stop(r, 1 / 16, min_spp=4, max_spp=1024)["spp"] for r in runs] == [16, 16]
    # Never met within max_spp: the last rung allowed.
    assert rep.cycles_stop(runs[1], 1e-9, min_spp=4, max_spp=20)["spp"] == 16
    row = next(
        r for r in rep.analyse(data)["rows"] if r["method"] == "cycles" and r["preset"] == "draft"
    )
    assert row["tau"] == pytest.approx(1 / 16) and row["total_spp"] == 32 and row["met"] == 1.0


def test_held_out_scenes_use_the_suites_threshold_and_their_own_rows():
    ladders = {**LADDERS, "h": [(1, 7.0), (4, 8.5), (16, 9.8)]}
    data = _data(ladders, [_run("h", 4, 8.6, group="held-out")], group={"h": "held-out"})
    out = rep.analyse(data)
    held = [r for r in out["rows"] if r["group"] == "held-out" and r["preset"] == "draft"]
    cyc = next(r for r in held if r["method"] == "cycles")
    assert cyc["tau"] == out["cycles_tau"]["60 draft"] == pytest.approx(1 / 16)
    assert next(r for r in held if r["method"] == "jod")["scenes"] == 1


def test_the_estimate_scatter_is_drawn(tmp_path):
    data = _data(LADDERS, [_run("a", 8, 8.1, estimate=8.2), _run("b", 16, 8.0, estimate=7.9)])
    paths = rep.figures(data, tmp_path)
    assert [p.name for p in paths] == [
        "jod_bench_estimate_hand.png",
        "jod_bench_trajectories_hand_60ppd.png",
    ]
    assert all(p.stat().st_size > 1000 for p in paths)


# --- the stops under test -----------------------------------------------------------------------


def test_a_stop_of_ones_own_reads_toml_values():
    arm = jb.parse_arm(["mine", "unit=jod", "min_spp=16", "decay_guard=false", 'denoise="oidn"'])
    assert arm.overrides == {"unit": "jod", "min_spp": 16, "decay_guard": False, "denoise": "oidn"}
    with pytest.raises(tk.BadInput, match="not KEY=VALUE"):
        jb.parse_arm(["mine", "min_spp"])


def test_an_increment_adds_to_each_presets_own_value():
    arm = jb.parse_arm(["margin", "unit=jod", "quality+=0.05", "min_spp+=4"])
    assert arm.overrides == {"unit": "jod", "quality+": 0.05, "min_spp+": 4}
    for preset in jb.PRESETS:
        own = jb.progressive.resolve_settings(preset=preset)
        mine = jb.arm_settings(arm, preset)
        assert mine == {
            "unit": "jod",
            "quality": pytest.approx(own.quality + 0.05),
            "min_spp": own.min_spp + 4,
        }
        over = jb.run_overrides(arm, preset, 30.0, jb.FULL)
        assert over["ppd"] == 30.0 and over["min_spp"] == own.min_spp + 4
    with pytest.raises(tk.BadInput, match=r"unit\+= needs a numeric setting"):
        jb.check_arm(jb.parse_arm(["bad", "unit+=1"]))


@pytest.mark.parametrize(
    "argv, problem",
    [
        (["--stops", "nope"], "unknown stop 'nope' (known: jod, visibility"),
        (["--stop", "mine", "min_spp=-3"], "stop mine: "),
        (["--stop", "mine", "no_such_setting=1"], "stop mine: "),
        (["--scenes", "nope"], "unknown scene 'nope'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_anything_renders(
    argv, problem, capsys, monkeypatch
):
    def no_rendering(*args, **kwargs):
        raise AssertionError("rendered before refusing")

    monkeypatch.setattr(jb, "run", no_rendering)
    assert jb.main(["--small", *argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("benchmarks.jod_bench: ")
    assert problem in lines[0]


# --- the second judge -------------------------------------------------------------------------


def test_field_of_view_gives_the_ppd_at_the_centre():
    # pyfvvdp's ppd_centre = 1 / (2 atan(0.5 w_m / W / d) in degrees), w_m = 2 tan(fov/2) d.
    for width, ppd in ((128, 60.0), (64, 30.0), (1920, 67.0)):
        fov = tk.fovvideovdp.fov_for_ppd(width, ppd)
        w_m = 2 * math.tan(math.radians(fov / 2))
        assert 1 / (2 * math.degrees(math.atan(0.5 * w_m / width))) == pytest.approx(ppd, rel=1e-12)


@pytest.mark.skipif(not JUDGED, reason="ColorVideoVDP and FovVideoVDP are not installed")
def test_second_judge_scores_identity_10_and_noise_lower_at_30_ppd():
    rng = np.random.default_rng(5)
    ref = np.full((40, 48, 3), 0.4, np.float32)
    noisy = np.maximum(ref + rng.normal(0, 0.05, ref.shape).astype(np.float32), 0)
    j60, j30 = tk.fov_judge(ppd=60.0), tk.fov_judge(ppd=30.0)
    assert j60.jod(ref, ref) == pytest.approx(10.0, abs=1e-4)
    assert 0 < j30.jod(noisy, ref) < j60.jod(noisy, ref) < 10
    assert j60.protocol.as_dict()["eotf"] == "linear"
    assert j60.protocol.as_dict()["display"]["torch_threads"] == 1


@pytest.mark.slow
@pytest.mark.skipif(not JUDGED, reason="ColorVideoVDP and FovVideoVDP are not installed")
def test_second_judge_gives_the_same_jod_whichever_package_is_imported_first():
    code = (
        "import sys, numpy as np\n"
        "if sys.argv[1] == 'fvvdp-first':\n    import pyfvvdp\n"
        "from benchmarks import toolkit as tk\n"
        "r = np.random.default_rng(1); ref = np.full((24, 32, 3), 0.5, np.float32)\n"
        "t = np.maximum(ref + r.normal(0, 0.05, ref.shape).astype(np.float32), 0)\n"
        "print(repr(tk.fov_judge(ppd=60).jod(t, ref)))\n"
    )
    out = [
        subprocess.run(
            [sys.executable, "-c", code, order],
            capture_output=True,
            text=True,
            cwd=tk.ROOT,
            timeout=300,
        )
        .stdout.strip()
        .splitlines()[-1]
        for order in ("fvvdp-first", "cvvdp-first")
    ]
    assert out[0] == out[1]


# --- the CI-sized run -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The CI-sized benchmark, every cache in a fresh folder (so it really renders), then again
    from those caches; judged where the judges are installed."""
    from benchmarks import jod_estimator, judged_references

    folder = tmp_path_factory.mktemp("jod_bench")
    saved = jb.CACHE, judged_references.CACHE_DIR, jod_estimator.CACHE
    jb.CACHE, judged_references.CACHE_DIR, jod_estimator.CACHE = (
        folder / "jod_bench",
        folder / "judged_refs",
        folder / "jod_ladders",
    )
    try:
        argv = ["--small", "--out", str(folder / "out")] + ([] if JUDGED else ["--no-judge"])
        assert jb.main(argv) == 0
        first = tk.read_json(folder / "out" / "jod_bench_small.json")
        assert jb.main(argv) == 0
        second = tk.read_json(folder / "out" / "jod_bench_small.json")
    finally:
        jb.CACHE, judged_references.CACHE_DIR, jod_estimator.CACHE = saved
    return first, second, folder


@pytest.mark.slow
def test_small_run_has_every_run_of_each_available_stop(small):
    data, _, _ = small
    sc = data["scale"]
    for name, arm in data["arms"].items():
        runs = [r for r in data["runs"] if r["arm"] == name]
        if arm["unavailable"]:
            # A stop the package cannot run yet says why, in the package's words, and has no runs.
            assert runs == [] and len(arm["unavailable"]) > 10
            continue
        assert len(runs) == len(sc["suite"]) * len(sc["ppds"]) * 3 * len(sc["seeds"])
        for r in runs:
            assert 1 <= r["spp"] <= sc["run_max_spp"] and r["passes"][-1][0] == r["spp"]
            assert r["unit"] == jb.ARMS[name].overrides["unit"]
    assert {"jod", "visibility"} <= {n for n, a in data["arms"].items() if not a["unavailable"]}


@pytest.mark.slow
def test_small_run_from_its_caches_is_the_same_run(small):
    first, second, folder = small
    strip = lambda d: [{k: v for k, v in r.items() if k != "wall_s"} for r in d["runs"]]
    assert strip(first) == strip(second) and first["ladders"] == second["ladders"]
    assert list((folder / "jod_bench" / "runs").glob("*.npz"))


@pytest.mark.slow
def test_small_run_ladders_are_prefix_sums_with_the_relative_change(small):
    data, _, _ = small
    for lad in data["ladders"].values():
        for rungs in lad["seeds"].values():
            assert [r["spp"] for r in rungs] == [2**j for j in range(len(rungs))]
            assert rungs[0]["relative_change"] is None
            assert all(r["relative_change"] > 0 for r in rungs[1:])


@pytest.mark.slow
def test_small_run_report_leaves_the_judge_out_only_where_it_is_missing(small):
    data, _, folder = small
    text = (folder / "out" / "jod_bench_small.md").read_text()
    if JUDGED:
        assert "### References" in text and "### Goals" in text
        for r in data["runs"]:
            assert 0 < r["jod"]["cvvdp"] <= 10 and 0 < r["jod"]["fvvdp"] <= 10
        for ref in data["references"].values():
            assert set(ref["half_jod"]) == {"cvvdp", "fvvdp"}
    else:
        assert "Judge columns left out" in text and all(r["jod"] is None for r in data["runs"])
    assert json.loads((folder / "out" / "jod_bench_small.json").read_text())["complete"]


def test_the_estimate_along_the_run_is_read_against_the_ladder_at_each_pass():
    run = _run("a", 16, 9.6, preset="final", estimate=9.5)
    run["passes"] = [[2, None], [4, 8.5], [8, 9.0], [100, 9.9]]  # 100 spp: off the ladder
    bias = rep.pass_bias(_data(LADDERS, [run]))
    # The ladder of a is 8.0 at 4 spp and 8.8 at 8 (half way in log2 between 8.0 and 9.6).
    [band] = [b for b in bias if b["arm"] == "jod"]
    assert band["band"] == [8.0, 9.0] and band["passes"] == 2
    assert band["median"] == pytest.approx(((8.5 - 8.0) + (9.0 - 8.8)) / 2)
    assert band["max"] == pytest.approx(0.5) and band["max_scene"] == "a"
