"""How far is each no-reference JOD estimate from the judge's, by JOD band, group and display?

The tables of :mod:`benchmarks.jod_estimator`'s study (its JSON in, markdown out), and the bias
corrections fitted on the suite and checked on the held-out scenes.
"""

from __future__ import annotations

import numpy as np

#: The JOD bands the presets live in (draft 8, preview 9, final 9.5).
BANDS = ((7.5, 8.5), (8.5, 9.25), (9.25, 9.8))
REFERENCE_JOD = 9.9


def clean(rows):
    """Rows whose reference certifies the display they are judged at."""
    return [r for r in rows if (r.get("ref_half_jod") or 0) >= REFERENCE_JOD]


def _stats(err) -> str:
    if len(err) == 0:
        return "–"
    e = np.asarray(err)
    return (
        f"{np.median(e):+.2f} ({np.percentile(e, 10):+.2f}…{np.percentile(e, 90):+.2f}), "
        f"|e| {np.median(np.abs(e)):.2f}/{np.percentile(np.abs(e), 90):.2f}, n {len(e)}"
    )


def fit_correction(rows, key: str, *, degree: int = 1):
    """A polynomial in the estimate, fitted on ``rows`` (least squares), giving the true JOD."""
    x = np.array([r[key] for r in rows])
    y = np.array([r["true"] for r in rows])
    return np.polyfit(x, y, degree)


