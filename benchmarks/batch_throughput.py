"""How many jobs a second does the batch engine run on 1 and 2 Dask workers, and a plain loop?

Asked by issue 6.

    python -m benchmarks.batch_throughput              # the run in RESULTS.md
    python -m benchmarks.batch_throughput --small      # a quick one (fewer, smaller jobs)

The same job list, in one run, through four engines, each into a fresh output folder:

* **plain loop**: a fresh Python process that imports ``progressive``, sets the variant, then
  for each job calls ``progressive.render`` and writes the EXR and JSON (what a shell loop over
  ``progressive render`` does, without paying the interpreter start per job);
* **in-process**: ``run_batch(jobs, workers=0)``, the batch machinery (settings hashes, skip
  checks, checkpoints after every pass, atomic writes) in this process, without Dask;
* **Dask, 1 worker** and **Dask, 2 workers**: ``run_batch(jobs, workers=N)``, an embedded
  ``LocalCluster`` of N worker processes with one Dask thread each (Dr.Jit's pool at its
  default, one thread per core, in every process).

Each engine's time is split into *start-up* (interpreter, imports and variant for the plain loop;
cluster, worker processes and their set-up for Dask) and the *jobs* phase. Two workloads: small
jobs (128 x 96, where a job's serial parts dominate) and large ones (384 x 288, where the render
kernels do). Engines are interleaved and the whole set repeated; medians are reported.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import toolkit as tk
from progressive import batch

ROOT = tk.ROOT
SCENE = ROOT / "tests" / "data" / "small.xml"

#: name -> (width, height, jobs, max_spp)
WORKLOADS = {"small": (128, 96, 16, 64), "large": (384, 288, 8, 64)}
SMALL_WORKLOADS = {"small": (64, 48, 6, 16), "large": (192, 144, 4, 16)}

_PLAIN_LOOP = r"""
import json, sys, time
t0 = time.perf_counter()
import progressive
from progressive import mitsuba as adapter
from progressive.outputs import write_json
from metric_core.io import write_exr
from pathlib import Path
variant, _ = adapter.select_variant("auto")
t1 = time.perf_counter()
for job in json.loads(sys.argv[1]):
    r = progressive.render(job["scene"], defines=job["defines"], preset=job["preset"],
                           seed=job["seed"], progress=False, **job["overrides"])
    out = Path(job["output"])
    out.parent.mkdir(parents=True, exist_ok=True)
    write_exr(out, r.image)
    write_json(out.with_suffix(".json"), r.to_json_dict())
