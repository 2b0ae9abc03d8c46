"""Tables 1-4 of Rushmeier et al. (1995), reproduced on the suite's room (issue 4).

    python -m benchmarks.paper_tables [--small] [--out-dir DIR] [--cache-dir DIR] [-q]
                                      [--markdown-only]

The paper compares captured ("measured") luminance images of a conference room under three
lighting set-ups with simulations of it. Here everything is rendered, in the suite's room
(:mod:`benchmarks.scenes.room`: ``downlights``, ``wall_washers``, ``indirect_fluorescent``), in
its left, middle and right views:

* **measured** (M): a high-spp render, from the lead's reference cache
  (:func:`benchmarks.references.reference`, the mean of two independent halves) when that module
  exists, otherwise rendered here;
* **random** (R): :func:`metric_core.random_image` of the measured image (seeded);
* **flat** (F): :func:`metric_core.flat_image` of the albedo AOV
  (:func:`progressive.mitsuba.render_albedo`), with the ambient constant that gives the
  flat image the measured image's mean luminance;
* simulations, all with seeds other than the measured one's: **very bad** (VB: path depth 3, one
  indirect bounce, few spp), **bad** (B: depth 4, more spp) and **good** (S: the scene's full
  depth, 1/8 of the measured spp, so clearly noisier than M);
* **warped** (W): the good simulation rendered with ``camera_shift_frac = 0.01``, the camera
  moved sideways by ~1% of the image width (the paper's registration test, reversed: there the
  simulation was warped *onto* the measurement; here a misregistration is put *in*).

Every distance is :func:`metric_core.distance` on the RGB images (luminance by Rec. 709), at the
paper's 35 deg horizontal field of view (``fov_deg=35``, also the room camera's own) and
``luminance_scale = 100`` cd/m^2 per render unit (only Model 3 depends on it; the rooms' mean
pixel of ~0.4 is then ~40 cd/m^2, an ordinarily lit office). Ratios are
:func:`metric_core.ratios`.

* Table 1: stages ``mse``, ``norm``, ``cube_root``, ``fft``, ``model1`` (Filt FFT); R/S and F/S for
  downlights and wall washers, W/S for wall washers; left view.
* Table 2: R/S and F/S for Models 1-3, downlights and wall washers, three views.
* Table 3: F/S, VB/S and B/S for Models 1-3, indirect fluorescents, three views.
* Table 4: ``M(SDL; SWW) / M(MDL; MWW)`` for Models 1-3, three views.

Each table is printed in the paper's layout with the paper's value beside ours, and
:func:`verdicts` decides from the numbers, for ours and for the paper's alike, which of the
paper's findings hold. One difference matters when reading the ratios: the paper's S differs
from M by everything a real simulation gets wrong (geometry, fixture data, reflectances,
registration); ours differs by Monte Carlo noise only (and VB, B also by missing bounces). So our
S is much closer to M than the paper's, and R/S and F/S are far larger. What can be compared is
the *pattern*: which model separates what, and how the ratios move from stage to stage.

Writes ``benchmarks/results/paper_tables.json`` (every number, every setting, timings) and
``paper_tables.md`` (``paper_tables_small.*`` with ``--small``). ``--small`` renders tiny images
(48 x 34) at low spp through the same code path, in seconds.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import platform
import sys
import time
import zlib
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

import numpy as np

import metric_core as mc
from progressive import loop as controller
from progressive import mitsuba as adapter

RESULTS = Path(__file__).parent / "results"

SETUPS = ("downlights", "wall_washers", "indirect_fluorescent")
VIEWS = ("left", "middle", "right")
STAGES = ("mse", "norm", "cube_root", "fft", "model1")
STAGE_LABELS = {"mse": "MSE", "norm": "NORM", "cube_root": "CUBE ROOT", "fft": "FFT",
                "model1": "Filt FFT"}
MODELS = ("model1", "model2", "model3")
SETUP_LABELS = {"downlights": "Downlights", "wall_washers": "Wall Washers",
                "indirect_fluorescent": "Indirect Fluorescents"}

#: Viewing of every metric: the paper's 35 deg horizontal field of view.
FOV_DEG = 35.0
#: cd/m^2 per render unit (Model 3's absolute luminance).
LUMINANCE_SCALE = 100.0
#: Base seed of every simulation, random and albedo image (the measured image has its own).
SEED = 0x1995


@dataclass(frozen=True)
class Config:
    """Resolution and sampling of one run."""

    width: int
    height: int
    spp_measured: int
    spp_good: int
    spp_bad: int
    depth_bad: int
    spp_very_bad: int
    depth_very_bad: int
    spp_albedo: int
    shift_frac: float = 0.01


#: The full run: half the paper's 512 x 360 in each direction; about 6-8 minutes on 2 cores.
FULL = Config(width=256, height=180, spp_measured=1024, spp_good=128, spp_bad=64, depth_bad=4,
              spp_very_bad=16, depth_very_bad=3, spp_albedo=16)
#: ``--small``: the same code path in seconds.
SMALL = Config(width=48, height=34, spp_measured=64, spp_good=8, spp_bad=4, depth_bad=4,
               spp_very_bad=2, depth_very_bad=3, spp_albedo=2)


# --------------------------------------------------------------------------------------------
# The paper's numbers (Tables 1-4 of the paper text), in the structure :func:`compute_tables`
# returns.
# --------------------------------------------------------------------------------------------

def _t1(rs_dl, rs_ww, fs_dl, fs_ww, ws_ww) -> dict:
    return {"R/S": {"downlights": rs_dl, "wall_washers": rs_ww},
            "F/S": {"downlights": fs_dl, "wall_washers": fs_ww},
            "W/S": {"wall_washers": ws_ww}}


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
        "downlights": {"left": _t2((44.6, 1.7), (2.5, 0.7), (46.2, 2.9)),
                       "middle": _t2((78.7, 1.5), (2.7, 0.8), (98.4, 2.6)),
                       "right": _t2((67.1, 0.9), (2.0, 1.5), (84.3, 4.1))},
        "wall_washers": {"left": _t2((599.4, 1.9), (7.1, 1.2), (768.3, 3.5)),
                         "middle": _t2((338.5, 1.4), (4.2, 1.1), (468.7, 1.9)),
                         "right": _t2((705.1, 1.9), (5.7, 2.3), (1041.3, 4.4))},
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
        parts.append(f"{SETUP_LABELS[setup]}: " + " -> ".join(_fmt(v) for v in seq)
                     + ("" if mono else " (not monotone)"))
    add("rs_grows", "R/S grows from MSE to Filt FFT (Table 1)", grows,
        "; ".join(parts) + ("; never falls from stage to stage" if monotone else ""))

    # 2. Model 2 weakest on R/S.
    rows = list(_rows_t2(tables))
    ok = [name for name, m in rows
          if m["model2"]["R/S"] < min(m["model1"]["R/S"], m["model3"]["R/S"])]
    add("model2_weakest_rs", "Model 2 is weakest on R/S (Table 2)", len(ok) == len(rows),
        f"Model 2 has the smallest R/S in {len(ok)}/{len(rows)} rows"
        + _missing([n for n, _ in rows], ok))

    # 3. Model 3 largest F/S.
    rows = list(_rows_fs(tables))
    ok = [name for name, m in rows
          if m["model3"]["F/S"] > max(m["model1"]["F/S"], m["model2"]["F/S"])]
    add("model3_largest_fs", "Model 3 has the largest F/S (Tables 2 and 3)",
        len(ok) == len(rows), f"Model 3 has the largest F/S in {len(ok)}/{len(rows)} rows"
        + _missing([n for n, _ in rows], ok))

    # 4. W/S about 1.
    ws = {s: t1[s]["W/S"]["wall_washers"] for s in STAGES}
    off = [s for s, v in ws.items() if not (1 / ABOUT_ONE_FACTOR <= v <= ABOUT_ONE_FACTOR)]
    add("ws_about_1", f"W/S is about 1, within x{ABOUT_ONE_FACTOR:g} (Table 1)", not off,
        "W/S: " + ", ".join(f"{STAGE_LABELS[s]} {_fmt(v)}" for s, v in ws.items())
        + (f"; outside at {', '.join(STAGE_LABELS[s] for s in off)}" if off else ""))

    # 5. Table 1's IDEAL row at Filt FFT.
    parts, ok = [], True
    for setup in ("downlights", "wall_washers"):
        rs, fs = t1["model1"]["R/S"][setup], t1["model1"]["F/S"][setup]
        good = rs > fs > 1
        ok &= good
        parts.append(f"{SETUP_LABELS[setup]}: R/S {_fmt(rs)}, F/S {_fmt(fs)}"
                     + ("" if good else " (fails)"))
    add("ideal_order", "R/S > F/S > 1 at Filt FFT (Table 1's IDEAL row)", ok, "; ".join(parts))

    # 6. Model 2 poorest at seeing progressive improvements.
    counts = {m: 0 for m in MODELS}
    n_rows = 0
    for setup, views in tables["table3"].items():
        for view, models in views.items():
            n_rows += 1
            for m in MODELS:
                if models[m]["VB/S"] > models[m]["B/S"] > 1:
                    counts[m] += 1
    add("model2_poor_progress",
        "Model 2 is poorest at seeing progressive improvements, VB/S > B/S > 1 (Table 3)",
        counts["model2"] < min(counts["model1"], counts["model3"]),
        "rows with VB/S > B/S > 1: " + ", ".join(f"Model {m[-1]} {counts[m]}/{n_rows}"
                                                  for m in MODELS))

    # 7. Model 2 closest to 1 in Table 4.
    dev = {m: float(np.mean([abs(math.log(tables["table4"][v][m]))
                             for v in tables["table4"]])) for m in MODELS}
    best = min(dev, key=dev.get)
    add("model2_best_table4", "Model 2 is most consistent, ratios closest to 1 (Table 4)",
        best == "model2",
        "mean abs(log ratio): " + ", ".join(f"Model {m[-1]} {dev[m]:.3f}" for m in MODELS))
    return out


def _missing(all_rows, ok_rows) -> str:
    miss = [r for r in all_rows if r not in ok_rows]
    return f" (not in {', '.join(miss)})" if miss else ""


# --------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------

def _seed(*parts) -> int:
    """A stable seed per image (setup, view, kind): a hash, never the measured image's seed."""
    return controller.pass_seed(SEED, zlib.crc32("/".join(map(str, parts)).encode()))


