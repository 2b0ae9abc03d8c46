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
  (:func:`progressive.mitsuba_adapter.render_albedo`), with the ambient constant that gives the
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
from dataclasses import asdict, dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

import numpy as np

import metric_core as mc
from progressive import controller
from progressive import mitsuba_adapter as adapter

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

#: The two experiments: S differs from M by modelling error (the paper's terms, issue 13) or by
#: Monte Carlo noise (issue 4's tables, what the progressive stop sees).
EXPERIMENTS = ("model", "noise")
EXPERIMENT_LABELS = {"model": "Modelling error: simulations from perturbed inputs (the paper's "
                              "terms)",
                     "noise": "Monte Carlo noise: S is M's scene at fewer spp (what the "
                              "progressive stop sees)"}
EXPERIMENT_SHORT = {"model": "modelling error", "noise": "noise"}


@dataclass(frozen=True)
class Config:
    """Resolution and sampling of one run.

    ``spp_model`` is the spp of every render of the modelling-error experiment (S, W and the
    direct and one-bounce renders behind VB and B); ``denoise`` denoises them and M there.
    The other spp belong to the noise experiment.
    """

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
    spp_model: int = 512
    denoise: bool = True


#: The full run: half the paper's 512 x 360 in each direction.
FULL = Config(width=256, height=180, spp_measured=1024, spp_good=128, spp_bad=64, depth_bad=4,
              spp_very_bad=16, depth_very_bad=3, spp_albedo=16)
#: ``--small``: the same code path in seconds.
SMALL = Config(width=48, height=34, spp_measured=64, spp_good=8, spp_bad=4, depth_bad=4,
               spp_very_bad=2, depth_very_bad=3, spp_albedo=2, spp_model=32)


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
# The modelling errors of a simulation (the paper's Sect. 1.2), drawn from a seeded generator
# --------------------------------------------------------------------------------------------

#: Each luminaire's output is off by a relative amount drawn from this range, with a random sign
#: (the issue's +-20-30%; the paper: fixture data and lamp output are uncertain).
LIGHT_ERROR_FRAC = (0.20, 0.30)
#: Each surface's reflectance is scaled by U(1 - x, 1 + x) (the paper: "significant variations
#: exist in all of the surfaces due to texture, aging and dirt").
ALBEDO_ERROR_FRAC = 0.10
#: Each spot's aim is tilted by U(-x, x) degrees about x and about z ("a few degrees uncertainty
#: in the orientation of the bulb").
AIM_ERROR_DEG = 2.0
#: Each view's camera is shifted sideways by this fraction of the view's width, random sign: a
#: small misregistration of the simulated camera against the measured one (0.2-0.5% is 0.5-1.3
#: px at 256 px), the same for every set-up of a view (one camera per view).
CAMERA_ERROR_FRAC = (0.002, 0.005)
#: Seed of the modelling-error generator.
MODEL_ERROR_SEED = 1995


@dataclass(frozen=True)
class ModelError:
    """One draw of the simulation's input errors: what makes S differ from M in the paper.

    Attributes
    ----------
    seed : int
    light_scale : dict
        Set-up -> one output factor per luminaire (:data:`benchmarks.scenes.room.LUMINAIRES`).
    aim_deg : dict
        Set-up -> one (x_deg, z_deg) tilt per luminaire, or None (the uplit tubes have no aim).
    albedo_scale : dict
        Surface (:data:`benchmarks.scenes.room.ALBEDO` key) -> reflectance factor, one room.
    camera_shift_frac : dict
        View -> sideways camera shift, fraction of the view's width.
    """

    seed: int
    light_scale: dict
    aim_deg: dict
    albedo_scale: dict
    camera_shift_frac: dict

    def variant(self, setup: str, view: str, *, registered: bool = False) -> dict:
        """Scene variant keywords of the simulation of ``setup`` in ``view``.

        ``registered`` drops the camera misregistration and keeps every other error: the
        paper's warped image W, whose geometry was warped onto the measured one.
        """
        return {"light_scale": self.light_scale[setup], "aim_deg": self.aim_deg[setup],
                "albedo_scale": self.albedo_scale,
                "camera_shift_frac": 0.0 if registered else self.camera_shift_frac[view]}


