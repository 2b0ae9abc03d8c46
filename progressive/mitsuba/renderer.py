"""Mitsuba 3 behind the :class:`~progressive.renderer.Renderer` boundary: passes as raw sums."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from progressive.errors import FeaturesUnavailable
from progressive.mitsuba.backend import _dr, _mi, check_llvm_variant
from progressive.mitsuba.lanes import STREAM_REPLACED as _STREAM_REPLACED
from progressive.mitsuba.lanes import STREAM_SPLAT as _STREAM_SPLAT
from progressive.mitsuba.lanes import STREAM_SUBPASS as _STREAM_SUBPASS
from progressive.mitsuba.lanes import STREAM_UNALIGNED as _STREAM_UNALIGNED
from progressive.mitsuba.lanes import as_float as _as_float
from progressive.mitsuba.lanes import (
    check_film_size,
    native_blocks_keep_pixels,
)
from progressive.mitsuba.lanes import powers_of_two as _powers_of_two
from progressive.mitsuba.lanes import seed_u32 as _seed_u32
from progressive.mitsuba.pixels import PixelSampling
from progressive.mitsuba.scene import check_sensor_finite, load_scene
from progressive.mitsuba.splat import splat_pass
from progressive.renderer import PassSums, RunningSum

# --------------------------------------------------------------------------------------------
# The renderer
# --------------------------------------------------------------------------------------------


def _is_perceptual(integrator) -> bool:
    return bool(getattr(integrator, "_progressive_perceptual", False))


class MitsubaRenderer(PixelSampling):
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
    film_format : str
        ``"rgb"``, or ``"luminance"`` for a film with pixel_format ``luminance`` (written as Y).
    extra_channels : tuple of str
        The film's other channels, kept as sums in :attr:`PassSums.extra`: ``A`` for an alpha
        film, then the integrator's AOVs (``albedo.R``, ``nested.X``, ...).
    fov_x_deg : float or None
        Horizontal field of view of the rendered image in degrees, None for sensors without one
        (orthographic, ...).
    variant : str
        The Mitsuba variant the scene was loaded with.
    filter_is_box : bool
        Whether the film's reconstruction filter is a box (then weights are sample counts).
    scene, sensor, integrator
        The Mitsuba objects used.
    sampler_name : str
        Class of the sensor's sampler (``IndependentSampler``, ``StratifiedSampler``, ...).
    sampler_replaced : bool
        True for any sampler but the independent one: every pass then draws independent
        uniform samples instead (said once as a RuntimeWarning, and in ``notes``).
    notes : list of str
        What the renderer does differently from the scene, decided here, before any pass.
    perceptual : mitsuba.Integrator or None
        The scene's own ``perceptual`` integrator, if it has one (its nested one renders).
    """

    channels: int = 3

    def __init__(
        self,
        scene: Any,
        *,
        sensor: Any = 0,
        integrator: Any = None,
        defines: Mapping[str, Any] | None = None,
        treat_filter_as_box: bool = False,
    ) -> None:
        mi = _mi()
        self.variant: str = mi.variant()
        check_llvm_variant(self.variant)
        self.scene = load_scene(scene, defines=defines)
        sensors = self.scene.sensors()
        if isinstance(sensor, (int, np.integer)) and not isinstance(sensor, bool):
            if not 0 <= int(sensor) < len(sensors):
                raise ValueError(
                    f"sensor index {sensor} out of range: the scene has {len(sensors)} sensor(s)"
                )
            self.sensor = sensors[int(sensor)]
        elif isinstance(sensor, mi.Sensor):
            self.sensor = sensor
        else:
            raise TypeError(
                f"sensor must be an index or a mitsuba.Sensor, got {type(sensor).__name__}"
            )
        check_sensor_finite(self.sensor)
        integ = self.scene.integrator() if integrator is None else integrator
        #: The scene's outermost ``perceptual`` integrator (its ``preset`` and ``overrides`` are
        #: settings for the loop), or None.
        self.perceptual = integ if integ is not None and _is_perceptual(integ) else None
        while integ is not None and _is_perceptual(integ):
            integ = integ.nested
        if integ is None:
            raise ValueError(
                "the scene has no integrator: add one to the scene or pass integrator="
            )
        if not isinstance(integ, mi.Integrator):
            raise TypeError(f"integrator must be a mitsuba.Integrator, got {type(integ).__name__}")
        self.integrator = integ
        self._is_ad = isinstance(integ, mi.CppADIntegrator)
        if not self._is_ad and not isinstance(integ, mi.SamplingIntegrator):
            raise ValueError(
                f"integrator {type(integ).__name__} is not a sampling integrator; "
                f"per-pass rendering needs one (path, volpath, direct, aov, prb, ...)"
            )

        #: What this renderer does differently from the scene, one sentence each (also in the
        #: result's ``notes`` and the JSON sidecar).
        self.notes: list[str] = []
        film = self.sensor.film()
        self._film = film
        crop = film.crop_size()
        self.width, self.height = int(crop[0]), int(crop[1])
        check_film_size(self.width, self.height)
        self.filter_is_box: bool = bool(film.rfilter().is_box_filter())
        self.treat_filter_as_box = bool(treat_filter_as_box)
        self.fov_x_deg: float | None = self._fov_x_deg()
        self.film_format, self.extra_channels = self._film_channels(mi)
        self._sample_count = int(self.sensor.sampler().sample_count())
        self.sampler_name: str = self.sensor.sampler().class_name()
        self._pixel_sampler = None
        self._feature_integrator = None
        self.sampler_replaced: bool = self.sampler_name != "IndependentSampler"
        if self.sampler_replaced:
            self._replace_sampler()

    def _film_channels(self, mi) -> tuple[str, tuple[str, ...]]:
        """How the output stores the colour, and the film's other channels, before any pass.

        The raw block is always R, G, B, [A], W, then the integrator's AOVs (an ``aov`` or
        ``moment`` integrator's); all but W are kept as sums. A luminance film (``y``, ``ya``)
        is written as one Y channel; any other colour format (``xyz``, ...) as RGB, with a note.
        """
        alpha = bool(mi.has_flag(self._film.flags(), mi.FilmFlags.Alpha))
        extra = (("A",) if alpha else ()) + tuple(str(n) for n in self.integrator.aov_names())
        # The film's colour channels (1: luminance, 3: RGB or XYZ), from its channel count.
        if int(self._film.base_channels_count()) - alpha == 1:
            return "luminance", extra
        # Whether three channels are RGB or XYZ, which only this note needs, Mitsuba 3.9 says
        # in the film's description alone: it has no getter for the pixel format, and the
        # film's bitmap (whose pixel_format() would say) exists only after prepare(), which
        # allocates a film-sized block.
        fmt = "rgb"
        for line in str(self._film).splitlines():
            if line.strip().startswith("pixel_format"):
                fmt = line.split("=", 1)[1].strip().rstrip(",").strip()
        if fmt not in ("rgb", "rgba"):
            self.notes.append(
                f"the film's pixel_format {fmt!r} is written as RGB (the stop "
                f"rule and the output are RGB)"
            )
        return "rgb", extra

    def _replace_sampler(self) -> None:
        """Decide, before the first pass, how a non-independent sampler is rendered.

        Stratified, multijitter, orthogonal and low-discrepancy samplers round a pass's sample
        count (to squares, products, squares of primes, powers of four), and their samples are
        stratified within one pass only: split over many passes they are not one stratified
        set, and their error does not fall as 1/sqrt(N), which the stop rule's estimator assumes
        (the change between frames predicts the remaining error only for independent samples).
        So every pass draws independent uniform samples over each pixel, with the scene's
        filter, instead: the same estimator of the same image, with per-pass seeds.
        """
        note = (
            f"the scene's {self.sampler_name} is replaced by independent uniform samples "
            f"(same image in expectation, per-pass seeds): its strata cannot be split "
            f"into progressive passes, and the stop rule assumes independent samples; use "
            f'<sampler type="independent"> to silence this'
        )
        self.notes.append(note)
        warnings.warn(note, RuntimeWarning, stacklevel=3)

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
            raise ValueError(
                f"film channels {names} lack R, G, B or W: use an hdrfilm with "
                f"pixel_format rgb or rgba"
            ) from None
        weighted = data[..., rgb].astype(np.float64)
        weight = data[..., w].astype(np.float64)
        features, extra = self._pick(names, data)
        return PassSums(weighted, weight, features, extra)

    def _sampling_integrator(self):
        """The integrator whose ``sample()``/``render()`` makes the passes: the scene's, or the
        ``aov`` wrapper that adds the denoiser's features (:meth:`enable_features`)."""
        return self._feature_integrator if self._feature_integrator is not None else self.integrator

    def _sample_channels(self) -> list[str]:
        """Names of the values :meth:`_trace` gives per sample after R, G, B (see
        :meth:`_extra_values`): alpha if the film has it, then the sampling integrator's AOVs."""
        alpha = ["A"] if self.extra_channels[:1] == ("A",) else []
        return alpha + [str(n) for n in self._sampling_integrator().aov_names()]

    def _pick(self, names, data) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The features and the extra channels, as float64 sums, from channels named ``names``.

        An AOV of the scene's integrator is found under its own name or, once the feature
        wrapper nests it, under the wrapper's prefix (``<prefix>.albedo.R``).
        """

        def index(name):
            if name in names:
                return names.index(name)
            hits = [i for i, n in enumerate(names) if n.endswith("." + name)]
            if len(hits) != 1:
                raise ValueError(f"channel {name!r} is not among the film's {names}")
            return hits[0]

        features = None
        if self._feature_integrator is not None:
            # The aov integrator's channels, weighted by the same filter weights as R, G, B.
            idx = [index(f"albedo.{c}") for c in "RGB"] + [index(f"nn.{c}") for c in "XYZ"]
            features = data[..., idx].astype(np.float64)
        extra = None
        if self.extra_channels:
            extra = data[..., [index(n) for n in self.extra_channels]].astype(np.float64)
        return features, extra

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
                'shapes: add geometry, or set denoise = "none"'
            )
        if self._is_ad:
            raise FeaturesUnavailable(
                f"denoising needs feature buffers, which the {type(self.integrator).__name__} "
                "integrator cannot give: use a C++ integrator (path, volpath, direct), or set "
                'denoise = "none"'
            )
        self._feature_integrator = mi.load_dict(
            {"type": "aov", "aovs": "albedo:albedo,nn:sh_normal", "integrator": self.integrator}
        )

    def render_pass(self, spp: int, seed: int) -> PassSums:
        """Render ``spp`` samples in every pixel with the given seed; return the raw sums.

        Parameters
        ----------
        spp : int
            Samples per pixel, >= 1. Exactly this many are taken, whatever earlier passes asked.
        seed : int
            Any Python int; distinct seeds (below 2**32) give statistically independent passes,
            the same seed the same pass, bit for bit, with any reconstruction filter (on the
            LLVM variants; with a box filter on every variant). With a box filter and the
            scene's independent sampler a pass of a power-of-two spp is
            ``integrator.render(seed=seed)``'s; with any other filter
            (:mod:`progressive.mitsuba.splat`) it is the same estimator with its own random
            numbers.

        Returns
        -------
        PassSums
            ``weighted`` (H x W x 3): sum of filter weight times radiance; ``weight`` (H x W):
            sum of filter weights (the sample count with a box filter, spread over neighbours
            with a wider filter).
        """
        spp = self._check_spp(spp)
        if not self.filter_is_box and (self.sampler_replaced or self.variant.startswith("llvm")):
            # A wider filter: Mitsuba's splats of neighbouring pixels race (float32 atomics from
            # different threads), so the pass is traced, then splatted in classes of tiles
            # whose reach never meets (progressive.mitsuba.splat): bit-reproducible on the
            # LLVM backend, whose work blocks it is laid out for, with an independent sampler
            # and its own seeds (the same estimator as render()). Scalar and CUDA variants keep
            # Mitsuba's own render for the scene's independent sampler.
            stream = _STREAM_REPLACED if self.sampler_replaced else _STREAM_SPLAT
            return splat_pass(self, spp, _seed_u32(seed, stream))
        if self.sampler_replaced:
            # Box filter: per-pixel sampling of every pixel is the same estimator, and its sum
            # is deterministic.
            n_pix = self.width * self.height
            return self._render_pixels_u32(
                np.arange(n_pix), np.full(n_pix, spp), _seed_u32(seed, _STREAM_REPLACED)
            )
        # A pass of 2^a + 2^b + ... samples is rendered as one native call per power of two.
        # Mitsuba accumulates samples with float32 atomic adds; with a power-of-two spp all
        # samples of a pixel fall in one of Dr.Jit's (power-of-two) work blocks, so one thread
        # adds them in a fixed order, and with a box filter the pass is bit-reproducible. Any
        # other spp lets two threads race on the pixels that straddle a block boundary, and the
        # last bits of the sum (6e-8 relative) change from run to run.
        total = RunningSum()
        n_pix = self.width * self.height
        for i, part in enumerate(_powers_of_two(spp)):
            part_seed = seed if i == 0 else _seed_u32(seed, _STREAM_SUBPASS + i)
            if (
                self.filter_is_box
                and self.variant.startswith("llvm")
                and not native_blocks_keep_pixels(n_pix, part, _dr().thread_count())
            ):
                # A small frame whose pixel count Dr.Jit's blocks do not divide: per-pixel
                # sampling (the same estimator), summed in a fixed order, instead.
                sums = self._render_pixels_u32(
                    np.arange(n_pix), np.full(n_pix, part), _seed_u32(part_seed, _STREAM_UNALIGNED)
                )
            else:
                sums = self.native_pass(part, part_seed)
            total.add(sums)
        return total.total

    def native_pass(self, spp: int, seed: int) -> PassSums:
        """One ``integrator.render`` call of ``spp`` samples with the scene's own sampler and
        Mitsuba's own film splatting (the baseline that :meth:`render_pass` makes exact
        through non-box filters; ``benchmarks/exact_passes.py`` compares them)."""
        mi = _mi()
        sampler = self.sensor.sampler()
        # An opaque seed keeps one compiled kernel for every seed.
        seed_arg = (
            mi.UInt32(_seed_u32(seed)) if not self.variant.startswith("scalar") else _seed_u32(seed)
        )
        try:
            if self._is_ad:
                # Python AD integrators refuse develop=False but leave the raw block on the film.
                self.integrator.render(
                    self.scene, self.sensor, seed=seed_arg, spp=spp, develop=True, evaluate=True
                )
            else:
                integ = self._feature_integrator or self.integrator
                integ.render(
                    self.scene, self.sensor, seed=seed_arg, spp=spp, develop=False, evaluate=True
                )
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

    def __repr__(self) -> str:
        return (
            f"MitsubaRenderer({self.width}x{self.height}, variant={self.variant!r}, "
            f"integrator={type(self.integrator).__name__}, "
            f"filter_is_box={self.filter_is_box}, fov_x_deg={self.fov_x_deg})"
        )
