"""Do Tables 1-4 of Rushmeier et al. (1995) hold on the suite's room, on the paper's terms?

Asked by issue 13.

    python -m benchmarks.paper_tables [--small] [--out DIR] [--cache-dir DIR] [-q]
                                      [--no-denoise] [--model-error-seed N] [--reanalyse [JSON]]

The paper compares captured ("measured") luminance images of a conference room under three
lighting set-ups with simulations of it. Here everything is rendered, in the suite's room
(:mod:`benchmarks.scenes.room`: ``downlights``, ``wall_washers``, ``indirect_fluorescent``), in
its left, middle and right views. The measured image M is a high-spp render from the lead's
reference cache (:func:`benchmarks.references.reference`, the mean of two independent halves)
when that module exists, otherwise rendered here. R is :func:`metric_core.random_image` of M
(seeded); F is :func:`metric_core.flat_image` of an albedo AOV with the ambient constant that
gives M's mean luminance.

Two experiments (:data:`EXPERIMENTS`), each with all four tables and the findings:

1. **Modelling error** (``"model"``, the paper's terms). The paper's S was a Radiance solution
   that differed from its photograph by the errors of its inputs (Sect. 1.2: luminaire data and
   aim, reflectances, registration), not by pixel noise. Here S is rendered from perturbed
   inputs (:func:`~benchmarks.paper_simulation.draw_model_error`, seeded and recorded: each
   luminaire's output off by 20-30%, each spot's aim by up to 2 deg, each reflectance by up to
   10%, each view's camera shifted by 0.2-0.5% of its width) at ``spp_model`` and denoised with
   OIDN, as M is (:func:`_denoise` says why). VB and B are coarser *models* of the same inputs
   at the same spp: direct light plus Cohen et al.'s (1988) ambient term
   (:func:`~benchmarks.paper_simulation.ambient_term`), and one indirect bounce plus the
   ambient term of the rest. W is S's model with its camera misregistration removed: the
   paper's warp of the simulation onto the measured geometry. F uses the perturbed scene.
   :func:`noise_floor` estimates how much of M(M; S) is still noise, from M's two halves.
2. **Monte Carlo noise** (``"noise"``, issue 4's tables, what the progressive stop sees). S is
   M's own scene at 1/8 of its spp; B is depth 4 and VB depth 3 at few spp; W is S with its
   camera shifted by ``shift_frac`` (a misregistration put in).

Every distance is :func:`metric_core.distance` on the RGB images (luminance by Rec. 709), at the
paper's 35 deg horizontal field of view (``fov_deg=35``, also the room camera's own) and
``luminance_scale = 100`` cd/m^2 per render unit (only Model 3 depends on it), with the paper's
periodic FFT; the modelling experiment is also computed with ``boundary="mirror"`` and
``"window"``. Ratios are :func:`metric_core.ratios`.

* Table 1: stages ``mse``, ``norm``, ``cube_root``, ``fft``, ``model1`` (Filt FFT); R/S and F/S for
  downlights and wall washers, W/S for wall washers; left view.
* Table 2: R/S and F/S for Models 1-3, downlights and wall washers, three views.
* Table 3: F/S, VB/S and B/S for Models 1-3, indirect fluorescents, three views.
* Table 4: ``M(SDL; SWW) / M(MDL; MWW)`` for Models 1-3, three views.

Each table is printed in the paper's layout with the paper's value beside ours, and
:func:`~benchmarks.paper_findings.verdicts` decides from the numbers, for ours and for the
paper's alike, which of the paper's findings hold.
:func:`~benchmarks.paper_resolution.resolution_study` measures each spectral model's change
between full and half resolution of the same (smooth, non-wrapping) images, per boundary.

The pieces: :mod:`benchmarks.paper_findings` (the paper's numbers, the verdicts),
:mod:`benchmarks.paper_simulation` (the input errors, the ambient term),
:mod:`benchmarks.paper_resolution` (the resolution study), :mod:`benchmarks.paper_report` (the
markdown); this module renders, computes the tables and runs it all.

Writes ``benchmarks/results/paper_tables.json`` (every number, every setting, the drawn model
errors, timings) and ``paper_tables.md`` (``paper_tables_small.*`` with ``--small``). Renders of
the modelling experiment are cached as EXR in the reference cache folder (``benchmarks/cache/``,
git-ignored). ``--small`` renders tiny images (48 x 34) at low spp through the same code path,
in seconds.

References
----------
[Rushmeier1995], [Cohen1988] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import argparse
import inspect
import os
import platform
import sys
import time
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

import metric_core as mc
from benchmarks import toolkit as tk
from benchmarks.paper_findings import (  # noqa: F401  (re-exported: the benchmark's vocabulary)
    EXPERIMENT_LABELS,
    EXPERIMENTS,
    FOV_DEG,
    LUMINANCE_SCALE,
    MODELS,
    PAPER,
    SETUPS,
    STAGES,
    VIEWS,
    metric_kwargs,
    verdicts,
)
from benchmarks.paper_report import markdown_report
from benchmarks.paper_resolution import resolution_study
from benchmarks.paper_simulation import (
    MODEL_ERROR_SEED,
    ModelError,
    ambient_term,
    draw_model_error,
)
from progressive import loop as controller
from progressive import mitsuba as adapter

#: Base seed of every simulation, random and albedo image (the measured image has its own).
SEED = 0x1995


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
FULL = Config(
    width=256,
    height=180,
    spp_measured=1024,
    spp_good=128,
    spp_bad=64,
    depth_bad=4,
    spp_very_bad=16,
    depth_very_bad=3,
    spp_albedo=16,
)
#: ``--small``: the same code path in seconds.
SMALL = Config(
    width=48,
    height=34,
    spp_measured=64,
    spp_good=8,
    spp_bad=4,
    depth_bad=4,
    spp_very_bad=2,
    depth_very_bad=3,
    spp_albedo=2,
    spp_model=32,
)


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


def _cached_render(
    setup: str, cfg: Config, spp: int, seed: int, cache_dir, **variant
) -> tuple[np.ndarray, dict]:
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
    kwargs: dict[str, Any] = {
        "width": cfg.width,
        "height": cfg.height,
        "spp": cfg.spp_measured,
        "view": view,
    }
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


class DenoiserMissing(RuntimeError):
    """pyoidn is not installed and the run denoises."""


def _denoiser():
    try:
        import pyoidn
    except ImportError as exc:
        raise DenoiserMissing(
            "the modelling-error tables denoise with pyoidn: pip install "
            "pyoidn (or run with --no-denoise)"
        ) from exc
    return pyoidn


def _denoise(image: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """Intel Open Image Denoise (pyoidn, HDR, albedo guide): a path trace made smooth.

    Why: the paper's M was a photograph and its S a Radiance solution, neither with per-pixel
    Monte Carlo noise; at the spp this machine affords, path-traced noise is larger than the
    modelling error (measured: the distance between two 512-spp renders of one scene is about
    twice that between the measured image and a simulation with +-25% light output). What the
    denoiser leaves is low-frequency blotches, much as a Radiance ambient cache leaves.
    """
    pyoidn = _denoiser()
    return np.asarray(
        pyoidn.denoise(
            np.ascontiguousarray(image, dtype=np.float32),
            np.ascontiguousarray(albedo, dtype=np.float32),
            None,
            hdr=True,
        ),
        dtype=np.float32,
    )


@dataclass
class _Job:
    label: str
    fn: Callable[[], Any]


def render_images(
    cfg: Config, *, cache_dir=None, progress: bool = True, model_error: ModelError | None = None
) -> tuple[dict, dict]:
    """Every image of both experiments: ``images[experiment][setup][view][kind]``, and info.

    Experiments (:data:`EXPERIMENTS`):

    * ``"model"``: S, W, VB and B from the perturbed inputs of ``model_error`` at
      ``cfg.spp_model``, denoised with the measured image when ``cfg.denoise``; F is the
      perturbed scene's albedo. VB is direct light plus the ambient term, B one indirect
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
                "seconds": round(time.perf_counter() - t0, 3),
                **extra,
            }

        jobs.append(_Job(f"{setup}/{view}/{kind}", run))

    def model_render(setup, view, kind, spp, **variant):
        image, extra = _cached_render(
            setup, cfg, spp, _seed(setup, view, "model", kind), cache_dir, view=view, **variant
        )
        return image, {
            "spp": spp,
            **extra,
            **{k: v for k, v in variant.items() if k in ("max_depth", "camera_shift_frac")},
        }

    def albedo(setup, view, spp_seed_kind, **variant):
        from benchmarks.scenes import scene_dict

        scene = scene_dict(setup, width=cfg.width, height=cfg.height, view=view, **variant)
        image = adapter.render_albedo(
            scene, spp=cfg.spp_albedo, seed=_seed(setup, view, spp_seed_kind) % 2**31
        )
        return image, {"albedo_spp": cfg.spp_albedo}

    for setup in SETUPS:
        for view in VIEWS:

            def mvar(registered=False, s=setup, v=view):
                return err.variant(s, v, registered=registered)

            timed(
                setup,
                view,
                "measured",
                lambda s=setup, v=view: _measured(s, v, cfg, cache_dir),
                "noise",
            )
            # Issue 4's noise experiment, unchanged.
            timed(
                setup,
                view,
                "simulated",
                lambda s=setup, v=view: (
                    _render(s, cfg, cfg.spp_good, _seed(s, v, "good"), view=v),
                    {"spp": cfg.spp_good, "max_depth": "scene default"},
                ),
                "noise",
            )
            if setup == "indirect_fluorescent":
                timed(
                    setup,
                    view,
                    "bad",
                    lambda s=setup, v=view: (
                        _render(
                            s, cfg, cfg.spp_bad, _seed(s, v, "bad"), view=v, max_depth=cfg.depth_bad
                        ),
                        {"spp": cfg.spp_bad, "max_depth": cfg.depth_bad},
                    ),
                    "noise",
                )
                timed(
                    setup,
                    view,
                    "very_bad",
                    lambda s=setup, v=view: (
                        _render(
                            s,
                            cfg,
                            cfg.spp_very_bad,
                            _seed(s, v, "very_bad"),
                            view=v,
                            max_depth=cfg.depth_very_bad,
                        ),
                        {"spp": cfg.spp_very_bad, "max_depth": cfg.depth_very_bad},
                    ),
                    "noise",
                )
            if setup == "wall_washers" and view == "left":
                timed(
                    setup,
                    view,
                    "warped",
                    lambda s=setup, v=view: (
                        _render(
                            s,
                            cfg,
                            cfg.spp_good,
                            _seed(s, v, "warped"),
                            view=v,
                            camera_shift_frac=cfg.shift_frac,
                        ),
                        {"spp": cfg.spp_good, "camera_shift_frac": cfg.shift_frac},
                    ),
                    "noise",
                )
            timed(setup, view, "albedo", lambda s=setup, v=view: albedo(s, v, "albedo"), "noise")
            # The modelling-error experiment: perturbed inputs, high spp.
            timed(
                setup,
                view,
                "model_simulated",
                lambda s=setup, v=view, mv=mvar: model_render(
                    s, v, "simulated", cfg.spp_model, **mv()
                ),
                "model",
            )
            timed(
                setup,
                view,
                "model_albedo",
                lambda s=setup, v=view, mv=mvar: albedo(s, v, "model_albedo", **mv()),
                "model",
            )
            if setup == "indirect_fluorescent":
                for kind, depth in (("direct", 2), ("one_bounce", 3)):
                    timed(
                        setup,
                        view,
                        f"model_{kind}",
                        lambda s=setup, v=view, mv=mvar, k=kind, d=depth: model_render(
                            s, v, k, cfg.spp_model, max_depth=d, **mv()
                        ),
                        "model",
                    )
            if setup == "wall_washers" and view == "left":
                timed(
                    setup,
                    view,
                    "model_warped",
                    lambda s=setup, v=view, mv=mvar: model_render(
                        s, v, "warped", cfg.spp_model, **mv(registered=True)
                    ),
                    "model",
                )
                timed(
                    setup,
                    view,
                    "model_warped_albedo",
                    lambda s=setup, v=view, mv=mvar: albedo(
                        s, v, "model_warped_albedo", **mv(registered=True)
                    ),
                    "model",
                )

    bar = tqdm(
        total=len(jobs), file=sys.stderr, disable=not progress, unit="image", desc="paper tables"
    )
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
    noise.update(
        {k: raw[k] for k in ("measured", "simulated", "bad", "very_bad", "warped") if k in raw}
    )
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
        render, guide = mi.pop("model_warped"), mi.pop("model_warped_albedo")
        mi["warped"] = {
            **guide,
            **render,
            "seconds": render["seconds"] + guide["seconds"],
            "denoised": cfg.denoise,
        }
    if "model_direct" in raw:
        direct = den(raw["model_direct"], albedo)
        bounced = den(raw["model_one_bounce"], albedo)
        amb_vb = ambient_term(direct, albedo)
        amb_b = ambient_term(bounced - direct, albedo)
        model["very_bad"] = direct + albedo * amb_vb
        model["bad"] = bounced + albedo * amb_b
        mi["very_bad"] = {
            "model": "direct light + ambient term",
            **mi.pop("model_direct"),
            "ambient": amb_vb.tolist(),
            "denoised": cfg.denoise,
        }
        mi["bad"] = {
            "model": "one indirect bounce + ambient term",
            **mi.pop("model_one_bounce"),
            "ambient": amb_b.tolist(),
            "denoised": cfg.denoise,
        }
    _flat_and_random(model, mi, albedo, mi.pop("model_albedo"), setup, view, "model_random")

    for _experiment, im, meta in (("noise", noise, ni), ("model", model, mi)):
        lum_m = mc.luminance(im["measured"])
        meta["measured"]["mean_luminance_cd_m2"] = _mean_cd_m2(im["measured"])
        for kind in ("simulated", "bad", "very_bad", "warped"):
            if kind in im:
                meta[kind]["rel_rms_vs_measured"] = _rel_rms(lum_m, mc.luminance(im[kind]))
                meta[kind]["mean_luminance_cd_m2"] = _mean_cd_m2(im[kind])


