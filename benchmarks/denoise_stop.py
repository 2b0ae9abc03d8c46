"""Does the denoised stop meet the presets' JOD targets with fewer samples than the plain stop?

Against the plain stop, fixed spp + OIDN and the oracle (issue 12, part 5), under the presets of
issue 11: each preset's JOD target, the visibility unit, a 60 ppd display.

    nice -n 10 python -m benchmarks.denoise_stop           # the full run (RESULTS.md)
    python -m benchmarks.denoise_stop --small              # a quick look
    python -m benchmarks.denoise_stop --figure             # the failure-case picture, from a full run
    python -m benchmarks.denoise_stop --reanalyse [JSON]   # the tables again (a partial JSON too)
    python -m benchmarks.denoise_stop --max-spp 1024 --reference-spp 8192 --seeds 1
                                                           # the first run's protocol

Per preset (``draft``, ``preview``, ``final``: >= 8.0 / 9.0 / 9.5 JOD at 60 ppd, their thresholds
read from ``progressive/presets/quality.json``) and scene and seed, side by side in one run:

* **plain stop**: ``progressive.render_renderer`` with the preset (``denoise = "none"``);
* **denoised stop**: the same with ``denoise = "oidn"``: the stop judges the denoised frame;
* **fixed spp + OIDN**: the smallest single power-of-two spp whose denoised frame meets the
  preset's JOD target on every scene (median JOD over seeds);
* **oracle spp + OIDN**: per scene, the smallest such spp, interpolated in log2(spp) between
  powers of two on the median JOD (as the uniform oracle of issue 11).

The presets are used as they ship (``max_spp`` 1024 / 4096 / 16384), unless ``--max-spp`` caps
them all (the first run capped at 1024: where a stop hits the cap, its spp is a lower bound).
The ladder runs from 4 spp to the largest cap of the run; a scene's ladder ends early once its
denoised frame meets the highest target at :data:`LADDER_DONE_RUNGS` successive rungs (it is
then counted as meeting every target at the rungs above; its ladder in the JSON ends there).

Every output is judged by ColorVideoVDP (``benchmarks/judge.py``, the ``[judge]`` extra,
required) against the scene's high-spp reference (``benchmarks/references.py``), whose spp is
set per scene (:data:`REFERENCE_SPP`, ``--reference-spp``): ColorVideoVDP compares against the
reference as it is, so a noisy reference caps every JOD below 10 and biases the judge towards
"missed" on exactly the scenes whose references are noisy. Each reference's residual is recorded
in the unit (half against half) and as the JOD of one half against the other. "True" is
``progressive.measure_error`` in the stop's unit (visibility) against the reference, the
reference's own residual removed in quadrature.

References
----------
[Rushmeier1995], [Mantiuk2024], [Afra2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

import metric_core
import progressive
from benchmarks import references
from benchmarks import toolkit as tk
from benchmarks.denoise_estimators import FULL, SMALL
from progressive import loop as controller
from progressive import mitsuba as adapter
from progressive.settings import Settings, resolve

PRESETS = ("draft", "preview", "final")
#: The ladder's first rung; it doubles up to the largest cap of the run.
LADDER_START_SPP = 4
#: A scene's ladder ends once the denoised frame meets the highest target at this many
#: successive rungs (the JOD only climbs from there; what the rungs above would cost is saved).
LADDER_DONE_RUNGS = 2
#: Reference spp per scene, both halves together. Chosen from a measurement (RESULTS.md, "Clean
#: references"): the two scenes whose 8192-spp references are noisy get 4x more.
DEFAULT_REFERENCE_SPP = 8192
REFERENCE_SPP = {"indirect_fluorescent": 32768, "caustic": 32768}
IMAGE_DIR = references.CACHE_DIR / "denoise_stop"
#: The folder the JSON's image paths are relative to.
BENCHMARKS_DIR = tk.ROOT / "benchmarks"
#: The display every run is judged at by default (the presets' own: 60 ppd, 100 cd/m^2 per
#: unit); ``--ppd`` sets another (issue 11's second display is 30 ppd).
UNIT_SETTINGS = Settings(viewing="display", ppd=60.0, luminance_scale=100.0, unit="visibility")


def unit_settings(ppd: float = UNIT_SETTINGS.ppd) -> Settings:
    """:data:`UNIT_SETTINGS` at ``ppd``."""
    return UNIT_SETTINGS.replace(ppd=float(ppd))


def judge(ppd: float = UNIT_SETTINGS.ppd) -> tk.Judge:
    """The judge of this benchmark and its checks: the protocol's at ``ppd``, no FLIP."""
    return tk.judge(ppd=ppd, luminance_scale=UNIT_SETTINGS.luminance_scale)


