"""Which error unit tracks what the eye sees? Candidate units against ColorVideoVDP.

Asked by issue 11, part 2.

    python -m benchmarks.unit_study                # renders (cached), judges, fits, writes results
    python -m benchmarks.unit_study --render-only  # only the renders (the slow part)
    python -m benchmarks.unit_study --reanalyse    # the fits again from the saved JSON, no judge

For every suite scene (:mod:`benchmarks.scenes`) at :data:`WIDTH_PX` pixels wide: a ladder of
renders at 1, 2, 4, ... :data:`LADDER_MAX_SPP` samples per pixel (the frames of one doubling
progression, so each is an ordinary render of its spp) and a reference of :data:`REFERENCE_SPP`
(two independent halves, :mod:`benchmarks.references`). Every rung is judged at every display,
ppd 30, 60 and 90 and luminance ``normal`` (100 cd/m^2 per render unit) and ``dim`` (5), by
:mod:`benchmarks.judge` (ColorVideoVDP's JOD, the reference second) and by each candidate unit
against the reference:

* ``relative``: the current stop's unit, Model 3's relative perceptual RMS error
  (:func:`progressive.measure_error`) with the display's ppd;
* ``abs-frame``: :mod:`metric_core.visibility`, Daly's CSF on contrast at the frame's adaptation
  luminance, RMS over the frame (1 = at the threshold of visibility);
* ``abs-local``: the same at each pixel's local adaptation luminance (RMS over the frame);
* ``abs-local-mink4``: local, Minkowski norm (p = 4) over 16-pixel regions;
* ``abs-local-max``: local, the worst 16-pixel region;
* ``abs-local-masked``: local, RMS, with contrast masking by the reference.

Each unit's own noise in the reference is removed in quadrature (from the two halves), as the
stop's calibration benchmark does; the JOD cannot be debiased that way, so the ladder stops at
an eighth of the reference's spp and the reference's own JOD (half against half, at 30 ppd, the
strictest display) is reported. The judge is the slow part (1-7 s a pair on 2 shared cores), so
each curve is judged from the top rung down and stops at the first rung below 7.5 JOD; JODs are
cached per scene (``benchmarks/cache/unit_study/``), the units are recomputed every run.

Also recorded, per candidate: the loop's own frame-to-frame estimate at each rung (the change
from the rung below, a doubling pass, so ``sqrt(N / k) = 1``) over the true value: the
candidate must work as an estimate between frames, not only against a reference.

Per candidate, a least-squares line ``JOD = a + b log10(unit)`` over all points with JOD >= 7
(where the targets are) gives the RMS JOD residual, and its inverse the unit's value at
JOD 8, 9 and 9.5; the *spread* at a target is, over the (scene, display) curves, the range of
the unit value at which each curve crosses that JOD (interpolated in log spp). The unit whose
crossings vary least is the one whose fixed threshold means the same JOD everywhere.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks import references
from benchmarks import toolkit as tk
from progressive import loop as controller
from progressive import mitsuba as adapter

CACHE_DIR = references.CACHE_DIR / "unit_study"
#: Suite scenes at this width (height from each scene's aspect): issue 11 asks for >= 256.
WIDTH_PX = 256
#: Reference spp (both halves) and the ladder's top rung (an eighth of it: the reference's noise
#: energy is then 1/8 of the top rung's, and it is removed from the units in quadrature).
REFERENCE_SPP = 2048
LADDER_MAX_SPP = 256
LADDER_SEED = 0x11AD
#: Rungs below this are not judged (1: all are; the top-down stop below skips the hopeless ones).
JUDGED_MIN_SPP = 1
#: Judging goes down the ladder from the top and stops at the first rung below this JOD.
JUDGED_FLOOR_JOD = 7.5
#: Displays at which the reference's halves are judged against each other (the strictest).
REFERENCE_CHECK_PPDS = (30.0,)
PPDS = (30.0, 60.0, 90.0)
#: cd/m^2 per render unit: a normally lit display and a dim one.
LUMINANCES = {"normal": 100.0, "dim": 5.0}
#: Only points at or above this JOD enter the fits (the presets' targets are 8-9.5).
FIT_MIN_JOD = 7.0
TARGET_JODS = (8.0, 9.0, 9.5)


@dataclass(frozen=True, eq=False)
class Ladder:
    """One scene's renders: frames at each spp, and the reference."""

    scene: str
    spp: tuple
    frames: tuple
    reference: references.Reference
    seconds: float


