"""metric_core's ``boundary=`` option: the paper's periodic FFT (default), mirror, window.

Properties (identity, symmetry, Parseval, resolution invariance on content that does not wrap),
the default left bit-for-bit as it was, and every error message.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import metric_core as mc
from metric_core.metrics import mirror_extend, tukey_window

ALL_MODELS = list(mc.MODELS)
SPECTRAL = ["fft", "model1", "model2", "model3"]
NON_PERIODIC = ["mirror", "window"]


def open_scene(
    height: int,
    width: int,
    *,
    fov_deg: float = 35.0,
    contrast: float = 0.3,
    perturbation: float = 0.0,
) -> np.ndarray:
    """An analytic scene in cd/m^2 whose left and right (top and bottom) edges differ.

    Sinusoids with partial periods across the frame and a horizontal ramp, so the frame's
    periodic extension jumps at the wrap (unlike conftest's ``smooth_scene``), plus a Gaussian
    blob inside the frame. Defined in degrees: the same content at any resolution.
    """
    width_deg, height_deg = fov_deg, fov_deg * height / width
    y = (np.arange(height) + 0.5) / height * height_deg
    x = (np.arange(width) + 0.5) / width * width_deg
    yy, xx = np.meshgrid(y, x, indexing="ij")
    lum = 100.0 * (
        1.0
        + contrast
        * np.sin(2 * np.pi * 2.3 * xx / width_deg + 0.4)
        * np.cos(2 * np.pi * 1.7 * yy / height_deg)
        + 0.4 * xx / width_deg
    )
    lum += 80.0 * np.exp(
        -((xx - 0.4 * width_deg) ** 2 + (yy - 0.6 * height_deg) ** 2) / (2 * 3.0**2)
    )
    lum *= 1.0 + perturbation * np.sin(
        2 * np.pi * (0.7 * xx / width_deg + 1.3 * yy / height_deg) + 1.0
    )
    return lum.astype(np.float32)


# --- the default is the paper's, unchanged -------------------------------------------------------


@pytest.mark.parametrize("model", ALL_MODELS)
def test_default_is_periodic_bit_for_bit(model, hdr_pair):
    a, b = hdr_pair
    default = mc.distance(a, b, model=model, fov_deg=35)
    assert mc.distance(a, b, model=model, fov_deg=35, boundary="periodic") == default
    assert mc.distance(a, b, model=model, fov_deg=35, boundary="PERIODIC") == default
    assert dict(mc.prepare(a, model=model, fov_deg=35).options)["boundary"] == "periodic"


@pytest.mark.parametrize("model", ["mse", "norm", "cube_root"])
@pytest.mark.parametrize("boundary", NON_PERIODIC)
def test_pixel_stages_ignore_the_boundary(model, boundary, hdr_pair):
    a, b = hdr_pair
    assert mc.distance(a, b, model=model, fov_deg=35, boundary=boundary) == mc.distance(
        a, b, model=model, fov_deg=35
    )


# --- properties ----------------------------------------------------------------------------------


@pytest.mark.parametrize("model", SPECTRAL)
@pytest.mark.parametrize("boundary", NON_PERIODIC)
def test_identity_and_symmetry(model, boundary, hdr_pair, odd_pair):
    for a, b in (hdr_pair, odd_pair):
        assert mc.distance(a, a, model=model, fov_deg=35, boundary=boundary) == 0.0
        ab = mc.distance(a, b, model=model, fov_deg=35, boundary=boundary)
        ba = mc.distance(b, a, model=model, fov_deg=35, boundary=boundary)
        assert math.isfinite(ab) and ab > 0
        assert ba == pytest.approx(ab, rel=1e-5 if model == "model2" else 1e-12)


@pytest.mark.parametrize("boundary", ["periodic", *NON_PERIODIC])
def test_mirror_keeps_parseval(boundary, hdr_pair):
    # Without a CSF ("fft"), the energy of the complex spectral difference is the mean square of
    # the transformed difference (Parseval, forward-normalised DFT): mirroring copies the frame
    # four times, so the mean square, and the energy, stay the frame's own.
    a, b = hdr_pair
    pa = mc.prepare(a, model="fft", fov_deg=35, boundary=boundary)
    pb = mc.prepare(b, model="fft", fov_deg=35, boundary=boundary)
    if boundary == "window":
        d = (tukey_window(pa.transformed) - tukey_window(pb.transformed)).astype(np.float64)
    else:
        d = (pa.transformed - pb.transformed).astype(np.float64)
    assert mc.difference_energy(pa, pb) == pytest.approx(np.mean(d * d), rel=1e-5)
    factor = 2 if boundary == "mirror" else 1
    assert pa.spectrum_shape == (factor * a.shape[0], factor * a.shape[1])


@pytest.mark.parametrize("model", ["model1", "model2", "model3"])
@pytest.mark.parametrize("change", [{"contrast": 0.36}, {"perturbation": 0.05}])
def test_resolution_change_of_open_content_improves(model, change):
    # The same content at 128 x 90 and 256 x 180 over 35 deg. The periodic FFT sees the jump at
    # the wrap, whose spectrum changes with the resolution: measured 7-26% apart. Mirror and
    # window remove the jump: measured < 1.5% apart.
    def gap(boundary):
        d = [
            mc.distance(
                open_scene(h, w),
                open_scene(h, w, **change),
                model=model,
                fov_deg=35,
                boundary=boundary,
            )
            for h, w in ((90, 128), (180, 256))
        ]
        assert d[0] > 0 and d[1] > 0
        return abs(math.log(d[0] / d[1]))

    periodic = gap("periodic")
    assert periodic > 0.05
    for boundary in NON_PERIODIC:
        assert gap(boundary) < 0.025
        assert gap(boundary) < periodic / 4


def test_periodic_content_scores_alike_under_every_boundary(scene):
    # conftest's scene wraps smoothly (whole periods): there is no jump for mirror or window to
    # remove, so every boundary is resolution-independent on it.
    for boundary in ("periodic", *NON_PERIODIC):
        d = [
            mc.distance(
                scene(h, w),
                scene(h, w, contrast=0.33),
                model="model1",
                fov_deg=35,
                boundary=boundary,
            )
            for h, w in ((90, 128), (180, 256))
        ]
        assert d[1] == pytest.approx(d[0], rel=0.02)


def test_extensions_by_hand():
    x = np.arange(6, dtype=np.float32).reshape(2, 3)
    m = mirror_extend(x)
    assert m.shape == (4, 6)
    np.testing.assert_array_equal(m[0], [0, 1, 2, 2, 1, 0])
    np.testing.assert_array_equal(m[:, 0], [0, 3, 3, 0])
    flat = np.full((9, 12), 7.0, dtype=np.float32)
    np.testing.assert_array_equal(tukey_window(flat), flat)  # nothing to fade
    rng = np.random.default_rng(3)
    v = rng.uniform(0.5, 1.5, size=(64, 80)).astype(np.float32)
    w = tukey_window(v)
    assert w.mean() == pytest.approx(v.mean(), rel=1e-5)
    # The border is one constant all round: the periodic extension has no jump.
    border = np.concatenate([w[0], w[-1], w[:, 0], w[:, -1]])
    assert np.ptp(border) < 1e-6


def test_mirror_with_relative_error_and_maps(hdr_pair):
    a, b = hdr_pair
    pa = mc.prepare(a, model="model3", fov_deg=35, boundary="mirror")
    pb = mc.prepare(b, model="model3", fov_deg=35, boundary="mirror")
    # The mirror map is the same whichever boundary prepared the images: it filters the
    # transformed difference itself.
    np.testing.assert_array_equal(
        mc.error_map_prepared(pa, pb),
        mc.error_map_prepared(
            mc.prepare(a, model="model3", fov_deg=35), mc.prepare(b, model="model3", fov_deg=35)
        ),
    )
    # And its mean is the mirror-boundary difference energy (Parseval on the 2H x 2W frame,
    # whose four quarters have equal energy only up to the filter's spill across the seams).
    assert mc.error_map_prepared(pa, pb).mean() == pytest.approx(
        mc.difference_energy(pa, pb), rel=0.1
    )
    assert 0 < mc.relative_error(pa, pb) < 1


# --- errors --------------------------------------------------------------------------------------


def test_unknown_boundary_lists_the_valid_ones(hdr_pair):
    a, b = hdr_pair
    with pytest.raises(
        ValueError,
        match=r"^unknown boundary 'mirorr'; did you mean 'mirror'\? "
        r"\(valid: periodic, mirror, window\)$",
    ):
        mc.distance(a, b, model="model1", fov_deg=35, boundary="mirorr")
    with pytest.raises(TypeError, match=r"^boundary must be a name \(str\), got int$"):
        mc.prepare(a, model="model1", fov_deg=35, boundary=2)


def test_images_prepared_with_different_boundaries_are_refused(hdr_pair):
    a, b = hdr_pair
    pa = mc.prepare(a, model="model1", fov_deg=35)
    pb = mc.prepare(b, model="model1", fov_deg=35, boundary="mirror")
    with pytest.raises(
        ValueError,
        match=r"^prepared images use different boundaries "
        r"\('periodic' and 'mirror'\): prepare both with the "
        r"same boundary$",
    ):
        mc.compare(pa, pb)


def test_periodic_map_of_mirror_prepared_images_is_refused(hdr_pair):
    a, b = hdr_pair
    pa = mc.prepare(a, model="model1", fov_deg=35, boundary="window")
    pb = mc.prepare(b, model="model1", fov_deg=35, boundary="window")
    with pytest.raises(
        ValueError,
        match=r"^a periodic map needs images prepared with "
        r"boundary='periodic', not 'window'",
    ):
        mc.error_map_prepared(pa, pb, boundary="periodic")
