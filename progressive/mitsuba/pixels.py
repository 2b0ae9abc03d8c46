"""The Mitsuba renderer's per-pixel path: ``spp[i]`` samples for chosen pixels, which the
region-adaptive loop asks for (:meth:`PixelSampling.render_pixels`), deterministic for a seed.

A mixin of :class:`progressive.mitsuba.renderer.MitsubaRenderer`: it reads the renderer's scene,
film and integrator, and compiles its kernel once per renderer."""

from __future__ import annotations

import numpy as np

from progressive.mitsuba.backend import _dr, _mi
from progressive.mitsuba.lanes import MIN_LANES as _MIN_LANES
from progressive.mitsuba.lanes import STREAM_PIXELS as _STREAM_PIXELS
from progressive.mitsuba.lanes import aligned as _aligned
from progressive.mitsuba.lanes import seed_u32 as _seed_u32
from progressive.renderer import PassSums

# Samples per kernel launch in render_pixels: bounds the host-side arrays (index, spp and the
# per-sample RGB read back for the deterministic sum: about 30 bytes a sample) while staying far
# above the width that keeps all cores busy.
_MAX_SAMPLES_PER_LAUNCH = 1 << 22


class PixelSampling:
    """Per-pixel sampling for :class:`~progressive.mitsuba.renderer.MitsubaRenderer`."""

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
            raise ValueError(
                f"pixel_index and spp must be 1-D arrays of equal length, got "
                f"shapes {pix.shape} and {counts.shape}"
            )
        for name, arr in (("pixel_index", pix), ("spp", counts)):
            if arr.size and not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"{name} must hold integers, got dtype {arr.dtype}")
        n_pix = self.width * self.height
        if pix.size and (pix.min() < 0 or pix.max() >= n_pix):
            raise ValueError(
                f"pixel_index out of range [0, {n_pix}) (W={self.width}, H={self.height})"
            )
        if counts.size and counts.min() < 0:
            raise ValueError("spp must be >= 0 for every pixel")
        return pix.astype(np.int64), counts.astype(np.int64)

    def _render_pixels_u32(self, pixel_index, spp, seed_u32: int) -> PassSums:
        """render_pixels with the 32-bit sampler seed given directly (stream 0 = render_pass)."""
        if not self.filter_is_box and not self.treat_filter_as_box:
            raise ValueError(
                f"render_pixels needs a box reconstruction filter, but the film has "
                f'{self._film.rfilter().class_name()}: use <rfilter type="box"/> (as '
                f"default_scene_dict does) or MitsubaRenderer(..., treat_filter_as_box=True)"
            )
        pix, counts = self._check_pixels(pixel_index, spp)
        n_pix = self.width * self.height
        names = ["R", "G", "B"] + self._sample_channels()
        weighted = np.zeros(n_pix * len(names), np.float64)  # every channel of every pixel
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
                    self._pixels_jit(
                        pix[start:stop], counts[start:stop], chunk_seed, weighted, weight
                    )
                    start, chunk = stop, chunk + 1
        channels = weighted.reshape(self.height, self.width, len(names))
        features, extra = self._pick(names, channels)
        return PassSums(
            np.ascontiguousarray(channels[..., :3]),
            weight.reshape(self.height, self.width),
            features,
            extra,
        )

    def _sampler(self):
        if self._pixel_sampler is None:
            # Always independent: stratified samplers assume spp-sized strata per pixel.
            self._pixel_sampler = _mi().load_dict({"type": "independent"})
        return self._pixel_sampler

    def _trace(self, sampler, pixel, spp_f, active, border: int = 0):
        """One camera sample per lane (``render_sample`` of Mitsuba).

        ``pixel`` is a flat index into the frame, or, with ``border`` > 0, into the frame grown
        by ``border`` pixels on every side (an hdrfilm's ``sample_border``). Returns the
        radiance as RGB (times the ray weight), the sample's film position in pixels relative
        to the crop window, the integrator's AOV values, and alpha (1 where the ray hit
        something the integrator counts as valid, as in Mitsuba's film).
        """
        mi = _mi()
        dr = _dr()
        sensor = self.sensor
        width, height = self.width, self.height
        grid_w = width + 2 * border
        pos = mi.Vector2f(mi.Float(pixel % grid_w), mi.Float(pixel // grid_w))
        if border:
            pos = pos - border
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
            time, wavelength, pos * mi.ScalarVector2f(1.0 / width, 1.0 / height), aperture, active
        )
        # Texture filtering footprint shrinks with the pixel's sample count, as in render().
        ray.scale_differential(dr.rsqrt(spp_f))
        if self._is_ad:
            spec, valid, aovs, _state = self.integrator.sample(
                dr.ADMode.Primal, self.scene, sampler, ray, None, None, active
            )
        else:
            spec, valid, aovs = self._sampling_integrator().sample(
                self.scene, sampler, ray, sensor.get_medium(), active
            )
        spec = ray_weight * spec
        if mi.is_polarized:
            spec = mi.unpolarized_spectrum(spec)
        if mi.is_spectral:
            rgb = mi.spectrum_to_srgb(spec, ray.wavelengths, active)
        elif mi.is_monochromatic:
            rgb = mi.Color3f(spec[0])
        else:
            rgb = mi.Color3f(spec)
        alpha = dr.select(valid, mi.Float(1.0), mi.Float(0.0))
        return rgb, pos, aovs, alpha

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
            rgb, _pos, aovs, alpha = self._trace(sampler, pixel, mi.Float(lanes_spp), active)
            channels = [rgb.x, rgb.y, rgb.z] + self._extra_values(aovs, alpha)
            dr.eval(channels)
        # Summed here, not by dr.scatter_reduce: float atomics from Dr.Jit's threads land in a
        # different order every run, so the last bits of the sums would change (2e-7 on a
        # 256^2 frame). The lanes of one request entry are contiguous (np.repeat), so each
        # entry's run is reduced in a fixed order, in float64, then added to its pixel.
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        per_pixel = weighted.reshape(-1, len(channels))
        if np.unique(pix).size == pix.size:  # the usual case: each pixel listed once
            for c, ch in enumerate(channels):
                per_pixel[pix, c] += np.add.reduceat(ch.numpy()[:n], starts, dtype=np.float64)
        else:
            for c, ch in enumerate(channels):
                np.add.at(
                    per_pixel[:, c], pix, np.add.reduceat(ch.numpy()[:n], starts, dtype=np.float64)
                )
        np.add.at(weight, pix, counts.astype(np.float64))
        # Drop the sampler's references to this launch's graph.
        sampler.seed(0, 1)

    def _extra_values(self, aovs, alpha) -> list:
        """A sample's values for :attr:`extra_channels` (alpha first if the film has it)."""
        out = [alpha] if self.extra_channels[:1] == ("A",) else []
        return out + list(aovs)

    def _pixels_scalar(self, pix, counts, seed_u32, weighted, weight) -> None:
        """Scalar variants: one sample at a time from one random stream (the same estimator)."""
        sampler = self._sampler()
        sampler.seed(seed_u32, 1)
        stride = 3 + len(self._sample_channels())
        for p, c in zip(pix.tolist(), counts.tolist()):
            for _ in range(c):
                rgb, _pos, aovs, alpha = self._trace(sampler, p, float(c), True)
                values = [rgb[0], rgb[1], rgb[2]] + self._extra_values(aovs, alpha)
                weighted[stride * p : stride * (p + 1)] += [float(v) for v in values]
                weight[p] += 1.0
