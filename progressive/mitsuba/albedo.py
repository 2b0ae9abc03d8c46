"""The albedo AOV of a scene ("flat image"), through its own film and filter.

The paper's tests of its metrics (Tables 1-3) use "flat" images, "surfaces rendered assuming
an arbitrary uniform ambient light" [Rushmeier1995], as images that look more like the measured one than a
random image does; the reflectance at the first hit, rendered here with Mitsuba's ``aov``
integrator, is that image up to the ambient level (``metric_core.flat_image`` applies it).

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from progressive.mitsuba.backend import _mi
from progressive.mitsuba.lanes import seed_u32 as _seed_u32
from progressive.mitsuba.renderer import MitsubaRenderer
from progressive.mitsuba.scene import load_scene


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
    seed_arg = _seed_u32(seed) if mi.variant().startswith("scalar") else mi.UInt32(_seed_u32(seed))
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
