"""Does our JOD model (metric_core.cvvdp) give ColorVideoVDP 0.5.7's JOD on the pairs we judge?

    nice -n 10 python -m benchmarks.jod_agreement    # renders (cached), judges, writes results
    python -m benchmarks.jod_agreement --reanalyse   # the tables again from the saved JSON

Pairs (test, reference), judged by both on the protocol's display (:mod:`benchmarks.judge`:
1000 cd/m^2 peak, contrast 1e5, 10 lux, ``BT.709-linear``), each at its own ppd and cd/m^2 per
render unit:

* ``render``: every suite scene (:mod:`benchmarks.scenes`) at :data:`WIDTH_PX` wide, Monte Carlo
  noise at :data:`TEST_SPPS` spp against a :data:`REFERENCE_SPP` render of the same scene, ppd
  cycling through 30, 60 and 90;
* ``blur``, ``colour``: a suite reference blurred (Gaussian, 0.7 and 1.5 px) or colour-shifted;
* ``texture``: seeded procedural textures (lognormal noise, smoothed, with a checkerboard) with
  additive noise, at odd sizes;
* ``dim``, ``bright``: render pairs at 2 and at 1000 cd/m^2 per unit (the bright ones clip at
  the display's peak);
* ``large``: 960 x 540 and 1920 x 1080 procedural pairs.

Reported: per pair both JODs and ``|dJOD|``; overall and per kind the median and maximum. Also,
ours only, what two of cvvdp's details are worth on the same pairs (an ablation): the pyramid's
column-edge rule (:func:`metric_core.cvvdp.pyramid.reduce`, ``cvvdp_edge=False`` instead) and the
differentiable power ``(x + eps)^p - eps^p`` of the pooling (plain powers instead). The
judge is :func:`benchmarks.toolkit.judge` (its PyTorch threads in the recorded protocol). Results: ``benchmarks/results/jod_agreement.{json,md}``.
"""

from __future__ import annotations

import os
import time

import numpy as np

import metric_core as mc
from benchmarks import toolkit as tk

CLI = tk.Cli(__name__, __doc__, out=True, reanalyse=True, judge=True)
RESULTS_JSON = "jod_agreement.json"
WIDTH_PX = 192
REFERENCE_SPP = 256
TEST_SPPS = (2, 8, 32)
TEST_SEED = 0x19AD
PPDS = (30.0, 60.0, 90.0)
NORMAL_CD_M2 = 100.0
DIM_CD_M2 = 2.0
BRIGHT_CD_M2 = 1000.0


def _render(name: str, spp: int, seed: int) -> np.ndarray:
    from benchmarks.scenes import scene_dict
    from progressive import loop as controller
    from progressive import mitsuba as adapter

    adapter.select_variant("auto")
    renderer = adapter.MitsubaRenderer(adapter.load_scene(scene_dict(name, width=WIDTH_PX)))
    return np.maximum(controller.render_pass_chunked(renderer, spp, seed).develop(), 0.0)


def _renders(cache) -> dict:
    """{scene: {spp: image}} for every suite scene, cached as EXR under ``cache``."""
    from benchmarks.scenes import SCENES

    out = {}
    cache.mkdir(parents=True, exist_ok=True)
    for name in SCENES:
        out[name] = {}
        for i, spp in enumerate((REFERENCE_SPP,) + TEST_SPPS):
            path = cache / f"{name}-w{WIDTH_PX}-{spp}spp.exr"
            if not path.exists():
                mc.write_exr(path, _render(name, spp, TEST_SEED + 97 * i))
            out[name][spp] = mc.read_image(path)[..., :3].astype(np.float32)
        tk.log(f"  renders: {name}")
    return out