def ladder_rungs(top_spp: int) -> tuple[int, ...]:
    """Powers of two from :data:`LADDER_START_SPP` up to ``top_spp``."""
    return tk.doubling(LADDER_START_SPP, top_spp)


def ladder_jod(renderer, ref_image, judge, *, seeds: int, ladder, done_jod=None, log) -> dict:
    """Median JOD over seeds of the denoised frame at each spp of ``ladder`` (independent
    renders per spp, albedo and normal at the same spp, OIDN as the stop uses it).

    Stops early once the median meets ``done_jod`` at :data:`LADDER_DONE_RUNGS` successive
    rungs; the rungs above are then missing from the result."""
    from progressive.denoise import get_denoiser

    den = get_denoiser("oidn")
    out, met_in_row = {}, 0
    for n in ladder:
        jods = []
        for seed in range(seeds):
            s = 50_000 + 1000 * seed + n
            y = controller.render_pass_chunked(renderer, n, s).develop()
            albedo, normal = tk.render_features(renderer, n, s + 7)
            jods.append(judge.jod(den.denoise(y, albedo=albedo, normal=normal), ref_image))
        out[n] = float(np.median(jods))
        met_in_row = met_in_row + 1 if done_jod is not None and out[n] >= done_jod else 0
        if met_in_row >= LADDER_DONE_RUNGS:
            break
    log("ladder " + " ".join(f"{n}:{j:.2f}" for n, j in out.items()))
    return out


def ladder_meets(ladder: dict, n: int, target: float, *, done_jod: float) -> bool:
    """Whether the ladder's denoised frame meets ``target`` at ``n`` spp; above a ladder that
    ended early (its last :data:`LADDER_DONE_RUNGS` rungs met ``done_jod`` >= ``target``) it
    counts as met."""
    points = {int(k): v for k, v in ladder.items()}
    if n in points:
        return points[n] >= target
    top = sorted(points)[-LADDER_DONE_RUNGS:]
    ended_early = (
        n > max(points)
        and len(top) == LADDER_DONE_RUNGS
        and all(points[k] >= done_jod for k in top)
        and done_jod >= target
    )
    return ended_early


def fixed_spp(ladders: dict, rungs, target: float, *, done_jod: float) -> int | None:
    """The smallest rung whose denoised frame meets ``target`` on every scene."""
    return next(
        (
            n
            for n in rungs
            if all(ladder_meets(lad, n, target, done_jod=done_jod) for lad in ladders.values())
        ),
        None,
    )


def parse_reference_spp(values) -> dict:
    """``--reference-spp`` values (``SPP`` for every scene, ``SCENE=SPP`` for one) -> a dict
    with the key ``"*"`` for the default; :class:`ValueError` with the fix on bad input."""
    out = {}
    for value in values or ():
        name, sep, spp = str(value).rpartition("=")
        try:
            n = int(spp)
        except ValueError:
            n = 0
        if n < 2 or n & (n - 1):
            raise ValueError(
                f"--reference-spp {value!r}: the spp must be a power of two >= 2, "
                "e.g. --reference-spp 8192 or --reference-spp caustic=32768"
            )
        out[name if sep else "*"] = n
    return out


def reference_spp_for(name: str, given: dict) -> int:
    """A scene's reference spp: ``--reference-spp`` for it, else its own default."""
    if name in given:
        return given[name]
    if "*" in given:
        return given["*"]
    return REFERENCE_SPP.get(name, DEFAULT_REFERENCE_SPP)


def oracle_spp(ladder: dict, target: float) -> float | None:
    """The spp at which the ladder's JOD first reaches ``target``, interpolated in log2 spp."""
    return tk.crossing_spp(ladder.items(), target)


