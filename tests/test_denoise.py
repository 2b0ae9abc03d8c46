"""progressive.denoise: the OIDN denoiser (real pyoidn, small images), and the estimators of a
denoised frame's error (fake denoisers with known behaviour, plus real OIDN)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import smooth_scene
from fake_denoiser import BlurDenoiser, IdentityDenoiser, OracleDenoiser

from progressive import denoise as dn

#: The stop's unit at a 30 ppd display (noise near the eye's peak sensitivity is the hard case).
UNIT_KW = dict(model="model3", ppd=30.0, luminance_scale=100.0)
#: The default stop unit (threshold-scaled visibility, local adaptation) at the same display.
VIS_KW = dict(ppd=30.0, luminance_scale=100.0, adaptation="local")


def clean_rgb(h=48, w=64) -> np.ndarray:
    """A smooth RGB scene in render units (1.0 = 100 cd/m^2), float32."""
    lum = smooth_scene(h, w) / 100.0
    return np.stack([lum, 0.8 * lum, 0.6 * lum], -1).astype(np.float32)


def halves(rng, clean, sigma, *, spp_a=1, spp_b=1):
    """Two independent noisy halves: per-sample noise ``sigma``, ``spp_*`` samples each."""
    a = clean + sigma / math.sqrt(spp_a) * rng.standard_normal(clean.shape)
    b = clean + sigma / math.sqrt(spp_b) * rng.standard_normal(clean.shape)
    return a.astype(np.float32), b.astype(np.float32)


def true_error(unit, image, clean) -> float:
    p = unit.prepare(clean)
    v = unit.difference(unit.prepare(image), p)
    return unit.error(float(np.vdot(v, v).real), unit.prepare(image))


class PixelUnit:
    """A plain relative RMS of pixel differences: the estimators must work in any such unit."""

    def prepare(self, image):
        return np.asarray(image, np.float64)

    def difference(self, a, b):
        return (a - b).ravel()

    def error(self, energy, reference):
        return math.sqrt(max(energy, 0.0) / float(np.mean(reference**2) * reference.size))


# -- estimators, with fake denoisers ----------------------------------------------------------


def test_identity_denoiser_estimates_are_the_noise(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb()
    a, b = halves(rng, clean, 0.1)
    y = 0.5 * (a + b)
    truth = true_error(unit, y, clean)
    den = IdentityDenoiser()
    s = dn.sure_error(den, a, b, unit=unit, denoised=y, probes=4, seed=1)
    h = dn.half_buffer_error(den, a, b, unit=unit, denoised=y)
    assert s.error == pytest.approx(truth, rel=0.1)
    assert h.variance == pytest.approx(truth, rel=0.1)
    assert h.bias == pytest.approx(0.0, abs=0.1 * truth)
    assert s.noise == pytest.approx(truth, rel=0.1)
    assert (s.denoise_calls, h.denoise_calls) == (4, 2)
    assert den.calls == 6


def test_noise_free_oracle_reads_its_bias(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb()
    # The bias is read against the noise estimate's own scatter (SURE's known weakness when the
    # denoised error is far below the noise), so the noise here is of the bias's size.
    a, b = halves(rng, clean, 0.03)
    for gain in (0.0, 0.5):
        den = OracleDenoiser(clean, gain=gain)
        d = den.denoise(0.5 * (a + b))
        truth = true_error(unit, d, clean)
        s = dn.sure_error(den, a, b, unit=unit, denoised=d, seed=2)
        h = dn.half_buffer_error(den, a, b, unit=unit, denoised=d)
        bias = dn.bias_error(a, b, unit=unit, denoised=d)
        assert h.variance == 0.0
        if gain == 0:
            # Nothing left to see: every estimate is small against the removed noise.
            assert max(s.error, h.error, bias.error) < 0.3 * s.noise
        else:
            assert s.error == pytest.approx(truth, rel=0.15)
            assert bias.error == pytest.approx(truth, rel=0.15)
            assert h.error == pytest.approx(bias.error)


@pytest.mark.parametrize(
    "unit",
    [dn.SpectralUnit(**UNIT_KW), dn.VisibilityUnit(**VIS_KW), PixelUnit()],
    ids=["model3", "visibility", "pixel-rms"],
)
def test_sure_tracks_a_linear_denoiser(rng, unit):
    """Stein's identity is exact for a linear filter: SURE's mean is the true error."""
    clean = clean_rgb()
    den = BlurDenoiser(1.5)
    ratios, var_ratios = [], []
    for trial in range(4):
        a, b = halves(rng, clean, 0.15)
        d = den.denoise(0.5 * (a + b))
        truth = true_error(unit, d, clean)
        s = dn.sure_error(den, a, b, unit=unit, denoised=d, probes=4, seed=trial)
        ratios.append(s.error / truth)
        # The halves' difference sees the noise the filter lets through, f(n), exactly.
        h = dn.half_buffer_error(den, a, b, unit=unit, denoised=d)
        var_ratios.append(h.variance / true_error(unit, d, den.denoise(clean)))
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.15)
    assert np.mean(var_ratios) == pytest.approx(1.0, abs=0.15)


@pytest.mark.parametrize(
    "unit", [dn.SpectralUnit(**UNIT_KW), dn.VisibilityUnit(**VIS_KW)], ids=["model3", "visibility"]
)
def test_sure_by_region_pools_to_the_frame_and_finds_the_bias(rng, unit):
    clean = clean_rgb(64, 64)
    biased = clean.copy()
    biased[:32, :32] *= 1.5  # the denoiser is wrong in one quadrant only
    den = OracleDenoiser(biased)
    a, b = halves(rng, clean, 0.02)
    d = den.denoise(a)
    s = dn.sure_error(den, a, b, unit=unit, denoised=d, tile_px=16, seed=3)
    assert s.tile_errors.shape == (4, 4)
    assert float(np.sqrt(np.mean(s.tile_errors**2))) == pytest.approx(s.error, rel=0.05)
    if isinstance(unit, dn.VisibilityUnit):
        # Daly's CSF is band-pass: a uniform offset shows mostly at its edges, so the quadrant's
        # corner region reads low and its error spreads one region past the quadrant's border.
        assert s.tile_errors[:2, :2].mean() > 3 * s.tile_errors[2:, 2:].max()
        assert s.tile_errors[3, 3] < 0.1 * s.tile_errors[:2, :2].mean()
    else:
        assert s.tile_errors[:2, :2].min() > 3 * s.tile_errors[2:, 2:].max()


def test_unequal_halves_are_weighted_by_their_samples(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb()
    a, b = halves(rng, clean, 0.2, spp_a=1, spp_b=3)
    y = (a + 3 * b) / 4
    truth = true_error(unit, y, clean)
    est = dn.noise_error(a, b, unit=unit, spp_a=1, spp_b=3, reference=y)
    assert est == pytest.approx(truth, rel=0.1)
    # Treating them as equal halves would misjudge it.
    assert dn.noise_error(a, b, unit=unit, reference=y) > 1.1 * truth


def test_estimates_grow_with_the_noise(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb()
    den = BlurDenoiser(1.0)
    got = []
    for sigma in (0.02, 0.08, 0.3):
        a, b = halves(rng, clean, sigma)
        d = den.denoise(0.5 * (a + b))
        got.append(dn.sure_error(den, a, b, unit=unit, denoised=d, seed=0).error)
    assert got[0] < got[1] < got[2]


def test_estimator_input_errors(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb()
    a, b = halves(rng, clean, 0.1)
    den = IdentityDenoiser()
    with pytest.raises(ValueError, match="half_b has shape"):
        dn.bias_error(a, b[:-1], unit=unit, denoised=a)
    with pytest.raises(ValueError, match="spp_a must be a positive sample count"):
        dn.noise_error(a, b, unit=unit, spp_a=0)
    with pytest.raises(ValueError, match="probes must be a positive integer"):
        dn.sure_error(den, a, b, unit=unit, denoised=a, probes=0)
    with pytest.raises(ValueError, match=r"epsilon must be in \(0, 1\]"):
        dn.sure_error(den, a, b, unit=unit, denoised=a, epsilon=2.0)
    with pytest.raises(ValueError, match="NaN or infinite"):
        dn.bias_error(a, b, unit=unit, denoised=np.full_like(a, np.nan))
    with pytest.raises(ValueError, match="no linear CSF-filtered spectrum"):
        dn.SpectralUnit(model="model2", ppd=30.0)
    with pytest.raises(ValueError, match="no perceptual energy"):
        dn.bias_error(a, b, unit=unit, denoised=np.zeros_like(a))


def test_the_package_does_not_import_mitsuba():
    code = "import sys, progressive.denoise; sys.exit(1 if 'mitsuba' in sys.modules else 0)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# -- the OIDN denoiser (real pyoidn) -----------------------------------------------------------

pyoidn = pytest.importorskip("pyoidn", reason="needs pyoidn (pip install pyoidn)")


def test_oidn_denoises_a_noisy_image(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb(64, 64)
    # Noise shared by the channels, as Monte Carlo noise of grey surfaces is.
    grain = rng.standard_normal(clean.shape[:2] + (1,))
    noisy = (clean * (1 + 0.5 * grain)).clip(0).astype(np.float32)
    albedo = np.full_like(clean, 0.7)
    normal = np.zeros_like(clean)
    normal[..., 2] = 1.0
    before = noisy.copy()
    den = dn.OIDNDenoiser()
    for out in (
        den.denoise(noisy),
        den.denoise(noisy, albedo=albedo, normal=normal),
        den.replace(quality="fast").denoise(noisy, albedo=albedo),
    ):
        assert out.shape == noisy.shape and out.dtype == np.float32
        assert true_error(unit, out, clean) < 0.5 * true_error(unit, noisy, clean)
    np.testing.assert_array_equal(noisy, before)


def test_padding_keeps_the_frame_borders(rng):
    """OIDN alters a frame's outermost pixels; the mirror pad keeps them (measured in the
    benchmark on the Cornell box: 0.040 -> 0.011 in the stop's unit)."""
    clean = clean_rgb(48, 64)
    clean[:, :3] = 0.0  # a black frame edge, as the Cornell box's
    border = np.zeros(clean.shape[:2], bool)
    border[:2], border[-2:], border[:, :2], border[:, -2:] = True, True, True, True
    errs = {}
    for pad in (0, 8):
        out = dn.OIDNDenoiser(pad_px=pad).denoise(clean)
        assert out.shape == clean.shape
        errs[pad] = float(np.abs(out - clean)[border].mean())
    assert errs[8] < errs[0]


