"""What do bit-reproducible passes cost: the power-of-two split, the per-pixel sum, the splat?

Asked by issue 9.

A native pass of ``2^a + 2^b + ...`` samples is rendered as one Mitsuba call per power of two
(so each pixel's samples sit in one of Dr.Jit's work blocks and add in a fixed order), and
per-pixel passes read every sample back and sum them in float64 (in place of float32 atomics).
This renders the built-in Cornell box with a box filter and reports, side by side in one
process, seconds per million samples of:

- ``render_pass(64)``: one native call (the baseline);
- ``render_pass(63)``: six native calls (32 + 16 + 8 + 4 + 2 + 1), the worst case below 64;
- ``render_pixels`` with 64 samples in every pixel: the per-pixel path (adaptive passes,
  replaced samplers), with its read-back and numpy sum;

and, on the same scene with Mitsuba's gaussian filter (radius 2 px):

- ``gaussian native(64)`` / ``gaussian native(63)``: one ``integrator.render`` call, Mitsuba's
  own splat, whose float32 atomics race between threads (the baseline of these rows);
- ``gaussian render_pass(64)`` / ``(63)``: the bit-reproducible pass of
  :mod:`progressive.mitsuba.splat` (one trace kernel, then one splat kernel for each of
  four classes of 8 x 8-pixel tiles whose reach never meets);
- ``gaussian native(4)`` / ``gaussian render_pass(4)``: both at 4 spp, where the splat's
  per-pass launches weigh most (the baseline of these two is ``gaussian native(4)``);

interleaved over ``--repeats`` rounds (the minimum of each is kept), as ratios to the baseline
of their filter (and spp).

    python -m benchmarks.exact_passes [--resolution 256] [--repeats 5]
"""

from __future__ import annotations

import platform
import time

import numpy as np

from benchmarks import toolkit as tk
from progressive import mitsuba as adapter

CLI = tk.Cli(__name__, __doc__, out=True)
CLI.add_argument("--resolution", type=int, default=256, help="pixels, square (default 256)")
CLI.add_argument(
    "--repeats", type=int, default=5, help="interleaved rounds, the minimum kept (default 5)"
)


def run(args) -> int:
    variant, _warning = adapter.select_variant("auto")
    renderer = adapter.MitsubaRenderer(adapter.default_scene_dict(resolution=args.resolution))
    scene = adapter.default_scene_dict(resolution=args.resolution)
    scene["sensor"]["film"]["rfilter"] = {"type": "gaussian"}
    gaussian = adapter.MitsubaRenderer(scene)
    n_pix = renderer.width * renderer.height
    pixels, counts = np.arange(n_pix), np.full(n_pix, 64)
    # name: (call, spp, baseline of its ratio)
    cases = {
        "render_pass(64)": (lambda seed: renderer.render_pass(64, seed), 64, "render_pass(64)"),
        "render_pass(63)": (lambda seed: renderer.render_pass(63, seed), 63, "render_pass(64)"),
        "render_pixels(64 each)": (
            lambda seed: renderer.render_pixels(pixels, counts, seed),
            64,
            "render_pass(64)",
        ),
        # Mitsuba's own racing splat: what a non-box pass was before it was made exact.
        "gaussian native(64)": (
            lambda seed: gaussian.native_pass(64, seed),
            64,
            "gaussian native(64)",
        ),
        "gaussian render_pass(64)": (
            lambda seed: gaussian.render_pass(64, seed),
            64,
            "gaussian native(64)",
        ),
        "gaussian native(63)": (
            lambda seed: gaussian.native_pass(63, seed),
            63,
            "gaussian native(64)",
        ),
        "gaussian render_pass(63)": (
            lambda seed: gaussian.render_pass(63, seed),
            63,
            "gaussian native(64)",
        ),
        # A short pass (early passes, time-limited calls): the splat's fixed cost shows most.
        "gaussian native(4)": (lambda seed: gaussian.native_pass(4, seed), 4, "gaussian native(4)"),
        "gaussian render_pass(4)": (
            lambda seed: gaussian.render_pass(4, seed),
            4,
            "gaussian native(4)",
        ),
    }
    for call, _, _ in cases.values():  # compile every kernel outside the measurement
        call(0)
    best = {name: float("inf") for name in cases}
    for r in range(args.repeats):
        for name, (call, spp, _) in cases.items():
            t0 = time.perf_counter()
            call(1 + r)
            best[name] = min(best[name], (time.perf_counter() - t0) / (n_pix * spp) * 1e6)
    rows = [
        {
            "case": name,
            "s_per_million_samples": round(s, 4),
            "ratio": round(s / best[cases[name][2]], 3),
            "ratio_to": cases[name][2],
        }
        for name, s in best.items()
    ]
    for row in rows:
        print(
            f"{row['case']:<26} {row['s_per_million_samples']:.4f} s/Msample   "
            f"x{row['ratio']:.3f} (to {row['ratio_to']})"
        )
    out = tk.write_json(
        args.out / "exact_passes.json",
        {
            "variant": variant,
            "resolution": args.resolution,
            "repeats": args.repeats,
            "machine": platform.machine(),
            "rows": rows,
        },
        indent=2,
    )
    print(f"wrote {out}")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
