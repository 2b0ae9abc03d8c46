"""Writes the small real-world-style test scene of this folder (run from anywhere).

``python tests/data/real/make_scene.py`` regenerates every file beside it, deterministically:

- ``torus.ply``: a torus as a binary little-endian PLY mesh (vertex normals, uv), 24 x 12 quads;
- ``blob.obj``: a bumpy subdivided icosahedron as a Wavefront OBJ mesh (vertex normals);
- ``sky.exr``: a 64 x 32 latitude-longitude environment map (a sky gradient and a small sun),
  written through OpenImageIO;
- ``<sampler>.xml`` for each Mitsuba sampler (independent, stratified, multijitter, orthogonal,
  ldsampler): the same scene (the two meshes on a ground plane, a rough metal and a diffuse
  material, the environment map, a thin-lens camera focused on the torus, a 48 x 32 film)
  with that sampler, as a user would write it.

They are small on purpose: the tests render them in a few seconds.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SAMPLERS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")


def torus(major=1.0, minor=0.35, n_major=24, n_minor=12):
    """Vertices (n x 8: position, normal, uv) and triangles of a torus around the y axis."""
    verts, faces = [], []
    for i in range(n_major):
        u = 2 * math.pi * i / n_major
        for j in range(n_minor):
            v = 2 * math.pi * j / n_minor
            n = (math.cos(v) * math.cos(u), math.sin(v), math.cos(v) * math.sin(u))
            c = (major * math.cos(u), 0.0, major * math.sin(u))
            p = tuple(c[k] + minor * n[k] for k in range(3))
            verts.append((*p, *n, i / n_major, j / n_minor))
    for i in range(n_major):
        for j in range(n_minor):
            a = i * n_minor + j
            b = ((i + 1) % n_major) * n_minor + j
            c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
            d = i * n_minor + (j + 1) % n_minor
            faces += [(a, d, c), (a, c, b)]
    return np.array(verts, np.float32), np.array(faces, np.int32)


def write_ply(path: Path, verts: np.ndarray, faces: np.ndarray) -> None:
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(verts)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        "property float u\nproperty float v\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(verts.astype("<f4").tobytes())
        for tri in faces:
            f.write(struct.pack("<B3i", 3, *map(int, tri)))


def blob(subdivisions=2, bump=0.08):
    """A subdivided icosahedron with a smooth radial bump: vertices (n x 3) and triangles."""
    t = (1 + 5**0.5) / 2
    v = [
        (-1, t, 0),
        (1, t, 0),
        (-1, -t, 0),
        (1, -t, 0),
        (0, -1, t),
        (0, 1, t),
        (0, -1, -t),
        (0, 1, -t),
        (t, 0, -1),
        (t, 0, 1),
        (-t, 0, -1),
        (-t, 0, 1),
    ]
    f = [
        (0, 11, 5),
        (0, 5, 1),
        (0, 1, 7),
        (0, 7, 10),
        (0, 10, 11),
        (1, 5, 9),
        (5, 11, 4),
        (11, 10, 2),
        (10, 7, 6),
        (7, 1, 8),
        (3, 9, 4),
        (3, 4, 2),
        (3, 2, 6),
        (3, 6, 8),
        (3, 8, 9),
        (4, 9, 5),
        (2, 4, 11),
        (6, 2, 10),
        (8, 6, 7),
        (9, 8, 1),
    ]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        f = [
            tri
            for a, b, c in f
            for tri in (
                (a, mid(a, b), mid(c, a)),
                (b, mid(b, c), mid(a, b)),
                (c, mid(c, a), mid(b, c)),
                (mid(a, b), mid(b, c), mid(c, a)),
            )
        ]
    pts = np.array(verts)
    radius = 1 + bump * np.sin(3 * pts[:, 0]) * np.cos(4 * pts[:, 1]) * np.sin(2 * pts[:, 2])
    return pts * radius[:, None], np.array(f, np.int32)


def write_obj(path: Path, pts: np.ndarray, faces: np.ndarray) -> None:
    normals = np.zeros_like(pts)
    for a, b, c in faces:
        n = np.cross(pts[b] - pts[a], pts[c] - pts[a])
        normals[[a, b, c]] += n
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    lines = ["# bumpy icosphere, written by make_scene.py"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pts]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def sky(width=64, height=32) -> np.ndarray:
    """Linear RGB lat-long map: zenith blue to horizon white, a dim ground, a small warm sun."""
    theta = (np.arange(height) + 0.5) / height * math.pi  # 0 at the zenith
    phi = (np.arange(width) + 0.5) / width * 2 * math.pi
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    up = np.cos(tt)
    zenith, horizon, ground = (
        np.array(c, np.float32) for c in ((0.25, 0.45, 0.9), (0.95, 0.95, 1.0), (0.18, 0.16, 0.14))
    )
    w = np.clip(up, 0, 1)[..., None]
    img = np.where(up[..., None] > 0, horizon * (1 - w) + zenith * w, ground)
    sun_dir = (math.radians(50), math.radians(120))
    cos_d = np.cos(tt) * math.cos(sun_dir[0]) + np.sin(tt) * math.sin(sun_dir[0]) * np.cos(
        pp - sun_dir[1]
    )
    img = img + (cos_d > math.cos(math.radians(6)))[..., None] * np.float32((40, 36, 30))
    return img.astype(np.float32)


SCENE = """<scene version="3.0.0">
    <!-- written by make_scene.py: two meshes, an environment map, a thin-lens camera -->
    <integrator type="path">
        <integer name="max_depth" value="5"/>
    </integrator>

    <sensor type="thinlens">
        <float name="fov" value="40"/>
        <float name="aperture_radius" value="0.06"/>
        <float name="focus_distance" value="5.0"/>
        <transform name="to_world">
            <lookat origin="0, 1.8, 5.2" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="{sampler}">
            <integer name="sample_count" value="16"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="32"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="1.0"/>
    </emitter>

    <bsdf type="roughconductor" id="metal">
        <string name="material" value="Au"/>
        <float name="alpha" value="0.2"/>
    </bsdf>
    <bsdf type="diffuse" id="clay">
        <rgb name="reflectance" value="0.6, 0.45, 0.35"/>
    </bsdf>
    <bsdf type="diffuse" id="floor">
        <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
    </bsdf>

    <shape type="ply">
        <string name="filename" value="torus.ply"/>
        <ref id="metal"/>
        <transform name="to_world">
            <rotate x="1" angle="20"/>
            <translate x="-0.9" y="0.45" z="0"/>
        </transform>
    </shape>
    <shape type="obj">
        <string name="filename" value="blob.obj"/>
        <ref id="clay"/>
        <transform name="to_world">
            <scale value="0.6"/>
            <translate x="1.1" y="0.6" z="0.3"/>
        </transform>
    </shape>
    <shape type="rectangle">
        <ref id="floor"/>
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="6"/>
        </transform>
    </shape>
</scene>
"""


def main() -> None:
    write_ply(HERE / "torus.ply", *torus())
    write_obj(HERE / "blob.obj", *blob())
    import metric_core

    metric_core.write_exr(HERE / "sky.exr", sky())
    for name in SAMPLERS:
        (HERE / f"{name}.xml").write_text(SCENE.format(sampler=name))


if __name__ == "__main__":
    main()
