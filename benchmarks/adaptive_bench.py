"""Does region-adaptive sampling beat the whole-frame stop, the oracle and a Cycles-style peer?

Asked by issue 5.

    python -m benchmarks.adaptive_bench            # the full run (RESULTS.md says how long)
    python -m benchmarks.adaptive_bench --small    # the CI-sized run
    python -m benchmarks.adaptive_bench --reanalyse   # the tables again from the saved JSON

Side by side in one run, per suite scene and seed, at each target (model3, life-size):

* **adaptive**: ``progressive`` with ``adaptive = true`` (every region below the threshold);
* **whole-frame**: the default controller (the pooled frame below the threshold);
* **oracle uniform**: a doubling trace to ``max_spp`` gives the true error of uniform renders at
  each power of two; the uniform spp with the *same whole-frame true error* as the adaptive
  render is read off it (log-log interpolation). "Fewer samples than the oracle at equal error"
  compares against that;
* **peer**: a Cycles-style per-pixel adaptive sampler (Blender's noise threshold): after the
  same 16-spp start, a pixel keeps doubling while ``sum_c |I - A| / (1e-4 + sqrt(sum_c I))``
  (I the current frame, A its first half, a 3 x 3 window maximum, as Cycles filters it) is above
  its threshold; the threshold is tuned in hindsight to the largest value whose renders meet the
  target on every scene.

Reported: total samples and wall time, the whole-frame true error, the worst region's true
error, FLIP, and seams: the true error map's mean on region borders over its mean inside regions
(1 = no seams).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

import metric_core
import progressive
from benchmarks import references
from benchmarks import toolkit as tk
from progressive import PassSums
from progressive import loop as controller
from progressive import mitsuba as adapter
from progressive import settings as settings_mod

MODEL = "model3"
WORST_FACTOR = 1.5
PEER_THRESHOLDS = (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125)


def _settings(**kw) -> progressive.Settings:
    # Issue 5's set-up: the relative unit under life-size viewing (the defaults until issue 11).
    kw.setdefault("viewing", "life-size")
    return settings_mod.resolve(preset="preview", model=MODEL, **kw)


def true_errors(image, ref, settings, residual) -> dict:
    """Whole-frame and worst-region true error, and the seam ratio, of one image."""
    kwargs = settings.metric_kwargs()
    a = metric_core.prepare(image, **kwargs)
    b = metric_core.prepare(ref.image, **kwargs)
    # The unit of progressive.measure_error: relative to the reference's perceptual energy.
    whole = tk.debias(float(np.sqrt(metric_core.difference_energy(a, b) / b.energy)), residual)
    t = settings.tile_px
    emap = metric_core.error_map_prepared(a, b)
    worst = float(np.sqrt(metric_core.pool_tiles(emap, tile_px=t).max() / b.energy))
    rows, cols = np.indices(emap.shape)
    border = ((rows % t) == 0) | ((rows % t) == t - 1) | ((cols % t) == 0) | ((cols % t) == t - 1)
    inner = ~border
    inner[:t], inner[-t:], inner[:, :t], inner[:, -t:] = False, False, False, False
    border[:t], border[-t:], border[:, :t], border[:, -t:] = False, False, False, False
    seam = float(emap[border].mean() / emap[inner].mean()) if border.any() and inner.any() else 1.0
    return {"true": whole, "worst_region": worst, "seam_ratio": seam}


def uniform_curve(renderer, ref, residual, seed, max_spp) -> dict:
    """True whole-frame error of uniform renders at each power of two (a doubling trace)."""
    curve = {}
    s = controller.effective_settings(
        _settings(threshold=1e-9, min_spp=1, max_spp=max_spp), renderer
    )

    def keep(record, image, elapsed_s):
        curve[record.spp_total] = (
            progressive.measure_error(image, ref.image, settings=s),
            elapsed_s,
        )

    controller.run(renderer, s, seed=seed, on_pass=keep)
    return {n: (tk.debias(e, residual), t) for n, (e, t) in curve.items()}


def equal_error_spp(curve: dict, error: float) -> float:
    """Uniform spp at which the curve reaches ``error`` (log-log interpolation).

    Scans from the highest spp down: at very low spp the relative error is not monotone (the
    frames are mostly noise), so the bracket nearest the converged end is the meaningful one.
    """
    pts = sorted(curve.items())
    if error <= pts[-1][1][0]:
        return math.inf if error < pts[-1][1][0] else float(pts[-1][0])
    for (n0, (e0, _)), (n1, (e1, _)) in reversed(list(zip(pts, pts[1:]))):
        if e1 <= error <= e0 and e0 > 0 and e1 > 0 and e0 != e1:
            f = math.log(error / e0) / math.log(e1 / e0)
            return float(n0 * (n1 / n0) ** f)
    return float(pts[0][0])


def cycles_peer(renderer, *, threshold: float, seed: int, start_spp: int, max_spp: int):
    """Blender Cycles' adaptive sampling rule, per pixel, on the same renderer."""
    h, w = renderer.height, renderer.width
    t0 = time.perf_counter()
    first = controller.render_pass_chunked(renderer, start_spp // 2, controller.pass_seed(seed, 0))
    sums = first + controller.render_pass_chunked(
        renderer, start_spp // 2, controller.pass_seed(seed, 1)
    )
    prev, spp = first.develop(), np.full((h, w), start_spp, dtype=np.int64)
    index = 2
    while True:
        cur = sums.develop()
        # I - A with A the first half: with doubling, the frame before the pixel's last pass.
        err = np.abs(cur - prev).sum(axis=2) / (1e-4 + np.sqrt(np.maximum(cur.sum(axis=2), 0)))
        padded = np.pad(err, 1, mode="edge")
        windowed = np.max(
            [padded[dy : dy + h, dx : dx + w] for dy in range(3) for dx in range(3)], axis=0
        )
        active = (windowed > threshold) & (spp < max_spp)
        if not active.any():
            break
        k = np.where(active, np.minimum(spp, max_spp - spp), 0)
        idx = np.flatnonzero(active.ravel())
        new = renderer.render_pixels(idx, k.ravel()[idx], controller.pass_seed(seed, index))
        prev = np.where(active[..., None], cur, prev)
        sums = PassSums(sums.weighted + new.weighted, sums.weight + new.weight)
        spp += k
        index += 1
    return sums.develop(), spp, time.perf_counter() - t0


def run(*, small: bool, scene_names=None, progress=True) -> dict:
    from benchmarks.scenes import SCENES

    adapter.select_variant("auto")
    scale = 0.25 if small else 0.75
    ref_spp = 1024 if small else references.REFERENCE_SPP
    max_spp = 256 if small else 4096
    seeds = (0,)
    targets = {"loose": 0.6} if small else {"draft": 0.3, "preview": 0.15}
    names = list(scene_names or SCENES)
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(names) * len(seeds), desc="adaptive_bench", unit="scene-seed")
    rows, peer_runs = [], []
    for name in names:
        s = SCENES[name]
        w, h = max(8, round(s.width * scale)), max(8, round(s.height * scale))
        ref = references.reference(name, width=w, height=h, spp=ref_spp)
        renderer = tk.renderer(name, width=w, height=h)
        base = controller.effective_settings(_settings(threshold=0.15), renderer)
        residual = ref.residual_error(base)
        ppd = controller.session(renderer, base, seed=0, scene_key="")[1]
        for seed in seeds:
            curve = uniform_curve(renderer, ref, residual, seed, max_spp)
            for tname, threshold in targets.items():
                for mode in ("adaptive", "whole-frame"):
                    r = progressive.render_renderer(
                        renderer,
                        preset="preview",
                        seed=seed,
                        overrides=dict(
                            model=MODEL,
                            threshold=threshold,
                            viewing="life-size",
                            max_spp=max_spp,
                            adaptive=mode == "adaptive",
                        ),
                    )
                    errs = true_errors(r.image, ref, r.settings, residual)
                    rows.append(
                        {
                            "scene": name,
                            "seed": seed,
                            "target": tname,
                            "threshold": threshold,
                            "mode": mode,
                            "spp": float(r.spp_map.mean()) if r.spp_map is not None else r.spp,
                            "wall_s": r.wall_s,
                            "stop_reason": r.stop_reason,
                            "equal_error_uniform_spp": equal_error_spp(curve, errs["true"]),
                            "flip": tk.flip_mean(ref.image, r.image, ppd),
                            **errs,
                        }
                    )
            for tau in PEER_THRESHOLDS:
                image, spp, secs = cycles_peer(
                    renderer, threshold=tau, seed=seed, start_spp=16, max_spp=max_spp
                )
                errs = true_errors(image, ref, base, residual)
                peer_runs.append(
                    {
                        "scene": name,
                        "seed": seed,
                        "tau": tau,
                        "spp": float(spp.mean()),
                        "wall_s": secs,
                        "equal_error_uniform_spp": equal_error_spp(curve, errs["true"]),
                        "flip": tk.flip_mean(ref.image, image, ppd),
                        **errs,
                    }
                )
            rows.append(
                {
                    "scene": name,
                    "seed": seed,
                    "mode": "uniform curve",
                    "curve": {str(n): e for n, (e, _) in curve.items()},
                }
            )
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    return {
        "scale": "small" if small else "full",
        "targets": targets,
        "seeds": list(seeds),
        "max_spp": max_spp,
        "rows": rows,
        "peer_runs": peer_runs,
        "scenes": names,
        "seconds": time.perf_counter() - start,
        "variant": renderer.variant,
    }


