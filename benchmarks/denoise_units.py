"""Which error unit agrees with the judge on *denoised* frames? (issue 12 follow-up)

    nice -n 10 python -m benchmarks.denoise_units               # renders (cached), judges, reports
    python -m benchmarks.denoise_units --reanalyse              # the report again, from the JSON
    python -m benchmarks.denoise_units --reanalyse --write-calibration   # + the denoised table

The denoised stop judges the denoised frame in the presets' unit (``visibility``, calibrated on
raw frames by :mod:`benchmarks.unit_study`). Its benchmark (:mod:`benchmarks.denoise_stop`)
found the unit reading OIDN's error on the caustic high (the stop refused denoised frames the
judge accepts) and on ``indirect_fluorescent`` low (it accepted frames the judge rejects). No
single threshold of a unit that does both can serve both scenes. This study asks, per
candidate unit of the unit study, how far apart raw and denoised frames of the suite lie:

* per scene, a ladder of independent renders at 4, 8, ... :data:`TOP_SPP` spp (the seeds of
  ``denoise_stop``'s ladder, seed 0), the raw frame and its OIDN denoising (albedo and normal at
  the same spp), each judged by ColorVideoVDP against the scene's reference at 60 and 30 ppd
  (the preset issue's two displays, 100 cd/m^2 per unit); a ladder ends once both frames score
  >= :data:`DONE_JOD` at both displays at two rungs in a row;
* per candidate unit, each frame's true error against the reference (its residual removed in
  quadrature, as in the unit study);
* per unit, display and JOD target, the unit's value where each (scene, raw/denoised) curve
  crosses the target; the spread of those crossings, over raw curves, denoised curves and all;
* a **perfect-estimate stop** per unit: the threshold is the minimum crossing over all curves
  (in-sample, every unit alike), the plain stop spends the first rung whose raw frame is under
  it, the denoised stop the first rung where the raw or the denoised frame is (as the shipped
  denoised stop returns the lower of the two); their totals over the suite and their ratio, with
  the JOD met at those rungs. This bounds what any estimator in that unit could achieve.

``--write-calibration`` adds the **denoised table** to ``progressive/presets/quality.json``: per
JOD of the presets' table, the smallest of its threshold and the presets' unit's value at which
every denoised curve of this study (both displays) crosses that JOD. The denoised stop holds the
denoised estimate to it (:meth:`progressive.settings.Settings.denoised_margin`): OIDN's residual
error (blotches, blurred edges) weighs more with the judge than raw noise of the same size in
the unit, on ``indirect_fluorescent`` 1.3-1.7x more.

References
----------
[Rushmeier1995], [Daly1993] (the masking function), [Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from benchmarks import references
from benchmarks import toolkit as tk
from benchmarks.denoise_stop import DEFAULT_REFERENCE_SPP, REFERENCE_SPP
from benchmarks.unit_study import CALIBRATION_PATH, CANDIDATES, crossings, unit_function
from progressive import loop as controller
from progressive import mitsuba as adapter

SCENES = ("indirect_fluorescent", "caustic", "cornell_box", "textured", "glossy_metal", "dim")
PPDS = (60.0, 30.0)
LUMINANCE_SCALE = 100.0
START_SPP = 4
TOP_SPP = 8192
DONE_JOD = 9.7
TARGETS = (8.0, 9.0, 9.5)
#: The shipped denoised stop masks nothing; this candidate masks by the *test* frame (what a
#: stop without a reference could do: the denoised frame as its own masker).
EXTRA = {
    "abs-local-masked-by-frame": (
        "visibility",
        {"adaptation": "local", "masking": True, "pooling": "rms"},
    )
}
CACHE_DIR = references.CACHE_DIR / "denoise_units"


def _rungs():
    return tk.doubling(START_SPP, TOP_SPP)


def scene_frames(name: str, judges: dict, *, log) -> dict:
    """The scene's ladder: per rung the raw and denoised frame's JOD at each display and every
    unit's true error. Frames and JODs cached in :data:`CACHE_DIR`."""
    from progressive.denoise import get_denoiser

    spp_ref = REFERENCE_SPP.get(name, DEFAULT_REFERENCE_SPP)
    ref = references.reference(name, spp=spp_ref)
    jod_cache = tk.JsonCache(CACHE_DIR / f"{name}.{ref.key}.jod.json")
    units = {**CANDIDATES, **EXTRA}
    prepared = {}
    for ppd in PPDS:
        for cname, (kind, options) in units.items():
            prep, err = unit_function(kind, options, ppd=ppd, luminance_scale=LUMINANCE_SCALE)
            residual = 0.5 * err(prep(ref.half_a), prep(ref.half_b))
            prepared[(ppd, cname)] = (prep, err, prep(ref.image), residual)
    made = {}

    def render(n: int) -> dict:
        if not made:
            made.update(renderer=tk.renderer(name), den=get_denoiser("oidn"))
        s = 50_000 + n  # denoise_stop.ladder_jod's seed 0
        raw = controller.render_pass_chunked(made["renderer"], n, s).develop()
        albedo, normal = tk.render_features(made["renderer"], n, s + 7)
        return {"raw": raw, "denoised": made["den"].denoise(raw, albedo=albedo, normal=normal)}

    rows, done_in_row = [], 0
    for n in _rungs():
        frames = tk.cached_arrays(CACHE_DIR / f"{name}.{ref.key}.spp{n}.npz", lambda n=n: render(n))
        raw, denoised = frames["raw"], frames["denoised"]
        row = {"spp": n, "jod": {}, "units": {}}
        for kind_name, frame in (("raw", raw), ("oidn", denoised)):
            for ppd in PPDS:
                key = f"{kind_name}|{ppd:g}|{n}"
                if key not in jod_cache:
                    jod_cache[key] = judges[ppd].jod(frame, ref.image)
                row["jod"][f"{kind_name}|{ppd:g}"] = jod_cache[key]
                for cname in units:
                    prep, err, ref_p, residual = prepared[(ppd, cname)]
                    fp = prep(frame)
                    # The study's candidates take the reference's adaptation (and mask); the
                    # extra one the frame's own, as a stop without a reference must.
                    value = err(fp, ref_p) if cname in EXTRA else err(ref_p, fp)
                    row["units"][f"{kind_name}|{ppd:g}|{cname}"] = tk.debias(value, residual)
        jod_cache.save()
        rows.append(row)
        log(f"{name} {n} spp: " + " ".join(f"{k} {v:.2f}" for k, v in row["jod"].items()))
        done = all(v >= DONE_JOD for v in row["jod"].values())
        done_in_row = done_in_row + 1 if done else 0
        if done_in_row >= 2:
            break
    return {"scene": name, "reference_spp": ref.spp, "reference_key": ref.key, "rungs": rows}


