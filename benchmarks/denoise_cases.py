"""Where does the denoiser make things worse: thin geometry, fine texture, a caustic?

Asked by issue 12, part 5.

    nice -n 10 python -m benchmarks.denoise_cases            # the run, its table and figure
    python -m benchmarks.denoise_cases --reanalyse           # table and figure from the JSON

For each case scene (``thin_wires`` from :data:`benchmarks.scenes.CASES`, and the suite's
``textured`` and ``caustic``), two measurements, judged by ColorVideoVDP (``benchmarks/judge.py``,
the issue-11 protocol at 60 ppd, the ``[judge]`` extra) against a high-spp reference:

* **equal samples**: at 4, 16, 64, 256 and 1024 spp, the raw frame ``y`` and OIDN's output
  ``OIDN(y, albedo, normal)`` of the very same samples (albedo and normal at the same spp, as
  the stop uses them). Where the raw frame scores higher, the denoiser made the image worse;
  the JOD and the visibility-unit error (``progressive.measure_error``, reference residual
  removed in quadrature) of both are recorded.
* **the stops** (the case scenes beyond the suite only; the suite's are in
  ``benchmarks/denoise_stop.py``): the ``preview`` and ``final`` presets as they ship, plain
  (``denoise = "none"``) and denoised (``"oidn"``): spp, JOD, and which frame the denoised stop
  returned.
* **regions**: ``thin_wires`` is also judged on its right half alone, the part seen through the
  window, where the denoiser's guide buffers hold only the glass.

The figure shows, per scene, the reference, the raw and the denoised frame at the same spp, and
the visible-error map of each (``metric_core.error_map``, Model 3 at 60 ppd, one scale per row).
"""

from __future__ import annotations

import time
from pathlib import Path

import metric_core
import progressive
from benchmarks import references
from benchmarks import toolkit as tk
from benchmarks.denoise_stop import BENCHMARKS_DIR, UNIT_SETTINGS
from benchmarks.denoise_stop import judge as stop_judge
from progressive import loop as controller
from progressive import mitsuba as adapter

CASE_SCENES = ("thin_wires", "textured", "caustic")
LADDER = (4, 16, 64, 256, 1024)
PRESETS = ("preview", "final")
#: Reference spp per scene: the caustic needs more for its fireflies to settle.
REFERENCE_SPP = {"thin_wires": 1 << 14, "textured": 1 << 14, "caustic": 1 << 15}
#: Parts of a frame judged on their own as well: (name, column slice as fractions of the width).
REGIONS = {"thin_wires": ("through the window", 0.5, 1.0)}
#: The spp of the figure's equal-sample panels.
FIGURE_SPP = 64
IMAGE_DIR = references.CACHE_DIR / "denoise_cases"


def _true_error(image, ref, residual: float) -> float:
    return tk.debias(
        progressive.measure_error(image, ref.image, settings=UNIT_SETTINGS, clip_negative=True),
        residual,
    )


def _region(image, name):
    label, lo, hi = REGIONS[name]
    width = image.shape[1]
    return image[:, round(lo * width) : round(hi * width)]


def run(scenes, *, seed: int, log) -> dict:
    from benchmarks.scenes import CASES
    from progressive.denoise import get_denoiser

    judge = stop_judge()
    den = get_denoiser("oidn")
    IMAGE_DIR.mkdir(parents=True, exist_ok=True)
    out = {"ladder": [], "stops": [], "references": {}}
    for name in scenes:
        ref = references.reference(name, spp=REFERENCE_SPP[name])
        residual = ref.residual_error(UNIT_SETTINGS)
        out["references"][name] = {
            "spp": ref.spp,
            "residual": residual,
            "half_vs_half_jod": judge.jod(ref.half_a, ref.half_b),
        }
        renderer = tk.renderer(name)
        for n in LADDER:
            s = 70_000 + 1000 * seed + n
            y = controller.render_pass_chunked(renderer, n, s).develop()
            albedo, normal = tk.render_features(renderer, n, s + 7)
            d = den.denoise(y, albedo=albedo, normal=normal)
            row = dict(
                scene=name,
                spp=n,
                jod_raw=judge.jod(y, ref.image),
                jod_denoised=judge.jod(d, ref.image),
                true_raw=_true_error(y, ref, residual),
                true_denoised=_true_error(d, ref, residual),
            )
            # Worse where the table shows it: JOD to two decimals (finer is the judge's noise).
            row["denoiser_worse"] = round(row["jod_denoised"], 2) < round(row["jod_raw"], 2)
            if name in REGIONS:
                part = _region(ref.image, name)
                row["region"] = REGIONS[name][0]
                row["region_jod_raw"] = judge.jod(_region(y, name), part)
                row["region_jod_denoised"] = judge.jod(_region(d, name), part)
                row["region_measured_raw"] = progressive.measure_error(
                    _region(y, name), part, settings=UNIT_SETTINGS
                )
                row["region_measured_denoised"] = progressive.measure_error(
                    _region(d, name), part, settings=UNIT_SETTINGS, clip_negative=True
                )
            if n == FIGURE_SPP:
                for tag, img in (("raw", y), ("denoised", d)):
                    path = IMAGE_DIR / f"{name}-{n}spp-{tag}.exr"
                    metric_core.write_exr(path, img)
                    row[f"image_{tag}"] = str(path.relative_to(BENCHMARKS_DIR))
            out["ladder"].append(row)
            log(
                f"{name} {n} spp: raw {row['jod_raw']:.2f} JOD, denoised "
                f"{row['jod_denoised']:.2f} JOD"
            )
        for preset in PRESETS if name in CASES else ():
            for mode in ("none", "oidn"):
                res = progressive.render_renderer(
                    renderer, preset=preset, seed=1000 + seed, overrides=dict(denoise=mode)
                )
                info = res.denoise or {}
                out["stops"].append(
                    dict(
                        scene=name,
                        preset=preset,
                        mode=mode,
                        target_jod=res.settings.quality,
                        spp=res.spp,
                        stop_reason=res.stop_reason,
                        estimate=res.estimated_error,
                        true=_true_error(res.image, ref, residual),
                        jod=judge.jod(res.image, ref.image),
                        output=info.get("output", "raw"),
                        wall_s=res.wall_s,
                    )
                )
                log(f"{name} {preset} {mode}: {res.spp} spp, JOD {out['stops'][-1]['jod']:.2f}")
    out["judge_protocol"] = judge.protocol.as_dict()
    return out


