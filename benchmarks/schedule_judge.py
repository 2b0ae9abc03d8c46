"""Which schedule meets a preset's JOD target with fewer samples, doubling or predictive?

Asked by issue 11, part 4.

    python -m benchmarks.schedule_judge [--preset preview] [--seeds 0 1] [--scenes NAME ...]

A small run, judged by ColorVideoVDP.
Each scene of the run is rendered by the real loop (:func:`progressive.render`) with each
schedule at the default display, for each seed, and the result is judged against the unit
study's cached reference (:func:`benchmarks.unit_study.render_ladder`, same size). Reported per
schedule: the share of runs that meet the preset's JOD target, the mean spp, the spp over the
uniform JOD oracle (the interpolated spp at which the scene's ladder just reaches the target),
and the wall time. The better schedule is the one that meets the target as often with fewer
samples.
"""

from __future__ import annotations

import time

import numpy as np

import progressive
from benchmarks import toolkit as tk
from benchmarks import unit_study

SCHEDULES = ("doubling", "predictive")
#: The unit study's scenes whose references are clean enough to judge against (the caustic and
#: the rooms at normal luminance are not at 2048 spp; see RESULTS.md).
DEFAULT_SCENES = ("cornell_box", "textured", "glossy_metal", "dim")


def oracle_spp(ladder, judge, target: float) -> float | None:
    """The interpolated uniform spp (log-linear in spp) at which the ladder reaches ``target``.

    The ladder's JODs come from the unit study's cache where it has them; the rungs above the
    first that reaches the target are not judged.
    """
    cache = unit_study.jod_cache(ladder)
    p = judge.protocol
    points = []
    for n, frame in zip(ladder.spp, ladder.frames):
        j = cache.get(f"{p.ppd:g}|{p.luminance_scale:g}|spp{n}")
        points.append((n, judge.jod(frame, ladder.reference.image) if j is None else j))
        if points[-1][1] >= target:
            break
    return tk.crossing_spp(points, target)


def run(scenes, *, preset: str, seeds, log=print) -> dict:
    from benchmarks.scenes import scene_dict

    base = progressive.resolve_settings(preset=preset)
    target = base.quality
    judge = tk.judge(ppd=base.ppd, luminance_scale=base.luminance_scale)
    rows = []
    for name in scenes:
        ladder = unit_study.render_ladder(name)
        oracle = oracle_spp(ladder, judge, target)
        for schedule in SCHEDULES:
            for seed in seeds:
                t = time.perf_counter()
                result = progressive.render(
                    scene_dict(name, width=unit_study.WIDTH_PX),
                    preset=preset,
                    schedule=schedule,
                    seed=seed,
                    progress=False,
                )
                wall = time.perf_counter() - t
                jod = judge.jod(result.image, ladder.reference.image)
                rows.append(
                    {
                        "scene": name,
                        "schedule": schedule,
                        "seed": seed,
                        "spp": result.spp,
                        "jod": jod,
                        "met": jod >= target,
                        "oracle_spp": oracle,
                        "wall_s": wall,
                        "estimated_error": result.estimated_error,
                        "stop_reason": result.stop_reason,
                    }
                )
                log(
                    f"{name} {schedule} seed {seed}: {result.spp} spp, {jod:.2f} JOD "
                    f"(oracle {oracle if oracle is None else round(oracle)} spp), {wall:.1f} s"
                )
    summary = {}
    for schedule in SCHEDULES:
        rs = [r for r in rows if r["schedule"] == schedule]
        ratios = [r["spp"] / r["oracle_spp"] for r in rs if r["oracle_spp"]]
        summary[schedule] = {
            "runs": len(rs),
            "met_share": float(np.mean([r["met"] for r in rs])),
            "mean_spp": float(np.mean([r["spp"] for r in rs])),
            "spp_over_oracle": float(np.mean(ratios)) if ratios else None,
            "jod_mean": float(np.mean([r["jod"] for r in rs])),
            "wall_s": float(np.sum([r["wall_s"] for r in rs])),
        }
    return {
        "preset": preset,
        "target_jod": target,
        "ppd": base.ppd,
        "seeds": list(seeds),
        "scenes": list(scenes),
        "rows": rows,
        "summary": summary,
        "protocol": judge.protocol.as_dict(),
    }


CLI = tk.Cli(__name__, __doc__, scenes=tk.Scenes(default=DEFAULT_SCENES), out=True, judge=True)
CLI.add_argument("--preset", default="preview", help="the preset run (default preview)")
CLI.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="seeds (default 0 1)")


def _main(args) -> int:
    out = run(args.scenes, preset=args.preset, seeds=args.seeds, log=tk.log)
    tk.write_json(args.out / f"schedule_judge_{args.preset}.json", out)
    for schedule, s in out["summary"].items():
        print(
            f"{schedule}: met {s['met_share']:.0%}, mean {s['mean_spp']:.0f} spp, "
            f"spp/oracle {s['spp_over_oracle']}, JOD mean {s['jod_mean']:.2f}, "
            f"wall {s['wall_s']:.0f} s"
        )
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    raise SystemExit(main())