def _reference_function():
    """The lead's cached :func:`benchmarks.references.reference`, or None where there is none."""
    try:
        from benchmarks import references
    except ImportError:
        return None
    return getattr(references, "reference", None)


def _render(setup: str, cfg: Config, spp: int, seed: int, **variant) -> np.ndarray:
    from benchmarks.scenes import scene_dict

    scene = scene_dict(setup, width=cfg.width, height=cfg.height, **variant)
    renderer = adapter.MitsubaRenderer(scene)
    return controller.render_pass_chunked(renderer, spp, seed).develop()


def _measured(setup: str, view: str, cfg: Config, cache_dir) -> tuple[np.ndarray, dict]:
    """The measured image and where it came from (its own noise level when known)."""
    ref_fn = _reference_function()
    if ref_fn is None:
        image = _render(setup, cfg, cfg.spp_measured, _seed(setup, view, "measured"), view=view)
        return image, {"source": "rendered here (no benchmarks.references)"}
    kwargs: dict[str, Any] = {"width": cfg.width, "height": cfg.height,
                              "spp": cfg.spp_measured, "view": view}
    if cache_dir is not None and "cache_dir" in inspect.signature(ref_fn).parameters:
        kwargs["cache_dir"] = Path(cache_dir)
    ref = ref_fn(setup, **kwargs)
    info: dict[str, Any] = {"source": "benchmarks.references.reference"}
    a, b = getattr(ref, "half_a", None), getattr(ref, "half_b", None)
    if a is not None and b is not None:
        # Noise of the mean of two halves: half the RMS difference of the halves.
        info["noise_rel_rms"] = 0.5 * _rel_rms(mc.luminance(a), mc.luminance(b))
    return np.asarray(ref.image, dtype=np.float32), info