def run(cfg, *, log, on_scene=None, image_dir: Path = IMAGE_DIR) -> dict:
    """Every scene of ``cfg``: reference, ladder, and the plain and denoised stops per preset
    and seed, each output kept in ``image_dir``. ``on_scene(report)`` is called after each
    scene (for a partial record)."""
    ppd = cfg.get("ppd", UNIT_SETTINGS.ppd)
    jd, unit = judge(ppd), unit_settings(ppd)
    rows, ladders, targets, refs = [], {}, {}, {}
    report = {
        "rows": rows,
        "ladders": ladders,
        "targets": targets,
        "references": refs,
        "judge_protocol": jd.protocol.as_dict(),
    }
    done_jod = max(cfg["quality_jod"].values())
    for name in cfg["scenes"]:
        ref = references.reference(name, spp=cfg["reference_spp"][name])
        residual = ref.residual_error(unit)
        refs[name] = {
            "spp": ref.spp,
            "seconds": ref.seconds,
            "residual": residual,
            "half_jod": jd.jod(ref.half_a, ref.half_b),
            "key": ref.key,
        }
        log(
            f"{name}: reference {ref.spp} spp ({ref.seconds:.0f} s, 0 = cached), residual "
            f"{residual:.2f}, half against half {refs[name]['half_jod']:.2f} JOD"
        )
        renderer = tk.renderer(name)
        t0 = time.perf_counter()
        ladders[name] = ladder_jod(
            renderer,
            ref.image,
            jd,
            seeds=cfg["seeds"],
            ladder=cfg["ladder"],
            done_jod=done_jod,
            log=log,
        )
        refs[name]["ladder_s"] = time.perf_counter() - t0
        for preset in cfg["presets"]:
            for seed in range(cfg["seeds"]):
                for mode in ("none", "oidn"):
                    # The stop sees the display the judge does.
                    overrides = dict(denoise=mode, viewing="display", ppd=ppd)
                    if cfg["max_spp"]:
                        overrides["max_spp"] = cfg["max_spp"]
                    res = progressive.render_renderer(
                        renderer, preset=preset, seed=1000 + seed, overrides=overrides
                    )
                    st = res.settings
                    targets[preset] = {
                        "quality_jod": st.quality,
                        "threshold": st.threshold,
                        "unit": st.unit,
                        "ppd": st.ppd,
                    }
                    true = tk.debias(
                        progressive.measure_error(
                            res.image, ref.image, settings=st, clip_negative=True
                        ),
                        residual,
                    )
                    info = res.denoise or {}
                    row = dict(
                        scene=name,
                        preset=preset,
                        target_jod=st.quality,
                        threshold=st.threshold,
                        seed=seed,
                        mode=mode,
                        spp=res.spp,
                        max_spp=st.max_spp,
                        stop_reason=res.stop_reason,
                        estimate=res.estimated_error,
                        true=true,
                        jod=jd.jod(res.image, ref.image),
                        wall_s=res.wall_s,
                        render_s=res.render_s,
                        denoise_s=info.get("seconds", 0.0),
                        denoised_output=info.get("output") == "denoised",
                    )
                    # Kept (git-ignored) for the failure-case figure.
                    img_path = image_dir / f"{name}-{preset}-seed{seed}-{mode}.exr"
                    image_dir.mkdir(parents=True, exist_ok=True)
                    metric_core.write_exr(img_path, res.image)
                    row["image"] = str(img_path.relative_to(BENCHMARKS_DIR))
                    rows.append(row)
                    log(
                        f"{name} {preset} seed {seed} {mode}: spp {res.spp} est "
                        f"{res.estimated_error} true {true:.3f} JOD {row['jod']:.2f} "
                        f"wall {res.wall_s:.1f}s"
                    )
        if on_scene:
            on_scene(report)
    return report


