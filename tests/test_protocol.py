"""The paper's test protocol (Sect. 3): random and flat images, and the distance ratios."""

from __future__ import annotations

import numpy as np
import pytest

import metric_core as mc
from metric_core.protocol import RATIO_IMAGES

ALL_MODELS = list(mc.MODELS)


# --- random image ------------------------------------------------------------------------------


def test_random_image_matches_mean_and_std(rng, make_image):
    measured = make_image(rng, (128, 128), sigma=0.6)
    out = mc.random_image(measured, seed=1)
    n = measured.size
    mean, std = float(measured.mean()), float(measured.std())
    assert out.shape == measured.shape and out.dtype == np.float32
    # Sampling error of a mean: std / sqrt(n); allow 4 standard errors.
    assert abs(float(out.mean()) - mean) < 4 * std / np.sqrt(n)
    # Of a standard deviation (gamma, skewed: allow 5%, ~7 standard errors here).
    assert float(out.std()) == pytest.approx(std, rel=0.05)
    assert out.min() >= 0


def test_random_image_is_spatially_uncorrelated(rng, scene):
    measured = scene(96, 128)  # strongly correlated
    out = mc.random_image(measured, seed=2).astype(np.float64)
    d = out - out.mean()
    corr = float(np.mean(d[:, 1:] * d[:, :-1]) / np.mean(d * d))
    assert abs(corr) < 0.05


def test_random_image_is_seeded(hdr_lum):
    a = mc.random_image(hdr_lum, seed=5)
    np.testing.assert_array_equal(a, mc.random_image(hdr_lum, seed=5))
    assert not np.array_equal(a, mc.random_image(hdr_lum, seed=6))


def test_random_image_per_channel(rng):
    rgb = np.stack(
        [np.full((64, 64), 1.0), rng.uniform(0, 10, (64, 64)), rng.uniform(0, 0.2, (64, 64))],
        axis=2,
    ).astype(np.float32)
    out = mc.random_image(rgb, seed=3)
    assert out.shape == rgb.shape
    np.testing.assert_array_equal(out[..., 0], 1.0)  # constant channel: std 0 -> constant
    for c in (1, 2):
        assert float(out[..., c].mean()) == pytest.approx(float(rgb[..., c].mean()), rel=0.03)
        assert float(out[..., c].std()) == pytest.approx(float(rgb[..., c].std()), rel=0.05)
    assert out.min() >= 0


def test_random_image_of_a_black_image_is_black():
    np.testing.assert_array_equal(mc.random_image(np.zeros((8, 8), np.float32), seed=0), 0.0)


def test_random_image_errors():
    bad = np.ones((8, 8))
    bad[5, 6] = -1.0
    with pytest.raises(
        ValueError,
        match=r"^measured has 1 negative values \(first at row 5, "
        r"column 6, value -1\)",
    ):
        mc.random_image(bad, seed=0)
    with pytest.raises(ValueError, match=r"^measured is 4x4 pixels"):
        mc.random_image(np.ones((4, 4)), seed=0)


# --- flat image --------------------------------------------------------------------------------


def test_flat_image_is_albedo_times_ambient(rng):
    albedo = rng.uniform(0.05, 0.9, (16, 24, 3)).astype(np.float32)
    flat = mc.flat_image(albedo, ambient=40.0)
    assert flat.dtype == np.float32
    np.testing.assert_allclose(flat, albedo * 40.0, rtol=1e-6)


def test_flat_image_errors():
    with pytest.raises(ValueError, match=r"^ambient must be a positive finite number, got 0$"):
        mc.flat_image(np.ones((8, 8)), ambient=0)
    with pytest.raises(TypeError, match=r"^ambient must be a number, got 'bright'$"):
        mc.flat_image(np.ones((8, 8)), ambient="bright")
    bad = np.ones((8, 8))
    bad[2, 3] = np.nan
    with pytest.raises(
        ValueError,
        match=r"^albedo has 1 NaN/Inf values \(first at row 2, column "
        r"3\)",
    ):
        mc.flat_image(bad, ambient=1.0)


# --- ratios ------------------------------------------------------------------------------------


