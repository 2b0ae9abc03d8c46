"""metric_core.cvvdp, our JOD model: values by hand, known answers, input checks, and agreement
with ColorVideoVDP 0.5.7 itself where it is installed (skipped otherwise: CI does not install
PyTorch)."""

from __future__ import annotations

import hashlib
import math
from importlib import resources

import numpy as np
import pytest

import metric_core as mc
from metric_core.cvvdp import (
    JodModel,
    Parameters,
    PreparedReference,
    csf,
    default_parameters,
    jod_from_q,
    masking,
    pooling,
    pyramid,
    q_from_jod,
)
from metric_core.cvvdp.colour import RGB709_TO_DKL

K0, K1, K2 = 0.05, 0.25, 0.4  # Burt & Adelson's kernel at a = 0.4: (K0, K1, K2, K1, K0)


def smooth(rng, shape, sigma=2.0):
    import scipy.ndimage

    return scipy.ndimage.gaussian_filter(rng.random(shape), (sigma, sigma, 0)).astype(np.float32)


# --- the data ---------------------------------------------------------------------------------


def test_shipped_data_is_cvvdp_057_byte_for_byte():
    # The checksums of cvvdp 0.5.7's pycvvdp/vvdp_data files (data/README.md).
    expected = {
        "cvvdp_parameters.json": "ef4dedb44f11f33f509ea3d6d204bb23b03917259b8efbc077009ce53211762b",
        "csf_lut_weber_fixed_size.json": "df39c869c0c53a9a2cb757811ecaf4ce0d44b4151f5ff9590f5bfe1ede940c18",
    }
    data = resources.files("metric_core.cvvdp").joinpath("data")
    for name, digest in expected.items():
        assert hashlib.sha256(data.joinpath(name).read_bytes()).hexdigest() == digest
    assert "MIT License" in data.joinpath("LICENSE-cvvdp").read_text()
    p = default_parameters()
    assert (p.version, p.model_name) == ("0.5.7", "cvvdp_mult_mutual")
    assert p.label == "cvvdp_mult_mutual (cvvdp 0.5.7)"


def test_another_masking_model_is_refused():
    from metric_core.cvvdp.parameters import parameters_from_dict, read_data

    raw = read_data("cvvdp_parameters.json")
    with pytest.raises(ValueError, match="implements only masking_model 'mult-mutual'"):
        parameters_from_dict({**raw, "masking_model": "add-transducer"})


def test_dkl_of_equal_energy_white_is_achromatic_luminance():
    # RGB (1, 1, 1) is D65 at Y = 1: XYZ = (0.9505, 1, 1.0890). By hand with CIE 2006 LMS,
    # L = 0.1876 X + 0.5852 Y - 0.0264 Z = 0.7348 and M = -0.1334 X + 0.4055 Y + 0.0345 Z =
    # 0.3163, so the achromatic channel is L + M = 1.051 and red-green L - 2.311 M ~ 0.004.
    dkl = RGB709_TO_DKL @ np.ones(3)
    assert dkl[0] == pytest.approx(1.0510, abs=2e-4)
    assert dkl[1] == pytest.approx(0.0038, abs=2e-4)


# --- the pyramid, by hand -------------------------------------------------------------------------


def test_reduce_of_a_ramp_by_hand():
    # x[i, j] = i on 8 x 8. Rows mirror at the ends: x[-1] = x[0], x[-2] = x[1].
    x = np.tile(np.arange(8, dtype=np.float32)[:, None], (1, 8))[None]
    y = pyramid.reduce(x)[0]
    assert y.shape == (4, 4)
    first = K0 * 1 + K1 * 0 + K2 * 0 + K1 * 1 + K0 * 2  # taps x[-2..2] = 1, 0, 0, 1, 2
    mid = K0 * 0 + K1 * 1 + K2 * 2 + K1 * 3 + K0 * 4  # row 1 of the next level: x[0..4]
    last = K0 * 4 + K1 * 5 + K2 * 6 + K1 * 7 + K0 * 7  # x[4..7], then x[8] = x[7]
    assert y[:, 0] == pytest.approx([first, mid, 4.0, last], abs=1e-6)
    assert first == pytest.approx(0.4) and last == pytest.approx(5.95)