def summarise(report, cfg) -> dict:
    rows, ladders = report["rows"], report["ladders"]
    out = {}
    for preset in cfg["presets"]:
        target = report["targets"][preset]
        jod_t = target["quality_jod"]
        mine = [r for r in rows if r["preset"] == preset]
        by = {m: [r for r in mine if r["mode"] == m] for m in ("none", "oidn")}
        oracle = {s: oracle_spp(ladders[s], jod_t) for s in cfg["scenes"]}
        fixed = fixed_spp(
            {s: ladders[s] for s in cfg["scenes"]},
            cfg["ladder"],
            jod_t,
            done_jod=max(cfg["quality_jod"].values()),
        )
        n_seeds = cfg["seeds"]
        ratios = [
            r["estimate"] / r["true"]
            for r in by["oidn"]
            if r["true"] > 0 and r["estimate"] is not None and r["denoised_output"]
        ]
        out[preset] = {
            "target": target,
            "met_jod_share": {
                m: float(np.mean([r["jod"] >= jod_t for r in v])) for m, v in by.items()
            },
            "met_true_share": {
                m: float(np.mean([r["true"] <= r["threshold"] for r in v])) for m, v in by.items()
            },
            "jod_median": {m: float(np.median([r["jod"] for r in v])) for m, v in by.items()},
            "jod_min": {m: float(min(r["jod"] for r in v)) for m, v in by.items()},
            "total_spp": {m: float(sum(r["spp"] for r in v)) / n_seeds for m, v in by.items()},
            "capped": {m: int(sum(r["spp"] >= r["max_spp"] for r in v)) for m, v in by.items()},
            "max_spp": sorted({r["max_spp"] for r in mine}),
            "fixed_oidn_spp_per_scene": fixed,
            "fixed_oidn_total": None if fixed is None else fixed * len(cfg["scenes"]),
            "oracle_oidn_total": (
                None if any(v is None for v in oracle.values()) else float(sum(oracle.values()))
            ),
            "oracle_oidn": oracle,
            "estimate_over_true": {
                "median": float(np.median(ratios)) if ratios else None,
                "p10": float(np.percentile(ratios, 10)) if ratios else None,
                "p90": float(np.percentile(ratios, 90)) if ratios else None,
                "n": len(ratios),
            },
            "wall_s": {m: float(sum(r["wall_s"] for r in v)) / n_seeds for m, v in by.items()},
            "denoise_share": float(
                sum(r["denoise_s"] for r in by["oidn"])
                / max(sum(r["wall_s"] for r in by["oidn"]), 1e-9)
            ),
            "raw_output_share": float(np.mean([not r["denoised_output"] for r in by["oidn"]])),
        }
    return out


