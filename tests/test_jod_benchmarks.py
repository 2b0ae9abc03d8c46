"""The JOD model's benchmarks (benchmarks.jod_agreement, benchmarks.jod_speed) without the
judge: the pairs they build, a tiny timing row, their tables and their one-line refusals; and
the stop's trace (benchmarks.stop_trace) of one scene and its comparison, and its stops judged
against a cached reference."""

from __future__ import annotations

import json

import numpy as np

from benchmarks import jod_agreement, jod_speed


def test_agreement_pairs_cover_the_kinds_the_issue_asks_for(rng):
    # Stand-in renders (the real ones are Mitsuba's, cached by the benchmark): the pair list.
    renders = {
        f"scene{i}": {
            spp: rng.random((20, 28, 3)).astype(np.float32)
            for spp in (jod_agreement.REFERENCE_SPP, *jod_agreement.TEST_SPPS)
        }
        for i in range(8)
    }
    items = jod_agreement.pairs(renders)
    kinds = {kind for kind, *_ in items}
    assert len(items) >= 50
    assert kinds == {"render", "blur", "colour", "dim", "bright", "texture", "large"}
    assert {ppd for *_, ppd, _ in items} == {30.0, 60.0, 90.0}
    assert {scale for *_, scale in items} == {2.0, 100.0, 1000.0}
    for _, _, test, ref, _, _ in items:
        assert test.shape == ref.shape and np.isfinite(test).all() and (test >= 0).all()


def test_agreement_table_from_rows(tmp_path):
    rows = [
        {
            "kind": k,
            "pair": f"p{i}",
            "width_px": 10,
            "height_px": 8,
            "ppd": 60.0,
            "luminance_scale": 100.0,
            "jod_cvvdp": 9.0 + i / 10,
            "jod_ours": 9.0 + i / 10 + d,
            "abs_diff": d,
        }
        for i, (k, d) in enumerate([("render", 1e-7), ("blur", 3e-7)])
    ]
    text = jod_agreement.markdown(
        {"rows": rows, "cvvdp_version": "0.5.7", "torch_version": "x", "uptime": "up"}
    )
    assert "| **all** | 2 |" in text and "blur `p1`" in text