def test_expand_of_a_constant_is_the_constant_and_of_a_ramp_by_hand():
    c = np.full((1, 3, 4), 2.5, dtype=np.float32)
    assert np.allclose(pyramid.expand(c, (6, 8)), 2.5)  # 2 (K0 + K2 + K0) = 2 (K1 + K1) = 1
    # 1-D along rows: coarse 0, 1, 2 -> fine 5 samples; x[-1] = x[0], x[3] = x[2].
    x = np.tile(np.arange(3, dtype=np.float32)[:, None], (1, 4))[None]
    y = pyramid.expand(x, (5, 4))[0, :, 0]
    even = [
        2 * (K0 * 0 + K2 * 0 + K0 * 1),
        2 * (K0 * 0 + K2 * 1 + K0 * 2),
        2 * (K0 * 1 + K2 * 2 + K0 * 2),
    ]
    odd = [2 * (K1 * 0 + K1 * 1), 2 * (K1 * 1 + K1 * 2)]
    assert y == pytest.approx([even[0], odd[0], even[1], odd[1], even[2]], abs=1e-6)


def test_cvvdp_edge_rule_on_a_constant_image():
    # 8 rows (even) x 5 columns (odd): cvvdp's column pass takes the rows' parity, so the last
    # column weighs K0 + K1 + K2 + K0 = 0.75 instead of 1; the symmetric rule keeps 1.
    x = np.ones((1, 8, 5), dtype=np.float32)
    assert pyramid.reduce(x)[0, 0] == pytest.approx([1, 1, 0.75], abs=1e-6)
    assert pyramid.reduce(x, cvvdp_edge=False)[0, 0] == pytest.approx([1, 1, 1], abs=1e-6)
    # 7 rows (odd) x 6 columns (even): the last column gets K1 x[n-1] more, 1.25.
    x = np.ones((1, 7, 6), dtype=np.float32)
    assert pyramid.reduce(x)[0, 0] == pytest.approx([1, 1, 1.25], abs=1e-6)


def test_laplacian_pyramid_reconstructs_the_image(rng):
    x = rng.random((3, 37, 50)).astype(np.float32)
    bands = pyramid.laplacian_pyramid(x, 4)
    assert [b.shape[1:] for b in bands] == [(37, 50), (19, 25), (10, 13), (5, 7)]
    assert np.allclose(pyramid.reconstruct(bands), x, atol=1e-5)


def test_band_frequencies():
    # ppd / 2, then 0.3228 ppd / 2^k while above 0.2 cycles/deg (one more), the base band at 0.1.
    assert pyramid.band_frequencies_cpd(1080, 1920, 60) == pytest.approx(
        (30, 9.684, 4.842, 2.421, 1.2105, 0.60525, 0.302625, 0.1513125, 0.1)
    )
    # A small image is limited by its size: floor(log2(min side)) bands.
    assert len(pyramid.band_frequencies_cpd(16, 300, 60)) == 4


# --- the CSF, by hand ---------------------------------------------------------------------------


def test_csf_at_table_nodes_and_between_them():
    t = csf.table()
    rho = 10 ** t.log_frequency[10]
    log_l = t.log_luminance[[5, 6]]
    gain = 10 ** (-0.5 / 20)
    s = csf.sensitivity(rho, log_l.astype(np.float32), correction_db=-0.5)
    for c in range(3):
        assert s[c] == pytest.approx(10 ** t.log_sensitivity[c, [5, 6], 10] * gain, rel=1e-5)
    # Halfway in log luminance: the mean of the two log sensitivities.
    s = csf.sensitivity(rho, np.float32(log_l.mean()), correction_db=0.0)
    assert float(s[0]) == pytest.approx(10 ** t.log_sensitivity[0, 5:7, 10].mean(), rel=1e-5)
    # Halfway in log frequency between two nodes.
    rho_mid = 10 ** t.log_frequency[10:12].mean()
    s = csf.sensitivity(rho_mid, np.float32(t.log_luminance[5]), correction_db=0.0)
    assert float(s[1]) == pytest.approx(10 ** t.log_sensitivity[1, 5, 10:12].mean(), rel=1e-5)


