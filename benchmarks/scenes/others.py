"""The suite's scenes beyond the paper's room: Cornell box, textures, glossy metals, low light,
a caustic. Each ``build_*`` documents what is in its scene, why it is in the suite and what is
hard about it.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from progressive import mitsuba as _adapter

from . import _common as c

#: Orbit of the left and right views of these scenes, degrees.
VIEW_ORBIT_DEG = 6.0


def _scene(name: str, width: int, height: int, *, view: str, camera_shift_frac: float,
           max_depth, origin, target, fov_x_deg: float, view_mode: str = "orbit") -> dict:
    width, height = c.check_size(width, height)
    depth = c.check_variant(name, view, camera_shift_frac, max_depth)
    return {
        "type": "scene",
        "integrator": c.integrator(depth),
        "sensor": c.camera(width, height, origin=origin, target=target, fov_x_deg=fov_x_deg,
                           view=view, view_mode=view_mode, view_deg=VIEW_ORBIT_DEG,
                           camera_shift_frac=camera_shift_frac),
    }


# --------------------------------------------------------------------------------------------

def build_cornell_box(width: int, height: int, *, view: str = "middle",
                      camera_shift_frac: float = 0.0, max_depth=None) -> dict:
    """Mitsuba's Cornell box (``mi.cornell_box()``, via ``default_scene_dict``).

    Red and green side walls, white floor, ceiling and back, two boxes, a square area light in
    the ceiling. The camera is the original one (at z = 3.9 looking down -z) with its vertical
    field of view kept and ``fov_axis = "x"``, so any aspect ratio shows the whole box; the suite
    size is square (96 x 96), the box's own aspect, where the horizontal fov is the original
    39.3 deg.

    Why: the standard smoke test of a path tracer and the scene the project's README measures
    its estimator on; lit mostly directly by one area light, with colour bleeding. Easy.
    """
    width, height = c.check_size(width, height)
    depth = c.check_variant("cornell_box", view, camera_shift_frac, max_depth)
    base = _adapter.default_scene_dict(max(width, height))
    # The original fov is along the smaller axis; keep the box's vertical extent.
    fov_x = _adapter.fov_x_deg_from_axis(base["sensor"]["fov"], "y", width, height)
    scene = {
        "type": "scene",
        "integrator": c.integrator(depth),
        "sensor": c.camera(width, height, origin=(0.0, 0.0, 3.9), target=(0.0, 0.0, 0.0),
                           fov_x_deg=fov_x, view=view, view_mode="orbit",
                           view_deg=VIEW_ORBIT_DEG, camera_shift_frac=camera_shift_frac),
    }
    for key, value in base.items():
        if key not in ("type", "integrator", "sensor"):
            scene[key] = value
    return scene


# --------------------------------------------------------------------------------------------

#: Seed of the generated wall texture.
TEXTURE_SEED = 1995


def wall_texture(size: int = 64, seed: int = TEXTURE_SEED) -> np.ndarray:
    """A deterministic size x size x 3 float32 texture: stripes, rings and seeded blotches.

    Linear reflectances in [0.08, 0.82]. A sum of a diagonal stripe grating (8 cycles), concentric
    rings and a smoothed seeded-noise field, mapped through two colours.
    """
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    stripes = 0.5 + 0.5 * np.sin(2 * np.pi * 8 * (x + y))
    rings = 0.5 + 0.5 * np.cos(2 * np.pi * 6 * np.hypot(x - 0.5, y - 0.5))
    noise = rng.random((size // 8, size // 8))
    noise = np.kron(noise, np.ones((8, 8)))  # blocky blotches, 8 px
    t = 0.4 * stripes + 0.35 * rings + 0.25 * noise
    a, b = np.array([0.08, 0.10, 0.16]), np.array([0.82, 0.70, 0.45])
    return (a + t[..., None] * (b - a)).astype(np.float32)


def _bitmap_texture(array: np.ndarray) -> tuple[str, dict]:
    """A ``bitmap`` texture of a numpy array, and a key carrying the array's content hash.

    ``repr(mi.Bitmap)`` does not show the pixels; the hash in the key makes a changed texture
    change ``repr`` of the scene dict (the reference cache's key).
    """
    mi = c.mi()
    digest = hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:12]
    return digest, {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(array)),
                    "raw": True, "filter_type": "bilinear", "wrap_mode": "repeat"}


def build_textured(width: int, height: int, *, view: str = "middle",
                   camera_shift_frac: float = 0.0, max_depth=None) -> dict:
    """Textures: a checkerboard floor, a generated bitmap on the back wall and on a box.

    A floor with Mitsuba's ``checkerboard`` texture (15 x 12.5 squares of 40 cm over 6 x 5 m), a
    back wall and a cube with :func:`wall_texture` (a seeded numpy array passed as ``mi.Bitmap``
    to a ``bitmap`` texture), a plain sphere, lit by an overhead area light and a weak constant
    environment.

    Why: texture detail is high-frequency signal that is *not* noise; a perceptual stop rule must
    not mistake it for noise, and misregistration shows on it. The lighting itself is easy.
    """
    scene = _scene("textured", width, height, view=view, camera_shift_frac=camera_shift_frac,
                   max_depth=max_depth, origin=(0.0, 1.3, 3.6), target=(0.0, 0.7, -1.0),
                   fov_x_deg=40.0)
    digest, tex = _bitmap_texture(wall_texture())
    checker = {"type": "diffuse", "reflectance": {
        "type": "checkerboard", "color0": c.rgb(0.08), "color1": c.rgb(0.75),
        "to_uv": c.T().scale([7.5, 6.25, 1.0])}}
    scene.update({
        "floor": c.rectangle((0, 0, 0), (0, 1, 0), 3.0, 2.5, {"type": "twosided",
                                                               "material": checker}),
        f"back_wall_tex_{digest}": c.rectangle((0, 1.5, -2.0), (0, 0, 1), 3.0, 1.5, {
            "type": "twosided", "material": {"type": "diffuse", "reflectance": tex}}),
        f"box_tex_{digest}": c.box((-0.7, 0.4, -0.6), (0.4, 0.4, 0.4), {
            "type": "diffuse", "reflectance": dict(tex)}, rotate_axis=(0, 1, 0),
            rotate_deg=25.0),
        "ball": c.sphere((0.8, 0.35, -0.2), 0.35, c.diffuse((0.7, 0.25, 0.2))),
        "light": c.rectangle((0, 2.6, -0.3), (0, -1, 0), 0.6, 0.6, c.diffuse(0.0),
                             emitter=c.area(12.0)),
        "sky": {"type": "constant", "radiance": c.rgb(0.08)},
    })
    return scene


# --------------------------------------------------------------------------------------------

def build_glossy_metal(width: int, height: int, *, view: str = "middle",
                       camera_shift_frac: float = 0.0, max_depth=None) -> dict:
    """Glossy metals: rough gold, copper and aluminium spheres and a rough-plastic box.

    Three ``roughconductor`` spheres (GGX, alpha 0.08, 0.2 and 0.35) and a blue ``roughplastic``
    cube on a grey floor before a back wall, under a large overhead area light (1.6 x 1.2 m) and a
    dim constant environment that the metals reflect.

    Why: glossy reflections of a big emitter converge more slowly than diffuse shading (BSDF and
    light sampling both have variance on the highlights), and the highlights are sharp,
    bright features. Medium.
    """
    scene = _scene("glossy_metal", width, height, view=view, camera_shift_frac=camera_shift_frac,
                   max_depth=max_depth, origin=(0.0, 1.0, 3.4), target=(0.0, 0.45, 0.0),
                   fov_x_deg=40.0)

    def metal(material: str, alpha: float) -> dict:
        return {"type": "roughconductor", "material": material, "distribution": "ggx",
                "alpha": float(alpha)}

    scene.update({
        "floor": c.rectangle((0, 0, 0), (0, 1, 0), 3.0, 3.0, c.diffuse(0.35)),
        "back_wall": c.rectangle((0, 1.5, -1.6), (0, 0, 1), 3.0, 1.5, c.diffuse(0.5)),
        "gold": c.sphere((-0.95, 0.4, 0.0), 0.4, metal("Au", 0.08)),
        "copper": c.sphere((0.0, 0.4, 0.3), 0.4, metal("Cu", 0.2)),
        "aluminium": c.sphere((0.95, 0.4, 0.0), 0.4, metal("Al", 0.35)),
        "plastic_box": c.box((0.2, 0.3, -0.9), (0.45, 0.3, 0.3), {
            "type": "roughplastic", "distribution": "ggx", "alpha": 0.15,
            "diffuse_reflectance": c.rgb((0.1, 0.2, 0.6))}, rotate_axis=(0, 1, 0),
            rotate_deg=-20.0),
        "light": c.rectangle((0, 2.4, 0.4), (0, -1, 0), 0.8, 0.6, c.diffuse(0.0),
                             emitter=c.area(6.0)),
        "sky": {"type": "constant", "radiance": c.rgb(0.12)},
    })
    return scene


# --------------------------------------------------------------------------------------------

def build_dim(width: int, height: int, *, view: str = "middle", camera_shift_frac: float = 0.0,
              max_depth=None) -> dict:
    """Low light: a closed corridor lit by one weak wall sconce and a faint exit sign.

    A 1.8 m wide, 2.5 m high, 10 m long corridor (grey walls, dark floor, white ceiling) with two
    doors on each side and one at the far end. A small warm emissive panel on the left wall 4.6 m
    ahead is the only real light; a faint green exit sign over the far door adds a second, weaker
    one. The mean pixel is about 0.01, i.e. ~1 cd/m^2 at the suite's 100 cd/m^2 per unit:
    mesopic, night-time corridor lighting.

    Why: the paper expects Model 3, the only one with absolute luminance (Daly's amplitude
    nonlinearity), to do best in low light, which it never tested. Models 1 and 2 divide by the
    mean and cannot tell this scene from a bright one; a stop rule with Model 3 should stop
    earlier here, as the eye sees less. Hard part: most of the corridor is lit indirectly.
    """
    scene = _scene("dim", width, height, view=view, camera_shift_frac=camera_shift_frac,
                   max_depth=max_depth, origin=(0.0, 1.6, 0.6), target=(0.0, 1.25, -8.0),
                   fov_x_deg=50.0, view_mode="pan")
    wall, door = c.diffuse((0.5, 0.5, 0.48)), c.diffuse((0.30, 0.20, 0.12))
    scene.update({
        "floor": c.rectangle((0, 0, -4), (0, 1, 0), 0.9, 5.0, c.diffuse(0.12)),
        "ceiling": c.rectangle((0, 2.5, -4), (0, -1, 0), 0.9, 5.0, c.diffuse(0.75)),
        "left_wall": c.rectangle((-0.9, 1.25, -4), (1, 0, 0), 5.0, 1.25, wall),
        "right_wall": c.rectangle((0.9, 1.25, -4), (-1, 0, 0), 5.0, 1.25, wall),
        "end_wall": c.rectangle((0, 1.25, -9), (0, 0, 1), 0.9, 1.25, wall),
        "back_wall": c.rectangle((0, 1.25, 1), (0, 0, -1), 0.9, 1.25, wall),
        "end_door": c.rectangle((0, 1.0, -8.99), (0, 0, 1), 0.45, 1.0, door),
        "sconce": c.rectangle((-0.89, 1.9, -4.0), (1, 0, 0), 0.12, 0.08, c.diffuse(0.0),
                              emitter=c.area((9.2, 7.6, 5.2))),
        "exit_sign": c.rectangle((0, 2.2, -8.98), (0, 0, 1), 0.18, 0.07, c.diffuse(0.0),
                                 emitter=c.area((0.05, 0.45, 0.1))),
    })
    for k, (x, z) in enumerate([(-0.89, -2.5), (0.89, -3.2), (-0.89, -6.5), (0.89, -7.0)]):
        scene[f"door_{k}"] = c.rectangle((x, 1.0, z), (-math.copysign(1, x), 0, 0), 0.45, 1.0,
                                         door)
    return scene


# --------------------------------------------------------------------------------------------

def build_caustic(width: int, height: int, *, view: str = "middle",
                  camera_shift_frac: float = 0.0, max_depth=None) -> dict:
    """A caustic: a glass sphere focusing a small, bright light onto the floor.

    A ``dielectric`` sphere (IOR 1.5, radius 0.3 m) on a thin stand 0.75 m above a white floor,
    a small spherical light (radius 5 cm) up and to the left, so that the sphere focuses it into
    a small bright spot on the floor to its right; a ``conductor`` mirror panel on the back wall
    shows the light itself as a second small bright spot (in the middle and right views). A dim
    constant environment fills in.

    Why: the hard case. The caustic is light -> glass -> glass -> floor -> camera, which
    next-event estimation cannot connect: a path tracer finds it only when a BSDF-sampled bounce
    off the floor happens to pass through the sphere and hit the tiny light, so its pixels are
    fireflies for a long time. A stop rule must not stop while the small bright feature is still
    forming (max_depth 12 for the glass paths).
    """
    scene = _scene("caustic", width, height, view=view, camera_shift_frac=camera_shift_frac,
                   max_depth=max_depth, origin=(0.0, 1.5, 3.2), target=(0.15, 0.55, -0.4),
                   fov_x_deg=40.0)
    scene.update({
        "floor": c.rectangle((0, 0, 0), (0, 1, 0), 3.0, 3.0, c.diffuse(0.7)),
        "back_wall": c.rectangle((0, 1.5, -1.5), (0, 0, 1), 3.0, 1.5, c.diffuse(0.45)),
        "glass": c.sphere((-0.15, 0.75, -0.3), 0.3, {"type": "dielectric", "int_ior": 1.5,
                                                      "ext_ior": 1.0}),
        "stand": {"type": "cylinder", "p0": [-0.15, 0.0, -0.3], "p1": [-0.15, 0.45, -0.3],
                  "radius": 0.02, "bsdf": c.diffuse(0.2)},
        "light": c.sphere((-1.4, 2.3, -0.3), 0.05, emitter=c.area(400.0)),
        "mirror": c.rectangle((0.9, 1.0, -1.45), (-0.55, 0.31, 0.78), 0.3, 0.4,
                              {"type": "conductor", "material": "Ag"}),
        "sky": {"type": "constant", "radiance": c.rgb(0.08)},
    })
    return scene


# --------------------------------------------------------------------------------------------
# Cases beyond the suite: scenes that show where a denoiser goes wrong (issue 12, part 5).

#: Wires of the fence in :func:`build_thin_wires`: count, spacing and radius, metres.
WIRE_COUNT = 15
WIRE_SPACING_M = 0.06
WIRE_RADIUS_M = 0.004


def build_thin_wires(width: int, height: int, *, view: str = "middle",
                     camera_shift_frac: float = 0.0, max_depth=None) -> dict:
    """Thin geometry: a fence of dark wires before a wall, half of it seen through a window.

    Fifteen vertical wires (radius 4 mm, 6 cm apart, under a pixel wide at the suite size) and
    one diagonal wire stand 0.45 m in front of a light wall, on a floor; a small spherical
    light (radius 1.5 cm) up and to the left casts each wire's shadow onto the wall as a line
    about a pixel wide, and a dim constant environment fills in. A clear pane of glass
    (``thindielectric``) covers the right half of the view, 1.55 m in front of the fence and
    out of the light's way.

    Why: the denoiser's hard case for thin geometry. On the left the wires are in the albedo
    and normal buffers that guide the denoiser (their shadows are not: those are only in the
    noisy colour); on the right the first hit is the glass, so the buffers hold a flat pane and
    the wires behind it are in the noisy colour alone, as a fence behind a window, a screen or
    any detail seen in a reflection is. Not part of the suite: a failure case.
    """
    scene = _scene("thin_wires", width, height, view=view, camera_shift_frac=camera_shift_frac,
                   max_depth=max_depth, origin=(0.0, 0.75, 2.4), target=(0.0, 0.55, -0.6),
                   fov_x_deg=38.0)
    scene.update({
        # The floor ends where the view's lowest ray meets it (z = 0): nearer the glass, the
        # light reflected in the pane reaches it, a caustic (light -> glass -> floor -> wall)
        # that a path tracer leaves as fireflies on the wall for ever.
        "floor": c.rectangle((0, 0, -2.5), (0, 1, 0), 2.5, 2.5, c.diffuse(0.5)),
        "wall": c.rectangle((0, 1.25, -1.0), (0, 0, 1), 2.5, 1.25, c.diffuse(0.75)),
        "light": c.sphere((-1.1, 1.9, 0.6), 0.015, emitter=c.area(3000.0)),
        "sky": {"type": "constant", "radiance": c.rgb(0.05)},
        "window": c.rectangle((0.55, 0.8, 1.0), (0, 0, 1), 0.55, 0.8,
                              {"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1.0}),
    })
    wire = c.diffuse(0.08)
    z = -0.55
    for i in range(WIRE_COUNT):
        x = (i - (WIRE_COUNT - 1) / 2) * WIRE_SPACING_M
        scene[f"wire_{i:02d}"] = {"type": "cylinder", "p0": [x, 0.0, z], "p1": [x, 1.1, z],
                                  "radius": WIRE_RADIUS_M, "bsdf": wire}
    scene["wire_diagonal"] = {"type": "cylinder", "p0": [-0.5, 0.1, z], "p1": [0.5, 1.05, z],
                              "radius": WIRE_RADIUS_M, "bsdf": wire}
    return scene
