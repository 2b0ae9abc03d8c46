"""How many samples does the stop save against fixed spp at equal error; is it calibrated?

Asked by issue 4.

    python -m benchmarks.samples_saved            # the full run (see RESULTS.md for its duration)
    python -m benchmarks.samples_saved --small    # the CI-sized run: tiny images, low caps
    python -m benchmarks.samples_saved --reanalyse --predictive   # tables again from the traces

For every suite scene, schedule and seed, one *trace* runs the real controller
(:func:`progressive.loop.run`) with a threshold it never reaches, to ``max_spp``, and keeps
every developed frame. A stop at threshold T is the first pass whose estimate is <= T (once the
preset's ``min_spp`` is reached). The passes do not depend on the threshold (no time limit is
set), so reading the stop off the trace is the same as running once per threshold; the tests
check this against real runs. Every pass of a trace is also a fixed-spp render of its spp. From
the traces:

* **fixed spp**: the doubling traces' frames at 2, 4, ... spp (plus a 1-spp render), with the
  median true error over seeds;
* **fixed-spp baseline**: the smallest power of two whose median true error meets the target on
  every scene (what a user must pick without adaptivity);
* **oracle**: per scene, the smallest power of two that meets the target;
* **peer**: a Cycles-style non-perceptual stop, the relative RMS change of pixel luminance
  between frames (``metric_core`` model ``mse``, same sqrt(N/k) correction), with its threshold
  tuned in hindsight to the largest value that meets the target on every scene;
* **controller**: each model (model3, model1), both schedules, and three estimators: the
  default (``complex`` difference energy with the decay guard), and two "befores" of the
  improvements: ``complex-noguard`` (without the guard) and ``magnitude`` (the paper's own
  distance on FFT magnitudes, which under-reads).

True error is ``progressive.measure_error`` against the reference, in the unit of the threshold,
with the reference's own residual (from its two halves) removed in quadrature; FLIP (HDR mode,
at the same pixels per degree) is reported beside it.
"""

from __future__ import annotations

import math
import pickle
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import metric_core
import progressive
from benchmarks import references
from benchmarks import toolkit as tk
from progressive import loop as controller
from progressive import mitsuba as adapter
from progressive import settings as settings_mod

MODELS = ("model3", "model1")
SCHEDULES = ("doubling", "fixed")
#: The controller's estimator variants: the default (complex difference energy with the decay
#: guard), and two "befores": without the guard, and the paper's magnitude distance.
ESTIMATORS = ("complex", "complex-noguard", "magnitude")
TARGET_PRESETS = ("draft", "preview", "final")
#: Pass size of the fixed schedule in the benchmark (and of its first pass).
FIXED_INCREMENT_SPP = 16
#: Goals of issue 4.
GOAL_SAVED, GOAL_ORACLE, GOAL_WITHIN, GOAL_CAL = 0.60, 1.25, 0.95, (0.8, 1.25)
WITHIN_FACTOR = 1.25


@dataclass(frozen=True)
class Scale:
    """Sizes of one run: full (documented in RESULTS.md) or small (CI)."""

    name: str
    resolution_scale: float
    reference_spp: int
    max_spp: int
    seeds: tuple
    targets: dict  # preset name -> (threshold, min_spp)


def _preset_targets() -> dict:
    """The draft and preview presets' thresholds of issue 4, and one between them.

    This benchmark measures the relative unit under life-size viewing, the presets of issue 4
    (draft 0.30, preview 0.15; since issue 11 the presets are JOD targets in the visibility
    unit, measured by benchmarks.unit_study and the presets benchmark). The final preset (0.07)
    is left out of the full run: on the room scenes it needs about 10^4 spp, and a reference
    clearly better than that about 10^5, beyond this 2-core machine.
    """
    min_spp = settings_mod.resolve(preset="preview").min_spp
    return {"draft": (0.30, min_spp), "mid": (0.2, min_spp), "preview": (0.15, min_spp)}


FULL = Scale("full", 0.75, references.REFERENCE_SPP, 4096, (0, 1, 2), _preset_targets())
SMALL = Scale("small", 0.25, 1024, 256, (0,), {"loose": (0.6, 4), "medium": (0.4, 4)})


