"""Does each preset deliver its JOD target at the displays users have, and at what spp?

Asked by issue 11, part 5.

    python -m benchmarks.presets_bench            # the full run (RESULTS.md gives its size)
    python -m benchmarks.presets_bench --small    # CI-sized: tiny images, two suite scenes
    python -m benchmarks.presets_bench --reanalyse  # the tables again from the last JSON

Presets judged by ColorVideoVDP, at the viewing users have.

For every scene of the suite (``benchmarks/scenes``) and of the held-out real scenes
(``benchmarks/realscenes.toml``, reported apart, never used for calibration), at each display
(60 and 30 pixels per degree):

* a **reference** clearly better than the target (:mod:`benchmarks.judged_references`: one half
  against the other scores >= 9.9 JOD at every ppd of the run);
* a **uniform ladder**: renders at 1, 2, 4, ... spp (each frame the sum of all passes before it,
  i.e. a fixed-spp render of its spp), seeds of their own, judged at every ppd, until every ppd
  meets the strictest target or the cap;
* **controller runs**: ``progressive.render_renderer`` with each preset (draft, preview, final)
  as the user would call it at that display (``viewing = "display"``, ``ppd``), one per seed,
  judged against the reference.

From these, per preset, ppd and scene group:

* **met**: the share of runs whose JOD meets the preset's target (goal >= 95%);
* **÷ oracle**: the runs' total spp over the *JOD oracle*, the uniform spp that just meets the
  target on each scene, interpolated on the ladder in log2(spp) between the rungs that straddle
  it (median JOD over the ladder seeds; goal <= 1.25);
* **saved**: 1 - the runs' total spp over the *fixed baseline*, the smallest single spp (also
  interpolated) that meets the target on every scene of the group, times the number of scenes
  (goal >= 60%);
* **wall**: seconds of the runs (the controller included: the whole ``render_renderer`` call),
  beside the baseline's render time at its spp (seconds per spp from the ladder).

The JOD targets are the issue's (draft 8.0, preview 9.0, final 9.5); a preset whose settings
carry a ``quality`` (JOD) target uses that instead. Nothing here needs the judge when
``--small`` runs without it: the judge columns are then left out with the reason.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import progressive
from benchmarks import judged_references, realscenes
from benchmarks import toolkit as tk

LADDER_CACHE = tk.CACHE_DIR / "presets_ladders"
PRESETS = ("draft", "preview", "final")
#: The issue's JOD targets at the default display (issue 11, part 3).
JOD_TARGETS = {"draft": 8.0, "preview": 9.0, "final": 9.5}
GOAL_MET, GOAL_ORACLE, GOAL_SAVED = 0.95, 1.25, 0.60
#: The ladder stops at the first rung where every ppd meets the strictest target (the oracle
#: needs the rungs that straddle each target, nothing above).
LADDER_SEED = 0x1ADD
LUMINANCE_SCALE = 100.0


@dataclass(frozen=True)
class Scale:
    """The size of one run (full or CI-sized); frozen into the results."""

    name: str
    width: int
    ppds: tuple
    seeds: tuple
    ladder_seeds: tuple
    ladder_max_spp: int
    run_max_spp: int  # cap on every run's max_spp (the preset's own when larger)
    reference_start_spp: int
    reference_max_spp: int
    reference_ppds: tuple  # where a reference must be clearly better (grown for); the
    # other ppds are checked and reported only
    suite: tuple
    held_out: tuple


def _suite_names() -> tuple:
    from benchmarks.scenes import SCENES

    return tuple(SCENES)


FULL = Scale(
    "full",
    128,
    (60.0, 30.0),
    (0, 1),
    (0,),
    4096,
    2048,
    4096,
    16384,
    (60.0,),
    _suite_names(),
    tuple(realscenes.load_manifest()),
)
SMALL = Scale(
    "small",
    48,
    (60.0, 30.0),
    (0,),
    (0,),
    64,
    64,
    256,
    256,
    (60.0,),
    ("cornell_box", "textured"),
    (),
)


# --- the two hooks into the package's internals, in one place -----------------------------------


def _mitsuba():
    """(Mitsuba backend module, chunked-pass function): the renderer and the reference passes."""
    from progressive import loop
    from progressive import mitsuba as backend

    backend.select_variant("auto")
    return backend, loop.render_pass_chunked


# --- scenes -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """One benchmark scene: what to load, and what identifies it for the caches."""

    name: str
    group: str  # "suite" or "held-out"
    scene: object  # a scene dict or an XML path
    defines: dict | None
    identity: str

    def renderer(self):
        adapter, _ = _mitsuba()
        return adapter.MitsubaRenderer(adapter.load_scene(self.scene, defines=self.defines))


def sources(scale: Scale) -> list[Source]:
    from benchmarks.scenes import scene_dict

    _mitsuba()  # scene dicts hold Mitsuba transforms: the variant first
    out = []
    for name in scale.suite:
        d = scene_dict(name, width=scale.width)
        out.append(Source(name, "suite", d, None, f"suite|{d!r}"))
    manifest = realscenes.load_manifest()
    out += [held_out_source(manifest[name], scale.width) for name in scale.held_out]
    return out


def held_out_source(scene: realscenes.RealScene, width: int) -> Source:
    """A held-out real scene at ``width``, materialised from its mirror; its identity (the
    cache key of its judged reference) is its repository, commit, file and edits."""
    xml = realscenes.materialise(scene, width=width)
    identity = json.dumps(
        {
            "repo": scene.repo,
            "commit": scene.commit,
            "scene": scene.scene,
            "defines": scene.defines_for(width),
            "edits": scene.edits_for(width),
        },
        sort_keys=True,
    )
    return Source(scene.name, "held-out", str(xml), scene.defines_for(width), identity)


# --- the judge ----------------------------------------------------------------------------------


def judges(scale: Scale, *, required: bool):
    """One judge (with FLIP) per ppd, or None (with the reason) where it is missing."""
    try:
        return {
            ppd: tk.judge(ppd=ppd, luminance_scale=LUMINANCE_SCALE, flip=True) for ppd in scale.ppds
        }, ""
    except tk.JudgeMissing as exc:
        if required:
            raise
        return None, str(exc)


# --- the three measurements ---------------------------------------------------------------------


def ladder(source: Source, renderer, ref, judge_by_ppd, scale: Scale, log) -> dict:
    """JOD of uniform renders at 1, 2, 4, ... spp, per ladder seed and ppd (cached)."""
    key = judged_references.cache_key(
        f"{source.identity}|ref {ref.key} {ref.spp}|{scale.ladder_max_spp}|{sorted(judge_by_ppd)}",
        _mitsuba()[0].mitsuba_version(),
    )
    path = LADDER_CACHE / f"{source.name}-w{scale.width}.{key}.json"
    if path.exists():
        return json.loads(path.read_text())
    _, render_pass = _mitsuba()
    out = {"seeds": {}, "seconds_per_spp": None}
    per_spp = []
    for seed in scale.ladder_seeds:
        rungs, sums, n, i = [], None, 0, 0
        while n < scale.ladder_max_spp:
            add = max(1, n)
            start = time.perf_counter()
            part = render_pass(renderer, add, progressive.pass_seed(LADDER_SEED + seed, i))
            sums = part if sums is None else sums + part
            image = sums.develop()
            seconds = time.perf_counter() - start
            n, i = n + add, i + 1
            if add >= 64:
                per_spp.append(seconds / add)
            jods = {str(p): j.jod(image, ref.image) for p, j in judge_by_ppd.items()}
            rungs.append({"spp": n, "jod": jods})
            if min(jods.values()) >= max(preset_target(p) for p in PRESETS):
                break
        out["seeds"][str(seed)] = rungs
        log(
            f"ladder {source.name} seed {seed}: up to {n} spp, "
            + ", ".join(f"{p} ppd {q:.2f}" for p, q in rungs[-1]["jod"].items())
        )
    out["seconds_per_spp"] = float(np.median(per_spp)) if per_spp else None
    tk.write_json(path, out, indent=None)
    return out


def preset_target(preset: str) -> float:
    """The preset's JOD target: its own ``quality`` where the settings have one."""
    settings = progressive.resolve_settings(preset=preset)
    quality = getattr(settings, "quality", None)
    return float(quality) if quality else JOD_TARGETS[preset]


