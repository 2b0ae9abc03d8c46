"""Does a change to the controller change any stop? The shipped stop's every decision, traced.

    nice -n 10 python -m benchmarks.stop_trace --out DIR            # trace this checkout
    python -m benchmarks.stop_trace --compare A/stop_trace.json B/stop_trace.json

The judged benchmark (:mod:`benchmarks.jod_bench`) takes hours cold; a change meant to make the
controller faster without changing what it decides (the JOD model's arithmetic, how often the
regions are pooled) need not be judged again if it stops every run of that benchmark at the same
pass with the same estimates. This runs exactly those runs, unjudged: the judged benchmark's
scenes at its frame sizes (:data:`benchmarks.jod_bench.FULL`), every preset, both displays and
both seeds, each as the judged benchmark runs it (``jod_bench.run_overrides`` of the shipped arm,
``unit = "jod"``), and records per run each pass's spp and estimate, the spp it stopped at, the
JOD model's evaluations and their seconds. ``--compare`` reads two traces and reports the runs
whose stop or passes differ, the largest difference of an estimate, and the model's seconds of
each (a ratio of a sum over the same runs; comparable only where both traces were made on the
same, quiet machine).
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import time
from pathlib import Path

import progressive
from benchmarks import jod_bench, realscenes
from benchmarks import toolkit as tk

NAME = "stop_trace.json"


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def trace(names, *, presets, ppds, seeds, log=print) -> dict:
    """Every run's decisions (see the module docstring), JSON-ready."""
    scale = jod_bench.FULL
    arm = jod_bench.ARMS["jod"]
    runs = []
    start = time.perf_counter()
    for src in jod_bench.sources(scale, names):
        renderer = src.renderer()
        renderer.render_pass(1, 12345)  # compile outside the runs
        for preset in presets:
            for ppd in ppds:
                for seed in seeds:
                    overrides = jod_bench.run_overrides(arm, preset, ppd, scale)
                    t0 = time.perf_counter()
                    result = progressive.render_renderer(
                        renderer, preset=preset, seed=seed, overrides=overrides
                    )
                    est = result.estimator or {}
                    runs.append(
                        {
                            "scene": src.name,
                            "group": src.group,
                            "preset": preset,
                            "ppd": ppd,
                            "seed": seed,
                            "spp": int(result.spp),
                            "stop_reason": result.stop_reason,
                            "estimated_jod": result.estimated_jod,
                            "passes": [
                                [int(p.spp_total), p.estimated_error] for p in result.passes
                            ],
                            "model_evaluations": est.get("model_evaluations"),
                            "model_s": est.get("model_s"),
                            "overhead_s": result.overhead_s,
                            "wall_s": time.perf_counter() - t0,
                        }
                    )
                    r = runs[-1]
                    log(
                        f"{src.name} {preset} {ppd:g} ppd seed {seed}: {r['spp']} spp, "
                        f"{r['model_evaluations']} evaluations"
                    )
    return {
        "command": "python -m benchmarks.stop_trace",
        "commit": _commit(),
        "code": jod_bench.code_version(),
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "seconds": time.perf_counter() - start,
        "runs": runs,
    }


def _key(run: dict) -> tuple:
    return run["scene"], run["preset"], run["ppd"], run["seed"]


def compare(a: dict, b: dict) -> dict:
    """Runs in both traces: how many stop at the same spp with the same passes, the largest
    estimate difference, and the JOD model's seconds and evaluations of each."""
    by_key = {_key(r): r for r in b["runs"]}
    same = differ = 0
    worst = 0.0
    changed = []
    sums = {"a_model_s": 0.0, "b_model_s": 0.0, "a_evaluations": 0, "b_evaluations": 0}
    for ra in a["runs"]:
        rb = by_key.get(_key(ra))
        if rb is None:
            continue
        spp_a = [p[0] for p in ra["passes"]]
        spp_b = [p[0] for p in rb["passes"]]
        if ra["spp"] == rb["spp"] and spp_a == spp_b:
            same += 1
            for (_, ea), (_, eb) in zip(ra["passes"], rb["passes"], strict=True):
                if (ea is None) != (eb is None):
                    worst = math.inf
                elif ea is not None:
                    worst = max(worst, abs(ea - eb))
        else:
            differ += 1
            changed.append({"run": list(_key(ra)), "spp": [ra["spp"], rb["spp"]]})
        sums["a_model_s"] += ra["model_s"] or 0.0
        sums["b_model_s"] += rb["model_s"] or 0.0
        sums["a_evaluations"] += ra["model_evaluations"] or 0
        sums["b_evaluations"] += rb["model_evaluations"] or 0
    return {
        "a": {k: a[k] for k in ("commit", "code", "date", "machine")},
        "b": {k: b[k] for k in ("commit", "code", "date", "machine")},
        "runs_compared": same + differ,
        "same_stop": same,
        "different_stop": differ,
        "changed": changed,
        "max_estimate_difference_jod": worst,
        **sums,
        "model_s_ratio_b_over_a": sums["b_model_s"] / sums["a_model_s"]
        if sums["a_model_s"]
        else None,
    }


CLI = tk.Cli(
    __name__,
    __doc__,
    out=True,
    scenes=tk.Scenes(
        valid=lambda: (*tk.Scenes().valid_names(), *realscenes.load_manifest()),
        default=lambda args: (*jod_bench.FULL.suite, *jod_bench.FULL.held_out),
        help="suite and held-out scenes (default: the judged benchmark's)",
    ),
)
CLI.add_argument("--compare", nargs=2, type=Path, metavar="JSON", help="two traces to compare")


def _main(args) -> int:
    if args.compare:
        result = compare(*(tk.read_json(p) for p in args.compare))
        print(json.dumps(result, indent=1))
        return 0 if result["different_stop"] == 0 else 1
    try:
        data = trace(
            list(args.scenes),
            presets=jod_bench.PRESETS,
            ppds=jod_bench.FULL.ppds,
            seeds=jod_bench.FULL.seeds,
            log=tk.log,
        )
    except (realscenes.RealSceneError, OSError) as exc:
        raise tk.BadInput(exc) from None
    path = Path(args.out) / NAME
    tk.write_json(path, data)
    print(f"{len(data['runs'])} runs in {data['seconds']:.0f} s: {path}")
    return 0


main = CLI.entry(_main)

if __name__ == "__main__":
    raise SystemExit(main())
