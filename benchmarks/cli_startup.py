"""Where does a ``progressive render --time-limit`` process spend its time, idle and loaded?

Asked by issue 9.

The command counts its limit from the process's start, so the start-up is render time lost.
Each run is a real ``progressive render`` of the built-in Cornell box (256 x 256) to a
threshold it never reaches; a small driver runs the command's own ``main`` in a fresh
interpreter and records, in seconds since the process started (the clock the command's limit
uses), when the command module was imported, the numerics were imported (``progressive.api``),
the variant was set, the scene was loaded, the first renderer call began and ended, the last
call ended, the files were written and ``main`` returned; the parent measures the whole
process. The driver wraps those functions from an import hook, so nothing is imported earlier
than the command itself would import it. Medians (and the worst) over ``--reps`` runs, idle
and with ``--load`` busy processes on the CPUs.

    python -m benchmarks.cli_startup [--time-limit 4] [--load 2] [--reps 3]
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import toolkit as tk
from benchmarks.time_limit import busy_processes

#: The child: a meta-path hook wraps the command's stages as their modules finish loading.
_DRIVER = r"""
import importlib.abc, json, os, sys, time
import progressive.cli as cli

events = []

def mark(name):
    events.append((name, time.perf_counter() - cli.STARTED_AT))

mark("command_imported")

def wrap(owner, attr, label):
    inner = getattr(owner, attr)
    def wrapper(*a, **k):
        mark(label + "_start")
        out = inner(*a, **k)
        mark(label + "_end")
        return out
    setattr(owner, attr, wrapper)

def on_mitsuba(m):
    wrap(m, "select_variant", "variant")
    wrap(m, "load_scene", "scene")
    wrap(m.MitsubaRenderer, "render_pass", "call")

AFTER = {"progressive.api": lambda m: mark("numerics_imported"),
         "progressive.mitsuba": on_mitsuba,
         "progressive.outputs": lambda m: wrap(m, "write_render", "write")}

class Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name not in AFTER:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                run = spec.loader.exec_module
                def exec_module(module, run=run, name=name):
                    run(module)
                    AFTER[name](module)
                spec.loader.exec_module = exec_module
                return spec
        return None

sys.meta_path.insert(0, Hook())
code = cli.main(sys.argv[1:])
mark("main_returned")
with open(os.environ["CLI_STARTUP_EVENTS"], "w") as f:
    json.dump({"exit_code": code, "events": events}, f)
sys.stdout.flush(); sys.stderr.flush()
os._exit(code)
"""

#: (column, event, which occurrence): the timeline's stages, in order.
STAGES = (
    ("command imported", "command_imported", 0),
    ("numerics imported", "numerics_imported", 0),
    ("variant set", "variant_end", 0),
    ("scene loaded", "scene_end", 0),
    ("1st call starts", "call_start", 0),
    ("1st call ends", "call_end", 0),
    ("2nd call ends", "call_end", 1),
    ("last call ends", "call_end", -1),
    ("files written", "write_end", 0),
    ("main returns", "main_returned", 0),
)


def one_run(limit_s: float, folder: Path) -> dict:
    events_path = folder / "events.json"
    env = dict(os.environ, CLI_STARTUP_EVENTS=str(events_path))
    t0 = time.perf_counter()
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            _DRIVER,
            "render",
            "-o",
            str(folder / "c.exr"),
            "--threshold",
            "1e-6",
            "--max-spp",
            str(1 << 22),
            "--time-limit",
            str(limit_s),
            "-q",
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    process_s = time.perf_counter() - t0
    if done.returncode not in (0, 1):
        raise RuntimeError(f"the command failed ({done.returncode}): {done.stderr.strip()}")
    data = json.loads(events_path.read_text())
    by_name: dict[str, list[float]] = {}
    for name, t in data["events"]:
        by_name.setdefault(name, []).append(t)
    row = {
        "exit_code": data["exit_code"],
        "process_s": process_s,
        "calls": len(by_name.get("call_end", [])),
    }
    for column, name, i in STAGES:
        times = by_name.get(name, [])
        row[column] = times[i] if times and (i < len(times) or i == -1) else None
    return row


CLI = tk.Cli(__name__, __doc__, out=True)
CLI.add_argument("--time-limit", type=float, default=4.0, help="seconds (default 4)")
CLI.add_argument("--load", type=int, default=2, help="busy processes for the loaded runs")
CLI.add_argument("--reps", type=int, default=3, help="runs of each (default 3)")


def run(args) -> int:
    rows = []
    load_avg = {}
    with tempfile.TemporaryDirectory() as tmp:
        one_run(args.time_limit, Path(tmp))  # the kernel cache and the page cache, warmed
        for load in (0, args.load):
            with busy_processes(load) as load_avg[load]:
                for _ in range(args.reps):
                    rows.append({"load": load, **one_run(args.time_limit, Path(tmp))})

    columns = [c for c, _, _ in STAGES] + ["process exits"]
    print(
        f"Seconds since the process started; --time-limit {args.time_limit:g}; median "
        f"(worst) of {args.reps} runs."
    )
    print("| load | " + " | ".join(columns) + " | calls |")
    print("|---|" + "---|" * (len(columns) + 1))
    summary = []
    for load in (0, args.load):
        sel = [r for r in rows if r["load"] == load]
        cells, entry = [], {"load": load, "load_average_at_start": load_avg[load]}
        for column in columns:
            key = "process_s" if column == "process exits" else column
            values = [r[key] for r in sel if r[key] is not None]
            if not values:
                cells.append("-")
                continue
            med, worst = statistics.median(values), max(values)
            entry[column] = {"median_s": med, "worst_s": worst}
            cells.append(f"{med:.2f} ({worst:.2f})")
        calls = statistics.median(r["calls"] for r in sel)
        entry["calls_median"] = calls
        summary.append(entry)
        print(f"| {load} | " + " | ".join(cells) + f" | {calls:g} |")
    print(
        "load average when each set began: "
        + "; ".join(
            f"load {k}: " + ", ".join(f"{v:.2f}" for v in avg) for k, avg in load_avg.items()
        )
    )
    out = tk.write_json(
        args.out / "cli_startup.json",
        {
            "time_limit_s": args.time_limit,
            "load": args.load,
            "machine": platform.platform(),
            "cpus": os.cpu_count(),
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