def run_preset(
    renderer, preset: str, ppd: float, seed: int, scale: Scale
) -> progressive.RenderResult:
    """The preset as a user at a ``ppd`` display calls it."""
    own = progressive.resolve_settings(preset=preset)
    return progressive.render_renderer(
        renderer,
        preset=preset,
        seed=seed,
        overrides={
            "viewing": "display",
            "ppd": ppd,
            "max_spp": min(own.max_spp, scale.run_max_spp),
            "min_spp": min(own.min_spp, scale.run_max_spp),
        },
    )


# --- analysis -----------------------------------------------------------------------------------


def median_curve(lad: dict, ppd: float) -> list[tuple[int, float]]:
    """(spp, median JOD over the ladder seeds) at the rungs every seed reached."""
    seeds = list(lad["seeds"].values())
    depth = min(len(r) for r in seeds)
    return [
        (seeds[0][i]["spp"], float(np.median([r[i]["jod"][str(ppd)] for r in seeds])))
        for i in range(depth)
    ]


def oracle_spp(curve, target: float) -> float | None:
    """The uniform spp that just meets ``target``: the first crossing, linear in log2(spp)."""
    return tk.crossing_spp(curve, target)


def _seconds_per_spp(data: dict, scene: str) -> float:
    """Render seconds per spp of ``scene``: the ladder's large rungs, else its reference's."""
    lad = data["ladders"][scene]["seconds_per_spp"]
    ref = data["references"][scene]
    return lad if lad else ref["seconds"] / ref["spp"]


