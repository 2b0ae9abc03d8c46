"""How close to its time limit does a render stop, idle and under artificial CPU load?

Asked by issue 9.

The target: within 10% of the limit or 0.2 s, whichever is larger. Renders the built-in Cornell
box (256 x 256, llvm where libLLVM is found) to a threshold it never reaches, with a time limit,
through ``progressive.render`` (wall time of the call) and through ``progressive render`` (wall
time of the whole process, which counts from its start), each idle and with ``--load`` busy
processes spinning on the CPUs. ``split`` is the loop as shipped (the last pass in calls of at
most 2% of the limit, the deadline checked between them); ``unsplit`` makes that share
huge, which is the loop before issue 9 (a pass sized from the previous pass's speed, in one
call). Both run side by side in one process, so their ratio is fair on a noisy machine.

    python -m benchmarks.time_limit [--limits 1 2 4] [--cli-limits 4 8] [--resume-limits 1 2]
        [--load 2] [--reps 2] [--tag NAME]     # writes results/time_limit[_NAME].json

``--resume-limits`` adds ``api resume`` rows: ``progressive.render`` continued from a 512-spp
checkpoint, whose first pass has no measured speed (an empty ``--limits`` or ``--cli-limits``
leaves those rows out).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import progressive
from benchmarks import toolkit as tk
from progressive import mitsuba as adapter
from progressive.loop import schedule

RESOLUTION = 256
#: The checkpoint the ``resume`` rows continue from: its next pass is as large again, seconds
#: of work that no speed measured in this process can size.
RESUME_FROM_SPP = 512


def _spin() -> None:
    while True:
        pass


@contextlib.contextmanager
def busy_processes(count: int):
    """``count`` processes spinning on the CPU for the duration of the block (the artificial
    load of the time-limit benchmarks); yields the load average once they have started."""
    spinners = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(count)]
    for p in spinners:
        p.start()
    try:
        time.sleep(0.5 if count else 0.0)
        yield os.getloadavg()
    finally:
        for p in spinners:
            p.terminate()
            p.join()


def _target_s(limit_s: float) -> float:
    return limit_s + max(0.1 * limit_s, 0.2)


def _api_run(scene, limit_s: float, split: bool) -> float:
    saved = schedule.TIME_SLICE_SHARE, schedule.MIN_SLICE_S
    if not split:
        schedule.TIME_SLICE_SHARE = schedule.MIN_SLICE_S = 1e9  # one call per pass
    try:
        t0 = time.perf_counter()
        r = progressive.render(
            scene, threshold=1e-6, max_spp=1 << 22, time_limit=limit_s, progress=False, seed=1
        )
        wall = time.perf_counter() - t0
    finally:
        schedule.TIME_SLICE_SHARE, schedule.MIN_SLICE_S = saved
    assert r.stop_reason == "time_limit", r.stop_reason
    return wall


def _resume_run(scene, limit_s: float, saved: Path, folder: Path) -> float:
    # A copy each time: the run writes its own passes into the checkpoint it resumes.
    ckpt = folder / "resume.ckpt.npz"
    shutil.copyfile(saved, ckpt)
    t0 = time.perf_counter()
    r = progressive.render(
        scene,
        threshold=1e-6,
        max_spp=1 << 22,
        time_limit=limit_s,
        progress=False,
        seed=1,
        checkpoint=ckpt,
        resume=True,
    )
    wall = time.perf_counter() - t0
    assert r.stop_reason == "time_limit" and r.resumed_from_spp == RESUME_FROM_SPP, r
    return wall


def _cli_run(limit_s: float, folder: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "progressive.cli",
            "render",
            "-o",
            str(folder / "cli.exr"),
            "--threshold",
            "1e-6",
            "--max-spp",
            str(1 << 22),
            "--time-limit",
            str(limit_s),
            "-q",
        ],
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    # Exit 1: the start-up (imports, variant, scene, first kernel) used the whole limit.
    assert done.returncode in (0, 1), done.stderr
    return wall, done.returncode


CLI = tk.Cli(__name__, __doc__, out=True)
CLI.add_argument(
    "--limits",
    type=float,
    nargs="*",
    default=[1.0, 2.0, 4.0],
    help="time limits of the progressive.render runs, seconds",
)
CLI.add_argument(
    "--cli-limits",
    type=float,
    nargs="*",
    default=[4.0, 8.0],
    help="time limits of the command's runs (it counts from its start)",
)
CLI.add_argument(
    "--resume-limits",
    type=float,
    nargs="*",
    default=[],
    help=f"time limits of progressive.render runs resumed from a "
    f"{RESUME_FROM_SPP}-spp checkpoint (default none)",
)
CLI.add_argument("--load", type=int, default=2, help="busy processes for the loaded runs")
CLI.add_argument("--reps", type=int, default=2, help="runs of each (default 2)")
CLI.add_argument(
    "--tag", default="", help="results file time_limit_TAG.json (default time_limit.json)"
)


def run(args) -> int:
    variant, _ = adapter.select_variant("auto")
    scene = adapter.load_scene(adapter.default_scene_dict(resolution=RESOLUTION))
    progressive.render(scene, max_spp=64, progress=False)  # compile outside the measurement
    rows = []
    load_avg = {}  # the machine is shared: what else ran shows here
    with tempfile.TemporaryDirectory() as tmp:
        saved = Path(tmp) / "saved.ckpt.npz"
        if args.resume_limits:
            progressive.render(
                scene,
                threshold=1e-6,
                max_spp=RESUME_FROM_SPP,
                progress=False,
                seed=1,
                checkpoint=saved,
            )
        for load in (0, args.load):
            with busy_processes(load) as load_avg[load]:
                for _rep in range(args.reps):
                    for limit_s in args.limits:
                        for mode in ("split", "unsplit"):
                            rows.append(
                                dict(
                                    load=load,
                                    limit_s=limit_s,
                                    mode=mode,
                                    via="api",
                                    wall_s=_api_run(scene, limit_s, mode == "split"),
                                )
                            )
                    for limit_s in args.resume_limits:
                        rows.append(
                            dict(
                                load=load,
                                limit_s=limit_s,
                                mode="split",
                                via="api resume",
                                wall_s=_resume_run(scene, limit_s, saved, Path(tmp)),
                            )
                        )
                    for limit_s in args.cli_limits:
                        wall, rc = _cli_run(limit_s, Path(tmp))
                        rows.append(
                            dict(
                                load=load,
                                limit_s=limit_s,
                                mode="split",
                                via="cli",
                                wall_s=wall,
                                exit_code=rc,
                            )
                        )
    for row in rows:
        row["over_s"] = row["wall_s"] - row["limit_s"]
        row["within_target"] = row["wall_s"] <= _target_s(row["limit_s"])
    print(
        "| load | limit s | via | mode | worst wall s | worst over s | within target | "
        "nothing rendered |"
    )
    print("|---|---|---|---|---|---|---|---|")
    keys = sorted({(r["load"], r["limit_s"], r["via"], r["mode"]) for r in rows})
    summary = []
    for load, limit_s, via, mode in keys:
        sel = [
            r
            for r in rows
            if (r["load"], r["limit_s"], r["via"], r["mode"]) == (load, limit_s, via, mode)
        ]
        worst = max(sel, key=lambda r: r["wall_s"])
        ok = all(r["within_target"] for r in sel)
        # Exit 1: the command's start-up (imports, variant, scene) used the whole limit.
        empty = sum(r.get("exit_code") == 1 for r in sel)
        summary.append(
            dict(
                load=load,
                limit_s=limit_s,
                via=via,
                mode=mode,
                worst_wall_s=worst["wall_s"],
                worst_over_s=worst["over_s"],
                all_within_target=ok,
                runs=len(sel),
                nothing_rendered=empty,
            )
        )
        print(
            f"| {load} | {limit_s:g} | {via} | {mode} | {worst['wall_s']:.2f} | "
            f"{worst['over_s']:+.2f} | {'yes' if ok else 'no'} ({len(sel)} runs) | "
            f"{empty if via == 'cli' else '-'} |"
        )
    print(
        "load average when each set began: "
        + "; ".join(
            f"load {k}: " + ", ".join(f"{v:.2f}" for v in avg) for k, avg in load_avg.items()
        )
    )
    out = tk.write_json(
        args.out / f"time_limit{'_' + args.tag if args.tag else ''}.json",
        {
            "variant": variant,
            "resolution": RESOLUTION,
            "machine": platform.platform(),
            "load": args.load,
            "load_average_at_start": load_avg,
            "rows": rows,
            "summary": summary,
        },
        indent=2,
    )
    print(f"wrote {out}")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    sys.exit(main())
