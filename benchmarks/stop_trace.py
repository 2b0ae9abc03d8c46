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

    python -m benchmarks.stop_trace --judge benchmarks/results/jod_bench_floor.json --out DIR
    python -m benchmarks.stop_trace --arm jod-m8 min_spp=8 --judge BENCH.json --out DIR

``--judge`` also judges every run's frame at its stop, in minutes instead of the judged
benchmark's half hour and more: by :class:`metric_core.JodModel` (ColorVideoVDP's still-image
path in NumPy, within 1.4e-6 JOD of ``cvvdp`` 0.5.7: ``benchmarks/RESULTS.md``), against the
references the judged benchmark certified and left in ``benchmarks/cache`` (it refuses a scene
without one: ``python -m benchmarks.jod_bench --only data`` makes them), and reads the judged
benchmark's rows from them (per group, display and preset: the share of runs that meet their
JOD, spp over the JOD oracle of ``BENCH.json``'s ladders, the scenes' geometric mean and worst,
|estimated - judged| at the stop), leaving out the (scene, display) pairs ``BENCH.json`` left
out. It is for trying a change to the stop before the judged run, which stays the result (its
second judge, FovVideoVDP, is not here). ``--arm NAME KEY=VALUE ...`` traces a stop other than
the shipped one, as the judged benchmark's ``--stop`` (``min_spp=8``; ``unit=jod
threshold+=0.1``: a threshold given without its unit is in the relative unit, as in a preset file).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import subprocess
import time
from pathlib import Path

import progressive
from benchmarks import jod_bench, presets_bench, realscenes
from benchmarks import jod_bench_report as report
from benchmarks import toolkit as tk
from progressive.units import UNITS, get_unit, register_unit

NAME = "stop_trace.json"
JOD = get_unit("jod")


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def trace(
    names,
    *,
    presets,
    ppds,
    seeds,
    arm=None,
    bench: dict | None = None,
    log=print,
    renderer_wrapper=None,
) -> dict:
    """Every run's decisions (see the module docstring), JSON-ready; with ``bench`` (a judged
    benchmark's JSON) every run judged at its stop too, and the rows read from them. A study
    that renders the passes otherwise gives ``renderer_wrapper(renderer)``, the renderer the
    runs get instead of the scene's own."""
    scale = jod_bench.FULL
    arm = arm or jod_bench.ARMS["jod"]
    runs = []
    start = time.perf_counter()
    sources = jod_bench.sources(scale, names)
    references = {}
    targets = {p: presets_bench.preset_target(p) for p in presets}
    targets.update((bench or {}).get("targets") or {})
    if bench is not None:
        for src in sources:  # all of them before the first render: a missing one is bad input
            ref = jod_bench.required_reference(src, scale, option="--judge")
            references[src.name] = ref.image
    for src in sources:
        renderer = src.renderer()
        renderer.render_pass(1, 12345)  # compile outside the runs
        if renderer_wrapper is not None:
            renderer = renderer_wrapper(renderer)
        for preset in presets:
            for ppd in ppds:
                for seed in seeds:
                    overrides = jod_bench.run_overrides(arm, preset, ppd, scale)
                    t0 = time.perf_counter()
                    result = progressive.render_renderer(
                        renderer, preset=preset, seed=seed, overrides=overrides
                    )
                    est = result.estimator or {}
                    judged = None
                    if src.name in references:
                        # In JOD whatever the arm's unit, at the run's display.
                        judged = JOD.measure(
                            result.image, references[src.name], settings=result.settings
                        )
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
                            # The preset's promise, which the judged benchmark judges every
                            # arm against (an arm's own threshold may leave no quality).
                            "target_jod": targets[preset],
                            "min_spp": result.settings.min_spp,
                            "judged_jod": judged,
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
    out = {
        "command": "python -m benchmarks.stop_trace",
        "commit": _commit(),
        "code": jod_bench.code_version(),
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "arm": {"name": arm.name, "overrides": arm.overrides},
        "seconds": time.perf_counter() - start,
        "runs": runs,
    }
    if bench is not None:
        out["judged"] = {
            "by": "metric_core.JodModel (ColorVideoVDP 0.5.7's still-image path in NumPy)",
            "references": "the judged benchmark's, cached",
            "rows": judged_rows(runs, bench),
        }
    return out