def ladder_spp() -> tuple:
    return tk.doubling(1, LADDER_MAX_SPP)


def render_ladder(name: str, *, width: int = WIDTH_PX, cache_dir: Path = CACHE_DIR) -> Ladder:
    """The ladder and reference of scene ``name`` (rendered once, then read from the cache)."""
    from benchmarks.scenes import scene_dict

    adapter.select_variant("auto")
    ref = references.reference(name, width=width, spp=REFERENCE_SPP, cache_dir=cache_dir)
    scene = scene_dict(name, width=width)
    key = references.scene_key(scene, spp=LADDER_MAX_SPP, seed=LADDER_SEED)
    spps = ladder_spp()
    seconds = 0.0

    def render() -> dict:
        nonlocal seconds
        renderer = adapter.MitsubaRenderer(adapter.load_scene(scene))
        start = time.perf_counter()
        frames, sums, have = {}, None, 0
        for i, n in enumerate(spps):
            part = controller.render_pass_chunked(
                renderer, n - have, controller.pass_seed(LADDER_SEED, i)
            )
            sums = part if sums is None else sums + part
            have = n
            frames[f"spp{n}"] = sums.develop()
        seconds = time.perf_counter() - start
        return frames

    frames = tk.cached_arrays(Path(cache_dir) / f"{name}.{key}.ladder.npz", render)
    return Ladder(name, spps, tuple(frames[f"spp{n}"] for n in spps), ref, seconds)


#: The candidate units: name -> (kind, options). ``relative`` is the current stop's unit; the
#: others are :mod:`metric_core.visibility` with the options given.
CANDIDATES = {
    "relative": ("relative", {}),
    "abs-frame": ("visibility", {"adaptation": "frame", "pooling": "rms"}),
    "abs-local": ("visibility", {"adaptation": "local", "pooling": "rms"}),
    "abs-local-1deg": (
        "visibility",
        {"adaptation": "local", "adaptation_sigma_deg": 1.0, "pooling": "rms"},
    ),
    "abs-local-mink4": ("visibility", {"adaptation": "local", "pooling": "minkowski"}),
    "abs-local-max": ("visibility", {"adaptation": "local", "pooling": "max"}),
    "abs-local-masked": ("visibility", {"adaptation": "local", "masking": True, "pooling": "rms"}),
}
TILE_PX = 16


def unit_function(kind: str, options: dict, *, ppd: float, luminance_scale: float):
    """``(prepare, error)`` of one candidate at one display; ``error(a, b)`` on prepared images,
    ``a`` the reference (or the newer frame)."""
    import metric_core as mc

    if kind == "relative":
        # Model 3 with its own CSF (eq. 4), as the stop uses it: sqrt(D(image, ref) / E(ref)).
        prep = lambda img: mc.prepare(
            np.maximum(img, 0), model="model3", ppd=ppd, luminance_scale=luminance_scale
        )
        return prep, mc.relative_error
    opts = dict(options)
    pooling = opts.pop("pooling")
    prep = lambda img: mc.prepare_visibility(
        np.maximum(img, 0), ppd=ppd, luminance_scale=luminance_scale, **opts
    )
    return prep, lambda a, b: mc.visible_error(a, b, pooling=pooling, tile_px=TILE_PX)


def _frame_estimate(kind: str, err, cur_p, prev_p, *, spp_before: int, pass_spp: int) -> float:
    """The loop's estimate of the newer frame's error from two successive frames."""
    raw = err(cur_p, prev_p) * math.sqrt(spp_before / pass_spp)
    if kind == "relative":
        # progressive.controller.signal_relative: the noisy frame's energy is signal + noise.
        return raw / math.sqrt(1 - raw**2) if raw < 1 else math.inf
    return raw


def jod_cache(lad: Ladder, cache_dir: Path = CACHE_DIR) -> tk.JsonCache:
    """The ladder's judged JODs (``"ppd|luminance|spp<n>"`` -> JOD) of this ColorVideoVDP."""
    return tk.JsonCache(
        Path(cache_dir) / f"{lad.scene}.{lad.reference.key}.jod.json", version=tk.cvvdp_version()
    )