@dataclass
class Trace:
    """One controller run to max_spp: per pass spp, timings, estimates and true errors."""

    scene: str
    schedule: str
    seed: int
    spp: list = field(default_factory=list)
    pass_spp: list = field(default_factory=list)
    elapsed_s: list = field(default_factory=list)
    seconds_per_spp: float = 0.0
    est: dict = field(default_factory=dict)  # (model, estimator) -> list
    true: dict = field(default_factory=dict)  # model -> list (reference residual removed)
    peer: list = field(default_factory=list)
    flip: dict = field(default_factory=dict)  # pass index -> FLIP mean
    controller_est: list = field(default_factory=list)
    frames: list = field(default_factory=list, repr=False)  # for FLIP at stops; not in the JSON
    ppd: float = 0.0
    variant: str = ""
    size: tuple = ()
    one_spp: dict = field(default_factory=dict)  # model -> true error of a 1-spp render


def base_settings(schedule: str, max_spp: int) -> progressive.Settings:
    extra = (
        {"initial_spp": FIXED_INCREMENT_SPP, "increment_spp": FIXED_INCREMENT_SPP}
        if schedule == "fixed"
        else {}
    )
    # The relative unit (a bare threshold) under life-size viewing, as in issue 4.
    return settings_mod.resolve(
        preset="preview",
        model="model3",
        threshold=1e-9,
        viewing="life-size",
        min_spp=1,
        max_spp=max_spp,
        schedule=schedule,
        **extra,
    )


def scene_settings(renderer, model: str) -> progressive.Settings:
    """The benchmark's settings for one model, with the sensor's field of view filled in."""
    return controller.effective_settings(
        base_settings("doubling", 1).replace(model=model), renderer
    )


def run_trace(
    renderer,
    ref: references.Reference,
    residual: dict,
    *,
    scene: str,
    schedule: str,
    seed: int,
    max_spp: int,
) -> Trace:
    """Run the controller to ``max_spp`` and evaluate every frame it produced."""
    frames = []
    trace = Trace(scene, schedule, seed)

    def keep(record, image, elapsed_s):
        frames.append(image.copy())
        trace.spp.append(record.spp_total)
        trace.pass_spp.append(record.pass_spp)
        trace.elapsed_s.append(elapsed_s)
        trace.controller_est.append(record.estimated_error)

    result = controller.run(renderer, base_settings(schedule, max_spp), seed=seed, on_pass=keep)
    last = result.passes[-1]
    trace.seconds_per_spp = last.seconds / last.pass_spp
    for model in MODELS:
        effective = result.settings.replace(model=model)
        trace.true[model] = [
            tk.debias(progressive.measure_error(f, ref.image, settings=effective), residual[model])
            for f in frames
        ]
        prepared = {}
        for estimator in ESTIMATORS:
            kind = estimator.split("-")[0]
            est = controller.ErrorEstimator(effective.replace(estimator=kind))
            if kind not in prepared:
                prepared[kind] = [est.prepare(f) for f in frames]
            frames_p = prepared[kind]
            values = [None]
            for i in range(1, len(frames)):
                v = est.estimate(
                    frames_p[i],
                    frames_p[i - 1],
                    spp_before=trace.spp[i - 1],
                    pass_spp=trace.pass_spp[i],
                )
                if not estimator.endswith("noguard"):
                    v = controller.decay_guard(
                        v, values[-1], spp_before=trace.spp[i - 1], spp_after=trace.spp[i]
                    )
                values.append(None if v is None else float(v))
            trace.est[(model, estimator)] = values
    peer = [metric_core.prepare(f, model="mse", ppd=1.0) for f in frames]
    trace.peer = [None] + [
        metric_core.relative_error(peer[i], peer[i - 1])
        * math.sqrt(trace.spp[i - 1] / trace.pass_spp[i])
        for i in range(1, len(frames))
    ]
    # The controller's own estimate must be the replayed one: the same code on the same frames.
    replay = trace.est[("model3", "complex")]
    for a, b in zip(trace.controller_est, replay):
        if (a is None) != (b is None) or (a is not None and not math.isclose(a, b, rel_tol=1e-6)):
            raise RuntimeError(f"replayed estimate {b} differs from the controller's {a}")
    trace.frames = frames
    trace.ppd = result.ppd
    return trace


def first_stop(values, spp, *, threshold: float, min_spp: int) -> int:
    """Index of the pass at which a stop at ``threshold`` happens (the last one if none)."""
    for i, v in enumerate(values):
        if v is not None and spp[i] >= min_spp and v <= threshold:
            return i
    return len(values) - 1


def flip_at(trace: Trace, ref: references.Reference, index: int) -> float:
    if index not in trace.flip:
        trace.flip[index] = tk.flip_mean(ref.image, trace.frames[index], trace.ppd)
    return trace.flip[index]


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else None