def _rel_rms(reference_lum: np.ndarray, test_lum: np.ndarray) -> float:
    d = test_lum.astype(np.float64) - reference_lum.astype(np.float64)
    return float(np.sqrt(np.mean(d * d)) / reference_lum.mean(dtype=np.float64))


@dataclass
class _Job:
    label: str
    fn: Callable[[], Any]


def render_images(cfg: Config, *, cache_dir=None, progress: bool = True) -> tuple[dict, dict]:
    """Every image the tables need: ``images[setup][view][kind]``, plus per-image info.

    Kinds: ``measured``, ``simulated`` (the good simulation S), ``random``, ``flat``, and for the
    indirect fluorescents ``very_bad`` and ``bad``; ``warped`` for the wall washers' left view.
    """
    from tqdm import tqdm

    adapter.select_variant("auto")
    images: dict = {s: {v: {} for v in VIEWS} for s in SETUPS}
    info: dict = {s: {v: {} for v in VIEWS} for s in SETUPS}
    jobs: list[_Job] = []

    def timed(setup, view, kind, fn):
        def run():
            t0 = time.perf_counter()
            result = fn()
            extra = {}
            if isinstance(result, tuple):
                result, extra = result
            images[setup][view][kind] = result
            info[setup][view][kind] = {"seconds": round(time.perf_counter() - t0, 3), **extra}
        jobs.append(_Job(f"{setup}/{view}/{kind}", run))

    for setup in SETUPS:
        for view in VIEWS:
            timed(setup, view, "measured",
                  lambda s=setup, v=view: _measured(s, v, cfg, cache_dir))
            timed(setup, view, "simulated", lambda s=setup, v=view: (
                _render(s, cfg, cfg.spp_good, _seed(s, v, "good"), view=v),
                {"spp": cfg.spp_good, "max_depth": "scene default"}))
            if setup == "indirect_fluorescent":
                timed(setup, view, "bad", lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_bad, _seed(s, v, "bad"), view=v,
                            max_depth=cfg.depth_bad),
                    {"spp": cfg.spp_bad, "max_depth": cfg.depth_bad}))
                timed(setup, view, "very_bad", lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_very_bad, _seed(s, v, "very_bad"), view=v,
                            max_depth=cfg.depth_very_bad),
                    {"spp": cfg.spp_very_bad, "max_depth": cfg.depth_very_bad}))
            if setup == "wall_washers" and view == "left":
                timed(setup, view, "warped", lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_good, _seed(s, v, "warped"), view=v,
                            camera_shift_frac=cfg.shift_frac),
                    {"spp": cfg.spp_good, "camera_shift_frac": cfg.shift_frac}))
            timed(setup, view, "albedo", lambda s=setup, v=view: _albedo(s, v, cfg))

    bar = tqdm(total=len(jobs), file=sys.stderr, disable=not progress, unit="image",
               desc="paper tables")
    for job in jobs:
        bar.set_postfix_str(job.label)
        job.fn()
        bar.update(1)
    bar.close()

    for setup in SETUPS:
        for view in VIEWS:
            im = images[setup][view]
            measured = im["measured"]
            albedo = im.pop("albedo")
            lum_m = mc.luminance(measured)
            ambient = float(lum_m.mean(dtype=np.float64)
                            / mc.luminance(albedo).mean(dtype=np.float64))
            im["flat"] = mc.flat_image(albedo, ambient=ambient)
            im["random"] = mc.random_image(measured, seed=_seed(setup, view, "random") % 2**31)
            meta = info[setup][view]
            meta["flat"] = {"ambient": ambient, **meta.pop("albedo"),
                            "mean_luminance_cd_m2": _mean_cd_m2(im["flat"])}
            meta["measured"]["mean_luminance_cd_m2"] = _mean_cd_m2(measured)
            for kind in ("simulated", "bad", "very_bad", "warped"):
                if kind in im:
                    meta[kind]["rel_rms_vs_measured"] = _rel_rms(lum_m, mc.luminance(im[kind]))
    return images, info


