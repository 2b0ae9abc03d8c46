"""Doubling against predictive, judged by ColorVideoVDP (issue 11, part 4): a small run.

    python -m benchmarks.schedule_judge [--preset preview] [--seeds 0 1] [scene ...]

Each scene of the run is rendered by the real loop (:func:`progressive.render`) with each
schedule at the default display, for each seed, and the result is judged against the unit
study's cached reference (:func:`benchmarks.unit_study.render_ladder`, same size). Reported per
schedule: the share of runs that meet the preset's JOD target, the mean spp, the spp over the
uniform JOD oracle (the interpolated spp at which the scene's ladder just reaches the target),
and the wall time. The better schedule is the one that meets the target as often with fewer
samples.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

import progressive

from . import unit_study

SCHEDULES = ("doubling", "predictive")
#: The unit study's scenes whose references are clean enough to judge against (the caustic and
#: the rooms at normal luminance are not at 2048 spp; see RESULTS.md).
DEFAULT_SCENES = ("cornell_box", "textured", "glossy_metal", "dim")


def oracle_spp(ladder, judge, target: float) -> float | None:
    """The interpolated uniform spp (log-linear in spp) at which the ladder reaches ``target``.

    The ladder's JODs come from the unit study's cache where it has them.
    """
    _, cache = unit_study._jod_cache(ladder, unit_study.CACHE_DIR)
    p = judge.protocol
    prev = None
    for n, frame in zip(ladder.spp, ladder.frames):
        key = f"{p.ppd:g}|{p.luminance_scale:g}|spp{n}"
        j = cache["jod"].get(key)
        if j is None:
            j = judge.jod(frame, ladder.reference.image)
        if j >= target:
            if prev is None:
                return float(n)
            (n0, j0) = prev
            t = (target - j0) / (j - j0)
            return float(2 ** ((1 - t) * math.log2(n0) + t * math.log2(n)))
        prev = (n, j)
    return None


def run(scenes, *, preset: str, seeds, log=print) -> dict:
    from benchmarks.judge import Judge
    from benchmarks.scenes import scene_dict

    base = progressive.resolve_settings(preset=preset)
    target = base.quality
    judge = Judge(ppd=base.ppd, luminance_scale=base.luminance_scale, with_flip=False)
    rows = []
    for name in scenes:
        ladder = unit_study.render_ladder(name)
        oracle = oracle_spp(ladder, judge, target)
        for schedule in SCHEDULES:
            for seed in seeds:
                t = time.perf_counter()
                result = progressive.render(scene_dict(name, width=unit_study.WIDTH_PX),
                                            preset=preset, schedule=schedule, seed=seed,
                                            progress=False)
                wall = time.perf_counter() - t
                jod = judge.jod(result.image, ladder.reference.image)
                rows.append({"scene": name, "schedule": schedule, "seed": seed,
                             "spp": result.spp, "jod": jod, "met": jod >= target,
                             "oracle_spp": oracle, "wall_s": wall,
                             "estimated_error": result.estimated_error,
                             "stop_reason": result.stop_reason})
                log(f"{name} {schedule} seed {seed}: {result.spp} spp, {jod:.2f} JOD "
                    f"(oracle {oracle if oracle is None else round(oracle)} spp), {wall:.1f} s")
    summary = {}
    for schedule in SCHEDULES:
        rs = [r for r in rows if r["schedule"] == schedule]
        ratios = [r["spp"] / r["oracle_spp"] for r in rs if r["oracle_spp"]]
        summary[schedule] = {"runs": len(rs), "met_share": float(np.mean([r["met"] for r in rs])),
                             "mean_spp": float(np.mean([r["spp"] for r in rs])),
                             "spp_over_oracle": float(np.mean(ratios)) if ratios else None,
                             "jod_mean": float(np.mean([r["jod"] for r in rs])),
                             "wall_s": float(np.sum([r["wall_s"] for r in rs]))}
    return {"preset": preset, "target_jod": target, "ppd": base.ppd, "seeds": list(seeds),
            "scenes": list(scenes), "rows": rows, "summary": summary,
            "protocol": judge.protocol.as_dict()}


def main(argv=None) -> int:
    from benchmarks.judge import missing

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="preview")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("names", nargs="*")
    args = parser.parse_args(argv)
    if (problem := missing("benchmarks.schedule_judge")) is not None:
        print(problem, file=sys.stderr)
        return 2
    out = run(args.names or DEFAULT_SCENES, preset=args.preset, seeds=args.seeds,
              log=lambda s: print(s, file=sys.stderr, flush=True))
    path = unit_study.RESULTS_DIR / f"schedule_judge_{args.preset}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(path)
    for schedule, s in out["summary"].items():
        print(f"{schedule}: met {s['met_share']:.0%}, mean {s['mean_spp']:.0f} spp, "
              f"spp/oracle {s['spp_over_oracle']}, JOD mean {s['jod_mean']:.2f}, "
              f"wall {s['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