def judged_rows(runs: list, bench: dict) -> list:
    """The judged benchmark's rows of the arm (:func:`benchmarks.jod_bench_report.row_stats`)
    from judged runs: per group, display and preset, the oracle from ``bench``'s ladders, the
    (scene, display) pairs ``bench`` left out left out."""
    excluded = {
        (e["group"], float(e["ppd"]), e["scene"])
        for e in (bench.get("analysis") or {}).get("excluded", [])
    }
    keys = sorted(
        {(r["group"], r["ppd"], r["preset"]) for r in runs},
        key=lambda k: (report.GROUPS.index(k[0]), -k[1], jod_bench.PRESETS.index(k[2])),
    )
    rows = []
    for group, ppd, preset in keys:
        mine = [
            {**r, "jod": {"metric_core": r["judged_jod"]}}
            for r in runs
            if (r["group"], r["ppd"], r["preset"]) == (group, ppd, preset)
            and (group, float(ppd), r["scene"]) not in excluded
        ]
        if not mine:
            continue
        quality, min_spp = mine[0]["target_jod"], mine[0]["min_spp"]
        names = sorted({r["scene"] for r in mine})
        oracle = {
            s: report.oracle_spp(bench["ladders"][s], ppd, quality)
            for s in names
            if s in bench.get("ladders", {})
        }
        stats = report.row_stats(mine, names, oracle, quality, min_spp, True, judge="metric_core")
        errors = report.estimate_errors(mine, judge="metric_core")  # {} in a unit without JOD
        rows.append(
            {
                "group": group,
                "ppd": ppd,
                "preset": preset,
                "target_jod": quality,
                **{k: v for k, v in stats.items() if k != "scene_ratios"},
                "est_error_median": errors.get("est_abs_median"),
                "est_error_p90": errors.get("est_abs_p90"),
                "misses": [
                    f"{r['scene']} seed {r['seed']}: {r['judged_jod']:.2f}"
                    for r in mine
                    if r["judged_jod"] < quality
                ],
            }
        )
    return rows


