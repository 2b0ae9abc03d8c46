"""What the judged JOD-stop benchmark says: its peers, its goals, its tables and its figures.

The analysis of :mod:`benchmarks.jod_bench`'s data (``python -m benchmarks.jod_bench
--reanalyse`` redoes it from the JSON). Per group (suite, held-out), display and preset, over
the scenes whose reference is certified at that display:

* **peers** from the uniform ladders: the *JOD oracle* (per scene, the spp at which the median
  ladder over its seeds first reaches the target, linear in log2 spp: ``tk.crossing_spp``), the
  *fixed spp* (the smallest single spp meeting the target on every scene: the largest oracle),
  the same two on the denoised ladder, and the *Cycles-style relative stop* (first rung from the
  preset's ``min_spp`` on whose relative change is at or below tau, its last rung within the
  preset's ``max_spp`` otherwise) at the largest tau that meets the target in every suite
  ladder run of the scenes whose oracle exists (tuned on the suite, used as is held out);
* **the goals of issue 20** per stop under test: >= 95% of runs meet their JOD; total spp
  <= 1.25x the oracle's; >= 60% fewer than the fixed spp (said to be out of reach where even
  the oracle saves less: the scenes then do not differ enough); per scene (oracle above the
  preset's ``min_spp``) spp / oracle geometric mean <= 1.5x and worst <= 2x; the estimated JOD
  at the stop against the judged one, |difference| median <= 0.1 and 90th percentile <= 0.25;
  with the denoiser >= 95% met with >= 2x fewer samples than the same stop without.

Every goal is read with ColorVideoVDP (the judge); FovVideoVDP's share met and JODs stand beside
it (a stop tuned to one model's quirks shows as a gap).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from benchmarks import toolkit as tk

GOAL_MET, GOAL_ORACLE, GOAL_SAVED = 0.95, 1.25, 0.60
GOAL_SCENE_GEOMEAN, GOAL_SCENE_WORST = 1.5, 2.0
GOAL_EST_MEDIAN, GOAL_EST_P90 = 0.1, 0.25
GOAL_DENOISED_FEWER = 2.0
GROUPS = ("suite", "held-out")


# --- the ladders' peers -----------------------------------------------------------------------


def median_curve(ladder: dict, ppd, *, judge: str = "cvvdp", kind: str = "jod") -> list:
    """(spp, median JOD over the ladder's seeds) at the rungs every seed reached."""
    seeds = [r for r in ladder["seeds"].values() if r and r[0].get(kind)]
    if not seeds:
        return []
    depth = min(len(r) for r in seeds)
    return [
        (seeds[0][i]["spp"], float(np.median([r[i][kind][judge][str(ppd)] for r in seeds])))
        for i in range(depth)
    ]


def oracle_spp(ladder: dict, ppd, target: float, **kw) -> float | None:
    return tk.crossing_spp(median_curve(ladder, ppd, **kw), target)


def cycles_stop(rungs: list, tau: float, *, min_spp: int, max_spp: int) -> dict:
    """The rung where the relative-change stop at ``tau`` stops (its last one within
    ``max_spp`` when the change never gets there)."""
    allowed = [r for r in rungs if r["spp"] <= max_spp] or rungs[:1]
    for r in allowed:
        if r["relative_change"] is not None and r["spp"] >= min_spp and r["relative_change"] <= tau:
            return r
    return allowed[-1]


def tune_cycles(data: dict, names: list, ppd, preset: str) -> float | None:
    """The largest tau whose stops meet the target in every ladder run of ``names``."""
    target, own = data["targets"][preset], data["presets"][preset]
    runs = [r for s in names for r in data["ladders"][s]["seeds"].values()]
    candidates = sorted(
        {x["relative_change"] for r in runs for x in r if x["relative_change"] is not None},
        reverse=True,
    )
    for tau in candidates:
        stops = [cycles_stop(r, tau, min_spp=own["min_spp"], max_spp=own["max_spp"]) for r in runs]
        if all(s["jod"]["cvvdp"][str(ppd)] >= target for s in stops):
            return float(tau)
    return None


# --- the analysis -----------------------------------------------------------------------------


def _judged(data: dict) -> bool:
    return bool(data["judges"]["available"])


def scenes_of(data: dict, group: str, ppd) -> tuple[list, list]:
    """(certified, uncertified) scene names of ``group`` at ``ppd``."""
    names = [s["name"] for s in data["scenes"] if s["group"] == group]
    if not _judged(data):
        return names, []
    ok = [s for s in names if data["references"][s]["certified"][str(ppd)]]
    return ok, [s for s in names if s not in ok]


def _geomean(xs):
    return float(math.exp(np.mean(np.log(xs)))) if xs else None


def row_stats(runs, names, oracle, target, min_spp, judged, *, judge: str = "cvvdp") -> dict:
    """The columns of one method's row: runs are dicts with ``scene``, ``spp`` and ``jod``
    (judge name -> JOD; ``judge`` is the one the row is read by)."""
    mean_spp = {
        s: float(np.mean([r["spp"] for r in runs if r["scene"] == s]))
        for s in names
        if any(r["scene"] == s for r in runs)
    }
    out = {"runs": len(runs), "total_spp": float(sum(mean_spp.values())), "spp": mean_spp}
    if not judged or not runs:
        return out
    jods = [r["jod"][judge] for r in runs]
    out.update(
        met=float(np.mean([q >= target for q in jods])),
        jod_min=float(min(jods)),
        jod_median=float(np.median(jods)),
    )
    fv = [r["jod"].get("fvvdp") for r in runs if r["jod"].get("fvvdp") is not None]
    if fv:
        out.update(
            met_fvvdp=float(np.mean([q >= target for q in fv])),
            jod_median_fvvdp=float(np.median(fv)),
        )
    reached = [s for s in mean_spp if oracle.get(s) is not None]
    if reached:
        oracle_total = sum(oracle[s] for s in reached)
        out["oracle_ratio"] = sum(mean_spp[s] for s in reached) / oracle_total
        baseline = max(oracle[s] for s in reached)
        out["saved"] = 1 - sum(mean_spp[s] for s in reached) / (baseline * len(reached))
        ratios = {s: mean_spp[s] / oracle[s] for s in reached if oracle[s] > min_spp}
        if ratios:
            worst = max(ratios, key=ratios.get)
            out.update(
                scene_geomean=_geomean(list(ratios.values())),
                scene_worst=ratios[worst],
                scene_worst_name=worst,
                scene_ratios=ratios,
            )
    return out


def estimated_jod(run: dict) -> float | None:
    """The run's estimated JOD at the stop (None where its unit estimates no JOD)."""
    if run.get("estimated_jod") is not None:
        return run["estimated_jod"]
    return run.get("estimate") if run.get("unit") == "jod" else None


def estimate_errors(runs, *, judge: str = "cvvdp") -> dict:
    """Estimated minus judged JOD at the stop over the runs that estimate a JOD (``judge`` names
    the judgement in each run's ``jod``): the median, and the median and 90th percentile of its
    size; empty where no run estimates one."""
    errs = [
        estimated_jod(r) - r["jod"][judge]
        for r in runs
        if estimated_jod(r) is not None and r.get("jod")
    ]
    if not errs:
        return {}
    a = np.abs(errs)
    return {
        "est_n": len(errs),
        "est_bias": float(np.median(errs)),
        "est_abs_median": float(np.median(a)),
        "est_abs_p90": float(np.percentile(a, 90)),
    }


def analyse(data: dict) -> dict:
    """Rows per (group, ppd, preset, method) and the goals per stop under test."""
    judged = _judged(data)
    rows, goals, excluded, cycles = [], [], [], {}
    arms = [a for a in data["arms"] if not data["arms"][a]["unavailable"]]
    for ppd in data["scale"]["ppds"]:
        suite_ok, _ = scenes_of(data, "suite", ppd)
        for preset in data["targets"]:
            tuned = (
                [
                    s
                    for s in suite_ok
                    if oracle_spp(data["ladders"][s], ppd, data["targets"][preset])
                ]
                if judged
                else []
            )
            cycles[f"{ppd:g} {preset}"] = tune_cycles(data, tuned, ppd, preset) if tuned else None
    for group in GROUPS:
        for ppd in data["scale"]["ppds"]:
            names, uncertified = scenes_of(data, group, ppd)
            names = [
                s for s in names if any(r["scene"] == s and r["ppd"] == ppd for r in data["runs"])
            ] or names
            if not names:
                continue
            excluded += [
                {
                    "group": group,
                    "ppd": ppd,
                    "scene": s,
                    "half_jod": data["references"][s]["half_jod"]["cvvdp"][str(ppd)],
                }
                for s in uncertified
            ]
            for preset, target in data["targets"].items():
                own = data["presets"][preset]
                base = {
                    "group": group,
                    "ppd": ppd,
                    "preset": preset,
                    "target": target,
                    "scenes": len(names),
                }
                oracle, d_oracle = {}, {}
                if judged:
                    oracle = {s: oracle_spp(data["ladders"][s], ppd, target) for s in names}
                    d_oracle = {
                        s: oracle_spp(data["ladders"][s], ppd, target, kind="denoised_jod")
                        for s in names
                    }
                rows += _peer_rows(data, base, names, oracle, d_oracle, cycles, judged)
                by_arm = {}
                for arm in arms:
                    runs = [
                        r
                        for r in data["runs"]
                        if r["arm"] == arm
                        and r["ppd"] == ppd
                        and r["preset"] == preset
                        and r["scene"] in names
                    ]
                    if not runs:
                        continue
                    ref_oracle = d_oracle if "oidn" in arm else oracle
                    row = {
                        **base,
                        "method": arm,
                        "kind": "stop",
                        "max_spp_stops": sum(r["stop_reason"] == "max_spp" for r in runs),
                        **row_stats(runs, names, ref_oracle, target, own["min_spp"], judged),
                        **estimate_errors(runs),
                    }
                    rows.append(row)
                    by_arm[arm] = row
                goals += [
                    _goals(base, arm, row, by_arm, rows, oracle)
                    for arm, row in by_arm.items()
                    if judged
                ]
    return {"rows": rows, "goals": goals, "excluded": excluded, "cycles_tau": cycles}


def _peer_rows(data, base, names, oracle, d_oracle, cycles, judged) -> list:
    if not judged:
        return []
    out = []
    preset, ppd, target = base["preset"], base["ppd"], base["target"]
    own = data["presets"][preset]
    for _kind, orc, label in (("jod", oracle, ""), ("denoised_jod", d_oracle, "+oidn")):
        reached = [s for s in names if orc.get(s) is not None]
        unreached = [s for s in names if orc.get(s) is None]
        if not reached:
            continue
        baseline = max(orc[s] for s in reached)
        total = sum(orc[s] for s in reached)
        common = {**base, "kind": "peer", "reached": len(reached), "unreached": unreached}
        out.append(
            {
                **common,
                "method": f"oracle{label}",
                "total_spp": total,
                "spp": {s: orc[s] for s in reached},
                "oracle_ratio": 1.0,
                "saved": 1 - total / (baseline * len(reached)),
            }
        )
        out.append(
            {
                **common,
                "method": f"fixed{label}",
                "total_spp": baseline * len(reached),
                "fixed_spp": baseline,
                "spp": {s: baseline for s in reached},
                "oracle_ratio": baseline * len(reached) / total,
                "saved": 0.0,
            }
        )
    tau = cycles.get(f"{ppd:g} {preset}")
    if tau is not None:
        runs = []
        for s in names:
            for rungs in data["ladders"][s]["seeds"].values():
                stop = cycles_stop(rungs, tau, min_spp=own["min_spp"], max_spp=own["max_spp"])
                runs.append(
                    {
                        "scene": s,
                        "spp": stop["spp"],
                        "jod": {j: stop["jod"][j][str(ppd)] for j in stop["jod"]},
                    }
                )
        out.append(
            {
                **base,
                "kind": "peer",
                "method": "cycles",
                "tau": tau,
                **row_stats(runs, names, oracle, target, own["min_spp"], True),
            }
        )
    return out


def _goals(base, arm, row, by_arm, rows, oracle) -> dict:
    """The issue's goals for one stop under test, with the ratios to every peer."""
    peers = {
        r["method"]: r
        for r in rows
        if r["kind"] == "peer" and all(r[k] == base[k] for k in ("group", "ppd", "preset"))
    }
    denoised = "oidn" in arm
    orc = peers.get("oracle+oidn" if denoised else "oracle")
    g = {
        **base,
        "arm": arm,
        "met": row.get("met"),
        "met_fvvdp": row.get("met_fvvdp"),
        "oracle_ratio": row.get("oracle_ratio"),
        "saved": row.get("saved"),
        "oracle_saved": orc["saved"] if orc else None,
        "scene_geomean": row.get("scene_geomean"),
        "scene_worst": row.get("scene_worst"),
        "scene_worst_name": row.get("scene_worst_name"),
        "est_abs_median": row.get("est_abs_median"),
        "est_abs_p90": row.get("est_abs_p90"),
        "est_bias": row.get("est_bias"),
        "unreached": orc["unreached"] if orc else [],
    }
    # "Ahead of every peer": the stop's samples over each peer's, on the same scenes.
    g["vs"] = {}
    for name, peer in [*peers.items(), *((a, r) for a, r in by_arm.items() if a != arm)]:
        common = [s for s in row["spp"] if s in peer.get("spp", {})]
        if common and name not in ("oracle", "oracle+oidn"):
            g["vs"][name] = sum(row["spp"][s] for s in common) / sum(peer["spp"][s] for s in common)
    if denoised and arm.replace("+oidn", "") in by_arm:
        plain = by_arm[arm.replace("+oidn", "")]
        common = [s for s in row["spp"] if s in plain["spp"]]
        g["fewer_than_plain"] = sum(plain["spp"][s] for s in common) / sum(
            row["spp"][s] for s in common
        )
    return g


# --- the report -------------------------------------------------------------------------------


def _mark(value, ok, spec="{:.2f}"):
    return "–" if value is None else f"{spec.format(value)} {'✓' if ok(value) else '✗'}"


def _pct(x):
    return tk.fmt(x, "{:.0%}")


def markdown(data: dict) -> str:
    out = analyse(data)
    sc = data["scale"]
    widths = ", ".join(f"{s} {w}" for s, w in sc["widths"].items())
    lines = [
        f"Scale **{sc['name']}**: {len(data['scenes'])} scenes, {sc['width']} px wide"
        f"{f' ({widths} px)' if widths else ''}; ppd {', '.join(f'{p:g}' for p in sc['ppds'])}; "
        f"seeds {list(sc['seeds'])}, ladder seeds {list(sc['ladder_seeds'])}; runs capped at "
        f"{sc['run_max_spp']} spp; {data['variant']}, Mitsuba {data['mitsuba']}, package "
        f"source {data['code']}; {data['seconds'] / 60:.1f} min"
        f"{'' if data.get('complete') else ' so far (PARTIAL: the run is not finished)'}.",
        "",
    ]
    lines += [
        'Stops under test (settings over each preset, with `viewing = "display"` and the '
        "run's ppd):",
        "",
    ]
    for name, arm in data["arms"].items():
        state = f"**not available**: {arm['unavailable']}" if arm["unavailable"] else "run"
        lines.append(f"- `{name}` {arm['overrides']}: {arm['about']} — {state}")
    if not _judged(data):
        lines += ["", f"**Judge columns left out**: {data['judges']['missing'] or 'not asked'}"]
        lines += _spp_only(data)
        return "\n".join(lines) + "\n"
    lines += _references(data)
    lines += _goal_tables(data, out)
    lines += _method_tables(data, out)
    lines += _pass_table(data)
    lines += _per_scene(data, out)
    return "\n".join(lines) + "\n"


def _spp_only(data) -> list:
    lines = [
        "",
        "| stop | ppd | preset | scene | spp per seed | stop |",
        "|---|---|---|---|---|---|",
    ]
    for r in data["runs"]:
        lines.append(
            f"| {r['arm']} | {r['ppd']:g} | {r['preset']} | {r['scene']} | {r['spp']} | "
            f"{r['stop_reason']} |"
        )
    return lines


def _references(data) -> list:
    lines = [
        "",
        "### References",
        "",
        "Half against half (each half a second, independent "
        "reference of the other): certified when ColorVideoVDP scores it ≥ 9.9 at the "
        "display; FovVideoVDP beside it.",
        "",
        "| scene | group | size | spp | ColorVideoVDP @ ppd | FovVideoVDP @ ppd |",
        "|---|---|---|---|---|---|",
    ]
    for s in data["scenes"]:
        r = data["references"][s["name"]]
        cv = ", ".join(
            f"{q:.3f} {'✓' if q >= 9.9 else '✗'} @ {float(p):g}"
            for p, q in r["half_jod"]["cvvdp"].items()
        )
        fv = ", ".join(f"{q:.3f} @ {float(p):g}" for p, q in r["half_jod"]["fvvdp"].items())
        lines.append(
            f"| {s['name']} | {s['group']} | {s['size'][0]}×{s['size'][1]} | {r['spp']} "
            f"| {cv} | {fv} |"
        )
    return lines


def _goal_tables(data, out) -> list:
    lines = [
        "",
        "### Goals (issue 20), per stop, group, display and preset",
        "",
        "*met*: runs at or above the target JOD (ColorVideoVDP; FovVideoVDP in brackets); "
        "*÷ oracle*: total spp over the JOD oracle's; *saved*: against the fixed spp "
        "(the oracle's own saving in brackets: below 60% the scenes do not differ enough "
        "for the goal to mean anything); *per scene*: spp ÷ oracle, geometric mean / worst, "
        "scenes whose oracle is above the preset's min_spp; *\\|est − judged\\|*: median / "
        "p90 at the stop; *÷ peer*: the stop's spp over each peer's on the same scenes "
        "(< 1: fewer samples than the peer).",
        "",
        "| stop | group | ppd | preset | met | ÷ oracle | saved (oracle's) | per scene "
        "geomean / worst | \\|est − judged\\| | ÷ peer | oidn: fewer than plain |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g in out["goals"]:
        met = _mark(g["met"], lambda x: x >= GOAL_MET, "{:.0%}")
        if g.get("met_fvvdp") is not None:
            met += f" ({g['met_fvvdp']:.0%})"
        saved = "–"
        if g["saved"] is not None:
            meaningful = g["oracle_saved"] is not None and g["oracle_saved"] >= GOAL_SAVED
            saved = (
                _mark(g["saved"], lambda x: x >= GOAL_SAVED, "{:.0%}")
                if meaningful
                else f"{g['saved']:.0%} (n/a)"
            )
            saved += f" ({_pct(g['oracle_saved'])})"
        scene = (
            f"{_mark(g['scene_geomean'], lambda x: x <= GOAL_SCENE_GEOMEAN)} / "
            f"{_mark(g['scene_worst'], lambda x: x <= GOAL_SCENE_WORST)}"
            + (f" ({g['scene_worst_name']})" if g.get("scene_worst_name") else "")
        )
        est = "–"
        if g["est_abs_median"] is not None:
            est = (
                f"{_mark(g['est_abs_median'], lambda x: x <= GOAL_EST_MEDIAN)} / "
                f"{_mark(g['est_abs_p90'], lambda x: x <= GOAL_EST_P90)}"
                f" (bias {g['est_bias']:+.2f})"
            )
        vs = ", ".join(f"{k} {v:.2f}" for k, v in g["vs"].items()) or "–"
        fewer = "–"
        if "fewer_than_plain" in g:
            fewer = (
                f"{g['fewer_than_plain']:.2f}× "
                f"{'✓' if g['fewer_than_plain'] >= GOAL_DENOISED_FEWER and (g['met'] or 0) >= GOAL_MET else '✗'}"
            )
        ratio = _mark(g["oracle_ratio"], lambda x: x <= GOAL_ORACLE)
        if g["unreached"]:
            ratio += f"† ({', '.join(g['unreached'])})"
        lines.append(
            f"| {g['arm']} | {g['group']} | {g['ppd']:g} | {g['preset']} | {met} | "
            f"{ratio} | {saved} | {scene} | {est} | {vs} | {fewer} |"
        )
    if out["excluded"]:
        lines += [
            "",
            "Left out of the goals (reference not certified at that display, half vs "
            "half JOD): "
            + "; ".join(
                f"{e['scene']} @ {e['ppd']:g} ({e['half_jod']:.3f})" for e in out["excluded"]
            )
            + ".",
        ]
    lines += [
        "",
        "†: the ladder did not reach the target on these scenes: the oracle, the "
        "ratios and the saving are over the others.",
    ]
    taus = ", ".join(f"{k} {tk.fmt(v, '{:.4g}')}" for k, v in out["cycles_tau"].items())
    lines += [
        "",
        f"Cycles-style peer's threshold (tuned on the suite, per display and preset): {taus}.",
    ]
    return lines


def _method_tables(data, out) -> list:
    lines = [
        "",
        "### Every method, side by side",
        "",
        "| group | ppd | preset | method | runs | met (Fov) | JOD min / median | spp | "
        "÷ oracle | saved | per scene geomean / worst | max-spp stops |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in out["rows"]:
        met = (
            "–"
            if r.get("met") is None
            else (
                f"{r['met']:.0%}"
                + (f" ({r['met_fvvdp']:.0%})" if r.get("met_fvvdp") is not None else "")
            )
        )
        name = r["method"] + (f" (τ {r['tau']:.3g})" if "tau" in r else "")
        name += f" ({r['fixed_spp']:.0f} spp)" if "fixed_spp" in r else ""
        lines.append(
            f"| {r['group']} | {r['ppd']:g} | {r['preset']} | {name} | {r.get('runs', '–')} | "
            f"{met} | {tk.fmt(r.get('jod_min'))} / {tk.fmt(r.get('jod_median'))} | "
            f"{r['total_spp']:.0f} | {tk.fmt(r.get('oracle_ratio'))} | {_pct(r.get('saved'))} | "
            f"{tk.fmt(r.get('scene_geomean'))} / {tk.fmt(r.get('scene_worst'))} | "
            f"{r.get('max_spp_stops', '–')} |"
        )
    return lines


def _per_scene(data, out) -> list:
    lines = [
        "",
        "### Per scene",
        "",
        "| stop | group | ppd | preset | scene | oracle spp | "
        "spp per seed | JOD per seed (Fov) | estimate per seed | stop |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for arm in data["arms"]:
        for r0 in sorted(
            {
                (r["group"], r["ppd"], r["preset"], r["scene"])
                for r in data["runs"]
                if r["arm"] == arm
            },
            key=lambda k: (GROUPS.index(k[0]), -k[1], k[2]),
        ):
            group, ppd, preset, scene = r0
            runs = [
                r
                for r in data["runs"]
                if r["arm"] == arm and (r["group"], r["ppd"], r["preset"], r["scene"]) == r0
            ]
            kind = "denoised_jod" if "oidn" in arm else "jod"
            orc = oracle_spp(data["ladders"][scene], ppd, data["targets"][preset], kind=kind)
            lines.append(
                f"| {arm} | {group} | {ppd:g} | {preset} | {scene} | {tk.fmt(orc, '{:.0f}')} | "
                f"{', '.join(str(r['spp']) for r in runs)} | "
                + ", ".join(f"{r['jod']['cvvdp']:.2f} ({r['jod']['fvvdp']:.2f})" for r in runs)
                + f" | {', '.join(tk.fmt(r['estimate']) for r in runs)} | "
                f"{', '.join(sorted({r['stop_reason'] for r in runs}))} |"
            )
    return lines


#: JOD bands of the estimate along the run (by the ladder's judged JOD at the pass's spp).
PASS_BANDS = ((0.0, 7.0), (7.0, 8.0), (8.0, 9.0), (9.0, 9.5), (9.5, 10.0))


def ladder_jod_at(ladder: dict, ppd, spp: float) -> float | None:
    """The median ladder's judged JOD at ``spp``, linear in log2 spp (None off the ladder)."""
    curve = median_curve(ladder, ppd)
    if not curve or not curve[0][0] <= spp <= curve[-1][0]:
        return None
    return float(np.interp(math.log2(spp), [math.log2(n) for n, _ in curve], [j for _, j in curve]))


def pass_bias(data: dict) -> list:
    """Every pass's estimated JOD (stops in the jod unit) against the ladder's judged JOD at
    the same spp, per band of the latter: where along a run the estimate goes wrong. (The
    ladder has seeds of its own: its JOD at an spp is the scene's, not the run's frame's, so
    this adds the seed-to-seed spread, a few hundredths of a JOD.)"""
    out = []
    for arm in data["arms"]:
        diffs = []
        for r in data["runs"]:
            if r["arm"] != arm or r.get("unit") != "jod" or not _judged(data):
                continue
            for n, e in r["passes"]:
                truth = (
                    None if e is None else ladder_jod_at(data["ladders"][r["scene"]], r["ppd"], n)
                )
                if truth is not None:
                    diffs.append((truth, e - truth, r["scene"]))
        for lo, hi in PASS_BANDS:
            band = [(d, s) for j, d, s in diffs if lo <= j < hi]
            if band:
                worst = max(band)
                out.append(
                    {
                        "arm": arm,
                        "band": [lo, hi],
                        "passes": len(band),
                        "median": float(np.median([d for d, _ in band])),
                        "p90": float(np.percentile([d for d, _ in band], 90)),
                        "max": worst[0],
                        "max_scene": worst[1],
                    }
                )
    return out


def _pass_table(data) -> list:
    rows = pass_bias(data)
    if not rows:
        return []
    lines = [
        "",
        "### The estimate along the run",
        "",
        "Every pass's estimated JOD minus the ladder's judged JOD at the same spp "
        "(median over the ladder's seeds; > 0: optimistic), by the latter's band. A pass "
        "whose estimate is far above the truth but below the target does not stop the "
        "run; it feeds the schedule's prediction.",
        "",
        "| stop | judged JOD band | passes | median | p90 | max (scene) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['arm']} | {r['band'][0]:g}–{r['band'][1]:g} | {r['passes']} | "
            f"{r['median']:+.2f} | {r['p90']:+.2f} | {r['max']:+.2f} ({r['max_scene']}) |"
        )
    return lines


def write(data: dict, folder: Path, name: str) -> str:
    """The JSON (with the analysis) and the markdown, each written atomically."""
    text = markdown(data)
    tk.write_json(Path(folder) / name, {**data, "analysis": analyse(data)})
    tk.write_text(Path(folder) / name.replace(".json", ".md"), text)
    return text


def figures(data: dict, folder: Path) -> list[Path]:
    """The estimated JOD at the stop against the judged one, per run (stops in the jod unit)."""
    runs = [
        {**r, "estimate": estimated_jod(r)}
        for r in data["runs"]
        if r.get("jod") and estimated_jod(r) is not None
    ]
    if not runs:
        return []
    plt = tk.pyplot()
    ppds = data["scale"]["ppds"]
    fig, axes = plt.subplots(1, len(ppds), figsize=(5.2 * len(ppds), 5), squeeze=False)
    for ax, ppd in zip(axes[0], ppds):
        for k, preset in enumerate(data["targets"]):
            for group, marker in (("suite", "o"), ("held-out", "^")):
                for arm in sorted({r["arm"] for r in runs}):
                    mine = [
                        r
                        for r in runs
                        if r["ppd"] == ppd
                        and r["preset"] == preset
                        and r["group"] == group
                        and r["arm"] == arm
                    ]
                    if mine:
                        # Hollow markers: the denoised stops.
                        ax.plot(
                            [r["jod"]["cvvdp"] for r in mine],
                            [r["estimate"] for r in mine],
                            marker,
                            ms=4,
                            color=f"C{k}",
                            alpha=0.8,
                            mfc="none" if "oidn" in arm else f"C{k}",
                            label=f"{arm} {preset} ({group})",
                        )
        lo = min(min(r["jod"]["cvvdp"] for r in runs), min(r["estimate"] for r in runs)) - 0.1
        xs = np.array([lo, 10.0])
        ax.plot(xs, xs, "k-", lw=0.8)
        ax.fill_between(xs, xs - 0.25, xs + 0.25, color="0.85", label="± 0.25 JOD")
        ax.fill_between(xs, xs - 0.1, xs + 0.1, color="0.7", label="± 0.1 JOD")
        ax.set_xlim(lo, 10.0)
        ax.set_ylim(lo, 10.0)
        ax.set_xlabel("judged JOD at the stop (ColorVideoVDP against the reference)")
        ax.set_ylabel("estimated JOD at the stop (no reference)")
        ax.set_title(f"{ppd:g} pixels per degree", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return [
        tk.save_figure(fig, Path(folder) / f"jod_bench_estimate_{data['scale']['name']}.png"),
        *trajectories(data, folder),
    ]


def trajectories(data: dict, folder: Path) -> list[Path]:
    """Per scene and display: the ladder's judged JOD against spp (both judges, median over the
    ladder seeds) with every jod-unit run's estimate at each pass and its judged JOD at the stop:
    where an estimate leaves the curve, and at what spp, is where the stop goes wrong."""
    runs = [r for r in data["runs"] if r.get("unit") == "jod" and "oidn" not in r["arm"]]
    if not runs or not _judged(data):
        return []
    plt = tk.pyplot()
    names = [s["name"] for s in data["scenes"]]
    cols = 5
    written = []
    for ppd in data["scale"]["ppds"]:
        rows = math.ceil(len(names) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.7 * rows), squeeze=False)
        for ax, s in zip(axes.flat, names):
            for judge, style in (("cvvdp", "k-"), ("fvvdp", "k:")):
                curve = median_curve(data["ladders"][s], ppd, judge=judge)
                if curve:
                    ax.semilogx(*zip(*curve), style, base=2, lw=1, label=f"ladder ({judge})")
            for k, preset in enumerate(data["targets"]):
                ax.axhline(data["targets"][preset], ls="--", lw=0.6, color=f"C{k}")
                for r in runs:
                    if r["scene"] == s and r["ppd"] == ppd and r["preset"] == preset:
                        est = [(n, e) for n, e in r["passes"] if e is not None]
                        if est:
                            ax.plot(*zip(*est), ".-", ms=3, lw=0.6, color=f"C{k}", alpha=0.7)
                        if r.get("jod"):
                            ax.plot([r["spp"]], [r["jod"]["cvvdp"]], "x", ms=6, color=f"C{k}")
            ax.set_title(s, fontsize=9)
            ax.set_ylim(6.5, 10.05)
            ax.grid(True, which="both", alpha=0.3)
        for ax in list(axes.flat)[len(names) :]:
            ax.axis("off")
        axes[0, 0].legend(fontsize=6)
        fig.supxlabel("samples per pixel")
        fig.supylabel("JOD: ladder judged (lines), run estimated (dots), run judged at stop (x)")
        fig.suptitle(f"{ppd:g} pixels per degree; colours: draft, preview, final")
        fig.tight_layout()
        written.append(
            tk.save_figure(
                fig,
                Path(folder) / f"jod_bench_trajectories_{data['scale']['name']}_{ppd:g}ppd.png",
                dpi=80,
            )
        )
    return written
