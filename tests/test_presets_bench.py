"""The presets benchmark of issue 11 (part 5): its logic, the held-out scenes, and a CI-sized run.

The CI-sized run renders real Mitsuba scenes but does not need ColorVideoVDP: where it is not
installed (CI), the judge columns are left out with the reason; here the judge is made missing
on purpose so that this path is tested on every machine.
"""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from benchmarks import presets_bench as pb
from benchmarks import realscenes

# --- the oracle and the tables, on hand-made data ----------------------------------------------


def test_oracle_interpolates_in_log2_spp_between_the_straddling_rungs():
    curve = [(1, 7.0), (2, 8.0), (4, 9.0), (8, 9.6)]
    assert pb.oracle_spp(curve, 8.0) == pytest.approx(2.0)
    # Half way from 9.0 to 9.6 in JOD is half way from 4 to 8 in log2: 4 * sqrt(2).
    assert pb.oracle_spp(curve, 9.3) == pytest.approx(4 * math.sqrt(2))
    assert pb.oracle_spp(curve, 6.0) == 1.0  # met at the first rung
    assert pb.oracle_spp(curve, 9.9) is None  # never met on the ladder
    assert pb.oracle_spp([], 9.0) is None


def test_median_curve_takes_the_median_over_seeds_at_the_common_rungs():
    lad = {
        "seeds": {
            "0": [{"spp": 1, "jod": {"60.0": 7.0}}, {"spp": 2, "jod": {"60.0": 8.0}}],
            "1": [
                {"spp": 1, "jod": {"60.0": 8.0}},
                {"spp": 2, "jod": {"60.0": 9.0}},
                {"spp": 4, "jod": {"60.0": 9.5}},
            ],
        }
    }
    assert pb.median_curve(lad, 60.0) == [(1, 7.5), (2, 8.5)]


def _data(runs_spp, runs_jod, ladders):
    scenes = [{"name": s, "group": "suite", "size": [8, 8]} for s in ladders]
    runs = [
        {
            "scene": s,
            "group": "suite",
            "ppd": 60.0,
            "preset": p,
            "seed": 0,
            "spp": runs_spp[s],
            "jod": runs_jod[s],
            "stop_reason": "converged",
            "wall_s": 1.0,
        }
        for s in ladders
        for p in pb.PRESETS
    ]
    return {
        "scenes": scenes,
        "runs": runs,
        "scale": {"ppds": [60.0]},
        "references": {
            s: {"spp": 8, "seconds": 1.0, "half_jod": {"60.0": 9.95}, "clearly_better": True}
            for s in ladders
        },
        "judge": {"available": True},
        "targets": dict(pb.JOD_TARGETS),
        "ladders": {
            s: {
                "seeds": {"0": [{"spp": n, "jod": {"60.0": j}} for n, j in c]},
                "seconds_per_spp": 0.01,
            }
            for s, c in ladders.items()
        },
    }


def test_analyse_saved_oracle_ratio_and_met_share_by_hand():
    # Scene a meets every target at 4 spp, b at 16: the oracle is 4 and 16, the fixed baseline
    # 16 (the smallest single spp meeting it everywhere). Runs take 8 and 16 spp.
    ladders = {"a": [(1, 7.0), (4, 9.9), (16, 9.95)], "b": [(1, 6.0), (4, 7.5), (16, 9.9)]}
    data = _data({"a": 8, "b": 16}, {"a": 9.9, "b": 8.5}, ladders)
    # Every target lies between the rungs 1 and 4 on a, and between 4 and 16 on b.
    out = pb.analyse(data)
    row = next(r for r in out["rows"] if r["preset"] == "draft")
    oracle_a = pb.oracle_spp(ladders["a"], 8.0)
    oracle_b = pb.oracle_spp(ladders["b"], 8.0)
    assert row["oracle_total"] == pytest.approx(oracle_a + oracle_b)
    assert row["oracle_ratio"] == pytest.approx(24 / (oracle_a + oracle_b))
    assert row["baseline_spp"] == pytest.approx(oracle_b)
    assert row["saved"] == pytest.approx(1 - 24 / (2 * oracle_b))
    assert row["met"] == 1.0
    final = next(r for r in out["rows"] if r["preset"] == "final")
    assert final["met"] == 0.5 and final["jod_min"] == 8.5  # b at 8.5 misses 9.5
    assert final["baseline_wall_s"] == pytest.approx(final["baseline_spp"] * 0.02)