def draw_model_error(seed: int = MODEL_ERROR_SEED) -> ModelError:
    """The simulation's input errors, drawn from ``numpy.random.default_rng(seed)``."""
    from benchmarks.scenes import room

    rng = np.random.default_rng(seed)

    def signed(lo, hi, n):
        return [float(x) for x in rng.uniform(lo, hi, n) * rng.choice([-1.0, 1.0], n)]

    light, aim = {}, {}
    for setup in SETUPS:
        n = room.LUMINAIRES[setup]
        light[setup] = [1.0 + e for e in signed(*LIGHT_ERROR_FRAC, n)]
        tilts = rng.uniform(-AIM_ERROR_DEG, AIM_ERROR_DEG, (n, 2))
        aim[setup] = (None if setup == "indirect_fluorescent"
                      else [[float(a), float(b)] for a, b in tilts])
    albedo = {k: float(rng.uniform(1 - ALBEDO_ERROR_FRAC, 1 + ALBEDO_ERROR_FRAC))
              for k in room.ALBEDO}
    camera = dict(zip(VIEWS, signed(*CAMERA_ERROR_FRAC, len(VIEWS))))
    return ModelError(seed, light, aim, albedo, camera)


def ambient_term(unshot: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """Cohen et al.'s (1988) ambient radiance, per channel: ``mean(unshot) / (1 - mean(albedo))``.

    The light not yet propagated (``unshot``, the radiance of the last bounce computed), spread
    evenly over a closed room of mean reflectance ``rho`` and interreflected without end
    (``1 + rho + rho^2 + ... = 1 / (1 - rho)``). A pixel of albedo ``a`` then gets ``a * ambient``
    more light. Means are over the image, standing in for the paper's area-weighted means over
    the surfaces.
    """
    rho = albedo.reshape(-1, 3).mean(axis=0, dtype=np.float64)
    return (unshot.reshape(-1, 3).mean(axis=0, dtype=np.float64) / (1.0 - rho)).astype(np.float32)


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


def _cached_render(setup: str, cfg: Config, spp: int, seed: int, cache_dir,
                   **variant) -> tuple[np.ndarray, dict]:
    """:func:`_render` through an EXR cache keyed on the scene dict, Mitsuba, spp and seed."""
    from benchmarks import references
    from benchmarks.scenes import scene_dict

    scene = scene_dict(setup, width=cfg.width, height=cfg.height, **variant)
    key = references.scene_key(scene, spp=spp, seed=seed)
    path = Path(cache_dir or references.CACHE_DIR) / f"paper-{setup}.{key}.exr"
    if path.exists():
        return mc.read_image(path), {"cache": path.name}
    image = _render(setup, cfg, spp, seed, **variant)
    path.parent.mkdir(parents=True, exist_ok=True)
    mc.write_exr(path, image)
    return image, {"cache": path.name}


def _measured(setup: str, view: str, cfg: Config, cache_dir) -> tuple[np.ndarray, dict]:
    """The measured image and where it came from (its two halves too, when known)."""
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
        info["halves"] = (np.asarray(a, np.float32), np.asarray(b, np.float32))
    return np.asarray(ref.image, dtype=np.float32), info


def _rel_rms(reference_lum: np.ndarray, test_lum: np.ndarray) -> float:
    d = test_lum.astype(np.float64) - reference_lum.astype(np.float64)
    return float(np.sqrt(np.mean(d * d)) / reference_lum.mean(dtype=np.float64))


def _denoise(image: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """Intel Open Image Denoise (pyoidn, HDR, albedo guide): a path trace made smooth.

    Why: the paper's M was a photograph and its S a Radiance solution, neither with per-pixel
    Monte Carlo noise; at the spp this machine affords, path-traced noise is larger than the
    modelling error (measured: the distance between two 512-spp renders of one scene is about
    twice that between the measured image and a simulation with +-25% light output). What the
    denoiser leaves is low-frequency blotches, much as a Radiance ambient cache leaves.
    """
    try:
        import pyoidn
    except ImportError as exc:
        raise RuntimeError("the modelling-error tables denoise with pyoidn: pip install pyoidn "
                           "(or run with --no-denoise)") from exc
    return np.asarray(pyoidn.denoise(np.ascontiguousarray(image, dtype=np.float32),
                                     np.ascontiguousarray(albedo, dtype=np.float32), None,
                                     hdr=True), dtype=np.float32)


@dataclass
class _Job:
    label: str
    fn: Callable[[], Any]


def render_images(cfg: Config, *, cache_dir=None, progress: bool = True,
                  model_error: ModelError | None = None) -> tuple[dict, dict]:
    """Every image of both experiments: ``images[experiment][setup][view][kind]``, and info.

    Experiments (:data:`EXPERIMENTS`):

    * ``"model"``: S, W, VB and B from the perturbed inputs of ``model_error`` at
      ``cfg.spp_model``, denoised with the measured image when ``cfg.denoise``; F is the
      perturbed scene's albedo. VB is direct light plus :func:`ambient_term`, B one indirect
      bounce plus the ambient term of the rest, S the full solution.
    * ``"noise"``: S is the measured scene at ``cfg.spp_good``, VB and B truncated paths at few
      spp, W is S with the camera shifted by ``cfg.shift_frac`` (issue 4's tables).

    Kinds: ``measured``, ``simulated``, ``random``, ``flat``; ``very_bad`` and ``bad`` for the
    indirect fluorescents; ``warped`` for the wall washers' left view.
    """
    from tqdm import tqdm

    adapter.select_variant("auto")
    err = model_error or draw_model_error()
    raw: dict = {s: {v: {} for v in VIEWS} for s in SETUPS}
    info: dict = {e: {s: {v: {} for v in VIEWS} for s in SETUPS} for e in EXPERIMENTS}
    jobs: list[_Job] = []

    def timed(setup, view, kind, fn, experiment):
        def run():
            t0 = time.perf_counter()
            result, extra = fn()
            raw[setup][view][kind] = result
            info[experiment][setup][view][kind] = {
                "seconds": round(time.perf_counter() - t0, 3), **extra}
        jobs.append(_Job(f"{setup}/{view}/{kind}", run))

    def model_render(setup, view, kind, spp, **variant):
        image, extra = _cached_render(setup, cfg, spp, _seed(setup, view, "model", kind),
                                      cache_dir, view=view, **variant)
        return image, {"spp": spp, **extra, **{k: v for k, v in variant.items()
                                               if k in ("max_depth", "camera_shift_frac")}}

    def albedo(setup, view, spp_seed_kind, **variant):
        from benchmarks.scenes import scene_dict

        scene = scene_dict(setup, width=cfg.width, height=cfg.height, view=view, **variant)
        image = adapter.render_albedo(scene, spp=cfg.spp_albedo,
                                      seed=_seed(setup, view, spp_seed_kind) % 2**31)
        return image, {"albedo_spp": cfg.spp_albedo}

    for setup in SETUPS:
        for view in VIEWS:
            def mvar(registered=False, s=setup, v=view):
                return err.variant(s, v, registered=registered)
            timed(setup, view, "measured",
                  lambda s=setup, v=view: _measured(s, v, cfg, cache_dir), "noise")
            # Issue 4's noise experiment, unchanged.
            timed(setup, view, "simulated", lambda s=setup, v=view: (
                _render(s, cfg, cfg.spp_good, _seed(s, v, "good"), view=v),
                {"spp": cfg.spp_good, "max_depth": "scene default"}), "noise")
            if setup == "indirect_fluorescent":
                timed(setup, view, "bad", lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_bad, _seed(s, v, "bad"), view=v,
                            max_depth=cfg.depth_bad),
                    {"spp": cfg.spp_bad, "max_depth": cfg.depth_bad}), "noise")
                timed(setup, view, "very_bad", lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_very_bad, _seed(s, v, "very_bad"), view=v,
                            max_depth=cfg.depth_very_bad),
                    {"spp": cfg.spp_very_bad, "max_depth": cfg.depth_very_bad}), "noise")
            if setup == "wall_washers" and view == "left":
                timed(setup, view, "warped", lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_good, _seed(s, v, "warped"), view=v,
                            camera_shift_frac=cfg.shift_frac),
                    {"spp": cfg.spp_good, "camera_shift_frac": cfg.shift_frac}), "noise")
            timed(setup, view, "albedo",
                  lambda s=setup, v=view: albedo(s, v, "albedo"), "noise")
            # The modelling-error experiment: perturbed inputs, high spp.
            timed(setup, view, "model_simulated", lambda s=setup, v=view, mv=mvar: model_render(
                s, v, "simulated", cfg.spp_model, **mv()), "model")
            timed(setup, view, "model_albedo",
                  lambda s=setup, v=view, mv=mvar: albedo(s, v, "model_albedo", **mv()), "model")
            if setup == "indirect_fluorescent":
                for kind, depth in (("direct", 2), ("one_bounce", 3)):
                    timed(setup, view, f"model_{kind}",
                          lambda s=setup, v=view, mv=mvar, k=kind, d=depth: model_render(
                              s, v, k, cfg.spp_model, max_depth=d, **mv()), "model")
            if setup == "wall_washers" and view == "left":
                timed(setup, view, "model_warped", lambda s=setup, v=view, mv=mvar: model_render(
                    s, v, "warped", cfg.spp_model, **mv(registered=True)), "model")
                timed(setup, view, "model_warped_albedo", lambda s=setup, v=view, mv=mvar: albedo(
                    s, v, "model_warped_albedo", **mv(registered=True)), "model")

    bar = tqdm(total=len(jobs), file=sys.stderr, disable=not progress, unit="image",
               desc="paper tables")
    for job in jobs:
        bar.set_postfix_str(job.label)
        job.fn()
        bar.update(1)
    bar.close()

    images = {e: {s: {v: {} for v in VIEWS} for s in SETUPS} for e in EXPERIMENTS}
    for setup in SETUPS:
        for view in VIEWS:
            _assemble(setup, view, raw[setup][view], images, info, cfg)
    return images, info