def converging_scenes(report: dict) -> list[str]:
    """Scenes whose uniform curve reaches every target within the cap."""
    curves = {r["scene"]: r["curve"] for r in report["rows"] if r["mode"] == "uniform curve"}
    return [
        s
        for s in report["scenes"]
        if all(min(curves[s].values()) <= t for t in report["targets"].values())
    ]


def summarise(report: dict, scenes=None) -> dict:
    out = {"by_mode": [], "peer": []}
    scenes = list(scenes or report["scenes"])
    report = {
        **report,
        "rows": [r for r in report["rows"] if r["scene"] in scenes],
        "peer_runs": [p for p in report["peer_runs"] if p["scene"] in scenes],
    }
    for tname, threshold in report["targets"].items():
        for mode in ("adaptive", "whole-frame"):
            rs = [r for r in report["rows"] if r.get("target") == tname and r["mode"] == mode]
            if not rs:
                continue
            out["by_mode"].append(
                {
                    "target": tname,
                    "threshold": threshold,
                    "mode": mode,
                    "runs": len(rs),
                    "total_spp": sum(
                        float(np.mean([r["spp"] for r in rs if r["scene"] == s])) for s in scenes
                    ),
                    "equal_error_uniform_spp": sum(
                        float(
                            np.mean([r["equal_error_uniform_spp"] for r in rs if r["scene"] == s])
                        )
                        for s in scenes
                    ),
                    "wall_s": sum(r["wall_s"] for r in rs) / len(report["seeds"]),
                    "true_mean": float(np.mean([r["true"] for r in rs])),
                    "worst_region_mean": float(np.mean([r["worst_region"] for r in rs])),
                    "worst_within_share": float(
                        np.mean([r["worst_region"] <= WORST_FACTOR * threshold for r in rs])
                    ),
                    "seam_ratio_median": float(np.median([r["seam_ratio"] for r in rs])),
                    "flip_mean": float(np.mean([r["flip"] for r in rs])),
                    # 1% slack: the whole-frame stop *is* a uniform render of the curve's seed, so its
                    # equal-error spp equals its own spp up to interpolation round-off.
                    "fewer_than_oracle_share": float(
                        np.mean([r["spp"] < 0.99 * r["equal_error_uniform_spp"] for r in rs])
                    ),
                }
            )
        # The peer, tuned: the largest tau whose renders meet the target on every scene.
        for tau in PEER_THRESHOLDS:
            ps = [p for p in report["peer_runs"] if p["tau"] == tau]
            if all(
                np.median([p["true"] for p in ps if p["scene"] == s]) <= threshold for s in scenes
            ):
                out["peer"].append(
                    {
                        "target": tname,
                        "threshold": threshold,
                        "tau": tau,
                        "total_spp": sum(
                            float(np.mean([p["spp"] for p in ps if p["scene"] == s]))
                            for s in scenes
                        ),
                        "wall_s": sum(p["wall_s"] for p in ps) / len(report["seeds"]),
                        "true_mean": float(np.mean([p["true"] for p in ps])),
                        "worst_region_mean": float(np.mean([p["worst_region"] for p in ps])),
                        "worst_within_share": float(
                            np.mean([p["worst_region"] <= WORST_FACTOR * threshold for p in ps])
                        ),
                        "seam_ratio_median": float(np.median([p["seam_ratio"] for p in ps])),
                        "flip_mean": float(np.mean([p["flip"] for p in ps])),
                    }
                )
                break
        else:
            out["peer"].append({"target": tname, "threshold": threshold, "tau": None})
    return out


