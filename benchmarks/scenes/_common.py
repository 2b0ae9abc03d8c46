"""Building blocks of the suite's scene dicts: sensor, integrator, materials, shapes, lights.

Transforms are ``mi.ScalarTransform4f`` from :func:`progressive.mitsuba.mitsuba_module` (which picks
the variant first), so nothing here imports Mitsuba itself. Coordinates are metres, y up.
"""

from __future__ import annotations

import math

import numpy as np

from progressive import mitsuba as _adapter

#: The camera views of every scene (the paper's left, middle and right views).
VIEWS = ("left", "middle", "right")

#: Default ``path`` depth of each scene (``max_depth`` variant None).
#: The closed rooms interreflect strongly (depth 8 loses 3% of the indirectly lit room's light,
#: 12 under 1%, at no measurable cost: Russian roulette from depth 5 ends most paths earlier).
DEFAULT_MAX_DEPTH = {
    "downlights": 12, "wall_washers": 12, "indirect_fluorescent": 12, "cornell_box": 8,
    "textured": 8, "glossy_metal": 8, "dim": 12, "caustic": 12, "thin_wires": 8,
}

#: Samples per pixel written into the sampler (renderers pass their own).
SAMPLER_SPP = 16


def mi():
    """Mitsuba with a variant set."""
    return _adapter.mitsuba_module()


def T():
    """An identity ``mi.ScalarTransform4f``."""
    return mi().ScalarTransform4f()


def check_size(width, height) -> tuple[int, int]:
    for label, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{label} must be a positive integer, got {v!r}")
    return int(width), int(height)


def check_variant(name: str, view: str, camera_shift_frac, max_depth) -> int:
    """Validate the common variants; return the effective path depth."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    if isinstance(camera_shift_frac, bool) or not isinstance(camera_shift_frac, (int, float)) \
            or not math.isfinite(camera_shift_frac):
        raise ValueError(f"camera_shift_frac must be a finite number, got {camera_shift_frac!r}")
    if max_depth is None:
        return DEFAULT_MAX_DEPTH[name]
    if isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer)) \
            or max_depth < 1:
        raise ValueError(f"max_depth must be a positive integer or None, got {max_depth!r}")
    return int(max_depth)


def _normalise(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _rotate_about(v, axis, deg) -> np.ndarray:
    """Rodrigues rotation of vector ``v`` about unit ``axis`` by ``deg`` degrees."""
    v, k = np.asarray(v, float), _normalise(axis)
    t = math.radians(deg)
    return v * math.cos(t) + np.cross(k, v) * math.sin(t) + k * np.dot(k, v) * (1 - math.cos(t))


def camera(width: int, height: int, *, origin, target, fov_x_deg: float, view: str = "middle",
           view_mode: str = "orbit", view_deg: float = 6.0, camera_shift_frac: float = 0.0,
           up=(0.0, 1.0, 0.0)) -> dict:
    """A perspective sensor (``fov_axis = "x"``) with box-filtered ``hdrfilm`` and sampler.

    ``view`` turns the camera ``view_deg`` to the viewer's left (``"left"``) or right: by
    panning about the origin (``view_mode="pan"``, the room) or by orbiting the origin about the
    target (``"orbit"``). ``camera_shift_frac`` then translates origin and target to the right
    by that fraction of the view's width at the target distance.
    """
    origin, target, up = (np.asarray(x, float) for x in (origin, target, up))
    sign = {"left": 1.0, "middle": 0.0, "right": -1.0}[view]
    if sign:
        if view_mode == "pan":
            target = origin + _rotate_about(target - origin, up, sign * view_deg)
        else:
            # Orbiting to the left means moving the camera to the right around the target.
            origin = target + _rotate_about(origin - target, up, -sign * view_deg)
    if camera_shift_frac:
        d = target - origin
        dist = float(np.linalg.norm(d))
        right = _normalise(np.cross(d, up))
        span = 2.0 * dist * math.tan(math.radians(fov_x_deg) / 2.0)
        offset = right * (camera_shift_frac * span)
        origin, target = origin + offset, target + offset
    return {
        "type": "perspective",
        "fov": float(fov_x_deg),
        "fov_axis": "x",
        "near_clip": 0.01,
        "far_clip": 100.0,
        "to_world": T().look_at(origin=origin.tolist(), target=target.tolist(), up=up.tolist()),
        "film": {
            "type": "hdrfilm", "width": int(width), "height": int(height),
            "rfilter": {"type": "box"}, "pixel_format": "rgb", "component_format": "float32",
        },
        "sampler": {"type": "independent", "sample_count": SAMPLER_SPP},
    }


def integrator(max_depth: int) -> dict:
    return {"type": "path", "max_depth": int(max_depth)}


def rgb(value) -> dict:
    if np.isscalar(value):
        value = [float(value)] * 3
    return {"type": "rgb", "value": [float(x) for x in value]}


def diffuse(albedo) -> dict:
    """A Lambertian BSDF, reflecting on both sides (walls need not be oriented)."""
    return {"type": "twosided", "material": {"type": "diffuse", "reflectance": rgb(albedo)}}


def rectangle(center, normal, half_u: float, half_v: float, bsdf: dict, *, up=None,
              emitter: dict | None = None) -> dict:
    """A rectangle of half-sizes ``half_u`` x ``half_v`` facing ``normal``.

    ``up`` orients the rectangle's v axis (default: +y, or +z for a horizontal rectangle).
    An area emitter on it emits on the ``normal`` side only.
    """
    center, normal = np.asarray(center, float), _normalise(normal)
    if up is None:
        up = (0.0, 0.0, 1.0) if abs(normal[1]) > 0.9 else (0.0, 1.0, 0.0)
    shape = {
        "type": "rectangle",
        "to_world": T().look_at(origin=center.tolist(), target=(center + normal).tolist(),
                                up=list(up)).scale([half_u, half_v, 1.0]),
        "bsdf": bsdf,
    }
    if emitter is not None:
        shape["emitter"] = emitter
    return shape


def box(center, half, bsdf: dict, *, rotate_axis=None, rotate_deg: float = 0.0) -> dict:
    """An axis-aligned cube of half-sizes ``half`` (optionally rotated about its centre)."""
    t = T().translate([float(x) for x in center])
    if rotate_axis is not None and rotate_deg:
        t = t.rotate([float(x) for x in rotate_axis], float(rotate_deg))
    return {"type": "cube", "to_world": t.scale([float(x) for x in half]), "bsdf": bsdf}


def sphere(center, radius: float, bsdf: dict | None = None, *,
           emitter: dict | None = None) -> dict:
    shape = {"type": "sphere", "center": [float(x) for x in center], "radius": float(radius)}
    if bsdf is not None:
        shape["bsdf"] = bsdf
    if emitter is not None:
        shape["emitter"] = emitter
    return shape


def area(radiance) -> dict:
    return {"type": "area", "radiance": rgb(radiance)}


def spot(position, target, intensity, *, cutoff_deg: float, beam_deg: float) -> dict:
    """A Mitsuba ``spot`` emitter at ``position`` aimed at ``target`` (intensity in W/sr)."""
    position, target = np.asarray(position, float), np.asarray(target, float)
    d = _normalise(target - position)
    up = (1.0, 0.0, 0.0) if abs(d[0]) < 0.9 else (0.0, 0.0, 1.0)
    return {
        "type": "spot",
        "to_world": T().look_at(origin=position.tolist(), target=target.tolist(), up=list(up)),
        "intensity": rgb(intensity),
        "cutoff_angle": float(cutoff_deg),
        "beam_width": float(beam_deg),
    }
