"""How long does one JOD take with our model (metric_core.cvvdp), beside ColorVideoVDP 0.5.7?

    nice -n 10 python -m benchmarks.jod_speed               # 256^2 .. 3840 x 2160, both models
    python -m benchmarks.jod_speed --no-cvvdp               # ours only (no PyTorch needed)

For each size a seeded textured reference and a noisy test; per model the best of
``--repeats`` (default 3) wall-clock times of one pair (ours: ``metric_core.jod``, which prepares the
reference and scores the test; also ``prepare`` and ``score`` apart, the split the progressive
loop uses), the CPU time of the same call, and our peak memory (``tracemalloc``: NumPy reports
its buffers to it). ColorVideoVDP runs on the CPU with :data:`CVVDP_THREADS` PyTorch
threads (the machine's cores, as ours uses them). The machine's load (``uptime``) is recorded: on a shared machine the times
are indicative only, rerun in a quiet window. Results: ``benchmarks/results/jod_speed.json``.
"""

from __future__ import annotations

import os
import time
import tracemalloc

import numpy as np

import metric_core as mc
from benchmarks import toolkit as tk

CLI = tk.Cli(
    __name__,
    __doc__,
    out=True,
    reanalyse=True,
    judge=lambda args: not args.no_cvvdp and not args.reanalyse,
)
CLI.add_argument("--no-cvvdp", action="store_true", help="time our model only (no PyTorch needed)")
CLI.add_argument("--repeats", type=int, default=3, help="best of this many calls (default 3)")
RESULTS_JSON = "jod_speed.json"
#: PyTorch threads of the judge here: the machine's cores, as our model uses them.
CVVDP_THREADS = os.cpu_count() or 1
SIZES = ((256, 256), (540, 960), (1080, 1920), (2160, 3840))
PPD = 60.0


def _pair(h: int, w: int):
    import scipy.ndimage

    rng = np.random.default_rng(h * 7919 + w)
    ref = scipy.ndimage.gaussian_filter(
        rng.lognormal(0, 0.8, (h, w, 3)).astype(np.float32), (1.5, 1.5, 0)
    )
    test = np.maximum(ref + 0.05 * rng.standard_normal(ref.shape, dtype=np.float32), 0)
    return test.astype(np.float32), ref.astype(np.float32)


def _best(fn, repeats: int) -> tuple:
    wall, cpu = [], []
    for _ in range(repeats):
        c, t = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def measure(h: int, w: int, *, repeats: int, with_cvvdp: bool) -> dict:
    test, ref = _pair(h, w)
    model = mc.JodModel(ppd=PPD)
    row = {"width_px": w, "height_px": h, "pixels": w * h}
    row["ours_s"], row["ours_cpu_s"] = _best(lambda: model.judge(test, ref), repeats)
    prepared = model.prepare(ref)
    row["ours_prepare_s"], _ = _best(lambda: model.prepare(ref), repeats)
    row["ours_score_s"], _ = _best(lambda: model.score(prepared, test), repeats)
    prepared = None  # freed before the memory is measured
    tracemalloc.start()
    model.judge(test, ref)
    row["ours_peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    if with_cvvdp:
        j = tk.Judge(ppd=PPD, luminance_scale=100.0, with_flip=False, threads=CVVDP_THREADS)
        j.jod(test, ref)  # builds its pyramid for this size once, as in use
        row["cvvdp_s"], row["cvvdp_cpu_s"] = _best(lambda: j.jod(test, ref), repeats)
        row["speedup"] = row["cvvdp_s"] / row["ours_s"]
    return row


def markdown(data: dict) -> str:
    rows = data["rows"]
    cv = "cvvdp_s" in rows[0]
    head = "| size | ours: jod() s | prepare s | score s | ours CPU s | ours peak MB |"
    head += " cvvdp s | cvvdp / ours |" if cv else ""
    lines = [head, "|" + " --- |" * (8 if cv else 6)]
    base = rows[0]
    for r in rows:
        line = (
            f"| {r['width_px']} x {r['height_px']} | {r['ours_s']:.3f} | "
            f"{r['ours_prepare_s']:.3f} | {r['ours_score_s']:.3f} | {r['ours_cpu_s']:.3f} | "
            f"{r['ours_peak_mb']:.0f} |"
        )
        if cv:
            line += f" {r['cvvdp_s']:.3f} | {r['speedup']:.1f}x |"
        lines.append(line)
    per_px = [r["ours_cpu_s"] / r["pixels"] * 1e9 for r in rows]
    lines += [
        "",
        "Ours, CPU ns per pixel: "
        + ", ".join(f"{r['width_px']}x{r['height_px']} {p:.0f}" for r, p in zip(rows, per_px))
        + f" (linear in pixels if constant; {base['width_px']}x{base['height_px']} pays the "
        "fixed costs).",
        f"`uptime` before: {data['uptime_before']}; after: {data['uptime_after']}",
    ]
    return "\n".join(lines) + "\n"


def check(args) -> None:
    if args.repeats < 1:
        raise tk.BadInput(f"--repeats must be at least 1, got {args.repeats}")


def run(args) -> int:
    saved = tk.saved_results(args, RESULTS_JSON)
    if saved is not None:
        print(markdown(tk.read_json(saved)), end="")
        return 0
    with_cvvdp = not args.no_cvvdp
    data = {
        "uptime_before": os.popen("uptime").read().strip(),
        "ppd": PPD,
        "rows": [],
        "cvvdp_threads": CVVDP_THREADS if with_cvvdp else None,
        "command": args.command,
    }
    mc.jod(*_pair(64, 64), ppd=PPD)  # first-call costs (table reads) outside the timings
    for h, w in SIZES:
        data["rows"].append(measure(h, w, repeats=args.repeats, with_cvvdp=with_cvvdp))
        tk.log(f"  {w}x{h}: {data['rows'][-1]}")
    data["uptime_after"] = os.popen("uptime").read().strip()
    tk.write_json(args.out / RESULTS_JSON, data)
    text = markdown(data)
    tk.write_text(args.out / "jod_speed.md", text)
    print(text, end="")
    return 0


main = CLI.entry(run, check=check)

if __name__ == "__main__":
    raise SystemExit(main())