def _flat_and_random(im: dict, meta: dict, albedo, albedo_info, setup, view, seed_kind) -> None:
    """F: ``albedo`` lit by the ambient giving M's mean luminance; R: seeded noise of M's."""
    measured = im["measured"]
    ambient = float(
        mc.luminance(measured).mean(dtype=np.float64) / mc.luminance(albedo).mean(dtype=np.float64)
    )
    im["flat"] = mc.flat_image(albedo, ambient=ambient)
    im["random"] = mc.random_image(measured, seed=_seed(setup, view, seed_kind) % 2**31)
    meta["flat"] = {
        "ambient": ambient,
        **albedo_info,
        "mean_luminance_cd_m2": _mean_cd_m2(im["flat"]),
    }


def _mean_cd_m2(image) -> float:
    return float(mc.luminance(image).mean(dtype=np.float64)) * LUMINANCE_SCALE


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------


def compute_tables(images: dict, *, boundary: str = "periodic") -> dict:
    """Tables 1-4 from one experiment's images, in the structure of :data:`PAPER`."""
    kw = metric_kwargs(boundary)
    left = {s: images[s]["left"] for s in ("downlights", "wall_washers")}
    table1 = {}
    for stage in STAGES:
        r = {
            s: mc.ratios(_ratio_images(left[s], ("random", "flat", "warped")), model=stage, **kw)
            for s in left
        }
        table1[stage] = {
            "R/S": {s: r[s]["R/S"] for s in left},
            "F/S": {s: r[s]["F/S"] for s in left},
            "W/S": {"wall_washers": r["wall_washers"]["W/S"]},
        }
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
            table3["indirect_fluorescent"][v][m] = {
                "F/S": r["F/S"],
                "VB/S": r["VB/S"],
                "B/S": r["B/S"],
            }
    table4 = {}
    for v in VIEWS:
        dl, ww = images["downlights"][v], images["wall_washers"][v]
        table4[v] = {
            m: mc.distance(dl["simulated"], ww["simulated"], model=m, **kw)
            / mc.distance(dl["measured"], ww["measured"], model=m, **kw)
            for m in MODELS
        }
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
    kw = metric_kwargs(boundary)
    factor = (1.0 + cfg.spp_measured / cfg.spp_model) / 4.0
    for setup in SETUPS:
        im = images[setup]["left"]
        if "measured_halves" not in im:
            return None
        a, b = im["measured_halves"]
        out[setup] = {
            m: factor
            * mc.distance(a, b, model=m, **kw)
            / mc.distance(im["measured"], im["simulated"], model=m, **kw)
            for m in ("mse", *MODELS)
        }
    return out


