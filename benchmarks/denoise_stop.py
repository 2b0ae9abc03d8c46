"""The denoised stop against the plain stop, fixed spp + OIDN and the oracle (issue 12, part 5).

    python -m benchmarks.denoise_stop               # the full run (RESULTS.md)
    python -m benchmarks.denoise_stop --small       # a quick look
    python -m benchmarks.denoise_stop --figure      # the failure-case picture, from a full run
    python -m benchmarks.denoise_stop --judge       # add the judge's JOD to a full run's rows

Per preset threshold and scene and seed, side by side in one run, at a 60 ppd display:

* **plain stop**: ``progressive.render_renderer`` with the preset (``denoise = "none"``);
* **denoised stop**: the same with ``denoise = "oidn"``: the stop judges the denoised frame;
* **fixed spp + OIDN**: the smallest single power-of-two spp whose denoised frame meets the
  threshold on every scene (median over seeds of the true error);
* **oracle spp + OIDN**: per scene, the smallest such spp (interpolated in log-log between
  powers of two, as the uniform oracle of issue 11).

The denoised error against spp comes from the same renders as
``benchmarks/denoise_estimators.py`` (its JSON, which must exist: run that first). True error is
``progressive.measure_error`` against the high-spp reference, in the stop's unit, the reference's
own residual removed in quadrature; the judge's JOD (ColorVideoVDP, ``benchmarks/judge.py``) is
added where the ``[judge]`` extra is installed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import metric_core
import progressive
from progressive import mitsuba as adapter

from . import references
from .denoise_estimators import RESULTS_DIR, UNIT_SETTINGS, _spp_at

THRESHOLDS = {"draft": 0.30, "preview": 0.15, "final": 0.07}
IMAGE_DIR = references.CACHE_DIR / "denoise_stop"
OVERRIDES = dict(viewing="display", ppd=UNIT_SETTINGS.ppd, model=UNIT_SETTINGS.model,
                 luminance_scale=UNIT_SETTINGS.luminance_scale, max_spp=1024, min_spp=4)


def _judge():
    try:
        from . import judge
    except ImportError:
        return None
    return judge if judge.available() else None


def run(cfg, *, log) -> dict:
    from benchmarks.scenes import scene_dict

    est = json.loads((RESULTS_DIR / f"denoise_estimators_{cfg['curves']}.json").read_text())
    curves = est["summary"]["per_scene"]
    judge = _judge()
    rows = []
    for name in cfg["scenes"]:
        ref = references.reference(name, spp=est["config"]["reference_spp"])
        residual = ref.residual_error(UNIT_SETTINGS)
        renderer = adapter.MitsubaRenderer(adapter.load_scene(scene_dict(name)))
        for preset, threshold in cfg["thresholds"].items():
            for seed in range(cfg["seeds"]):
                for mode in ("none", "oidn"):
                    res = progressive.render_renderer(
                        renderer, preset=preset, seed=1000 + seed,
                        overrides=dict(OVERRIDES, threshold=threshold, denoise=mode))
                    m = progressive.measure_error(res.image, ref.image, settings=res.settings)
                    true = math.sqrt(max(m * m - residual * residual, 0.0))
                    info = res.denoise or {}
                    row = dict(scene=name, preset=preset, threshold=threshold, seed=seed,
                               mode=mode, spp=res.spp, stop_reason=res.stop_reason,
                               estimate=res.estimated_error, true=true, wall_s=res.wall_s,
                               render_s=res.render_s, denoise_s=info.get("seconds", 0.0),
                               denoised_output=info.get("output") == "denoised")
                    # Kept (git-ignored) so that the judge can score them later, too.
                    img_path = IMAGE_DIR / f"{name}-{preset}-seed{seed}-{mode}.exr"
                    IMAGE_DIR.mkdir(parents=True, exist_ok=True)
                    metric_core.write_exr(img_path, res.image)
                    row["image"] = str(img_path.relative_to(Path(__file__).parent))
                    if judge is not None:
                        row["jod"] = judge.Judge(ppd=UNIT_SETTINGS.ppd,
                                                 luminance_scale=UNIT_SETTINGS.luminance_scale
                                                 ).judge(res.image, ref.image).jod
                    rows.append(row)
                    log(f"{name} {preset} seed {seed} {mode}: spp {res.spp} est "
                        f"{res.estimated_error} true {true:.4f} wall {res.wall_s:.1f}s")
    return {"rows": rows, "curves": curves, "judge": judge is not None}


def summarise(report, cfg) -> dict:
    rows, curves = report["rows"], report["curves"]
    out = {}
    for preset, threshold in cfg["thresholds"].items():
        mine = [r for r in rows if r["preset"] == preset]
        by = {m: [r for r in mine if r["mode"] == m] for m in ("none", "oidn")}
        oracle = {s: _spp_at(c["spp"], c["true_denoised"], threshold)
                  for s, c in curves.items() if s in cfg["scenes"]}
        fixed = None
        ladder = curves[cfg["scenes"][0]]["spp"]
        for n in ladder:
            if all(curves[s]["true_denoised"][curves[s]["spp"].index(n)] <= threshold
                   for s in cfg["scenes"]):
                fixed = n
                break
        n_seeds = cfg["seeds"]
        ratios = [r["estimate"] / r["true"] for r in by["oidn"] if r["true"] > 0
                  and r["estimate"] is not None]
        out[preset] = {
            "threshold": threshold,
            "met_share": {m: float(np.mean([r["true"] <= threshold for r in v]))
                          for m, v in by.items()},
            "total_spp": {m: float(sum(r["spp"] for r in v)) / n_seeds for m, v in by.items()},
            "fixed_oidn_spp_per_scene": fixed,
            "fixed_oidn_total": None if fixed is None else fixed * len(cfg["scenes"]),
            "oracle_oidn_total": (None if any(v is None for v in oracle.values())
                                  else float(sum(oracle.values()))),
            "oracle_oidn": oracle,
            "estimate_over_true": {"median": float(np.median(ratios)) if ratios else None,
                                   "p10": float(np.percentile(ratios, 10)) if ratios else None,
                                   "p90": float(np.percentile(ratios, 90)) if ratios else None},
            "wall_s": {m: float(sum(r["wall_s"] for r in v)) / n_seeds for m, v in by.items()},
            "denoise_share": float(sum(r["denoise_s"] for r in by["oidn"])
                                   / max(sum(r["wall_s"] for r in by["oidn"]), 1e-9)),
            "raw_output_share": float(np.mean([not r["denoised_output"] for r in by["oidn"]])),
        }
        if report["judge"]:
            out[preset]["jod_median"] = {m: float(np.median([r["jod"] for r in v]))
                                         for m, v in by.items()}
    return out


def markdown(summary, cfg, seconds) -> str:
    lines = ["| preset (T) | met: plain / denoised | total spp: plain / denoised (ratio) | "
             "fixed spp + OIDN total | oracle + OIDN total | estimate/true median (p10–p90) | "
             "wall s: plain / denoised (denoiser share) | raw output chosen |",
             "|---|---|---|---|---|---|---|---|"]
    for preset, s in summary.items():
        tp, td = s["total_spp"]["none"], s["total_spp"]["oidn"]
        e = s["estimate_over_true"]
        f = lambda x: "–" if x is None else f"{x:.0f}"  # noqa: E731
        lines.append(
            f"| {preset} ({s['threshold']}) | {s['met_share']['none']:.0%} / "
            f"{s['met_share']['oidn']:.0%} | {tp:.0f} / {td:.0f} ({tp / td:.2f}×) | "
            f"{f(s['fixed_oidn_total'])} | {f(s['oracle_oidn_total'])} | "
            + (f"{e['median']:.2f} ({e['p10']:.2f}–{e['p90']:.2f})" if e["median"] else "–")
            + f" | {s['wall_s']['none']:.1f} / {s['wall_s']['oidn']:.1f} "
            f"({s['denoise_share']:.0%}) | {s['raw_output_share']:.0%} |")
    lines += ["", f"Scenes {', '.join(cfg['scenes'])}; {cfg['seeds']} seeds; 60 ppd display; "
              f"{seconds / 60:.1f} min."]
    return "\n".join(lines)


#: The failure cases pictured: fine texture (OIDN blurs it, SURE under-reads) and a caustic
#: (rare paths: both halves miss the same light, and the denoiser smooths what little there is).
FIGURE_SCENES = ("textured", "caustic", "cornell_box")


def figure(report: dict, out: Path, *, preset: str = "final", seed: int = 0) -> Path:
    """Reference, plain stop and denoised stop per scene, each with its visible-error map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    est = json.loads((RESULTS_DIR / "denoise_estimators_full.json").read_text())
    rows = {(r["scene"], r["mode"]): r for r in report["rows"]
            if r["preset"] == preset and r["seed"] == seed}
    kw = UNIT_SETTINGS.metric_kwargs()
    fig, axes = plt.subplots(len(FIGURE_SCENES), 5, figsize=(15, 2.6 * len(FIGURE_SCENES)))
    for i, name in enumerate(FIGURE_SCENES):
        ref = references.reference(name, spp=est["config"]["reference_spp"]).image
        exposure = 0.5 / max(float(np.percentile(ref.mean(-1), 95)), 1e-6)
        images = {m: metric_core.read_image(Path(__file__).parent / rows[(name, m)]["image"])
                  for m in ("none", "oidn")}
        maps = {m: metric_core.error_map(ref, img, **kw) for m, img in images.items()}
        vmax = max(float(np.percentile(v, 99.5)) for v in maps.values())
        panels = [(metric_core.tonemap_srgb(ref, exposure=exposure), f"{name}: reference"),
                  *((metric_core.tonemap_srgb(images[m], exposure=exposure),
                     f"{label}: {rows[(name, m)]['spp']} spp, true {rows[(name, m)]['true']:.3f}")
                    for m, label in (("none", "plain stop"), ("oidn", "denoised stop"))),
                  *((maps[m], f"visible error, {label}") for m, label in
                    (("none", "plain"), ("oidn", "denoised")))]
        for j, (img, title) in enumerate(panels):
            ax = axes[i, j]
            ax.imshow(img, **({} if j < 3 else {"cmap": "inferno", "vmin": 0, "vmax": vmax}))
            ax.set_title(title, fontsize=8)
            ax.axis("off")
    fig.suptitle(f"{preset} (threshold {THRESHOLDS[preset]}), 60 ppd, seed {seed}: where the "
                 "denoised stop goes wrong", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def add_jod(report: dict, cfg: dict) -> dict:
    """Score every saved output with the judge (ColorVideoVDP) and summarise the JOD per preset
    and mode: median, and the share at or above 9.5 / 9.0 / 8.0."""
    from . import judge as judge_mod

    est = json.loads((RESULTS_DIR / "denoise_estimators_full.json").read_text())
    j = judge_mod.Judge(ppd=UNIT_SETTINGS.ppd, luminance_scale=UNIT_SETTINGS.luminance_scale,
                        with_flip=False)
    refs = {}
    for row in report["rows"]:
        if row["scene"] not in refs:
            refs[row["scene"]] = references.reference(
                row["scene"], spp=est["config"]["reference_spp"]).image
        image = metric_core.read_image(Path(__file__).parent / row["image"])
        row["jod"] = j.jod(image, refs[row["scene"]])
    out = {}
    for preset in cfg["thresholds"]:
        for mode in ("none", "oidn"):
            v = np.array([r["jod"] for r in report["rows"]
                          if r["preset"] == preset and r["mode"] == mode])
            out[f"{preset}/{mode}"] = {"median": float(np.median(v)), "min": float(v.min()),
                                       **{f">={t}": float(np.mean(v >= t))
                                          for t in (8.0, 9.0, 9.5)}}
    report["jod_protocol"] = dict(vars(j.protocol)) if hasattr(j.protocol, "__dict__") else \
        str(j.protocol)
    report["jod_summary"] = out
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Denoised stop vs plain stop (issue 12).")
    parser.add_argument("--small", action="store_true")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR)
    parser.add_argument("--judge", action="store_true",
                        help="add the judge's JOD to the last full run (needs the [judge] extra)")
    parser.add_argument("--figure", action="store_true",
                        help="only draw the failure cases from the last full run's JSON")
    args = parser.parse_args(argv)
    if args.judge:
        adapter.select_variant("auto")
        path = args.out / "denoise_stop_full.json"
        report = add_jod(json.loads(path.read_text()), json.loads(path.read_text())["config"])
        path.write_text(json.dumps(report, indent=1, default=str))
        print(json.dumps(report["jod_summary"], indent=1))
        return 0
    if args.figure:
        adapter.select_variant("auto")
        report = json.loads((args.out / "denoise_stop_full.json").read_text())
        print(figure(report, args.out / "denoise_failures.png"))
        return 0
    from .denoise_estimators import FULL, SMALL

    base = SMALL if args.small else FULL
    cfg = dict(scenes=base["scenes"], seeds=1 if args.small else 2, thresholds=THRESHOLDS,
               curves="small" if args.small else "full")
    adapter.select_variant("auto")
    start = time.perf_counter()
    report = run(cfg, log=lambda m: print(m, file=sys.stderr, flush=True))
    seconds = time.perf_counter() - start
    summary = summarise(report, cfg)
    tag = "small" if args.small else "full"
    (args.out / f"denoise_stop_{tag}.json").write_text(json.dumps(
        {"config": cfg, "seconds": seconds, "summary": summary, **report}, indent=1))
    text = markdown(summary, cfg, seconds)
    (args.out / f"denoise_stop_{tag}.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
