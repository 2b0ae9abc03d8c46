"""The stop in JOD (issue 20): the no-reference JOD estimate, the stop at the target JOD on a fake
renderer, rare paths, checkpoints and bad input. No judge (pycvvdp) needed: the JOD model is
metric_core's; CI-sized."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cli_errors import one_line_error
from fake_renderer import FakeRenderer

import metric_core
import progressive
from progressive.renderer import PassSums
from progressive.settings import Settings
from progressive.units import get_unit, jod


def _clean(h=64, w=96):
    """A smooth coloured pattern (the masker is neither flat nor busy)."""
    y, x = np.mgrid[0:h, 0:w]
    value = 0.3 + 0.15 * np.sin(x / 5.0) * np.cos(y / 7.0)
    return np.repeat(value[..., None], 3, axis=2) * np.array([1.0, 0.9, 0.8])


def _settings(**kw):
    base = dict(
        unit="jod",
        threshold=9.0,
        viewing="display",
        ppd=60.0,
        min_spp=4,
        max_spp=4096,
        schedule="predictive",
    )
    base.update(kw)
    return Settings(**base)


def _halves(clean, sigma, na, nb, seed):
    rng = np.random.default_rng(seed)
    a = clean + sigma / math.sqrt(na) * rng.standard_normal(clean.shape)
    b = clean + sigma / math.sqrt(nb) * rng.standard_normal(clean.shape)
    return a, b, (na * a + nb * b) / (na + nb)


# --- the estimate --------------------------------------------------------------------------------


@pytest.mark.parametrize("sigma, na, nb", [(0.3, 8, 8), (0.15, 8, 8), (0.3, 12, 4)])
def test_estimate_reads_synthetic_noise_of_known_variance(sigma, na, nb):
    # Known Gaussian noise per sample; two independent halves of na and nb spp. The estimate of
    # the frame's JOD, from the frame and the scaled change of the last pass alone, against the
    # JOD model's own score of the frame against the clean image (values by hand: 8.3 and 9.4).
    clean = _clean()
    a, b, frame = _halves(clean, sigma, na, nb, seed=0)
    est = get_unit("jod").estimator(_settings())
    d = ((a - frame) * math.sqrt(na / nb)).astype(np.float32)
    estimate = est.judge(est.prepare(frame).image, d)
    model = metric_core.JodModel(ppd=60.0)
    true = model.judge(np.maximum(frame, 0), clean).jod
    assert 8.0 < true < 9.6
    assert estimate == pytest.approx(true, abs=0.1)


def test_the_noisy_masker_is_what_the_estimate_corrects():
    # The same pair judged with the frame's own contrast as the masker (no noise removed) reads
    # too well: the noisy frame masks its own noise. The deflated masker takes most of that away.
    clean = _clean()
    a, b, frame = _halves(clean, 0.3, 8, 8, seed=1)
    d = (a - frame).astype(np.float32)
    model = metric_core.JodModel(ppd=60.0)
    noisy = np.maximum(frame + d, 0)
    true = model.judge(np.maximum(frame, 0), clean).jod
    plain = model.judge(noisy, np.maximum(frame, 0)).jod
    deflated = model.score(metric_core.prepare_noisy(model, np.maximum(frame, 0), noisy), noisy).jod
    assert plain - true > 0.15
    assert abs(deflated - true) < 0.5 * (plain - true)


def test_prepare_noisy_checks_its_input():
    model = metric_core.JodModel(ppd=60.0)
    frame = _clean().astype(np.float32)
    with pytest.raises(ValueError, match="sigma_px must be a positive"):
        metric_core.prepare_noisy(model, frame, frame, sigma_px=0)
    with pytest.raises(ValueError, match="differ in size"):
        metric_core.prepare_noisy(model, frame, frame[:32])
    # No noise: the masker is the frame's own, and the pair scores 10.
    same = metric_core.prepare_noisy(model, frame, frame)
    assert model.score(same, frame).jod == pytest.approx(10.0)


# --- the stop on a fake renderer -----------------------------------------------------------------


@pytest.mark.parametrize("target", [8.0, 9.0, 9.5])
def test_stops_at_the_first_pass_whose_estimate_reaches_the_target(target):
    clean = _clean()
    r = FakeRenderer(clean, sigma=0.3, fov_x_deg=None)
    res = progressive.render_renderer(
        r,
        preset=None,
        overrides=dict(unit="jod", threshold=target, viewing="display", ppd=60.0, max_spp=8192),
    )
    assert res.stop_reason == "converged"
    estimates = [p.estimated_error for p in res.passes]
    # The first estimate (two passes) is "not yet known": nothing before it to check it by.
    assert estimates[:2] == [None, None]
    assert all(e is None or e < target for e in estimates[:-1])
    assert estimates[-1] >= target and res.estimated_jod == estimates[-1]
    # Every pass that could stop was judged by the model; what is returned is its JOD.
    true = progressive.measure_error(res.image, clean, settings=res.settings, clip_negative=True)
    assert true == pytest.approx(res.estimated_jod, abs=0.2)
    assert res.estimator["model_evaluations"] >= 1


def test_the_model_waits_for_min_spp():
    """Below min_spp no estimate can stop the render: the JOD model does not run there, and
    the passes' estimates are "not yet known"; from min_spp on they are JODs."""
    clean = _clean()
    counts = []
    for floor in (4, 32):
        res = progressive.render_renderer(
            FakeRenderer(clean, sigma=0.3, fov_x_deg=None),
            preset=None,
            overrides=dict(
                unit="jod", threshold=9.9, viewing="display", ppd=60.0, min_spp=floor, max_spp=64
            ),
        )
        early = [p.estimated_error for p in res.passes if p.spp_total < floor]
        # (the first pair, two passes, is "not yet known" at any floor)
        late = [p.estimated_error for p in res.passes[2:] if p.spp_total >= floor]
        assert early and all(e is None for e in early) and late and None not in late
        counts.append(res.estimator["model_evaluations"])
    assert counts[1] < counts[0]


