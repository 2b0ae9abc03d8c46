"""What share of a render's wall time does the controller itself take? (target <= 3%)

Asked by issue 3, item 12.

Renders the built-in Cornell box at 512 x 512 on the default variant (llvm where libLLVM is
found) with each model and both schedules, and splits every run's wall time into time inside the
renderer's passes and everything else: developing the frame, the metric's prepared transform and
estimate, accumulation and bookkeeping.

    python -m benchmarks.controller_overhead [--resolution 512] [--max-spp 256]
"""

from __future__ import annotations

import platform
import time

import progressive
from benchmarks import toolkit as tk
from progressive import mitsuba as adapter

CLI = tk.Cli(__name__, __doc__, out=True)
CLI.add_argument("--resolution", type=int, default=512, help="pixels, square (default 512)")
CLI.add_argument("--max-spp", type=int, default=256, help="samples per pixel (default 256)")


def run(args) -> int:
    variant, warning = adapter.select_variant("auto")
    scene = adapter.load_scene(adapter.default_scene_dict(resolution=args.resolution))
    renderer = adapter.MitsubaRenderer(scene)
    renderer.render_pass(4, 12345)  # compile outside the measurement
    rows = []
    for model in ("model3", "model1"):
        for schedule in ("doubling", "fixed"):
            extra = {"increment_spp": 16, "initial_spp": 16} if schedule == "fixed" else {}
            r = progressive.render_renderer(
                renderer,
                preset="preview",
                overrides=dict(
                    model=model, schedule=schedule, threshold=1e-6, max_spp=args.max_spp, **extra
                ),
            )
            rows.append(
                {
                    "model": model,
                    "schedule": schedule,
                    "spp": r.spp,
                    "passes": len(r.passes),
                    "wall_s": r.wall_s,
                    "render_s": r.render_s,
                    "overhead_s": r.overhead_s,
                    "overhead_share": r.overhead_s / r.wall_s,
                }
            )
    print(
        f"variant {variant}, {args.resolution}x{args.resolution}, {platform.machine()}, "
        f"{time.strftime('%Y-%m-%d')}"
    )
    print("| model | schedule | spp | passes | wall s | in renderer s | controller s | share |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(
            f"| {row['model']} | {row['schedule']} | {row['spp']} | {row['passes']} | "
            f"{row['wall_s']:.2f} | {row['render_s']:.2f} | {row['overhead_s']:.3f} | "
            f"{row['overhead_share']:.2%} |"
        )
    tk.write_json(
        args.out / "controller_overhead.json",
        {"variant": variant, "resolution": args.resolution, "rows": rows},
        indent=2,
    )
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