def markdown(summary, report, cfg, seconds) -> str:
    f = lambda x: tk.fmt(x, "{:.0f}")  # noqa: E731
    lines = [
        "| scene | reference spp | its residual in the unit (half vs half / 2) | one half "
        "against the other, JOD | render s (0 = cached) |",
        "|---|---|---|---|---|",
    ]
    for name, r in report["references"].items():
        lines.append(
            f"| {name} | {r['spp']} | {r['residual']:.2f} | {r['half_jod']:.2f} | "
            f"{r['seconds']:.0f} |"
        )
    lines += [
        "",
        "| preset (JOD target; threshold; max_spp) | JOD ≥ target: plain / denoised | JOD median "
        "(min): plain / denoised | true ≤ threshold: plain / denoised | total spp: plain / "
        "denoised (ratio) | fixed spp + OIDN total (per scene) | oracle spp + OIDN total | "
        "estimate/true at the stop, median (p10–p90) | wall s: plain / denoised "
        "(denoiser share) | raw output returned |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for preset, s in summary.items():
        t = s["target"]
        tp, td = s["total_spp"]["none"], s["total_spp"]["oidn"]
        e = s["estimate_over_true"]
        cap = lambda m: f" ({s['capped'][m]} at cap)" if s["capped"][m] else ""  # noqa: E731
        lines.append(
            f"| {preset} (≥ {t['quality_jod']:g}; {t['threshold']:.2f}; "
            f"{'/'.join(str(n) for n in s['max_spp'])}) | "
            f"{s['met_jod_share']['none']:.0%} / {s['met_jod_share']['oidn']:.0%} | "
            f"{s['jod_median']['none']:.2f} ({s['jod_min']['none']:.2f}) / "
            f"{s['jod_median']['oidn']:.2f} ({s['jod_min']['oidn']:.2f}) | "
            f"{s['met_true_share']['none']:.0%} / {s['met_true_share']['oidn']:.0%} | "
            f"{tp:.0f}{cap('none')} / {td:.0f}{cap('oidn')} ({tp / td:.2f}×) | "
            f"{f(s['fixed_oidn_total'])} ({f(s['fixed_oidn_spp_per_scene'])}) | "
            f"{f(s['oracle_oidn_total'])} | "
            + (f"{e['median']:.2f} ({e['p10']:.2f}–{e['p90']:.2f})" if e["median"] else "–")
            + f" | {s['wall_s']['none']:.1f} / {s['wall_s']['oidn']:.1f} "
            f"({s['denoise_share']:.0%}) | {s['raw_output_share']:.0%} |"
        )
    lines += [
        "",
        "Per scene, spp at the stop and JOD (seeds joined by /): plain → denoised; "
        "oracle spp + OIDN",
        "",
        "| scene | " + " | ".join(summary) + " |",
        "|---|" + "---|" * len(summary),
    ]
    for name in cfg["scenes"]:
        cells = []
        for preset in summary:
            rr = {
                m: [
                    r
                    for r in report["rows"]
                    if r["scene"] == name and r["preset"] == preset and r["mode"] == m
                ]
                for m in ("none", "oidn")
            }
            part = lambda v: (
                "/".join(str(r["spp"]) for r in v)
                + " spp "  # noqa: E731
                + "/".join(f"{r['jod']:.2f}" for r in v)
            )
            cells.append(
                f"{part(rr['none'])} → {part(rr['oidn'])}; "
                f"{f(summary[preset]['oracle_oidn'][name])}"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Denoised-frame JOD by spp (median over seeds): "
        + "; ".join(
            f"{n}: " + " ".join(f"{k}:{v:.2f}" for k, v in lad.items())
            for n, lad in report["ladders"].items()
        ),
        "",
        f"Scenes {', '.join(cfg['scenes'])}; {cfg['seeds']} seeds; "
        f"{cfg.get('ppd', UNIT_SETTINGS.ppd):g} ppd display; "
        f"max_spp {cfg['max_spp'] or 'as the presets ship'}; ladder "
        f"{cfg['ladder'][0]}-{cfg['ladder'][-1]} spp; {seconds / 60:.1f} min.",
    ]
    return "\n".join(lines)


#: The failure cases pictured: the scene where the judge disagrees with the unit at the stop
#: (indirect_fluorescent: dim, lit off the ceiling; the stop's unit reads it as converged before
#: the judge does), a caustic (rare paths: the denoiser cannot help, the raw frame is returned)
#: and fine texture (OIDN blurs it, SURE under-reads).
FIGURE_SCENES = ("indirect_fluorescent", "caustic", "textured")


def figure(report: dict, out: Path, *, preset: str = "final", seed: int = 0) -> Path:
    """Reference, plain stop and denoised stop per scene, each with its visible-error map."""
    rows = {
        (r["scene"], r["mode"]): r
        for r in report["rows"]
        if r["preset"] == preset and r["seed"] == seed
    }
    panels = []
    for name in FIGURE_SCENES:
        spp = report["config"]["reference_spp"]
        ref = references.reference(name, spp=spp[name] if isinstance(spp, dict) else spp).image
        frames = [
            (
                metric_core.read_image(BENCHMARKS_DIR / rows[(name, m)]["image"]),
                f"{label}: {rows[(name, m)]['spp']} spp, {rows[(name, m)]['jod']:.2f} JOD",
                f"visible error, {short}",
            )
            for m, label, short in (
                ("none", "plain stop", "plain"),
                ("oidn", "denoised stop", "denoised"),
            )
        ]
        panels.append((ref, f"{name}: reference", *frames))
    return tk.comparison_figure(
        panels,
        out,
        f"{preset} (>= {rows[(FIGURE_SCENES[0], 'oidn')]['target_jod']:g} JOD), "
        f"60 ppd, seed {seed}: where the denoised stop goes wrong",
    )


def _tables_from_json(path: Path) -> int:
    data = tk.read_json(path)
    cfg = dict(data["config"])
    # A partial record holds the scenes it finished (each written after its last run).
    cfg["scenes"] = [n for n in cfg["scenes"] if n in data["references"]]
    summary = summarise(data, cfg)
    text = markdown(summary, data, cfg, data["seconds"])
    tk.write_text(path.with_suffix(".md"), text + "\n")
    print(text)
    return 0


CLI = tk.Cli(
    __name__,
    __doc__,
    small=True,
    out=True,
    scenes=tk.Scenes(default=lambda args: (SMALL if args.small else FULL)["scenes"]),
    reanalyse="denoise_stop_<tag>.json in --out; a partial one too: the scenes it "
    "finished; the tables are written beside it as .md",
    judge=lambda args: not (args.reanalyse or args.figure),
)
CLI.add_argument(
    "--seeds", type=int, default=None, help="seeds per scene and preset (default 2; 1 with --small)"
)
CLI.add_argument(
    "--figure",
    action="store_true",
    help="only draw the failure cases from the last full run's JSON",
)
CLI.add_argument(
    "--max-spp",
    type=int,
    default=None,
    help="cap every stop at this spp (default: the presets' own caps, "
    "1024/4096/16384; 1024 reproduces the first run)",
)
CLI.add_argument(
    "--reference-spp",
    action="append",
    metavar="[SCENE=]SPP",
    help="reference spp for every scene, or SCENE=SPP for one (repeatable; "
    f"default {DEFAULT_REFERENCE_SPP}, "
    + ", ".join(f"{k} {v}" for k, v in REFERENCE_SPP.items())
    + ")",
)
CLI.add_argument(
    "--ladder-max-spp",
    type=int,
    default=None,
    help="top of the fixed/oracle ladder (default: the largest cap of the run)",
)
CLI.add_argument("--tag", default=None, help="results file tag (default full / small)")
CLI.add_argument(
    "--ppd",
    type=float,
    default=UNIT_SETTINGS.ppd,
    help="the display, pixels per degree, for the stops and the judge "
    f"(default {UNIT_SETTINGS.ppd:g}; issue 11's second display is 30)",
)


def _check(args) -> None:
    from benchmarks.scenes import SCENES

    try:
        args.given_ref = parse_reference_spp(args.reference_spp)
    except ValueError as exc:
        raise tk.BadInput(exc) from None
    for key, value in (("--max-spp", args.max_spp), ("--ladder-max-spp", args.ladder_max_spp)):
        if value is not None and value < LADDER_START_SPP:
            raise tk.BadInput(f"{key} {value}: give a spp >= {LADDER_START_SPP}")
    if not (math.isfinite(args.ppd) and args.ppd > 0):
        raise tk.BadInput(f"--ppd {args.ppd:g}: give the display's pixels per degree, e.g. 30")
    unknown = [n for n in args.given_ref if n != "*" and n not in SCENES]
    if unknown:
        raise tk.BadInput(f"unknown scene {unknown[0]!r} (valid: {', '.join(SCENES)})")


def _main(args) -> int:
    adapter.select_variant("auto")
    if args.figure:
        report = tk.read_json(args.out / "denoise_stop_full.json")
        print(figure(report, args.out / "denoise_failures.png"))
        return 0
    tag = args.tag or ("small" if args.small else "full")
    if (saved := tk.saved_results(args, f"denoise_stop_{tag}.json")) is not None:
        return _tables_from_json(saved)
    base = SMALL if args.small else FULL
    scenes, given_ref = tuple(args.scenes), args.given_ref
    presets = ("draft", "final") if args.small else PRESETS
    settings = {p: resolve(preset=p) for p in presets}
    top = args.ladder_max_spp or args.max_spp or max(s.max_spp for s in settings.values())
    if args.small:
        given_ref = {"*": base["reference_spp"], **given_ref}
    cfg = dict(
        scenes=scenes,
        seeds=args.seeds or (1 if args.small else 2),
        presets=presets,
        ppd=args.ppd,
        max_spp=args.max_spp,
        ladder=ladder_rungs(top),
        quality_jod={p: s.quality for p, s in settings.items()},
        reference_spp={n: reference_spp_for(n, given_ref) for n in scenes},
    )
    partial = args.out / f"denoise_stop_{tag}.partial.json"
    start = time.perf_counter()
    report = run(
        cfg,
        log=tk.log,
        on_scene=lambda rep: tk.write_json(
            partial,
            {"config": cfg, "seconds": time.perf_counter() - start, **rep},
            indent=2,
            strict=True,
        ),
        # The full run's images stay where its JSON (and --figure) finds them.
        image_dir=IMAGE_DIR if tag == "full" else IMAGE_DIR / tag,
    )
    seconds = time.perf_counter() - start
    summary = summarise(report, cfg)
    tk.write_json(
        args.out / f"denoise_stop_{tag}.json",
        {"config": cfg, "seconds": seconds, "summary": summary, **report},
        indent=2,
        strict=True,
    )
    text = markdown(summary, report, cfg, seconds)
    tk.write_text(args.out / f"denoise_stop_{tag}.md", text + "\n")
    print(text)
    return 0


main = CLI.entry(_main, check=_check)


if __name__ == "__main__":
    raise SystemExit(main())