def _points(data: dict, ppd: float, cname: str, kinds=("raw", "oidn")) -> list:
    """Rows as :func:`benchmarks.unit_study.crossings` points, one curve per (scene, kind)."""
    out = []
    for sc in data["scenes"]:
        for kind in kinds:
            for r in sc["rungs"]:
                out.append(
                    {
                        "scene": f"{sc['scene']}+{kind}",
                        "ppd": ppd,
                        "luminance": "normal",
                        "spp": r["spp"],
                        "jod": r["jod"][f"{kind}|{ppd:g}"],
                        "units": {cname: r["units"][f"{kind}|{ppd:g}|{cname}"]},
                    }
                )
    return out


def _spread(values) -> float | None:
    return max(values) / min(values) if len(values) >= 2 and min(values) > 0 else None


def perfect_stop(data: dict, ppd: float, cname: str, target: float) -> dict:
    """The stops a perfect estimate in ``cname`` would make (module docstring)."""
    cross = crossings(_points(data, ppd, cname), cname, target)
    if not cross:
        return {}
    threshold = min(c["value"] for c in cross)
    plain, denoised, met_plain, met_den, per_scene = 0, 0, 0, 0, {}
    for sc in data["scenes"]:

        def first(kinds):
            for r in sc["rungs"]:
                for kind in kinds:
                    if r["units"][f"{kind}|{ppd:g}|{cname}"] <= threshold:
                        return r["spp"], r["jod"][f"{kind}|{ppd:g}"], kind
            last = sc["rungs"][-1]
            return TOP_SPP, last["jod"][f"raw|{ppd:g}"], "cap"

        p, d = first(("raw",)), first(("oidn", "raw"))
        plain += p[0]
        denoised += d[0]
        met_plain += p[1] >= target
        met_den += d[1] >= target
        per_scene[sc["scene"]] = {"plain": p, "denoised": d}
    n = len(data["scenes"])
    return {
        "threshold": threshold,
        "plain_spp": plain,
        "denoised_spp": denoised,
        "ratio": plain / denoised,
        "met_plain": met_plain / n,
        "met_denoised": met_den / n,
        "per_scene": per_scene,
    }


def analyse(data: dict) -> dict:
    out = {}
    for ppd in PPDS:
        for cname in (*CANDIDATES, *EXTRA):
            res = {}
            for target in TARGETS:
                row = {}
                for label, kinds in (
                    ("raw", ("raw",)),
                    ("oidn", ("oidn",)),
                    ("all", ("raw", "oidn")),
                ):
                    cross = crossings(_points(data, ppd, cname, kinds), cname, target)
                    row[label] = {c["curve"][0]: c["value"] for c in cross}
                    row[f"{label}_spread"] = _spread(list(row[label].values()))
                row["perfect_stop"] = perfect_stop(data, ppd, cname, target)
                res[f"{target:g}"] = row
            out[f"{ppd:g}|{cname}"] = res
    return out