def rows_markdown(rows: list) -> str:
    """The judged rows as a table (ratios of the arm's spp to the oracle's)."""
    lines = [
        "| group | ppd | preset | met | spp / oracle | scenes: geomean, worst | "
        "\\|est - judged\\| median, p90 | misses |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = r.get("oracle_ratio")
        scenes = (
            f"{r['scene_geomean']:.2f}, {r['scene_worst']:.2f}" if "scene_geomean" in r else "-"
        )
        est = (
            "-"
            if r["est_error_median"] is None
            else f"{r['est_error_median']:.2f}, {r['est_error_p90']:.2f}"
        )
        lines.append(
            f"| {r['group']} | {r['ppd']:g} | {r['preset']} | {r['met']:.0%} | "
            f"{'-' if ratio is None else f'{ratio:.2f}'} | {scenes} | {est} | "
            f"{'; '.join(r['misses']) or '-'} |"
        )
    return "\n".join(lines) + "\n"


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
CLI.add_argument(
    "--judge",
    type=Path,
    metavar="BENCH_JSON",
    help="judge every stop against the judged benchmark's cached references; the oracle and "
    "the scenes left out from this judged benchmark's JSON (e.g. "
    "benchmarks/results/jod_bench_floor.json)",
)
CLI.add_argument(
    "--arm",
    nargs="+",
    metavar="WORD",
    help="NAME KEY=VALUE ...: trace this stop instead of the shipped one (as jod_bench --stop)",
)


@contextlib.contextmanager
def registered(units):
    """A study's units in the registry while it runs, and only then: a process that imports the
    study (the tests') keeps the registry the package ships."""
    added = [u.name for u in units if u.name not in UNITS]
    for unit in units:
        register_unit(unit)
    try:
        yield
    finally:
        for name in added:
            UNITS.pop(name, None)


def add_judge_option(cli) -> None:
    """A study's ``--judge BENCH_JSON`` option (the judged benchmark's JSON)."""
    cli.add_argument(
        "--judge",
        type=Path,
        metavar="BENCH_JSON",
        help="the judged benchmark's JSON (e.g. benchmarks/results/jod_bench_floor.json)",
    )


def judge_study(
    judge,
    *,
    units,
    variants,
    out: Path,
    prefix: str,
    command: str,
    hint="",
    renderer_wrapper=None,
    record: dict | None = None,
) -> None:
    """A study's judged traces: the shipped stop, then each of ``variants`` (``(name, unit)``),
    the study's ``units`` registered while they run (every arm on ``renderer_wrapper``'s
    renderers, where given); each arm's JSON (with ``record``: the study's parameters) and rows
    written as ``PREFIX_ARM.{json,md}`` in ``out`` and its rows printed."""
    if judge is None:
        raise tk.BadInput(
            "--judge: give the JSON python -m benchmarks.jod_bench wrote "
            f"(e.g. benchmarks/results/jod_bench_floor.json){hint}"
        )
    bench = read_judged_benchmark(judge)
    names = [*jod_bench.FULL.suite, *jod_bench.FULL.held_out]
    arms = [jod_bench.ARMS["jod"]] + [
        jod_bench.Arm(name, {"unit": unit}, command) for name, unit in variants
    ]
    for arm in arms:
        with registered(units):
            data = trace_full(names, arm=arm, bench=bench, renderer_wrapper=renderer_wrapper)
        data["command"] = command
        data.update(record or {})
        table = rows_markdown(data["judged"]["rows"])
        tk.write_json(out / f"{prefix}_{arm.name}.json", data)
        tk.write_text(out / f"{prefix}_{arm.name}.md", table)
        print(f"## {arm.name} ({data['seconds']:.0f} s)\n\n{table}\n")


def read_judged_benchmark(path: Path) -> dict:
    """The judged benchmark's JSON at ``path``, for ``--judge`` (bad input: missing, or not a
    judged benchmark's)."""
    if not path.is_file():
        raise tk.BadInput(
            f"--judge {path}: no such file; give the JSON python -m "
            "benchmarks.jod_bench wrote (e.g. benchmarks/results/jod_bench_floor.json)"
        )
    bench = tk.read_json(path)
    if not isinstance(bench, dict) or "ladders" not in bench:
        raise tk.BadInput(
            f"--judge {path}: not a judged benchmark's JSON (it has no ladders); "
            "give one python -m benchmarks.jod_bench wrote"
        )
    return bench


def trace_full(names, *, arm=None, bench: dict | None = None, renderer_wrapper=None) -> dict:
    """:func:`trace` of the judged benchmark's presets, displays and seeds."""
    return trace(
        list(names),
        presets=jod_bench.PRESETS,
        ppds=jod_bench.FULL.ppds,
        seeds=jod_bench.FULL.seeds,
        arm=arm,
        bench=bench,
        log=tk.log,
        renderer_wrapper=renderer_wrapper,
    )


def _main(args) -> int:
    if args.compare:
        result = compare(*(tk.read_json(p) for p in args.compare))
        print(json.dumps(result, indent=1))
        return 0 if result["different_stop"] == 0 else 1
    arm = jod_bench.parse_arm(args.arm, option="--arm") if args.arm else None
    bench = read_judged_benchmark(args.judge) if args.judge else None
    try:
        data = trace_full(args.scenes, arm=arm, bench=bench)
    except (realscenes.RealSceneError, OSError) as exc:
        raise tk.BadInput(exc) from None
    path = Path(args.out) / NAME
    tk.write_json(path, data)
    if "judged" in data:
        table = rows_markdown(data["judged"]["rows"])
        tk.write_text(path.with_suffix(".md"), table)
        print(table)
    print(f"{len(data['runs'])} runs in {data['seconds']:.0f} s: {path}")
    return 0


main = CLI.entry(_main)

if __name__ == "__main__":
    raise SystemExit(main())
