"""Image I/O through OpenImageIO: read HDR and LDR files to linear float32, write EXR and PNG.

Every write goes to a temporary file in the target folder and is then renamed over the target,
so an existing file is never left half overwritten.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

#: Extensions read, and what they hold.
READ_FORMATS = {
    ".exr": "OpenEXR (linear)",
    ".hdr": "Radiance HDR (linear)",
    ".pic": "Radiance HDR (linear)",
    ".pfm": "portable float map (linear)",
    ".tif": "TIFF (float: linear; 8/16-bit: sRGB)",
    ".tiff": "TIFF (float: linear; 8/16-bit: sRGB)",
    ".png": "PNG (sRGB-decoded)",
    ".jpg": "JPEG (sRGB-decoded)",
    ".jpeg": "JPEG (sRGB-decoded)",
}


def _oiio():
    import OpenImageIO as oiio  # imported here so the metrics work without it installed

    return oiio


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """The sRGB decoding curve (IEC 61966-2-1), on values in [0, 1]."""
    v = np.asarray(values, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(values: np.ndarray) -> np.ndarray:
    """The sRGB encoding curve (IEC 61966-2-1); input clipped to [0, 1]."""
    v = np.clip(np.asarray(values, dtype=np.float32), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * v ** (1 / 2.4) - 0.055).astype(np.float32)


class _Captured:
    """What the C libraries under OpenImageIO wrote to file descriptor 2."""

    def __init__(self, file):
        self._file = file

    def text(self) -> str:
        self._file.seek(0)
        return self._file.read().decode("utf-8", "replace").strip()


@contextlib.contextmanager
def _library_stderr():
    """Hold what libpng, libjpeg and friends print to stderr while OpenImageIO reads.

    libpng prints ``libpng error: ...`` straight to file descriptor 2 before OpenImageIO
    reports the same failure, which gave two lines for one bad file. Here the descriptor points
    at a temporary file: after a failed read the text is dropped (the error carries the reason);
    after a good one it is passed on to stderr unchanged (a library's warning about a file that
    was read is still the user's to see).
    """
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to keep off it
        with tempfile.TemporaryFile() as nothing:
            yield _Captured(nothing)
        return
    with tempfile.TemporaryFile() as held:
        sys.stderr.flush()
        os.dup2(held.fileno(), 2)
        failed = True
        try:
            yield _Captured(held)
            failed = False
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not failed:
                text = _Captured(held).text()
                if text:
                    sys.stderr.write(text + "\n")


def _open_input(path: Path, chatter: _Captured):
    """OpenImageIO's reader of ``path`` (inside :func:`_library_stderr`); an unreadable file is
    a one-line ValueError."""
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        message = oiio.geterror().strip() or chatter.text() or "corrupt or unreadable"
        raise ValueError(f"cannot read {path}: {message.splitlines()[0]}")
    return inp


def read_image(path) -> np.ndarray:
    """Read an image to linear float32: H x W for one channel, else H x W x C.

    8- and 16-bit files (PNG, JPEG, integer TIFF) are decoded from sRGB; float files (EXR, HDR,
    PFM, float TIFF) are taken as linear. Every image comes back top row first: a PFM file
    stores its rows bottom first, and OpenImageIO releases disagree on whether they reorder them
    (3.2.2 returned them as stored, 3.2.3 top first), so the installed library is asked once
    (:func:`oiio_reads_pfm_bottom_first`) and its answer decides the flip.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"image file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in READ_FORMATS:
        raise ValueError(
            f"unsupported image format '{suffix or path.name}' for {path} "
            f"(supported: {', '.join(sorted(READ_FORMATS))})"
        )
    oiio = _oiio()
    with _library_stderr() as chatter:
        inp = _open_input(path, chatter)
        try:
            spec = inp.spec()
            pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
            if pixels is None:
                message = inp.geterror().strip() or chatter.text() or "corrupt file"
                raise ValueError(f"cannot read {path}: {message.splitlines()[0]}")
            integer_file = spec.format.basetype not in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
        finally:
            inp.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    if suffix == ".pfm":
        pixels = orient_pfm_rows(pixels, bottom_first=oiio_reads_pfm_bottom_first())
    if integer_file:
        colour = pixels[..., : min(3, spec.nchannels)]
        pixels = pixels.copy()
        pixels[..., : colour.shape[2]] = srgb_to_linear(colour)
    pixels = np.ascontiguousarray(pixels)
    return pixels[..., 0] if spec.nchannels == 1 else pixels


#: A 1 x 2 gray PFM as the format stores it: the header, then rows from the bottom up. Its
#: bottom row is 1.0, its top row 2.0 (little-endian float32, hence the negative scale).
_PFM_PROBE = b"Pf\n1 2\n-1.0\n" + np.array([1.0, 2.0], "<f4").tobytes()


@functools.cache
def oiio_reads_pfm_bottom_first() -> bool:
    """Whether the installed OpenImageIO returns a PFM's rows as stored (bottom row first).

    Decided by behaviour, not by version: a hand-written two-row PFM (bottom row 1.0, top row
    2.0) is read back once per process. OpenImageIO 3.2.2 answers True, 3.2.3 False.
    """
    oiio = _oiio()
    fd, tmp = tempfile.mkstemp(prefix=".pfm-probe.", suffix=".pfm")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(_PFM_PROBE)
        inp = oiio.ImageInput.open(tmp)
        if inp is None:
            raise RuntimeError(f"OpenImageIO cannot read a PFM file: {oiio.geterror().strip()}")
        try:
            rows = np.asarray(inp.read_image(0, 0, 0, 1, "float"), np.float32).ravel()
        finally:
            inp.close()
    finally:
        os.unlink(tmp)
    if rows.tolist() == [1.0, 2.0]:
        return True
    if rows.tolist() == [2.0, 1.0]:
        return False
    raise RuntimeError(f"OpenImageIO read the PFM probe as {rows.tolist()}, not its two rows")


def orient_pfm_rows(pixels: np.ndarray, *, bottom_first: bool) -> np.ndarray:
    """PFM pixels (H x W x C) as read, top row first: reversed when the reader kept the file's
    bottom-first order (``bottom_first``, :func:`oiio_reads_pfm_bottom_first`)."""
    return pixels[::-1] if bottom_first else pixels


def atomic_write(path, write) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it over ``path``.

    The temporary name keeps the extension, so writers that choose a format by it still work.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"output folder does not exist: {folder}")
    if not os.access(folder, os.W_OK):
        raise PermissionError(f"output folder is not writable: {folder}")
    # The temporary name keeps the extension: OpenImageIO picks the format from it.
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=folder)
    except OSError as exc:  # name the file asked for, not the temporary one
        raise OSError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        write(tmp)
        # mkstemp creates the file 0600; give it the mode a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _scrub(message: str, tmp: str, shown) -> str:
    # OpenImageIO's messages name the file it was given: the temporary one, not the target.
    return message.strip().replace(str(tmp), str(shown))