def measure(ladders, *, cache_dir: Path = CACHE_DIR, log=print) -> dict:
    """Every judged rung of every ladder at every display: JOD and each candidate's value.

    JODs are cached per scene (the judge is the slow part); the units are recomputed.
    """
    points, references_jod = [], []
    for lad in ladders:
        cache = jod_cache(lad, cache_dir)
        ref = lad.reference
        for lname, scale in LUMINANCES.items():
            for ppd in PPDS:
                t = time.perf_counter()

                def jod(test, against, tag):
                    key = f"{ppd:g}|{scale:g}|{tag}"
                    if key not in cache:
                        cache[key] = tk.judge(ppd=ppd, luminance_scale=scale).jod(test, against)
                    return cache[key]

                rungs = [(n, f) for n, f in zip(lad.spp, lad.frames) if n >= JUDGED_MIN_SPP]
                units, estimates = {}, {}
                spp_all = list(lad.spp)
                for cname, (kind, options) in CANDIDATES.items():
                    prep, err = unit_function(kind, options, ppd=ppd, luminance_scale=scale)
                    ref_p = prep(ref.image)
                    residual = 0.5 * err(prep(ref.half_a), prep(ref.half_b))
                    frames_p = {n: prep(f) for n, f in zip(lad.spp, lad.frames)}
                    units[cname] = (
                        [tk.debias(err(ref_p, frames_p[n]), residual) for n, _ in rungs],
                        residual,
                    )
                    # The doubling ladder's frame-to-frame estimate at each judged rung.
                    estimates[cname] = []
                    for n, _ in rungs:
                        i = spp_all.index(n)
                        estimates[cname].append(
                            None
                            if i == 0
                            else _frame_estimate(
                                kind,
                                err,
                                frames_p[n],
                                frames_p[spp_all[i - 1]],
                                spp_before=spp_all[i - 1],
                                pass_spp=n - spp_all[i - 1],
                            )
                        )
                # Top down, stopping one rung below JUDGED_FLOOR_JOD: JOD rises with spp, so
                # the rungs further down only lie below every target (and cost judge time).
                jods = []
                for n, f in reversed(rungs):
                    jods.insert(0, jod(f, ref.image, f"spp{n}"))
                    if jods[0] < JUDGED_FLOOR_JOD:
                        break
                rungs = rungs[len(rungs) - len(jods) :]
                for cname in units:
                    units[cname] = (units[cname][0][-len(jods) :], units[cname][1])
                    estimates[cname] = estimates[cname][-len(jods) :]
                ref_jod = (
                    jod(ref.half_a, ref.half_b, "halves") if ppd in REFERENCE_CHECK_PPDS else None
                )
                references_jod.append(
                    {
                        "scene": lad.scene,
                        "ppd": ppd,
                        "luminance": lname,
                        "halves_jod": ref_jod,
                        "residual": {c: units[c][1] for c in units},
                    }
                )
                for i, (n, _) in enumerate(rungs):
                    points.append(
                        {
                            "scene": lad.scene,
                            "ppd": ppd,
                            "luminance": lname,
                            "luminance_scale": scale,
                            "spp": n,
                            "jod": jods[i],
                            "units": {c: units[c][0][i] for c in units},
                            "estimates": {c: estimates[c][i] for c in estimates},
                        }
                    )
                log(
                    f"{lad.scene} {ppd:g} ppd {lname}: JOD {jods[0]:.2f}..{jods[-1]:.2f}"
                    + ("" if ref_jod is None else f", halves {ref_jod:.2f}")
                    + f" ({time.perf_counter() - t:.1f} s)"
                )
                cache.save()
    # The protocol of every judgement (also when all came from the cache).
    protocol = tk.JudgeProtocol(
        ppd=PPDS[0], luminance_scale=LUMINANCES["normal"], cvvdp_version=tk.cvvdp_version()
    ).as_dict()
    return {
        "points": points,
        "references": references_jod,
        "protocol": protocol | {"ppd": list(PPDS), "luminance_scale": dict(LUMINANCES)},
    }


def crossings(points, unit: str, target: float) -> list:
    """Per (scene, ppd, luminance) curve, the unit's value where the JOD first reaches
    ``target`` (log-linear interpolation between the rungs around it); curves that never
    reach it, or start above it, are left out."""
    out = []
    curves = {}
    for p in points:
        curves.setdefault((p["scene"], p["ppd"], p["luminance"]), []).append(p)
    for key, ps in curves.items():
        ps = sorted(ps, key=lambda p: p["spp"])
        for lo, hi in zip(ps, ps[1:]):
            if lo["jod"] < target <= hi["jod"]:
                u0, u1 = lo["units"][unit], hi["units"][unit]
                if u0 > 0 and u1 > 0:
                    t = (target - lo["jod"]) / (hi["jod"] - lo["jod"])
                    out.append(
                        {
                            "curve": key,
                            "value": float(10 ** ((1 - t) * math.log10(u0) + t * math.log10(u1))),
                        }
                    )
                break
    return out