def _mean_cd_m2(image) -> float:
    return float(mc.luminance(image).mean(dtype=np.float64)) * LUMINANCE_SCALE


def _albedo(setup: str, view: str, cfg: Config):
    from benchmarks.scenes import scene_dict

    scene = scene_dict(setup, width=cfg.width, height=cfg.height, view=view)
    image = adapter.render_albedo(scene, spp=cfg.spp_albedo,
                                  seed=_seed(setup, view, "albedo") % 2**31)
    return image, {"albedo_spp": cfg.spp_albedo}


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------

def _metric_kwargs() -> dict:
    return {"fov_deg": FOV_DEG, "luminance_scale": LUMINANCE_SCALE}


def compute_tables(images: dict) -> dict:
    """Tables 1-4 from the images of :func:`render_images`, in the structure of :data:`PAPER`."""
    kw = _metric_kwargs()
    left = {s: images[s]["left"] for s in ("downlights", "wall_washers")}
    table1 = {}
    for stage in STAGES:
        r = {s: mc.ratios(left[s], model=stage, **kw) for s in left}
        table1[stage] = {"R/S": {s: r[s]["R/S"] for s in left},
                         "F/S": {s: r[s]["F/S"] for s in left},
                         "W/S": {"wall_washers": r["wall_washers"]["W/S"]}}
    table2 = {s: {v: {} for v in VIEWS} for s in ("downlights", "wall_washers")}
    for s in table2:
        for v in VIEWS:
            for m in MODELS:
                r = mc.ratios({k: images[s][v][k] for k in ("measured", "simulated", "random",
                                                             "flat")}, model=m, **kw)
                table2[s][v][m] = {"R/S": r["R/S"], "F/S": r["F/S"]}
    table3 = {"indirect_fluorescent": {v: {} for v in VIEWS}}
    for v in VIEWS:
        im = images["indirect_fluorescent"][v]
        for m in MODELS:
            r = mc.ratios({k: im[k] for k in ("measured", "simulated", "flat", "very_bad",
                                               "bad")}, model=m, **kw)
            table3["indirect_fluorescent"][v][m] = {"F/S": r["F/S"], "VB/S": r["VB/S"],
                                                     "B/S": r["B/S"]}
    table4 = {}
    for v in VIEWS:
        dl, ww = images["downlights"][v], images["wall_washers"][v]
        table4[v] = {m: mc.distance(dl["simulated"], ww["simulated"], model=m, **kw)
                     / mc.distance(dl["measured"], ww["measured"], model=m, **kw)
                     for m in MODELS}
    return {"table1": table1, "table2": table2, "table3": table3, "table4": table4}


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------