def _header_value(name: str, value):
    """``value`` as an OpenEXR header attribute: int, float or str (None: left out)."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        if not -(2**31) <= int(value) < 2**31:
            raise ValueError(
                f"attribute '{name}': {value} does not fit an EXR int; give a float or a string"
            )
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    raise TypeError(f"attribute '{name}' must be an int, float or str, got {type(value).__name__}")


def _write_oiio(
    path: str, pixels: np.ndarray, fmt: str, target=None, channel_names=None, attributes=None
) -> None:
    # Errors name ``target`` (the file asked for), not the temporary file written first.
    oiio = _oiio()
    shown = target if target is not None else path
    # OpenImageIO 3.2's Python write_image misreads a 2-D array (it wrote column-major garbage
    # past the buffer); an explicit channel axis is read right by every release, old or new.
    pixels = np.ascontiguousarray(pixels if pixels.ndim == 3 else pixels[..., None])
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, fmt)
    if channel_names is not None:
        if len(channel_names) != c:
            raise ValueError(f"{len(channel_names)} channel names for {c} channels")
        spec.channelnames = tuple(str(n) for n in channel_names)
    for name, value in (attributes or {}).items():
        value = _header_value(name, value)
        # OpenImageIO leaves an empty string out of the file: so does this, for every writer.
        if value is not None and value != "":
            spec.attribute(str(name), value)
    out = oiio.ImageOutput.create(path)
    if out is None:
        raise OSError(f"cannot write {shown}: {_scrub(oiio.geterror(), path, shown)}")
    try:
        if not out.open(path, spec):
            raise OSError(f"cannot write {shown}: {_scrub(out.geterror(), path, shown)}")
        if not out.write_image(pixels):
            raise OSError(f"cannot write {shown}: {_scrub(out.geterror(), path, shown)}")
    finally:
        out.close()


def write_exr(path, image, channel_names=None, attributes=None) -> Path:
    """Write a float image (H x W or H x W x C) as a 32-bit float EXR, atomically.

    ``channel_names`` (one per channel, e.g. ``("R", "G", "B", "albedo.R", ...)``) name the
    EXR's channels; by default OpenImageIO's (R, G, B, A, then channel4, ...; Y for one).
    ``attributes`` are extra header attributes, name to int (32-bit), float (stored as 32-bit
    float: OpenImageIO 3.2's Python binding writes no doubles) or str; None and "" are left out.
    """
    if Path(path).suffix.lower() != ".exr":
        raise ValueError(
            f"write_exr writes OpenEXR: {path} must end in .exr (use write_png for 8-bit PNG)"
        )
    pixels = np.asarray(image, dtype=np.float32)
    if pixels.ndim not in (2, 3):
        raise ValueError(
            f"cannot write a {pixels.ndim}-D array as an image: pass H x W or H x W x C"
        )
    for name, value in (attributes or {}).items():
        _header_value(name, value)  # a bad value fails before a temporary file exists
    return atomic_write(
        Path(path), lambda tmp: _write_oiio(tmp, pixels, "float", path, channel_names, attributes)
    )


def read_exr_attributes(path, *, prefix: str = "") -> dict:
    """The header attributes of an image file whose names start with ``prefix``, as plain
    Python values (ints, floats, strings, tuples), read through OpenImageIO."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image file not found: {path}")
    with _library_stderr() as chatter:
        inp = _open_input(path, chatter)
        try:
            return {a.name: a.value for a in inp.spec().extra_attribs if a.name.startswith(prefix)}
        finally:
            inp.close()


