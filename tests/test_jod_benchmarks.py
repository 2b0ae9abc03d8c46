"""The JOD model's benchmarks (benchmarks.jod_agreement, benchmarks.jod_speed) without the
judge: the pairs they build, a tiny timing row, their tables and their one-line refusals; and
the stop's trace (benchmarks.stop_trace) of one scene and its comparison."""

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