def _assemble(setup, view, raw, images, info, cfg) -> None:
    """Both experiments' images of one view from its renders (denoising, F, R, VB, B)."""
    noise, model = images["noise"][setup][view], images["model"][setup][view]
    ni, mi = info["noise"][setup][view], info["model"][setup][view]
    measured = raw["measured"]
    halves = ni["measured"].pop("halves", None)
    noise.update({k: raw[k] for k in ("measured", "simulated", "bad", "very_bad", "warped")
                  if k in raw})
    _flat_and_random(noise, ni, raw["albedo"], ni.pop("albedo"), setup, view, "random")

    albedo = raw["model_albedo"]
    den = (lambda image, guide: _denoise(image, guide)) if cfg.denoise else (lambda i, g: i)
    model["measured"] = den(measured, raw["albedo"])
    mi["measured"] = {"source": ni["measured"]["source"], "denoised": cfg.denoise}
    if halves is not None:
        # The residual noise after denoising, from the two independent halves of M.
        model["measured_halves"] = tuple(den(h, raw["albedo"]) for h in halves)
    model["simulated"] = den(raw["model_simulated"], albedo)
    mi["simulated"] = {**mi.pop("model_simulated"), "denoised": cfg.denoise}
    if "model_warped" in raw:
        model["warped"] = den(raw["model_warped"], raw["model_warped_albedo"])
        mi["warped"] = {**mi.pop("model_warped"), **mi.pop("model_warped_albedo"),
                        "denoised": cfg.denoise}
    if "model_direct" in raw:
        direct = den(raw["model_direct"], albedo)
        bounced = den(raw["model_one_bounce"], albedo)
        amb_vb = ambient_term(direct, albedo)
        amb_b = ambient_term(bounced - direct, albedo)
        model["very_bad"] = direct + albedo * amb_vb
        model["bad"] = bounced + albedo * amb_b
        mi["very_bad"] = {"model": "direct light + ambient term", **mi.pop("model_direct"),
                          "ambient": amb_vb.tolist(), "denoised": cfg.denoise}
        mi["bad"] = {"model": "one indirect bounce + ambient term", **mi.pop("model_one_bounce"),
                     "ambient": amb_b.tolist(), "denoised": cfg.denoise}
    _flat_and_random(model, mi, albedo, mi.pop("model_albedo"), setup, view, "model_random")

    for experiment, im, meta in (("noise", noise, ni), ("model", model, mi)):
        lum_m = mc.luminance(im["measured"])
        meta["measured"]["mean_luminance_cd_m2"] = _mean_cd_m2(im["measured"])
        for kind in ("simulated", "bad", "very_bad", "warped"):
            if kind in im:
                meta[kind]["rel_rms_vs_measured"] = _rel_rms(lum_m, mc.luminance(im[kind]))