def _fmt(x: float) -> str:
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


def _cell(ours: float, paper: float) -> str:
    return f"{_fmt(ours)} ({paper})"


def markdown_tables(tables: dict, paper: dict = PAPER) -> str:
    """Tables 1-4 in the paper's layout; each cell is ``ours (paper's)``."""
    lines = []
    t1, p1 = tables["table1"], paper["table1"]
    lines += ["**Table 1.** Comparing the performance of several metrics (left view). "
              "Each cell: ours (paper's).", "",
              "| | R/S Downlights | R/S Wall Washers | F/S Downlights | F/S Wall Washers "
              "| W/S Wall Washers |",
              "|---|---|---|---|---|---|",
              "| IDEAL | a big number | a big number | R/S > F/S > 1 | R/S > F/S > 1 "
              "| about 1 |"]
    for s in STAGES:
        cells = [_cell(t1[s][r][k], p1[s][r][k]) for r, k in
                 [("R/S", "downlights"), ("R/S", "wall_washers"), ("F/S", "downlights"),
                  ("F/S", "wall_washers"), ("W/S", "wall_washers")]]
        lines.append(f"| {STAGE_LABELS[s]} | " + " | ".join(cells) + " |")
    lines += ["", "R = M(measured; random), S = M(measured; simulated), F = M(measured; flat), "
              "W = M(measured; warped).", ""]

    lines += ["**Table 2.** Comparing models' sensitivities to similar and dissimilar images.",
              "", "| Model # | 1: R/S | 1: F/S | 2: R/S | 2: F/S | 3: R/S | 3: F/S |",
              "|---|---|---|---|---|---|---|"]
    for setup, views in tables["table2"].items():
        for v, models in views.items():
            pm = paper["table2"][setup][v]
            cells = [_cell(models[m][r], pm[m][r]) for m in MODELS for r in ("R/S", "F/S")]
            lines.append(f"| {SETUP_LABELS[setup]} - {v} view | " + " | ".join(cells) + " |")
    lines.append("")

    lines += ["**Table 3.** Comparing models' abilities to detect progressive rendering "
              "improvements.", "",
              "| Model # | 1: F/S | 1: VB/S | 1: B/S | 2: F/S | 2: VB/S | 2: B/S | 3: F/S "
              "| 3: VB/S | 3: B/S |", "|---|---|---|---|---|---|---|---|---|---|"]
    for setup, views in tables["table3"].items():
        for v, models in views.items():
            pm = paper["table3"][setup][v]
            cells = [_cell(models[m][r], pm[m][r]) for m in MODELS
                     for r in ("F/S", "VB/S", "B/S")]
            lines.append(f"| {SETUP_LABELS[setup]} - {v} | " + " | ".join(cells) + " |")
    lines += ["", "VB = M(measured; very bad simulation), B = M(measured; bad simulation).", ""]

    lines += ["**Table 4.** Comparing models with different lighting, but no geometric "
              "misalignments: M(SDL; SWW) / M(MDL; MWW).", "",
              "| Model # | 1 | 2 | 3 |", "|---|---|---|---|"]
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
        lines.append(f"| {v['finding']} | {'holds' if p and p['holds'] else 'fails'} "
                     f"| **{'holds' if v['holds'] else 'fails'}** | {v['detail']} |")
    return "\n".join(lines)