def analyse(data: dict) -> dict:
    """The tables, from the raw data of a run (``data["runs"]``, ``["ladders"]``, ...)."""
    rows, per_scene = [], []
    groups = [g for g in ("suite", "held-out") if any(s["group"] == g for s in data["scenes"])]
    judged = data["judge"]["available"]
    for group in groups:
        for ppd in data["scale"]["ppds"]:
            # Only the scenes run at this display so far (all of them once a run completes).
            names = [
                s["name"]
                for s in data["scenes"]
                if s["group"] == group
                and any(r["scene"] == s["name"] and r["ppd"] == ppd for r in data["runs"])
            ]
            if not names:
                continue
            for preset in PRESETS:
                target = data["targets"][preset]
                runs = [
                    r
                    for r in data["runs"]
                    if r["scene"] in names and r["ppd"] == ppd and r["preset"] == preset
                ]
                mean_spp = {
                    s: float(np.mean([r["spp"] for r in runs if r["scene"] == s])) for s in names
                }
                total = sum(mean_spp.values())
                wall = sum(
                    float(np.mean([r["wall_s"] for r in runs if r["scene"] == s])) for s in names
                )
                row = {
                    "group": group,
                    "ppd": ppd,
                    "preset": preset,
                    "target_jod": target,
                    "scenes": len(names),
                    "runs": len(runs),
                    "total_spp": total,
                    "wall_s": wall,
                    "max_spp_stops": sum(r["stop_reason"] == "max_spp" for r in runs),
                    "met": None,
                    "jod_min": None,
                    "jod_median": None,
                    "oracle_total": None,
                    "oracle_ratio": None,
                    "baseline_spp": None,
                    "saved": None,
                    "baseline_wall_s": None,
                    "unreached": [],
                }
                if judged:
                    jods = [r["jod"] for r in runs]
                    oracle = {
                        s: oracle_spp(median_curve(data["ladders"][s], ppd), target) for s in names
                    }
                    unreached = [s for s, o in oracle.items() if o is None]
                    row.update(
                        met=float(np.mean([q >= target for q in jods])),
                        jod_min=float(min(jods)),
                        jod_median=float(np.median(jods)),
                        unreached=unreached,
                    )
                    # Where the ladder never met the target on some scenes, the oracle and the
                    # baseline exist only over the others: the ratios are over those (flagged).
                    reached = [s for s in names if oracle[s] is not None]
                    if reached:
                        baseline = max(oracle[s] for s in reached)
                        sub_total = sum(mean_spp[s] for s in reached)
                        oracle_total = sum(oracle[s] for s in reached)
                        row.update(
                            oracle_total=oracle_total,
                            oracle_ratio=sub_total / oracle_total,
                            baseline_spp=baseline,
                            saved=1 - sub_total / (baseline * len(reached)),
                        )
                        row["baseline_wall_s"] = baseline * sum(
                            _seconds_per_spp(data, s) for s in reached
                        )
                    for s in names:
                        mine = [r for r in runs if r["scene"] == s]
                        per_scene.append(
                            {
                                "group": group,
                                "ppd": ppd,
                                "preset": preset,
                                "scene": s,
                                "oracle_spp": oracle[s],
                                "spp_mean": mean_spp[s],
                                "jod": [r["jod"] for r in mine],
                                "met": float(np.mean([r["jod"] >= target for r in mine])),
                                "stop_reasons": sorted({r["stop_reason"] for r in mine}),
                            }
                        )
                rows.append(row)
    return {"rows": rows, "per_scene": per_scene}