def _flat_and_random(im: dict, meta: dict, albedo, albedo_info, setup, view, seed_kind) -> None:
    """F: ``albedo`` lit by the ambient giving M's mean luminance; R: seeded noise of M's."""
    measured = im["measured"]
    ambient = float(mc.luminance(measured).mean(dtype=np.float64)
                    / mc.luminance(albedo).mean(dtype=np.float64))
    im["flat"] = mc.flat_image(albedo, ambient=ambient)
    im["random"] = mc.random_image(measured, seed=_seed(setup, view, seed_kind) % 2**31)
    meta["flat"] = {"ambient": ambient, **albedo_info,
                    "mean_luminance_cd_m2": _mean_cd_m2(im["flat"])}


def _mean_cd_m2(image) -> float:
    return float(mc.luminance(image).mean(dtype=np.float64)) * LUMINANCE_SCALE


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------

def _metric_kwargs(boundary: str = "periodic") -> dict:
    return {"fov_deg": FOV_DEG, "luminance_scale": LUMINANCE_SCALE, "boundary": boundary}


def compute_tables(images: dict, *, boundary: str = "periodic") -> dict:
    """Tables 1-4 from one experiment's images, in the structure of :data:`PAPER`."""
    kw = _metric_kwargs(boundary)
    left = {s: images[s]["left"] for s in ("downlights", "wall_washers")}
    table1 = {}
    for stage in STAGES:
        r = {s: mc.ratios(_ratio_images(left[s], ("random", "flat", "warped")), model=stage, **kw)
             for s in left}
        table1[stage] = {"R/S": {s: r[s]["R/S"] for s in left},
                         "F/S": {s: r[s]["F/S"] for s in left},
                         "W/S": {"wall_washers": r["wall_washers"]["W/S"]}}
    table2 = {s: {v: {} for v in VIEWS} for s in ("downlights", "wall_washers")}
    for s in table2:
        for v in VIEWS:
            for m in MODELS:
                r = mc.ratios(_ratio_images(images[s][v], ("random", "flat")), model=m, **kw)
                table2[s][v][m] = {"R/S": r["R/S"], "F/S": r["F/S"]}
    table3 = {"indirect_fluorescent": {v: {} for v in VIEWS}}
    for v in VIEWS:
        im = images["indirect_fluorescent"][v]
        for m in MODELS:
            r = mc.ratios(_ratio_images(im, ("flat", "very_bad", "bad")), model=m, **kw)
            table3["indirect_fluorescent"][v][m] = {"F/S": r["F/S"], "VB/S": r["VB/S"],
                                                     "B/S": r["B/S"]}
    table4 = {}
    for v in VIEWS:
        dl, ww = images["downlights"][v], images["wall_washers"][v]
        table4[v] = {m: mc.distance(dl["simulated"], ww["simulated"], model=m, **kw)
                     / mc.distance(dl["measured"], ww["measured"], model=m, **kw)
                     for m in MODELS}
    return {"table1": table1, "table2": table2, "table3": table3, "table4": table4}