def _csf_note(result: dict) -> list[str]:
    """Computed note: what the CSF step (FFT -> Filt FFT) does to F/S, and the CSF's range."""
    t1, cfg = result["tables"]["table1"], result["config"]
    lowest, nyquist = 1.0 / FOV_DEG, cfg["width"] / 2.0 / FOV_DEG
    gain = {name: float(fn(np.array([nyquist]))[0] / fn(np.array([lowest]))[0])
            for name, fn in (("Model 1", lambda f: mc.csf.mannos_sakrison(f, c=0.144)),
                             ("Model 3", mc.csf.daly_paper))}
    steps = "; ".join(f"{SETUP_LABELS[s]} {_fmt(t1['fft']['F/S'][s])} -> "
                      f"{_fmt(t1['model1']['F/S'][s])}" for s in ("downlights", "wall_washers"))
    falls = all(t1["model1"]["F/S"][s] < t1["fft"]["F/S"][s]
                for s in ("downlights", "wall_washers"))
    why = (": they stress the white Monte Carlo noise of S over the low-frequency light "
           "distribution that the flat image lacks" if falls else "")
    return [
        f"The CSF step of Table 1 (FFT -> Filt FFT) takes F/S from {steps}. At "
        f"{cfg['width']} px over {FOV_DEG:g} deg the CSFs weight the highest frequency "
        f"({nyquist:.2f} cpd) "
        + " and ".join(f"{g:.0f}x ({n})" for n, g in gain.items())
        + f" more than the lowest ({lowest:.3f} cpd){why}.",
        "",
    ]