def markdown(report: dict) -> str:
    lines = [
        "| scene | reference spp (half vs half JOD) | "
        + " | ".join(f"{n} spp: raw → OIDN JOD" for n in LADDER)
        + " |",
        "|---|---|" + "---|" * len(LADDER),
    ]
    for name, ref in report["references"].items():
        rows = {r["spp"]: r for r in report["ladder"] if r["scene"] == name}
        cells = [
            f"{rows[n]['jod_raw']:.2f} → {'**' if rows[n]['denoiser_worse'] else ''}"
            f"{rows[n]['jod_denoised']:.2f}{'**' if rows[n]['denoiser_worse'] else ''}"
            for n in LADDER
        ]
        lines.append(
            f"| {name} | {ref['spp']} ({ref['half_vs_half_jod']:.2f}) | " + " | ".join(cells) + " |"
        )
    regional = [r for r in report["ladder"] if "region" in r]
    if regional:
        lines += [
            "",
            "| scene, region | spp | JOD raw → OIDN | visibility error raw → OIDN "
            "(reference residual included) |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| {r['scene']}, {r['region']} | {r['spp']} | {r['region_jod_raw']:.2f} → "
            f"{r['region_jod_denoised']:.2f} | {r['region_measured_raw']:.2f} → "
            f"{r['region_measured_denoised']:.2f} |"
            for r in regional
        ]
    lines += [
        "",
        "| scene | preset (target) | plain stop: spp, JOD | denoised stop: spp, JOD, "
        "frame returned |",
        "|---|---|---|---|",
    ]
    for name in sorted({r["scene"] for r in report["stops"]}):
        for preset in PRESETS:
            by = {
                r["mode"]: r
                for r in report["stops"]
                if r["scene"] == name and r["preset"] == preset
            }
            p, d = by["none"], by["oidn"]
            lines.append(
                f"| {name} | {preset} (≥ {p['target_jod']:g}) | {p['spp']}, "
                f"{p['jod']:.2f} | {d['spp']}, {d['jod']:.2f}, {d['output']} |"
            )
    return "\n".join(lines)


def figure(report: dict, out: Path) -> Path:
    """Per scene: reference, raw and denoised frame at FIGURE_SPP, their visible-error maps."""
    panels = []
    for name in report["references"]:
        ref = references.reference(name, spp=report["references"][name]["spp"]).image
        row = next(r for r in report["ladder"] if r["scene"] == name and r["spp"] == FIGURE_SPP)
        raw, den = (
            metric_core.read_image(BENCHMARKS_DIR / row[f"image_{t}"]) for t in ("raw", "denoised")
        )
        panels.append(
            (
                ref,
                f"{name}: reference",
                (raw, f"raw, {FIGURE_SPP} spp: {row['jod_raw']:.2f} JOD", "visible error, raw"),
                (den, f"OIDN, same samples: {row['jod_denoised']:.2f} JOD", "visible error, OIDN"),
            )
        )
    return tk.comparison_figure(
        panels,
        out,
        f"Raw against denoised at equal samples ({FIGURE_SPP} "
        "spp), 60 ppd: where the denoiser loses detail",
    )


CLI = tk.Cli(
    __name__,
    __doc__,
    out=True,
    reanalyse="denoise_cases.json in --out",
    judge=True,
    scenes=tk.Scenes(valid=tuple(REFERENCE_SPP), default=CASE_SCENES),
)
CLI.add_argument("--seed", type=int, default=0, help="seed of the renders (default 0)")


def _main(args) -> int:
    adapter.select_variant("auto")
    json_path = tk.saved_results(args, "denoise_cases.json")
    if json_path is None:
        start = time.perf_counter()
        report = run(args.scenes, seed=args.seed, log=tk.log)
        report["seconds"] = time.perf_counter() - start
        json_path = tk.write_json(args.out / "denoise_cases.json", report, default=str)
    report = tk.read_json(json_path)
    print(markdown(report))
    print(f"\n{report['seconds'] / 60:.1f} min")
    print(figure(report, Path(json_path).parent / "denoise_cases.png"))
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    raise SystemExit(main())
