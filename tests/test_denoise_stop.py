"""The denoised-stop benchmark (issue 12, part 5): its options and its tables, on hand-made data.

The run itself needs ColorVideoVDP and minutes of rendering; these tests need neither: they check
the ladder's early end and what the fixed spp makes of it, the per-scene reference spp, the
summary and the table, and that bad options are refused in one line before anything renders.
"""

from __future__ import annotations

import math

import pytest

from benchmarks import denoise_stop as ds


def test_ladder_rungs_double_from_the_start_to_the_cap():
    assert ds.ladder_rungs(64) == (4, 8, 16, 32, 64)
    assert ds.ladder_rungs(100) == (4, 8, 16, 32, 64)
    assert ds.ladder_rungs(16384)[-1] == 16384


def test_reference_spp_per_scene_overrides_every_scene_overrides_the_default():
    given = ds.parse_reference_spp(["8192", "caustic=65536"])
    assert given == {"*": 8192, "caustic": 65536}
    assert ds.reference_spp_for("caustic", given) == 65536
    assert ds.reference_spp_for("indirect_fluorescent", given) == 8192
    # Nothing given: the script's own choice per scene.
    for name in ("cornell_box", *ds.REFERENCE_SPP):
        assert ds.reference_spp_for(name, {}) == ds.REFERENCE_SPP.get(
            name, ds.DEFAULT_REFERENCE_SPP
        )


@pytest.mark.parametrize("bad", ["1000", "caustic=0", "caustic=", "x=abc", "1"])
def test_reference_spp_must_be_a_power_of_two(bad):
    with pytest.raises(ValueError, match="power of two"):
        ds.parse_reference_spp([bad])


def test_a_ladder_that_ended_early_counts_as_met_above_its_top_and_only_then():
    done = 9.5
    easy = {4: 9.2, 8: 9.6, 16: 9.7}  # met 9.5 at two rungs in a row: ended early
    short = {4: 9.2, 8: 9.6}  # one rung at 9.5: did not end early
    assert ds.ladder_meets(easy, 64, 9.5, done_jod=done)
    assert not ds.ladder_meets(easy, 4, 9.5, done_jod=done)
    assert not ds.ladder_meets(short, 64, 9.0, done_jod=done)
    hard = {4: 7.0, 8: 8.0, 16: 8.5, 32: 9.1, 64: 9.3}
    rungs = ds.ladder_rungs(64)
    assert ds.fixed_spp({"easy": easy, "hard": hard}, rungs, 9.0, done_jod=done) == 32
    assert ds.fixed_spp({"easy": easy, "hard": hard}, rungs, 8.0, done_jod=done) == 8
    assert ds.fixed_spp({"easy": easy, "hard": hard}, rungs, 9.5, done_jod=done) is None
    # Half way from 8.5 to 9.1 in JOD is half way from 16 to 32 in log2 spp.
    assert ds.oracle_spp(hard, 8.8) == pytest.approx(16 * math.sqrt(2))
    assert ds.oracle_spp(hard, 9.5) is None


