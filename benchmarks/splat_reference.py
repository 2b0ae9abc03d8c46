"""Do the frame's own splats in the reference make the JOD estimate read too well? (a study)

    python -m benchmarks.splat_reference --ladders --out DIR     # on the judged run's ladders
    python -m benchmarks.splat_reference --synthetic --out DIR   # on synthetic splats
    python -m benchmarks.splat_reference --judge benchmarks/results/jod_bench_floor.json --out DIR

Issue 20. The stop's estimate judges ``F + d`` against the frame ``F`` itself
(``progressive.units.jod``). Where light arrives by rare paths (the caustic; ``tut_cbox``'s room,
lit partly through its glass sphere) the noise is heavy-tailed: a few samples carry many times
the mean, each spread over the reconstruction filter's footprint (a *splat*, the firefly of
[Zirr2018]). On ``tut_cbox`` at 16-32 spp the error of a frame has a median of -7% (most pixels
too dark, a few far too bright: skewness 12-18), while ``d``, a difference of two halves, is
symmetric; the judge reads the true error 0.3-0.55 JOD harsher than its mirror image
``R - (F - R)``, and the estimate reads 0.2-0.3 JOD too well there. One explanation: ``F``'s
splats mask the estimate's difference at their own pixels (ColorVideoVDP's mutual masking,
``min(|T|, |R|)``, [Mantiuk2024]), which the converged image, with the splats' light spread thin,
would not.

The variant tested here takes them out of the reference. From the two halves the loop has after
a pass, the frame before it ``A`` (``N_a`` spp) and the pass alone ``B = F + (N_a / k)(F - A)``,
a pixel is a splat where, by luminance, the halves differ by more than :data:`DEVIATIONS` robust
deviations of their difference in its :data:`BLOCK_PX` block (1.4826 times the block's median),
the brighter is at least :data:`RATIO` times the darker, and the darker is at most
:data:`BACKGROUND` times its block's median darker half (a small highlight both halves see
stays out); splats are widened by :data:`FOOTPRINT_PX` (a filter's reach). There the reference
takes the darker half, plus the splats' excess spread over a Gaussian of :data:`SPREAD_PX`, and
``d`` is zero; the masker is deflated by the remaining ``d``'s energy.

``--synthetic`` does the same on synthetic heavy-tailed noise of known statistics (sparse
splats of a tent filter over a smooth pattern), against the JOD model's score of the frame
against the clean image. ``--ladders`` compares the estimate with and without the variant against the judge on every
rung of the judged run's cached ladders (16 to 512 spp, both seeds, 60 and 30 ppd); ``--judge``
traces the judged benchmark's 156 runs of the shipped stop and of the variant (a unit of its own,
``jod_splats``, registered only while the study runs) and judges each stop
(:mod:`benchmarks.stop_trace`). Results in ``benchmarks/RESULTS.md``; nothing here ships.

References
----------
[Zirr2018], [Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from metric_core.luminance import REC709_Y
from progressive.units.jod import Jod, JodEstimator

from . import jod_bench, stop_trace
from . import toolkit as tk

#: Side of the blocks whose median absolute difference of the halves is the noise's robust scale.
BLOCK_PX = 8
#: A splat differs between the halves by more than this many robust deviations ...
DEVIATIONS = 8.0
#: ... its brighter half is at least this many times its darker half ...
RATIO = 3.0
#: ... and its darker half at most this many times its block's median darker half.
BACKGROUND = 2.0
#: Splats are widened by this many pixels, up, down, left and right (a filter's reach).
FOOTPRINT_PX = 1
#: Standard deviation, in pixels, of the Gaussian that spreads a splat's excess in the reference.
SPREAD_PX = 4.0
#: The robust scale is floored at this share of the whole frame's RMS difference (a block of
#: constant pixels has a median of zero).
SCALE_FLOOR = 0.02
#: Side of the tiles the spread is computed in (only tiles with splats).
TILE_PX = 64


def parameters() -> dict:
    """The constants above, for a result's record of how its estimate was made."""
    return {
        "block_px": BLOCK_PX,
        "deviations": DEVIATIONS,
        "ratio": RATIO,
        "background": BACKGROUND,
        "footprint_px": FOOTPRINT_PX,
        "spread_px": SPREAD_PX,
        "scale_floor": SCALE_FLOOR,
    }