def test_oidn_records_what_it_did():
    den = dn.get_denoiser("OIDN", quality="fast", num_threads=1)
    assert isinstance(den, dn.Denoiser)
    assert den.name == "oidn" and den.version == pyoidn.version.oidn_version
    assert den.settings() == {
        "quality": "fast",
        "hdr": True,
        "clean_aux": False,
        "num_threads": 1,
        "pad_px": 8,
    }
    # OIDN is not exact on flat images (it wobbles by ~10% per pixel on 8 x 8); the mean holds.
    out = den.denoise(np.ones((32, 32, 3), np.float32))
    assert float(out.mean()) == pytest.approx(1.0, rel=0.05)


def test_oidn_with_sure_on_a_small_image(rng):
    unit = dn.SpectralUnit(**UNIT_KW)
    clean = clean_rgb(32, 32)
    a, b = halves(rng, clean, 0.3)
    den = dn.OIDNDenoiser(quality="fast")
    d = den.denoise(0.5 * (a + b))
    s = dn.sure_error(den, a, b, unit=unit, denoised=d, probes=2, epsilon=0.5)
    assert math.isfinite(s.error) and s.error < s.noise
    assert s.denoise_calls == 2 and s.denoise_s > 0
    assert dict(s.parameters)["epsilon"] == 0.5