def markdown_report(result: dict) -> str:
    meta, cfg = result["meta"], result["config"]
    noise = result["noise"]
    lines = [
        f"Run: {meta['date_utc']}, {meta['seconds']:.0f} s wall ({meta['cpu_count']} CPUs; "
        f"measured images: {meta['measured_source']}).",
        "",
        f"Settings: {cfg['width']} x {cfg['height']} px, fov_deg = {FOV_DEG:g} (the paper's; "
        f"also the camera's), luminance_scale = {LUMINANCE_SCALE:g} cd/m^2 per unit (Model 3). "
        f"Measured: {cfg['spp_measured']} spp ({meta['measured_source']}); good simulation S: "
        f"{cfg['spp_good']} spp, full depth; bad B: {cfg['spp_bad']} spp, depth "
        f"{cfg['depth_bad']}; very bad VB: {cfg['spp_very_bad']} spp, depth "
        f"{cfg['depth_very_bad']}; warped W: S with camera_shift_frac = {cfg['shift_frac']:g}; "
        f"flat F: albedo AOV x ambient (matching the measured mean); random R: gamma with the "
        f"measured mean and s.d. Mitsuba {meta['mitsuba']} ({meta['variant']}).",
        "",
        f"Noise (relative RMS luminance error against M, median over the nine images): "
        f"S {noise['simulated']:.3f}"
        + (f", M's own {noise['measured']:.3f}" if noise.get("measured") is not None else "")
        + ". Our S differs from M by Monte Carlo noise only; the paper's by every modelling "
        "error of a real simulation, so our ratios differ from the paper's and only their "
        "pattern compares.",
        "",
        markdown_tables(result["tables"]),
        *_csf_note(result),
        "**Findings** (decided from the numbers by `benchmarks.paper_tables.verdicts`, applied "
        "to the paper's numbers and to ours):",
        "",
        markdown_verdicts(result["verdicts"], result["paper_verdicts"]),
        "",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Run
# --------------------------------------------------------------------------------------------

def run(cfg: Config = FULL, *, cache_dir=None, progress: bool = True) -> dict:
    """Render, compute the tables and the verdicts; return everything as a JSON-able dict."""
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    images, info = render_images(cfg, cache_dir=cache_dir, progress=progress)
    t_render = time.perf_counter() - t0
    tables = compute_tables(images)
    variant, _ = adapter.select_variant("auto")
    sources = {info[s][v]["measured"]["source"] for s in SETUPS for v in VIEWS}
    sims = [info[s][v]["simulated"]["rel_rms_vs_measured"] for s in SETUPS for v in VIEWS]
    own = [info[s][v]["measured"].get("noise_rel_rms") for s in SETUPS for v in VIEWS]
    own = [x for x in own if x is not None]
    return {
        "meta": {
            "date_utc": started.isoformat(timespec="seconds"),
            "seconds": round(time.perf_counter() - t0, 1),
            "render_seconds": round(t_render, 1),
            "variant": variant,
            "mitsuba": adapter.mitsuba_version(),
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "measured_source": ", ".join(sorted(sources)),
            "fov_deg": FOV_DEG,
            "luminance_scale": LUMINANCE_SCALE,
            "seed": SEED,
        },
        "config": asdict(cfg),
        "images": info,
        "noise": {"simulated": float(np.median(sims)),
                  "measured": float(np.median(own)) if own else None},
        "tables": tables,
        "paper": PAPER,
        "verdicts": verdicts(tables),
        "paper_verdicts": verdicts(PAPER),
    }


def write_outputs(result: dict, out_dir: Path, stem: str) -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out_dir / f"{stem}.json", out_dir / f"{stem}.md"
    title = "# Tables 1-4 of Rushmeier et al. (1995), reproduced\n\n"
    for path, text in ((json_path, json.dumps(result, indent=2, allow_nan=False) + "\n"),
                       (md_path, title + markdown_report(result))):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return json_path, md_path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.paper_tables",
        description="Reproduce Tables 1-4 of Rushmeier et al. (1995) on the suite's room.")
    parser.add_argument("--small", action="store_true",
                        help=f"tiny images ({SMALL.width} x {SMALL.height}) and low spp: the "
                             f"same code path in seconds")
    parser.add_argument("--out-dir", type=Path, default=RESULTS,
                        help="where to write paper_tables[_small].{json,md}")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="reference cache folder (default: benchmarks.references')")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--markdown-only", action="store_true",
                        help="render nothing: rewrite the .md from the run's existing .json")
    args = parser.parse_args(argv)
    cfg = SMALL if args.small else FULL
    stem = "paper_tables_small" if args.small else "paper_tables"
    if args.markdown_only:
        result = json.loads((args.out_dir / f"{stem}.json").read_text())
        write_outputs(result, args.out_dir, stem)
        print(markdown_report(result))
        return 0
    result = run(cfg, cache_dir=args.cache_dir, progress=not args.quiet)
    json_path, md_path = write_outputs(result, args.out_dir, stem)
    print(markdown_report(result))
    print(f"{result['meta']['seconds']:.1f} s; wrote {json_path} and {md_path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