def report(data: dict, estimators=None) -> str:
    rows = [r for r in clean(data["rows"])]
    if not rows:
        return "no rows with certified references"
    names = estimators or [
        k
        for k in (
            "pair",
            "pair_sym",
            "extrap",
            "masker_2v",
            "double",
            "deflated_1",
            "deflated_2",
            "deflated_4",
        )
        if k in rows[0]
    ]
    lines = [
        f"JOD function: {data.get('jod_function')}; rows with certified references: "
        f"{len(rows)} of {len(data['rows'])}",
        "",
    ]
    for group in ("suite", "held-out"):
        g = [r for r in rows if r["group"] == group]
        if not g:
            continue
        for ppd in sorted({r["ppd"] for r in g}, reverse=True):
            p = [r for r in g if r["ppd"] == ppd]
            lines += [
                f"### {group}, {ppd:g} ppd: estimate − judged JOD, median (p10…p90), "
                "|e| median/p90",
                "",
                "| estimator | " + " | ".join(f"true {lo}–{hi}" for lo, hi in BANDS) + " |",
                "|---|" + "---|" * len(BANDS),
            ]
            for name in names:
                cells = []
                for lo, hi in BANDS:
                    b = [r for r in p if lo <= r["true"] < hi]
                    cells.append(_stats([r[name] - r["true"] for r in b]))
                lines.append(f"| {name} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


# --- bias corrections: fitted on the suite, checked on the held-out scenes ---------------------


def _features(rows, names):
    return np.array([[r[n] for n in names] for r in rows], dtype=float)


#: Candidate corrections: (name, features as functions of a row, fitted with an intercept).
#: ``D = 10 - JOD`` is the deficit, in which the masker's bias is expected to scale.
CORRECTIONS = {
    "pair (none)": None,
    "a + b pair": (lambda r: [r["pair"]],),
    "pair + k (pair - masker_2v)": (lambda r: [r["pair"] - r["masker_2v"]], "pair"),
    "a + b pair + c (pair - masker_2v)": (lambda r: [r["pair"], r["pair"] - r["masker_2v"]],),
    "a + b pair + c (pair - double)": (lambda r: [r["pair"], r["pair"] - r["double"]],),
    "D: b D + c D^2": (lambda r: [10 - r["pair"], (10 - r["pair"]) ** 2], "deficit"),
}


def fit(rows, spec):
    """Least-squares coefficients of one correction on ``rows`` (see :data:`CORRECTIONS`)."""
    feats = np.array([spec[0](r) for r in rows], float)
    y = np.array([r["true"] for r in rows], float)
    kind = spec[1] if len(spec) > 1 else "affine"
    if kind == "pair":  # true - pair = k * feature
        base = np.array([r["pair"] for r in rows])
        coef, *_ = np.linalg.lstsq(feats, y - base, rcond=None)
    elif kind == "deficit":  # 10 - true = features @ coef
        coef, *_ = np.linalg.lstsq(feats, 10 - y, rcond=None)
    else:
        x = np.column_stack([np.ones(len(rows)), feats])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    return kind, coef


def apply(spec, fitted, rows):
    if spec is None:
        return np.array([r["pair"] for r in rows])
    kind, coef = fitted
    feats = np.array([spec[0](r) for r in rows], float)
    if kind == "pair":
        return np.array([r["pair"] for r in rows]) + feats @ coef
    if kind == "deficit":
        return 10 - feats @ coef
    return coef[0] + feats @ coef[1:]


def split_report(data: dict, key: str = "deflated_2", lo: float = 7.0, hi: float = 9.8) -> str:
    """The shipped estimate (``deflated_2``) of the same frame from its 1:1 split (the frame
    before the last pass against that pass) and from its 3:1 split (a predictive top-up of a
    quarter), per scene, over the rungs judged ``lo``-``hi``: every row, certified or not (the
    question is how the split moves the estimate, asked of the same frame and reference)."""
    pairs = {}
    for r in data["rows"]:
        pairs.setdefault((r["scene"], r["seed"], r["ppd"], r["spp"]), {})[r["split"]] = r
    by_scene: dict = {}
    for (scene, *_), v in pairs.items():
        if "1:1" in v and "3:1" in v and lo <= v["1:1"]["true"] <= hi:
            e = [v[s][key] - v[s]["true"] for s in ("1:1", "3:1")]
            by_scene.setdefault(scene, []).append(e)
    lines = [
        f"The estimate ({key}) of one frame from its 1:1 and its 3:1 split, estimate - judged "
        f"JOD over the rungs judged {lo:g}-{hi:g} (both displays, both seeds): median, p90",
        "",
        "| scene | rungs | 1:1 | 3:1 |",
        "|---|---|---|---|",
    ]
    everything = []
    for scene in sorted(by_scene):
        e = np.asarray(by_scene[scene])
        everything += by_scene[scene]
        lines.append(
            f"| {scene} | {len(e)} | {np.median(e[:, 0]):+.2f}, {np.percentile(e[:, 0], 90):+.2f} "
            f"| {np.median(e[:, 1]):+.2f}, {np.percentile(e[:, 1], 90):+.2f} |"
        )
    e = np.asarray(everything)
    if len(e):
        lines.append(
            f"| all | {len(e)} | {np.median(e[:, 0]):+.2f}, {np.percentile(e[:, 0], 90):+.2f} "
            f"| {np.median(e[:, 1]):+.2f}, {np.percentile(e[:, 1], 90):+.2f} |"
        )
    return "\n".join(lines) + "\n"


def corrections_report(data: dict, lo: float = 7.5, hi: float = 9.9) -> str:
    rows = [r for r in clean(data["rows"]) if lo <= r["true"] <= hi]
    suite = [r for r in rows if r["group"] == "suite"]
    held = [r for r in rows if r["group"] == "held-out"]
    lines = [
        f"Corrections fitted on the suite ({len(suite)} rows, judged {lo}–{hi} JOD, both "
        f"displays), checked on the held-out scenes ({len(held)} rows): estimate − judged, "
        "median (p10…p90), |e| median/p90",
        "",
        "| correction | coefficients | suite | held-out | held-out 60 ppd | held-out 30 ppd |",
        "|---|---|---|---|---|---|",
    ]
    for name, spec in CORRECTIONS.items():
        fitted = None if spec is None else fit(suite, spec)
        cells = []
        for subset in (
            suite,
            held,
            [r for r in held if r["ppd"] == 60],
            [r for r in held if r["ppd"] == 30],
        ):
            if not subset:
                cells.append("–")
                continue
            est = apply(spec, fitted, subset)
            cells.append(_stats(est - np.array([r["true"] for r in subset])))
        coef = "–" if fitted is None else ", ".join(f"{c:.3f}" for c in fitted[1])
        lines.append(f"| {name} | {coef} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def denoised_report(data: dict) -> str:
    """Estimate - judged JOD of the denoised frame, per candidate and group."""
    rows = clean(data["rows"])
    names = ("den_halves", "den_halves_sure", "den_raw_sure")
    lines = [
        "| group | ppd | estimator | " + " | ".join(f"true {lo}–{hi}" for lo, hi in BANDS) + " |",
        "|---|---|---|" + "---|" * len(BANDS),
    ]
    for group in ("suite", "held-out"):
        for ppd in (60.0, 30.0):
            p = [r for r in rows if r["group"] == group and r["ppd"] == ppd]
            if not p:
                continue
            for name in names:
                cells = [
                    _stats([r[name] - r["true"] for r in p if lo <= r["true"] < hi])
                    for lo, hi in BANDS
                ]
                lines.append(f"| {group} | {ppd:g} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def replay_report(data: dict) -> str:
    """The presets' stop on the cached passes: met, and estimate - judged at the stop."""
    lines = [
        "| group | ppd | preset | runs | met | estimate − judged at the stop: median "
        "(p10…p90), |e| median / p90 | JOD model evaluations per run (median) |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = clean(data["rows"])
    for group in ("suite", "held-out"):
        for ppd in (60.0, 30.0):
            for preset in ("draft", "preview", "final"):
                p = [
                    r
                    for r in rows
                    if r["group"] == group
                    and r["ppd"] == ppd
                    and r["preset"] == preset
                    and r["stop_reason"] == "converged"
                ]
                if not p:
                    continue
                met = np.mean([r["true"] >= r["target"] for r in p])
                err = [r["estimated_jod"] - r["true"] for r in p]
                lines.append(
                    f"| {group} | {ppd:g} | {preset} | {len(p)} | {met:.0%} | "
                    f"{_stats(err)} | {np.median([r['evaluations'] for r in p]):.0f} |"
                )
    return "\n".join(lines) + "\n"


def replay_figure(data: dict, path) -> None:
    """Estimated against judged JOD at each replayed stop (suite and held-out, both displays)."""
    from . import toolkit as tk

    plt = tk.pyplot()
    rows = clean(data["rows"])
    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    for group, colour in (("suite", "C0"), ("held-out", "C1")):
        for ppd, marker in ((60.0, "o"), (30.0, "s")):
            p = [
                r
                for r in rows
                if r["group"] == group and r["ppd"] == ppd and r["estimated_jod"] is not None
            ]
            ax.scatter(
                [r["true"] for r in p],
                [r["estimated_jod"] for r in p],
                s=14,
                marker=marker,
                color=colour,
                alpha=0.7,
                label=f"{group}, {ppd:g} ppd",
            )
    lo = min(7.0, min(r["true"] for r in rows))
    ax.plot([lo, 10], [lo, 10], "k-", lw=0.8)
    for target in (8.0, 9.0, 9.5):
        ax.axhline(target, color="grey", ls=":", lw=0.7)
        ax.axvline(target, color="grey", ls=":", lw=0.7)
    ax.set_xlabel("judged JOD (ColorVideoVDP against the reference)")
    ax.set_ylabel("estimated JOD at the stop (no reference)")
    ax.set_title("The presets' JOD stop on cached passes (doubling)", fontsize=9)
    ax.legend(fontsize=7)
    tk.save_figure(fig, path)