def test_more_quality_costs_more_samples():
    clean = _clean()
    spp = [
        progressive.render_renderer(
            FakeRenderer(clean, sigma=0.3, fov_x_deg=None),
            preset=None,
            overrides=dict(unit="jod", threshold=t, ppd=60.0, max_spp=8192),
        ).spp
        for t in (8.0, 9.0, 9.5)
    ]
    assert spp[0] < spp[1] < spp[2]


class RarePathRenderer(FakeRenderer):
    """A fake whose small bright region (a caustic) is reached by no sample of the first
    ``hidden_passes`` passes and by some of every later pass: its mean is ``clean`` there
    only on average over many samples, as a rare light path's."""

    def __init__(self, clean, *, sigma, hidden_passes, spot, boost=30.0):
        super().__init__(clean, sigma=sigma, fov_x_deg=None)
        self.hidden_passes, self.spot, self.boost = hidden_passes, spot, boost

    def render_pass(self, spp, seed):
        sums = super().render_pass(spp, seed)
        weighted = sums.weighted.copy()
        ys, xs = self.spot
        if len(self.calls) <= self.hidden_passes:
            weighted[ys, xs] -= spp * self.clean[ys, xs]  # no sample found the light
        else:
            rng = np.random.default_rng(seed + 7)
            hits = rng.binomial(spp, 1.0 / self.boost, size=weighted[ys, xs].shape[:-1])
            weighted[ys, xs] += (hits[..., None] * self.boost - spp) * self.clean[ys, xs]
        return PassSums(weighted, sums.weight)


def test_never_stops_on_halves_that_both_miss_a_rare_path():
    # The first two passes (2 + 2 spp) both miss a bright spot and agree; the background is
    # nearly noiseless, so a stop trusting that first pair would return a frame without it.
    # (A light that no pass at all has found yet is invisible to any estimate: min_spp is the
    # floor for scenes where that can happen; docs/jod-stop.md.)
    clean = _clean()
    spot = (slice(28, 36), slice(44, 52))
    clean[spot] = 3.0
    r = RarePathRenderer(clean, sigma=0.02, hidden_passes=2, spot=spot)
    res = progressive.render_renderer(
        r, preset=None, overrides=dict(unit="jod", threshold=9.0, ppd=60.0, min_spp=1, max_spp=8192)
    )
    assert res.passes[1].spp_total == 4 and res.passes[1].estimated_error is None
    assert res.spp > 4
    true = progressive.measure_error(res.image, clean, settings=res.settings, clip_negative=True)
    assert true >= 8.7  # the spot is in the image returned, near the target


