"""Image I/O through OpenImageIO: round trips, hand-written files, sRGB decoding, atomic writes."""

from __future__ import annotations

import os

import numpy as np
import OpenImageIO as oiio
import pytest

import metric_core as mc
from metric_core.io import linear_to_srgb, srgb_to_linear


def _srgb_decode(v):
    # IEC 61966-2-1: v / 12.92 for v <= 0.04045, else ((v + 0.055) / 1.055)^2.4.
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _write_with_oiio(path, pixels, fmt):
    # Straight OpenImageIO, H x W x C (its Python write_image misreads 2-D arrays).
    pixels = np.ascontiguousarray(pixels)
    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    assert out is not None, oiio.geterror()
    assert out.open(str(path), oiio.ImageSpec(w, h, c, fmt)), out.geterror()
    assert out.write_image(pixels), out.geterror()
    out.close()


def _spec(path):
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    result = (spec.width, spec.height, spec.nchannels, str(spec.format))
    inp.close()
    return result


# --- EXR round trips ---------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(17, 23, 3), (17, 23), (8, 9, 4), (12, 10, 1)])
def test_exr_round_trip(shape, tmp_path, rng):
    image = (rng.lognormal(0, 2, shape)).astype(np.float32)
    path = tmp_path / "a.exr"
    assert mc.write_exr(path, image) == path
    back = mc.read_image(path)
    assert back.dtype == np.float32
    expected = image[..., 0] if shape[-1:] == (1,) and len(shape) == 3 else image
    assert back.shape == expected.shape
    np.testing.assert_array_equal(back, expected)  # 32-bit float EXR is lossless


def test_exr_round_trip_is_top_row_first(tmp_path):
    image = np.zeros((10, 12), np.float32)
    image[0, :] = 1.0  # top row
    image[:, 0] = 2.0  # left column
    mc.write_exr(tmp_path / "a.exr", image)
    np.testing.assert_array_equal(mc.read_image(tmp_path / "a.exr"), image)


def test_exr_accepts_float64_and_writes_float32(tmp_path):
    mc.write_exr(tmp_path / "a.exr", np.full((8, 8, 3), 0.1))
    assert _spec(tmp_path / "a.exr") == (8, 8, 3, "float")
    np.testing.assert_array_equal(mc.read_image(tmp_path / "a.exr"), np.float32(0.1))


def test_write_exr_is_atomic_and_leaves_no_temp_files(tmp_path, rng):
    path = tmp_path / "frame.exr"
    first = rng.random((16, 16, 3)).astype(np.float32)
    second = rng.random((20, 24, 3)).astype(np.float32)
    mc.write_exr(path, first)
    mc.write_exr(path, second)
    np.testing.assert_array_equal(mc.read_image(path), second)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame.exr"]


def test_write_exr_file_mode_is_not_private(tmp_path):
    # mkstemp makes 0600 files; the result should be readable like a plain open() would make it.
    umask = os.umask(0)
    os.umask(umask)
    mc.write_exr(tmp_path / "a.exr", np.ones((8, 8), np.float32))
    assert (tmp_path / "a.exr").stat().st_mode & 0o777 == 0o666 & ~umask


