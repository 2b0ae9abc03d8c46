"""The controller's own time as a share of wall time (issue 3, item 12; target <= 3%).

Renders the built-in Cornell box at 512 x 512 on the default variant (llvm where libLLVM is
found) with each model and both schedules, and splits every run's wall time into time inside the
renderer's passes and everything else: developing the frame, the metric's prepared transform and
estimate, accumulation and bookkeeping.

    python -m benchmarks.controller_overhead [--resolution 512] [--max-spp 256]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import progressive
from progressive import mitsuba as adapter

RESULTS = Path(__file__).parent / "results"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--max-spp", type=int, default=256)
    args = parser.parse_args(argv)

    variant, warning = adapter.select_variant("auto")
    scene = adapter.load_scene(adapter.default_scene_dict(resolution=args.resolution))
    renderer = adapter.MitsubaRenderer(scene)
    renderer.render_pass(4, 12345)  # compile outside the measurement
    rows = []
    for model in ("model3", "model1"):
        for schedule in ("doubling", "fixed"):
            extra = {"increment_spp": 16, "initial_spp": 16} if schedule == "fixed" else {}
            r = progressive.render_renderer(
                renderer, preset="preview", overrides=dict(
                    model=model, schedule=schedule, threshold=1e-6, max_spp=args.max_spp, **extra))
            rows.append({"model": model, "schedule": schedule, "spp": r.spp,
                         "passes": len(r.passes), "wall_s": r.wall_s, "render_s": r.render_s,
                         "overhead_s": r.overhead_s, "overhead_share": r.overhead_s / r.wall_s})
    print(f"variant {variant}, {args.resolution}x{args.resolution}, {platform.machine()}, "
          f"{time.strftime('%Y-%m-%d')}")
    print("| model | schedule | spp | passes | wall s | in renderer s | controller s | share |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['model']} | {row['schedule']} | {row['spp']} | {row['passes']} | "
              f"{row['wall_s']:.2f} | {row['render_s']:.2f} | {row['overhead_s']:.3f} | "
              f"{row['overhead_share']:.2%} |")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "controller_overhead.json").write_text(json.dumps(
        {"variant": variant, "resolution": args.resolution, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
