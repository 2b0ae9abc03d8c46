"""Measurement steps that several benchmarks share: scenes to renderers, the denoiser's guides,
true error without the reference's own noise, the JOD oracle's interpolation, ladders of spp.
"""

from __future__ import annotations

import math

import numpy as np

from progressive import mitsuba as adapter


def renderer(name: str, **scene_kw):
    """A :class:`progressive.mitsuba.MitsubaRenderer` of suite scene ``name``
    (:func:`benchmarks.scenes.scene_dict` with ``scene_kw``: width, height, view, ...)."""
    from benchmarks.scenes import scene_dict

    adapter.select_variant("auto")
    return adapter.MitsubaRenderer(adapter.load_scene(scene_dict(name, **scene_kw)))


def render_features(renderer, spp: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Albedo and shading normal of the first hit (``aov`` integrator), H x W x 3 each: OIDN's
    guides at ``spp``, rendered apart from the frame (their own ``seed``)."""
    mi = adapter.mitsuba_module()
    integ = mi.load_dict({"type": "aov", "aovs": "albedo:albedo,nn:sh_normal"})
    sensor = renderer.sensor
    sampler = sensor.sampler()
    count = int(sampler.sample_count())
    try:
        integ.render(renderer.scene, sensor, seed=mi.UInt32(seed & 0xFFFFFFFF), spp=spp)
        bitmap = sensor.film().bitmap(raw=False)
        names = [f.name for f in bitmap.struct_()]
        data = np.array(bitmap, copy=True)
    finally:
        sampler.set_sample_count(count)
    albedo = data[..., [names.index(f"albedo.{c}") for c in "RGB"]]
    normal = data[..., [names.index(f"nn.{c}") for c in "XYZ"]]
    return (
        np.ascontiguousarray(np.clip(albedo, 0, 1), np.float32),
        np.ascontiguousarray(np.clip(normal, -1, 1), np.float32),
    )


def debias(measured: float, residual: float) -> float:
    """The true error of an image from its error against a noisy reference: error energies of
    independent noise add, ``measured^2 = true^2 + residual^2``, with ``residual`` the
    reference's own error (half its halves' difference, :mod:`benchmarks.references`)."""
    # x * x, not x ** 2: the product is correctly rounded, libm's pow() is not always.
    return math.sqrt(max(measured * measured - residual * residual, 0.0))


def crossing_spp(points, target: float) -> float | None:
    """The spp at which a curve of ``(spp, JOD)`` points, in rising spp, first reaches
    ``target``: linear in log2(spp) between the two points around it; the first spp when it
    starts there, None when it never gets there (the uniform JOD oracle)."""
    points = sorted((int(n), float(j)) for n, j in points)
    if not points:
        return None
    if points[0][1] >= target:
        return float(points[0][0])
    for (n0, j0), (n1, j1) in zip(points, points[1:]):
        if j1 >= target:
            t = (target - j0) / (j1 - j0)
            return float(2 ** (math.log2(n0) + t * (math.log2(n1) - math.log2(n0))))
    return None


def doubling(start: int, top: int) -> tuple[int, ...]:
    """``start, 2 start, 4 start, ...`` up to ``top`` (included when on the ladder)."""
    rungs, n = [], int(start)
    while n <= top:
        rungs.append(n)
        n *= 2
    return tuple(rungs)


def fmt(value, spec: str = "{:.2f}") -> str:
    """``value`` in a table cell: ``spec`` formatted, "–" for None."""
    return "–" if value is None else spec.format(value)
