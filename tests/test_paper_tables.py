"""benchmarks.paper_tables: the --small run end to end, and the verdict code on hand-made numbers.

The end-to-end run renders both experiments' tiny images (48 x 34, a few spp; the modelling
errors, real pyoidn) with real Mitsuba: 12-27 s measured on the shared 2 cores. Its numbers are
not checked for any finding, only for shape, finiteness, positivity and what each image must be;
the verdicts are tested on the paper's own numbers and on copies of them altered so that one finding fails.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from benchmarks import paper_report as pr
from benchmarks import paper_resolution as prs
from benchmarks import paper_simulation as psim
from benchmarks import paper_tables as pt


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_tables")
    rc = pt.main(["--small", "--out", str(out), "--cache-dir", str(out / "cache"), "-q"])
    assert rc == 0
    result = json.loads((out / "paper_tables_small.json").read_text())
    md = (out / "paper_tables_small.md").read_text()
    return result, md, out


def _leaves(tree, path=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, path + (k,))
    else:
        yield path, tree


def _tables(result, experiment="noise", boundary="periodic"):
    return result["experiments"][experiment]["tables"][boundary]


@pytest.mark.parametrize(
    "experiment, boundary",
    [("noise", "periodic"), ("model", "periodic"), ("model", "mirror"), ("model", "window")],
)
def test_small_run_has_every_row_and_column(small_run, experiment, boundary):
    result, _, _ = small_run
    tables = _tables(result, experiment, boundary)
    # Exactly the paper's structure: every table, row and column, nothing else.
    assert {p for p, _ in _leaves(tables)} == {p for p, _ in _leaves(pt.PAPER)}
    assert set(tables["table1"]) == set(pt.STAGES)
    for stage in pt.STAGES:
        assert set(tables["table1"][stage]) == {"R/S", "F/S", "W/S"}
    for setup in ("downlights", "wall_washers"):
        assert set(tables["table2"][setup]) == set(pt.VIEWS)
        for view in pt.VIEWS:
            assert set(tables["table2"][setup][view]) == set(pt.MODELS)
    for view in pt.VIEWS:
        for m in pt.MODELS:
            assert set(tables["table3"]["indirect_fluorescent"][view][m]) == {"F/S", "VB/S", "B/S"}
        assert set(tables["table4"][view]) == set(pt.MODELS)


def test_small_run_ratios_are_finite_and_positive(small_run):
    result, _, _ = small_run
    assert set(result["experiments"]) == set(pt.EXPERIMENTS)
    assert set(result["experiments"]["model"]["tables"]) == {"periodic", "mirror", "window"}
    assert set(result["experiments"]["noise"]["tables"]) == {"periodic"}
    for experiment in result["experiments"].values():
        for tables in experiment["tables"].values():
            values = [v for _, v in _leaves(tables)]
            assert len(values) == 5 * 5 + 2 * 3 * 3 * 2 + 3 * 3 * 3 + 3 * 3
            assert all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in values)


def test_small_run_records_settings_and_verdicts(small_run):
    result, md, _ = small_run
    assert result["config"]["width"] == pt.SMALL.width
    assert result["meta"]["fov_deg"] == 35.0 and result["meta"]["luminance_scale"] == 100.0
    assert result["meta"]["seconds"] > 0
    for experiment in result["experiments"].values():
        for found in experiment["verdicts"].values():
            ids = [v["id"] for v in found]
            assert ids[:4] == ["rs_grows", "model2_weakest_rs", "model3_largest_fs", "ws_about_1"]
            assert all(isinstance(v["holds"], bool) for v in found)
    assert all(v["holds"] for v in result["paper_verdicts"])
    # Every image has its timing; the flat image its ambient constant.
    for e in pt.EXPERIMENTS:
        info = result["experiments"][e]["images"]["wall_washers"]["left"]
        assert {"measured", "simulated", "warped", "flat"} <= set(info)
        assert info["flat"]["ambient"] > 0
        assert set(result["experiments"][e]["images"]["indirect_fluorescent"]["middle"]) >= {
            "bad",
            "very_bad",
        }
    model = result["experiments"]["model"]["images"]
    assert model["downlights"]["left"]["simulated"]["spp"] == pt.SMALL.spp_model
    assert model["wall_washers"]["left"]["warped"]["camera_shift_frac"] == 0.0
    assert model["indirect_fluorescent"]["left"]["very_bad"]["max_depth"] == 2
    assert model["indirect_fluorescent"]["left"]["bad"]["max_depth"] == 3
    # The markdown has both experiments' four tables, the paper's values beside ours, the
    # findings, the noise floor and the resolution study.
    for text in (
        "**Table 1.**",
        "**Table 2.**",
        "**Table 3.**",
        "**Table 4.**",
        "Filt FFT",
        "(599.4)",
        "(1041.3)",
        "Wall Washers - right view",
        "Indirect Fluorescents - middle",
        "**Summary of the findings**",
        "W/S is about 1",
        "## 1. Modelling error",
        "## 2. Monte Carlo noise",
        "Residual noise share",
        "Resolution study",
        "| periodic | mirror | window |",
    ):
        assert text in md
    assert md.count("**Table 1.**") == 2


def test_markdown_only_rewrites_the_report_from_the_json(small_run):
    _, md, out = small_run
    path = out / "paper_tables_small.md"
    path.unlink()
    assert pt.main(["--small", "--out", str(out), "--reanalyse"]) == 0
    assert path.read_text() == md
    assert md.startswith("# Tables 1-4 of Rushmeier et al. (1995), reproduced")


def test_small_run_flat_image_has_the_measured_mean(small_run):
    result, _, _ = small_run
    for e in pt.EXPERIMENTS:
        for setup in pt.SETUPS:
            for view in pt.VIEWS:
                info = result["experiments"][e]["images"][setup][view]
                assert info["flat"]["mean_luminance_cd_m2"] == pytest.approx(
                    info["measured"]["mean_luminance_cd_m2"], rel=1e-4
                )


def test_small_run_records_the_model_error_and_studies(small_run):
    result, _, _ = small_run
    err = result["model_error"]
    assert err == dataclasses.asdict(psim.draw_model_error(psim.MODEL_ERROR_SEED))
    model = result["experiments"]["model"]
    floor = model["noise_floor"]
    assert set(floor) == set(pt.SETUPS)
    assert all(math.isfinite(v) and v > 0 for row in floor.values() for v in row.values())
    study = model["resolution"]
    assert study["full_px"] == [pt.SMALL.height, pt.SMALL.width]
    assert study["half_px"] == [pt.SMALL.height // 2, pt.SMALL.width // 2]
    assert set(study["studies"]) == set(prs.RESOLUTION_STUDIES)
    for res in study["studies"].values():
        assert set(res["summary"]) == {"fft", *pt.MODELS}
        for by_boundary in res["ratios"].values():
            assert set(by_boundary) == {"periodic", "mirror", "window"}
            for r in by_boundary.values():
                assert len(r) == len(study["pairs"]) and all(x > 0 for x in r)


def test_small_run_caches_the_modelling_renders(small_run, tmp_path):
    _, _, out = small_run
    cached = sorted((out / "cache").glob("paper-*.exr"))
    # S in 9 views, W once, the direct and one-bounce renders behind VB and B in 3 views.
    assert len(cached) == 9 + 1 + 2 * 3


def test_measured_falls_back_to_rendering_without_the_cache(monkeypatch):
    monkeypatch.setattr(pt, "_reference_function", lambda: None)
    cfg = pt.Config(
        width=16,
        height=11,
        spp_measured=2,
        spp_good=1,
        spp_bad=1,
        depth_bad=4,
        spp_very_bad=1,
        depth_very_bad=3,
        spp_albedo=1,
    )
    image, info = pt._measured("downlights", "left", cfg, None)
    assert image.shape == (11, 16, 3) and info["source"].startswith("rendered here")
    assert "halves" not in info


# --- the modelling errors and the coarser models ---------------------------------------------


def test_model_error_draw_is_seeded_and_in_range():
    from benchmarks.scenes import room

    a, b = psim.draw_model_error(7), psim.draw_model_error(7)
    assert a == b and a != psim.draw_model_error(8)
    for setup in pt.SETUPS:
        scales = a.light_scale[setup]
        assert len(scales) == room.LUMINAIRES[setup]
        assert all(0.2 - 1e-12 <= abs(x - 1) <= 0.3 + 1e-12 for x in scales)
    assert a.aim_deg["indirect_fluorescent"] is None
    assert all(abs(t) <= 2.0 for pair in a.aim_deg["wall_washers"] for t in pair)
    assert set(a.albedo_scale) == set(room.ALBEDO)
    assert all(0.9 <= x <= 1.1 for x in a.albedo_scale.values())
    assert all(0.002 <= abs(x) <= 0.005 for x in a.camera_shift_frac.values())
    v = a.variant("downlights", "left", registered=True)
    assert v["camera_shift_frac"] == 0.0 and v["light_scale"] == a.light_scale["downlights"]
    assert a.variant("downlights", "left")["camera_shift_frac"] == a.camera_shift_frac["left"]


def test_ambient_term_by_hand():
    # Two pixels, albedo 0.5 and 0.3 (mean 0.4); unshot radiance 0.2 and 0.4 (mean 0.3):
    # ambient = 0.3 / (1 - 0.4) = 0.5 in every channel.
    albedo = np.array([[[0.5] * 3, [0.3] * 3]], dtype=np.float32)
    unshot = np.array([[[0.2] * 3, [0.4] * 3]], dtype=np.float32)
    np.testing.assert_allclose(psim.ambient_term(unshot, albedo), [0.5] * 3, rtol=1e-6)


def test_double_resolution_keeps_smooth_content():
    # A smooth ramp survives upsampling and box-averaging back: the same content at both sizes.
    y, x = np.mgrid[0:34, 0:48]
    image = np.repeat((1.0 + 0.01 * x + 0.02 * y)[..., None], 3, axis=2).astype(np.float32)
    up = prs._double_resolution(image)
    assert up.shape == (68, 96, 3) and up.min() >= 0
    np.testing.assert_allclose(prs._half_resolution(up), image, rtol=2e-3)


def test_half_resolution_keeps_the_mean_and_halves_the_size():
    rng = np.random.default_rng(5)
    x = rng.uniform(size=(35, 48, 3)).astype(np.float32)
    h = prs._half_resolution(x)
    assert h.shape == (17, 24, 3)
    assert h.mean() == pytest.approx(x[:34].mean(), rel=1e-5)


# --- verdicts on hand-made numbers -----------------------------------------------------------


def _by_id(tables) -> dict:
    return {v["id"]: v for v in pt.verdicts(tables)}


def test_every_finding_holds_on_the_papers_numbers():
    v = _by_id(pt.PAPER)
    assert set(v) == {
        "rs_grows",
        "model2_weakest_rs",
        "model3_largest_fs",
        "ws_about_1",
        "ideal_order",
        "model2_poor_progress",
        "model2_best_table4",
    }
    assert all(x["holds"] for x in v.values()), [x for x in v.values() if not x["holds"]]
    # The paper's R/S for downlights does not rise from NORM to CUBE ROOT (1.8, 1.8) but never
    # falls either.
    assert "never falls" in v["rs_grows"]["detail"]


def test_rs_grows_fails_when_filt_fft_is_below_mse():
    t = copy.deepcopy(pt.PAPER)
    t["table1"]["model1"]["R/S"]["wall_washers"] = 0.5  # below MSE's 1.0
    v = _by_id(t)["rs_grows"]
    assert not v["holds"] and "not monotone" in v["detail"]
    t = copy.deepcopy(pt.PAPER)
    t["table1"]["fft"]["R/S"]["downlights"] = 1.0  # a dip, but still ends higher
    v = _by_id(t)["rs_grows"]
    assert v["holds"] and "never falls" not in v["detail"]


def test_model2_weakest_fails_when_one_row_disagrees():
    t = copy.deepcopy(pt.PAPER)
    t["table2"]["downlights"]["middle"]["model2"]["R/S"] = 80.0  # above Model 1's 78.7
    v = _by_id(t)["model2_weakest_rs"]
    assert not v["holds"] and "5/6" in v["detail"] and "downlights/middle" in v["detail"]


def test_model3_largest_fs_uses_tables_2_and_3():
    v = _by_id(pt.PAPER)["model3_largest_fs"]
    assert "9/9" in v["detail"]
    t = copy.deepcopy(pt.PAPER)
    t["table3"]["indirect_fluorescent"]["right"]["model3"]["F/S"] = 1.0  # below Model 2's 1.6
    v = _by_id(t)["model3_largest_fs"]
    assert not v["holds"] and "8/9" in v["detail"]


@pytest.mark.parametrize(
    "value, holds",
    [(1.0, True), (1.45, True), (0.7, True), (1.6, False), (0.6, False), (25.0, False)],
)
def test_ws_about_1_tolerance(value, holds):
    t = copy.deepcopy(pt.PAPER)
    t["table1"]["norm"]["W/S"]["wall_washers"] = value
    v = _by_id(t)["ws_about_1"]
    assert v["holds"] is holds
    assert ("outside at NORM" in v["detail"]) is (not holds)


def test_ideal_order_progress_and_table4_findings_react():
    t = copy.deepcopy(pt.PAPER)
    t["table1"]["model1"]["F/S"]["downlights"] = 0.9  # F/S below 1
    assert not _by_id(t)["ideal_order"]["holds"]
    t = copy.deepcopy(pt.PAPER)
    for view in pt.VIEWS:  # Model 2 now sees every improvement
        t["table3"]["indirect_fluorescent"][view]["model2"].update({"VB/S": 1.2, "B/S": 1.1})
    v = _by_id(t)["model2_poor_progress"]
    assert not v["holds"] and "Model 2 3/3" in v["detail"]
    t = copy.deepcopy(pt.PAPER)
    for view in pt.VIEWS:
        t["table4"][view]["model1"] = 1.0
    assert not _by_id(t)["model2_best_table4"]["holds"]


def test_cells_put_ours_first_and_the_papers_in_brackets():
    assert pr._cell(12.345, 44.6) == "12.3 (44.6)"
    assert pr._cell(0.123, 0.86) == "0.12 (0.86)"
    assert pr._cell(1234.5, 1041.3) == "1234 (1041.3)"
    md = pr.markdown_tables(pt.PAPER)
    assert "| Filt FFT | 44.6 (44.6) | 599 (599.4) |" in md


# --- bad input ---------------------------------------------------------------------------------


def test_bad_seed_is_refused_before_rendering(capsys):
    with pytest.raises(SystemExit) as exc:
        pt.main(["--small", "--model-error-seed", "-3"])
    assert exc.value.code == 2
    assert "--model-error-seed: must be a non-negative integer, got '-3'" in capsys.readouterr().err


def test_missing_denoiser_is_one_line_before_rendering(monkeypatch, tmp_path, capsys):
    def missing():
        raise pt.DenoiserMissing(
            "the modelling-error tables denoise with pyoidn: pip install "
            "pyoidn (or run with --no-denoise)"
        )

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before the check")

    monkeypatch.setattr(pt, "_denoiser", missing)
    monkeypatch.setattr(pt, "render_images", no_render)
    assert pt.main(["--small", "--out", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "benchmarks.paper_tables: the modelling-error tables denoise with pyoidn: "
        "pip install "
        "pyoidn (or run with --no-denoise)"
    ]
    assert not list(tmp_path.iterdir())