def test_agreement_reanalyse_without_results_is_one_line_exit_2(tmp_path, capsys):
    assert jod_agreement.main(["--reanalyse", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("benchmarks.jod_agreement: ")
    assert "jod_agreement.json" in err[0]


def test_speed_row_and_table_without_the_judge(tmp_path):
    row = jod_speed.measure(48, 64, repeats=1, with_cvvdp=False)
    assert row["pixels"] == 48 * 64 and row["ours_peak_mb"] > 0
    text = jod_speed.markdown({"rows": [row], "uptime_before": "a", "uptime_after": "b"})
    assert "64 x 48" in text and "cvvdp" not in text.splitlines()[0]
    json.dumps(row)


def test_speed_refuses_zero_repeats(capsys):
    assert jod_speed.main(["--no-cvvdp", "--repeats", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--repeats must be at least 1" in err[0]


def test_stop_trace_of_one_scene_and_its_comparison(tmp_path):
    # The real trace (Mitsuba, the shipped stop) of one suite scene through the command, then
    # the comparison: a trace against itself changes nothing; a run stopped elsewhere is named
    # and makes the command exit 1.
    import subprocess
    import sys

    from benchmarks import stop_trace

    def command(*args):
        return subprocess.run(
            [sys.executable, "-m", "benchmarks.stop_trace", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=300,
        )

    out = tmp_path / "a"
    proc = command("--scenes", "cornell_box", "--out", out)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / stop_trace.NAME).read_text())
    runs = data["runs"]
    assert len(runs) == 3 * 2 * 2 and {r["preset"] for r in runs} == {"draft", "preview", "final"}
    for r in runs:
        assert r["passes"][-1][0] == r["spp"] and r["model_evaluations"] >= 1
    same = stop_trace.compare(data, data)
    assert same["same_stop"] == 12 and same["different_stop"] == 0
    assert same["max_estimate_difference_jod"] == 0.0
    other = json.loads(json.dumps(data))
    other["runs"][0]["spp"] += 1
    changed = stop_trace.compare(data, other)
    assert changed["different_stop"] == 1 and changed["changed"][0]["run"][0] == "cornell_box"
    (tmp_path / "b.json").write_text(json.dumps(other))
    proc = command("--compare", out / stop_trace.NAME, tmp_path / "b.json")
    assert proc.returncode == 1 and '"different_stop": 1' in proc.stdout


def _bench(ladder_jods: dict, excluded=()) -> dict:
    """A judged benchmark's JSON as --judge reads it: ladders (one seed, 60 ppd) and the pairs
    it left out."""
    return {
        "ladders": {
            scene: {"seeds": {"0": [{"spp": n, "jod": {"cvvdp": {"60.0": j}}} for n, j in rungs]}}
            for scene, rungs in ladder_jods.items()
        },
        "analysis": {"excluded": [{"group": g, "ppd": p, "scene": s} for g, p, s in excluded]},
    }


def test_judged_rows_read_the_benchmarks_row_and_leave_out_what_it_left_out():
    from benchmarks import stop_trace

    def run(scene, seed, spp, est, judged, ppd=60.0):
        return dict(
            scene=scene, group="suite", ppd=ppd, preset="draft", seed=seed, spp=spp,
            estimated_jod=est, judged_jod=judged, target_jod=8.0, min_spp=4,
        )  # fmt: skip

    runs = [
        run("a", 0, 16, 8.1, 8.2),
        run("a", 1, 32, 8.2, 7.9),  # a miss
        run("b", 0, 8, 8.3, 8.3),
        run("b", 0, 999, 8.0, 1.0, ppd=30.0),  # its own row: left out below
    ]
    bench = _bench({"a": [(8, 7.0), (32, 9.0)], "b": [(2, 7.0), (8, 8.0)]}, [("suite", 30, "b")])
    rows = stop_trace.judged_rows(runs, bench)
    assert len(rows) == 1  # the 30 ppd row had only a pair the benchmark left out
    (row,) = rows
    assert row["met"] == 2 / 3 and row["misses"] == ["a seed 1: 7.90"]
    # Oracle: a crosses 8 JOD half way from 8 to 32 spp in log2 (16), b at 8; a's mean spp 24.
    assert row["oracle_ratio"] == (24 + 8) / (16 + 8)
    assert row["scene_worst_name"] == "a" and row["scene_worst"] == 24 / 16
    assert abs(row["est_error_median"] - 0.1) < 1e-9
    text = stop_trace.rows_markdown(rows)
    assert "| suite | 60 | draft | 67% | 1.33 |" in text and "a seed 1: 7.90" in text
    # An arm in a unit that estimates no JOD: its rows are judged, with no estimate error.
    other = [{**r, "estimated_jod": None, "preset": "final", "target_jod": 9.5} for r in runs[:3]]
    (row,) = stop_trace.judged_rows(other, bench)
    assert row["est_error_median"] is None and row["est_error_p90"] is None and row["met"] == 0
    assert "| suite | 60 | final | 0% |" in stop_trace.rows_markdown([row])


def test_stop_trace_judges_each_stop_against_the_cached_reference(tmp_path, monkeypatch):
    # A real Mitsuba reference (small, cached in tmp_path as the judged benchmark caches its
    # own), the real shipped stop of one scene at draft, each stop judged by the JOD model.
    import pytest

    from benchmarks import jod_bench, judged_references, stop_trace
    from progressive import loop
    from progressive import mitsuba as adapter
    from progressive.units import get_unit

    (src,) = jod_bench.sources(jod_bench.FULL, ["cornell_box"])
    tag, version = "cornell_box-test", adapter.mitsuba_version()
    made = judged_references.judged_reference(
        tag, src.identity, src.renderer(), [], start_spp=128, max_spp=128,
        render_pass=loop.render_pass_chunked, mitsuba_version=version, cache_dir=tmp_path,
    )  # fmt: skip
    cached = judged_references.cached_reference(
        tag, src.identity, mitsuba_version=version, cache_dir=tmp_path
    )
    assert cached.spp == made.spp == 128 and np.array_equal(cached.image, made.image)
    # Asked for again with nothing to judge or grow, the cached file is left as it is (not
    # rewritten, which would race with another process reading it).
    with monkeypatch.context() as m:
        m.setattr(judged_references, "_save", lambda *a: pytest.fail("rewrote the cached file"))
        again = judged_references.judged_reference(
            tag, src.identity, None, [], start_spp=128, max_spp=128,
            render_pass=lambda *a: pytest.fail("cached: nothing to render"),
            mitsuba_version=version, cache_dir=tmp_path,
        )  # fmt: skip
    assert again.spp == 128
    monkeypatch.setattr(
        jod_bench,
        "cached_reference",
        lambda s, scale: judged_references.cached_reference(
            tag, s.identity, mitsuba_version=version, cache_dir=tmp_path
        ),
    )
    bench = _bench({"cornell_box": [(1, 7.0), (4, 8.5)]})

    def quiet(*args, **kwargs):
        pass

    data = stop_trace.trace(
        ["cornell_box"], presets=("draft",), ppds=(60.0,), seeds=(0,), bench=bench, log=quiet
    )
    (r,) = data["runs"]
    assert 6.0 < r["judged_jod"] < 10.0 and r["target_jod"] == 8.0
    (row,) = data["judged"]["rows"]
    assert row["met"] == float(r["judged_jod"] >= 8.0) and row["runs"] == 1
    assert row["oracle_ratio"] == pytest.approx(r["spp"] / 2 ** (2 * 2 / 3))
    # The JOD the trace recorded is the model's of that stop: the same render again, judged.
    import progressive

    overrides = jod_bench.run_overrides(jod_bench.ARMS["jod"], "draft", 60.0, jod_bench.FULL)
    again = progressive.render_renderer(src.renderer(), preset="draft", seed=0, overrides=overrides)
    assert again.spp == r["spp"]
    judged = get_unit("jod").measure(again.image, cached.image, settings=again.settings)
    assert judged == pytest.approx(r["judged_jod"], abs=1e-9)
    # An arm with its own threshold (no quality left in its settings) is judged against the
    # preset's JOD, as the judged benchmark judges every arm.
    arm = jod_bench.parse_arm(["margin", "unit=jod", "threshold+=0.05"])
    data = stop_trace.trace(
        ["cornell_box"], presets=("draft",), ppds=(60.0,), seeds=(0,), arm=arm, bench=bench,
        log=quiet,
    )  # fmt: skip
    (r2,) = data["runs"]
    assert r2["target_jod"] == 8.0 and data["judged"]["rows"][0]["target_jod"] == 8.0
    assert data["arm"] == {"name": "margin", "overrides": {"unit": "jod", "threshold+": 0.05}}
    # Without a cached reference: one line naming the fix, before any rendering.
    monkeypatch.setattr(jod_bench, "cached_reference", lambda s, scale: None)

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before refusing")

    monkeypatch.setattr(progressive, "render_renderer", no_render)
    with pytest.raises(stop_trace.tk.BadInput, match="jod_bench --only data"):
        stop_trace.trace(
            ["cornell_box"], presets=("draft",), ppds=(60.0,), seeds=(0,), bench=bench, log=quiet
        )


def test_stop_trace_refuses_bad_judge_and_arm_input_in_one_line(tmp_path, capsys):
    from benchmarks import stop_trace

    def refused(*args) -> str:
        code = stop_trace.main([*args, "--out", str(tmp_path)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
        return err[0]

    (tmp_path / "x.json").write_text(json.dumps({"runs": []}))
    assert "not a judged benchmark's JSON" in refused("--judge", str(tmp_path / "x.json"))
    line = refused("--judge", str(tmp_path / "missing.json"))
    assert "--judge" in line and "no such file" in line and "jod_bench" in line
    line = refused("--arm", "m", "min_spp")
    assert line.endswith("--arm m: 'min_spp' is not KEY=VALUE (e.g. min_spp=16)")