def test_oidn_input_errors():
    img = np.ones((8, 8, 3), np.float32)
    den = dn.OIDNDenoiser()
    with pytest.raises(ValueError, match="unknown OIDN quality 'hihg'; did you mean 'high'"):
        dn.OIDNDenoiser(quality="hihg")
    with pytest.raises(ValueError, match="num_threads must be 0"):
        dn.OIDNDenoiser(num_threads=-1)
    with pytest.raises(ValueError, match="pad_px must be 0 or a positive"):
        dn.OIDNDenoiser(pad_px=-2)
    with pytest.raises(ValueError, match="only together with an albedo"):
        den.denoise(img, normal=img)
    with pytest.raises(ValueError, match="albedo has shape"):
        den.denoise(img, albedo=img[:4])
    with pytest.raises(ValueError, match="color must be an H x W x 3"):
        den.denoise(img[..., 0])
    with pytest.raises(ValueError, match="unknown denoiser 'odin'; did you mean 'oidn'"):
        dn.get_denoiser("odin")


def test_missing_pyoidn_is_a_typed_error_naming_the_fix(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)  # import pyoidn now raises ImportError
    with pytest.raises(dn.DenoiserUnavailable, match="pip install pyoidn"):
        dn.OIDNDenoiser()


def test_visibility_unit_anchored_takes_every_difference_at_one_adaptation(rng):
    """Anchored, the difference of two frames is taken at the anchor's adaptation, not the
    first frame's: the same contrast whichever noisy frame comes first."""
    import metric_core

    unit = dn.VisibilityUnit(**VIS_KW)
    clean = clean_rgb()
    a, b = halves(rng, clean, 0.3)
    p_clean, p_a, p_b = unit.prepare(clean), unit.prepare(a), unit.prepare(b)
    anchored = unit.anchored(p_clean)
    # b - a at the clean frame's adaptation is exactly the difference of the two against it.
    want = metric_core.visible_contrast(p_clean, p_b).astype(
        np.float64
    ) - metric_core.visible_contrast(p_clean, p_a)
    np.testing.assert_allclose(anchored.difference_image(p_a, p_b), want, atol=1e-4)
    # Unanchored, the noisy first frame's own adaptation changes the answer.
    assert not np.allclose(unit.difference_image(p_a, p_b), want, atol=1e-3)
    assert unit._anchor is None  # anchoring makes a new unit


def test_judge_floors_sure_by_the_denoised_halves(rng):
    """With the floor, the judged estimate is never below the denoised halves' variance; without
    it, it is SURE's own (two denoiser calls fewer)."""
    unit = dn.VisibilityUnit(**VIS_KW)
    clean = clean_rgb()
    a, b = halves(rng, clean, 0.2)
    judged = {}
    for floor in (True, False):
        j = dn.DenoisedJudge(BlurDenoiser(1.5), unit, threshold=1.0, seed=5, floor=floor)
        _, est = j.judge(a, b, spp_a=1, spp_b=1)
        judged[floor] = (est, j.calls)
    (with_floor, calls_f), (plain, calls_p) = judged[True], judged[False]
    assert with_floor.error >= with_floor.variance > 0
    assert with_floor.error == pytest.approx(max(plain.error, with_floor.variance))
    assert calls_f == calls_p + 2
