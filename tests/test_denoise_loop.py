"""The denoised stop in the whole-frame loop: fake renderer and fake denoisers for the logic,
real Mitsuba and real OIDN (small) for the plumbing, and the CLI's bad inputs."""

from __future__ import annotations

import json
import sys
import threading

import numpy as np
import pytest
from conftest import smooth_scene
from fake_denoiser import BlurDenoiser, OracleDenoiser
from fake_renderer import FakeClock, FakeRenderer

from progressive import denoise as dn
from progressive import loop
from progressive.errors import DenoiserUnavailable, FeaturesUnavailable
from progressive.settings import Settings

SIZE = 64


def clean_rgb() -> np.ndarray:
    lum = smooth_scene(SIZE, SIZE) / 100.0
    return np.stack([lum, 0.8 * lum, 0.6 * lum], -1)


def settings(**kw) -> Settings:
    # The relative unit and the doubling schedule these tests were written for (the defaults
    # became the visibility unit and the predictive schedule with issue 11).
    base = dict(
        unit="relative",
        schedule="doubling",
        model="model3",
        threshold=0.05,
        min_spp=1,
        max_spp=4096,
        initial_spp=2,
        luminance_scale=100.0,
        viewing="display",
        ppd=30.0,
        denoise="oidn",
    )
    base.update(kw)
    return Settings(**base)


@pytest.fixture
def blur(monkeypatch):
    """``denoise = "oidn"`` served by a Gaussian blur (linear: SURE is exact for it)."""
    made = []

    def factory():
        made.append(BlurDenoiser(0.7))
        return made[-1]

    monkeypatch.setitem(dn.DENOISERS, "oidn", factory)
    return made


def true_error(image, s: Settings) -> float:
    from progressive import measure_error

    return measure_error(image, clean_rgb().astype(np.float32), settings=s)


def test_the_denoised_stop_needs_fewer_samples(blur):
    plain = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(denoise="none"), seed=1)
    den = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(), seed=1)
    assert plain.stop_reason == den.stop_reason == "converged"
    assert den.spp * 2 <= plain.spp
    assert den.denoise["output"] == "denoised" and den.estimated_error <= 0.05
    # The image is the denoised frame, the noisy one the raw accumulation of the same samples.
    s = den.settings
    assert true_error(den.image, s) < 0.8 * true_error(den.noisy_image, s)
    assert true_error(den.image, s) <= 0.05
    assert den.albedo.shape == den.image.shape and np.allclose(den.albedo, 0.5)
    assert den.tile_errors is not None and den.tile_errors.shape == (4, 4)
    rec = den.denoise
    assert rec["denoiser"] == "blur" and rec["settings"] == {"sigma_px": 0.7}
    assert rec["calls"] == sum(p["calls"] for p in rec["passes"]) and rec["calls"] >= 3
    assert rec["passes"][-1]["estimated_error"] == pytest.approx(den.estimated_error)
    json.dumps(den.to_json_dict())  # the sidecar holds the record, not the images
    assert "noisy_image" not in den.to_json_dict()


def test_denoising_waits_until_a_stop_is_plausible(blur):
    den = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(), seed=1)
    judged = [p["spp_total"] for p in den.denoise["passes"]]
    assert judged and judged[0] >= dn.STOP_MIN_SPP  # SURE is too noisy to stop on below it
    first_raw = den.denoise["passes"][0]["raw_error"]
    assert first_raw <= dn.PLAUSIBLE_GAIN * 0.05
    # Every pass from the first judged one on was judged (the gate does not close again).
    assert judged == [p.spp_total for p in den.passes if p.spp_total >= judged[0]]


def test_a_denoiser_that_makes_it_worse_gives_the_raw_frame(monkeypatch):
    clean = clean_rgb()
    monkeypatch.setitem(dn.DENOISERS, "oidn", lambda: OracleDenoiser(clean, gain=0.6))
    plain = loop.run(FakeRenderer(clean, sigma=0.4), settings(denoise="none"), seed=2)
    den = loop.run(FakeRenderer(clean, sigma=0.4), settings(), seed=2)
    assert den.denoise["output"] == "raw"
    np.testing.assert_array_equal(den.image, den.noisy_image)
    assert den.spp == plain.spp
    np.testing.assert_array_equal(den.image, plain.image)


def test_resume_stops_where_an_uninterrupted_run_does(blur, tmp_path):
    ckpt = tmp_path / "run.ckpt.npz"
    full = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(), seed=3)
    first = loop.run(
        FakeRenderer(clean_rgb(), sigma=0.4), settings(max_spp=8), seed=3, checkpoint_path=ckpt
    )
    assert first.stop_reason == "max_spp" and first.denoise is not None
    rest = loop.run(
        FakeRenderer(clean_rgb(), sigma=0.4), settings(), seed=3, checkpoint_path=ckpt, resume=True
    )
    assert rest.resumed_from_spp == 8 and rest.spp == full.spp
    np.testing.assert_array_equal(rest.image, full.image)
    np.testing.assert_array_equal(rest.noisy_image, full.noisy_image)
    assert rest.estimated_error == pytest.approx(full.estimated_error)


