"""How much does the tev live view slow a render: its passes, and the loop between them?

Asked by issue 23 ("sending never slows a pass by more than the copy of the frame").

Renders the built-in Cornell box (512 x 512 by default) on the default variant in fixed passes
of 16 spp to 256 spp (a target it cannot meet, so every run renders the same passes), three
ways, interleaved round by round so that a change in the machine's load hits all three alike:

- ``off``: no live view;
- ``on``: ``tev`` set, a receiver in another process (it reads and drops what a tev would
  decode: tev's own work is in its own process, as here);
- ``absent``: ``tev`` set to a port where nothing listens (the warning path).

Per run: the median seconds of a pass inside the renderer, and the loop's own seconds per pass
(wall time minus renderer time, over the passes). The claim to check: the view costs the
render's thread no more than one copy of the frame per pass, which is timed on its own
(``copy ms``), as is one ``LiveView.show`` call with a receiver connected (``show ms``).

    python -m benchmarks.live_view_overhead [--resolution 512] [--max-spp 256] [--rounds 3]
    python -m benchmarks.live_view_overhead --unit jod    # the presets' unit and its region map
"""

from __future__ import annotations

import os
import platform
import socket
import statistics
import subprocess
import sys
import time
import warnings

import numpy as np

import progressive
from benchmarks import toolkit as tk
from progressive import mitsuba as adapter
from progressive.live import LiveView

CLI = tk.Cli(__name__, __doc__, out=True)
CLI.add_argument("--resolution", type=int, default=512, help="pixels, square (default 512)")
CLI.add_argument("--max-spp", type=int, default=256, help="samples per pixel (default 256)")
CLI.add_argument("--rounds", type=int, default=3, help="rounds of the three runs (default 3)")
CLI.add_argument(
    "--unit",
    choices=("visibility", "jod"),
    default="visibility",
    help="the stop's unit (default visibility; jod: the presets' unit, whose region map the "
    "view's thread computes or predicts; written to live_view_overhead_jod.json)",
)

#: A target each unit cannot meet within the passes, so that every run renders the same passes.
UNREACHABLE = {"visibility": 1e-6, "jod": 9.999}

#: A receiver that accepts connections and reads everything (what tev's socket loop does before
#: it decodes); it prints the bytes read when its stdin closes.
_RECEIVER = """
import socket, sys, threading
server = socket.create_server(("127.0.0.1", 0))
print(server.getsockname()[1], flush=True)
total = [0]
def serve(conn):
    with conn:
        while chunk := conn.recv(1 << 20):
            total[0] += len(chunk)
def accept():
    while True:
        conn, _ = server.accept()
        threading.Thread(target=serve, args=(conn,), daemon=True).start()
threading.Thread(target=accept, daemon=True).start()
sys.stdin.read()
print(total[0], flush=True)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(renderer, *, max_spp: int, tev: str, unit: str) -> dict:
    r = progressive.render_renderer(
        renderer,
        preset="preview",
        live_name="benchmark",
        overrides=dict(
            schedule="fixed",
            initial_spp=16,
            increment_spp=16,
            threshold=UNREACHABLE[unit],
            unit=unit,
            max_spp=max_spp,
            tev=tev,
        ),
    )
    seconds = [p.seconds for p in r.passes]
    return {
        "passes": len(r.passes),
        "pass_s_median": statistics.median(seconds),
        "render_s": r.render_s,
        "wall_s": r.wall_s,
        "loop_s_per_pass": (r.wall_s - r.render_s) / len(r.passes),
    }


def _time_ms(call, repeat: int = 20) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call()
        samples.append(time.perf_counter() - t0)
    return 1000 * statistics.median(samples)


def check(args) -> None:
    if args.rounds < 1 or args.resolution < 16 or args.max_spp < 32:
        raise tk.BadInput(
            "--rounds must be at least 1, --resolution at least 16 and --max-spp "
            "at least 32 (two passes of 16)"
        )


def run(args) -> int:
    variant, _warning = adapter.select_variant("auto")
    scene = adapter.load_scene(adapter.default_scene_dict(resolution=args.resolution))
    renderer = adapter.MitsubaRenderer(scene)
    renderer.render_pass(4, 12345)  # compile outside the measurement
    receiver = subprocess.Popen(
        [sys.executable, "-c", _RECEIVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        on = f"127.0.0.1:{int(receiver.stdout.readline())}"
        absent = f"127.0.0.1:{_free_port()}"
        rows = {"off": [], "on": [], "absent": []}
        for _ in range(args.rounds):
            for kind, tev in (("off", ""), ("on", on), ("absent", absent)):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the absent viewer's one warning
                    rows[kind].append(_run(renderer, max_spp=args.max_spp, tev=tev, unit=args.unit))
        frame = np.random.default_rng(0).random(
            (args.resolution, args.resolution, 3), dtype=np.float32
        )
        copy_ms = _time_ms(lambda: np.array(frame, copy=True))
        view = LiveView(
            on,
            "benchmark-show",
            width=args.resolution,
            height=args.resolution,
            channels=3,
            map_name=f"estimate.{args.unit}",
            tile_px=16,
        )
        show_ms = _time_ms(lambda: view.show(frame))
        view.close()
        receiver.stdin.close()
        received = int(receiver.stdout.readline())
    finally:
        receiver.kill()
    load = os.getloadavg()
    summary = {
        k: {
            "pass_s_median": statistics.median(r["pass_s_median"] for r in v),
            "loop_s_per_pass": statistics.median(r["loop_s_per_pass"] for r in v),
            "wall_s": statistics.median(r["wall_s"] for r in v),
        }
        for k, v in rows.items()
    }
    base = summary["off"]
    print(
        f"variant {variant}, unit {args.unit}, {args.resolution}x{args.resolution}, passes of 16 spp to "
        f"{args.max_spp}, {args.rounds} rounds, {platform.machine()}, {time.strftime('%Y-%m-%d')}"
        f", load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}"
    )
    print("| live view | pass s (median) | ratio | loop s per pass | loop - off, ms | wall s |")
    print("|---|---|---|---|---|---|")
    for kind, s in summary.items():
        print(
            f"| {kind} | {s['pass_s_median']:.4f} | "
            f"{s['pass_s_median'] / base['pass_s_median']:.3f} | {s['loop_s_per_pass']:.4f} | "
            f"{1000 * (s['loop_s_per_pass'] - base['loop_s_per_pass']):+.1f} | "
            f"{s['wall_s']:.2f} |"
        )
    print(
        f"one copy of the frame: {copy_ms:.2f} ms; one LiveView.show: {show_ms:.2f} ms; "
        f"bytes the receiver read: {received / 2**20:.1f} MiB"
    )
    name = "live_view_overhead.json" if args.unit == "visibility" else "live_view_overhead_jod.json"
    tk.write_json(
        args.out / name,
        {
            "command": args.command,
            "variant": variant,
            "unit": args.unit,
            "resolution": args.resolution,
            "max_spp": args.max_spp,
            "rounds": rows,
            "summary": summary,
            "copy_ms": copy_ms,
            "show_ms": show_ms,
            "received_bytes": received,
            "load_average": load,
        },
        indent=2,
    )
    return 0


main = CLI.entry(run, check=check)


if __name__ == "__main__":
    raise SystemExit(main())