def block_medians(y: np.ndarray, at: tuple, block_px: int = BLOCK_PX) -> np.ndarray:
    """The median of ``y`` over the :data:`BLOCK_PX` block of each pixel in ``at`` (row and
    column indices, as ``np.nonzero`` gives; the last blocks padded by repeating the edge):
    only the blocks asked for are gathered and sorted."""
    h, w = y.shape
    b = block_px
    hb, wb = -(-h // b), -(-w // b)
    if (hb * b, wb * b) != (h, w):
        y = np.pad(y, ((0, hb * b - h), (0, wb * b - w)), mode="edge")
    keys, inverse = np.unique((at[0] // b) * wb + at[1] // b, return_inverse=True)
    blocks = y.reshape(hb, b, wb, b)[keys // wb, :, keys % wb, :]  # n x b x b, a gather
    return np.median(blocks.reshape(len(keys), b * b), axis=1)[inverse]


def _widen(mask: np.ndarray, px: int) -> np.ndarray:
    """``mask`` grown by ``px`` pixels up, down, left and right (a cross, once per pixel)."""
    out = mask
    for _ in range(px):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def find(frame_y, before_y, before_per_pass):
    """The splats and the pass's luminance: ``(mask, Y_B)``, the H x W bool mask widened by
    :data:`FOOTPRINT_PX`; ``(None, Y_B)`` where there are none. ``frame_y`` and ``before_y`` are
    the luminances of ``F`` and ``A``; ``before_per_pass`` is ``N_a / k``, a scalar or one value
    per pixel (H x W)."""
    y_a = np.asarray(before_y, np.float32)
    y_f = np.asarray(frame_y, np.float32)
    y_b = y_f + np.asarray(before_per_pass, np.float32) * (y_f - y_a)
    diff = np.abs(y_a - y_b)
    flat = diff.ravel()
    rms = float(np.sqrt(np.dot(flat, flat) / flat.size))
    if not rms > 0:
        return None, y_b
    dark = np.minimum(y_a, y_b)
    floor = np.float32(0.01 * float(np.mean(y_a, dtype=np.float64)))  # black halves: 1% of mean
    # The cheap tests first, over the frame: the medians are taken only in the candidates'
    # blocks (a frame has few candidates).
    bright = dark + diff
    candidate = (diff > DEVIATIONS * SCALE_FLOOR * rms) & (bright > RATIO * np.maximum(dark, floor))
    at = np.nonzero(candidate)
    if at[0].size == 0:
        return None, y_b
    scale = np.maximum(1.4826 * block_medians(diff, at), np.float32(SCALE_FLOOR * rms))
    keep = diff[at] > DEVIATIONS * scale
    at = (at[0][keep], at[1][keep])
    if at[0].size:
        keep = dark[at] <= BACKGROUND * np.maximum(block_medians(dark, at), 0)
        at = (at[0][keep], at[1][keep])
    if at[0].size == 0:
        return None, y_b
    mask = np.zeros(y_f.shape, bool)
    mask[at] = True
    return _widen(mask, FOOTPRINT_PX), y_b


def spread(excess: np.ndarray, at: tuple) -> np.ndarray:
    """``excess`` (H x W x 3, zero but at the pixels ``at``) convolved with the Gaussian of
    :data:`SPREAD_PX`, the frame's edges mirrored, tile by tile: only the :data:`TILE_PX` tiles
    with splats are filtered. Each tile's window reaches the Gaussian's truncation beyond it,
    where its excess is zero, so mirroring at a window's inner edge brings back nothing but a
    tail below 1e-7 of the kernel."""
    h, w = excess.shape[:2]
    reach = int(4 * SPREAD_PX + 0.5)  # scipy's default truncation, 4 standard deviations
    out = np.zeros_like(excess)
    t = TILE_PX
    tiles_w = -(-w // t)
    for key in np.unique((at[0] // t) * tiles_w + at[1] // t):
        r0, c0 = (key // tiles_w) * t, (key % tiles_w) * t
        r1, c1 = min(r0 + t, h), min(c0 + t, w)
        w0, w1 = max(r0 - reach, 0), min(r1 + reach, h)
        v0, v1 = max(c0 - reach, 0), min(c1 + reach, w)
        part = np.zeros((w1 - w0, v1 - v0, excess.shape[2]), np.float32)
        part[r0 - w0 : r1 - w0, c0 - v0 : c1 - v0] = excess[r0:r1, c0:c1]
        out[w0:w1, v0:v1] += ndimage.gaussian_filter(
            part, sigma=(SPREAD_PX, SPREAD_PX, 0), mode="mirror"
        )
    return out


def split(frame, before, d, before_per_pass, *, frame_y=None, before_y=None):
    """The reference and the difference the estimate judges: ``(R, d')`` with ``F``'s splats out
    of ``R`` and out of ``d'`` (module docstring), or None where no splat is found (then the pair
    is ``(F, d)`` as it was).

    ``frame`` and ``before`` are ``F`` and ``A`` (H x W x 3, non-negative), ``d`` the pair's
    difference (H x W x 3), ``before_per_pass`` ``N_a / k`` (a scalar, or H x W per pixel); the
    luminances of ``F`` and ``A`` when the caller has them.
    """
    f = np.asarray(frame, np.float32)
    a = np.asarray(before, np.float32)
    y_f = f @ REC709_Y if frame_y is None else np.asarray(frame_y, np.float32)
    y_a = a @ REC709_Y if before_y is None else np.asarray(before_y, np.float32)
    ratio = np.asarray(before_per_pass, np.float32)
    mask, y_b = find(y_f, y_a, ratio)
    if mask is None:
        return None
    at = np.nonzero(mask)
    r = ratio if ratio.ndim == 0 else ratio[at][:, None]
    f_at, a_at = f[at], a[at]
    b_at = f_at + r * (f_at - a_at)  # the pass alone
    darker = np.where((y_a[at] > y_b[at])[:, None], b_at, a_at)
    excess = np.zeros_like(f)
    excess[at] = np.maximum(f_at - darker, 0)
    reference = f - excess
    reference += spread(excess, at)
    np.maximum(reference, 0, out=reference)
    d_out = np.array(d, dtype=np.float32, copy=True)
    d_out[at] = 0
    return reference, d_out


# --- the variant as a unit ---------------------------------------------------------------------


class SplatEstimator(JodEstimator):
    """The shipped estimator, its reference without the frame's splats (:func:`split`)."""

    def __init__(self, settings):
        super().__init__(settings)
        self._pair = None
        self.split_evaluations = 0  # evaluations with splats taken out

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int):
        self._pair = None if previous is None else (current, previous, spp_before / pass_spp)
        try:
            return super().estimate(current, previous, spp_before=spp_before, pass_spp=pass_spp)
        finally:
            self._pair = None  # the regions' evaluations (live view, adaptive) keep the pair

    def judge(self, frame, d, *, current=None, spp=None) -> float:
        """The shipped judgement, or, where the pass's halves have splats, the pair with them out
        of the reference and of ``d`` (its regions are not kept: a study has no live view)."""
        import time

        import metric_core

        pair = self._pair
        out = None
        if pair is not None and pair[0].image is frame:
            now, before, ratio = pair
            out = split(
                frame, before.image, d, ratio, frame_y=now.luminance, before_y=before.luminance
            )
        if out is None:
            return super().judge(frame, d, current=current, spp=spp)
        start = time.perf_counter()
        reference, d_rest = out
        noisy = self.model.contrast(np.maximum(frame + d_rest, 0.0))
        prepared = metric_core.prepare_noisy(
            self.model, reference, np.maximum(reference + d_rest, 0.0)
        )
        jod = float(self.model.score(prepared, noisy).jod)
        self.model_s += time.perf_counter() - start
        self.evaluations += 1
        self.split_evaluations += 1
        return jod


class SplatJod(Jod):
    """The ``jod`` unit with :class:`SplatEstimator` (this study's own registration)."""

    name = "jod_splats"
    description = "the jod unit, the frame's splats out of the estimate's reference (a study)"

    def estimator(self, settings) -> SplatEstimator:
        return SplatEstimator(settings)


# --- the ladders -------------------------------------------------------------------------------


def ladder_rows(names, *, ppds=(60.0, 30.0), spp_range=(16, 520)) -> list:
    """Per scene, seed, display and ladder rung: the judged JOD of the frame and the estimate
    with and without the variant (equal halves: the frame before the rung's last pass and that
    pass)."""
    from progressive import resolve_settings

    scale = jod_bench.FULL
    rows = []
    for src in jod_bench.sources(scale, list(names)):
        ref = jod_bench.required_reference(src, scale, option="--ladders")
        for seed in scale.ladder_seeds:
            ladder = jod_bench.required_ladder(src, seed, option="--ladders")
            frames = [ladder.prefix(j) for j in range(len(ladder.passes))]
            for ppd in ppds:
                settings = resolve_settings(preset="draft", viewing="display", ppd=ppd)
                for j in range(1, len(frames)):
                    spp = float(frames[j].weight.mean())
                    spp_a = float(frames[j - 1].weight.mean())
                    if not spp_range[0] <= spp <= spp_range[1]:
                        continue
                    plain, variant = JodEstimator(settings), SplatEstimator(settings)
                    f_img, a_img = frames[j].develop(), frames[j - 1].develop()
                    cur, prev = plain.prepare(f_img), plain.prepare(a_img)
                    judged = float(plain.model.judge(cur.image, np.asarray(ref.image)).jod)
                    d = (prev.image - cur.image) * np.float32(np.sqrt(spp_a / (spp - spp_a)))
                    variant.prepare(f_img)  # its model
                    variant._pair = (cur, prev, spp_a / (spp - spp_a))
                    rows.append(
                        {
                            "scene": src.name,
                            "group": src.group,
                            "seed": seed,
                            "ppd": ppd,
                            "spp": spp,
                            "judged_jod": judged,
                            "plain_jod": plain.judge(cur.image, d),
                            "splats_jod": variant.judge(cur.image, d),
                            "split": variant.split_evaluations > 0,
                        }
                    )
                    tk.log(f"{src.name} seed {seed} {ppd:g} ppd {spp:.0f} spp")
    return rows


def ladder_markdown(rows: list) -> str:
    """Per scene and display: the median and the largest (est - judged) without and with the
    variant over the rungs judged 7-9.8 JOD, and the rungs where it found splats."""
    lines = [
        "| scene | ppd | rungs (split) | est - judged, median: plain / splats | "
        "largest: plain / splats |",
        "|---|---|---|---|---|",
    ]
    keys = sorted(
        {(r["group"], r["scene"], r["ppd"]) for r in rows}, key=lambda k: (k[0], k[1], -k[2])
    )
    for group, scene, ppd in keys:
        sel = [
            r
            for r in rows
            if r["scene"] == scene and r["ppd"] == ppd and 7 <= r["judged_jod"] <= 9.8
        ]
        if not sel:
            continue
        p = np.array([r["plain_jod"] - r["judged_jod"] for r in sel])
        s = np.array([r["splats_jod"] - r["judged_jod"] for r in sel])
        n_split = sum(r["split"] for r in sel)
        lines.append(
            f"| {scene} ({group}) | {ppd:g} | {len(sel)} ({n_split}) | "
            f"{np.median(p):+.2f} / {np.median(s):+.2f} | "
            f"{p[np.argmax(np.abs(p))]:+.2f} / {s[np.argmax(np.abs(s))]:+.2f} |"
        )
    return "\n".join(lines)


# --- a synthetic check ------------------------------------------------------------------------


def synthetic_rows(cases=((0.002, 100.0), (0.0005, 400.0), (0.0005, 100.0)), spps=(8, 16, 32)):
    """The estimate with and without the variant on synthetic heavy-tailed noise of known
    statistics, against the JOD model's score of the frame against the clean image: a smooth
    pattern whose light comes ``1 - p v`` from Gaussian-noisy samples and ``p v`` from rare ones
    (probability ``p`` per sample, ``v`` times the pixel's mean), each rare sample splatted over
    3 x 3 pixels by a tent filter; two equal halves, 60 ppd."""
    import math

    import metric_core
    from progressive import resolve_settings

    h, w = 96, 128
    yy, xx = np.mgrid[0:h, 0:w]
    clean = (0.3 + 0.15 * np.sin(xx / 5.0) * np.cos(yy / 7.0))[..., None] * np.array(
        [1.0, 0.9, 0.8]
    )
    tent = np.outer([0.25, 0.5, 0.25], [0.25, 0.5, 0.25])
    settings = resolve_settings(preset="draft", viewing="display", ppd=60.0)
    model = metric_core.JodModel(ppd=60.0)
    rows = []
    for p, v in cases:
        for n in spps:
            for seed in (0, 1):
                rng = np.random.default_rng([seed, n])

                def half():
                    hits = rng.binomial(n, p, size=(h, w)) / n
                    rare = ndimage.convolve(hits, tent, mode="mirror")[..., None] * v * clean
                    noise = 0.1 * clean / math.sqrt(n) * rng.standard_normal(clean.shape)
                    return (clean * (1 - p * v) + noise + rare).astype(np.float32)

                a, b = half(), half()
                frame = (a + b) / 2
                plain, variant = JodEstimator(settings), SplatEstimator(settings)
                cur, prev = plain.prepare(frame), plain.prepare(a)
                variant.prepare(frame)
                variant._pair = (cur, prev, 1.0)
                d = (prev.image - cur.image).astype(np.float32)
                rows.append(
                    {
                        "p": p,
                        "v": v,
                        "spp": n,
                        "seed": seed,
                        "true_jod": float(model.judge(cur.image, clean.astype(np.float32)).jod),
                        "plain_jod": plain.judge(cur.image, d),
                        "splats_jod": variant.judge(cur.image, d),
                        "split": variant.split_evaluations > 0,
                    }
                )
    return rows


def synthetic_markdown(rows: list) -> str:
    lines = [
        "| rare share p v (p, v) | spp | true JOD (two seeds) | est - true: plain | splats |",
        "|---|---|---|---|---|",
    ]
    for key in sorted({(r["p"], r["v"], r["spp"]) for r in rows}):
        sel = [r for r in rows if (r["p"], r["v"], r["spp"]) == key]
        true = ", ".join(f"{r['true_jod']:.2f}" for r in sel)
        plain = ", ".join(f"{r['plain_jod'] - r['true_jod']:+.2f}" for r in sel)
        mine = ", ".join(
            f"{r['splats_jod'] - r['true_jod']:+.2f}" + ("" if r["split"] else " (none)")
            for r in sel
        )
        lines.append(
            f"| {key[0] * key[1]:.2f} ({key[0]:g}, {key[1]:g}) | {key[2]} | {true} | {plain} | "
            f"{mine} |"
        )
    return "\n".join(lines)


# --- the command ------------------------------------------------------------------------------

CLI = tk.Cli(__name__, __doc__, out=True)
stop_trace.add_judge_option(CLI)
CLI.add_argument("--ladders", action="store_true", help="only the ladders' table")
CLI.add_argument("--synthetic", action="store_true", help="only the synthetic check")


def _main(args) -> int:
    out = Path(args.out)
    tables = {
        "synthetic": (synthetic_rows, synthetic_markdown),
        "ladders": (
            lambda: ladder_rows([*jod_bench.FULL.suite, *jod_bench.FULL.held_out]),
            ladder_markdown,
        ),
    }
    for name, (rows_of, markdown) in tables.items():
        if getattr(args, name):
            rows = rows_of()
            text = markdown(rows)
            command = f"python -m benchmarks.splat_reference --{name}"
            record = {"command": command, "splats": parameters(), "rows": rows}
            tk.write_json(out / f"splat_{name}.json", record)
            tk.write_text(out / f"splat_{name}.md", text)
            print(text)
            return 0
    stop_trace.judge_study(
        args.judge,
        units=[SplatJod()],
        variants=[("splats", SplatJod.name)],
        out=out,
        prefix="splat",
        command="python -m benchmarks.splat_reference",
        hint=", or --ladders, or --synthetic",
        record={"splats": parameters()},
    )
    return 0


main = CLI.entry(_main)

if __name__ == "__main__":
    raise SystemExit(main())