def test_analyse_says_where_the_ladder_never_met_the_target():
    ladders = {"a": [(1, 7.0), (4, 9.9)], "b": [(1, 6.0), (4, 9.2)]}
    out = pb.analyse(_data({"a": 4, "b": 4}, {"a": 9.9, "b": 9.2}, ladders))
    final = next(r for r in out["rows"] if r["preset"] == "final")
    # The oracle and the saving then stand over scene a alone, and say so.
    assert final["unreached"] == ["b"] and final["baseline_spp"] == pytest.approx(
        pb.oracle_spp(ladders["a"], 9.5)
    )
    assert final["saved"] == pytest.approx(1 - 4 / final["baseline_spp"])
    assert "† (not reached on b)" in pb.markdown(
        {
            **_data({"a": 4, "b": 4}, {"a": 9.9, "b": 9.2}, ladders),
            **out,
            "scale": {
                "name": "t",
                "width": 8,
                "ppds": [60.0],
                "seeds": [0],
                "ladder_seeds": [0],
                "run_max_spp": 64,
                "ladder_max_spp": 4,
                "reference_max_spp": 8,
                "reference_ppds": [60.0],
            },
            "variant": "v",
            "mitsuba": "m",
            "seconds": 1.0,
            "presets": {
                p: {
                    "threshold": 0.1,
                    "schedule": "doubling",
                    "min_spp": 4,
                    "max_spp": 64,
                    "model": "model3",
                }
                for p in pb.PRESETS
            },
        }
    )


# --- the held-out scenes: the manifest, and materialising from a real git repository ------------


def test_manifest_pins_every_scene_to_a_commit_with_a_licence():
    scenes = realscenes.load_manifest()
    assert len(scenes) >= 4
    for s in scenes.values():
        assert len(s.commit) == 40 and s.licence and s.repo.count("/") == 1
        # Only the film size changes: every define and edit that is not the size is refused.
        for value in [*s.defines_for(256).values(), *(e[2] for e in s.edits_for(256))]:
            assert "256" in value or str(s.height_for(256)) in value
        assert s.height_for(256) == round(256 * s.size[1] / s.size[0])


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


def test_materialise_writes_the_pinned_files_with_their_edits_and_provenance(tmp_path, monkeypatch):
    work = tmp_path / "work"
    (work / "s" / "meshes").mkdir(parents=True)
    (work / "s" / "scene.xml").write_text('<film><integer name="width" value="768"/></film>')
    (work / "s" / "meshes" / "m.obj").write_text("v 0 0 0\n")
    _git(work, "init", "-q")
    _git(work, "-c", "user.name=t", "-c", "user.email=t@t", "add", ".")
    _git(work, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=work, capture_output=True, text=True, check=True
    ).stdout.strip()
    # A later commit changes the scene: the pinned commit must still be what is written.
    (work / "s" / "scene.xml").write_text("changed")
    _git(work, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "two")
    mirrors = tmp_path / "mirrors"
    (mirrors / "o+r").mkdir(parents=True)
    (mirrors / "o+r" / "repo").symlink_to(work / ".git")
    monkeypatch.setattr(realscenes, "CACHE_DIR", tmp_path / "cache")
    scene = realscenes.RealScene(
        name="t",
        repo="o/r",
        commit=commit,
        scene="s/scene.xml",
        assets=("s/meshes",),
        licence="test",
        size=(768, 512),
        defines={"res": "{width}"},
        xml_edits=(("s/scene.xml", 'value="768"', 'value="{width}"'),),
        why="test",
    )
    xml = realscenes.materialise(scene, width=128, mirrors=mirrors)
    assert xml.read_text() == '<film><integer name="width" value="128"/></film>'
    assert (xml.parent / "meshes" / "m.obj").read_text() == "v 0 0 0\n"
    prov = json.loads((xml.parent.parent / "provenance.json").read_text())
    assert prov["commit"] == commit and prov["size"] == [128, 85]
    assert {f["path"] for f in prov["files"]} == {"s/scene.xml", "s/meshes/m.obj"}
    assert scene.defines_for(128) == {"res": "128"}

    bad = realscenes.RealScene(
        **{**scene.__dict__, "name": "u", "xml_edits": (("s/scene.xml", "nowhere", "x"),)}
    )
    with pytest.raises(realscenes.RealSceneError, match="matches 0 times"):
        realscenes.materialise(bad, width=128, mirrors=mirrors)
    with pytest.raises(realscenes.RealSceneError, match="git clone --mirror"):
        realscenes.materialise(scene, width=64, mirrors=tmp_path / "none")


# --- the CI-sized run, without the judge ---------------------------------------------------------