def _report():
    # Two scenes, two presets, one seed: the plain stop takes 4x the denoised stop's spp on a,
    # and sits at the final cap on b.
    rows = []
    spp = {
        ("a", "draft", "none"): 16,
        ("a", "draft", "oidn"): 4,
        ("a", "final", "none"): 128,
        ("a", "final", "oidn"): 32,
        ("b", "draft", "none"): 64,
        ("b", "draft", "oidn"): 16,
        ("b", "final", "none"): 256,
        ("b", "final", "oidn"): 128,
    }
    for (scene, preset, mode), n in spp.items():
        target, threshold = {"draft": (8.0, 12.0), "final": (9.5, 4.5)}[preset]
        jod = target + (0.2 if (scene, mode) != ("b", "none") else -0.3)
        rows.append(
            dict(
                scene=scene,
                preset=preset,
                target_jod=target,
                threshold=threshold,
                seed=0,
                mode=mode,
                spp=n,
                max_spp=256,
                stop_reason="converged",
                estimate=threshold * 0.9,
                true=threshold * (0.8 if mode == "oidn" else 1.1),
                jod=jod,
                wall_s=1.0,
                render_s=0.5,
                denoise_s=0.25 if mode == "oidn" else 0.0,
                denoised_output=mode == "oidn",
                image="x.exr",
            )
        )
    targets = {
        "draft": {"quality_jod": 8.0, "threshold": 12.0, "unit": "visibility", "ppd": 60},
        "final": {"quality_jod": 9.5, "threshold": 4.5, "unit": "visibility", "ppd": 60},
    }
    ladders = {"a": {4: 9.6, 8: 9.7}, "b": {4: 7.5, 8: 8.2, 16: 9.0, 32: 9.4, 64: 9.6, 128: 9.7}}
    refs = {
        s: {"spp": 8192 if s == "a" else 32768, "seconds": 0.0, "residual": 1.0, "half_jod": 9.9}
        for s in ladders
    }
    cfg = dict(
        scenes=("a", "b"),
        seeds=1,
        presets=("draft", "final"),
        max_spp=256,
        ladder=ds.ladder_rungs(256),
        quality_jod={"draft": 8.0, "final": 9.5},
        reference_spp={s: r["spp"] for s, r in refs.items()},
    )
    return {"rows": rows, "ladders": ladders, "targets": targets, "references": refs}, cfg


def test_summary_counts_totals_caps_and_the_fixed_and_oracle_spp():
    report, cfg = _report()
    out = ds.summarise(report, cfg)
    final = out["final"]
    assert final["total_spp"] == {"none": 384.0, "oidn": 160.0}
    assert final["capped"] == {"none": 1, "oidn": 0} and final["max_spp"] == [256]
    assert final["met_jod_share"] == {"none": 0.5, "oidn": 1.0}
    assert final["met_true_share"] == {"none": 0.0, "oidn": 1.0}
    # a ended early at 8 spp (9.6, 9.7 >= 9.5), so it meets 9.5 at b's 64 too.
    assert final["fixed_oidn_spp_per_scene"] == 64 and final["fixed_oidn_total"] == 128
    assert out["draft"]["fixed_oidn_spp_per_scene"] == 8
    assert final["estimate_over_true"]["median"] == pytest.approx(0.9 / 0.8)
    assert final["denoise_share"] == pytest.approx(0.25)
    text = ds.markdown(out, report, cfg, 60.0)
    assert "| b | 32768 | 1.00 | 9.90 | 0 |" in text
    assert "final (≥ 9.5; 4.50; 256)" in text and "(1 at cap)" in text
    assert "ladder 4-256 spp" in text


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--reference-spp", "caustic=1000"], "power of two"),
        (["--scenes", "cornel_box"], "unknown scene 'cornel_box'"),
        (["--reference-spp", "nope=1024"], "unknown scene 'nope'"),
        (["--max-spp", "2"], "--max-spp 2"),
        (["--ppd", "0"], "--ppd 0"),
        (["--ppd", "nan"], "--ppd nan"),
    ],
)
def test_bad_options_are_refused_in_one_line_before_anything_runs(argv, words, capsys, monkeypatch):
    monkeypatch.setattr(ds, "run", lambda *a, **k: pytest.fail("must not render"))
    assert ds.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_tables_from_a_partial_json_keep_the_finished_scenes_only(tmp_path, capsys):
    # A partial record (written after each scene) read back: JSON makes the ladders' spp keys
    # strings, and a scene of the config without a reference yet is left out.
    import json

    report, cfg = _report()
    whole = ds.markdown(ds.summarise(report, cfg), report, cfg, 60.0)
    path = tmp_path / "run.partial.json"
    path.write_text(
        json.dumps(
            {"config": {**cfg, "scenes": ["a", "b", "glossy_metal"]}, "seconds": 60.0, **report}
        )
    )
    assert ds._tables_from_json(path) == 0
    assert path.with_suffix(".md").read_text().strip() == whole.strip()
    assert "glossy_metal" not in capsys.readouterr().out


def test_unit_settings_follow_the_display():
    assert ds.unit_settings().ppd == 60.0
    s30 = ds.unit_settings(30)
    assert s30.ppd == 30.0 and s30.unit == ds.UNIT_SETTINGS.unit
    assert s30.luminance_scale == ds.UNIT_SETTINGS.luminance_scale
