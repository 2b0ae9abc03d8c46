"""Markdown of :mod:`benchmarks.paper_tables`' results: the tables in the paper's layout, with
the paper's value beside each of ours, the findings, the noise floor and the resolution study.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

import metric_core as mc
from benchmarks.paper_findings import (
    EXPERIMENT_LABELS,
    EXPERIMENT_SHORT,
    EXPERIMENTS,
    FOV_DEG,
    LUMINANCE_SCALE,
    MODELS,
    PAPER,
    SETUP_LABELS,
    STAGE_LABELS,
    STAGES,
    fmt_value,
)


def _cell(ours: float, paper: float) -> str:
    return f"{fmt_value(ours)} ({paper})"


def markdown_tables(tables: dict, paper: dict = PAPER) -> str:
    """Tables 1-4 in the paper's layout; each cell is ``ours (paper's)``."""
    lines = []
    t1, p1 = tables["table1"], paper["table1"]
    lines += [
        "**Table 1.** Comparing the performance of several metrics (left view). "
        "Each cell: ours (paper's).",
        "",
        "| | R/S Downlights | R/S Wall Washers | F/S Downlights | F/S Wall Washers "
        "| W/S Wall Washers |",
        "|---|---|---|---|---|---|",
        "| IDEAL | a big number | a big number | R/S > F/S > 1 | R/S > F/S > 1 | about 1 |",
    ]
    for s in STAGES:
        cells = [
            _cell(t1[s][r][k], p1[s][r][k])
            for r, k in [
                ("R/S", "downlights"),
                ("R/S", "wall_washers"),
                ("F/S", "downlights"),
                ("F/S", "wall_washers"),
                ("W/S", "wall_washers"),
            ]
        ]
        lines.append(f"| {STAGE_LABELS[s]} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "R = M(measured; random), S = M(measured; simulated), F = M(measured; flat), "
        "W = M(measured; warped).",
        "",
    ]

    lines += [
        "**Table 2.** Comparing models' sensitivities to similar and dissimilar images.",
        "",
        "| Model # | 1: R/S | 1: F/S | 2: R/S | 2: F/S | 3: R/S | 3: F/S |",
        "|---|---|---|---|---|---|---|",
    ]
    for setup, views in tables["table2"].items():
        for v, models in views.items():
            pm = paper["table2"][setup][v]
            cells = [_cell(models[m][r], pm[m][r]) for m in MODELS for r in ("R/S", "F/S")]
            lines.append(f"| {SETUP_LABELS[setup]} - {v} view | " + " | ".join(cells) + " |")
    lines.append("")

    lines += [
        "**Table 3.** Comparing models' abilities to detect progressive rendering improvements.",
        "",
        "| Model # | 1: F/S | 1: VB/S | 1: B/S | 2: F/S | 2: VB/S | 2: B/S | 3: F/S "
        "| 3: VB/S | 3: B/S |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for setup, views in tables["table3"].items():
        for v, models in views.items():
            pm = paper["table3"][setup][v]
            cells = [_cell(models[m][r], pm[m][r]) for m in MODELS for r in ("F/S", "VB/S", "B/S")]
            lines.append(f"| {SETUP_LABELS[setup]} - {v} | " + " | ".join(cells) + " |")
    lines += ["", "VB = M(measured; very bad simulation), B = M(measured; bad simulation).", ""]

    lines += [
        "**Table 4.** Comparing models with different lighting, but no geometric "
        "misalignments: M(SDL; SWW) / M(MDL; MWW).",
        "",
        "| Model # | 1 | 2 | 3 |",
        "|---|---|---|---|",
    ]
    for v, models in tables["table4"].items():
        cells = [_cell(models[m], paper["table4"][v][m]) for m in MODELS]
        lines.append(f"| {v} view | " + " | ".join(cells) + " |")
    lines += ["", "SDL, SWW = simulated downlights, wall washers; MDL, MWW = measured.", ""]
    return "\n".join(lines)


def markdown_verdicts(ours: list[dict], paper: list[dict]) -> str:
    lines = ["| Finding | Paper's numbers | Ours | Our numbers |", "|---|---|---|---|"]
    by_id = {v["id"]: v for v in paper}
    for v in ours:
        p = by_id.get(v["id"])
        lines.append(f"| {v['finding']} | {_holds(p)} | **{_holds(v)}** | {v['detail']} |")
    return "\n".join(lines)


def _holds(v) -> str:
    return "holds" if v and v["holds"] else "fails"


def markdown_summary(result: dict) -> str:
    """One row per finding: holds / fails for the paper, each experiment and boundary."""
    cols = [("paper", "Paper", result["paper_verdicts"])]
    for e in EXPERIMENTS:
        for b, v in result["experiments"][e]["verdicts"].items():
            cols.append((f"{e}/{b}", f"{EXPERIMENT_SHORT[e]}, {b}", v))
    lines = ["| Finding | " + " | ".join(c[1] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for i, finding in enumerate(result["paper_verdicts"]):
        cells = [_holds(c[2][i]) for c in cols]
        lines.append(
            f"| {finding['finding']} | "
            + " | ".join(cells[:1] + [f"**{x}**" for x in cells[1:]])
            + " |"
        )
    return "\n".join(lines)


def _csf_note(tables: dict, cfg: dict) -> list[str]:
    """Computed note: what the CSF step (FFT -> Filt FFT) does to F/S, and the CSF's range."""
    t1 = tables["table1"]
    lowest, nyquist = 1.0 / FOV_DEG, cfg["width"] / 2.0 / FOV_DEG
    gain = {
        name: float(fn(np.array([nyquist]))[0] / fn(np.array([lowest]))[0])
        for name, fn in (
            ("Model 1", lambda f: mc.csf.mannos_sakrison(f, c=0.144)),
            ("Model 3", mc.csf.daly_paper),
        )
    }
    steps = "; ".join(
        f"{SETUP_LABELS[s]} {fmt_value(t1['fft']['F/S'][s])} -> {fmt_value(t1['model1']['F/S'][s])}"
        for s in ("downlights", "wall_washers")
    )
    return [
        f"The CSF step of Table 1 (FFT -> Filt FFT) takes F/S from {steps}. At "
        f"{cfg['width']} px over {FOV_DEG:g} deg the CSFs weight the highest frequency "
        f"({nyquist:.2f} cpd) "
        + " and ".join(f"{g:.0f}x ({n})" for n, g in gain.items())
        + f" more than the lowest ({lowest:.3f} cpd).",
        "",
    ]