def write_png(path, image_srgb_01) -> Path:
    """Write an 8-bit PNG from values already encoded for display, in [0, 1], atomically."""
    pixels = (np.clip(np.asarray(image_srgb_01, dtype=np.float32), 0, 1) * 255 + 0.5).astype(
        np.uint8
    )
    return atomic_write(Path(path), lambda tmp: _write_oiio(tmp, pixels, "uint8", path))


def tonemap_srgb(image, *, exposure: float = 1.0) -> np.ndarray:
    """Linear HDR image to sRGB-encoded [0, 1] for viewing (plain exposure and clip)."""
    return linear_to_srgb(np.asarray(image, dtype=np.float32) * np.float32(exposure))


#: Largest PNG :func:`write_map_png` writes (a map times ``scale_px`` squared), pixels.
MAX_MAP_PIXELS = 1 << 28


def write_map_png(
    path,
    values,
    *,
    colormap: str | None = "inferno",
    vmin: float | None = None,
    vmax: float | None = None,
    scale_px: int = 1,
) -> Path:
    """A grayscale (``colormap=None``) or colour-mapped PNG of any 2-D map, for people.

    ``vmin``/``vmax`` default to the map's finite range; each value becomes a ``scale_px``-square
    block, so small tile maps stay visible.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(
            f"a map must be 2-D, got shape {values.shape}: pass H x W values "
            "(one per pixel or region)"
        )
    if values.size == 0:
        raise ValueError(f"the map is empty (shape {values.shape}): there is nothing to draw")
    if isinstance(scale_px, bool) or not isinstance(scale_px, (int, np.integer)) or scale_px < 1:
        raise ValueError(f"scale_px must be a positive integer, got {scale_px!r}")
    if values.size * int(scale_px) ** 2 > MAX_MAP_PIXELS:
        raise ValueError(
            f"a {values.shape[1]} x {values.shape[0]} map at scale_px {scale_px} "
            f"would be a PNG of more than {MAX_MAP_PIXELS:,} pixels: lower scale_px"
        )
    for name, bound in (("vmin", vmin), ("vmax", vmax)):
        if bound is not None and (isinstance(bound, (str, bool)) or not np.isfinite(bound)):
            raise ValueError(f"{name} must be a finite number or None, got {bound!r}")
    finite = values[np.isfinite(values)]
    if not finite.size:
        raise ValueError(
            "the map has no finite value (all NaN or infinite): there is nothing "
            "to draw; check what produced it"
        )
    lo = float(finite.min()) if vmin is None else float(vmin)
    hi = float(finite.max()) if vmax is None else float(vmax)
    if lo > hi:
        raise ValueError(
            f"vmin ({lo:g}) is above vmax ({hi:g}): swap them, or leave one out "
            "to take it from the map"
        )
    norm = np.clip((values - lo) / (hi - lo if hi > lo else 1.0), 0, 1)
    norm = np.nan_to_num(norm)
    if scale_px > 1:
        norm = np.kron(norm, np.ones((scale_px, scale_px)))
    if colormap is None:
        rgb = norm
    else:
        from matplotlib import colormaps

        rgb = colormaps[colormap](norm)[..., :3]
    return write_png(path, rgb)
