"""What share of a 1080p render to `final` does the JOD stop's controller take, beside the visibility's?

    nice -n 10 python -m benchmarks.jod_cost                          # 1920 x 1080, cornell_box
    nice -n 10 python -m benchmarks.jod_cost --scenes downlights      # a scene that needs ~700 spp
    python -m benchmarks.jod_cost --small                             # 320 x 180, to try it

Issue 20, part 4 (goal: the controller <= 5% of the wall time). Each scene is rendered at the
size asked for with the ``final`` preset twice, in the jod unit (the presets') and in the
visibility unit (the preset's quality through ``quality.json``), seed 0, at 60 ppd, in one
process after a warm-up pass that compiles the kernels. The controller's time is everything
outside the renderer's passes (``result.overhead_s = wall_s - render_s``: developing frames,
both estimators, the JOD model, bookkeeping); the JOD model's own seconds and evaluations are
``result.estimator``. The machine's load average is recorded before and after each run:
timings are only comparable on a quiet machine.
"""

from __future__ import annotations

import os
import platform
import time

import progressive

from . import toolkit as tk

UNITS = ("jod", "visibility")


def _load() -> float:
    return os.getloadavg()[0]


def run_scene(name: str, width: int, height: int, *, max_spp: int) -> list[dict]:
    renderer = tk.renderer(name, width=width, height=height)
    renderer.render_pass(2, 12345)  # compile outside the measurement
    rows = []
    for unit in UNITS:
        load_before = _load()
        t0 = time.perf_counter()
        result = progressive.render_renderer(
            renderer,
            preset="final",
            seed=0,
            overrides={"unit": unit, "viewing": "display", "ppd": 60.0, "max_spp": max_spp},
        )
        wall = time.perf_counter() - t0
        est = result.estimator or {}
        rows.append(
            {
                "scene": name,
                "width": width,
                "height": height,
                "unit": unit,
                "spp": result.spp,
                "passes": len(result.passes),
                "stop_reason": result.stop_reason,
                "wall_s": result.wall_s,
                "call_s": wall,
                "render_s": result.render_s,
                "controller_s": result.overhead_s,
                "share": result.overhead_s / result.wall_s,
                "model_evaluations": est.get("model_evaluations"),
                "model_s": est.get("model_s"),
                "estimated_jod": result.estimated_jod,
                "load_before": load_before,
                "load_after": _load(),
            }
        )
        tk.log(
            f"{name} {width}x{height} {unit}: {result.spp} spp, {result.stop_reason}, "
            f"controller {result.overhead_s:.1f} of {result.wall_s:.1f} s "
            f"({rows[-1]['share']:.1%}), load {load_before:.1f}-{rows[-1]['load_after']:.1f}"
        )
    return rows


def markdown(data: dict) -> str:
    lines = [
        f"{data['machine']}, {data['date']}; `{data['command']}`",
        "",
        "| scene | size | unit | spp | passes | wall s | in renderer s | controller s | "
        "share | JOD model: evaluations, s | load before–after |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in data["rows"]:
        model = (
            "–"
            if r["model_evaluations"] is None
            else f"{r['model_evaluations']}, {r['model_s']:.1f}"
        )
        lines.append(
            f"| {r['scene']} | {r['width']}×{r['height']} | {r['unit']} | {r['spp']} | "
            f"{r['passes']} | {r['wall_s']:.1f} | {r['render_s']:.1f} | "
            f"{r['controller_s']:.2f} | {r['share']:.1%} | {model} | "
            f"{r['load_before']:.1f}–{r['load_after']:.1f} |"
        )
    return "\n".join(lines) + "\n"


CLI = tk.Cli(
    __name__,
    __doc__,
    scenes=tk.Scenes(default=("cornell_box",)),
    small=True,
    out=True,
    reanalyse=True,
)
CLI.add_argument("--max-spp", type=int, default=4096, help="cap on every run's spp (default 4096)")


def run(args) -> int:
    saved = tk.saved_results(args, "jod_cost.json")
    if saved is not None:
        data = tk.read_json(saved)
    else:
        width, height = (320, 180) if args.small else (1920, 1080)
        rows = []
        for name in args.scenes:
            rows += run_scene(name, width, height, max_spp=args.max_spp)
        data = {
            "command": args.command,
            "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
            "rows": rows,
        }
        tk.write_json(args.out / ("jod_cost_small.json" if args.small else "jod_cost.json"), data)
    text = markdown(data)
    print(text)
    return 0


def _check(args) -> None:
    if args.max_spp < 16:
        raise tk.BadInput(f"--max-spp must be at least 16 (final's min_spp), got {args.max_spp}")


main = CLI.entry(run, check=_check)

if __name__ == "__main__":
    raise SystemExit(main())