def _run_line(r: dict) -> str:
    jod = "" if r["jod"] is None else f" {r['jod']:.2f} JOD"
    return f"{r['preset']}@{r['ppd']:g} {r['spp']} spp{jod}"


# --- the run ------------------------------------------------------------------------------------


def run(scale: Scale, *, names=None, run_ppds=None, log=print, on_progress=None) -> dict:
    """The whole benchmark; ``on_progress(data)`` after each scene and display (partial data).

    Displays in the order of ``scale.ppds`` (60 first): all scenes at the default display
    before any at the next, so that a run cut short still has the default complete.
    ``run_ppds`` runs the presets at these displays only (references and ladders are still
    judged at every ppd of the scale, so that runs split over processes share the caches; see
    :func:`merge`).
    """
    judge_by_ppd, missing = judges(scale, required=scale.name != "small")
    adapter, render_pass = _mitsuba()
    start = time.perf_counter()
    srcs = [s for s in sources(scale) if not names or s.name in names]
    data = {
        "scale": asdict(scale),
        "variant": adapter.select_variant("auto")[0],
        "mitsuba": adapter.mitsuba_version(),
        "complete": False,
        "judge": {
            "available": judge_by_ppd is not None,
            "missing": missing,
            "protocol": None
            if judge_by_ppd is None
            else {str(p): j.protocol.as_dict() for p, j in judge_by_ppd.items()},
        },
        "targets": {p: preset_target(p) for p in PRESETS},
        "presets": {p: asdict(progressive.resolve_settings(preset=p)) for p in PRESETS},
        "scenes": [],
        "references": {},
        "ladders": {},
        "runs": [],
    }
    prepared = {}

    def prepare(src):
        t0 = time.perf_counter()
        renderer = src.renderer()
        load_s = time.perf_counter() - t0
        ref = judged_references.judged_reference(
            f"{src.name}-w{scale.width}",
            src.identity,
            renderer,
            [j for p, j in (judge_by_ppd or {}).items() if p in scale.reference_ppds],
            also=[j for p, j in (judge_by_ppd or {}).items() if p not in scale.reference_ppds],
            start_spp=scale.reference_start_spp,
            max_spp=scale.reference_max_spp,
            render_pass=render_pass,
            mitsuba_version=adapter.mitsuba_version(),
            log=log,
        )
        data["scenes"].append(
            {
                "name": src.name,
                "group": src.group,
                "size": [renderer.width, renderer.height],
                "load_s": load_s,
            }
        )
        data["references"][src.name] = {
            "spp": ref.spp,
            "seconds": ref.seconds,
            "half_jod": {str(k): v for k, v in ref.half_jod.items()},
            "clearly_better": ref.clearly_better if judge_by_ppd else None,
            "history": ref.history,
        }
        if judge_by_ppd:
            data["ladders"][src.name] = ladder(src, renderer, ref, judge_by_ppd, scale, log)
        return renderer, ref

    for ppd in (p for p in scale.ppds if not run_ppds or p in run_ppds):
        for src in srcs:
            if src.name not in prepared:
                prepared[src.name] = prepare(src)
            renderer, ref = prepared[src.name]
            for preset in PRESETS:
                for seed in scale.seeds:
                    t0 = time.perf_counter()
                    result = run_preset(renderer, preset, ppd, seed, scale)
                    wall = time.perf_counter() - t0
                    judged = (
                        judge_by_ppd[ppd].judge(result.image, ref.image) if judge_by_ppd else None
                    )
                    data["runs"].append(
                        {
                            "scene": src.name,
                            "group": src.group,
                            "ppd": ppd,
                            "preset": preset,
                            "seed": seed,
                            "spp": result.spp,
                            "stop_reason": result.stop_reason,
                            "estimated_error": result.estimated_error,
                            "wall_s": wall,
                            "render_s": result.render_s,
                            "jod": None if judged is None else judged.jod,
                            "flip": None if judged is None else judged.flip_mean,
                        }
                    )
            log(
                f"{src.name} @ {ppd:g} ppd: "
                + ", ".join(
                    _run_line(r)
                    for r in data["runs"]
                    if r["scene"] == src.name and r["ppd"] == ppd and r["seed"] == scale.seeds[0]
                )
            )
            if on_progress:
                data["seconds"] = time.perf_counter() - start
                on_progress({**data, **analyse(data)})
    data["seconds"] = time.perf_counter() - start
    data["complete"] = True
    data.update(analyse(data))
    return data


