"""How fast is every metric in metric_core.MODELS, against a bare rfft2 and HDR-FLIP?

Asked by issue 2.

For each model and each size (512 x 360, the paper's; 1024 x 1024; 1920 x 1080) this times, on
seeded random HDR float32 images:

* ``metric_core.prepare`` on an H x W luminance array (the prepared transform; the controller
  calls it once per frame) and on the H x W x 3 RGB array it came from;
* ``metric_core.compare`` on two prepared images;
* ``metric_core.distance`` (both checks, both transforms and the comparison).

In the same run it times ``scipy.fft.rfft2`` of the same float32 luminance array (workers =
``os.cpu_count()``, as metric_core uses) and ``flip_evaluator.evaluate(ref, test, "HDR")`` on
the same pairs as H x W x 3 float32 at the metrics' pixels per degree. Every timing is the median
of several repeats after warm-up calls; megapixels per second are ``H * W / 1e6 / median`` (for
compare, distance and FLIP: per image pair).

Targets (issue 2): one transform of model1 and model3 at 1920 x 1080 at >= 60 Mpix/s and within
3x of rfft2.

    python -m benchmarks.metric_speed [--repeats 11] [--flip-repeats 3] [--no-flip] [--out DIR]

Prints a markdown table and writes ``metric_speed.json`` in the results folder.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from datetime import UTC, datetime

import numpy as np
import scipy
import scipy.fft

import metric_core as mc
from benchmarks import toolkit as tk
from metric_core.metrics import FFT_WORKERS

#: (height, width), named width x height as usual.
SIZES = [(360, 512), (1024, 1024), (1080, 1920)]
#: Field of view of every comparison: the paper's 35 deg.
FOV_DEG = 35.0
TARGET_MPIX_S = 60.0
TARGET_RFFT_RATIO = 3.0
TARGET_MODELS = ("model1", "model3")
TARGET_SIZE = (1080, 1920)
SEED = 2025


def _timed(fn, *, repeats: int, warmup: int) -> dict:
    """Median, quartiles and raw seconds of ``fn()`` over ``repeats`` calls after ``warmup``."""
    first = None
    for i in range(warmup):
        t0 = time.perf_counter()
        fn()
        if i == 0:
            first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    q = np.percentile(times, [25, 50, 75])
    return {
        "median_s": float(statistics.median(times)),
        "p25_s": float(q[0]),
        "p75_s": float(q[2]),
        "first_s": first,
        "times_s": times,
    }


def _images(shape):
    rng = np.random.default_rng([SEED, *shape])
    ref = (50.0 * rng.lognormal(0.0, 1.0, size=shape)).astype(np.float32)
    test = (ref * (1.0 + 0.1 * rng.uniform(-1.0, 1.0, size=shape))).astype(np.float32)
    # RGB with the same luminance: Rec. 709 weights sum to 1, so grey RGB = luminance.
    return ref, test, np.repeat(ref[..., None], 3, axis=2), np.repeat(test[..., None], 3, axis=2)


def _machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "fft_workers": FFT_WORKERS,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "platform": platform.platform(),
        "load_average_at_start": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }


def run(repeats: int, flip_repeats: int, with_flip: bool, sizes=SIZES) -> dict:
    flip = None
    if with_flip:
        try:
            import flip_evaluator as flip
        except ImportError:
            tk.log("flip_evaluator is not installed (pip install flip-evaluator); skipping FLIP")
    result = {
        "date_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": _machine(),
        "fov_deg": FOV_DEG,
        "repeats": repeats,
        "flip_repeats": flip_repeats,
        "sizes": {},
    }
    for shape in sizes:
        h, w = shape
        mpix = h * w / 1e6
        ref, test, ref_rgb, test_rgb = _images(shape)
        entry = {"height": h, "width": w, "megapixels": mpix, "models": {}}
        rfft = _timed(
            lambda: scipy.fft.rfft2(ref, workers=os.cpu_count()), repeats=repeats, warmup=3
        )
        entry["rfft2"] = {**rfft, "mpix_s": mpix / rfft["median_s"]}
        for name in mc.MODELS:
            kw = dict(model=name, fov_deg=FOV_DEG)
            prep = _timed(lambda: mc.prepare(ref, **kw), repeats=repeats, warmup=2)
            prep_rgb = _timed(lambda: mc.prepare(ref_rgb, **kw), repeats=repeats, warmup=1)
            pa, pb = mc.prepare(ref, **kw), mc.prepare(test, **kw)
            comp = _timed(lambda: mc.compare(pa, pb), repeats=repeats, warmup=2)
            dist = _timed(lambda: mc.distance(ref, test, **kw), repeats=repeats, warmup=1)
            entry["models"][name] = {
                "prepare": {
                    **prep,
                    "mpix_s": mpix / prep["median_s"],
                    "rfft2_ratio": prep["median_s"] / rfft["median_s"],
                },
                "prepare_rgb": {**prep_rgb, "mpix_s": mpix / prep_rgb["median_s"]},
                "compare": {**comp, "mpix_s": mpix / comp["median_s"]},
                "distance": {
                    **dist,
                    "mpix_s": mpix / dist["median_s"],
                    "score": mc.distance(ref, test, **kw),
                },
            }
        if flip is not None:
            ppd = w / FOV_DEG
            call = lambda: flip.evaluate(
                ref_rgb, test_rgb, "HDR", applyMagma=False, parameters={"ppd": ppd}
            )
            n = flip_repeats if mpix > 0.5 else max(flip_repeats, 5)
            fl = _timed(call, repeats=n, warmup=1)
            _, mean_error, params = call()
            entry["flip_hdr"] = {
                **fl,
                "mpix_s": mpix / fl["median_s"],
                "ppd": ppd,
                "mean_error": float(mean_error),
                "parameters": {
                    k: (float(v) if isinstance(v, (int, float)) else str(v))
                    for k, v in params.items()
                },
            }
        result["sizes"][f"{w}x{h}"] = entry
        tk.log(f"done {w}x{h}")
    result["targets"] = _targets(result)
    return result


def _targets(result) -> dict:
    key = f"{TARGET_SIZE[1]}x{TARGET_SIZE[0]}"
    if key not in result["sizes"]:
        return {}
    out = {}
    for name in TARGET_MODELS:
        prep = result["sizes"][key]["models"][name]["prepare"]
        out[name] = {
            "mpix_s": prep["mpix_s"],
            "rfft2_ratio": prep["rfft2_ratio"],
            "mpix_s_met": prep["mpix_s"] >= TARGET_MPIX_S,
            "rfft2_ratio_met": prep["rfft2_ratio"] <= TARGET_RFFT_RATIO,
        }
    return out


def markdown(result) -> str:
    m = result["machine"]
    lines = [
        f"Date (UTC): {result['date_utc']}; CPU: {m['cpu']}, {m['cpu_count']} cores "
        f"(FFT workers {m['fft_workers']}), shared with other work (load average at start "
        f"{', '.join(f'{x:.2f}' for x in m['load_average_at_start'] or [])}); Python "
        f"{m['python']}, NumPy {m['numpy']}, SciPy {m['scipy']}. Field of view {result['fov_deg']} "
        f"deg. Median of {result['repeats']} repeats after warm-up (FLIP: "
        f"{result['flip_repeats']}, 5 at 512x360); Mpix/s per image (prepare, rfft2) or per "
        "image pair (compare, distance, FLIP).",
        "",
        "| size | model | prepare ms | prepare Mpix/s | prepare / rfft2 | prepare RGB-in Mpix/s "
        "| compare ms | compare Mpix/s | distance ms | distance Mpix/s | first prepare ms (cold CSF grid) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for key, entry in result["sizes"].items():
        for name, t in entry["models"].items():
            lines.append(
                f"| {key} | {name} | {1e3 * t['prepare']['median_s']:.2f} | "
                f"{t['prepare']['mpix_s']:.0f} | {t['prepare']['rfft2_ratio']:.2f} | "
                f"{t['prepare_rgb']['mpix_s']:.0f} | {1e3 * t['compare']['median_s']:.2f} | "
                f"{t['compare']['mpix_s']:.0f} | {1e3 * t['distance']['median_s']:.2f} | "
                f"{t['distance']['mpix_s']:.0f} | {1e3 * t['prepare']['first_s']:.1f} |"
            )
    lines += [
        "",
        "| size | rfft2 ms | rfft2 Mpix/s | HDR-FLIP ms | HDR-FLIP Mpix/s | FLIP "
        "exposures | model3 distance / FLIP time |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key, entry in result["sizes"].items():
        r = entry["rfft2"]
        fl = entry.get("flip_hdr")
        m3 = entry["models"]["model3"]["distance"]["median_s"]
        if fl:
            flip_cols = (
                f"{1e3 * fl['median_s']:.0f} | {fl['mpix_s']:.3f} | "
                f"{int(float(fl['parameters'].get('numExposures', 0)))} | "
                f"{m3 / fl['median_s']:.4f}"
            )
        else:
            flip_cols = "n/a | n/a | n/a | n/a"
        lines.append(f"| {key} | {1e3 * r['median_s']:.2f} | {r['mpix_s']:.0f} | {flip_cols} |")
    if result["targets"]:
        lines += [
            "",
            f"Targets at {TARGET_SIZE[1]}x{TARGET_SIZE[0]} (one prepare): "
            f">= {TARGET_MPIX_S:.0f} Mpix/s and <= {TARGET_RFFT_RATIO:.0f}x rfft2.",
            "",
            "| model | Mpix/s | met | x rfft2 | met |",
            "|---|---:|---|---:|---|",
        ]
        for name, t in result["targets"].items():
            lines.append(
                f"| {name} | {t['mpix_s']:.0f} | {'yes' if t['mpix_s_met'] else 'NO'} "
                f"| {t['rfft2_ratio']:.2f} | {'yes' if t['rfft2_ratio_met'] else 'NO'} |"
            )
    return "\n".join(lines)


CLI = tk.Cli(__name__, __doc__, out=True)
CLI.add_argument("--repeats", type=int, default=11, help="timed calls per metric (median)")
CLI.add_argument("--flip-repeats", type=int, default=3, help="timed FLIP calls per size")
CLI.add_argument("--no-flip", action="store_true", help="skip HDR-FLIP")


def _main(args) -> int:
    result = run(args.repeats, args.flip_repeats, not args.no_flip)
    table = markdown(result)
    result["command"] = args.command
    tk.write_json(args.out / "metric_speed.json", result, indent=2)
    print(table)
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    sys.exit(main())
