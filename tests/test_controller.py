"""The stop logic, on a fake renderer whose noise is known (real Mitsuba: test_render.py)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from fake_renderer import FakeClock, FakeRenderer

from metric_core._features import csf_weights
from progressive import loop as controller
from progressive.loop import schedule
from progressive.settings import Settings
from progressive.units import get_unit

SIZE = 64


def _flat(value=0.5):
    return np.full((SIZE, SIZE, 3), value)


def _predicted_error_fft(sigma, value, spp):
    # Model "fft" on a flat image: x = cbrt(L / L_m), so a small luminance noise s becomes
    # s / (3 L_m) (first order); the CSF is flat and Parseval makes the distance the pixel MSE.
    # E = mean(cbrt(1)^2) = 1. Relative error = sigma_L / (3 L_m sqrt(N)), where sigma_L is the
    # luminance noise of one sample: Y = 0.2126 R + 0.7152 G + 0.0722 B with independent noise.
    sigma_y = sigma * math.sqrt(0.2126**2 + 0.7152**2 + 0.0722**2)
    return sigma_y / (3 * value * math.sqrt(spp))


def _settings(**kw):
    # The relative unit, life-size viewing and doubling: the mechanics these tests check by hand
    # (the defaults changed to the visibility unit, a 60-ppd display and predictive in issue 11).
    base = dict(
        unit="relative",
        viewing="life-size",
        schedule="doubling",
        model="fft",
        threshold=0.01,
        min_spp=1,
        max_spp=4096,
        initial_spp=2,
        luminance_scale=1.0,
        fov_deg=40.0,
    )
    base.update(kw)
    return Settings(**base)


def test_stops_at_the_predicted_spp_for_known_sigma():
    sigma, value, threshold = 0.05, 0.5, 0.01
    # Error reaches the threshold at N* = (sigma_y / (3 L_m T))^2; the doubling schedule stops at
    # the first power of two (times initial_spp = 2) at or above it.
    n_star = (_predicted_error_fft(sigma, value, 1) / threshold) ** 2
    expected = 2 ** math.ceil(math.log2(n_star))
    assert 1.2 < expected / n_star < 1.8, "the test needs N* well inside a doubling interval"
    result = controller.run(FakeRenderer(_flat(value), sigma=sigma), _settings(threshold=threshold))
    assert result.stop_reason == "converged"
    assert result.spp == expected
    assert result.estimated_error == pytest.approx(
        _predicted_error_fft(sigma, value, expected), rel=0.1
    )


def test_estimate_tracks_the_predicted_error_every_pass():
    result = controller.run(
        FakeRenderer(_flat(), sigma=0.05), _settings(threshold=1e-9, max_spp=256)
    )
    for p in result.passes[1:]:
        assert p.estimated_error == pytest.approx(
            _predicted_error_fft(0.05, 0.5, p.spp_total), rel=0.1
        )


def test_fixed_schedule_is_corrected_by_sqrt_n_over_k():
    settings = _settings(
        schedule="fixed", increment_spp=4, initial_spp=4, threshold=1e-9, max_spp=64
    )
    result = controller.run(FakeRenderer(_flat(), sigma=0.05), settings)
    assert [p.pass_spp for p in result.passes] == [4] * 16
    for p in result.passes[2:]:
        assert p.estimated_error == pytest.approx(
            _predicted_error_fft(0.05, 0.5, p.spp_total), rel=0.2
        )


def test_uncorrected_fixed_change_would_stop_far_too_early():
    # The raw frame-to-frame change at N = 64 with k = 4 is sqrt(k / N) = 1/4 of the error.
    settings = _settings(
        schedule="fixed", increment_spp=4, initial_spp=4, threshold=1e-9, max_spp=64
    )
    result = controller.run(FakeRenderer(_flat(), sigma=0.05), settings)
    last = result.passes[-1]
    raw = last.estimated_error / math.sqrt((last.spp_total - 4) / 4)
    assert raw < 0.3 * _predicted_error_fft(0.05, 0.5, last.spp_total)


def test_model1_stop_matches_the_csf_weighted_prediction():
    # Model 1 on a flat image: g = A(f) F[cbrt(L / L_m)]. White noise of variance v per pixel
    # puts v / N_px in each bin, so D = v * sum_k A_k^2 w_k / N_px and E = A(0)^2 (the DC bin).
    sigma, value = 0.05, 0.5
    grid = csf_weights((SIZE, SIZE), SIZE / 40.0, "mannos_sakrison_paper", 50.0).astype(np.float64)
    gain = math.sqrt((grid**2).sum() / SIZE**2 / grid[0, 0] ** 2)
    per_sample = _predicted_error_fft(sigma, value, 1) * gain
    threshold = per_sample / math.sqrt(48)  # N* = 48: the stop must come at 64
    result = controller.run(
        FakeRenderer(_flat(value), sigma=sigma), _settings(model="model1", threshold=threshold)
    )
    assert result.spp == 64
    assert result.estimated_error == pytest.approx(per_sample / 8, rel=0.1)


def test_min_spp_holds_the_stop_back():
    result = controller.run(FakeRenderer(_flat(), sigma=1e-4), _settings(threshold=0.5, min_spp=32))
    assert result.stop_reason == "converged" and result.spp == 32


def test_max_spp_caps_and_shrinks_the_last_pass():
    result = controller.run(
        FakeRenderer(_flat(), sigma=0.5), _settings(threshold=1e-6, max_spp=100)
    )
    assert result.stop_reason == "max_spp"
    assert result.spp == 100
    assert [p.pass_spp for p in result.passes] == [2, 2, 4, 8, 16, 32, 36]


def test_time_limit_shrinks_the_pass_and_never_starts_late():
    clock = FakeClock()
    fake = FakeRenderer(_flat(), sigma=0.5, seconds_per_spp=0.01, clock=clock)
    result = controller.run(fake, _settings(threshold=1e-6, time_limit_s=1.0), clock=clock)
    assert result.stop_reason == "time_limit"
    # 100 spp fit in 1 s: 2+2+4+8+16+32 = 64, then the 64-spp pass is shrunk to the 36 that fit.
    assert result.spp == 100
    assert result.passes[-1].pass_spp == 36
    assert clock.now <= 1.0 + 1e-9


def test_stop_event_interrupts_between_passes():
    event = threading.Event()

    def on_pass(ev):
        if ev.spp >= 8:
            event.set()

    result = controller.run(
        FakeRenderer(_flat(), sigma=0.5),
        _settings(threshold=1e-6),
        progress=on_pass,
        stop_event=event,
    )
    assert result.stop_reason == "interrupted" and result.spp == 8


def test_keyboard_interrupt_abandons_the_pass_and_keeps_the_rest():
    fake = FakeRenderer(_flat(), sigma=0.5)
    real = fake.render_pass

    def flaky(spp, seed):
        if len(fake.calls) == 3:
            raise KeyboardInterrupt
        return real(spp, seed)

    fake.render_pass = flaky
    result = controller.run(fake, _settings(threshold=1e-6))
    assert result.stop_reason == "interrupted"
    assert result.spp == 8  # passes of 2, 2, 4; the fourth was abandoned
    assert np.isfinite(result.image).all() and result.image.mean() > 0


def test_every_pass_gets_its_own_reproducible_seed():
    a = FakeRenderer(_flat(), sigma=0.5)
    b = FakeRenderer(_flat(), sigma=0.5)
    ra = controller.run(a, _settings(threshold=1e-6, max_spp=64), seed=7)
    rb = controller.run(b, _settings(threshold=1e-6, max_spp=64), seed=7)
    seeds = [s for _, s in a.calls]
    assert len(set(seeds)) == len(seeds)
    assert a.calls == b.calls
    np.testing.assert_array_equal(ra.image, rb.image)
    other = FakeRenderer(_flat(), sigma=0.5)
    controller.run(other, _settings(threshold=1e-6, max_spp=64), seed=8)
    assert not set(seeds) & {s for _, s in other.calls}


def test_checkpoint_resume_gives_the_same_image(tmp_path):
    ckpt = tmp_path / "run.ckpt.npz"
    full = controller.run(FakeRenderer(_flat(), sigma=0.5), _settings(threshold=1e-6, max_spp=128))
    first = controller.run(
        FakeRenderer(_flat(), sigma=0.5),
        _settings(threshold=1e-6, max_spp=32),
        checkpoint_path=ckpt,
    )
    assert first.spp == 32 and ckpt.exists()
    rest = controller.run(
        FakeRenderer(_flat(), sigma=0.5),
        _settings(threshold=1e-6, max_spp=128),
        checkpoint_path=ckpt,
        resume=True,
    )
    assert rest.resumed_from_spp == 32 and rest.spp == 128
    np.testing.assert_array_equal(rest.image, full.image)
    assert [p.spp_total for p in rest.passes] == [p.spp_total for p in full.passes]


def test_checkpoint_from_other_settings_is_refused(tmp_path):
    ckpt = tmp_path / "run.ckpt.npz"
    controller.run(
        FakeRenderer(_flat(), sigma=0.5), _settings(threshold=1e-6, max_spp=8), checkpoint_path=ckpt
    )
    with pytest.raises(ValueError, match="other settings or another scene"):
        controller.run(
            FakeRenderer(_flat(), sigma=0.5),
            _settings(model="model1", threshold=1e-6),
            checkpoint_path=ckpt,
            resume=True,
        )
    with pytest.raises(ValueError, match="other settings or another scene"):
        controller.run(
            FakeRenderer(_flat(), sigma=0.5),
            _settings(threshold=1e-6),
            checkpoint_path=ckpt,
            resume=True,
            seed=1,
        )


def test_corrupt_checkpoint_is_refused(tmp_path):
    ckpt = tmp_path / "run.ckpt.npz"
    ckpt.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="unreadable"):
        controller.run(
            FakeRenderer(_flat(), sigma=0.5), _settings(), checkpoint_path=ckpt, resume=True
        )


def test_life_size_takes_the_sensor_fov_and_result_carries_it():
    result = controller.run(
        FakeRenderer(_flat(), sigma=0.01, fov_x_deg=30.0), _settings(fov_deg=0.0, threshold=0.5)
    )
    assert result.settings.fov_deg == 30.0
    assert result.ppd == pytest.approx(SIZE / 30.0)


def test_sensor_without_fov_needs_a_display_condition():
    with pytest.raises(ValueError, match="no field of view"):
        controller.run(FakeRenderer(_flat(), sigma=0.01, fov_x_deg=None), _settings(fov_deg=0.0))
    result = controller.run(
        FakeRenderer(_flat(), sigma=0.01, fov_x_deg=None),
        _settings(fov_deg=0.0, viewing="display", ppd=67.0, threshold=0.5),
    )
    assert result.ppd == 67.0


def test_black_frames_are_not_judged_until_light_arrives():
    result = controller.run(
        FakeRenderer(np.zeros((SIZE, SIZE, 3)), sigma=0.0), _settings(model="model1", max_spp=16)
    )
    assert result.stop_reason == "max_spp"
    assert all(p.estimated_error is None for p in result.passes)


def test_progress_events_report_a_prediction():
    events = []
    controller.run(FakeRenderer(_flat(), sigma=0.05), _settings(), progress=events.append)
    assert events[-1].done and events[-1].stop_reason == "converged"
    mid = [e for e in events if e.estimated_error is not None and not e.done]
    assert mid and all(e.predicted_spp >= e.spp for e in mid)


def test_measure_error_is_the_unit_of_the_estimate():
    from progressive import measure_error

    fake = FakeRenderer(_flat(), sigma=0.05)
    result = controller.run(fake, _settings(threshold=0.005))
    true = measure_error(result.image, fake.clean.astype(np.float32), settings=result.settings)
    assert true == pytest.approx(result.estimated_error, rel=0.15)
    assert true == pytest.approx(_predicted_error_fft(0.05, 0.5, result.spp), rel=0.1)


def test_large_passes_are_split_into_bounded_calls(monkeypatch):
    monkeypatch.setattr(schedule, "CHUNK_SAMPLES", SIZE * SIZE * 8)
    fake = FakeRenderer(_flat(), sigma=0.05)
    result = controller.run(fake, _settings(threshold=1e-9, max_spp=64))
    assert result.spp == 64
    assert max(k for k, _ in fake.calls) == 8
    assert sum(k for k, _ in fake.calls) == 64
    assert len({s for _, s in fake.calls}) == len(fake.calls)


def test_predictive_schedule_tops_up_instead_of_doubling():
    sigma, value, threshold = 0.2, 0.5, 0.01  # N* = 99: doubling stops at 128
    n_star = (_predicted_error_fft(sigma, value, 1) / threshold) ** 2
    doubling = controller.run(
        FakeRenderer(_flat(value), sigma=sigma), _settings(threshold=threshold)
    )
    predictive = controller.run(
        FakeRenderer(_flat(value), sigma=sigma),
        _settings(threshold=threshold, schedule="predictive"),
    )
    assert predictive.stop_reason == "converged"
    assert n_star <= predictive.spp < doubling.spp
    assert predictive.estimated_error <= threshold
    # The last pass is a top-up, smaller than doubling, and its estimate is still right.
    last = predictive.passes[-1]
    assert last.pass_spp < last.spp_total - last.pass_spp
    assert last.estimated_error == pytest.approx(
        _predicted_error_fft(sigma, value, predictive.spp), rel=0.1
    )


def test_predicted_pass_spp_rule():
    # need = N * 1.1 * (e/T)^2 - N, clipped to [N/4, N] (an error unit's power law)
    vis = get_unit("visibility")
    assert controller.predicted_pass_spp(16, 0.4, 0.1, unit=vis) == 16
    assert controller.predicted_pass_spp(16, 0.12, 0.1, unit=vis) == 10
    assert controller.predicted_pass_spp(16, 0.05, 0.1, unit=vis) == 4
    assert controller.predicted_pass_spp(64, math.inf, 0.1, unit=vis) == 64