def test_a_pass_that_finds_new_light_is_not_yet_known():
    # e sqrt(N) jumps when the spot first shows (pass 3): that pass's estimate is unknown.
    clean = _clean()
    spot = (slice(28, 36), slice(44, 52))
    clean[spot] = 3.0
    r = RarePathRenderer(clean, sigma=0.3, hidden_passes=3, spot=spot)
    res = progressive.render_renderer(
        r,
        preset=None,
        overrides=dict(
            unit="jod", threshold=9.0, ppd=60.0, min_spp=1, max_spp=8192, schedule="doubling"
        ),
    )
    est = [p.estimated_error for p in res.passes]
    assert est[2] is not None and est[2] < 9.0  # 8 spp: only the background's noise, judged
    assert est[3] is None  # 16 spp: the spot appeared, not yet known
    assert est[4] is not None  # 32 spp: judged again (the model, afresh), the spot's noise in it
    true = progressive.measure_error(res.image, clean, settings=res.settings, clip_negative=True)
    assert res.stop_reason == "converged" and true >= 8.7


def test_decay_guard_floors_the_jod_deficit():
    # The deficit 10 - JOD cannot fall faster than Monte Carlo allows: from 2.0 at 8 spp, at
    # most to 0.7^(2 alpha) 2.0 (8 / 16)^alpha at 16 (0.86 with alpha 0.6); a regular fall
    # (a third per doubling) passes untouched; per-region arrays alike.
    est = get_unit("jod").estimator(_settings())
    floor = 0.7 ** (2 * jod.ALPHA) * 2.0 * 0.5**jod.ALPHA
    assert est.guard(9.9, 8.0, spp_before=8, spp_after=16) == pytest.approx(10 - floor)
    assert est.guard(8.6, 8.0, spp_before=8, spp_after=16) == 8.6
    guarded = est.guard(np.array([9.9, 8.6]), np.array([8.0, 8.0]), spp_before=8, spp_after=16)
    assert guarded.tolist() == pytest.approx([10 - floor, 8.6])
    assert est.guard(None, 8.0, spp_before=8, spp_after=16) is None


def test_a_resumed_run_stops_where_an_uninterrupted_one_does(tmp_path):
    clean = _clean()
    overrides = dict(unit="jod", threshold=9.3, ppd=60.0, max_spp=8192)
    whole = progressive.render_renderer(
        FakeRenderer(clean, sigma=0.3, fov_x_deg=None), preset=None, overrides=overrides, seed=5
    )
    ckpt = tmp_path / "run.ckpt.npz"
    first = progressive.render_renderer(
        FakeRenderer(clean, sigma=0.3, fov_x_deg=None),
        preset=None,
        overrides={**overrides, "max_spp": 32},
        seed=5,
        checkpoint=ckpt,
    )
    assert first.stop_reason == "max_spp"
    resumed = progressive.render_renderer(
        FakeRenderer(clean, sigma=0.3, fov_x_deg=None),
        preset=None,
        overrides=overrides,
        seed=5,
        checkpoint=ckpt,
        resume=True,
    )
    assert (resumed.spp, resumed.estimated_jod) == (whole.spp, whole.estimated_jod)


# --- the unit's entry ------------------------------------------------------------------------


def test_the_unit_is_a_quality_higher_is_better():
    unit = get_unit("JOD")
    assert unit.name == "jod" and unit.higher_is_better and unit.supports_regions
    assert unit.meets(9.52, 9.5) and not unit.meets(9.49, 9.5)
    assert unit.format(9.5234) == "9.52 JOD" and unit.format(9.5, "g") == "9.5 JOD"
    # The target is the quality plus the margin (at most half the way to 10), and back.
    m = jod.STOP_MARGIN_JOD
    assert unit.target_for(9.5) == 9.5 + m and unit.quality_for(8.0 + m) == pytest.approx(8.0)
    assert unit.target_for(9.98) == pytest.approx(9.99) and unit.target_for(9.98) < 10
    assert unit.quality_for(unit.target_for(9.98)) == pytest.approx(9.98)
    # The schedule's need: the deficit falls like N^-ALPHA.
    need = unit.spp_needed(100, 9.0, 9.5)
    assert need == pytest.approx(100 * 2 ** (1 / jod.ALPHA))
    assert unit.spp_needed(100, 9.6, 9.5) < 100