def _mean_ratio_text(info: dict) -> str:
    """S's mean luminance over M's, per set-up (the flat image F has M's mean by construction)."""
    parts = []
    for s, views in info.items():
        r = [
            v["simulated"].get("mean_luminance_cd_m2", float("nan"))
            / v["measured"]["mean_luminance_cd_m2"]
            for v in views.values()
        ]
        if all(x == x for x in r):
            parts.append(f"{SETUP_LABELS[s]} {min(r):.2f}-{max(r):.2f}")
    return (
        " Mean luminance of S over M's (F has M's mean): " + "; ".join(parts) + "." if parts else ""
    )


def _model_error_lines(err: dict) -> list[str]:
    light = "; ".join(
        f"{SETUP_LABELS[s]} " + ", ".join(f"{x:.2f}" for x in v)
        for s, v in err["light_scale"].items()
    )
    aims = [abs(t) for v in err["aim_deg"].values() if v for pair in v for t in pair]
    alb = sorted(err["albedo_scale"].values())
    cam = ", ".join(f"{v} {x:+.4f}" for v, x in err["camera_shift_frac"].items())
    return [
        f"Modelling errors (seed {err['seed']}, `draw_model_error`): light output factors "
        f"{light}; spot aims tilted up to {max(aims):.2f} deg about each axis; reflectance "
        f"factors {alb[0]:.3f}-{alb[-1]:.3f} over {len(alb)} surfaces; camera shift "
        f"(fraction of the width) {cam}.",
        "",
    ]


def _noise_floor_lines(floor: dict | None) -> list[str]:
    if floor is None:
        return [
            "Residual noise share of S: not known (the measured images came without halves).",
            "",
        ]
    rows = ["| Set-up (left view) | MSE | Model 1 | Model 2 | Model 3 |", "|---|---|---|---|---|"]
    for s, v in floor.items():
        rows.append(
            f"| {SETUP_LABELS[s]} | " + " | ".join(f"{v[m]:.2f}" for m in ("mse", *MODELS)) + " |"
        )
    return [
        "Residual noise share of M(M; S), estimated from the two independent halves of M "
        "(`noise_floor`; 0 = S differs from M by modelling error only, 1 = by noise only):",
        "",
        *rows,
        "",
    ]


