"""Presets defined by what they look like (issue 11): the JOD -> threshold mapping, the settings
that use it, and the visibility unit driving the loop. No judge needed: CI-sized."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fake_renderer import FakeRenderer

import metric_core as mc
import progressive
from progressive import loop, quality
from progressive.settings import PRESET_DIR, Settings, resolve
from progressive.units.jod import STOP_MARGIN_JOD

PROMISES = {"draft": 8.0, "preview": 9.0, "final": 9.5}


def test_calibration_table_is_monotone_and_names_its_unit():
    cal = quality.calibration()
    assert cal.unit == "visibility" and cal.statistic == "min"
    for unit, jod, threshold in cal.tables:
        assert list(jod) == sorted(jod) and len(jod) >= 5, unit
        assert all(a > b for a, b in zip(threshold, threshold[1:])), unit  # higher JOD: stricter
    assert {t[0] for t in cal.tables} == {"visibility", "relative", "visibility+denoised"}
    lo, hi = cal.jod_range()
    assert lo <= 8.0 and hi >= 9.5  # every preset's promise is inside the calibrated range


def test_threshold_for_interpolates_in_log_and_round_trips():
    cal = quality.calibration()
    _, jod, thr = cal.tables[0]
    # At a table row it is that row's threshold; between rows, the geometric interpolation.
    assert cal.threshold_for(jod[2]) == pytest.approx(thr[2])
    mid = 0.5 * (jod[2] + jod[3])
    assert cal.threshold_for(mid) == pytest.approx(math.sqrt(thr[2] * thr[3]))
    for q in (8.0, 9.0, 9.5):
        assert cal.quality_for(cal.threshold_for(q)) == pytest.approx(q)
    assert cal.quality_for(1e9) is None


@pytest.mark.parametrize(
    "bad, unit",
    [(10.0, "jod"), (11.0, "jod"), (-1.0, "jod"), (3.0, "visibility"), (10.0, "visibility")],
)
def test_quality_outside_the_calibration_is_refused(bad, unit):
    # The jod unit takes any JOD below 10; an error unit only its table's range.
    with pytest.raises(ValueError, match="quality must be a JOD between"):
        resolve(quality=bad, unit=unit)


def test_quality_nan_is_refused():
    with pytest.raises(ValueError, match="quality must be a finite number, got nan"):
        resolve(quality=float("nan"))


@pytest.mark.parametrize("name, jod", PROMISES.items())
def test_presets_promise_their_jod_at_the_default_display(name, jod):
    s = resolve(preset=name)
    assert (s.unit, s.quality, s.viewing, s.ppd) == ("jod", jod, "display", 60.0)
    # The jod unit stops at the quality itself, no table between, plus its measured margin.
    assert s.threshold == jod + STOP_MARGIN_JOD
    # Each preset file says so in words.
    head = (PRESET_DIR / f"{name}.toml").read_text().split("\n\n")[0]
    assert f"at least {jod:.1f} JOD" in head and "60 pixels per degree" in head


def test_paper_preset_keeps_the_papers_unit_and_viewing():
    s = resolve(preset="paper")
    assert (s.unit, s.quality, s.threshold, s.viewing, s.fov_deg) == (
        "relative",
        0.0,
        0.15,
        "life-size",
        35.0,
    )


def test_quality_maps_through_the_calibration():
    s = resolve(quality=9.5, unit="visibility")
    assert s.threshold == pytest.approx(quality.calibration().threshold_for(9.5))
    assert s.threshold < resolve(quality=8.0, unit="visibility").threshold
    target = s.target()
    assert target == {
        "quality_jod": 9.5,
        "threshold": s.threshold,
        "unit": "visibility",
        "quality_given": True,
    }


def test_a_quality_without_unit_is_the_jod_units_target():
    s = resolve(quality=9.2)
    # The stop waits for the jod unit's margin above the quality (docs/jod-stop.md#measured).
    assert (s.unit, s.threshold) == ("jod", 9.2 + STOP_MARGIN_JOD)
    assert s.target() == {
        "quality_jod": 9.2,
        "threshold": 9.2 + STOP_MARGIN_JOD,
        "unit": "jod",
        "quality_given": True,
    }
    # From the paper preset (relative unit), asking for a JOD switches to the jod unit.
    assert resolve(preset="paper", quality=9.0).unit == "jod"
    # A preset's quality in another unit goes through that unit's table.
    v = resolve(preset="final", unit="visibility")
    assert v.threshold == pytest.approx(quality.calibration().threshold_for(9.5))


def test_a_threshold_without_unit_keeps_its_old_meaning():
    # Scripts written before issue 11 pass a relative perceptual RMS error.
    s = resolve(threshold=0.05)
    assert (s.unit, s.quality, s.threshold) == ("relative", 0.0, 0.05)
    v = resolve(threshold=5.0, unit="visibility")
    assert (v.unit, v.quality, v.threshold) == ("visibility", 0.0, 5.0)
    # The sidecar still gives the JOD this threshold stands for, read back from the table.
    assert v.target()["quality_jod"] == pytest.approx(quality.calibration().quality_for(5.0))
    assert v.target()["quality_given"] is False


def test_quality_and_threshold_together_are_refused():
    with pytest.raises(ValueError, match="give quality .* or threshold, not both"):
        resolve(quality=9.0, threshold=0.1)


def test_relative_unit_maps_quality_through_its_own_table():
    cal = quality.calibration()
    s = resolve(unit="relative")  # the preview preset's 9.0 JOD, in the relative unit
    assert (s.unit, s.quality) == ("relative", 9.0)
    assert s.threshold == pytest.approx(cal.threshold_for(9.0, unit="relative"))
    assert s.threshold < 0.15  # stricter than the old preview: the relative unit spreads 5-6x


def test_denoise_judges_in_the_presets_unit():
    """The denoised stop judges in the stop's own unit: a preset's quality keeps its threshold."""
    s = resolve(denoise="oidn")
    assert (s.unit, s.quality, s.threshold) == ("jod", 9.0, 9.0 + STOP_MARGIN_JOD)
    assert s.threshold == pytest.approx(resolve().threshold)
    r = resolve(denoise="oidn", unit="relative")
    assert r.unit == "relative"
    assert r.threshold == pytest.approx(quality.calibration().threshold_for(9.0, unit="relative"))


def test_replace_threshold_drops_the_quality():
    s = resolve(preset="final").replace(threshold=9.7)
    assert (s.quality, s.threshold, s.unit) == (0.0, 9.7, "jod")


def test_settings_defaults_are_the_preview_display():
    s = Settings()
    assert (s.unit, s.viewing, s.ppd, s.schedule) == ("jod", "display", 60.0, "predictive")
    assert s.threshold == 9.0  # preview's JOD


def _visibility_settings(**kw):
    base = dict(
        unit="visibility",
        quality=0.0,
        threshold=2.0,
        min_spp=1,
        max_spp=4096,
        initial_spp=2,
        schedule="doubling",
        luminance_scale=100.0,
        viewing="display",
        ppd=30.0,
    )
    base.update(kw)
    return Settings(**base)


def _clean(size=64):
    y, x = np.mgrid[0:size, 0:size]
    value = 0.3 + 0.2 * np.sin(x / 6.0) * np.cos(y / 9.0)
    return np.repeat(value[..., None], 3, axis=2)


def test_visibility_estimate_tracks_the_true_error_on_a_fake_renderer():
    # Known per-sample noise: the loop's frame-to-frame estimate at the stop (doubling) is close
    # to the true visible error of the image it returns, in the same unit.
    clean = _clean()
    fake = FakeRenderer(clean, sigma=0.2)
    result = loop.run(fake, _visibility_settings(), seed=5)
    assert result.stop_reason == "converged"
    true = progressive.measure_error(
        result.image, clean.astype(np.float32), settings=result.settings
    )
    assert 0.75 < result.estimated_error / true < 1.33
    assert result.estimated_error <= 2.0 < result.passes[-2].estimated_error


def test_dim_render_stops_earlier_at_equal_relative_noise():
    # The same relative noise at 5 instead of 100 cd/m^2 per unit is less visible: fewer spp.
    clean = _clean()
    spp = {}
    for scale in (100.0, 5.0):
        fake = FakeRenderer(clean, sigma=0.2)
        spp[scale] = loop.run(fake, _visibility_settings(luminance_scale=scale), seed=1).spp
    assert spp[5.0] < spp[100.0]


def test_predictive_does_not_double_when_a_hair_above():
    # An estimate 5% above the threshold asks for a quarter more samples, not twice as many.
    s = _visibility_settings(schedule="predictive")
    assert loop.next_pass_spp(s, 64, 1.05 * s.threshold) == 16
    assert loop.next_pass_spp(s.replace(schedule="doubling"), 64, 1.05 * s.threshold) == 64


def test_predictive_goes_straight_to_min_spp():
    s = _visibility_settings(schedule="predictive", min_spp=16)
    assert loop.next_pass_spp(s, 8, 0.1 * s.threshold) == 8  # 8 -> 16, not 8 -> 10
    assert loop.next_pass_spp(s, 2, 0.1 * s.threshold) == 2  # at most doubling


def test_visibility_regions_pool_to_the_frame_estimate():
    clean = _clean()
    fake = FakeRenderer(clean, sigma=0.2)
    result = loop.run(fake, _visibility_settings(), seed=2)
    regions = result.tile_errors
    assert regions is not None and regions.shape == (4, 4)
    assert math.sqrt(float(np.mean(regions**2))) == pytest.approx(result.estimated_error, rel=1e-4)


def test_measure_error_is_the_visibility_unit():
    clean = _clean().astype(np.float32)
    noisy = np.maximum(
        clean + 0.01 * np.random.default_rng(0).standard_normal(clean.shape), 0
    ).astype(np.float32)
    s = _visibility_settings()
    expected = mc.visible_difference(
        clean, noisy, ppd=30.0, luminance_scale=100.0, **dict(quality.calibration().unit_options)
    )
    assert progressive.measure_error(noisy, clean, settings=s) == pytest.approx(expected)


def test_the_denoised_table_is_stricter_and_gives_the_margin():
    cal = quality.calibration()
    for jod in (8.0, 9.0, 9.5):
        raw = cal.threshold_for(jod)
        den = cal.threshold_for(jod, unit="visibility+denoised")
        assert den <= raw
        assert cal.denoised_margin(jod) == pytest.approx(raw / den)
    assert cal.denoised_margin(None) == 1.0
    assert cal.denoised_margin(9.0, unit="relative") == 1.0  # no denoised table for it
    # Outside the range: clamped to the table's ends, never below 1.
    assert cal.denoised_margin(20.0) == pytest.approx(cal.denoised_margin(9.75))
    assert cal.denoised_margin(1.0) >= 1.0


def test_settings_give_the_margin_of_their_target():
    from progressive.settings import Settings

    assert Settings(unit="visibility", quality=9.5).denoised_margin() == pytest.approx(
        quality.calibration().denoised_margin(9.5)
    )
    # A bare threshold inside the table stands for its JOD; one outside has none: no margin.
    t = quality.calibration().threshold_for(9.0)
    assert Settings(unit="visibility", threshold=t).denoised_margin() == pytest.approx(
        quality.calibration().denoised_margin(9.0)
    )
    assert Settings(unit="visibility", threshold=0.5).denoised_margin() == 1.0
    assert Settings(unit="relative", threshold=0.05).denoised_margin() == 1.0


def test_the_target_asked_is_the_quality_where_one_was_given_else_the_threshold():
    from progressive.quality import asked_target

    assert asked_target(9.5, 9.55) == 9.5
    assert asked_target(0.0, 0.12) == 0.12  # no quality: the threshold asked for
    assert asked_target(None, 3.0) == 3.0  # a progress event of a unit without qualities
