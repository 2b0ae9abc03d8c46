"""The CI-sized benchmark runs, end to end (issues 4 and 5), and the replay they rely on."""

from __future__ import annotations

import json
import math

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def small_report():
    from benchmarks import samples_saved

    return samples_saved.run(samples_saved.SMALL, progress=False, workers=2)


def test_samples_saved_small_run_has_every_table(small_report, tmp_path):
    from benchmarks import samples_saved as ss

    r = small_report
    assert r["scale"] == "small" and len(r["scenes"]) >= 8
    combos = {(row["target"], row["model"], row["schedule"], row["estimator"]) for row in r["rows"]}
    assert len(combos) == len(ss.SMALL.targets) * len(ss.MODELS) * len(ss.SCHEDULES) * len(
        ss.ESTIMATORS
    )
    for row in r["rows"]:
        assert row["total_spp"] > 0 and 0 <= row["within_share"] <= 1
        assert row["cal_median"] is None or math.isfinite(row["cal_median"])
    for s in r["scenes"]:
        res = r["references"][s]["residual"]
        assert all(v >= 0 for v in res.values())
        curve = r["fixed"][s]["model3"]
        assert set(curve) >= {"1", "2", "4"}
    json.dumps(r)  # machine-readable as written
    text = ss.markdown(r)
    assert "### Goals" in text and "Peer" in text
    paths = ss.plots(r, tmp_path)
    assert all(p.stat().st_size > 1000 for p in paths)


def test_predictive_schedule_runs_on_the_converging_scenes(small_report):
    from benchmarks import samples_saved as ss

    assert small_report["converging_scenes"], "the small suite has scenes that converge"
    pred = ss.predictive_runs(ss.SMALL, small_report)
    assert len(pred["rows"]) == len(ss.SMALL.targets) * len(ss.MODELS)
    for row in pred["rows"]:
        assert row["total_spp"] > 0 and 0 <= row["within_share"] <= 1
    assert "predictive schedule" in ss.predictive_markdown(pred)


def test_replayed_stop_is_the_real_controllers_stop():
    # Reading a stop off a trace must give exactly what a run with that threshold does.
    import progressive
    from benchmarks import references
    from benchmarks import samples_saved as ss
    from benchmarks.scenes import SCENES, scene_dict
    from progressive import loop as controller
    from progressive import mitsuba as adapter

    adapter.select_variant("auto")
    name = "cornell_box"
    w, h = (
        max(8, round(n * ss.SMALL.resolution_scale))
        for n in (SCENES[name].width, SCENES[name].height)
    )
    ref = references.reference(name, width=w, height=h, spp=ss.SMALL.reference_spp)
    renderer = adapter.MitsubaRenderer(adapter.load_scene(scene_dict(name, width=w, height=h)))
    residual = {m: ref.residual_error(ss.scene_settings(renderer, m)) for m in ss.MODELS}
    trace = ss.run_trace(
        renderer, ref, residual, scene=name, schedule="doubling", seed=3, max_spp=256
    )
    for threshold in (0.6, 0.4, 0.25):
        i = ss.first_stop(
            trace.est[("model3", "complex")], trace.spp, threshold=threshold, min_spp=4
        )
        real = controller.run(
            renderer,
            ss.base_settings("doubling", 256).replace(threshold=threshold, min_spp=4),
            seed=3,
        )
        assert real.spp == trace.spp[i]
        assert real.estimated_error == pytest.approx(trace.est[("model3", "complex")][i])
        assert progressive.measure_error(
            real.image, ref.image, settings=real.settings
        ) == pytest.approx(math.hypot(trace.true["model3"][i], residual["model3"]), rel=1e-4)


def test_adaptive_small_run(tmp_path):
    from benchmarks import adaptive_bench as ab

    report = ab.run(small=True, scene_names=["cornell_box", "caustic"], progress=False)
    summary = ab.summarise(report)
    modes = {m["mode"] for m in summary["by_mode"]}
    assert modes == {"adaptive", "whole-frame"}
    for m in summary["by_mode"]:
        assert m["total_spp"] > 0 and m["seam_ratio_median"] > 0
        assert 0 <= m["worst_within_share"] <= 1
    assert len(report["peer_runs"]) == 2 * len(ab.PEER_THRESHOLDS)
    text = ab.markdown(report, summary)
    assert "Cycles-style peer" in text
    assert ab.plot(report, tmp_path).stat().st_size > 1000
    json.dumps({**report, "summary": summary}, default=float)


def test_equal_error_interpolation():
    from benchmarks.adaptive_bench import equal_error_spp

    curve = {1: (0.9, 0), 2: (1.0, 0), 4: (0.8, 0), 16: (0.4, 0), 64: (0.2, 0)}
    assert equal_error_spp(curve, 0.4) == pytest.approx(16)
    assert equal_error_spp(curve, 0.2 * math.sqrt(2)) == pytest.approx(32, rel=1e-6)
    assert equal_error_spp(curve, 0.1) == math.inf
    assert equal_error_spp(curve, 5.0) == 1.0