@pytest.fixture
def toy_images(rng, scene):
    """A toy protocol set around a smooth 'measured' scene, 48 x 64, cd/m^2."""
    measured = scene(48, 64)
    noise = rng.uniform(-1, 1, measured.shape).astype(np.float32)
    albedo = np.where(np.arange(64)[None, :] < 32, 0.3, 0.7) * np.ones((48, 1))
    return {
        "measured": measured,
        "simulated": measured * (1 + 0.02 * noise),
        "random": mc.random_image(measured, seed=11),
        "flat": mc.flat_image(albedo, ambient=float(measured.mean()) / 0.5),
        "warped": np.roll(measured, 3, axis=1) * (1 + 0.02 * noise),
        "bad": measured * (1 + 0.1 * noise),
        "very_bad": measured * (1 + 0.4 * noise),
    }


@pytest.mark.parametrize("model", ALL_MODELS)
def test_ratios_of_a_toy_set(model, toy_images):
    result = mc.ratios(toy_images, model=model, fov_deg=35)
    assert set(result) == {"R/S", "F/S", "W/S", "VB/S", "B/S"}
    assert result["R/S"] > 1
    assert result["F/S"] > 1
    assert result["VB/S"] > result["B/S"] > 1
    # Each ratio is M(measured; X) / M(measured; simulated).
    s = mc.distance(toy_images["measured"], toy_images["simulated"], model=model, fov_deg=35)
    for ratio, name in RATIO_IMAGES.items():
        expected = (
            mc.distance(toy_images["measured"], toy_images[name], model=model, fov_deg=35) / s
        )
        assert result[ratio] == pytest.approx(expected, rel=1e-12)


def test_ratios_only_for_given_images(toy_images):
    subset = {k: toy_images[k] for k in ("measured", "simulated", "random", "flat")}
    result = mc.ratios(subset, model="model1", fov_deg=35)
    assert set(result) == {"R/S", "F/S"}
    assert (
        mc.ratios({k: toy_images[k] for k in ("measured", "simulated")}, model="model1", fov_deg=35)
        == {}
    )


def test_ratios_pass_metric_options(toy_images):
    subset = {k: toy_images[k] for k in ("measured", "simulated", "random")}
    a = mc.ratios(subset, model="model3", fov_deg=35)
    b = mc.ratios(subset, model="model3", fov_deg=35, luminance_scale=0.01)
    assert a["R/S"] != pytest.approx(b["R/S"], rel=1e-3)  # Model 3 sees absolute luminance


def test_ratios_need_measured_and_simulated(toy_images):
    with pytest.raises(
        ValueError,
        match=r"^ratios need the images \['simulated'\]: pass them in "
        r"the mapping$",
    ):
        mc.ratios({"measured": toy_images["measured"]}, model="model1", fov_deg=35)
    with pytest.raises(ValueError, match=r"^ratios need the images \['measured', 'simulated'\]"):
        mc.ratios({}, model="model1", fov_deg=35)


def test_ratios_unknown_image_names(toy_images):
    images = {
        "measured": toy_images["measured"],
        "simulated": toy_images["simulated"],
        "warp": toy_images["warped"],
        "noisy": toy_images["bad"],
    }
    with pytest.raises(
        ValueError,
        match=r"^unknown image names \['noisy', 'warp'\] \(valid: "
        r"measured, simulated, random, flat, warped, very_bad, bad\)$",
    ):
        mc.ratios(images, model="model1", fov_deg=35)


def test_ratios_simulation_equal_to_measured(toy_images):
    images = {"measured": toy_images["measured"], "simulated": toy_images["measured"].copy()}
    with pytest.raises(
        ValueError,
        match=r"^the simulation equals the measured image under this "
        r"model, so every ratio divides by zero: pass a simulation that "
        r"differs from it$",
    ):
        mc.ratios(images, model="model1", fov_deg=35)


def test_ratios_propagate_metric_errors(toy_images):
    with pytest.raises(ValueError, match=r"^unknown model 'model4'; did you mean"):
        mc.ratios(toy_images, model="model4", fov_deg=35)
    with pytest.raises(ValueError, match=r"give exactly one of fov_deg"):
        mc.ratios(toy_images, model="model1")
