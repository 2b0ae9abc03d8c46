"""Every error message of metric_core: each names the problem and the fix."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

import metric_core as mc
from metric_core import csf

MEAN_DIVIDING = ["norm", "cube_root", "fft", "model1", "model2"]


@pytest.fixture
def img(rng):
    return (10 * rng.lognormal(0, 0.5, (16, 20))).astype(np.float32)


# --- non-finite and negative values ------------------------------------------------------------


def test_nan_count_and_first_location(img):
    bad = img.copy()
    bad[2, 5] = np.nan
    bad[9, 1] = np.nan
    bad[3, 0] = np.inf  # row-major: (2, 5) comes first
    with pytest.raises(
        ValueError,
        match=r"^test has 3 NaN/Inf values \(first at row 2, column 5\): "
        r"fix the render or mask those pixels before comparing$",
    ):
        mc.distance(img, bad, model="model1", fov_deg=35)


def test_inf_in_reference(img):
    bad = img.copy()
    bad[0, 7] = -np.inf
    with pytest.raises(
        ValueError,
        match=r"^reference has 1 NaN/Inf values \(first at row 0, "
        r"column 7\)",
    ):
        mc.distance(bad, img, model="mse", fov_deg=35)


def test_nan_in_rgb_reports_pixel_location(rng):
    rgb = rng.random((12, 12, 3)).astype(np.float32)
    rgb[4, 6, 2] = np.nan
    with pytest.raises(ValueError, match=r"has 1 NaN/Inf values \(first at row 4, column 6\)"):
        mc.prepare(rgb, model="model3", fov_deg=35)


def test_negative_values(img):
    bad = img.copy()
    bad[1, 3] = -0.5
    bad[7, 7] = -2.0
    with pytest.raises(
        ValueError,
        match=r"^test has 2 negative values \(first at row 1, column 3, "
        r"value -0\.5\): luminance cannot be negative; clamp denoiser or filter "
        r"undershoot to 0$",
    ):
        mc.distance(img, bad, model="model3", fov_deg=35)


# --- zero mean ---------------------------------------------------------------------------------


@pytest.mark.parametrize("model", MEAN_DIVIDING)
def test_all_zero_image_for_mean_dividing_models(model, img):
    black = np.zeros_like(img)
    with pytest.raises(
        ValueError,
        match=rf"^test has zero mean luminance, and model '{model}' "
        r"divides by the mean: the image is black; check the exposure or use "
        r"model 'mse'$",
    ):
        mc.distance(img, black, model=model, fov_deg=35)
    with pytest.raises(ValueError, match=r"^reference has zero mean luminance"):
        mc.distance(black, img, model=model, fov_deg=35)


def test_zero_mean_uses_the_given_name(img):
    with pytest.raises(ValueError, match=r"^frame 3 has zero mean luminance"):
        mc.prepare(np.zeros_like(img), model="model1", fov_deg=35, name="frame 3")


# --- shape, size, dimensions, dtype ------------------------------------------------------------


def test_shape_mismatch(img):
    with pytest.raises(
        ValueError,
        match=r"^images differ in shape: reference \(16, 20\) vs test "
        r"\(16, 19\); resample one to the other's size first$",
    ):
        mc.distance(img, img[:, :19], model="model1", fov_deg=35)


def test_shape_mismatch_rgb_vs_gray(img):
    rgb = np.repeat(img[..., None], 3, axis=2)
    with pytest.raises(ValueError, match=r"reference \(16, 20\) vs test \(16, 20, 3\)"):
        mc.distance(img, rgb, model="model1", fov_deg=35)


@pytest.mark.parametrize("shape", [(7, 20), (20, 7), (3, 3)])
def test_smaller_than_8x8(shape):
    h, w = shape
    with pytest.raises(
        ValueError,
        match=rf"^reference is {h}x{w} pixels: images must be at least "
        r"8x8 for a meaningful spectrum$",
    ):
        mc.distance(np.ones(shape), np.ones(shape), model="mse", fov_deg=35)


def test_one_dimensional():
    with pytest.raises(
        ValueError,
        match=r"^reference is 1-D with shape \(64,\): pass an H x W "
        r"luminance or H x W x 3 linear-RGB array$",
    ):
        mc.distance(np.ones(64), np.ones(64), model="mse", fov_deg=35)


def test_four_dimensional():
    x = np.ones((2, 8, 8, 3))
    with pytest.raises(ValueError, match=r"^image is 4-D with shape \(2, 8, 8, 3\)"):
        mc.prepare(x, model="model1", fov_deg=35)


def test_zero_dimensional():
    with pytest.raises(ValueError, match=r"is 0-D with shape \(\)"):
        mc.prepare(np.float32(1.0), model="mse", fov_deg=35)


def test_wrong_channel_count():
    with pytest.raises(
        ValueError,
        match=r"^image has 2 channels: pass 1 \(luminance\), 3 \(RGB\) "
        r"or 4 \(RGBA\)$",
    ):
        mc.prepare(np.ones((8, 8, 2), np.float32), model="mse", fov_deg=35)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int32, bool])
def test_integer_dtype(dtype):
    x = np.ones((8, 8), dtype=dtype)
    name = np.dtype(dtype).name
    with pytest.raises(
        TypeError,
        match=rf"^reference has integer dtype {name} with no stated "
        r"range: convert it to linear float first \(e\.g\. read the file with "
        r"metric_core\.read_image, which decodes sRGB\)$",
    ):
        mc.distance(x, x, model="mse", fov_deg=35)


def test_non_float_dtype():
    x = np.ones((8, 8), dtype=np.complex64)
    with pytest.raises(
        TypeError,
        match=r"^image has dtype complex64: pass a float array "
        r"\(H x W or H x W x 3\)$",
    ):
        mc.prepare(x, model="mse", fov_deg=35)


def test_float16_and_float64_are_accepted():
    for dtype in (np.float16, np.float64):
        x = np.ones((8, 8), dtype=dtype)
        assert mc.distance(x, x, model="model1", fov_deg=35) == 0.0


# --- names -------------------------------------------------------------------------------------


def test_unknown_model_lists_valid_and_closest(img):
    with pytest.raises(
        ValueError,
        match=r"^unknown model 'modl1'; did you mean 'model1'\? \(valid: "
        r"mse, norm, cube_root, fft, model1, model2, model3\)$",
    ):
        mc.distance(img, img, model="modl1", fov_deg=35)


def test_unknown_model_without_close_match(img):
    with pytest.raises(ValueError, match=r"^unknown model 'flip' \(valid: mse, ") as info:
        mc.prepare(img, model="flip", fov_deg=35)
    assert "did you mean" not in str(info.value)


def test_model_name_must_be_a_string(img):
    with pytest.raises(TypeError, match=r"^model must be a name \(str\), got int$"):
        mc.prepare(img, model=1, fov_deg=35)


def test_unknown_csf(img):
    with pytest.raises(ValueError, match=r"^unknown CSF 'dally'; did you mean 'daly'\? \(valid: "):
        mc.prepare(img, model="model3", fov_deg=35, csf="dally")


@pytest.mark.parametrize("model", ["mse", "norm", "cube_root"])
def test_csf_for_a_model_without_one(model, img):
    with pytest.raises(ValueError, match=rf"^model '{model}' has no CSF; drop csf='daly'$"):
        mc.prepare(img, model=model, fov_deg=35, csf="daly")


@pytest.mark.parametrize("model", ["fft", "model1", "model2", "model3"])
def test_csf_override_is_used_by_every_model_with_a_csf(model, img):
    # The registry's uses_csf flag: Model 2 is not linear (spectral) but still takes a CSF.
    a = mc.prepare(img, model=model, fov_deg=35, csf="daly")
    assert dict(a.options)["csf"] == "daly"
    b = mc.prepare(img * 1.01 + 0.01, model=model, fov_deg=35, csf="daly")
    c = mc.prepare(img * 1.01 + 0.01, model=model, fov_deg=35)
    assert mc.compare(a, b) != mc.compare(mc.prepare(img, model=model, fov_deg=35), c)


# --- geometry ----------------------------------------------------------------------------------


def test_both_fov_and_ppd(img):
    with pytest.raises(
        ValueError,
        match=r"^give exactly one of fov_deg \(life-size viewing, the "
        r"camera's horizontal field of view in degrees; the paper uses 35\) and ppd "
        r"\(pixels per degree of a display; FLIP uses 67\), not both$",
    ):
        mc.distance(img, img, model="model1", fov_deg=35, ppd=67)


def test_neither_fov_nor_ppd(img):
    with pytest.raises(ValueError, match=r"FLIP uses 67\)$"):
        mc.distance(img, img, model="model1")


def test_fov_out_of_range(img):
    with pytest.raises(ValueError, match=r"^fov_deg must be below 360 degrees, got 400$"):
        mc.prepare(img, model="model1", fov_deg=400)
    with pytest.raises(ValueError, match=r"^fov_deg must be a positive finite number, got -1$"):
        mc.prepare(img, model="model1", fov_deg=-1)


def test_ppd_not_a_number(img):
    with pytest.raises(TypeError, match=r"^ppd must be a number, got 'sixty'$"):
        mc.prepare(img, model="model1", ppd="sixty")


# --- other numeric parameters ------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf")])
def test_luminance_scale_must_be_positive(value, img):
    with pytest.raises(ValueError, match=r"^luminance_scale must be a positive finite number, got"):
        mc.prepare(img, model="model3", fov_deg=35, luminance_scale=value)


def test_luminance_scale_must_be_a_number(img):
    with pytest.raises(TypeError, match=r"^luminance_scale must be a number, got 'bright'$"):
        mc.prepare(img, model="model3", fov_deg=35, luminance_scale="bright")
    with pytest.raises(TypeError, match=r"^luminance_scale must be a number, got None$"):
        mc.prepare(img, model="model3", fov_deg=35, luminance_scale=None)


def test_adaptation_luminance_must_be_positive(img):
    with pytest.raises(
        ValueError,
        match=r"^adaptation_cd_m2 must be a positive finite number, "
        r"got 0$",
    ):
        mc.prepare(img, model="model3", fov_deg=35, adaptation_cd_m2=0)


def test_daly_csf_parameters():
    with pytest.raises(ValueError, match=r"^image_deg must be a positive finite number, got 0$"):
        csf.daly(1.0, image_deg=0, adaptation_cd_m2=50)
    with pytest.raises(TypeError, match=r"^adaptation_cd_m2 must be a number, got 'dim'$"):
        csf.daly(1.0, image_deg=35, adaptation_cd_m2="dim")


# --- prepared images ---------------------------------------------------------------------------


def test_compare_prepared_from_different_models(img):
    a = mc.prepare(img, model="model1", fov_deg=35)
    b = mc.prepare(img, model="model3", fov_deg=35)
    with pytest.raises(
        ValueError,
        match=r"^prepared images come from models 'model1' and "
        r"'model3', not 'model1': prepare both with the same model$",
    ):
        mc.compare(a, b)
    with pytest.raises(ValueError, match=r"come from models 'model1' and 'model3', not 'model3'"):
        mc.MODELS["model3"].compare(a, b)


def test_compare_prepared_of_different_shapes(img):
    a = mc.prepare(img, model="model1", ppd=10)
    b = mc.prepare(img[:, :19], model="model1", ppd=10)
    with pytest.raises(
        ValueError,
        match=r"^images differ in shape: \(16, 20\) vs \(16, 19\); "
        r"resample one first$",
    ):
        mc.compare(a, b)


@pytest.mark.parametrize(
    "other",
    [
        dict(fov_deg=40),
        dict(ppd=1.0),
        dict(fov_deg=35, csf="daly"),
        dict(fov_deg=35, adaptation_cd_m2=100),
    ],
)
def test_compare_prepared_with_different_geometry_or_options(other, img):
    a = mc.prepare(img, model="model3", fov_deg=35)
    b = mc.prepare(img, model="model3", **other)
    with pytest.raises(
        ValueError,
        match=r"^prepared images use different viewing geometry or "
        r"options: prepare both with the same fov_deg/ppd, CSF and "
        r"adaptation_cd_m2$",
    ):
        mc.compare(a, b)


def test_difference_energy_refuses_model2(img):
    a = mc.prepare(img, model="model2", fov_deg=35)
    with pytest.raises(
        ValueError,
        match=r"^model 'model2' has no linear spectrum; use model1 or "
        r"model3$",
    ):
        mc.difference_energy(a, a)
    with pytest.raises(ValueError, match=r"has no linear spectrum"):
        mc.relative_error(a, a)


def test_relative_error_unknown_estimator(img):
    a = mc.prepare(img, model="model1", fov_deg=35)
    with pytest.raises(
        ValueError,
        match=r"^unknown estimator 'median' \(valid: complex, "
        r"magnitude\)$",
    ):
        mc.relative_error(a, a, estimator="median")


@pytest.mark.parametrize("model", ["mse", "model3"])
def test_relative_error_of_a_black_image(model, img):
    black = mc.prepare(np.zeros_like(img), model=model, fov_deg=35)
    other = mc.prepare(img, model=model, fov_deg=35)
    with pytest.raises(
        ValueError,
        match=r"^the image has no perceptual energy \(it is black under "
        r"this model\); check the exposure or luminance_scale$",
    ):
        mc.relative_error(black, other)


def test_prepared_from_a_forged_model_name(img):
    a = mc.prepare(img, model="model1", fov_deg=35)
    forged = dataclasses.replace(a, model="model9")
    with pytest.raises(ValueError, match=r"^unknown model 'model9'; did you mean"):
        mc.compare(forged, forged)


# --- error maps --------------------------------------------------------------------------------


def test_error_map_errors(img):
    with pytest.raises(ValueError, match=r"^images differ in shape: reference"):
        mc.error_map(img, img[:8], model="model1", fov_deg=35)
    with pytest.raises(ValueError, match=r"give exactly one of fov_deg"):
        mc.error_map(img, img, model="model1")
    a = mc.prepare(img, model="model1", fov_deg=35)
    b = mc.prepare(img, model="fft", fov_deg=35)
    with pytest.raises(ValueError, match=r"prepared images come from models"):
        mc.error_map_prepared(a, b)


@pytest.mark.parametrize("tile", [0, -3])
def test_pool_tiles_tile_size(tile):
    with pytest.raises(ValueError, match=rf"^tile_px must be a positive integer, got {tile}$"):
        mc.pool_tiles(np.ones((8, 8)), tile_px=tile)


# --- files -------------------------------------------------------------------------------------


def test_missing_file(tmp_path):
    path = tmp_path / "absent.exr"
    with pytest.raises(FileNotFoundError, match=rf"^image file not found: {path}$"):
        mc.read_image(path)


@pytest.mark.parametrize("name", ["x.exr", "x.hdr", "x.png", "x.tif", "x.pfm", "x.jpg"])
def test_corrupt_file(name, tmp_path):
    path = tmp_path / name
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 300, dtype=np.uint8).tobytes())
    with pytest.raises(ValueError, match=rf"^cannot read {path}: \S"):
        mc.read_image(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.exr"
    path.write_bytes(b"")
    with pytest.raises(ValueError, match=rf"^cannot read {path}: "):
        mc.read_image(path)


def test_truncated_exr(tmp_path, rng):
    path = tmp_path / "t.exr"
    mc.write_exr(path, rng.random((64, 64, 3)).astype(np.float32))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=rf"^cannot read {path}: "):
        mc.read_image(path)


@pytest.mark.parametrize("name", ["x.bmp", "x.xyz", "x.EXR.gz"])
def test_unsupported_format(name, tmp_path):
    path = tmp_path / name
    path.write_bytes(b"\0" * 16)
    suffix = os.path.splitext(name)[1].lower()
    with pytest.raises(
        ValueError,
        match=rf"^unsupported image format '\{suffix}' for .*\(supported: "
        r"\.exr, \.hdr, \.jpeg, \.jpg, \.pfm, \.pic, \.png, \.tif, \.tiff\)$",
    ):
        mc.read_image(path)


def test_unsupported_format_without_extension(tmp_path):
    path = tmp_path / "noext"
    path.write_bytes(b"\0")
    with pytest.raises(ValueError, match=r"^unsupported image format 'noext' for "):
        mc.read_image(path)


def test_write_to_missing_folder(tmp_path):
    folder = tmp_path / "nope"
    with pytest.raises(FileNotFoundError, match=rf"^output folder does not exist: {folder}$"):
        mc.write_exr(folder / "a.exr", np.ones((8, 8), np.float32))
    with pytest.raises(FileNotFoundError, match=r"^output folder does not exist"):
        mc.write_map_png(folder / "a.png", np.ones((8, 8)))


def test_write_to_unwritable_folder(tmp_path, monkeypatch):
    # Root can write anywhere, so simulate the permission check failing.
    monkeypatch.setattr(mc.io.os, "access", lambda *args, **kwargs: False)
    with pytest.raises(PermissionError, match=rf"^output folder is not writable: {tmp_path}$"):
        mc.write_exr(tmp_path / "a.exr", np.ones((8, 8), np.float32))


def test_temporary_file_refused_names_the_target(tmp_path, monkeypatch):
    # A folder that passes the access check but refuses new files (/proc, a full disk).
    def refuse(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / ".a.x.tmp.exr"))

    monkeypatch.setattr(mc.io.tempfile, "mkstemp", refuse)
    path = tmp_path / "a.exr"
    with pytest.raises(OSError, match=rf"^cannot write {path}: No space left on device$"):
        mc.write_exr(path, np.ones((8, 8), np.float32))


def test_write_unknown_format_names_the_target(tmp_path):
    path = tmp_path / "a.xyz"
    with pytest.raises(OSError, match=rf"^cannot write {path}: ") as info:
        mc.write_png(path, np.ones((8, 8), np.float32))
    assert ".tmp" not in str(info.value)  # OpenImageIO's own text names the target too
    assert list(tmp_path.iterdir()) == []  # the temporary file is gone
    with pytest.raises(ValueError, match=rf"{path} must end in \.exr"):
        mc.write_exr(path, np.ones((8, 8), np.float32))


def test_write_unsupported_channel_count(tmp_path):
    path = tmp_path / "a.png"
    with pytest.raises(OSError, match=rf"^cannot write {path}: png does not support 7-channel"):
        mc.write_png(path, np.zeros((8, 8, 7), np.float32))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("shape", [(8,), (2, 2, 2, 2)])
def test_write_exr_dimensions(shape, tmp_path):
    with pytest.raises(
        ValueError,
        match=rf"^cannot write a {len(shape)}-D array as an image: pass "
        r"H x W or H x W x C$",
    ):
        mc.write_exr(tmp_path / "a.exr", np.ones(shape, np.float32))


def test_write_map_png_needs_2d(tmp_path):
    with pytest.raises(
        ValueError,
        match=r"^a map must be 2-D, got shape \(4, 4, 3\): pass H x W "
        r"values \(one per pixel or region\)$",
    ):
        mc.write_map_png(tmp_path / "a.png", np.ones((4, 4, 3)))