def markdown(report: dict, summary: dict) -> str:
    text = _markdown_one(report, summary)
    sub = summary.get("converging")
    if sub:
        text += (
            f"\nOn the scenes whose uniform renders reach every target within "
            f"{report['max_spp']} spp ({', '.join(summary['converging_scenes'])}):\n\n"
        )
        text += "\n".join(_summary_table(sub)) + "\n"
    return text


def _summary_table(summary: dict) -> list[str]:
    lines = [
        "| target | method | spp (sum over scenes) | equal-error uniform spp | wall s | "
        "true error | worst region | worst ≤ 1.5× target | seam ratio | FLIP | "
        "fewer spp than equal-error uniform |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in summary["by_mode"]:
        lines.append(
            f"| {m['target']} {m['threshold']:g} | {m['mode']} | {m['total_spp']:.0f} | "
            f"{m['equal_error_uniform_spp']:.0f} | {m['wall_s']:.1f} | {m['true_mean']:.3f} | "
            f"{m['worst_region_mean']:.3f} | {m['worst_within_share']:.0%} | "
            f"{m['seam_ratio_median']:.2f} | {m['flip_mean']:.4f} | "
            f"{m['fewer_than_oracle_share']:.0%} of runs |"
        )
    for p in summary["peer"]:
        if p["tau"] is None:
            lines.append(
                f"| {p['target']} {p['threshold']:g} | Cycles-style peer | no tested "
                "threshold meets the target on every scene | | | | | | | | |"
            )
            continue
        lines.append(
            f"| {p['target']} {p['threshold']:g} | Cycles-style peer (τ = {p['tau']:g}, tuned) | "
            f"{p['total_spp']:.0f} | | {p['wall_s']:.1f} | {p['true_mean']:.3f} | "
            f"{p['worst_region_mean']:.3f} | {p['worst_within_share']:.0%} | "
            f"{p['seam_ratio_median']:.2f} | {p['flip_mean']:.4f} | |"
        )
    return lines


def _markdown_one(report: dict, summary: dict) -> str:
    lines = [
        f"Scale **{report['scale']}**: {len(report['scenes'])} scenes, seeds "
        f"{report['seeds']}, max {report['max_spp']} spp, model3, life-size, "
        f"{report['variant']}, {report['seconds'] / 60:.1f} min.",
        "",
    ]
    lines += _summary_table(summary)
    lines += [
        "",
        "Per scene (adaptive vs whole-frame, spp mean over seeds):",
        "",
        "| target | scene | adaptive spp | whole-frame spp | equal-error uniform spp (adaptive) | "
        "adaptive worst region | whole-frame worst region |",
        "|---|---|---|---|---|---|---|",
    ]
    for tname in report["targets"]:
        for s in report["scenes"]:
            a = [
                r
                for r in report["rows"]
                if r.get("target") == tname and r["scene"] == s and r["mode"] == "adaptive"
            ]
            wf = [
                r
                for r in report["rows"]
                if r.get("target") == tname and r["scene"] == s and r["mode"] == "whole-frame"
            ]
            lines.append(
                f"| {tname} | {s} | {np.mean([r['spp'] for r in a]):.0f} | "
                f"{np.mean([r['spp'] for r in wf]):.0f} | "
                f"{np.mean([r['equal_error_uniform_spp'] for r in a]):.0f} | "
                f"{np.mean([r['worst_region'] for r in a]):.3f} | "
                f"{np.mean([r['worst_region'] for r in wf]):.3f} |"
            )
    return "\n".join(lines) + "\n"


def plot(report: dict, folder: Path) -> Path:
    """Per scene: spp of each method (left) and the worst region's true error (right)."""
    plt = tk.pyplot()
    scenes = report["scenes"]
    targets = list(report["targets"])
    fig, axes = plt.subplots(len(targets), 2, figsize=(14, 3.4 * len(targets)), squeeze=False)
    x = np.arange(len(scenes))
    for row, tname in enumerate(targets):

        def mean(mode, key):
            return [
                float(
                    np.mean(
                        [
                            r[key]
                            for r in report["rows"]
                            if r.get("target") == tname and r["scene"] == s and r["mode"] == mode
                        ]
                    )
                )
                for s in scenes
            ]

        eq = [min(v, report["max_spp"] * 2) for v in mean("adaptive", "equal_error_uniform_spp")]
        ax = axes[row, 0]
        ax.bar(x - 0.27, mean("adaptive", "spp"), 0.27, label="adaptive")
        ax.bar(x, mean("whole-frame", "spp"), 0.27, label="whole-frame")
        ax.bar(x + 0.27, eq, 0.27, label="uniform at the adaptive's error (capped)")
        ax.set_yscale("log", base=2)
        ax.set_ylabel("samples per pixel")
        ax.set_title(f"{tname} ({report['targets'][tname]:g}): samples")
        ax.set_xticks(x, scenes, rotation=20, fontsize=8)
        ax.legend(fontsize=7)
        ax = axes[row, 1]
        ax.bar(x - 0.2, mean("adaptive", "worst_region"), 0.4, label="adaptive")
        ax.bar(x + 0.2, mean("whole-frame", "worst_region"), 0.4, label="whole-frame")
        ax.axhline(1.5 * report["targets"][tname], color="k", ls="--", lw=0.8, label="1.5 x target")
        ax.set_yscale("log")
        ax.set_title(f"{tname}: worst region's true error")
        ax.set_xticks(x, scenes, rotation=20, fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return tk.save_figure(fig, folder / f"adaptive_{report['scale']}.png", dpi=80)


CLI = tk.Cli(
    __name__,
    __doc__,
    scenes=tk.Scenes(),
    small=True,
    out=True,
    reanalyse="adaptive_<scale>.json in --out",
)


def _main(args) -> int:
    saved = tk.saved_results(args, f"adaptive_{'small' if args.small else 'full'}.json")
    if saved is not None:
        report = tk.read_json(saved)
        report.pop("summary", None)
    else:
        report = run(small=args.small, scene_names=args.scenes)
    summary = summarise(report)
    subset = converging_scenes(report)
    summary["converging_scenes"] = subset
    if subset and subset != report["scenes"]:
        summary["converging"] = summarise(report, subset)
    tag = report["scale"]
    tk.write_json(args.out / f"adaptive_{tag}.json", {**report, "summary": summary}, default=float)
    text = markdown(report, summary)
    tk.write_text(args.out / f"adaptive_{tag}.md", text)
    plot(report, args.out)
    print(text)
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    sys.exit(main())