def test_csf_clamps_luminance_and_extrapolates_frequency():
    t = csf.table()
    rho = 10 ** t.log_frequency[3]
    below = csf.sensitivity(rho, np.float32(-5.0), correction_db=0.0)  # 1e-5 cd/m^2
    assert float(below[0]) == pytest.approx(10 ** t.log_sensitivity[0, 0, 3], rel=1e-5)
    # 128 cycles/deg, beyond the table's 64: the last slope continues (in log-log).
    x = np.log10(128.0)
    x0, x1 = t.log_frequency[-2:]
    y0, y1 = t.log_sensitivity[0, 20, -2:]
    expected = 10 ** (y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    got = csf.sensitivity(128.0, np.float32(t.log_luminance[20]), correction_db=0.0)
    assert float(got[0]) == pytest.approx(expected, rel=1e-4)


# --- masking, pooling, the regression -----------------------------------------------------------


def test_safe_power_and_soft_clamp_by_hand():
    x = np.array([0.0, 1.0, 4.0], dtype=np.float32)
    assert masking.safe_power(x, 2.0) == pytest.approx(
        [0.0, (1 + 1e-5) ** 2 - 1e-10, (4 + 1e-5) ** 2 - 1e-10], rel=1e-6
    )
    p = default_parameters()
    d_max = 10**p.d_max_log10
    assert masking.soft_clamp(np.float32([0.0, 1.0, 1e9]), p) == pytest.approx(
        [0.0, d_max / (d_max + 1), d_max], rel=1e-5
    )


def test_phase_uncertainty_kernel_is_cvvdps():
    k = masking.gaussian_kernel(3.0)
    assert k.size == 13 and k.sum() == pytest.approx(1.0)
    assert k[6] / k[0] == pytest.approx(math.exp(0.5 * 6**2 / 9), rel=1e-5)


def test_jod_regression_and_its_inverse():
    p = default_parameters()
    assert jod_from_q(0.0) == 10.0
    # Continuous at the joint Q = 0.1, and 10 - a Q^e above it.
    assert jod_from_q(0.1 - 1e-12) == pytest.approx(jod_from_q(0.1 + 1e-12), abs=1e-9)
    assert jod_from_q(2.0) == pytest.approx(10 - p.jod_a * 2.0**p.jod_exp)
    for jod in (10.0, 9.999, 9.5, 8.0, 3.0):
        assert jod_from_q(q_from_jod(jod)) == pytest.approx(jod, abs=1e-9)
    with pytest.raises(ValueError, match="at most 10"):
        q_from_jod(10.5)


def test_pooling_of_zero_is_zero():
    assert pooling.pool(np.zeros((3, 5)), default_parameters()) == 0.0


# --- known answers ------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(32, 32, 3), (45, 64, 3), (40, 61), (20, 16, 1)])
def test_identical_images_are_10_jod(rng, shape):
    ref = (rng.random(shape) * 2).astype(np.float32)
    assert mc.jod(ref, ref, ppd=60) == 10.0
    assert np.all(mc.jod_map(ref, ref, ppd=60) == 0.0)


@pytest.mark.parametrize("shape", [(64, 64), (64, 40), (45, 64)])
def test_a_uniform_luminance_step_is_invisible(shape):
    # Each image's contrast is taken against its own background and the base band against its
    # own mean: a uniform grey field is contrast 0 in every band and 1 in the base band, whatever
    # its luminance, so a still image's uniform luminance change costs nothing (cvvdp 0.5.7 gives
    # 10.0 too, see test_agrees_with_cvvdp). A uniform colour change is seen.
    ref = np.full(shape + (3,), 0.5, dtype=np.float32)
    assert mc.jod(1.2 * ref, ref, ppd=60) == pytest.approx(10.0, abs=1e-6)
    assert mc.jod(40 * ref, ref, ppd=60) == pytest.approx(10.0, abs=1e-6)  # clipped at the peak
    assert mc.jod(ref * np.float32([1.05, 1.0, 0.95]), ref, ppd=60) < 9.95


def test_a_step_edge_costs_more_the_higher_it_is():
    ref = np.full((64, 64, 3), 0.5, dtype=np.float32)
    jods = []
    for step in (1.02, 1.1, 1.3):
        test = ref.copy()
        test[:, 32:] *= step
        jods.append(mc.jod(test, ref, ppd=60))
    assert 10 > jods[0] > jods[1] > jods[2]


def test_more_noise_is_worse_and_lower_ppd_sees_more(rng):
    ref = smooth(rng, (48, 64, 3))
    noise = rng.standard_normal(ref.shape).astype(np.float32)
    j = [mc.jod(np.clip(ref + a * noise, 0, None), ref, ppd=60) for a in (0.01, 0.03, 0.1)]
    assert 10 > j[0] > j[1] > j[2]
    test = np.clip(ref + 0.03 * noise, 0, None)
    assert mc.jod(test, ref, ppd=30) < mc.jod(test, ref, ppd=90)


def test_grey_input_is_rgb_with_equal_channels_and_alpha_is_ignored(rng):
    ref = smooth(rng, (24, 40, 1))[..., 0]
    test = np.clip(ref + 0.05 * rng.standard_normal(ref.shape).astype(np.float32), 0, None)
    rgb = mc.jod(np.repeat(test[..., None], 3, 2), np.repeat(ref[..., None], 3, 2), ppd=60)
    assert mc.jod(test, ref, ppd=60) == pytest.approx(rgb, abs=1e-9)
    assert mc.jod(test[..., None], ref[..., None], ppd=60) == pytest.approx(rgb, abs=1e-9)
    alpha = np.dstack([np.repeat(test[..., None], 3, 2), rng.random(test.shape)])
    ref4 = np.dstack([np.repeat(ref[..., None], 3, 2), rng.random(ref.shape)])
    assert mc.jod(alpha.astype(np.float32), ref4.astype(np.float32), ppd=60) == pytest.approx(
        rgb, abs=1e-9
    )


# --- the prepare-once API and the result ----------------------------------------------------------


def test_prepare_once_score_many_matches_one_pair_calls(rng):
    ref = smooth(rng, (40, 56, 3))
    model = JodModel(ppd=45, luminance_scale=30.0)
    prepared = model.prepare(ref)
    assert isinstance(prepared, PreparedReference)
    for amount in (0.02, 0.1):
        test = np.clip(ref + amount * rng.standard_normal(ref.shape).astype(np.float32), 0, None)
        result = model.score(prepared, test)
        assert result.jod == mc.jod(test, ref, ppd=45, luminance_scale=30.0)
        assert result.jod == pytest.approx(jod_from_q(result.q), abs=1e-12)
        assert result.q == pytest.approx(pooling.pool(result.q_per_band, result.parameters))
    assert not prepared.weighted[0].flags.writeable


def test_result_carries_every_parameter(rng):
    ref = smooth(rng, (32, 48, 3))
    test = np.clip(ref * 1.1, 0, None)
    result = JodModel(ppd=60, display=mc.Display(peak_cd_m2=500.0)).judge(
        test, ref, difference_map=True
    )
    d = result.as_dict()
    assert d["ppd"] == 60 and d["luminance_scale"] == 100.0
    assert d["display"]["peak_cd_m2"] == 500.0 and d["model"] == "cvvdp_mult_mutual (cvvdp 0.5.7)"
    assert len(d["q_per_band"]) == 3 and len(d["q_per_band"][0]) == len(d["band_frequencies_cpd"])
    assert result.difference_map.shape == (32, 48) and result.difference_map.dtype == np.float32
    assert not result.q_per_band.flags.writeable
    with pytest.raises(AttributeError):
        result.jod = 1.0  # frozen


def test_a_reference_prepared_by_another_model_is_refused(rng):
    ref = smooth(rng, (32, 32, 3))
    prepared = JodModel(ppd=60).prepare(ref)
    with pytest.raises(ValueError, match="prepared by another JodModel"):
        JodModel(ppd=30).score(prepared, ref)
    with pytest.raises(TypeError, match="PreparedReference"):
        JodModel(ppd=60).score(ref, ref)
    with pytest.raises(ValueError, match="differ in size"):
        JodModel(ppd=60).score(prepared, ref[:16])
    # Prepared without its masker (for prepare_noisy to put its own in): not scored as it is.
    bare = JodModel(ppd=60).prepare(ref, masker=False)
    assert bare.weighted_abs == () and len(bare.weighted) > 0
    with pytest.raises(ValueError, match="without its masker"):
        JodModel(ppd=60).score(bare, ref)


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize("ppd", [0, -3, float("nan"), float("inf")])
def test_ppd_must_be_positive_and_finite(ppd):
    ref = np.ones((16, 16, 3), dtype=np.float32)
    with pytest.raises(ValueError, match="ppd must be a positive number"):
        mc.jod(ref, ref, ppd=ppd)


@pytest.mark.parametrize("scale", [0, -1, float("nan"), float("inf")])
def test_luminance_scale_must_be_positive_and_finite(scale):
    with pytest.raises(ValueError, match="luminance_scale"):
        JodModel(ppd=60, luminance_scale=scale)


def test_wrong_types_are_refused():
    with pytest.raises(TypeError, match="ppd must be a number"):
        JodModel(ppd="sixty")
    with pytest.raises(TypeError, match="metric_core.Display"):
        JodModel(ppd=60, display={"peak_cd_m2": 1000})
    with pytest.raises(TypeError, match="Parameters"):
        JodModel(ppd=60, parameters={})
    assert isinstance(default_parameters(), Parameters)


@pytest.mark.parametrize(
    "bad,message",
    [(np.nan, "NaN/Inf"), (np.inf, "NaN/Inf"), (-np.inf, "NaN/Inf"), (-0.1, "negative")],
)
def test_non_finite_and_negative_pixels_are_refused(bad, message):
    ref = np.ones((16, 16, 3), dtype=np.float32)
    test = ref.copy()
    test[3, 4, 1] = bad
    with pytest.raises(ValueError, match=message):
        mc.jod(test, ref, ppd=60)
    with pytest.raises(ValueError, match=message):
        mc.jod(ref, test, ppd=60)


@pytest.mark.parametrize("shape", [(16,), (2, 16, 16, 3), (16, 16, 2), (4, 16, 3)])
def test_unsupported_shapes_are_refused(shape):
    a = np.ones(shape, dtype=np.float32)
    with pytest.raises(ValueError):
        mc.jod(a, a, ppd=60)


def test_integer_images_and_size_mismatch_are_refused():
    a = np.ones((16, 16, 3), dtype=np.uint8)
    with pytest.raises(TypeError, match="integer dtype"):
        mc.jod(a, a, ppd=60)
    b = np.ones((16, 16, 3), dtype=np.float32)
    with pytest.raises(ValueError, match="differ in size"):
        mc.jod(b, b[:, :12], ppd=60)


# --- agreement with ColorVideoVDP 0.5.7 (skipped where it is not installed) ---------------------


def _judge():
    from benchmarks import toolkit as tk

    if not tk.judge_available():
        pytest.skip('needs ColorVideoVDP (pip install -e ".[judge]"; not in CI)')
    return tk


@pytest.mark.parametrize(
    "shape,ppd,scale", [((48, 64), 60, 100.0), ((45, 70), 30, 5.0), ((64, 33), 90, 1000.0)]
)
def test_agrees_with_cvvdp(rng, shape, ppd, scale):
    import scipy.ndimage

    tk = _judge()
    j = tk.judge(ppd=ppd, luminance_scale=scale)
    ref = smooth(rng, shape + (3,))
    cases = {
        "noise": np.clip(ref + 0.05 * rng.standard_normal(ref.shape).astype(np.float32), 0, None),
        "blur": scipy.ndimage.gaussian_filter(ref, (1.5, 1.5, 0)),
        "colour": ref * np.float32([1.04, 1.0, 0.93]),
        "uniform": 1.3 * ref,
    }
    for name, test in cases.items():
        theirs = j.jod(test, ref)
        ours = mc.jod(test, ref, ppd=ppd, luminance_scale=scale)
        assert ours == pytest.approx(theirs, abs=1e-4), name


def test_bands_and_map_agree_with_cvvdp(rng):
    _judge()
    from benchmarks.toolkit import judging

    vv = judging.require()
    import torch

    ref = smooth(rng, (40, 50, 3))
    test = np.clip(ref + 0.05 * rng.standard_normal(ref.shape).astype(np.float32), 0, None)
    photometry = vv.vvdp_display_photo_eotf(
        1000, contrast=1e5, source_colorspace="BT.709-linear", E_ambient=10, exposure=100.0
    )
    metric = vv.cvvdp(
        display_name="standard_hdr_linear",
        display_photometry=photometry,
        display_geometry=vv.vvdp_display_geometry((50, 40), ppd=60),
        quiet=True,
        device=torch.device("cpu"),
        heatmap="raw",
    )
    with torch.no_grad():
        q, stats = metric.predict(test, ref, dim_order="HWC")
    result = JodModel(ppd=60).judge(test, ref, difference_map=True)
    assert result.q_per_band == pytest.approx(stats["Q_per_ch"][0, :, 0, :], rel=1e-4, abs=1e-7)
    assert result.band_frequencies_cpd == pytest.approx(list(stats["rho_band"]))
    # cvvdp keeps its heatmap in float16 and as 1 - JOD / 10.
    theirs = stats["heatmap"][0, 0, 0].float().numpy() * 10
    assert np.abs(result.difference_map - theirs).max() < 5e-3 * max(1.0, theirs.max())


def test_strips_and_threads_do_not_change_the_result(rng, monkeypatch):
    # A band of 150 rows is scored in strips of 64 (each reading 6 rows of halo for the blur):
    # the same D as the whole band at once, and the same JOD on one thread as on several.
    from metric_core.cvvdp import _parallel

    p = default_parameters()
    t, r = (rng.normal(0, 0.3, (3, 150, 40)).astype(np.float32) for _ in range(2))
    s = rng.uniform(50, 200, (3, 150, 40)).astype(np.float32)
    r_w = masking.weighted_contrast(r, s)
    whole = masking.masked_difference(t, s, r_w, np.abs(r_w), p)
    parts = [
        masking.masked_difference(t, s, r_w, np.abs(r_w), p, rows=rows, blur=True)
        for rows in _parallel.strips(150, 64)
    ]
    assert np.allclose(np.concatenate(parts, axis=1), whole, rtol=1e-6, atol=1e-9)
    ref = smooth(rng, (150, 90, 3))
    test = np.clip(ref + 0.05 * rng.standard_normal(ref.shape).astype(np.float32), 0, None)
    monkeypatch.setattr(_parallel, "WORKERS", 1)
    one = mc.jod(test, ref, ppd=60)
    monkeypatch.setattr(_parallel, "WORKERS", 2)
    assert mc.jod(test, ref, ppd=60) == one