def _ratio_images(im: dict, kinds) -> dict:
    return {k: im[k] for k in ("measured", "simulated", *kinds) if k in im}


def noise_floor(images: dict, cfg: Config, *, boundary: str = "periodic") -> dict | None:
    """How much of S is residual noise, per model, in the left views (None without halves).

    ``M_a`` and ``M_b`` are the measured image's two independent halves (``spp_measured / 2``
    each), each treated as the measured image is (denoised in the modelling experiment). If the
    noise adds like a variance that falls as 1/spp, ``M(M_a; M_b)`` is twice one half's noise,
    and the noise inside ``M(M; S)`` is M's plus S's; so its share is
    ``M(M_a; M_b) (1 + spp_measured / spp_model) / (4 M(M; S))``. Only an estimate: the
    magnitude metrics do not add exactly like variances, and a denoiser's residual does not
    fall exactly as 1/spp.
    """
    out = {}
    kw = _metric_kwargs(boundary)
    factor = (1.0 + cfg.spp_measured / cfg.spp_model) / 4.0
    for setup in SETUPS:
        im = images[setup]["left"]
        if "measured_halves" not in im:
            return None
        a, b = im["measured_halves"]
        out[setup] = {m: factor * mc.distance(a, b, model=m, **kw)
                      / mc.distance(im["measured"], im["simulated"], model=m, **kw)
                      for m in ("mse", *MODELS)}
    return out