def analyse(scenes, traces, refs, residuals, one_spp, scale: Scale) -> dict:
    """Every table of the report, as plain data, over the scenes ``scenes``."""
    traces = [t for t in traces if t.scene in scenes]
    doubling = [t for t in traces if t.schedule == "doubling"]
    # Fixed spp: median over seeds of the true error at each power of two.
    fixed = {}
    for s in scenes:
        ts = [t for t in doubling if t.scene == s]
        for model in MODELS:
            curve = {1: _median([one_spp[(s, t.seed)][model] for t in ts])}
            for i, n in enumerate(ts[0].spp):
                curve[n] = _median([t.true[model][i] for t in ts])
            fixed[(s, model)] = curve
    flip_fixed = {}
    for s in scenes:
        ts = [t for t in doubling if t.scene == s]
        for i, n in enumerate(ts[0].spp):
            flip_fixed[(s, n)] = _median([flip_at(t, refs[s], i) for t in ts])

    out = {
        "scale": scale.name,
        "scenes": list(scenes),
        "targets": {},
        "fixed": {},
        "rows": [],
        "peer": [],
        "per_scene": [],
        "goals": [],
    }
    for (s, model), curve in fixed.items():
        out["fixed"].setdefault(s, {})[model] = {str(n): e for n, e in curve.items()}

    for tname, (threshold, min_spp) in scale.targets.items():
        out["targets"][tname] = {"threshold": threshold, "min_spp": min_spp}
        for model in MODELS:
            powers = sorted(fixed[(scenes[0], model)])
            oracle = {
                s: next((n for n in powers if fixed[(s, model)][n] <= threshold), None)
                for s in scenes
            }
            baseline = next(
                (n for n in powers if all(fixed[(s, model)][n] <= threshold for s in scenes)), None
            )
            base_total = None if baseline is None else baseline * len(scenes)
            base_flip = (
                None
                if baseline is None or baseline == 1
                else float(np.mean([flip_fixed[(s, baseline)] for s in scenes]))
            )
            base_wall = (
                None
                if baseline is None
                else sum(
                    baseline * np.mean([t.seconds_per_spp for t in doubling if t.scene == s])
                    for s in scenes
                )
            )
            base_true = (
                None
                if baseline is None
                else float(np.mean([fixed[(s, model)][baseline] for s in scenes]))
            )
            for schedule in SCHEDULES:
                for estimator in ESTIMATORS:
                    runs = []
                    for t in (t for t in traces if t.schedule == schedule):
                        i = first_stop(
                            t.est[(model, estimator)], t.spp, threshold=threshold, min_spp=min_spp
                        )
                        runs.append(
                            {
                                "scene": t.scene,
                                "seed": t.seed,
                                "spp": t.spp[i],
                                "true": t.true[model][i],
                                "est": t.est[(model, estimator)][i],
                                "wall_s": t.elapsed_s[i],
                                "flip": flip_at(t, refs[t.scene], i),
                                "converged": t.spp[i] < t.spp[-1]
                                or (t.est[(model, estimator)][i] or math.inf) <= threshold,
                            }
                        )
                    out["rows"].append(
                        _row(
                            tname,
                            threshold,
                            model,
                            schedule,
                            estimator,
                            runs,
                            scenes,
                            oracle,
                            baseline,
                            base_total,
                            base_flip,
                            base_wall,
                            base_true,
                        )
                    )
                    if estimator == "complex":
                        for s in scenes:
                            mine = [r for r in runs if r["scene"] == s]
                            out["per_scene"].append(
                                {
                                    "target": tname,
                                    "model": model,
                                    "schedule": schedule,
                                    "scene": s,
                                    "oracle_spp": oracle[s],
                                    "baseline_spp": baseline,
                                    "spp_mean": float(np.mean([r["spp"] for r in mine])),
                                    "true_median": _median([r["true"] for r in mine]),
                                    "saved": None
                                    if baseline is None
                                    else 1 - float(np.mean([r["spp"] for r in mine])) / baseline,
                                }
                            )
            out["peer"].append(
                _peer(tname, threshold, min_spp, model, doubling, scenes, refs, base_total)
            )
    out["references"] = {
        s: {"spp": refs[s].spp, "key": refs[s].key, "residual": residuals[s]} for s in scenes
    }
    return out