def _texture(rng, h: int, w: int) -> np.ndarray:
    import scipy.ndimage

    base = scipy.ndimage.gaussian_filter(rng.lognormal(0, 0.8, (h, w, 3)), (1.5, 1.5, 0))
    yy, xx = np.mgrid[0:h, 0:w]
    checker = 0.5 + 0.5 * (((yy // 12) + (xx // 12)) % 2)
    return (0.4 * base * checker[..., None]).astype(np.float32)


def pairs(renders: dict) -> list:
    """(kind, label, test, reference, ppd, cd/m^2 per unit) for every pair."""
    import scipy.ndimage

    rng = np.random.default_rng(19)
    out = []
    k = 0
    for name, by_spp in renders.items():
        ref = by_spp[REFERENCE_SPP]
        for spp in TEST_SPPS:
            out.append(("render", f"{name} {spp} spp", by_spp[spp], ref, PPDS[k % 3], NORMAL_CD_M2))
            k += 1
    names = list(renders)
    for i, name in enumerate(names):
        ref = renders[name][REFERENCE_SPP]
        sigma = (0.7, 1.5)[i % 2]
        out.append(
            (
                "blur",
                f"{name} sigma {sigma} px",
                scipy.ndimage.gaussian_filter(ref, (sigma, sigma, 0)),
                ref,
                PPDS[i % 3],
                NORMAL_CD_M2,
            )
        )
        shift = np.float32([1.0 + 0.03 * (1 + i % 3), 1.0, 1.0 - 0.04 * (1 + i % 2)])
        label = "(" + ", ".join(f"{v:.2f}" for v in shift) + ")"
        out.append(
            ("colour", f"{name} x {label}", ref * shift, ref, PPDS[(i + 1) % 3], NORMAL_CD_M2)
        )
        out.append(
            (
                "dim",
                f"{name} 8 spp at {DIM_CD_M2:g} cd/m^2",
                renders[name][8],
                ref,
                PPDS[(i + 2) % 3],
                DIM_CD_M2,
            )
        )
        out.append(
            (
                "bright",
                f"{name} 8 spp at {BRIGHT_CD_M2:g} cd/m^2",
                renders[name][8],
                ref,
                PPDS[i % 3],
                BRIGHT_CD_M2,
            )
        )
    for i, (h, w) in enumerate([(181, 257), (128, 128), (97, 203), (250, 160)]):
        ref = _texture(rng, h, w)
        for j, amount in enumerate((0.02, 0.08)):
            test = np.maximum(ref + amount * rng.standard_normal(ref.shape).astype(np.float32), 0)
            out.append(
                ("texture", f"{w}x{h} noise {amount}", test, ref, PPDS[(i + j) % 3], NORMAL_CD_M2)
            )
    for h, w in [(540, 960), (1080, 1920)]:
        ref = _texture(rng, h, w)
        test = np.maximum(ref + 0.03 * rng.standard_normal(ref.shape).astype(np.float32), 0)
        out.append(("large", f"{w}x{h} noise 0.03", test, ref, 60.0, NORMAL_CD_M2))
    return out


def judge_all(items: list) -> list:
    rows = []
    for kind, label, test, ref, ppd, scale in items:
        start = time.perf_counter()
        theirs = tk.judge(ppd=ppd, luminance_scale=scale).jod(test, ref)
        t_theirs = time.perf_counter() - start
        start = time.perf_counter()
        ours = mc.jod(test, ref, ppd=ppd, luminance_scale=scale)
        t_ours = time.perf_counter() - start
        rows.append(
            {
                "kind": kind,
                "pair": label,
                "width_px": int(ref.shape[1]),
                "height_px": int(ref.shape[0]),
                "ppd": ppd,
                "luminance_scale": scale,
                "jod_cvvdp": theirs,
                "jod_ours": ours,
                "abs_diff": abs(ours - theirs),
                "seconds_cvvdp": t_theirs,
                "seconds_ours": t_ours,
            }
        )
        tk.log(f"  {kind:8s} {label:44s} {theirs:7.4f} {ours:7.4f} {abs(ours - theirs):.1e}")
    return rows


def ablations(items: list) -> list:
    """Per pair, our JOD with the symmetric edge rule and with plain powers in the pooling."""
    from functools import partial
    from unittest import mock

    from metric_core.cvvdp import pooling, pyramid

    def plain_norm(x, p, axis):
        return (np.asarray(x, dtype=np.float64) ** p).sum(axis=axis) ** (1.0 / p)

    variants = {
        "symmetric_edge": [
            mock.patch.object(pyramid, "reduce", partial(pyramid.reduce, cvvdp_edge=False))
        ],
        "plain_powers": [
            mock.patch.object(pooling, "norm", plain_norm),
            mock.patch.object(pooling, "safe_power_scalar", lambda x, p: x**p),
        ],
    }
    out = []
    for _, _, test, ref, ppd, scale in items:
        row = {}
        for name, patches in variants.items():
            for patch in patches:
                patch.start()
            try:
                row[name] = mc.jod(test, ref, ppd=ppd, luminance_scale=scale)
            finally:
                for patch in patches:
                    patch.stop()
        out.append(row)
    return out


def markdown(data: dict) -> str:
    rows = data["rows"]
    lines = [
        "| kind | pairs | median abs dJOD | max abs dJOD | JOD range (cvvdp) |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    for kind in kinds + ["all"]:
        sel = [r for r in rows if kind in ("all", r["kind"])]
        d = np.array([r["abs_diff"] for r in sel])
        j = [r["jod_cvvdp"] for r in sel]
        name = f"**{kind}**" if kind == "all" else kind
        lines.append(
            f"| {name} | {len(sel)} | {np.median(d):.1e} | {d.max():.1e} | "
            f"{min(j):.2f} - {max(j):.2f} |"
        )
    worst = max(rows, key=lambda r: r["abs_diff"])
    lines += [
        "",
        f"Largest difference: {worst['kind']} `{worst['pair']}` ({worst['width_px']} x "
        f"{worst['height_px']}, {worst['ppd']:g} ppd, {worst['luminance_scale']:g} cd/m^2 "
        f"per unit): cvvdp {worst['jod_cvvdp']:.6f}, ours {worst['jod_ours']:.6f}.",
    ]
    if "ablations" in data:
        lines += ["", "| ours with | median abs dJOD from ours | max |", "| --- | ---: | ---: |"]
        for name in data["ablations"][0]:
            d = np.array([abs(a[name] - r["jod_ours"]) for a, r in zip(data["ablations"], rows)])
            lines.append(f"| {name.replace('_', ' ')} | {np.median(d):.1e} | {d.max():.1e} |")
    lines += [
        "",
        f"cvvdp {data['cvvdp_version']}, torch {data['torch_version']}; "
        f"`uptime` at the start: {data['uptime']}",
    ]
    return "\n".join(lines) + "\n"


def run(args) -> int:
    saved = tk.saved_results(args, RESULTS_JSON)
    if saved is not None:
        data = tk.read_json(saved)
    else:
        import torch

        uptime = os.popen("uptime").read().strip()
        items = pairs(_renders(tk.CACHE_DIR / "jod_agreement"))
        data = {
            "rows": judge_all(items),
            "ablations": ablations(items),
            "cvvdp_version": tk.cvvdp_version(),
            "torch_version": torch.__version__,
            # The display the judge keeps for every pair (ppd and scale are per row).
            "judge_protocol": {
                k: v
                for k, v in tk.judge(ppd=60.0).protocol.as_dict().items()
                if k not in ("ppd", "luminance_scale")
            },
            "uptime": uptime,
            "command": args.command,
        }
        tk.write_json(args.out / RESULTS_JSON, data)
        tk.write_text(args.out / "jod_agreement.md", markdown(data))
    print(markdown(data), end="")
    return 0


main = CLI.entry(run)

if __name__ == "__main__":
    raise SystemExit(main())