# --- the report ---------------------------------------------------------------------------------


def _mark(ok, text):
    return f"{text} {'✓' if ok else '✗'}"


def markdown(data: dict) -> str:
    sc = data["scale"]
    lines = [
        f"Scale **{sc['name']}**: {len(data['scenes'])} scenes at {sc['width']} px wide, "
        f"ppd {', '.join(f'{p:g}' for p in sc['ppds'])}, seeds {list(sc['seeds'])} "
        f"(ladder seeds {list(sc['ladder_seeds'])}), runs capped at {sc['run_max_spp']} spp, "
        f"variant {data['variant']}, Mitsuba {data['mitsuba']}, "
        f"{data['seconds'] / 60:.1f} min"
        f"{'' if data.get('processes', 1) == 1 else ' summed over {} processes'.format(data['processes'])}"
        f"{'' if data.get('complete', True) else ' so far (PARTIAL: the run is not finished)'}.",
        "",
    ]
    lines += [
        'Presets as run (each at `viewing = "display"` with the run\'s ppd; the '
        "threshold is in the stop's unit; the target is the JOD each is judged against):",
        "",
        "| preset | unit | quality (JOD) | threshold | schedule | min / max spp | target JOD |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in PRESETS:
        s = data["presets"][p]
        lines.append(
            f"| {p} | {s.get('unit', 'relative')} | {tk.fmt(s.get('quality'), '{:g}')} | "
            f"{s['threshold']:.4g} | {s['schedule']} | {s['min_spp']} / "
            f"{min(s['max_spp'], sc['run_max_spp'])} | {data['targets'][p]:g} |"
        )
    if not data["judge"]["available"]:
        lines += ["", f"**Judge columns left out**: {data['judge']['missing']}", ""]
    lines += [
        "",
        "### References",
        "",
        "Each is two halves of equal spp (own seeds); *half vs "
        "half* is ColorVideoVDP's JOD of one half against the other (each a second, "
        "independent reference of the other at half the spp), which must be ≥ 9.9; the "
        f"references grow (up to {sc['reference_max_spp']} spp) until it is at "
        f"{', '.join(f'{p:g}' for p in sc['reference_ppds'])} ppd and are checked, not "
        "grown, at the others.",
        "",
        "| scene | group | size | spp | seconds | half vs half JOD @ ppd |",
        "|---|---|---|---|---|---|",
    ]
    for s in data["scenes"]:
        r = data["references"][s["name"]]
        hj = (
            ", ".join(
                _mark(q >= judged_references.REFERENCE_JOD, f"{q:.3f}") + f" @ {float(p):g}"
                for p, q in r["half_jod"].items()
            )
            or "–"
        )
        lines.append(
            f"| {s['name']} | {s['group']} | {s['size'][0]}×{s['size'][1]} | "
            f"{r['spp']} | {r['seconds']:.0f} | {hj} |"
        )
    lines += [
        "",
        "### Per preset",
        "",
        "*met*: runs whose JOD meets the target (goal ≥ 95%); *÷ oracle*: total spp over "
        "the JOD oracle's (goal ≤ 1.25); *saved*: against the smallest single fixed spp "
        "meeting the target on every scene of the group (goal ≥ 60%); *wall*: seconds "
        "summed over the scenes (mean over seeds), controller included, beside the "
        "fixed baseline's render time. †: the target was not reached on the ladder "
        f"(up to {sc['ladder_max_spp']} spp) on the scenes named, so oracle, ratio, "
        "baseline and saving are over the other scenes of the group (and their runs).",
        "",
        "| group | ppd | preset | target | scenes / runs | met | JOD min / median | spp | "
        "oracle spp | ÷ oracle | baseline spp | saved | wall s (baseline) | max-spp stops |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in data["rows"]:
        met = None if r["met"] is None else _mark(r["met"] >= GOAL_MET, f"{r['met']:.0%}")
        ratio = (
            None
            if r["oracle_ratio"] is None
            else _mark(r["oracle_ratio"] <= GOAL_ORACLE, f"{r['oracle_ratio']:.2f}")
        )
        saved = None if r["saved"] is None else _mark(r["saved"] >= GOAL_SAVED, f"{r['saved']:.0%}")
        oracle = tk.fmt(r["oracle_total"], "{:.0f}")
        if r["unreached"]:
            # The oracle, ratio, baseline and saving are then over the other scenes only.
            oracle = f"{oracle}† (not reached on {', '.join(r['unreached'])})"
        lines.append(
            f"| {r['group']} | {r['ppd']:g} | {r['preset']} | {r['target_jod']:g} | "
            f"{r.get('scenes', '?')} / {r['runs']} | "
            f"{tk.fmt(met, '{}')} | {tk.fmt(r['jod_min'])} / {tk.fmt(r['jod_median'])} | "
            f"{r['total_spp']:.0f} | {oracle} | {tk.fmt(ratio, '{}')} | "
            f"{tk.fmt(r['baseline_spp'], '{:.0f}')} | {tk.fmt(saved, '{}')} | {r['wall_s']:.1f} "
            f"({tk.fmt(r['baseline_wall_s'], '{:.1f}')}) | {r['max_spp_stops']} |"
        )
    if data["per_scene"]:
        lines += [
            "",
            "### Per scene",
            "",
            "| group | ppd | preset | scene | oracle spp | spp (mean) | JOD per seed | stop |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for p in data["per_scene"]:
            lines.append(
                f"| {p['group']} | {p['ppd']:g} | {p['preset']} | {p['scene']} | "
                f"{tk.fmt(p['oracle_spp'], '{:.1f}')} | {p['spp_mean']:.0f} | "
                f"{', '.join(f'{q:.2f}' for q in p['jod'])} | "
                f"{', '.join(p['stop_reasons'])} |"
            )
    return "\n".join(lines) + "\n"


def plots(data: dict, folder: Path) -> list[Path]:
    """JOD against spp per scene (ladder, targets, the runs' stops), one figure per ppd."""
    if not data["judge"]["available"]:
        return []
    plt = tk.pyplot()
    written = []
    names = [s["name"] for s in data["scenes"]]
    cols = 5
    rows = math.ceil(len(names) / cols)
    for ppd in data["scale"]["ppds"]:
        fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
        for ax, s in zip(axes.flat, names):
            curve = median_curve(data["ladders"][s], ppd)
            ax.semilogx(*zip(*curve), "k-", base=2, label="uniform (median)")
            for k, preset in enumerate(PRESETS):
                runs = [
                    r
                    for r in data["runs"]
                    if r["scene"] == s and r["ppd"] == ppd and r["preset"] == preset
                ]
                ax.plot(
                    [r["spp"] for r in runs],
                    [r["jod"] for r in runs],
                    "o",
                    ms=4,
                    color=f"C{k}",
                    alpha=0.8,
                    label=preset,
                )
                ax.axhline(data["targets"][preset], ls="--", lw=0.7, color=f"C{k}")
            group = next(x["group"] for x in data["scenes"] if x["name"] == s)
            ax.set_title(f"{s} ({group})", fontsize=9)
            ax.set_ylim(6.5, 10.05)
            ax.grid(True, which="both", alpha=0.3)
        for ax in list(axes.flat)[len(names) :]:
            ax.axis("off")
        axes[0, 0].legend(fontsize=6)
        fig.supxlabel("samples per pixel")
        fig.supylabel("ColorVideoVDP JOD")
        fig.suptitle(f"{ppd:g} pixels per degree")
        fig.tight_layout()
        written.append(
            tk.save_figure(
                fig, folder / f"presets_jod_vs_spp_{data['scale']['name']}_{ppd:g}ppd.png", dpi=80
            )
        )

        # Samples per scene: the runs (mean over seeds) against the oracle, per preset.
        per = [p for p in data["per_scene"] if p["ppd"] == ppd]
        if not per:
            continue
        fig, axes = plt.subplots(1, len(PRESETS), figsize=(5 * len(PRESETS), 3.6), sharey=True)
        for ax, preset in zip(axes, PRESETS):
            mine = [p for p in per if p["preset"] == preset]
            x = np.arange(len(mine))
            ax.bar(x - 0.2, [p["oracle_spp"] or 0 for p in mine], 0.4, label="JOD oracle")
            ax.bar(
                x + 0.2,
                [p["spp_mean"] for p in mine],
                0.4,
                color=["C2" if p["met"] == 1 else "C3" for p in mine],
                label="preset (green: every seed met the target)",
            )
            ax.set_xticks(x, [p["scene"] for p in mine], rotation=70, fontsize=7)
            ax.set_yscale("log", base=2)
            ax.set_title(f"{preset} (≥ {data['targets'][preset]:g} JOD)", fontsize=9)
        axes[0].set_ylabel("samples per pixel")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{ppd:g} pixels per degree")
        fig.tight_layout()
        written.append(
            tk.save_figure(
                fig,
                folder / f"presets_spp_per_scene_{data['scale']['name']}_{ppd:g}ppd.png",
                dpi=80,
            )
        )
    return written


def _scale_names(args) -> tuple:
    scale = SMALL if args.small else FULL
    return (*scale.suite, *scale.held_out)


CLI = tk.Cli(
    __name__,
    __doc__,
    small=True,
    out=True,
    reanalyse="presets_bench_<scale>.json in --out",
    judge=lambda args: not (args.small or args.reanalyse),
    scenes=tk.Scenes(
        valid=lambda: (*tk.Scenes().valid_names(), *realscenes.load_manifest()),
        default=_scale_names,
        help="suite and held-out scenes (default: all of the scale)",
    ),
)
CLI.add_argument(
    "--ppd",
    type=float,
    nargs="*",
    help="run the presets at these displays only (default: all of the scale)",
)
CLI.add_argument(
    "--merge",
    type=Path,
    nargs="*",
    default=[],
    help="with --reanalyse: add the scenes and runs of these JSON files (runs of "
    "the same scale split over processes)",
)


def _main(args) -> int:
    scale = SMALL if args.small else FULL
    if (saved := tk.saved_results(args, f"presets_bench_{scale.name}.json")) is not None:
        try:
            data = merge(tk.read_json(saved), [tk.read_json(p) for p in args.merge])
        except ValueError as exc:
            if isinstance(exc, tk.BadInput):
                raise
            raise tk.BadInput(f"--merge: {exc}") from None
        data.update(analyse(data))
    else:
        try:
            data = run(
                scale,
                names=args.scenes,
                run_ppds=args.ppd,
                log=tk.log,
                on_progress=lambda partial: write(partial, args.out, scale),
            )
        except (realscenes.RealSceneError, OSError) as exc:
            raise tk.BadInput(exc) from None
    text = write(data, args.out, scale)
    plots(data, args.out)
    print(text)
    return 0


main = CLI.entry(_main)


def merge(data: dict, others: list) -> dict:
    """``data`` with the scenes, references, ladders and runs of ``others`` added.

    Runs of one (scene, display, preset, seed) that appear twice are refused: a merge adds, it
    never picks between two measurements.
    """
    out = json.loads(json.dumps(data))
    for other in others:
        if other["scale"] != data["scale"] or other["presets"] != data["presets"]:
            raise ValueError("cannot merge runs of another scale or other presets")
        names = {s["name"] for s in out["scenes"]}
        out["scenes"] += [s for s in other["scenes"] if s["name"] not in names]
        for key in ("references", "ladders"):
            out[key] = {**other[key], **out[key]}
        seen = {(r["scene"], r["ppd"], r["preset"], r["seed"]) for r in out["runs"]}
        for r in other["runs"]:
            if (r["scene"], r["ppd"], r["preset"], r["seed"]) in seen:
                raise ValueError(
                    f"run {r['scene']} {r['ppd']:g} ppd {r['preset']} seed "
                    f"{r['seed']} is in two of the files"
                )
            out["runs"].append(r)
        out["seconds"] = out["seconds"] + other["seconds"]
        out["processes"] = out.get("processes", 1) + other.get("processes", 1)
    if others:
        # Complete when every (scene, display, preset, seed) of the scale has its run.
        sc = out["scale"]
        want = {
            (s, p, q, seed)
            for s in [*sc["suite"], *sc["held_out"]]
            for p in sc["ppds"]
            for q in PRESETS
            for seed in sc["seeds"]
        }
        out["complete"] = want <= {
            (r["scene"], r["ppd"], r["preset"], r["seed"]) for r in out["runs"]
        }
    order = {n: i for i, n in enumerate([*data["scale"]["suite"], *data["scale"]["held_out"]])}
    out["scenes"].sort(key=lambda s: order.get(s["name"], len(order)))
    return out


def write(data: dict, folder: Path, scale: Scale) -> str:
    """The JSON and the markdown tables, each written atomically; returns the markdown."""
    text = markdown(data)
    tk.write_json(folder / f"presets_bench_{scale.name}.json", data)
    tk.write_text(folder / f"presets_bench_{scale.name}.md", text)
    return text


if __name__ == "__main__":
    raise SystemExit(main())