def _row(
    tname,
    threshold,
    model,
    schedule,
    estimator,
    runs,
    scenes,
    oracle,
    baseline,
    base_total,
    base_flip,
    base_wall,
    base_true,
) -> dict:
    by_scene = {s: [r for r in runs if r["scene"] == s] for s in scenes}
    mean_spp = {s: float(np.mean([r["spp"] for r in rs])) for s, rs in by_scene.items()}
    total = sum(mean_spp.values())
    ratios = [r["est"] / r["true"] for r in runs if r["est"] is not None and r["true"] > 0]
    oracle_ratio = [mean_spp[s] / oracle[s] for s in scenes if oracle[s]]
    return {
        "target": tname,
        "threshold": threshold,
        "model": model,
        "schedule": schedule,
        "estimator": estimator,
        "runs": len(runs),
        "total_spp": total,
        "baseline_spp": baseline,
        "baseline_total_spp": base_total,
        "saved": None if base_total is None else 1 - total / base_total,
        "oracle_ratio": float(np.mean(oracle_ratio)) if oracle_ratio else None,
        "within_share": float(np.mean([r["true"] <= WITHIN_FACTOR * threshold for r in runs])),
        "true_mean": float(np.mean([r["true"] for r in runs])),
        "baseline_true_mean": base_true,
        "cal_median": float(np.median(ratios)) if ratios else None,
        "cal_p10": float(np.percentile(ratios, 10)) if ratios else None,
        "cal_p90": float(np.percentile(ratios, 90)) if ratios else None,
        "wall_s": sum(float(np.mean([r["wall_s"] for r in rs])) for rs in by_scene.values()),
        "baseline_wall_s": base_wall,
        "flip_mean": float(np.mean([r["flip"] for r in runs])),
        "baseline_flip_mean": base_flip,
        "converged_share": float(np.mean([r["converged"] for r in runs])),
    }


def _peer(tname, threshold, min_spp, model, doubling, scenes, refs, base_total) -> dict:
    """The peer stop with its threshold tuned in hindsight (generous to it)."""
    best = None
    for tau in np.geomspace(1.0, 1e-4, 81):
        stops = [(t, first_stop(t.peer, t.spp, threshold=tau, min_spp=min_spp)) for t in doubling]
        ok = all(
            _median([t.true[model][i] for t, i in stops if t.scene == s]) <= threshold
            for s in scenes
        )
        if ok:
            best = (float(tau), stops)
            break
    if best is None:
        return {"target": tname, "model": model, "tau": None}
    tau, stops = best
    total = sum(float(np.mean([t.spp[i] for t, i in stops if t.scene == s])) for s in scenes)
    return {
        "target": tname,
        "threshold": threshold,
        "model": model,
        "tau": tau,
        "total_spp": total,
        "saved": None if base_total is None else 1 - total / base_total,
        "within_share": float(
            np.mean([t.true[model][i] <= WITHIN_FACTOR * threshold for t, i in stops])
        ),
        "flip_mean": float(np.mean([flip_at(t, refs[t.scene], i) for t, i in stops])),
        "per_scene_spp": {
            s: float(np.mean([t.spp[i] for t, i in stops if t.scene == s])) for s in scenes
        },
    }


def _scene_size(name: str, scale: Scale) -> tuple[int, int]:
    from benchmarks.scenes import SCENES

    s = SCENES[name]
    return (
        max(8, round(s.width * scale.resolution_scale)),
        max(8, round(s.height * scale.resolution_scale)),
    )


def _renderer(name: str, scale: Scale):
    w, h = _scene_size(name, scale)
    return tk.renderer(name, width=w, height=h)


def reference_job(item) -> references.Reference:
    """One scene's reference (rendered, or read from the cache); a batch-engine task."""
    name, scale = item
    adapter.select_variant("auto")
    w, h = _scene_size(name, scale)
    return references.reference(name, width=w, height=h, spp=scale.reference_spp)


def trace_job(item) -> Trace:
    """One (scene, schedule, seed) trace and its 1-spp render; a batch-engine task."""
    name, schedule, seed, scale, ref, residual = item
    renderer = _renderer(name, scale)
    trace = run_trace(
        renderer, ref, residual, scene=name, schedule=schedule, seed=seed, max_spp=scale.max_spp
    )
    trace.variant = renderer.variant
    trace.size = (renderer.width, renderer.height)
    if schedule == "doubling":
        image = renderer.render_pass(1, controller.pass_seed(seed, 10_000)).develop()
        trace.one_spp = {
            m: tk.debias(
                progressive.measure_error(image, ref.image, settings=scene_settings(renderer, m)),
                residual[m],
            )
            for m in MODELS
        }
    return trace