def fit(points, unit: str) -> dict:
    """Least squares ``JOD = a + b log10(unit)`` over points with JOD >= FIT_MIN_JOD."""
    xs, ys = [], []
    for p in points:
        u = p["units"][unit]
        if p["jod"] >= FIT_MIN_JOD and u > 0:
            xs.append(math.log10(u))
            ys.append(p["jod"])
    x, y = np.array(xs), np.array(ys)
    if x.size < 2:
        return {"a": math.nan, "b": math.nan, "n": int(x.size), "rms_jod_residual": math.nan}
    b, a = np.polyfit(x, y, 1)
    residual = y - (a + b * x)
    return {
        "a": float(a),
        "b": float(b),
        "n": int(x.size),
        "rms_jod_residual": float(np.sqrt(np.mean(residual**2))),
    }


#: A (scene, luminance) whose reference halves score below this JOD against each other at the
#: strictest display is left out of the fits: its reference is too noisy to judge against.
REFERENCE_MIN_JOD = 9.5


def analyse(data: dict) -> dict:
    excluded = sorted(
        {
            (r["scene"], r["luminance"])
            for r in data["references"]
            if r["halves_jod"] is not None and r["halves_jod"] < REFERENCE_MIN_JOD
        }
    )
    points = [p for p in data["points"] if (p["scene"], p["luminance"]) not in excluded]
    out = {
        "candidates": {},
        "fit_min_jod": FIT_MIN_JOD,
        "targets": list(TARGET_JODS),
        "excluded": [list(e) for e in excluded],
        "reference_min_jod": REFERENCE_MIN_JOD,
    }
    for unit in CANDIDATES:
        f = fit(points, unit)
        spreads = {}
        for target in TARGET_JODS:
            values = np.array([c["value"] for c in crossings(points, unit, target)])
            if values.size < 2:
                continue
            logs = np.log10(values)
            spreads[str(target)] = {
                "curves": int(values.size),
                "fit_value": float(10 ** ((target - f["a"]) / f["b"])),
                "median": float(np.median(values)),
                "min": float(values.min()),
                "max": float(values.max()),
                "p10": float(np.percentile(values, 10)),
                "sd_log10": float(np.std(logs)),
                "max_over_min": float(values.max() / values.min()),
            }
        ratios = [
            p["estimates"][unit] / p["units"][unit]
            for p in points
            if p["units"][unit] > 0
            and p["jod"] >= FIT_MIN_JOD
            and p.get("estimates", {}).get(unit) is not None
        ]
        out["candidates"][unit] = {
            "fit": f,
            "at": spreads,
            "estimate_over_true": {
                "median": float(np.median(ratios)) if ratios else None,
                "p10": float(np.percentile(ratios, 10)) if ratios else None,
                "p90": float(np.percentile(ratios, 90)) if ratios else None,
            },
            "mean_sd_log10": float(np.mean([s["sd_log10"] for s in spreads.values()]))
            if spreads
            else math.inf,
        }
    out["chosen"] = min(out["candidates"], key=lambda u: out["candidates"][u]["mean_sd_log10"])
    out["mapping"] = _mapping(points, out["chosen"])
    # The relative unit's own table too: the denoised stop (issue 12) judges in that unit.
    out["relative_mapping"] = _mapping(points, "relative")
    return out


def _mapping(points, unit: str) -> list:
    """Per JOD on a grid, the unit's crossing values over curves: median, p10, min."""
    table = []
    for j in [round(j, 2) for j in np.arange(7.0, 9.85, 0.25)]:
        values = np.array([c["value"] for c in crossings(points, unit, j)])
        if values.size >= 3:
            table.append(
                {
                    "jod": j,
                    "curves": int(values.size),
                    "median": float(np.median(values)),
                    "p10": float(np.percentile(values, 10)),
                    "min": float(values.min()),
                }
            )
    return table