def test_a_checkpoint_without_denoising_is_not_resumed_with_it(blur, tmp_path):
    from progressive.errors import CheckpointMismatch

    ckpt = tmp_path / "run.ckpt.npz"
    loop.run(
        FakeRenderer(clean_rgb(), sigma=0.4),
        settings(denoise="none", max_spp=8),
        checkpoint_path=ckpt,
    )
    with pytest.raises(CheckpointMismatch):
        loop.run(
            FakeRenderer(clean_rgb(), sigma=0.4), settings(), checkpoint_path=ckpt, resume=True
        )


class SlowBlur(BlurDenoiser):
    """A blur that takes ``seconds`` of the fake clock per call."""

    def __init__(self, clock, seconds):
        super().__init__(1.5)
        self.clock, self.seconds = clock, seconds

    def denoise(self, color, *, albedo=None, normal=None):
        self.clock.advance(self.seconds)
        return super().denoise(color)


def test_denoising_time_counts_against_the_time_limit(monkeypatch):
    clock = FakeClock()
    monkeypatch.setitem(dn.DENOISERS, "oidn", lambda: SlowBlur(clock, 2.0))
    r = loop.run(
        FakeRenderer(clean_rgb(), sigma=2.0, seconds_per_spp=0.05, clock=clock),
        settings(threshold=1e-4, time_limit_s=30.0),
        clock=clock,
    )
    assert r.stop_reason == "time_limit"
    assert r.denoise["seconds"] >= 6.0  # three calls of 2 s at least
    # A pass is shrunk to leave room for the next judgement; the last one may run over by one
    # (its calls: f(y), SURE's probes and, with the floor, the two denoised halves).
    per_judgement = max(p["calls"] for p in r.denoise["passes"])
    assert r.wall_s <= 30.0 + per_judgement * 2.0
    assert r.render_s < r.wall_s - r.denoise["seconds"] + 1e-9


def test_an_interrupt_returns_the_denoised_frame_of_what_was_rendered(blur):
    stop = threading.Event()
    seen = []

    def progress(ev):
        seen.append(ev.spp)
        if ev.spp >= 8:
            stop.set()

    r = loop.run(
        FakeRenderer(clean_rgb(), sigma=0.4),
        settings(threshold=1e-4),
        seed=4,
        progress=progress,
        stop_event=stop,
    )
    assert r.stop_reason == "interrupted" and r.spp == 8
    assert r.denoise["output"] == "denoised" and r.estimated_error is not None
    assert not np.array_equal(r.image, r.noisy_image)


def test_missing_pyoidn_fails_before_any_pass(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)
    renderer = FakeRenderer(clean_rgb(), sigma=0.4)
    with pytest.raises(DenoiserUnavailable, match="pip install pyoidn"):
        loop.run(renderer, settings())
    assert renderer.calls == []


def test_a_renderer_without_feature_buffers_is_refused(blur):
    class NoFeatures(FakeRenderer):
        enable_features = None

    renderer = NoFeatures(clean_rgb(), sigma=0.4)
    with pytest.raises(FeaturesUnavailable, match="albedo and normal"):
        loop.run(renderer, settings())
    assert renderer.calls == []


def test_adaptive_with_denoise_is_refused():
    with pytest.raises(ValueError, match="adaptive = true cannot be combined with denoise"):
        settings(adaptive=True)


def test_the_denoised_stop_works_in_the_visibility_unit(blur):
    """The default unit: the denoised frame is judged in threshold units (VisibilityUnit), and
    its true visible error against the clean image meets the same threshold."""
    import metric_core

    kw = dict(unit="visibility", threshold=2.0)
    plain = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(denoise="none", **kw), seed=1)
    den = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(**kw), seed=1)
    assert plain.stop_reason == den.stop_reason == "converged"
    assert den.denoise["output"] == "denoised" and den.spp < plain.spp
    vis = den.settings.visibility_kwargs()
    truth = metric_core.visible_difference(clean_rgb().astype(np.float32), den.image, **vis)
    noisy = metric_core.visible_difference(clean_rgb().astype(np.float32), den.noisy_image, **vis)
    assert truth < 0.8 * noisy
    assert truth <= 2.0 * 1.25


def test_the_denoised_estimate_is_held_to_the_denoised_table(blur, monkeypatch):
    """With a JOD target the denoised frame must meet the calibration's denoised table, a
    stricter threshold than the raw frame's (``Settings.denoised_margin``)."""
    kw = dict(unit="visibility", quality=9.0, threshold=0.0)
    s = settings(**kw)
    margin = s.denoised_margin()
    assert margin > 1.2
    den = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), s, seed=1)
    rec = den.denoise
    assert rec["margin"] == pytest.approx(margin)
    assert rec["threshold"] == pytest.approx(s.threshold / margin)
    assert den.stop_reason == "converged" and rec["output"] == "denoised"
    # The result's estimate is the image's own, in the unit: under the denoised threshold.
    assert den.estimated_error <= s.threshold / margin
    # Without the margin the same run stops on a looser estimate, never later.
    monkeypatch.setattr(Settings, "denoised_margin", lambda self: 1.0)
    loose = loop.run(FakeRenderer(clean_rgb(), sigma=0.4), settings(**kw), seed=1)
    assert loose.denoise["margin"] == 1.0 and loose.spp <= den.spp
    assert loose.estimated_error > s.threshold / margin or loose.spp == den.spp