def markdown(data: dict, analysis: dict) -> str:
    lines = [
        "| ppd | unit | JOD | crossings spread: raw / denoised / all | denoised-over-raw "
        "crossing per scene | perfect-estimate stop: total spp plain / denoised (ratio), "
        "met plain / denoised |",
        "|---|---|---|---|---|---|",
    ]
    for key, res in analysis.items():
        ppd, cname = key.split("|")
        for target, row in res.items():
            ratio = []
            for sc in data["scenes"]:
                r, o = row["raw"].get(f"{sc['scene']}+raw"), row["oidn"].get(f"{sc['scene']}+oidn")
                if r and o:
                    ratio.append(f"{sc['scene']} {o / r:.2f}")
            fmt = lambda v: "–" if v is None else f"{v:.1f}×"
            ps = row["perfect_stop"]
            stop = (
                "–"
                if not ps
                else f"{ps['plain_spp']} / {ps['denoised_spp']} "
                f"({ps['ratio']:.2f}×), {ps['met_plain']:.0%} / {ps['met_denoised']:.0%}"
            )
            lines.append(
                f"| {ppd} | {cname} | {target} | {fmt(row['raw_spread'])} / "
                f"{fmt(row['oidn_spread'])} / {fmt(row['all_spread'])} | "
                f"{', '.join(ratio) or '–'} | {stop} |"
            )
    return "\n".join(lines)


def denoised_table(data: dict, raw_table) -> list:
    """The denoised stop's JOD -> threshold rows (module docstring): per row of the presets'
    ``raw_table``, the smaller of its threshold and every denoised crossing of the presets' unit
    at both displays. Below the lowest JOD that some denoised curve crosses (every denoised
    frame of the study was better already at its first rung) the margin over the raw table of
    the nearest row that has one carries down: no crossing there says nothing, not "no margin".
    Non-increasing in JOD."""
    raw = sorted(raw_table, key=lambda r: r["jod"])
    margins, counts = [], []
    for r in raw:
        cross = [
            c["value"]
            for ppd in PPDS
            for c in crossings(
                _points(data, ppd, CALIBRATED_UNIT, ("oidn",)), CALIBRATED_UNIT, r["jod"]
            )
        ]
        margins.append(max(1.0, r["threshold"] / min(cross)) if cross else None)
        counts.append(len(cross))
    first = next((i for i, m in enumerate(margins) if m is not None), None)
    rows, previous = [], math.inf
    for i, r in enumerate(raw):
        m = (
            margins[i]
            if margins[i] is not None
            else (1.0 if first is None or i > first else margins[first])
        )
        threshold = min(r["threshold"] / m, previous)
        previous = threshold
        rows.append({"jod": r["jod"], "threshold": threshold, "curves": counts[i]})
    return rows


#: The candidate of the unit study that the presets' unit is (``quality.json``'s ``candidate``).
CALIBRATED_UNIT = "abs-local"


def write_calibration(data: dict, path: Path) -> dict:
    """Add :func:`denoised_table` to the calibration file at ``path`` (atomically)."""
    cal = tk.read_json(path)
    if cal.get("candidate") != CALIBRATED_UNIT:
        raise ValueError(
            f"{path} calibrates {cal.get('candidate')!r}, not {CALIBRATED_UNIT!r}: "
            "rerun the unit study first"
        )
    cal["denoised_table"] = denoised_table(data, cal["table"])
    cal["denoised_source"] = (
        "python -m benchmarks.denoise_units --write-calibration: the smaller of the table's "
        f"threshold and the denoised (OIDN, albedo and normal) frames' crossings of "
        f"{', '.join(s['scene'] for s in data['scenes'])} at "
        f"the suite's size (128 px wide; the Cornell box 96), ppd {list(PPDS)}, {LUMINANCE_SCALE:g} cd/m^2 per "
        f"unit, one seed, ColorVideoVDP {data['judge_protocol'].get('cvvdp_version', '')}"
    )
    tk.write_json(path, cal)
    return cal


CLI = tk.Cli(
    __name__,
    __doc__,
    out=True,
    reanalyse="denoise_units.json in --out",
    judge=True,
    scenes=tk.Scenes(default=SCENES),
)
CLI.add_argument(
    "--write-calibration",
    action="store_true",
    help="add the denoised table to progressive/presets/quality.json",
)


def _main(args) -> int:
    if (saved := tk.saved_results(args, "denoise_units.json")) is not None:
        data = tk.read_json(saved)["data"]
    else:
        adapter.select_variant("auto")
        judges = {ppd: tk.judge(ppd=ppd, luminance_scale=LUMINANCE_SCALE) for ppd in PPDS}
        t0 = time.perf_counter()
        data = {
            "scenes": [scene_frames(n, judges, log=tk.log) for n in args.scenes],
            "ppd": list(PPDS),
            "luminance_scale": LUMINANCE_SCALE,
            "judge_protocol": judges[PPDS[0]].protocol.as_dict(),
        }
        data["seconds"] = time.perf_counter() - t0
    analysis = analyse(data)
    tk.write_json(args.out / "denoise_units.json", {"data": data, "analysis": analysis})
    print(markdown(data, analysis))
    if args.write_calibration:
        for r in write_calibration(data, CALIBRATION_PATH)["denoised_table"]:
            print(
                f"denoised table: {r['jod']:g} JOD -> {r['threshold']:.3g} ({r['curves']} curves)"
            )
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    raise SystemExit(main())