def plot(data: dict, analysis: dict, path: Path) -> None:
    plt = tk.pyplot()
    units = list(CANDIDATES)
    fig, axes = plt.subplots(
        2, math.ceil(len(units) / 2), figsize=(4.2 * math.ceil(len(units) / 2), 7.5), squeeze=False
    )
    colours = {30.0: "tab:red", 60.0: "tab:blue", 90.0: "tab:green"}
    markers = {"normal": "o", "dim": "^"}
    excluded = {tuple(e) for e in analysis["excluded"]}
    points = [p for p in data["points"] if (p["scene"], p["luminance"]) not in excluded]
    for ax, unit in zip(axes.ravel(), units):
        values = [p["units"][unit] for p in points if p["units"][unit] > 0]
        for p in points:
            u = p["units"][unit]
            if u > 0:
                ax.scatter(
                    u,
                    p["jod"],
                    s=10,
                    c=colours[p["ppd"]],
                    marker=markers[p["luminance"]],
                    alpha=0.6,
                    linewidths=0,
                )
        f = analysis["candidates"][unit]["fit"]
        xs = np.geomspace(min(values), max(values), 50)
        ax.plot(xs, f["a"] + f["b"] * np.log10(xs), "k-", lw=1)
        for t in TARGET_JODS:
            ax.axhline(t, color="0.6", lw=0.5, ls="--")
        ax.set_xscale("log")
        ax.set_ylim(6.0, 10.05)
        c = analysis["candidates"][unit]
        ax.set_title(
            f"{unit}\nRMS resid {f['rms_jod_residual']:.2f} JOD, sd log10 {c['mean_sd_log10']:.2f}",
            fontsize=9,
        )
        ax.set_xlabel("unit against the reference")
        ax.set_ylabel("ColorVideoVDP JOD")
    for ax in axes.ravel()[len(units) :]:
        ax.axis("off")
        for ppd, col in colours.items():
            ax.scatter([], [], c=col, label=f"{ppd:g} ppd")
        for name, m in markers.items():
            ax.scatter(
                [], [], c="k", marker=m, label=f"{name} ({LUMINANCES[name]:g} cd/m² per unit)"
            )
        ax.legend(loc="center")
    fig.suptitle(
        f"Candidate units against ColorVideoVDP: suite at {WIDTH_PX} px wide, "
        f"1-{LADDER_MAX_SPP} spp, line: fit over JOD >= {FIT_MIN_JOD:g}; left out (noisy "
        f"reference): {', '.join('/'.join(e) for e in sorted(excluded)) or 'none'} "
        "(python -m benchmarks.unit_study)",
        fontsize=9,
    )
    fig.tight_layout()
    tk.save_figure(fig, path, dpi=110)


def report(analysis: dict) -> str:
    """The comparison table (markdown), as in RESULTS.md."""
    lines = [
        "| unit | RMS JOD residual of the fit | unit spread at 8 JOD | at 9 JOD | at 9.5 JOD "
        "| mean sd of log10 | estimate / true (median, p10-p90) |",
        "|---|---|---|---|---|---|---|",
    ]
    for unit, c in analysis["candidates"].items():
        cells = [
            f"{c['at'][str(t)]['max_over_min']:.1f}× (sd {c['at'][str(t)]['sd_log10']:.2f}, "
            f"n {c['at'][str(t)]['curves']})"
            if str(t) in c["at"]
            else "-"
            for t in TARGET_JODS
        ]
        e = c["estimate_over_true"]
        est = "" if e["median"] is None else f"{e['median']:.2f} ({e['p10']:.2f}-{e['p90']:.2f})"
        lines.append(
            f"| {unit} | {c['fit']['rms_jod_residual']:.2f} | "
            + " | ".join(cells)
            + f" | {c['mean_sd_log10']:.3f} | {est} |"
        )
    return "\n".join(lines)


def markdown(data: dict, analysis: dict) -> str:
    """The RESULTS.md section's tables: the comparison, the reference check and the mapping."""
    out = [report(analysis), ""]
    refs = [r for r in data["references"] if r["halves_jod"] is not None]
    if refs:
        out += [
            "Reference check (JOD of one half against the other, i.e. two "
            f"{REFERENCE_SPP // 2}-spp renders; the reference itself is better):",
            "",
            "| scene | "
            + " | ".join(
                f"{r['ppd']:g} ppd {r['luminance']}" for r in refs if r["scene"] == refs[0]["scene"]
            )
            + " |",
            "|---|" + "---|" * sum(r["scene"] == refs[0]["scene"] for r in refs),
        ]
        for scene in dict.fromkeys(r["scene"] for r in refs):
            out.append(
                f"| {scene} | "
                + " | ".join(f"{r['halves_jod']:.2f}" for r in refs if r["scene"] == scene)
                + " |"
            )
        out.append("")
    chosen = analysis["chosen"]
    out += [
        f"Mapping for the chosen unit `{chosen}` (the unit's value at which each (scene, "
        "display) curve reaches the JOD; median, 10th percentile and minimum over curves):",
        "",
        "| JOD | curves | median | p10 | min |",
        "|---|---|---|---|---|",
    ]
    for row in analysis["mapping"]:
        out.append(
            f"| {row['jod']:.2f} | {row['curves']} | {row['median']:.3g} | "
            f"{row['p10']:.3g} | {row['min']:.3g} |"
        )
    return "\n".join(out)