def markdown_resolution(study: dict) -> str:
    lines = [
        f"Resolution study: {len(study['pairs'])} image pairs of the modelling experiment "
        f"(every view; M against S, F, W, VB, B, and Table 4's pairs), "
        f"{study['full_px'][1]} x {study['full_px'][0]} px against "
        f"{study['half_px'][1]} x {study['half_px'][0]} px over the same 35 deg. Each cell: "
        f"median (max) over the pairs of abs(d_half / d_full - 1); 0 is "
        f"resolution-independent.",
        "",
    ]
    for name, res in study["studies"].items():
        lines += [
            f"*{name}*: {res['description']}.",
            "",
            "| Model | " + " | ".join(mc.BOUNDARIES) + " |",
            "|---|" + "---|" * len(mc.BOUNDARIES),
        ]
        for model, by_b in res["summary"].items():
            label = STAGE_LABELS[model] if model == "fft" else f"Model {model[-1]}"
            lines.append(
                f"| {label} | "
                + " | ".join(
                    f"{100 * v['median_abs_change']:.1f}% ({100 * v['max_abs_change']:.0f}%)"
                    for v in by_b.values()
                )
                + " |"
            )
        lines.append("")
    return "\n".join(lines).rstrip()


def markdown_report(result: dict) -> str:
    meta, cfg = result["meta"], result["config"]
    model, noise = result["experiments"]["model"], result["experiments"]["noise"]
    lines = [
        f"Run: {meta['date_utc']}, {meta['seconds']:.0f} s wall ({meta['cpu_count']} CPUs; "
        f"measured images: {meta['measured_source']}). Mitsuba {meta['mitsuba']} "
        f"({meta['variant']}).",
        "",
        f"Settings: {cfg['width']} x {cfg['height']} px, fov_deg = {FOV_DEG:g} (the paper's; "
        f"also the camera's), luminance_scale = {LUMINANCE_SCALE:g} cd/m^2 per unit (Model 3), "
        f"boundary = periodic (the paper's FFT) unless a column says otherwise. Measured M: "
        f"{cfg['spp_measured']} spp ({meta['measured_source']}).",
        "",
        "**Summary of the findings** (decided from the numbers by "
        "`benchmarks.paper_tables.verdicts`):",
        "",
        markdown_summary(result),
        "",
        f"## 1. {EXPERIMENT_LABELS['model']}",
        "",
        f"S, W, VB and B are simulations from perturbed inputs at {cfg['spp_model']} spp"
        + (", denoised (OIDN, albedo guide) as M is" if cfg["denoise"] else ", not denoised")
        + ". S: the full solution (path depth 12). W: S's model with the camera "
        "misregistration removed (the paper's warp onto the measured geometry). B: one indirect "
        "bounce plus Cohen et al.'s ambient term for the rest; VB: direct light plus the "
        "ambient term. F: the perturbed scene's albedo x the ambient giving M's mean "
        "luminance. R: seeded gamma noise with M's mean and s.d.",
        "",
        *_model_error_lines(result["model_error"]),
        f"Relative RMS luminance difference to M (median over the nine views): S "
        f"{model['rel_rms']['simulated']:.3f}." + _mean_ratio_text(model["images"]),
        "",
        *_noise_floor_lines(model["noise_floor"]),
        markdown_tables(model["tables"]["periodic"]),
        *_csf_note(model["tables"]["periodic"], cfg),
        "**Findings, modelling error, periodic (the paper's metric):**",
        "",
        markdown_verdicts(model["verdicts"]["periodic"], result["paper_verdicts"]),
        "",
        markdown_resolution(model["resolution"]),
        "",
        f"## 2. {EXPERIMENT_LABELS['noise']}",
        "",
        f"S: the measured scene at {cfg['spp_good']} spp, full depth; B: {cfg['spp_bad']} spp, "
        f"depth {cfg['depth_bad']}; VB: {cfg['spp_very_bad']} spp, depth "
        f"{cfg['depth_very_bad']}; W: S with camera_shift_frac = {cfg['shift_frac']:g}; F: the "
        f"true albedo x ambient; R as above. Relative RMS luminance difference to M (median): "
        f"S {noise['rel_rms']['simulated']:.3f}"
        + (
            f", M's own {noise['rel_rms']['measured']:.3f}"
            if noise["rel_rms"].get("measured") is not None
            else ""
        )
        + ". S differs from M by Monte Carlo noise only.",
        "",
        markdown_tables(noise["tables"]["periodic"]),
        *_csf_note(noise["tables"]["periodic"], cfg),
        "**Findings, noise:**",
        "",
        markdown_verdicts(noise["verdicts"]["periodic"], result["paper_verdicts"]),
        "",
    ]
    return "\n".join(lines)
