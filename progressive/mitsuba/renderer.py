"""Mitsuba 3 behind the :class:`~progressive.renderer.Renderer` boundary: passes as raw sums."""

from __future__ import annotations

import math
import os
from typing import Any, Mapping

import numpy as np

from progressive.mitsuba.backend import _dr, _mi
from progressive.mitsuba.scene import load_scene

from progressive.errors import FeaturesUnavailable
from progressive.renderer import PassSums

# Samples per kernel launch in render_pixels: bounds the host-side index arrays (8 bytes a
# sample) while staying far above the width that keeps all cores busy.
_MAX_SAMPLES_PER_LAUNCH = 1 << 24
_MIN_LANES = 4

# Stream tags that keep the random numbers of render_pixels apart from those of render_pass:
# with equal seeds and layouts they would otherwise draw identical samples.
_STREAM_PIXELS = 0x5EED_0001


# --------------------------------------------------------------------------------------------
# The renderer
# --------------------------------------------------------------------------------------------

def _seed_u32(seed: int, stream: int = 0) -> int:
    """A 32-bit sampler seed for a Python int seed and a stream tag.

    Mitsuba takes 32-bit seeds. Seeds already in range and stream 0 pass unchanged (so a pass
    matches ``integrator.render(seed=seed)``); anything else is hashed (splitmix64) so that large
    or negative seeds, and different streams, do not collide systematically.
    """
    seed = int(seed)
    if stream == 0 and 0 <= seed < 2**32:
        return seed
    z = (seed * 0x9E3779B97F4A7C15 + stream * 0xD1B54A32D192ED03 + 0x632BE59BD9B4E019)
    z &= 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return (z ^ (z >> 32)) & 0xFFFFFFFF


def _as_float(value) -> float:
    """A Python float from a Mitsuba scalar or size-1 JIT array."""
    try:
        return float(value)
    except TypeError:
        return float(np.asarray(value).ravel()[0])


def _aligned(array: np.ndarray, alignment: int = 64) -> np.ndarray:
    """A copy of a 1-D array whose buffer starts on an ``alignment``-byte boundary.

    Dr.Jit uses numpy buffers in place and emits aligned or unaligned loads depending on the
    address, which changes the kernel's hash: with a random address a kernel can compile twice.
    """
    itemsize = array.dtype.itemsize
    raw = np.empty(array.size + alignment // itemsize, dtype=array.dtype)
    skip = (-raw.ctypes.data % alignment) // itemsize
    out = raw[skip:skip + array.size]
    out[...] = array
    return out


#: Largest film a pass can hold: Dr.Jit sizes a wavefront with 32 bits, and a pass of one
#: sample per pixel is W x H lanes of several channels.
MAX_FILM_PIXELS = 1 << 26

#: Bytes per pixel the loop keeps (float64 sums, developed frames, prepared transforms).
_BYTES_PER_PIXEL = 200


def _physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):  # not POSIX
        return None


def check_film_size(width: int, height: int) -> None:
    """Refuse a film no pass can render (empty, too many pixels, or more than memory holds)."""
    if width < 1 or height < 1:
        raise ValueError(f"the film is {width} x {height} pixels: width and height must be at "
                         "least 1 (check the scene's film and its -D values)")
    pixels = width * height
    if pixels > MAX_FILM_PIXELS:
        raise ValueError(f"the film is {width} x {height} = {pixels:,} pixels, more than the "
                         f"{MAX_FILM_PIXELS:,} a pass can hold: lower width or height")
    memory = _physical_memory_bytes()
    if memory is not None and pixels * _BYTES_PER_PIXEL > memory // 2:
        raise ValueError(f"the film is {width} x {height} pixels: its sums and frames need about "
                         f"{pixels * _BYTES_PER_PIXEL / 2**30:.0f} GiB, more than half this "
                         f"machine's {memory / 2**30:.0f} GiB: lower width or height")


def _is_perceptual(integrator) -> bool:
    return bool(getattr(integrator, "_progressive_perceptual", False))