@pytest.mark.parametrize("value", [10.0, 12.0, 0.0, -3.0, math.inf, math.nan])
def test_a_jod_target_out_of_range_is_refused(value):
    with pytest.raises(ValueError, match="must be a"):
        _settings(threshold=value)


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--quality", "11"], "quality must be a JOD between 0 and 10"),
        (["--quality", "10"], "quality must be a JOD between 0 and 10"),
        (["--quality", "nan"], "quality must be a finite number"),
        (["--quality", "inf"], "quality must be a finite number"),
        (["--unit", "jod", "--threshold", "inf"], "threshold must be a finite number"),
        (["--quality", "9", "--ppd", "0"], "ppd must be positive"),
    ],
)
def test_bad_jod_targets_on_the_command_line(tmp_path, flags, message):
    import subprocess
    import sys
    from pathlib import Path

    scene = Path(__file__).parent / "data" / "small.xml"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "progressive.cli",
            "render",
            str(scene),
            "-o",
            str(tmp_path / "x.exr"),
            *flags,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    one_line_error(proc, message)
    assert not (tmp_path / "x.exr").exists()


# --- region-adaptive in JOD ------------------------------------------------------------------


def test_adaptive_presets_stop_each_region_at_its_own_jod():
    # The presets' `adaptive = true` keeps working in the jod unit: each 16-px region is judged
    # by its own JOD (the model's pooling over that region's coefficients), the noisier half
    # gets the samples, and the frame's pooled JOD is what the judge-free model says of it.
    clean = _clean(96, 128)
    x = np.arange(128)[None, :].repeat(96, axis=0)
    sigma = np.where(x < 64, 0.1, 0.4)
    r = FakeRenderer(clean, sigma=sigma, fov_x_deg=None)
    res = progressive.render_renderer(
        r, preset="final", overrides=dict(adaptive=True, max_spp=4096)
    )
    assert res.settings.unit == "jod" and res.stop_reason == "converged"
    assert res.spp_map[:, 64:].mean() > 4 * res.spp_map[:, :64].mean()
    assert res.tile_errors.shape == (6, 8) and (res.tile_errors >= 9.5).all()
    true = progressive.measure_error(res.image, clean, settings=res.settings, clip_negative=True)
    assert true >= 9.5 and res.estimated_jod == pytest.approx(true, abs=0.15)


def test_region_jods_pool_to_the_frames_jod():
    clean = _clean(96, 128).astype(np.float32)
    x = np.arange(128)[None, :].repeat(96, axis=0)
    rng = np.random.default_rng(4)
    test = np.maximum(
        clean + np.where(x < 64, 0.02, 0.08)[..., None] * rng.standard_normal(clean.shape), 0
    ).astype(np.float32)
    model = metric_core.JodModel(ppd=60.0)
    whole = model.score(model.prepare(clean), test, tile_px=16)
    assert whole.tile_jod.shape == (6, 8)
    # The noisier half reads worse region by region; one region as large as the frame is the
    # frame's own JOD; the unit's pooling of the regions is within 0.02 of it.
    assert whole.tile_jod[:, 4:].max() < whole.tile_jod[:, :4].min()
    one = model.score(model.prepare(clean), test, tile_px=1000).tile_jod
    assert one.shape == (1, 1) and one[0, 0] == pytest.approx(whole.jod, abs=1e-9)
    assert get_unit("jod").pool_regions(whole.tile_jod) == pytest.approx(whole.jod, abs=0.02)
    # Kept band differences pool to the very same regions later, and only when asked.
    kept = model.score(model.prepare(clean), test, keep_differences=True)
    assert kept.tile_jod is None and kept.jod == whole.jod
    assert np.array_equal(kept.tile_jods(16), whole.tile_jod)
    with pytest.raises(ValueError, match="keep_differences"):
        whole.tile_jods(16)


