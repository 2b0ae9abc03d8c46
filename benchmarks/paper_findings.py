"""The paper's numbers (Tables 1-4) and its findings, decided from numbers: ours or the paper's.

Pure data and arithmetic, no rendering: :data:`PAPER` holds the values printed in Tables 1-4 of
Rushmeier et al. (1995) in the structure :func:`benchmarks.paper_tables.compute_tables` returns,
and :func:`verdicts` states for any such tables which of the paper's seven findings hold.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np

SETUPS = ("downlights", "wall_washers", "indirect_fluorescent")
VIEWS = ("left", "middle", "right")
STAGES = ("mse", "norm", "cube_root", "fft", "model1")
STAGE_LABELS = {
    "mse": "MSE",
    "norm": "NORM",
    "cube_root": "CUBE ROOT",
    "fft": "FFT",
    "model1": "Filt FFT",
}
MODELS = ("model1", "model2", "model3")
SETUP_LABELS = {
    "downlights": "Downlights",
    "wall_washers": "Wall Washers",
    "indirect_fluorescent": "Indirect Fluorescents",
}

#: Viewing of every metric: the paper's 35 deg horizontal field of view.
FOV_DEG = 35.0
#: cd/m^2 per render unit (Model 3's absolute luminance).
LUMINANCE_SCALE = 100.0


def metric_kwargs(boundary: str = "periodic") -> dict:
    """The keyword arguments of every :func:`metric_core.distance` of the tables."""
    return {"fov_deg": FOV_DEG, "luminance_scale": LUMINANCE_SCALE, "boundary": boundary}


#: The two experiments: S differs from M by modelling error (the paper's terms, issue 13) or by
#: Monte Carlo noise (issue 4's tables, what the progressive stop sees).
EXPERIMENTS = ("model", "noise")
EXPERIMENT_LABELS = {
    "model": "Modelling error: simulations from perturbed inputs (the paper's terms)",
    "noise": "Monte Carlo noise: S is M's scene at fewer spp (what the progressive stop sees)",
}
EXPERIMENT_SHORT = {"model": "modelling error", "noise": "noise"}


# --------------------------------------------------------------------------------------------
# The paper's numbers (Tables 1-4 of the paper text), in the structure :func:`compute_tables`
# returns.
# --------------------------------------------------------------------------------------------


def _t1(rs_dl, rs_ww, fs_dl, fs_ww, ws_ww) -> dict:
    return {
        "R/S": {"downlights": rs_dl, "wall_washers": rs_ww},
        "F/S": {"downlights": fs_dl, "wall_washers": fs_ww},
        "W/S": {"wall_washers": ws_ww},
    }


def _t2(m1, m2, m3) -> dict:
    return {m: {"R/S": rs, "F/S": fs} for m, (rs, fs) in zip(MODELS, (m1, m2, m3))}


def _t3(m1, m2, m3) -> dict:
    return {m: {"F/S": v[0], "VB/S": v[1], "B/S": v[2]} for m, v in zip(MODELS, (m1, m2, m3))}


PAPER: dict = {
    "table1": {
        "mse": _t1(1.2, 1.0, 1.8, 1.2, 0.98),
        "norm": _t1(1.8, 4.5, 0.8, 2.4, 0.93),
        "cube_root": _t1(1.8, 13.8, 1.1, 2.6, 1.09),
        "fft": _t1(7.1, 31.6, 1.4, 2.4, 1.19),
        "model1": _t1(44.6, 599.4, 1.7, 1.9, 0.77),
    },
    "table2": {
        "downlights": {
            "left": _t2((44.6, 1.7), (2.5, 0.7), (46.2, 2.9)),
            "middle": _t2((78.7, 1.5), (2.7, 0.8), (98.4, 2.6)),
            "right": _t2((67.1, 0.9), (2.0, 1.5), (84.3, 4.1)),
        },
        "wall_washers": {
            "left": _t2((599.4, 1.9), (7.1, 1.2), (768.3, 3.5)),
            "middle": _t2((338.5, 1.4), (4.2, 1.1), (468.7, 1.9)),
            "right": _t2((705.1, 1.9), (5.7, 2.3), (1041.3, 4.4)),
        },
    },
    "table3": {
        "indirect_fluorescent": {
            "left": _t3((1.41, 0.99, 1.00), (0.8, 0.95, 0.95), (4.6, 1.05, 1.02)),
            "middle": _t3((1.55, 1.03, 1.02), (0.9, 0.96, 0.98), (3.7, 1.05, 1.02)),
            "right": _t3((1.22, 1.02, 1.01), (1.6, 0.93, 0.98), (12.7, 1.14, 1.06)),
        },
    },
    "table4": {
        "left": {"model1": 0.86, "model2": 0.97, "model3": 1.41},
        "middle": {"model1": 1.05, "model2": 1.08, "model3": 0.84},
        "right": {"model1": 0.79, "model2": 1.13, "model3": 1.42},
    },
}


# --------------------------------------------------------------------------------------------
# Verdicts: which of the paper's findings hold, decided from the numbers
# --------------------------------------------------------------------------------------------

#: "About 1" means within this factor of 1 (the paper's W/S spans 0.77-1.19).
ABOUT_ONE_FACTOR = 1.5


def _rows_t2(tables: dict):
    for setup, views in tables["table2"].items():
        for view, models in views.items():
            yield f"{setup}/{view}", models


def _rows_fs(tables: dict):
    """Every row with F/S of all three models: Table 2's and Table 3's."""
    yield from _rows_t2(tables)
    for setup, views in tables["table3"].items():
        for view, models in views.items():
            yield f"{setup}/{view}", models


def verdicts(tables: dict) -> list[dict]:
    """Which of the paper's findings hold in ``tables`` (ours, or :data:`PAPER`).

    Each finding is decided from the numbers alone:

    * ``rs_grows``: R/S at Filt FFT exceeds R/S at MSE for both set-ups of Table 1 (the detail
      also says whether it never falls from stage to stage).
    * ``model2_weakest_rs``: in every row of Table 2, Model 2's R/S is below both others'.
    * ``model3_largest_fs``: in every row of Tables 2 and 3, Model 3's F/S is above both others'.
    * ``ws_about_1``: every W/S of Table 1 is within a factor :data:`ABOUT_ONE_FACTOR` of 1.
    * ``ideal_order``: R/S > F/S > 1 at Filt FFT for both set-ups (Table 1's IDEAL row).
    * ``model2_poor_progress``: Model 2 sees the progressive improvement (VB/S > B/S > 1) in
      fewer rows of Table 3 than either other model.
    * ``model2_best_table4``: Model 2's Table 4 ratios are closest to 1 (smallest mean
      ``abs(log ratio)``).

    Returns
    -------
    list of dict
        ``{"id", "finding", "holds": bool, "detail": str}`` per finding, in the order above.
    """
    out = []
    t1 = tables["table1"]

    def add(key, finding, holds, detail):
        out.append({"id": key, "finding": finding, "holds": bool(holds), "detail": detail})

    # 1. R/S grows from MSE to Filt FFT.
    parts, grows, monotone = [], True, True
    for setup in ("downlights", "wall_washers"):
        seq = [t1[s]["R/S"][setup] for s in STAGES]
        grows &= seq[-1] > seq[0]
        mono = all(b >= a for a, b in zip(seq, seq[1:]))
        monotone &= mono
        parts.append(
            f"{SETUP_LABELS[setup]}: "
            + " -> ".join(fmt_value(v) for v in seq)
            + ("" if mono else " (not monotone)")
        )
    add(
        "rs_grows",
        "R/S grows from MSE to Filt FFT (Table 1)",
        grows,
        "; ".join(parts) + ("; never falls from stage to stage" if monotone else ""),
    )

    # 2. Model 2 weakest on R/S.
    rows = list(_rows_t2(tables))
    ok = [
        name for name, m in rows if m["model2"]["R/S"] < min(m["model1"]["R/S"], m["model3"]["R/S"])
    ]
    add(
        "model2_weakest_rs",
        "Model 2 is weakest on R/S (Table 2)",
        len(ok) == len(rows),
        f"Model 2 has the smallest R/S in {len(ok)}/{len(rows)} rows"
        + _missing([n for n, _ in rows], ok),
    )

    # 3. Model 3 largest F/S.
    rows = list(_rows_fs(tables))
    ok = [
        name for name, m in rows if m["model3"]["F/S"] > max(m["model1"]["F/S"], m["model2"]["F/S"])
    ]
    add(
        "model3_largest_fs",
        "Model 3 has the largest F/S (Tables 2 and 3)",
        len(ok) == len(rows),
        f"Model 3 has the largest F/S in {len(ok)}/{len(rows)} rows"
        + _missing([n for n, _ in rows], ok),
    )

    # 4. W/S about 1.
    ws = {s: t1[s]["W/S"]["wall_washers"] for s in STAGES}
    off = [s for s, v in ws.items() if not (1 / ABOUT_ONE_FACTOR <= v <= ABOUT_ONE_FACTOR)]
    add(
        "ws_about_1",
        f"W/S is about 1, within x{ABOUT_ONE_FACTOR:g} (Table 1)",
        not off,
        "W/S: "
        + ", ".join(f"{STAGE_LABELS[s]} {fmt_value(v)}" for s, v in ws.items())
        + (f"; outside at {', '.join(STAGE_LABELS[s] for s in off)}" if off else ""),
    )

    # 5. Table 1's IDEAL row at Filt FFT.
    parts, ok = [], True
    for setup in ("downlights", "wall_washers"):
        rs, fs = t1["model1"]["R/S"][setup], t1["model1"]["F/S"][setup]
        good = rs > fs > 1
        ok &= good
        parts.append(
            f"{SETUP_LABELS[setup]}: R/S {fmt_value(rs)}, F/S {fmt_value(fs)}"
            + ("" if good else " (fails)")
        )
    add("ideal_order", "R/S > F/S > 1 at Filt FFT (Table 1's IDEAL row)", ok, "; ".join(parts))

    # 6. Model 2 poorest at seeing progressive improvements.
    counts = {m: 0 for m in MODELS}
    n_rows = 0
    for views in tables["table3"].values():
        for models in views.values():
            n_rows += 1
            for m in MODELS:
                if models[m]["VB/S"] > models[m]["B/S"] > 1:
                    counts[m] += 1
    add(
        "model2_poor_progress",
        "Model 2 is poorest at seeing progressive improvements, VB/S > B/S > 1 (Table 3)",
        counts["model2"] < min(counts["model1"], counts["model3"]),
        "rows with VB/S > B/S > 1: "
        + ", ".join(f"Model {m[-1]} {counts[m]}/{n_rows}" for m in MODELS),
    )

    # 7. Model 2 closest to 1 in Table 4.
    dev = {
        m: float(np.mean([abs(math.log(tables["table4"][v][m])) for v in tables["table4"]]))
        for m in MODELS
    }
    best = min(dev, key=dev.get)
    add(
        "model2_best_table4",
        "Model 2 is most consistent, ratios closest to 1 (Table 4)",
        best == "model2",
        "mean abs(log ratio): " + ", ".join(f"Model {m[-1]} {dev[m]:.3f}" for m in MODELS),
    )
    return out


def _missing(all_rows, ok_rows) -> str:
    miss = [r for r in all_rows if r not in ok_rows]
    return f" (not in {', '.join(miss)})" if miss else ""


def fmt_value(x: float) -> str:
    """A ratio or distance in a table cell: three significant figures, at most two decimals."""
    if not math.isfinite(x):
        return str(x)
    a = abs(x)
    if a >= 1e5:
        return f"{x:.3g}"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"