class MitsubaRenderer:
    """One Mitsuba scene and sensor, rendered in independent passes of raw sums.

    Implements :class:`progressive.renderer.Renderer`.

    Parameters
    ----------
    scene : mitsuba.Scene, str, path-like or dict
        Anything :func:`load_scene` accepts.
    sensor : int or mitsuba.Sensor
        The sensor, or its index in the scene.
    integrator : mitsuba.Integrator, optional
        Integrator for the passes; by default the scene's own. A ``perceptual`` integrator is
        replaced by the one it wraps.
    defines : dict of str to str, optional
        XML parameters, passed to :func:`load_scene`.
    treat_filter_as_box : bool
        Let :meth:`render_pixels` run with a non-box reconstruction filter, splatting every
        sample into its own pixel only (a slightly sharper result than :meth:`render_pass`).
        By default such a call raises ValueError.

    Attributes
    ----------
    width, height : int
        Size in pixels of the rendered image (the film's crop window).
    channels : int
        3 (RGB).
    fov_x_deg : float or None
        Horizontal field of view of the rendered image in degrees, None for sensors without one
        (orthographic, ...).
    variant : str
        The Mitsuba variant the scene was loaded with.
    filter_is_box : bool
        Whether the film's reconstruction filter is a box (then weights are sample counts).
    scene, sensor, integrator
        The Mitsuba objects used.
    """

    channels: int = 3

    def __init__(self, scene: Any, *, sensor: Any = 0, integrator: Any = None,
                 defines: Mapping[str, Any] | None = None,
                 treat_filter_as_box: bool = False) -> None:
        mi = _mi()
        self.variant: str = mi.variant()
        self.scene = load_scene(scene, defines=defines)
        sensors = self.scene.sensors()
        if isinstance(sensor, (int, np.integer)) and not isinstance(sensor, bool):
            if not 0 <= int(sensor) < len(sensors):
                raise ValueError(f"sensor index {sensor} out of range: the scene has "
                                 f"{len(sensors)} sensor(s)")
            self.sensor = sensors[int(sensor)]
        elif isinstance(sensor, mi.Sensor):
            self.sensor = sensor
        else:
            raise TypeError(f"sensor must be an index or a mitsuba.Sensor, got "
                            f"{type(sensor).__name__}")
        integ = self.scene.integrator() if integrator is None else integrator
        while integ is not None and _is_perceptual(integ):
            integ = integ.nested
        if integ is None:
            raise ValueError("the scene has no integrator: add one to the scene or pass "
                             "integrator=")
        if not isinstance(integ, mi.Integrator):
            raise TypeError(f"integrator must be a mitsuba.Integrator, got "
                            f"{type(integ).__name__}")
        self.integrator = integ
        self._is_ad = isinstance(integ, mi.CppADIntegrator)
        if not self._is_ad and not isinstance(integ, mi.SamplingIntegrator):
            raise ValueError(f"integrator {type(integ).__name__} is not a sampling integrator; "
                             f"per-pass rendering needs one (path, volpath, direct, aov, prb, ...)")

        film = self.sensor.film()
        self._film = film
        crop = film.crop_size()
        self.width, self.height = int(crop[0]), int(crop[1])
        check_film_size(self.width, self.height)
        self.filter_is_box: bool = bool(film.rfilter().is_box_filter())
        self.treat_filter_as_box = bool(treat_filter_as_box)
        self.fov_x_deg: float | None = self._fov_x_deg()
        self._sample_count = int(self.sensor.sampler().sample_count())
        self._exact_counts = self.sensor.sampler().class_name() == "IndependentSampler"
        self._pixel_sampler = None
        self._feature_integrator = None

    # -- geometry ------------------------------------------------------------------------

    def _fov_x_deg(self) -> float | None:
        mi = _mi()
        params = mi.traverse(self.sensor)
        if "x_fov" not in params:
            return None
        fov_full = _as_float(params["x_fov"])
        film = self._film
        size, crop, offset = film.size(), film.crop_size(), film.crop_offset()
        full_w = int(size[0])
        if int(crop[0]) == full_w:
            return fov_full
        # A crop window sees only part of the image plane: measure its angular extent.
        f = (full_w / 2) / math.tan(math.radians(fov_full) / 2)
        x0 = int(offset[0]) - full_w / 2
        x1 = x0 + int(crop[0])
        return math.degrees(math.atan(x1 / f) - math.atan(x0 / f))

    # -- full-frame passes ---------------------------------------------------------------

    @staticmethod
    def _check_spp(spp) -> int:
        if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1:
            raise ValueError(f"spp must be a positive integer, got {spp!r}")
        return int(spp)

    def _raw_sums(self) -> PassSums:
        """Read the film's raw block (R, G, B, [A], W, ...) into float64 sums."""
        bitmap = self._film.bitmap(raw=True)
        names = [field.name for field in bitmap.struct_()]
        # The numpy conversion waits for the kernel: on LLVM, render() returns before it ends.
        data = np.array(bitmap, copy=True)
        if data.ndim == 2:
            data = data[..., None]
        try:
            rgb = [names.index(c) for c in ("R", "G", "B")]
            w = names.index("W")
        except ValueError:
            raise ValueError(f"film channels {names} lack R, G, B or W: use an hdrfilm with "
                             f"pixel_format rgb or rgba") from None
        weighted = data[..., rgb].astype(np.float64)
        weight = data[..., w].astype(np.float64)
        features = None
        if self._feature_integrator is not None:
            # The aov integrator's channels, weighted by the same filter weights as R, G, B.
            idx = [names.index(f"albedo.{c}") for c in "RGB"] + \
                [names.index(f"nn.{c}") for c in "XYZ"]
            features = data[..., idx].astype(np.float64)
        return PassSums(weighted, weight, features)

    def enable_features(self) -> None:
        """Make every later :meth:`render_pass` return albedo and shading normal too.

        Mitsuba's ``aov`` integrator wraps the pass integrator, so the feature buffers come from
        the very camera samples of the colour, with the same per-pixel counts and filter weights
        (``PassSums.features``). Costs ~35% more per pass (measured on the Cornell box).

        Raises
        ------
        FeaturesUnavailable
            For a scene without shapes (no surface to take albedo and normal from), or an
            integrator the ``aov`` integrator cannot wrap (Python AD integrators).
        """
        mi = _mi()
        if not len(self.scene.shapes()):
            raise FeaturesUnavailable(
                "denoising needs the albedo and normal of visible surfaces, but the scene has no "
                "shapes: add geometry, or set denoise = \"none\"")
        if self._is_ad:
            raise FeaturesUnavailable(
                f"denoising needs feature buffers, which the {type(self.integrator).__name__} "
                "integrator cannot give: use a C++ integrator (path, volpath, direct), or set "
                "denoise = \"none\"")
        self._feature_integrator = mi.load_dict({
            "type": "aov", "aovs": "albedo:albedo,nn:sh_normal", "integrator": self.integrator})

    def render_pass(self, spp: int, seed: int) -> PassSums:
        """Render ``spp`` samples in every pixel with the given seed; return the raw sums.

        Parameters
        ----------
        spp : int
            Samples per pixel, >= 1. Exactly this many are taken, whatever earlier passes asked.
        seed : int
            Any Python int; distinct seeds (below 2**32) give statistically independent passes,
            the same seed the same pass.

        Returns
        -------
        PassSums
            ``weighted`` (H x W x 3): sum of filter weight times radiance; ``weight`` (H x W):
            sum of filter weights (the sample count with a box filter, spread over neighbours
            with a wider filter).
        """
        mi = _mi()
        spp = self._check_spp(spp)
        sampler = self.sensor.sampler()
        if not self._exact_counts:
            # Stratified-type samplers round sample counts (to squares, powers of two).
            probe = sampler.fork()
            probe.set_sample_count(spp)
            if int(probe.sample_count()) != spp:
                raise ValueError(f"the scene's {sampler.class_name()} rounds spp={spp} to "
                                 f"{probe.sample_count()}: use <sampler type=\"independent\"> "
                                 f"for exact per-pass counts")
        # An opaque seed keeps one compiled kernel for every seed.
        seed_arg = mi.UInt32(_seed_u32(seed)) if not self.variant.startswith("scalar") \
            else _seed_u32(seed)
        try:
            if self._is_ad:
                # Python AD integrators refuse develop=False but leave the raw block on the film.
                self.integrator.render(self.scene, self.sensor, seed=seed_arg, spp=spp,
                                       develop=True, evaluate=True)
            else:
                integ = self._feature_integrator or self.integrator
                integ.render(self.scene, self.sensor, seed=seed_arg, spp=spp, develop=False,
                             evaluate=True)
            if self.variant.startswith("scalar") and self.integrator.should_stop():
                # Mitsuba's own SIGINT handler cut the scalar render short (JIT kernels run to
                # their end): the film holds part of the pass, so the pass is abandoned.
                raise KeyboardInterrupt("the render was interrupted; the pass is incomplete")
            sums = self._raw_sums()
        finally:
            # The spp override sticks to the sensor's sampler; put the scene's count back so a
            # later plain mi.render(scene) is unaffected.
            if int(sampler.sample_count()) != self._sample_count:
                sampler.set_sample_count(self._sample_count)
        return sums

    # -- per-pixel sampling --------------------------------------------------------------

    def render_pixels(self, pixel_index: np.ndarray, spp: np.ndarray, seed: int) -> PassSums:
        """Render ``spp[i]`` samples for flat pixel index ``pixel_index[i]`` (``y * W + x``).

        Each sample is a camera ray through a uniformly random point of its pixel, traced by the
        integrator's ``sample()`` and added with weight 1 to its own pixel; that is exactly what
        :meth:`render_pass` does with a box filter. The kernel does not depend on which pixels or
        how many samples are asked, so it compiles once per renderer.

        Parameters
        ----------
        pixel_index : array of int, shape (n,)
            Flat pixel indices in ``[0, W*H)``; repeats add up.
        spp : array of int, shape (n,)
            Samples for each listed pixel, >= 0.
        seed : int
            Any Python int. The random numbers are independent of :meth:`render_pass`'s for
            every seed, and of other ``render_pixels`` seeds.

        Returns
        -------
        PassSums
            Full-frame sums; unlisted pixels (and zero-spp ones) are zero.

        Raises
        ------
        ValueError
            For malformed inputs, or a non-box reconstruction filter unless the renderer was
            made with ``treat_filter_as_box=True``.
        """
        return self._render_pixels_u32(pixel_index, spp, _seed_u32(seed, _STREAM_PIXELS))

    def _check_pixels(self, pixel_index, spp) -> tuple[np.ndarray, np.ndarray]:
        pix = np.asarray(pixel_index)
        counts = np.asarray(spp)
        if pix.ndim != 1 or counts.ndim != 1 or pix.shape != counts.shape:
            raise ValueError(f"pixel_index and spp must be 1-D arrays of equal length, got "
                             f"shapes {pix.shape} and {counts.shape}")
        for name, arr in (("pixel_index", pix), ("spp", counts)):
            if arr.size and not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"{name} must hold integers, got dtype {arr.dtype}")
        n_pix = self.width * self.height
        if pix.size and (pix.min() < 0 or pix.max() >= n_pix):
            raise ValueError(f"pixel_index out of range [0, {n_pix}) (W={self.width}, "
                             f"H={self.height})")
        if counts.size and counts.min() < 0:
            raise ValueError("spp must be >= 0 for every pixel")
        return pix.astype(np.int64), counts.astype(np.int64)

    def _render_pixels_u32(self, pixel_index, spp, seed_u32: int) -> PassSums:
        """render_pixels with the 32-bit sampler seed given directly (stream 0 = render_pass)."""
        if not self.filter_is_box and not self.treat_filter_as_box:
            raise ValueError(
                f"render_pixels needs a box reconstruction filter, but the film has "
                f"{self._film.rfilter().class_name()}: use <rfilter type=\"box\"/> (as "
                f"default_scene_dict does) or MitsubaRenderer(..., treat_filter_as_box=True)")
        pix, counts = self._check_pixels(pixel_index, spp)
        n_pix = self.width * self.height
        weighted = np.zeros(n_pix * 3, np.float64)
        weight = np.zeros(n_pix, np.float64)
        keep = counts > 0
        pix, counts = pix[keep], counts[keep]
        total = int(counts.sum())
        if total:
            if self.variant.startswith("scalar"):
                self._pixels_scalar(pix, counts, seed_u32, weighted, weight)
            else:
                # Cut into launches at pixel boundaries so host arrays stay bounded.
                ends = np.cumsum(counts)
                start = 0
                chunk = 0
                while start < len(pix):
                    base = ends[start - 1] if start else 0
                    stop = int(np.searchsorted(ends, base + _MAX_SAMPLES_PER_LAUNCH, "right"))
                    stop = max(stop, start + 1)
                    chunk_seed = seed_u32 if chunk == 0 else _seed_u32(seed_u32, chunk)
                    self._pixels_jit(pix[start:stop], counts[start:stop], chunk_seed,
                                     weighted, weight)
                    start, chunk = stop, chunk + 1
        return PassSums(weighted.reshape(self.height, self.width, 3),
                        weight.reshape(self.height, self.width))

    def _sampler(self):
        if self._pixel_sampler is None:
            # Always independent: stratified samplers assume spp-sized strata per pixel.
            self._pixel_sampler = _mi().load_dict({"type": "independent"})
        return self._pixel_sampler

    def _trace(self, sampler, pixel, spp_f, active):
        """Radiance of one camera sample per lane, as RGB (``render_sample`` of Mitsuba)."""
        mi = _mi()
        dr = _dr()
        sensor = self.sensor
        width, height = self.width, self.height
        pos = mi.Vector2f(mi.Float(pixel % width), mi.Float(pixel // width))
        pos = pos + sampler.next_2d(active)
        aperture = mi.Point2f(0.5)
        if sensor.needs_aperture_sample():
            aperture = sampler.next_2d(active)
        time = mi.Float(sensor.shutter_open())
        if sensor.shutter_open_time() > 0:
            time += sampler.next_1d(active) * sensor.shutter_open_time()
        wavelength = mi.Float(0.0)
        if mi.is_spectral:
            wavelength = sampler.next_1d(active)
        # Film positions are relative to the crop window, in [0, 1]^2.
        ray, ray_weight = sensor.sample_ray_differential(
            time, wavelength, pos * mi.ScalarVector2f(1.0 / width, 1.0 / height), aperture,
            active)
        # Texture filtering footprint shrinks with the pixel's sample count, as in render().
        ray.scale_differential(dr.rsqrt(spp_f))
        if self._is_ad:
            spec, _valid, _aovs, _state = self.integrator.sample(
                dr.ADMode.Primal, self.scene, sampler, ray, None, None, active)
        else:
            spec, _valid, _aovs = self.integrator.sample(
                self.scene, sampler, ray, sensor.get_medium(), active)
        spec = ray_weight * spec
        if mi.is_polarized:
            spec = mi.unpolarized_spectrum(spec)
        if mi.is_spectral:
            rgb = mi.spectrum_to_srgb(spec, ray.wavelengths, active)
        elif mi.is_monochromatic:
            rgb = mi.Color3f(spec[0])
        else:
            rgb = mi.Color3f(spec)
        return rgb

    def _pixels_jit(self, pix, counts, seed_u32, weighted, weight) -> None:
        mi = _mi()
        dr = _dr()
        lanes_pixel = np.repeat(pix, counts).astype(np.uint32)
        lanes_spp = np.repeat(counts, counts).astype(np.float32)
        n = int(lanes_pixel.size)
        # Dr.Jit compiles different kernels for wavefronts of 1 and 2 lanes (measured on 3.9.1),
        # so tiny requests are padded with masked-off lanes; the mask is in every launch to keep
        # a single kernel.
        n_lanes = max(n, _MIN_LANES)
        if n_lanes > n:
            lanes_pixel = np.concatenate([lanes_pixel, np.zeros(n_lanes - n, np.uint32)])
            lanes_spp = np.concatenate([lanes_spp, np.ones(n_lanes - n, np.float32)])
        sampler = self._sampler()
        # Opaque seed and data-dependent sizes only: the kernel hash is the same for every call.
        sampler.seed(dr.opaque(mi.UInt32, seed_u32), n_lanes)
        lanes_pixel, lanes_spp = _aligned(lanes_pixel), _aligned(lanes_spp)
        pixel = mi.UInt32(lanes_pixel)
        active = dr.arange(mi.UInt32, n_lanes) < dr.opaque(mi.UInt32, n)
        with dr.suspend_grad():
            rgb = self._trace(sampler, pixel, mi.Float(lanes_spp), active)
            n_pix = self.width * self.height
            acc = dr.zeros(mi.Float, n_pix * 3)
            acc_w = dr.zeros(mi.Float, n_pix)
            for c in range(3):
                dr.scatter_reduce(dr.ReduceOp.Add, acc, rgb[c], pixel * 3 + c, active)
            dr.scatter_reduce(dr.ReduceOp.Add, acc_w, mi.Float(1.0), pixel, active)
            dr.eval(acc, acc_w)
        weighted += acc.numpy().astype(np.float64)
        weight += acc_w.numpy().astype(np.float64)
        # Drop the sampler's references to this launch's graph.
        sampler.seed(0, 1)

    def _pixels_scalar(self, pix, counts, seed_u32, weighted, weight) -> None:
        """Scalar variants: one sample at a time from one random stream (the same estimator)."""
        sampler = self._sampler()
        sampler.seed(seed_u32, 1)
        for p, c in zip(pix.tolist(), counts.tolist()):
            for _ in range(c):
                rgb = self._trace(sampler, p, float(c), True)
                weighted[3 * p:3 * p + 3] += [float(rgb[0]), float(rgb[1]), float(rgb[2])]
                weight[p] += 1.0

    def __repr__(self) -> str:
        return (f"MitsubaRenderer({self.width}x{self.height}, variant={self.variant!r}, "
                f"integrator={type(self.integrator).__name__}, "
                f"filter_is_box={self.filter_is_box}, fov_x_deg={self.fov_x_deg})")


# --------------------------------------------------------------------------------------------
# Albedo ("flat image")
# --------------------------------------------------------------------------------------------

def render_albedo(scene: Any, *, sensor: int = 0, spp: int = 16, seed: int = 0) -> np.ndarray:
    """The albedo AOV (surface reflectance at the first hit), H x W x 3 float32.

    Rendered with Mitsuba's ``aov`` integrator (``albedo:albedo``) through the scene's film and
    filter; escaped rays give 0.

    Parameters
    ----------
    scene : mitsuba.Scene, str, path-like or dict
        Anything :func:`load_scene` accepts.
    sensor : int
        Sensor index.
    spp : int
        Samples per pixel.
    seed : int
        Sampler seed.
    """
    mi = _mi()
    loaded = load_scene(scene)
    spp = MitsubaRenderer._check_spp(spp)
    sensors = loaded.sensors()
    if not 0 <= int(sensor) < len(sensors):
        raise ValueError(f"sensor index {sensor} out of range: the scene has {len(sensors)}")
    sens = sensors[int(sensor)]
    integ = mi.load_dict({"type": "aov", "aovs": "albedo:albedo"})
    sampler = sens.sampler()
    count = int(sampler.sample_count())
    seed_arg = _seed_u32(seed) if mi.variant().startswith("scalar") \
        else mi.UInt32(_seed_u32(seed))
    try:
        integ.render(loaded, sens, seed=seed_arg, spp=spp)
        bitmap = sens.film().bitmap(raw=False)
        names = [field.name for field in bitmap.struct_()]
        data = np.array(bitmap, copy=True)
    finally:
        if int(sampler.sample_count()) != count:
            sampler.set_sample_count(count)
    idx = [names.index(f"albedo.{c}") for c in "RGB"]
    return np.ascontiguousarray(data[..., idx], dtype=np.float32)


