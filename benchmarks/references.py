"""Which reference does a benchmark judge a scene against? High-spp references, cached on disk.

    python -m benchmarks.references                          # every suite scene at full size
    python -m benchmarks.references --scenes caustic --spp 65536 --scale 0.5

A reference is rendered as two independent halves (different seed streams), each written as an
EXR; the reference is their mean. The halves give the reference's own residual error: with
per-half noise variance v, ``half_a - half_b`` has variance 2v and the mean has v/2, so the
reference's error is ``0.5 * err(half_a; half_b)`` in any error unit that adds like a variance.

Cache key: a hash of the scene dict's text, the Mitsuba version, the spp and the seed, so a
changed scene or Mitsuba release renders anew. The cache (``benchmarks/cache/``) is ignored by
git: references are large and rebuilt by ``python -m benchmarks.references``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import metric_core
from benchmarks import toolkit as tk
from progressive import loop as controller
from progressive import mitsuba as adapter

CACHE_DIR = tk.CACHE_DIR
#: Samples per pixel of a full-size suite reference (both halves together).
REFERENCE_SPP = 1 << 15
REFERENCE_SEED = 0x52EF


@dataclass(frozen=True, eq=False)
class Reference:
    """A cached reference and its two halves (H x W x 3 float32 each)."""

    name: str
    spp: int
    key: str
    half_a: np.ndarray = field(repr=False)
    half_b: np.ndarray = field(repr=False)
    seconds: float  # render time (0 when loaded from the cache)

    @property
    def image(self) -> np.ndarray:
        return (0.5 * (self.half_a + self.half_b)).astype(np.float32)

    def residual_error(self, settings) -> float:
        """The reference's own error in the unit of ``settings`` (``measure_error``)."""
        from progressive import measure_error

        return 0.5 * measure_error(self.half_a, self.half_b, settings=settings)


def scene_key(scene: dict, *, spp: int, seed: int) -> str:
    return tk.cache_key(f"{scene!r}|mitsuba {adapter.mitsuba_version()}|spp {spp}|seed {seed}")


def _render_half(renderer, spp: int, seed: int) -> np.ndarray:
    return controller.render_pass_chunked(renderer, spp, seed).develop()


def reference(
    name: str,
    *,
    width: int | None = None,
    height: int | None = None,
    spp: int = REFERENCE_SPP,
    cache_dir: Path = CACHE_DIR,
    **variant,
) -> Reference:
    """The reference of suite scene ``name`` (rendered once, then read from the cache)."""
    from benchmarks.scenes import scene_dict

    adapter.select_variant("auto")
    scene = scene_dict(name, width=width, height=height, **variant)
    key = scene_key(scene, spp=spp, seed=REFERENCE_SEED)
    tag = "-".join([name, *(f"{k}={v}" for k, v in sorted(variant.items()))])
    paths = [Path(cache_dir) / f"{tag}.{key}.{half}.exr" for half in ("a", "b")]
    if all(p.exists() for p in paths):
        a, b = (metric_core.read_image(p) for p in paths)
        return Reference(name, spp, key, a, b, 0.0)
    Path(cache_dir).mkdir(parents=True, exist_ok=True)
    renderer = adapter.MitsubaRenderer(adapter.load_scene(scene))
    start = time.perf_counter()
    halves = [
        _render_half(renderer, spp // 2, controller.pass_seed(REFERENCE_SEED, 1000 + h))
        for h in range(2)
    ]
    seconds = time.perf_counter() - start
    for path, image in zip(paths, halves):
        metric_core.write_exr(path, image)
    return Reference(name, spp, key, halves[0], halves[1], seconds)


CLI = tk.Cli(__name__, __doc__, scenes=tk.Scenes(help="scenes to render (default: the suite)"))
CLI.add_argument(
    "--spp",
    type=int,
    default=REFERENCE_SPP,
    help=f"samples per pixel, both halves (default {REFERENCE_SPP})",
)
CLI.add_argument("--scale", type=float, default=1.0, help="resolution factor (default 1)")


def run(args) -> int:
    from benchmarks.scenes import SCENES

    for name in args.scenes:
        s = SCENES[name]
        ref = reference(
            name,
            width=max(8, round(s.width * args.scale)),
            height=max(8, round(s.height * args.scale)),
            spp=args.spp,
        )
        tk.log(f"{name}: {ref.spp} spp, key {ref.key}, {ref.seconds:.1f} s")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