def test_the_regions_of_an_evaluated_frame_come_from_its_own_evaluation():
    # The estimate keeps its evaluation; the regions of the same frame (the live view's map, the
    # adaptive loop) are pooled from it, equal to a fresh evaluation of the same pair.
    clean = _clean()
    a, b, frame = _halves(clean, 0.3, 8, 8, seed=3)
    est = get_unit("jod").estimator(_settings())
    current, previous = est.prepare(frame), est.prepare(a)
    d = (previous.image - current.image).astype(np.float32)
    est.judge(current.image, d, current=current)
    regions = est.tile_estimates(current, previous)
    fresh = get_unit("jod").estimator(_settings())
    fresh.model = est.model
    again = fresh.tile_estimates(current, previous)
    assert regions.shape == again.shape == (4, 6)
    assert np.array_equal(regions, again)
    assert est.evaluations == 1 and fresh.evaluations == 0


def test_the_live_view_predicts_the_regions_of_a_frame_it_did_not_evaluate(monkeypatch):
    # Frames of 4, 8, 16, 32 spp of known noise: 16 is evaluated, 32 is predicted (far from the
    # target). The live view's regions of the 32-spp frame are those of the 16-spp evaluation
    # predicted as the frame's estimate is, without running the model again; the evaluated
    # frame's own are its evaluation's.
    clean = _clean()
    rng = np.random.default_rng(7)
    passes = clean + 1.5 * rng.standard_normal((32,) + clean.shape)
    est = get_unit("jod").estimator(_settings(min_spp=16))
    frames = {n: est.prepare(passes[:n].mean(axis=0)) for n in (4, 8, 16, 32)}
    assert est.estimate(frames[8], frames[4], spp_before=4, pass_spp=4) is None
    at16 = est.estimate(frames[16], frames[8], spp_before=8, pass_spp=8)
    at32 = est.estimate(frames[32], frames[16], spp_before=16, pass_spp=16)
    assert est.evaluations == 1 and at16 < at32 < 8.5  # 32 predicted, not evaluated
    own = est.live_tile_estimates(frames[16], frames[8], spp=16)
    assert np.array_equal(own, est.tile_estimates(frames[16], frames[8]))

    def no_model(*args, **kwargs):
        raise AssertionError("the live view ran the model")

    monkeypatch.setattr(est, "_evaluate", no_model)
    predicted = est.live_tile_estimates(frames[32], frames[16], spp=32)
    expected = 10 - (10 - own) * 2.0 ** (-jod.ALPHA)
    assert predicted.shape == own.shape and np.allclose(predicted, expected)
    assert est.predicted(32) == pytest.approx(at32)


# --- the denoised stop in JOD -----------------------------------------------------------------


def test_the_denoised_stop_reads_jod_and_returns_the_better_frame():
    # Real OIDN on a fake renderer's frames: from denoise_min_spp on, the denoised frame's own
    # estimated JOD can stop the render; the frame returned is the one whose estimated JOD is
    # higher, and its estimate is the judge-free model's reading of it against the clean image.
    pytest.importorskip("pyoidn")
    clean = _clean(96, 128)
    plain = progressive.render_renderer(
        FakeRenderer(clean, sigma=0.3, fov_x_deg=None), preset="final", overrides=dict(max_spp=4096)
    )
    den = progressive.render_renderer(
        FakeRenderer(clean, sigma=0.3, fov_x_deg=None),
        preset="final",
        overrides=dict(max_spp=4096, denoise="oidn"),
    )
    assert den.stop_reason == "converged" and den.spp < plain.spp
    assert den.denoise["output"] == "denoised" and den.estimated_jod >= 9.5
    judged = [p for p in den.denoise["passes"]]
    assert judged and all(0 < p["estimated_error"] <= 10 for p in judged)
    true = progressive.measure_error(den.image, clean, settings=den.settings, clip_negative=True)
    assert true >= 9.5 and den.estimated_jod == pytest.approx(true, abs=0.15)
    assert den.estimated_jod > judged[-1]["raw_error"]  # the better of the two frames


def test_a_unit_without_a_registered_denoised_judge_says_so():
    from progressive.units import DENOISED_JUDGES, Unit

    assert "jod" in DENOISED_JUDGES  # registered by progressive.denoise, which imports units

    class Quality(Unit):  # a unit without an energy form, and no judge registered for it
        name = "quality-without-judge"

    with pytest.raises(ValueError, match="has no denoised estimator"):
        Quality().denoised_judge(None, None, threshold=9.0, seed=0, clock=None)