def test_write_exr_to_missing_folder(tmp_path):
    with pytest.raises(FileNotFoundError):
        mc.write_exr(tmp_path / "missing" / "a.exr", np.ones((8, 8), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_old_file(tmp_path, rng):
    path = tmp_path / "a.png"
    mc.write_png(path, np.full((8, 8, 3), 0.5))
    before = path.read_bytes()
    with pytest.raises(OSError):
        mc.write_png(path, np.zeros((8, 8, 7)))  # png has no 7-channel form
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


# --- other float formats -----------------------------------------------------------------------


def test_radiance_hdr(tmp_path, rng):
    image = rng.lognormal(0, 1.5, (11, 13, 3)).astype(np.float32)
    path = tmp_path / "a.hdr"
    _write_with_oiio(path, image, "float")
    back = mc.read_image(path)
    assert back.shape == image.shape
    # RGBE keeps an 8-bit mantissa per channel with a shared exponent: relative error of the
    # largest channel <= 2^-8, smaller channels relative to the largest one.
    np.testing.assert_allclose(back, image, rtol=0, atol=float(image.max(axis=2).max()) / 128)
    scale = image.max(axis=2, keepdims=True)
    assert np.max(np.abs(back - image) / scale) <= 2.0**-7


def test_radiance_hdr_orientation(tmp_path):
    image = np.full((6, 9, 3), 0.25, np.float32)
    image[0] = 4.0  # top row
    _write_with_oiio(tmp_path / "a.hdr", image, "float")
    back = mc.read_image(tmp_path / "a.hdr")
    np.testing.assert_allclose(back[0], 4.0)
    np.testing.assert_allclose(back[1:], 0.25)


def _write_pfm(path, image, *, little_endian=True):
    # The PFM layout: "PF" (RGB) or "Pf" (gray), "W H", a scale whose sign is the byte order
    # (negative: little-endian), then float32 rows from the BOTTOM row to the top.
    h, w = image.shape[:2]
    magic = "PF" if image.ndim == 3 else "Pf"
    scale = "-1.0" if little_endian else "1.0"
    data = np.ascontiguousarray(image[::-1]).astype("<f4" if little_endian else ">f4")
    path.write_bytes(f"{magic}\n{w} {h}\n{scale}\n".encode("ascii") + data.tobytes())


@pytest.mark.parametrize("shape", [(5, 7, 3), (5, 7), (1 + 8, 16, 3)])
def test_hand_written_pfm_reads_top_row_first(shape, tmp_path):
    image = np.arange(np.prod(shape), dtype=np.float32).reshape(shape) / 7.0
    path = tmp_path / "a.pfm"
    _write_pfm(path, image)
    back = mc.read_image(path)
    assert back.shape == image.shape
    np.testing.assert_array_equal(back, image)
    np.testing.assert_array_equal(back[0], image[0])  # the top row is row 0


class _OIIOKeepingPfmRows:
    """The installed OpenImageIO, made to return PFM rows as the file stores them (bottom row
    first), as OpenImageIO 3.2.2 did; or top row first (as 3.2.3 does), whatever is installed."""

    def __init__(self, bottom_first):
        import OpenImageIO

        self._oiio, self._bottom_first = OpenImageIO, bottom_first
        shim = self

        class ImageInput:
            @staticmethod
            def open(name):
                inp = OpenImageIO.ImageInput.open(name)
                return None if inp is None else _Input(inp, str(name).endswith(".pfm"), shim)

        self.ImageInput = ImageInput

    def __getattr__(self, name):
        return getattr(self._oiio, name)


class _Input:
    def __init__(self, inp, pfm, shim):
        self._inp, self._pfm, self._shim = inp, pfm, shim

    def read_image(self, *args):
        pixels = self._inp.read_image(*args)
        if not self._pfm:
            return pixels
        spec = self._inp.spec()
        rows = np.asarray(pixels).reshape(spec.height, spec.width, -1)
        # The installed library's own order (its real probe), made top first, then as asked.
        top_first = rows[::-1] if _REAL_PROBE[0] else rows
        return top_first[::-1] if self._shim._bottom_first else top_first

    def __getattr__(self, name):
        return getattr(self._inp, name)


_REAL_PROBE = []


@pytest.mark.parametrize("bottom_first", [True, False], ids=["rows-as-stored", "top-first"])
def test_pfm_reads_top_row_first_whatever_the_library_does(bottom_first, tmp_path, monkeypatch):
    # Both behaviours of OpenImageIO releases: the probe notices which one is installed and the
    # hand-written file reads top row first either way.
    mc.io.oiio_reads_pfm_bottom_first.cache_clear()
    _REAL_PROBE[:] = [mc.io.oiio_reads_pfm_bottom_first()]
    mc.io.oiio_reads_pfm_bottom_first.cache_clear()
    monkeypatch.setattr(mc.io, "_oiio", lambda: _OIIOKeepingPfmRows(bottom_first))
    try:
        assert mc.io.oiio_reads_pfm_bottom_first() is bottom_first
        image = np.arange(5 * 7 * 3, dtype=np.float32).reshape(5, 7, 3)
        _write_pfm(tmp_path / "a.pfm", image)
        np.testing.assert_array_equal(mc.read_image(tmp_path / "a.pfm"), image)
    finally:
        mc.io.oiio_reads_pfm_bottom_first.cache_clear()


def test_pfm_probe_agrees_with_a_raw_read(tmp_path):
    # The probe's answer against the installed library itself, on a taller file.
    import OpenImageIO

    image = np.arange(4 * 3, dtype=np.float32).reshape(4, 3)
    _write_pfm(tmp_path / "c.pfm", image)
    inp = OpenImageIO.ImageInput.open(str(tmp_path / "c.pfm"))
    raw = np.asarray(inp.read_image(0, 0, 0, 1, "float")).reshape(4, 3)
    inp.close()
    expected = image[::-1] if mc.io.oiio_reads_pfm_bottom_first() else image
    np.testing.assert_array_equal(raw, expected)


def test_orient_pfm_rows():
    rows = np.arange(3)[:, None, None] * np.ones((3, 2, 1))
    np.testing.assert_array_equal(
        mc.io.orient_pfm_rows(rows, bottom_first=True)[:, 0, 0], [2, 1, 0]
    )
    np.testing.assert_array_equal(
        mc.io.orient_pfm_rows(rows, bottom_first=False)[:, 0, 0], [0, 1, 2]
    )


def test_hand_written_big_endian_pfm(tmp_path):
    image = np.arange(4 * 6 * 3, dtype=np.float32).reshape(4, 6, 3)
    _write_pfm(tmp_path / "b.pfm", image, little_endian=False)
    np.testing.assert_array_equal(mc.read_image(tmp_path / "b.pfm"), image)


def test_float_tiff(tmp_path, rng):
    image = rng.lognormal(0, 2, (9, 14, 3)).astype(np.float32)
    _write_with_oiio(tmp_path / "a.tif", image, "float")
    np.testing.assert_array_equal(mc.read_image(tmp_path / "a.tif"), image)


def test_half_exr_is_linear_not_srgb(tmp_path):
    image = np.full((8, 8, 3), 0.5, np.float32)
    _write_with_oiio(tmp_path / "h.exr", image, "half")
    np.testing.assert_array_equal(mc.read_image(tmp_path / "h.exr"), 0.5)


# --- 8- and 16-bit files are decoded from sRGB -------------------------------------------------

CODES = np.array([0, 1, 10, 11, 50, 128, 200, 254, 255], dtype=np.uint8)


@pytest.mark.parametrize("channels", [1, 3])
def test_png_is_decoded_from_srgb(channels, tmp_path):
    codes = np.tile(CODES, (8, 1))  # 8 x 9
    pixels = np.repeat(codes[..., None], channels, axis=2)
    _write_with_oiio(tmp_path / "a.png", pixels, "uint8")
    back = mc.read_image(tmp_path / "a.png")
    expected = _srgb_decode(codes / 255.0)
    if channels == 3:
        expected = np.repeat(expected[..., None], 3, axis=2)
    assert back.shape == expected.shape
    np.testing.assert_allclose(back, expected, rtol=1e-5, atol=1e-7)
    # Anchors: code 128 is 0.2158605 linear, code 10 (below the knee) is 10 / 255 / 12.92.
    assert back[0, 5].flat[0] == pytest.approx(0.2158605, rel=1e-5)
    assert back[0, 2].flat[0] == pytest.approx(10 / 255 / 12.92, rel=1e-5)


def test_png_alpha_is_not_decoded(tmp_path):
    pixels = np.zeros((8, 8, 4), np.uint8)
    pixels[..., :3] = 128
    pixels[..., 3] = 128
    _write_with_oiio(tmp_path / "a.png", pixels, "uint8")
    back = mc.read_image(tmp_path / "a.png")
    np.testing.assert_allclose(back[..., :3], 0.2158605, rtol=1e-5)
    np.testing.assert_allclose(back[..., 3], 128 / 255, rtol=1e-6)


def test_16_bit_png_is_decoded_from_srgb(tmp_path):
    codes = np.tile(np.array([0, 1000, 32768, 65535], np.uint16), (8, 2))
    _write_with_oiio(tmp_path / "a.png", codes[..., None], "uint16")
    np.testing.assert_allclose(
        mc.read_image(tmp_path / "a.png"), _srgb_decode(codes / 65535.0), rtol=1e-5, atol=1e-8
    )


def test_jpeg_is_decoded_from_srgb(tmp_path):
    # A flat JPEG survives compression exactly (DC only).
    _write_with_oiio(tmp_path / "a.jpg", np.full((16, 16, 3), 128, np.uint8), "uint8")
    np.testing.assert_allclose(
        mc.read_image(tmp_path / "a.jpg"), _srgb_decode(128 / 255), rtol=1e-5
    )


def test_8_bit_tiff_is_decoded_from_srgb(tmp_path):
    _write_with_oiio(tmp_path / "a.tif", np.full((8, 8, 3), 200, np.uint8), "uint8")
    np.testing.assert_allclose(
        mc.read_image(tmp_path / "a.tif"), _srgb_decode(200 / 255), rtol=1e-5
    )


def test_srgb_curves_by_hand():
    v = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(srgb_to_linear(v), _srgb_decode(v), rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(srgb_to_linear(linear_to_srgb(v)), v, atol=1e-6)
    np.testing.assert_allclose(linear_to_srgb([-1.0, 2.0]), [0.0, 1.0], atol=1e-6)  # clipped
    assert mc.tonemap_srgb(np.array([0.5]), exposure=2.0)[0] == pytest.approx(1.0)


# --- PNG writers -------------------------------------------------------------------------------


def test_write_png_quantises_display_values(tmp_path):
    path = tmp_path / "a.png"
    mc.write_png(path, np.full((8, 10, 3), 0.5))
    assert _spec(path) == (10, 8, 3, "uint8")
    # 0.5 -> code round(127.5 + 0.5) = 128, read back decoded.
    np.testing.assert_allclose(mc.read_image(path), _srgb_decode(128 / 255), rtol=1e-5)


def test_write_png_gray_is_not_garbled(tmp_path):
    ramp = np.tile(np.linspace(0, 1, 9), (8, 1))
    mc.write_png(tmp_path / "g.png", ramp)
    assert _spec(tmp_path / "g.png") == (9, 8, 1, "uint8")
    codes = np.floor(ramp * 255 + 0.5) / 255
    np.testing.assert_allclose(
        mc.read_image(tmp_path / "g.png"), _srgb_decode(codes), rtol=1e-5, atol=1e-7
    )


@pytest.mark.parametrize("colormap, channels", [(None, 1), ("inferno", 3), ("gray", 3)])
@pytest.mark.parametrize("scale", [1, 4])
def test_write_map_png_size(colormap, channels, scale, tmp_path, rng):
    values = rng.random((6, 9))
    path = tmp_path / "map.png"
    assert mc.write_map_png(path, values, colormap=colormap, scale_px=scale) == path
    assert _spec(path) == (9 * scale, 6 * scale, channels, "uint8")
    assert [p.name for p in tmp_path.iterdir()] == ["map.png"]


def test_write_map_png_gray_values(tmp_path):
    values = np.array([[0.0, 1.0, 2.0, 4.0]] * 8)  # min 0 -> black, max 4 -> white
    values = np.tile(values, (1, 2))
    mc.write_map_png(tmp_path / "m.png", values, colormap=None)
    back = mc.read_image(tmp_path / "m.png")
    np.testing.assert_allclose(
        back[0, :4],
        _srgb_decode(np.floor(np.array([0, 0.25, 0.5, 1]) * 255 + 0.5) / 255),
        rtol=1e-5,
    )


def test_write_map_png_handles_nan_and_constant_maps(tmp_path):
    values = np.ones((8, 8))
    values[0, 0] = np.nan
    mc.write_map_png(tmp_path / "m.png", values)
    assert _spec(tmp_path / "m.png")[:2] == (8, 8)
    # A map with nothing finite has nothing to draw: refused, not a black picture.
    with pytest.raises(ValueError, match="no finite value"):
        mc.write_map_png(tmp_path / "n.png", np.full((8, 8), np.nan), colormap=None)
    assert not (tmp_path / "n.png").exists()


def test_write_exr_refuses_other_extensions(tmp_path):
    with pytest.raises(ValueError, match=r"must end in \.exr"):
        mc.write_exr(tmp_path / "x.png", np.ones((8, 8, 3), np.float32))
    assert not list(tmp_path.iterdir())