def converging_scenes(report: dict, scale: Scale) -> list[str]:
    """The scenes on which every target is met by some fixed spp within the cap, both models."""
    return [
        s
        for s in report["scenes"]
        if all(
            min(report["fixed"][s][m].values()) <= threshold
            for m in MODELS
            for threshold, _ in scale.targets.values()
        )
    ]


def analyse_all(names, traces, refs, residuals, scale: Scale) -> dict:
    """The report over every scene, and again over the scenes where every target is reachable
    within ``max_spp`` (where the fixed-spp baseline and the oracle exist)."""
    one_spp = {(t.scene, t.seed): t.one_spp for t in traces if t.schedule == "doubling"}
    report = analyse(names, traces, refs, residuals, one_spp, scale)
    subset = converging_scenes(report, scale)
    report["converging_scenes"] = subset
    if subset and subset != names:
        report["converging"] = analyse(subset, traces, refs, residuals, one_spp, scale)
    return report


def traces_path(scale: Scale) -> Path:
    """Where a run keeps its traces (pickled, in the cache) for ``--reanalyse``."""
    return references.CACHE_DIR / f"traces_{scale.name}.pkl"


def _load_traces(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except FileNotFoundError:
        raise tk.BadInput(
            f"no saved traces at {path}: run the benchmark without --reanalyse first"
        ) from None


def reanalyse(scale: Scale, path: Path | None = None) -> dict:
    """The report again from the pickled traces of the last run at this scale (or ``path``)."""
    data = _load_traces(path or traces_path(scale))
    start = time.perf_counter()
    report = analyse_all(data["names"], data["traces"], data["refs"], data["residuals"], scale)
    return _finish(report, data["traces"], scale, start, engine={"reanalysed": True})


def predictive_runs(scale: Scale, report: dict) -> dict:
    """The ``predictive`` schedule on the converging scenes, run for real at each target.

    Its passes depend on the threshold, so no trace can stand in for it: every (scene, seed,
    target, model) is a render of its own. Judged against the same references and the same
    fixed-spp baseline as the other rows.
    """
    data = _load_traces(traces_path(scale))
    refs, residuals = data["refs"], data["residuals"]
    scenes = report["converging_scenes"]
    sub = report["converging"]
    rows = []
    for tname, (threshold, min_spp) in scale.targets.items():
        for model in MODELS:
            runs = []
            for s in scenes:
                renderer = _renderer(s, scale)
                for seed in scale.seeds:
                    settings = base_settings("doubling", scale.max_spp).replace(
                        model=model, schedule="predictive", threshold=threshold, min_spp=min_spp
                    )
                    r = controller.run(renderer, settings, seed=seed)
                    true = tk.debias(
                        progressive.measure_error(r.image, refs[s].image, settings=r.settings),
                        residuals[s][model],
                    )
                    runs.append(
                        {
                            "scene": s,
                            "spp": r.spp,
                            "true": true,
                            "est": r.estimated_error,
                            "wall_s": r.wall_s,
                        }
                    )
            base = next(
                x
                for x in sub["rows"]
                if x["target"] == tname
                and x["model"] == model
                and x["schedule"] == "doubling"
                and x["estimator"] == "complex"
            )
            oracle = {
                p["scene"]: p["oracle_spp"]
                for p in sub["per_scene"]
                if p["target"] == tname and p["model"] == model and p["schedule"] == "doubling"
            }
            total = sum(float(np.mean([r["spp"] for r in runs if r["scene"] == s])) for s in scenes)
            ratios = [r["est"] / r["true"] for r in runs if r["est"] and r["true"] > 0]
            rows.append(
                {
                    "target": tname,
                    "threshold": threshold,
                    "model": model,
                    "total_spp": total,
                    "doubling_total_spp": base["total_spp"],
                    "baseline_total_spp": base["baseline_total_spp"],
                    "saved": None
                    if not base["baseline_total_spp"]
                    else 1 - total / base["baseline_total_spp"],
                    "oracle_ratio": float(
                        np.mean(
                            [
                                np.mean([r["spp"] for r in runs if r["scene"] == s]) / oracle[s]
                                for s in scenes
                            ]
                        )
                    ),
                    "within_share": float(
                        np.mean([r["true"] <= WITHIN_FACTOR * threshold for r in runs])
                    ),
                    "cal_median": float(np.median(ratios)) if ratios else None,
                    "wall_s": sum(r["wall_s"] for r in runs) / len(scale.seeds),
                }
            )
    return {"scenes": scenes, "rows": rows}


def predictive_markdown(pred: dict) -> str:
    lines = [
        "",
        "## The predictive schedule (after), on the converging scenes",
        "",
        f"Scenes: {', '.join(pred['scenes'])}; one real render per scene, seed and target.",
        "",
        "| target | model | spp | doubling spp (before) | baseline | saved | ÷ oracle | "
        "within | est/true | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in pred["rows"]:
        lines.append(
            f"| {r['target']} {r['threshold']:g} | {r['model']} | {r['total_spp']:.0f} | "
            f"{r['doubling_total_spp']:.0f} | {tk.fmt(r['baseline_total_spp'], '{:.0f}')} | "
            f"{tk.fmt(r['saved'], '{:.0%}')} | {r['oracle_ratio']:.2f} | {r['within_share']:.0%} | "
            f"{tk.fmt(r['cal_median'])} | {r['wall_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def _finish(report, traces, scale, start, *, engine) -> dict:
    report["seconds"] = time.perf_counter() - start
    report["engine"] = engine
    report["variant"] = traces[0].variant
    report["resolution"] = {t.scene: list(t.size) for t in traces}
    report["max_spp"] = scale.max_spp
    report["seeds"] = list(scale.seeds)
    report["traces"] = [
        {
            "scene": t.scene,
            "schedule": t.schedule,
            "seed": t.seed,
            "spp": t.spp,
            "elapsed_s": t.elapsed_s,
            "est": {f"{m}/{e}": v for (m, e), v in t.est.items()},
            "true": t.true,
            "peer": t.peer,
        }
        for t in traces
    ]
    return report


def run(
    scale: Scale, *, scene_names=None, progress=True, workers: int = 0, scheduler: str | None = None
) -> dict:
    """The whole comparison. ``workers``/``scheduler`` run the references and traces on the
    batch engine (:func:`progressive.batch.map_jobs`; 0 workers is a plain loop here, which
    keeps the wall-clock columns free of contention between jobs)."""
    from benchmarks.scenes import SCENES
    from progressive.batch import map_jobs

    names = list(scene_names or SCENES)
    start = time.perf_counter()
    engine = dict(workers=workers, scheduler=scheduler, progress=progress)
    refs = dict(
        zip(
            names, map_jobs(reference_job, [(s, scale) for s in names], desc="references", **engine)
        )
    )
    residuals = {}
    for s in names:
        renderer = _renderer(s, scale)
        residuals[s] = {m: refs[s].residual_error(scene_settings(renderer, m)) for m in MODELS}
    items = [
        (s, sch, seed, scale, refs[s], residuals[s])
        for s in names
        for sch in SCHEDULES
        for seed in scale.seeds
    ]
    traces = map_jobs(trace_job, items, desc="traces", **engine)
    with open(traces_path(scale), "wb") as f:
        pickle.dump(
            {"names": names, "traces": traces, "refs": refs, "residuals": residuals}, f
        )  # for --reanalyse: new targets or subsets without rendering again
    report = analyse_all(names, traces, refs, residuals, scale)
    return _finish(
        report, traces, scale, start, engine={"workers": workers, "scheduler": scheduler}
    )


# --- the report ---------------------------------------------------------------------------------


def markdown(report: dict) -> str:
    text = _markdown_one(report)
    sub = report.get("converging")
    if sub:
        text += (
            f"\n## The same, on the scenes where every target is reachable within "
            f"{report['max_spp']} spp\n\nScenes: {', '.join(report['converging_scenes'])}. "
            "On the others no fixed spp up to the cap meets the strictest target, so the "
            "baseline and the oracle do not exist there.\n\n"
        )
        text += _markdown_one(
            {
                **sub,
                "seconds": report["seconds"],
                "variant": report["variant"],
                "resolution": report["resolution"],
                "max_spp": report["max_spp"],
                "seeds": report["seeds"],
                "traces": report["traces"],
            },
            header=False,
        )
    return text


def _markdown_one(report: dict, *, header: bool = True) -> str:
    lines = []
    if header:
        lines += [
            f"Scale **{report['scale']}**: {len(report['scenes'])} scenes, seeds "
            f"{report['seeds']}, max {report['max_spp']} spp, variant {report['variant']}, "
            f"{report['seconds'] / 60:.1f} min"
            f"{' (re-analysed from the pickled traces)' if report.get('engine', {}).get('reanalysed') else ''}.",
            "",
            "### References",
            "",
            "| scene | size | spp | residual model3 | residual model1 |",
            "|---|---|---|---|---|",
        ]
        for s, r in report["references"].items():
            w, h = report["resolution"][s]
            lines.append(
                f"| {s} | {w}×{h} | {r['spp']} | {r['residual']['model3']:.4f} | "
                f"{r['residual']['model1']:.4f} |"
            )
    lines += [
        "",
        "### Controller against the fixed-spp baseline and the oracle",
        "",
        "Samples are per-pixel spp summed over the scenes (mean over seeds). *within* is "
        f"the share of runs whose true error at the stop is ≤ {WITHIN_FACTOR}× the target; "
        "*est/true* is the calibration at the stop, median [10th–90th percentile].",
        "",
        "| target | model | schedule | estimator | spp | baseline | saved | ÷ oracle | within | "
        "est/true | true mean (baseline) | FLIP (baseline) | wall s (baseline) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in report["rows"]:
        lines.append(
            f"| {r['target']} {r['threshold']:g} | {r['model']} | {r['schedule']} | "
            f"{r['estimator']} | {r['total_spp']:.0f} | {tk.fmt(r['baseline_total_spp'], '{:.0f}')} | "
            f"{tk.fmt(r['saved'], '{:.0%}')} | {tk.fmt(r['oracle_ratio'])} | {r['within_share']:.0%} | "
            f"{tk.fmt(r['cal_median'])} [{tk.fmt(r['cal_p10'])}–{tk.fmt(r['cal_p90'])}] | "
            f"{r['true_mean']:.3f} ({tk.fmt(r['baseline_true_mean'], '{:.3f}')}) | "
            f"{r['flip_mean']:.4f} ({tk.fmt(r['baseline_flip_mean'], '{:.4f}')}) | "
            f"{r['wall_s']:.1f} ({tk.fmt(r['baseline_wall_s'], '{:.1f}')}) |"
        )
    lines += [
        "",
        "### Peer: a non-perceptual relative-MSE stop, threshold tuned in hindsight",
        "",
        "| target | judged by | tuned threshold | spp | saved | within | FLIP |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in report["peer"]:
        if p.get("tau") is None:
            lines.append(f"| {p['target']} | {p['model']} | none meets it | – | – | – | – |")
            continue
        lines.append(
            f"| {p['target']} {p['threshold']:g} | {p['model']} | {p['tau']:.4g} | "
            f"{p['total_spp']:.0f} | {tk.fmt(p['saved'], '{:.0%}')} | "
            f"{p['within_share']:.0%} | {p['flip_mean']:.4f} |"
        )
    lines += [
        "",
        "### Per scene (complex estimator)",
        "",
        "| target | model | schedule | scene | oracle spp | baseline spp | controller spp | "
        "saved | true median |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for p in report["per_scene"]:
        lines.append(
            f"| {p['target']} | {p['model']} | {p['schedule']} | {p['scene']} | "
            f"{tk.fmt(p['oracle_spp'], '{:.0f}')} | {tk.fmt(p['baseline_spp'], '{:.0f}')} | "
            f"{p['spp_mean']:.0f} | {tk.fmt(p['saved'], '{:.0%}')} | "
            f"{tk.fmt(p['true_median'], '{:.3f}')} |"
        )
    lines += ["", "### Goals (model3 and model1, doubling schedule, complex estimator)", ""]
    lines += goals(report)
    return "\n".join(lines) + "\n"


def goals(report: dict) -> list[str]:
    out = [
        "| target | model | saved ≥ 60% | ÷ oracle ≤ 1.25 | within ≥ 95% | est/true in [0.8, 1.25] |",
        "|---|---|---|---|---|---|",
    ]
    for r in report["rows"]:
        if r["schedule"] != "doubling" or r["estimator"] != "complex":
            continue

        def mark(ok, value):
            return f"{'met' if ok else 'missed'} ({value})"

        within = f"{r['within_share']:.0%}"
        cal_ok = r["cal_median"] is not None and GOAL_CAL[0] <= r["cal_median"] <= GOAL_CAL[1]
        out.append(
            f"| {r['target']} | {r['model']} | "
            f"{mark(r['saved'] is not None and r['saved'] >= GOAL_SAVED, tk.fmt(r['saved'], '{:.0%}'))} | "
            f"{mark(r['oracle_ratio'] is not None and r['oracle_ratio'] <= GOAL_ORACLE, tk.fmt(r['oracle_ratio']))} | "
            f"{mark(r['within_share'] >= GOAL_WITHIN, within)} | "
            f"{mark(cal_ok, tk.fmt(r['cal_median']))} |"
        )
    return out


def plots(report: dict, folder: Path) -> list[Path]:
    plt = tk.pyplot()
    written = []
    scenes = report["scenes"]
    cols = 4
    rows = math.ceil(len(scenes) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.2 * rows), squeeze=False)
    for ax, s in zip(axes.flat, scenes):
        curve = report["fixed"][s]["model3"]
        ns = sorted(int(n) for n in curve)
        ax.loglog(ns, [curve[str(n)] for n in ns], "k-", label="true (median)")
        for t in report["traces"]:
            if t["scene"] == s and t["schedule"] == "doubling":
                est = t["est"]["model3/complex"]
                pts = [(n, e) for n, e in zip(t["spp"], est) if e]
                ax.loglog(
                    *zip(*pts),
                    "o",
                    ms=3,
                    alpha=0.6,
                    color="C0",
                    label="estimated" if t["seed"] == report["seeds"][0] else None,
                )
        for _tname, tv in report["targets"].items():
            ax.axhline(tv["threshold"], ls="--", lw=0.8, color="C3")
        ax.set_title(s)
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(scenes) :]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=7)
    fig.supxlabel("samples per pixel")
    fig.supylabel("relative perceptual RMS error (model3)")
    fig.tight_layout()
    written.append(tk.save_figure(fig, folder / f"error_vs_spp_{report['scale']}.png", dpi=90))

    # The strictest target and model at which the fixed-spp baseline exists on every scene.
    with_baseline = [
        (p["target"], p["model"])
        for p in report["per_scene"]
        if p["baseline_spp"] is not None and p["schedule"] == "doubling"
    ]
    target, model = (
        with_baseline[-1]
        if with_baseline
        else (list(report["targets"])[len(report["targets"]) // 2], "model3")
    )
    per = [
        p
        for p in report["per_scene"]
        if p["target"] == target and p["model"] == model and p["schedule"] == "doubling"
    ]
    peer = next((p for p in report["peer"] if p["target"] == target and p["model"] == model), {})
    x = np.arange(len(per))
    fig, ax = plt.subplots(figsize=(10, 4))
    width = 0.2
    ax.bar(x - 1.5 * width, [p["baseline_spp"] or 0 for p in per], width, label="fixed baseline")
    ax.bar(x - 0.5 * width, [p["oracle_spp"] or 0 for p in per], width, label="oracle")
    ax.bar(x + 0.5 * width, [p["spp_mean"] for p in per], width, label=f"controller ({model})")
    if peer.get("per_scene_spp"):
        ax.bar(
            x + 1.5 * width,
            [peer["per_scene_spp"][p["scene"]] for p in per],
            width,
            label="peer (relative MSE, tuned)",
        )
    ax.set_xticks(x, [p["scene"] for p in per], rotation=20)
    ax.set_yscale("log", base=2)
    ax.set_ylabel("samples per pixel")
    ax.set_title(f"samples per scene at the '{target}' target, {model}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    written.append(tk.save_figure(fig, folder / f"samples_per_scene_{report['scale']}.png", dpi=90))
    return written


CLI = tk.Cli(
    __name__,
    __doc__,
    scenes=tk.Scenes(),
    small=True,
    out=True,
    reanalyse="the last run's pickled traces, benchmarks/cache/traces_<scale>.pkl",
)
CLI.add_argument(
    "--workers",
    type=int,
    default=0,
    help="run on a local Dask cluster of N processes (default 0: a plain loop, so "
    "the wall-clock columns are free of contention)",
)
CLI.add_argument(
    "--scheduler",
    metavar="tcp://HOST:PORT",
    help="run on an existing Dask cluster (see docs/batch.md)",
)
CLI.add_argument(
    "--predictive",
    action="store_true",
    help="also run the predictive schedule on the converging scenes",
)


def _main(args) -> int:
    scale = SMALL if args.small else FULL
    workers = None if args.scheduler else args.workers
    if args.reanalyse:
        report = reanalyse(scale, None if args.reanalyse is True else args.reanalyse)
    else:
        report = run(scale, scene_names=args.scenes, workers=workers, scheduler=args.scheduler)
    text = markdown(report)
    if args.predictive and report.get("converging"):
        report["predictive"] = predictive_runs(scale, report)
        text += predictive_markdown(report["predictive"])
    tk.write_json(args.out / f"samples_saved_{scale.name}.json", report)
    tk.write_text(args.out / f"samples_saved_{scale.name}.md", text)
    plots(report, args.out)
    print(text)
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    sys.exit(main())