t2 = time.perf_counter()
print(json.dumps({"startup_s": t1 - t0, "jobs_s": t2 - t1}))
"""


def make_jobs(folder: Path, width: int, height: int, n: int, max_spp: int) -> list:
    """``n`` jobs of the test scene: seeds 0..n/2-1 at two thresholds (unequal lengths)."""
    seeds = list(range(max(1, n // 2)))
    spec = {
        "scenes": [str(SCENE)],
        "thresholds": [0.3, 0.15],
        "seeds": seeds,
        "max_spp": max_spp,
        "defines": {"width": str(width), "height": str(height)},
        "output": "{threshold}-seed{seed}.exr",
    }
    return batch.expand_jobs(spec, base_dir=folder)[:n]


def plain_loop(jobs) -> dict:
    payload = json.dumps(
        [
            {
                "scene": j.scene,
                "defines": dict(j.defines),
                "preset": j.preset,
                "seed": j.seed,
                "overrides": dict(j.overrides),
                "output": j.output,
            }
            for j in jobs
        ]
    )
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", _PLAIN_LOOP, payload],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    wall = time.perf_counter() - t0
    inner = json.loads(proc.stdout.strip().splitlines()[-1])
    return {
        "wall_s": wall,
        "startup_s": wall - inner["jobs_s"],
        "jobs_s": inner["jobs_s"],
        "n_workers": 1,
        "sum_job_s": inner["jobs_s"],
    }


def engine_run(jobs, workers: int) -> dict:
    r = batch.run_batch(jobs, workers=workers, progress=False, retries=0)
    if not r.ok:
        raise RuntimeError(f"batch failed: {[(j.name, j.error) for j in r.failed]}")
    return {
        "wall_s": r.wall_s,
        "startup_s": r.startup_s,
        "jobs_s": r.wall_s - r.startup_s,
        "n_workers": max(r.n_workers, 1),
        "spp": [j.spp for j in r.jobs],
        "sum_job_s": sum(j.job_s for j in r.jobs),
    }


ENGINES = {
    "plain loop": plain_loop,
    "in-process": lambda jobs: engine_run(jobs, 0),
    "Dask, 1 worker": lambda jobs: engine_run(jobs, 1),
    "Dask, 2 workers": lambda jobs: engine_run(jobs, 2),
}


CLI = tk.Cli(__name__, __doc__, small=True, out=True)
CLI.add_argument("--repeats", type=int, default=3, help="rounds of every engine (default 3)")


def run(args) -> int:
    workloads = SMALL_WORKLOADS if args.small else WORKLOADS
    load_before = os.getloadavg()
    t_all = time.perf_counter()
    runs: dict = {}
    tmp = Path(tempfile.mkdtemp(prefix="batch_throughput."))
    try:
        for rep in range(args.repeats):
            for wname, (w, h, n, max_spp) in workloads.items():
                names = list(ENGINES)
                names = names[rep % len(names) :] + names[: rep % len(names)]  # rotate the order
                for ename in names:
                    folder = tmp / f"{wname}-{ename.replace(' ', '_').replace(',', '')}-{rep}"
                    folder.mkdir(parents=True)
                    jobs = make_jobs(folder, w, h, n, max_spp)
                    m = ENGINES[ename](jobs)
                    runs.setdefault((wname, ename), []).append(m)
                    tk.log(
                        f"{wname:5s} {ename:16s} rep {rep}: jobs {m['jobs_s']:.2f} s, "
                        f"start-up {m['startup_s']:.2f} s"
                    )
                    shutil.rmtree(folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    rows = []
    for wname, (w, h, n, max_spp) in workloads.items():
        plain = statistics.median(m["jobs_s"] for m in runs[(wname, "plain loop")])
        one = statistics.median(m["jobs_s"] for m in runs[(wname, "Dask, 1 worker")])
        plain_min = min(m["jobs_s"] for m in runs[(wname, "plain loop")])
        one_min = min(m["jobs_s"] for m in runs[(wname, "Dask, 1 worker")])
        for ename in ENGINES:
            ms = runs[(wname, ename)]
            jobs_s = statistics.median(m["jobs_s"] for m in ms)
            best = min(m["jobs_s"] for m in ms)
            start_s = statistics.median(m["startup_s"] for m in ms)
            # Worker-seconds not spent inside a job (dispatch, waiting, the idle tail), per job.
            outside = statistics.median(
                (m["jobs_s"] * m["n_workers"] - m["sum_job_s"]) / n for m in ms
            )
            rows.append(
                {
                    "workload": wname,
                    "size": f"{w}x{h}",
                    "jobs": n,
                    "max_spp": max_spp,
                    "engine": ename,
                    "jobs_s": jobs_s,
                    "jobs_s_min": best,
                    "startup_s": start_s,
                    "jobs_per_s": n / jobs_s,
                    "vs_plain": jobs_s / plain,
                    "vs_plain_min": best / plain_min,
                    "speedup_vs_1_worker": one / jobs_s,
                    "speedup_vs_1_worker_min": one_min / best,
                    "outside_jobs_ms_per_job": 1000 * outside,
                    "all_jobs_s": [m["jobs_s"] for m in ms],
                    "all_sum_job_s": [m["sum_job_s"] for m in ms],
                    "all_startup_s": [m["startup_s"] for m in ms],
                }
            )
    meta = {
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "load_before": load_before,
        "load_after": os.getloadavg(),
        "python": platform.python_version(),
        "repeats": args.repeats,
        "wall_s": time.perf_counter() - t_all,
        "scale": "small" if args.small else "full",
        "default_workers": batch.default_workers(),
    }
    out = tk.write_json(
        args.out / f"batch_throughput{'_small' if args.small else ''}.json",
        {"meta": meta, "rows": rows},
        indent=2,
    )

    print(
        f"Date (UTC) {meta['date_utc']}; {meta['cores']} cores; load average before "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; median of {args.repeats}; "
        f"{meta['wall_s']:.0f} s wall.\n"
    )
    print(
        "| workload | engine | jobs | jobs phase s, median (min) | jobs/s | time vs plain "
        "loop, median (min) | speed-up vs 1 worker, median (min) | worker time outside "
        "jobs, ms/job | start-up s |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['workload']} {r['size']}, max {r['max_spp']} spp | {r['engine']} | "
            f"{r['jobs']} | {r['jobs_s']:.2f} ({r['jobs_s_min']:.2f}) | {r['jobs_per_s']:.2f} "
            f"| {r['vs_plain']:.2f} ({r['vs_plain_min']:.2f}) | "
            f"{r['speedup_vs_1_worker']:.2f} ({r['speedup_vs_1_worker_min']:.2f}) | "
            f"{r['outside_jobs_ms_per_job']:.0f} | {r['startup_s']:.2f} |"
        )
    print(f"\nRaw: {out}")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    sys.exit(main())