# --------------------------------------------------------------------------------------------
# Run
# --------------------------------------------------------------------------------------------


def run(
    cfg: Config = FULL,
    *,
    cache_dir=None,
    progress: bool = True,
    model_error: ModelError | None = None,
) -> dict:
    """Render, compute both experiments' tables and verdicts; return a JSON-able dict."""
    if cfg.denoise:
        _denoiser()  # before any rendering
    started = datetime.now(UTC)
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
            "rel_rms": {
                "simulated": float(np.median(sims)),
                "measured": float(np.median(own)) if own else None,
            },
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
    tk.write_json(json_path, result, indent=2, allow_nan=False)
    tk.write_text(md_path, title + markdown_report(result))
    return json_path, md_path


def _seed_arg(text: str) -> int:
    try:
        seed = int(text)
    except ValueError:
        seed = -1
    if seed < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return seed


CLI = tk.Cli(
    __name__,
    __doc__,
    small=True,
    out=True,
    reanalyse="paper_tables[_small][_seedN].json in --out; the .md rewritten",
)
CLI.add_argument(
    "--cache-dir",
    type=Path,
    default=None,
    help="render cache folder (default: benchmarks.references')",
)
CLI.add_argument(
    "--no-denoise", action="store_true", help="do not denoise M and the modelling-error simulations"
)
CLI.add_argument(
    "--model-error-seed",
    type=_seed_arg,
    default=MODEL_ERROR_SEED,
    help="seed of the simulation's input errors (another seed writes paper_tables[_small]_seedN.*)",
)
CLI.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def _main(args) -> int:
    cfg = SMALL if args.small else FULL
    if args.no_denoise:
        cfg = replace(cfg, denoise=False)
    stem = (
        "paper_tables"
        + ("_small" if args.small else "")
        + (f"_seed{args.model_error_seed}" if args.model_error_seed != MODEL_ERROR_SEED else "")
    )
    if (saved := tk.saved_results(args, f"{stem}.json")) is not None:
        result = tk.read_json(saved)
        write_outputs(result, saved.parent, saved.stem)
        print(markdown_report(result))
        return 0
    try:
        result = run(
            cfg,
            cache_dir=args.cache_dir,
            progress=not args.quiet,
            model_error=draw_model_error(args.model_error_seed),
        )
    except DenoiserMissing as exc:
        raise tk.BadInput(exc) from None
    json_path, md_path = write_outputs(result, args.out, stem)
    print(markdown_report(result))
    tk.log(f"{result['meta']['seconds']:.1f} s; wrote {json_path} and {md_path}")
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    raise SystemExit(main())