#: Where the loop reads the JOD -> threshold table (progressive.quality).
CALIBRATION_PATH = tk.ROOT / "progressive" / "presets" / "quality.json"


#: Which crossing statistic the shipped table holds: the smallest threshold at which any
#: (scene, display) curve of the study reaches the JOD, so that every one of them has. The 10th
#: percentile left glossy_metal short of 9.0 and 9.5 JOD under the predictive schedule (see
#: RESULTS.md, "The schedule, judged").
CALIBRATION_STATISTIC = "min"


def calibration_table(data: dict, analysis: dict) -> dict:
    """The chosen unit's JOD -> threshold table for :mod:`progressive.quality`."""
    chosen = analysis["chosen"]
    kind, options = CANDIDATES[chosen]
    return {
        "unit": "relative" if kind == "relative" else "visibility",
        "candidate": chosen,
        "unit_options": {k: v for k, v in options.items()},
        "statistic": CALIBRATION_STATISTIC,
        "table": [
            {"jod": r["jod"], "threshold": r[CALIBRATION_STATISTIC], "curves": r["curves"]}
            for r in analysis["mapping"]
        ],
        # The relative unit's table, for stops that judge in it (the denoised stop); its
        # crossings spread 5-6x, so its minimum over-renders most scenes.
        "relative_table": [
            {"jod": r["jod"], "threshold": r[CALIBRATION_STATISTIC], "curves": r["curves"]}
            for r in analysis["relative_mapping"]
        ],
        "source": (
            f"python -m benchmarks.unit_study --write-calibration: {len(data['scenes'])} "
            f"suite scenes at {data['width_px']} px wide, ppd {list(PPDS)}, "
            f"{dict(LUMINANCES)} cd/m^2 per unit, ColorVideoVDP "
            f"{data['protocol'].get('cvvdp_version', '')}; the {CALIBRATION_STATISTIC} over "
            "(scene, display) curves of the threshold at which each reaches the JOD"
        ),
    }


CLI = tk.Cli(
    __name__,
    __doc__,
    scenes=tk.Scenes(),
    out=True,
    reanalyse="unit_study.json in --out",
    judge=lambda args: not (args.reanalyse or args.render_only),
)
CLI.add_argument(
    "--render-only",
    action="store_true",
    help="only the ladders and references (the slow part), no judge",
)
CLI.add_argument(
    "--write-calibration",
    action="store_true",
    help="write the chosen unit's JOD -> threshold table to "
    f"{CALIBRATION_PATH.relative_to(tk.ROOT)}",
)


def run(args) -> int:
    raw_path = args.out / "unit_study.json"
    if (saved := tk.saved_results(args, "unit_study.json")) is not None:
        data = tk.read_json(saved)["data"]
    else:
        names = args.scenes
        ladders = []
        for name in names:
            t = time.perf_counter()
            ladders.append(render_ladder(name))
            tk.log(f"{name}: {time.perf_counter() - t:.0f} s")
        if args.render_only:
            return 0
        t = time.perf_counter()
        data = measure(ladders, log=tk.log)
        data["judge_s"] = time.perf_counter() - t
        data["scenes"] = names
        data["width_px"] = WIDTH_PX
        data["reference_spp"] = REFERENCE_SPP
        data["ladder_spp"] = [n for n in ladder_spp() if n >= JUDGED_MIN_SPP]
    analysis = analyse(data)
    tk.write_json(raw_path, {"data": data, "analysis": analysis})
    plot(data, analysis, args.out / "unit_study.png")
    if args.write_calibration:
        tk.write_json(CALIBRATION_PATH, calibration_table(data, analysis))
    print(markdown(data, analysis))
    print(f"\nchosen: {analysis['chosen']}")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
