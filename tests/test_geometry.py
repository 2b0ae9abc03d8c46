"""Viewing geometry and the frequency axis of the rfft grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.fft

from metric_core.geometry import ViewingGeometry, half_spectrum_weights, rfft_frequencies

# --- ViewingGeometry ---------------------------------------------------------------------------


def test_fov_gives_width_over_fov():
    # Paper Sect. 1.1: 512 x 360 pixels at a 35 deg horizontal field of view, 1 px = 0.068 deg.
    g = ViewingGeometry.resolve(width_px=512, fov_deg=35)
    assert g.ppd == pytest.approx(512 / 35)
    assert 1 / g.ppd == pytest.approx(0.068, abs=5e-4)
    assert g.convention == "fov"
    assert g.fov_deg == 35.0
    height_deg, width_deg = g.image_size_deg((360, 512))
    assert width_deg == pytest.approx(35.0)
    assert height_deg == pytest.approx(35.0 * 360 / 512)  # square pixels


def test_ppd_is_taken_as_given():
    g = ViewingGeometry.resolve(width_px=1920, ppd=67)
    assert g.ppd == 67.0
    assert g.convention == "ppd"
    assert g.fov_deg is None
    assert g.image_size_deg((1080, 1920)) == pytest.approx((1080 / 67, 1920 / 67))
    assert g.as_dict() == {"ppd": 67.0, "convention": "ppd", "fov_deg": None}


def test_same_fov_different_widths_are_different_geometries():
    a = ViewingGeometry.resolve(width_px=128, fov_deg=35)
    b = ViewingGeometry.resolve(width_px=256, fov_deg=35)
    assert b.ppd == pytest.approx(2 * a.ppd)
    assert a != b
    assert a == ViewingGeometry.resolve(width_px=128, fov_deg=35.0)


def test_exactly_one_convention_both():
    with pytest.raises(ValueError, match=r"give exactly one of fov_deg .* and ppd .*, not both$"):
        ViewingGeometry.resolve(width_px=64, fov_deg=35, ppd=10)


def test_exactly_one_convention_neither():
    with pytest.raises(
        ValueError, match=r"give exactly one of fov_deg \(life-size viewing"
    ) as info:
        ViewingGeometry.resolve(width_px=64)
    assert "not both" not in str(info.value)


@pytest.mark.parametrize("fov", [0, -5, float("nan"), float("inf")])
def test_fov_must_be_positive_finite(fov):
    with pytest.raises(ValueError, match=r"fov_deg must be a positive finite number, got"):
        ViewingGeometry.resolve(width_px=64, fov_deg=fov)


@pytest.mark.parametrize("fov", [360, 720.0])
def test_fov_must_be_below_360(fov):
    with pytest.raises(ValueError, match=r"fov_deg must be below 360 degrees, got"):
        ViewingGeometry.resolve(width_px=64, fov_deg=fov)


def test_ppd_must_be_a_positive_number():
    with pytest.raises(ValueError, match=r"ppd must be a positive finite number, got 0"):
        ViewingGeometry.resolve(width_px=64, ppd=0)
    with pytest.raises(TypeError, match=r"ppd must be a number, got 'many'"):
        ViewingGeometry.resolve(width_px=64, ppd="many")


# --- rfft_frequencies --------------------------------------------------------------------------


def test_rfft_frequencies_layout():
    h, w, ppd = 90, 151, 151 / 35
    radial, angle = rfft_frequencies((h, w), ppd)
    assert radial.shape == angle.shape == (h, w // 2 + 1)
    assert radial.dtype == angle.dtype == np.float64
    assert not radial.flags.writeable and not angle.flags.writeable
    # The FFT's frequency axis: bin (ky, kx) has kx / width_deg horizontally and ky / height_deg vertically.
    width_deg, height_deg = w / ppd, h / ppd
    assert radial[0, 0] == 0.0
    assert radial[0, 1] == pytest.approx(1 / width_deg)
    assert radial[1, 0] == pytest.approx(1 / height_deg)
    assert radial[3, 4] == pytest.approx(math.hypot(4 / width_deg, 3 / height_deg))
    assert radial[h - 3, 4] == pytest.approx(radial[3, 4])  # negative ky
    assert radial[0, w // 2] == pytest.approx((w // 2) / width_deg)
    assert angle[0, 5] == 0.0
    assert angle[5, 0] == pytest.approx(np.pi / 2)
    assert angle[h - 5, 0] == pytest.approx(-np.pi / 2)


def _grating(h, w, ppd, fx_cpd, fy_cpd):
    # A sine grating of (fx, fy) cycles/degree, sampled at pixel centres (degrees = px / ppd).
    y = (np.arange(h) + 0.5) / ppd
    x = (np.arange(w) + 0.5) / ppd
    yy, xx = np.meshgrid(y, x, indexing="ij")
    return 1.0 + 0.5 * np.sin(2 * np.pi * (fx_cpd * xx + fy_cpd * yy))


@pytest.mark.parametrize("shape", [(90, 151), (151, 90), (64, 97)])
@pytest.mark.parametrize("fx, fy", [(2.0, 0.0), (0.0, 2.0), (1.0, 1.5), (0.6, -1.1)])
def test_grating_peaks_at_its_frequency(shape, fx, fy):
    # Non-square, odd-sized frames, gratings along x, along y and oblique. 6 px/deg puts the
    # Nyquist frequency at 3 cycles/deg, above every grating here (no aliasing).
    h, w = shape
    ppd = ViewingGeometry.resolve(width_px=w, fov_deg=w / 6.0).ppd
    spectrum = np.abs(scipy.fft.rfft2(_grating(h, w, ppd, fx, fy)))
    spectrum[0, 0] = 0.0  # the mean
    ky, kx = np.unravel_index(np.argmax(spectrum), spectrum.shape)
    radial, angle = rfft_frequencies((h, w), ppd)
    # The nearest bin is at most half a bin spacing away along each axis.
    width_deg, height_deg = w / ppd, h / ppd
    tolerance = math.hypot(0.5 / width_deg, 0.5 / height_deg)
    expected = math.hypot(fx, fy)
    assert abs(radial[ky, kx] - expected) <= tolerance + 1e-12
    # Orientation: the rfft keeps kx >= 0, so the vector is (fx, fy) or its negative.
    sx, sy = (fx, fy) if fx > 0 or (fx == 0 and fy > 0) else (-fx, -fy)
    if fx == 0:  # column 0 holds both +fy and -fy; either is the grating
        assert abs(abs(angle[ky, kx]) - np.pi / 2) < 1e-12
    else:
        assert angle[ky, kx] == pytest.approx(
            math.atan2(sy, sx), abs=math.atan(tolerance / expected) * 2
        )


def test_grating_with_whole_cycles_hits_the_bin_exactly():
    # 70 cycles across 151 px at 35 deg: exactly 2 cycles/deg, in bin (0, 70).
    h, w = 90, 151
    ppd = w / 35.0
    spectrum = np.abs(scipy.fft.rfft2(_grating(h, w, ppd, 2.0, 0.0)))
    spectrum[0, 0] = 0.0
    ky, kx = np.unravel_index(np.argmax(spectrum), spectrum.shape)
    assert (ky, kx) == (0, 70)
    assert rfft_frequencies((h, w), ppd)[0][ky, kx] == pytest.approx(2.0)


# --- half_spectrum_weights ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "width, expected",
    [
        (8, [1, 2, 2, 2, 1]),
        (9, [1, 2, 2, 2, 2]),
        (1, [1]),
        (2, [1, 1]),
    ],
)
def test_half_spectrum_weights_values(width, expected):
    weights = half_spectrum_weights(width)
    np.testing.assert_array_equal(weights, expected)
    assert not weights.flags.writeable


@pytest.mark.parametrize("shape", [(16, 8), (17, 9), (90, 151), (33, 64), (8, 9)])
def test_half_spectrum_weights_parseval(shape, rng):
    # sum over the full fft2 spectrum of |F|^2 == sum over rfft2 bins of weight * |F|^2, and by
    # Parseval == N * sum(x^2) for the unnormalised transform.
    x = rng.standard_normal(shape)
    full = np.sum(np.abs(np.fft.fft2(x)) ** 2)
    half = np.sum(half_spectrum_weights(shape[1]) * np.abs(np.fft.rfft2(x)) ** 2)
    assert half == pytest.approx(full, rel=1e-10)
    assert full == pytest.approx(x.size * np.sum(x**2), rel=1e-10)
