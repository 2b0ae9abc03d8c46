"""The paper's metrics: hand calculations of eq. (1)-(4), the paper's properties, and invariances.

The paper's five properties of a metric (Rushmeier et al. 1995, Sect. 2): M(A;A) = 0; symmetry; dissimilar
images far apart; similar images near; similar differences give similar distances.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import metric_core as mc
from metric_core import MODELS

ALL_MODELS = list(MODELS)
SPECTRAL = ["fft", "model1", "model3"]
MEAN_DIVIDING = ["norm", "cube_root", "fft", "model1", "model2"]


# --- hand calculations over the FULL numpy.fft.fft2 spectrum (independent of rfft and weights) --


def _full_grid(shape, fov_deg):
    # The FFT's frequency axis: bin (ky, kx) sits at kx / width_deg, ky / height_deg cycles/deg, ppd = W / fov.
    h, w = shape
    ppd = w / fov_deg
    fy = np.fft.fftfreq(h) * ppd
    fx = np.fft.fftfreq(w) * ppd
    return np.hypot(fy[:, None], fx[None, :]), np.arctan2(fy[:, None], fx[None, :]), ppd


def _ms(f, c):
    # Eq. (1): 2.6 (0.0192 + c f) exp(-(c f)^1.1).
    return 2.6 * (0.0192 + c * f) * np.exp(-((c * f) ** 1.1))


def _eq4(f):
    # Eq. (4) with sqrt(r) = f; 0 at f = 0.
    safe = np.where(f > 0, f, 1.0)
    low = np.where(f > 0, (0.008 / safe**3 + 1) ** -0.2, 0.0)
    return low * 1.42 * f * np.exp(-0.3 * f) * np.sqrt(1 + 0.06 * np.exp(0.3 * f))


def _oblique(f, theta):
    # Mannos-Sakrison (0.114) at f / r_theta, r_theta = 0.11 cos(4 theta) + 0.89 (Daly, ob = 0.78).
    return _ms(f / (0.11 * np.cos(4 * theta) + 0.89), 0.114)


def _spectral_hand(a, b, transform, csf_fn, fov_deg):
    """Eq. (2): M = (1/N) sum_k (|A F_a| - |A F_b|)^2 with the unitary DFT, i.e. the sum over all
    bins of the forward-normalised (1/N) DFT magnitudes (module docstring of metrics.py)."""
    f, _, _ = _full_grid(a.shape, fov_deg)
    weight = csf_fn(f)
    ga = np.abs(np.fft.fft2(transform(a.astype(np.float64)))) / a.size * weight
    gb = np.abs(np.fft.fft2(transform(b.astype(np.float64)))) / a.size * weight
    return float(np.sum((ga - gb) ** 2))


def _cube_root(x):
    return np.cbrt(x / x.mean())  # eq. (1): (L / L_mean)^(1/3)


def _daly_b(x):
    return x / (x + 12.6 * x**0.63)  # Model 3 amplitude nonlinearity, L in cd/m^2


def _model2_hand(a, b, fov_deg, wrap=True):
    """Eq. (3) read as log(g + 1) (the paper prints log g + 1): sum_k ((l_a - l_b)(1 + dp))^2 over the full spectrum,
    l = log(1 + |F| A area), times the bin area 1 / area_deg2; dp wrapped to [-pi, pi)."""
    f, theta, ppd = _full_grid(a.shape, fov_deg)
    area = a.size / ppd**2
    fa = np.fft.fft2(a / a.mean()) / a.size
    fb = np.fft.fft2(b / b.mean()) / b.size
    weight = _oblique(f, theta)
    la = np.log1p(np.abs(fa) * weight * area)
    lb = np.log1p(np.abs(fb) * weight * area)
    dp = np.angle(fa) - np.angle(fb)
    if wrap:
        dp = (dp + np.pi) % (2 * np.pi) - np.pi
        # Self-conjugate bins are real: their difference is 0 or pi (= -pi); count it as |dp|.
        h, w = a.shape
        rows = [0] + ([h // 2] if h % 2 == 0 else [])
        cols = [0] + ([w // 2] if w % 2 == 0 else [])
        dp[np.ix_(rows, cols)] = np.abs(dp[np.ix_(rows, cols)])
    return float(np.sum(((la - lb) * (1 + dp)) ** 2) / area)


# --- registry ----------------------------------------------------------------------------------


def test_seven_models_with_metadata():
    assert ALL_MODELS == ["mse", "norm", "cube_root", "fft", "model1", "model2", "model3"]
    expected = {  # name: (divides_by_mean, spectral, uses_csf, default_csf)
        "mse": (False, False, False, None),
        "norm": (True, False, False, None),
        "cube_root": (True, False, False, None),
        "fft": (True, True, True, None),
        "model1": (True, True, True, "mannos_sakrison_paper"),
        "model2": (True, False, True, "mannos_sakrison_oblique"),
        "model3": (False, True, True, "daly_paper"),
    }
    for name, metric in MODELS.items():
        assert metric.name == name
        assert metric.description and metric.reproduces and metric.input_domain
        assert (
            metric.divides_by_mean,
            metric.spectral,
            metric.uses_csf,
            metric.default_csf,
        ) == expected[name]
        if metric.default_csf is not None:
            assert metric.default_csf in mc.CSFS
    assert "0.144" in MODELS["model1"].description  # the constant as printed in eq. (1)
    assert "cd/m^2" in MODELS["model3"].input_domain


@pytest.mark.parametrize("spelling", ["model1", "MODEL1", "Model1"])
def test_get_model_is_case_insensitive(spelling):
    assert mc.get_model(spelling) is MODELS["model1"]


# --- hand calculations -------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(37, 53), (32, 48)])
def test_model1_matches_equations_1_and_2(shape, rng, make_image):
    a = make_image(rng, shape)
    b = a * rng.uniform(0.7, 1.3, shape).astype(np.float32)
    expected = _spectral_hand(a, b, _cube_root, lambda f: _ms(f, 0.144), 35.0)
    assert mc.distance(a, b, model="model1", fov_deg=35) == pytest.approx(expected, rel=1e-4)
    # Mannos & Sakrison's own 0.114 through the csf override.
    expected = _spectral_hand(a, b, _cube_root, lambda f: _ms(f, 0.114), 35.0)
    got = mc.distance(a, b, model="model1", fov_deg=35, csf="mannos_sakrison_1974")
    assert got == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize("shape", [(37, 53), (32, 48)])
def test_model3_matches_equation_4_and_nonlinearity(shape, rng, make_image):
    a = make_image(rng, shape)
    b = a * rng.uniform(0.7, 1.3, shape).astype(np.float32)
    expected = _spectral_hand(a, b, _daly_b, _eq4, 35.0)
    assert mc.distance(a, b, model="model3", fov_deg=35) == pytest.approx(expected, rel=1e-4)


def test_fft_stage_matches_hand(rng, make_image):
    a = make_image(rng, (37, 53))
    b = a * rng.uniform(0.7, 1.3, a.shape).astype(np.float32)
    expected = _spectral_hand(a, b, _cube_root, lambda f: np.ones_like(f), 35.0)
    assert mc.distance(a, b, model="fft", fov_deg=35) == pytest.approx(expected, rel=1e-4)


def test_pixel_stages_match_hand(rng, make_image):
    # Table 1 rows MSE, NORM, CUBE ROOT: mean squared differences of L, L / L_m, (L / L_m)^(1/3).
    a = make_image(rng, (20, 30)).astype(np.float64)
    b = make_image(rng, (20, 30)).astype(np.float64)
    hand = {
        "mse": np.mean((a - b) ** 2),
        "norm": np.mean((a / a.mean() - b / b.mean()) ** 2),
        "cube_root": np.mean((_cube_root(a) - _cube_root(b)) ** 2),
    }
    for model, expected in hand.items():
        assert mc.distance(a, b, model=model, fov_deg=35) == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("shape", [(37, 53), (32, 48), (33, 48)])
def test_model2_matches_equation_3_including_phase_wrapping(shape, rng, make_image):
    a = make_image(rng, shape, sigma=0.5)
    b = a * rng.uniform(0.8, 1.2, a.shape).astype(np.float32)
    expected = _model2_hand(a, b, 35.0)
    assert mc.distance(a, b, model="model2", fov_deg=35) == pytest.approx(expected, rel=1e-3)
    # A shifted copy: phase differences run over many multiples of 2 pi, so wrapping matters.
    c = np.roll(b, (5, 11), axis=(0, 1))
    expected = _model2_hand(a, c, 35.0)
    got = mc.distance(a, c, model="model2", fov_deg=35)
    assert got == pytest.approx(expected, rel=1e-3)
    assert _model2_hand(a, c, 35.0, wrap=False) > 1.5 * got  # the test can tell


def test_model2_prepared_phase_wrap_formula(rng, make_image):
    # Phases pi - eps and -pi + eps differ by 2 pi - 2 eps, which wraps to -2 eps: close, not far.
    a = mc.prepare(make_image(rng, (16, 21)), model="model2", fov_deg=35)
    eps = 0.05
    ones = np.ones(a.spectrum.shape)
    pa = dataclasses.replace(
        a,
        spectrum=(ones * np.exp(1j * (np.pi - eps))).astype(np.complex64),
        magnitude=np.full(a.magnitude.shape, 0.1, np.float32),
    )
    pb = dataclasses.replace(
        a,
        spectrum=(ones * np.exp(1j * (-np.pi + eps))).astype(np.complex64),
        magnitude=np.zeros(a.magnitude.shape, np.float32),
    )
    # _c_model2's docstring: a kept column and its conjugate give dl^2 ((1+dp)^2 + (1-dp)^2);
    # column 0 (W = 21 odd: no Nyquist column) gives dl^2 (1+dp)^2 per bin, except the two
    # self-conjugate bins (0, 0) and (8, 0), which give dl^2 (1+|dp|)^2. Bin area 1 / area.
    h, kept = a.spectrum.shape
    dp = -2 * eps
    area = 16 * 21 / a.geometry.ppd**2
    expected = (
        0.01
        * (
            h * (kept - 1) * ((1 + dp) ** 2 + (1 - dp) ** 2)
            + (h - 2) * (1 + dp) ** 2
            + 2 * (1 - dp) ** 2
        )
        / area
    )
    assert mc.compare(pa, pb) == pytest.approx(expected, rel=1e-5)
    unwrapped = (
        0.01
        * (
            h * (kept - 1) * ((1 + 2 * np.pi + dp) ** 2 + (1 - 2 * np.pi - dp) ** 2)
            + h * (1 + 2 * np.pi + dp) ** 2
        )
        / area
    )
    assert mc.compare(pa, pb) < unwrapped / 10


def test_model2_uses_log_of_g_plus_one(rng, make_image):
    # Rushmeier et al. 1995: eq. (3) prints (log g + 1); the reading chosen is log(g + 1), g = |F| A area.
    img = make_image(rng, (24, 33))
    p = mc.prepare(img, model="model2", fov_deg=35)
    f, theta = mc.geometry.rfft_frequencies(img.shape, p.geometry.ppd)
    area = img.size / p.geometry.ppd**2
    spectrum = np.fft.rfft2(img / img.astype(np.float64).mean()) / img.size
    expected = np.log1p(np.abs(spectrum) * _oblique(f, theta) * area)
    np.testing.assert_allclose(p.magnitude, expected, rtol=1e-4, atol=1e-6)
    assert np.all(np.isfinite(p.magnitude))


def test_model2_flat_images_are_finite_and_equal():
    # Every bin but DC is 0: log(0 + 1) = 0, no log 0. Mean-normalised, 10 and 20 are the same.
    a = np.full((16, 16), 10.0, np.float32)
    assert mc.distance(a, 2 * a, model="model2", fov_deg=35) == 0.0


def test_model2_is_blind_to_phase_only_differences():
    # Eq. (3) multiplies the phase term by the log-magnitude difference, so a circular shift (a
    # pure phase change) of any image scores 0 for Model 2, like for every magnitude metric.
    x = np.arange(60)
    grating = np.tile(100 + 50 * np.sin(2 * np.pi * x / 12.0), (24, 1)).astype(np.float32)
    whole_period = np.roll(grating, 12, axis=1)
    np.testing.assert_allclose(whole_period, grating, rtol=1e-6)
    half_period = np.roll(grating, 6, axis=1)
    for model in ("model2", "model1", "model3", "fft"):
        assert mc.distance(grating, whole_period, model=model, fov_deg=35) == pytest.approx(
            0.0, abs=1e-12
        )
        assert mc.distance(grating, half_period, model=model, fov_deg=35) == pytest.approx(
            0.0, abs=1e-9
        )
    assert mc.distance(grating, half_period, model="mse", fov_deg=35) > 1000


@pytest.mark.parametrize("lum", [0.0, 1e-3, 0.5, 1.0, 50.0, 1e4])
def test_daly_amplitude_nonlinearity_by_hand(lum):
    # b = L / (L + 12.6 L^0.63), b(0) = 0 (its limit).
    expected = 0.0 if lum == 0 else lum / (lum + 12.6 * lum**0.63)
    got = mc.daly_amplitude_nonlinearity(np.array([lum], np.float32))[0]
    assert got == pytest.approx(expected, rel=1e-5, abs=1e-12)


# --- the paper's properties --------------------------------------------------------------------


@pytest.mark.parametrize("model", ALL_MODELS)
def test_identity(model, hdr_lum):
    assert mc.distance(hdr_lum, hdr_lum, model=model, fov_deg=35) == 0.0
    assert mc.distance(hdr_lum, hdr_lum.copy(), model=model, ppd=20) == 0.0


@pytest.mark.parametrize("model", ALL_MODELS)
def test_symmetry(model, hdr_pair):
    a, b = hdr_pair
    ab = mc.distance(a, b, model=model, fov_deg=35)
    ba = mc.distance(b, a, model=model, fov_deg=35)
    assert ab > 0
    if model == "model2":
        # The self-conjugate bins' (1 + dp)^2 is not symmetric bin by bin; rounding differs.
        assert ba == pytest.approx(ab, rel=1e-5)
    else:
        assert ba == pytest.approx(ab, rel=1e-12)


@pytest.mark.parametrize("model", ALL_MODELS)
def test_grows_with_noise_amplitude(model, rng, scene):
    ref = scene(60, 84)
    noise = rng.uniform(-1.0, 1.0, ref.shape).astype(np.float32)
    amplitudes = [0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8]
    scores = [mc.distance(ref, ref * (1 + k * noise), model=model, fov_deg=35) for k in amplitudes]
    assert np.all(np.diff(scores) > 0), scores


@pytest.mark.parametrize("model", ALL_MODELS)
def test_dissimilar_images_are_farther_than_similar(model, rng, scene):
    # Paper properties 3 and 4: a 2% perturbation is much closer than an unrelated image.
    ref = scene(48, 64)
    similar = ref * (1 + 0.02 * rng.uniform(-1, 1, ref.shape)).astype(np.float32)
    unrelated = (ref.mean() * rng.lognormal(0, 1, ref.shape)).astype(np.float32)
    near = mc.distance(ref, similar, model=model, fov_deg=35)
    far = mc.distance(ref, unrelated, model=model, fov_deg=35)
    assert far > 10 * near


hdr_specs = st.tuples(
    st.integers(8, 40), st.integers(8, 40), st.integers(0, 2**32 - 1), st.floats(0.1, 2.0)
)


def _images_from(spec):
    h, w, seed, sigma = spec
    r = np.random.default_rng(seed)
    return (
        (50 * r.lognormal(0, sigma, (h, w))).astype(np.float32),
        (50 * r.lognormal(0, sigma, (h, w))).astype(np.float32),
    )


@pytest.mark.parametrize("model", ALL_MODELS)
@settings(max_examples=25, deadline=None, derandomize=True)
@given(spec=hdr_specs)
def test_identity_property(model, spec):
    a, _ = _images_from(spec)
    assert mc.distance(a, a, model=model, fov_deg=35) == 0.0


@pytest.mark.parametrize("model", ALL_MODELS)
@settings(max_examples=25, deadline=None, derandomize=True)
@given(spec=hdr_specs)
def test_symmetry_property(model, spec):
    a, b = _images_from(spec)
    ab = mc.distance(a, b, model=model, fov_deg=35)
    ba = mc.distance(b, a, model=model, fov_deg=35)
    assert math.isfinite(ab) and ab >= 0
    assert ba == pytest.approx(ab, rel=1e-5 if model == "model2" else 1e-12, abs=1e-30)


# --- resolution independence -------------------------------------------------------------------


@pytest.mark.parametrize("model", ALL_MODELS)
@pytest.mark.parametrize("low, high", [((128, 128), (256, 256)), ((90, 128), (180, 256))])
@pytest.mark.parametrize("change", ["contrast", "perturbation"])
def test_resolution_independence(model, low, high, change, scene):
    # The same analytic scene (defined in degrees) at two resolutions and the same 35 deg field
    # scores the same (forward-normalised DFT, bins at k / width_deg). Measured agreement is
    # ~1e-5 for every model, Model 2 included, because the scene is smooth and periodic on the
    # frame. Caveat, not tested: content that does not wrap smoothly (sinusoids with partial
    # periods) gives a sharp wrap-around edge at any resolution; the CSF-filtered models then
    # disagree by ~10-20% between 128 and 256 px (Model 2 by ~35%).
    kwargs = {"contrast": 0.33} if change == "contrast" else {"perturbation": 0.05}
    scores = [
        mc.distance(scene(*shape), scene(*shape, **kwargs), model=model, fov_deg=35)
        for shape in (low, high)
    ]
    assert scores[0] > 0
    assert scores[1] == pytest.approx(scores[0], rel=0.05)


# --- prepared transforms -----------------------------------------------------------------------


@pytest.mark.parametrize("model", ALL_MODELS)
def test_prepare_then_compare_equals_distance(model, hdr_pair):
    a, b = hdr_pair
    pa = mc.prepare(a, model=model, fov_deg=35)
    pb = mc.prepare(b, model=model, fov_deg=35)
    assert mc.compare(pa, pb) == mc.distance(a, b, model=model, fov_deg=35)
    assert MODELS[model].compare(pa, pb) == mc.compare(pa, pb)
    assert pa.model == model and pa.shape == a.shape
    assert pa.geometry == mc.ViewingGeometry.resolve(width_px=a.shape[1], fov_deg=35)
    options = dict(pa.options)
    assert options["csf"] == MODELS[model].default_csf
    assert options["adaptation_cd_m2"] == 50.0


@pytest.mark.parametrize("model", ALL_MODELS)
def test_prepared_is_reusable(model, hdr_pair, rng):
    a, b = hdr_pair
    pa = mc.prepare(a, model=model, fov_deg=35)
    first = mc.compare(pa, mc.prepare(b, model=model, fov_deg=35))
    c = b * np.float32(1.1)
    mc.compare(pa, mc.prepare(c, model=model, fov_deg=35))
    assert mc.compare(pa, mc.prepare(b, model=model, fov_deg=35)) == first


@pytest.mark.parametrize("model", ALL_MODELS)
def test_rgb_is_rec709_luminance(model, hdr_rgb):
    test = hdr_rgb * np.float32(1.05)
    test[::3] *= np.float32(0.9)
    y = lambda im: im @ np.array([0.2126, 0.7152, 0.0722], np.float32)  # BT.709 Y row
    assert mc.distance(hdr_rgb, test, model=model, fov_deg=35) == pytest.approx(
        mc.distance(y(hdr_rgb), y(test), model=model, fov_deg=35), rel=1e-5
    )


@pytest.mark.parametrize("model", ALL_MODELS)
def test_non_square_odd_sizes(model, odd_pair):
    a, b = odd_pair
    d = mc.distance(a, b, model=model, fov_deg=35)
    assert math.isfinite(d) and d > 0
    assert mc.distance(a.T.copy(), b.T.copy(), model=model, fov_deg=35 * 37 / 53) > 0
    assert mc.distance(a[:8, :9], b[:8, :9], model=model, ppd=10) > 0  # the minimum size


# --- luminance scale and mean normalisation ----------------------------------------------------


def test_model3_depends_on_luminance_scale_model1_does_not(hdr_pair):
    a, b = hdr_pair
    m3 = [mc.distance(a, b, model="model3", fov_deg=35, luminance_scale=s) for s in (0.01, 1, 100)]
    assert len({round(math.log(x), 2) for x in m3}) == 3  # all different
    for model in MEAN_DIVIDING:
        ref = mc.distance(a, b, model=model, fov_deg=35)
        for s in (0.01, 100):
            assert mc.distance(a, b, model=model, fov_deg=35, luminance_scale=s) == pytest.approx(
                ref, rel=1e-4
            )


def test_mse_scales_with_the_square_of_luminance_scale(hdr_pair):
    a, b = hdr_pair
    assert mc.distance(a, b, model="mse", fov_deg=35, luminance_scale=10) == pytest.approx(
        100 * mc.distance(a, b, model="mse", fov_deg=35), rel=1e-5
    )


@pytest.mark.parametrize("model", MEAN_DIVIDING)
def test_mean_dividing_models_ignore_exposure(model, hdr_lum):
    # Each image is divided by its own mean: a global exposure change is invisible.
    assert mc.distance(hdr_lum, 3 * hdr_lum, model=model, fov_deg=35) == pytest.approx(
        0.0, abs=1e-9
    )


@pytest.mark.parametrize("model", ["mse", "model3"])
def test_absolute_models_see_exposure_and_accept_black(model, hdr_lum):
    assert mc.distance(hdr_lum, 3 * hdr_lum, model=model, fov_deg=35) > 0
    black = np.zeros((16, 16), np.float32)
    assert mc.distance(black, black, model=model, fov_deg=35) == 0.0


def test_adaptation_luminance_matters_only_for_the_daly_csf(hdr_pair):
    a, b = hdr_pair
    kw = dict(model="model3", fov_deg=35)
    assert mc.distance(a, b, adaptation_cd_m2=5, **kw) == mc.distance(
        a, b, adaptation_cd_m2=500, **kw
    )
    d5 = mc.distance(a, b, csf="daly", adaptation_cd_m2=5, **kw)
    d500 = mc.distance(a, b, csf="daly", adaptation_cd_m2=500, **kw)
    assert d5 != pytest.approx(d500, rel=1e-3)


def test_geometry_conventions_agree(hdr_pair):
    # fov 35 on a 72 px wide image is 72 / 35 px/deg.
    a, b = hdr_pair
    assert mc.distance(a, b, model="model1", fov_deg=35) == pytest.approx(
        mc.distance(a, b, model="model1", ppd=72 / 35), rel=1e-6
    )
    assert mc.distance(a, b, model="model1", ppd=67) != pytest.approx(
        mc.distance(a, b, model="model1", ppd=2), rel=0.01
    )


# --- Parseval, difference energy and relative error --------------------------------------------


def test_fft_distance_at_most_cube_root_mse(hdr_pair, odd_pair):
    # | |F_a| - |F_b| | <= |F_a - F_b| bin by bin, and sum |F_a - F_b|^2 is the pixel MSE.
    for a, b in (hdr_pair, odd_pair):
        fft = mc.distance(a, b, model="fft", fov_deg=35)
        cube = mc.distance(a, b, model="cube_root", fov_deg=35)
        assert 0 < fft <= cube * (1 + 1e-6)
        pa = mc.prepare(a, model="fft", fov_deg=35)
        pb = mc.prepare(b, model="fft", fov_deg=35)
        assert mc.difference_energy(pa, pb) == pytest.approx(cube, rel=1e-4)  # Parseval


@pytest.mark.parametrize("model", SPECTRAL)
def test_difference_energy_is_the_filtered_pixel_difference(model, odd_pair):
    # The CSF is linear: sum_k |G_a - G_b|^2 is the mean square of the CSF-filtered difference
    # of the transformed images. Hand: full fft2 of the difference, weighted, Parseval.
    a, b = odd_pair
    transform = _daly_b if model == "model3" else _cube_root
    csf_fn = {"fft": np.ones_like, "model1": lambda f: _ms(f, 0.144), "model3": _eq4}[model]
    f, _, _ = _full_grid(a.shape, 35.0)
    diff = np.fft.fft2(transform(a.astype(np.float64)) - transform(b.astype(np.float64)))
    expected = float(np.sum(np.abs(diff / a.size * csf_fn(f)) ** 2))
    pa = mc.prepare(a, model=model, fov_deg=35)
    pb = mc.prepare(b, model=model, fov_deg=35)
    assert mc.difference_energy(pa, pb) == pytest.approx(expected, rel=1e-4)
    assert mc.difference_energy(pa, pb) >= mc.compare(pa, pb) * (1 - 1e-6)


@pytest.mark.parametrize("model", ["mse", "norm", "cube_root"])
def test_difference_energy_of_pixel_stages_is_their_distance(model, hdr_pair):
    a, b = hdr_pair
    pa, pb = (mc.prepare(x, model=model, fov_deg=35) for x in (a, b))
    assert mc.difference_energy(pa, pb) == mc.compare(pa, pb)


@pytest.mark.parametrize("model", ["mse", "norm", "cube_root", "fft", "model1", "model3"])
def test_relative_error(model, hdr_pair):
    a, b = hdr_pair
    pa, pb = (mc.prepare(x, model=model, fov_deg=35) for x in (a, b))
    assert mc.relative_error(pa, pa) == 0.0
    rel = mc.relative_error(pb, pa)
    assert rel == pytest.approx(math.sqrt(mc.difference_energy(pb, pa) / pb.energy))
    assert mc.relative_error(pb, pa, estimator="magnitude") == pytest.approx(
        math.sqrt(mc.compare(pb, pa) / pb.energy)
    )
    assert 0 < rel < 1  # a +-20% perturbation is a fraction of the signal


@pytest.mark.parametrize("model", SPECTRAL)
def test_energy_is_the_sum_of_squared_filtered_magnitudes(model, hdr_lum):
    p = mc.prepare(hdr_lum, model=model, fov_deg=35)
    black = dataclasses.replace(
        p, spectrum=np.zeros_like(p.spectrum), magnitude=np.zeros_like(p.magnitude)
    )
    assert p.energy == pytest.approx(mc.compare(p, black), rel=1e-5)
    assert p.energy == pytest.approx(mc.difference_energy(p, black), rel=1e-5)


def test_relative_error_is_resolution_independent(scene):
    values = []
    for shape in ((64, 96), (128, 192)):
        ref, test = scene(*shape), scene(*shape, perturbation=0.05)
        pa, pb = (mc.prepare(x, model="model1", fov_deg=35) for x in (ref, test))
        values.append(mc.relative_error(pb, pa))
    assert values[1] == pytest.approx(values[0], rel=0.01)