def test_small_run_without_the_judge_renders_every_preset_and_says_why_columns_are_missing(
    tmp_path, monkeypatch
):
    from benchmarks.toolkit import judging as judge

    def missing():
        raise judge.JudgeMissing("the judge needs ColorVideoVDP, which is not installed")

    monkeypatch.setattr(judge, "require", missing)
    monkeypatch.setattr(pb.judged_references, "CACHE_DIR", tmp_path / "refs")
    assert pb.main(["--small", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "presets_bench_small.json").read_text())
    assert not data["judge"]["available"] and "not installed" in data["judge"]["missing"]
    assert len(data["runs"]) == (
        len(pb.SMALL.suite) * len(pb.SMALL.ppds) * len(pb.PRESETS) * len(pb.SMALL.seeds)
    )
    by = {(r["scene"], r["ppd"], r["preset"]): r for r in data["runs"]}
    for scene in pb.SMALL.suite:
        for ppd in pb.SMALL.ppds:
            spp = [by[(scene, ppd, p)]["spp"] for p in pb.PRESETS]
            # A stricter preset never stops earlier (same seed, same passes, lower threshold).
            assert spp == sorted(spp) and all(1 <= n <= pb.SMALL.run_max_spp for n in spp)
        # A coarser display (30 ppd) shows more noise: the final preset takes at least as long.
        assert by[(scene, 30.0, "final")]["spp"] >= by[(scene, 60.0, "final")]["spp"]
    for row in data["rows"]:
        assert row["met"] is None and row["total_spp"] > 0 and row["wall_s"] > 0
    text = (tmp_path / "presets_bench_small.md").read_text()
    assert "Judge columns left out" in text and "not installed" in text
    for s in data["scenes"]:
        ref = data["references"][s["name"]]
        assert ref["spp"] == pb.SMALL.reference_start_spp and ref["clearly_better"] is None


def test_full_run_refuses_to_start_without_the_judge(monkeypatch, capsys):
    from benchmarks.toolkit import judging as judge

    def missing():
        raise judge.JudgeMissing("the judge needs ColorVideoVDP, which is not installed: pip ...")

    monkeypatch.setattr(judge, "require", missing)
    assert pb.main(["--scenes", "cornell_box"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not installed" in err[0]


@pytest.mark.skipif(
    not __import__("benchmarks.toolkit").toolkit.judge_available(),
    reason="ColorVideoVDP (the [judge] extra) is not installed",
)
def test_judged_reference_grows_until_half_against_half_is_clearly_better(tmp_path):
    # A fake renderer whose noise falls like 1/sqrt(spp): the reference must grow until the
    # judge scores one half against the other >= 9.9, and resume from its cache.
    from benchmarks.toolkit import judging as judge
    from progressive import PassSums

    rng_base = np.linspace(0.2, 0.8, 48 * 48 * 3).reshape(48, 48, 3)

    class Noisy:
        width = height = 48

    def render_pass(_r, spp, seed):
        rng = np.random.default_rng(seed)
        noise = rng.normal(0, 0.5, (48, 48, 3)) * math.sqrt(spp)
        return PassSums(rng_base * spp + noise, np.full((48, 48), float(spp)))

    j = [judge.Judge(ppd=30.0, luminance_scale=100.0, with_flip=False)]
    ref = pb.judged_references.judged_reference(
        "fake",
        "fake-identity",
        Noisy(),
        j,
        start_spp=2,
        max_spp=1 << 20,
        render_pass=render_pass,
        mitsuba_version="none",
        cache_dir=tmp_path,
    )
    assert ref.clearly_better and ref.spp > 2
    assert [n for n, _p, _q in ref.history] == sorted(n for n, _p, _q in ref.history)
    assert ref.history[0][2] < pb.judged_references.REFERENCE_JOD
    again = pb.judged_references.judged_reference(
        "fake",
        "fake-identity",
        Noisy(),
        j,
        start_spp=2,
        max_spp=1 << 20,
        render_pass=lambda *a: pytest.fail("cached: nothing to render"),
        mitsuba_version="none",
        cache_dir=tmp_path,
    )
    assert again.spp == ref.spp and np.array_equal(again.image, ref.image)


def test_merge_adds_the_runs_of_split_processes_and_refuses_a_run_measured_twice():
    ladders = {"a": [(1, 7.0), (4, 9.9)], "b": [(1, 6.0), (4, 9.6)]}
    whole = _data({"a": 4, "b": 4}, {"a": 9.9, "b": 9.6}, ladders)
    base = {
        "scale": {"ppds": [60.0], "suite": ["a", "b"], "held_out": [], "seeds": [0]},
        "presets": {},
        "seconds": 1.0,
    }
    one = {
        **whole,
        **base,
        "scenes": whole["scenes"][1:],
        "runs": [r for r in whole["runs"] if r["scene"] == "b"],
    }
    two = {
        **whole,
        **base,
        "scenes": whole["scenes"][:1],
        "runs": [r for r in whole["runs"] if r["scene"] == "a"],
    }
    merged = pb.merge(one, [two])
    assert [s["name"] for s in merged["scenes"]] == ["a", "b"]  # the scale's order
    assert len(merged["runs"]) == len(whole["runs"]) and merged["seconds"] == 2.0
    assert merged["processes"] == 2 and merged["complete"]
    assert not pb.merge(one, [{**two, "runs": two["runs"][1:]}])["complete"]
    assert pb.analyse(merged)["rows"] == pb.analyse({**whole, **base})["rows"]
    with pytest.raises(ValueError, match="is in two of the files"):
        pb.merge(one, [one])
    with pytest.raises(ValueError, match="another scale"):
        pb.merge(one, [{**two, "scale": {"ppds": [30.0]}}])