#: The pairs of the resolution study: (label, first image, second image) per view.
RESOLUTION_PAIRS = (("M;S", "measured", "simulated"), ("M;F", "measured", "flat"),
                    ("M;W", "measured", "warped"), ("M;VB", "measured", "very_bad"),
                    ("M;B", "measured", "bad"))


def _half_resolution(image: np.ndarray) -> np.ndarray:
    """2 x 2 box average: the same content (the same 35 deg) in half the pixels."""
    h, w = image.shape[0] // 2 * 2, image.shape[1] // 2 * 2
    x = image[:h, :w]
    return (0.25 * (x[0::2, 0::2] + x[1::2, 0::2] + x[0::2, 1::2] + x[1::2, 1::2])).astype(
        np.float32)


def resolution_study(images: dict) -> dict:
    """Each spectral model's distance at half the resolution over at full, per boundary.

    The modelling experiment's images are smooth (high spp, denoised), so halving the pixels
    keeps their content; the room's frame does not wrap (its left and right edges differ). For
    every pair of :data:`RESOLUTION_PAIRS` in every view, and the Table 4 pairs (SDL; SWW) and
    (MDL; MWW), ``d(half) / d(full)`` under each :data:`metric_core.BOUNDARIES`; 1 is
    resolution-independent.
    """
    pairs = []
    for setup in SETUPS:
        for view in VIEWS:
            im = images[setup][view]
            for label, x, y in RESOLUTION_PAIRS:
                if x in im and y in im:
                    pairs.append((f"{setup}/{view} {label}", im[x], im[y]))
    for view in VIEWS:
        for kind, tag in (("simulated", "SDL;SWW"), ("measured", "MDL;MWW")):
            pairs.append((f"{view} {tag}", images["downlights"][view][kind],
                          images["wall_washers"][view][kind]))
    half = [(label, _half_resolution(a), _half_resolution(b)) for label, a, b in pairs]
    out: dict = {"pairs": [p[0] for p in pairs],
                 "full_px": list(pairs[0][1].shape[:2]), "half_px": list(half[0][1].shape[:2]),
                 "ratios": {}, "summary": {}}
    for model in ("fft", *MODELS):
        out["ratios"][model], out["summary"][model] = {}, {}
        for boundary in mc.BOUNDARIES:
            kw = _metric_kwargs(boundary)
            r = [mc.distance(a2, b2, model=model, **kw) / mc.distance(a, b, model=model, **kw)
                 for (_, a, b), (_, a2, b2) in zip(pairs, half)]
            dev = np.abs(np.log(r))
            out["ratios"][model][boundary] = r
            out["summary"][model][boundary] = {
                "median_abs_change": float(np.expm1(np.median(dev))),
                "max_abs_change": float(np.expm1(np.max(dev))),
                "median_ratio": float(np.median(r))}
    return out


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
    lines = ["| Finding | " + " | ".join(c[1] for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for i, finding in enumerate(result["paper_verdicts"]):
        cells = [_holds(c[2][i]) for c in cols]
        lines.append(f"| {finding['finding']} | " + " | ".join(
            cells[:1] + [f"**{x}**" for x in cells[1:]]) + " |")
    return "\n".join(lines)


def _csf_note(tables: dict, cfg: dict) -> list[str]:
    """Computed note: what the CSF step (FFT -> Filt FFT) does to F/S, and the CSF's range."""
    t1 = tables["table1"]
    lowest, nyquist = 1.0 / FOV_DEG, cfg["width"] / 2.0 / FOV_DEG
    gain = {name: float(fn(np.array([nyquist]))[0] / fn(np.array([lowest]))[0])
            for name, fn in (("Model 1", lambda f: mc.csf.mannos_sakrison(f, c=0.144)),
                             ("Model 3", mc.csf.daly_paper))}
    steps = "; ".join(f"{SETUP_LABELS[s]} {_fmt(t1['fft']['F/S'][s])} -> "
                      f"{_fmt(t1['model1']['F/S'][s])}" for s in ("downlights", "wall_washers"))
    return [
        f"The CSF step of Table 1 (FFT -> Filt FFT) takes F/S from {steps}. At "
        f"{cfg['width']} px over {FOV_DEG:g} deg the CSFs weight the highest frequency "
        f"({nyquist:.2f} cpd) "
        + " and ".join(f"{g:.0f}x ({n})" for n, g in gain.items())
        + f" more than the lowest ({lowest:.3f} cpd).",
        "",
    ]


def _model_error_lines(err: dict) -> list[str]:
    light = "; ".join(f"{SETUP_LABELS[s]} " + ", ".join(f"{x:.2f}" for x in v)
                      for s, v in err["light_scale"].items())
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
        return ["Residual noise share of S: not known (the measured images came without "
                "halves).", ""]
    rows = ["| Set-up (left view) | MSE | Model 1 | Model 2 | Model 3 |", "|---|---|---|---|---|"]
    for s, v in floor.items():
        rows.append(f"| {SETUP_LABELS[s]} | " + " | ".join(
            f"{v[m]:.2f}" for m in ("mse", *MODELS)) + " |")
    return ["Residual noise share of M(M; S), estimated from the two independent halves of M "
            "(`noise_floor`; 0 = S differs from M by modelling error only, 1 = by noise only):",
            "",
            *rows, ""]


def markdown_resolution(study: dict) -> str:
    lines = [f"Resolution study: {len(study['pairs'])} image pairs of the modelling experiment "
             f"(every view; M against S, F, W, VB, B, and Table 4's pairs) at "
             f"{study['full_px'][1]} x {study['full_px'][0]} px and, 2 x 2 box-averaged, "
             f"{study['half_px'][1]} x {study['half_px'][0]} px, the same 35 deg. Each cell: "
             f"median (max) of abs(d_half / d_full - 1) over the pairs.", "",
             "| Model | " + " | ".join(mc.BOUNDARIES) + " |",
             "|---|" + "---|" * len(mc.BOUNDARIES)]
    for model, by_b in study["summary"].items():
        label = STAGE_LABELS.get(model, model) if model == "fft" else f"Model {model[-1]}"
        lines.append(f"| {label} | " + " | ".join(
            f"{100 * v['median_abs_change']:.1f}% ({100 * v['max_abs_change']:.0f}%)"
            for v in by_b.values()) + " |")
    return "\n".join(lines)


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
        f"{model['rel_rms']['simulated']:.3f}.",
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
        + (f", M's own {noise['rel_rms']['measured']:.3f}"
           if noise["rel_rms"].get("measured") is not None else "")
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


# --------------------------------------------------------------------------------------------
# Run
# --------------------------------------------------------------------------------------------

def run(cfg: Config = FULL, *, cache_dir=None, progress: bool = True,
        model_error: ModelError | None = None) -> dict:
    """Render, compute both experiments' tables and verdicts; return a JSON-able dict."""
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    err = model_error or draw_model_error()
    images, info = render_images(cfg, cache_dir=cache_dir, progress=progress, model_error=err)
    t_render = time.perf_counter() - t0
    variant, _ = adapter.select_variant("auto")
    sources = {info["noise"][s][v]["measured"]["source"] for s in SETUPS for v in VIEWS}
    experiments = {}
    for e in EXPERIMENTS:
        # The noise experiment's S is noise: mirror and window would only repeat it.
        boundaries = list(mc.BOUNDARIES) if e == "model" else ["periodic"]
        tables = {b: compute_tables(images[e], boundary=b) for b in boundaries}
        sims = [info[e][s][v]["simulated"]["rel_rms_vs_measured"] for s in SETUPS for v in VIEWS]
        own = [info[e][s][v]["measured"].get("noise_rel_rms") for s in SETUPS for v in VIEWS]
        own = [x for x in own if x is not None]
        experiments[e] = {
            "label": EXPERIMENT_LABELS[e],
            "images": info[e],
            "rel_rms": {"simulated": float(np.median(sims)),
                        "measured": float(np.median(own)) if own else None},
            "tables": tables,
            "verdicts": {b: verdicts(t) for b, t in tables.items()},
        }
    experiments["model"]["noise_floor"] = noise_floor(images["model"], cfg)
    experiments["model"]["resolution"] = resolution_study(images["model"])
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
        "model_error": asdict(err),
        "experiments": experiments,
        "paper": PAPER,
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
                        help="render cache folder (default: benchmarks.references')")
    parser.add_argument("--no-denoise", action="store_true",
                        help="do not denoise M and the modelling-error simulations")
    parser.add_argument("--model-error-seed", type=int, default=MODEL_ERROR_SEED,
                        help="seed of the simulation's input errors")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--markdown-only", action="store_true",
                        help="render nothing: rewrite the .md from the run's existing .json")
    args = parser.parse_args(argv)
    cfg = SMALL if args.small else FULL
    if args.no_denoise:
        cfg = replace(cfg, denoise=False)
    stem = "paper_tables_small" if args.small else "paper_tables"
    if args.markdown_only:
        result = json.loads((args.out_dir / f"{stem}.json").read_text())
        write_outputs(result, args.out_dir, stem)
        print(markdown_report(result))
        return 0
    result = run(cfg, cache_dir=args.cache_dir, progress=not args.quiet,
                 model_error=draw_model_error(args.model_error_seed))
    json_path, md_path = write_outputs(result, args.out_dir, stem)
    print(markdown_report(result))
    print(f"{result['meta']['seconds']:.1f} s; wrote {json_path} and {md_path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
