"""Do the denoised stop's parts hold one by one: SURE, min spp, references, image size?

One-off checks of the denoised stop in the visibility unit (issue 12 follow-up):

    python -m benchmarks.denoise_checks sure [--scenes ...]       # SURE against the true error
    python -m benchmarks.denoise_checks min-spp                   # denoise_min_spp 8 against 32
    python -m benchmarks.denoise_checks reference [--scenes ...]  # 8192- against 32768-spp references
    python -m benchmarks.denoise_checks rejudge [--scenes ...]    # the full run's stops, 2x references
    python -m benchmarks.denoise_checks size [--scenes ...]       # JOD against the unit, 128 and 256 px
    python -m benchmarks.denoise_checks held-out [--scenes ...]   # both stops on the held-out scenes

``sure``: per scene, two independent halves of ``spp`` samples each (two seeds), OIDN with
albedo and normal, Monte Carlo SURE (Stein 1981; Ramani, Blu & Unser 2008) with 2 probes at
epsilon 0.5 in the visibility unit, against the true error of the denoised frame (the 8192-spp
reference); each estimate both with every term at the denoised frame's adaptation
(``VisibilityUnit.anchored``) and at each pair's first frame's, as before. SURE alone, without
the judgement's half-buffer floor.

``min-spp``: the denoised stop on the three easy scenes with the shipped presets, one seed,
``denoise_min_spp`` (the spp from which the denoised estimate may stop a render) at 8 and at 32,
judged by ColorVideoVDP (``benchmarks/judge.py``).

``reference``: whether a judged miss is the reference's or the stop's. Per scene, the reference
at 8192 and at 32768 spp (timed; cached for the benchmark), each with its residual (half against
half, in the visibility unit and as ColorVideoVDP's JOD of one half against the other), the 8192
reference judged against the 32768 one, and a few denoised ladder frames (one seed, OIDN with
albedo and normal at the same spp) judged against both: a frame whose JOD rises with the cleaner
reference was marked down for the reference's noise, not its own.

``rejudge``: the stops of the last full ``denoise_stop`` run (its JSON and kept images) on the
given scenes, judged again against a reference 2x the run's (65536 spp for the hard scenes):
whether a judged miss at the stop moves with a cleaner reference still.

``size``: whether the image's size moves the judge's JOD at a given error in the unit (the
presets' mapping, ``progressive/presets/quality.json``, was fitted on 256-px-wide renders; the
denoised-stop benchmark runs at 128). Per scene and width (128 and 256 px, the same view, 60 ppd),
a 16384-spp reference, and raw and OIDN frames at 16, 64 and 256 spp, each with its true error in
the unit (the reference's residual removed in quadrature) and its JOD.

``held-out``: the plain and the denoised stop on issue 11's held-out real scenes
(``benchmarks/realscenes.toml``, 128 px wide, as its benchmark ran them), three presets, two
seeds, judged at 60 ppd against the scene's judged reference (grown until one half scores 9.9
JOD against the other, ``benchmarks/judged_references.py``, the cache ``presets_bench`` uses):
the denoised table (``quality.json``) was fitted on suite scenes only, so these are out of
sample for it.

References
----------
[Stein1981], [Ramani2008] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

import progressive
from benchmarks import references
from benchmarks import toolkit as tk
from benchmarks.denoise_stop import BENCHMARKS_DIR, UNIT_SETTINGS
from benchmarks.denoise_stop import judge as _stop_judge
from progressive import denoise as dn
from progressive import loop as controller
from progressive import mitsuba as adapter

REFERENCE_SPP = 8192


class _PerPairUnit(dn.VisibilityUnit):
    """The visibility unit as before the fix: each difference at its first frame's adaptation."""

    anchored = None


def check_sure(scenes) -> None:
    kw = UNIT_SETTINGS.visibility_kwargs()
    unit, old = dn.VisibilityUnit(**kw), _PerPairUnit(**kw)
    den = dn.get_denoiser("oidn")
    for name in scenes:
        ref = references.reference(name, spp=REFERENCE_SPP)
        r = tk.renderer(name)
        albedo, normal = tk.render_features(r, 16, 7)
        for spp in (8, 32, 128):
            for seed in (0, 1):
                a = controller.render_pass_chunked(r, spp, 100 + 2 * seed).develop()
                b = controller.render_pass_chunked(r, spp, 101 + 2 * seed).develop()
                y = (0.5 * (a + b)).astype(np.float32)
                d = den.denoise(y, albedo=albedo, normal=normal)
                true = progressive.measure_error(
                    d, ref.image, settings=UNIT_SETTINGS, clip_negative=True
                )
                raw = progressive.measure_error(y, ref.image, settings=UNIT_SETTINGS)
                est = {
                    u: dn.sure_error(
                        den,
                        a,
                        b,
                        unit=v,
                        denoised=d,
                        albedo=albedo,
                        normal=normal,
                        spp_a=spp,
                        spp_b=spp,
                        probes=2,
                        epsilon=0.5,
                        seed=seed,
                    ).error
                    for u, v in (("anchored", unit), ("per-pair", old))
                }
                print(
                    f"{name} {2 * spp} spp seed {seed}: raw true {raw:.3f} | denoised true "
                    f"{true:.3f}, SURE/true anchored {est['anchored'] / true:.2f}, per-pair "
                    f"{est['per-pair'] / true:.2f}",
                    flush=True,
                )


def check_min_spp() -> None:
    jd = _stop_judge()
    for name in ("cornell_box", "textured", "glossy_metal"):
        ref = references.reference(name, spp=REFERENCE_SPP)
        residual = ref.residual_error(UNIT_SETTINGS)
        r = tk.renderer(name)
        for min_spp in (8, 32):
            for preset in ("draft", "preview", "final"):
                res = progressive.render_renderer(
                    r,
                    preset=preset,
                    seed=1000,
                    overrides=dict(max_spp=1024, denoise="oidn", denoise_min_spp=min_spp),
                )
                true = tk.debias(
                    progressive.measure_error(
                        res.image, ref.image, settings=res.settings, clip_negative=True
                    ),
                    residual,
                )
                print(
                    f"{name} denoise_min_spp {min_spp} {preset}: spp {res.spp} est "
                    f"{res.estimated_error:.2f} true {true:.2f} JOD "
                    f"{jd.jod(res.image, ref.image):.2f}",
                    flush=True,
                )


#: The reference spps compared by ``reference``, and the ladder frames judged against each.
REFERENCE_CHECK_SPP = (8192, 32768)
REFERENCE_CHECK_LADDER = (32, 128, 512, 1024)


def check_reference(scenes) -> None:
    jd = _stop_judge()
    den = dn.get_denoiser("oidn")
    for name in scenes:
        refs = {}
        for spp in REFERENCE_CHECK_SPP:
            ref = refs[spp] = references.reference(name, spp=spp)
            print(
                f"{name} reference {spp} spp: {ref.seconds:.0f} s to render (0 = cached), "
                f"residual {ref.residual_error(UNIT_SETTINGS):.2f} in the unit, half against "
                f"half {jd.jod(ref.half_a, ref.half_b):.2f} JOD",
                flush=True,
            )
        lo, hi = (refs[n] for n in REFERENCE_CHECK_SPP)
        print(
            f"{name} {lo.spp}-spp reference against the {hi.spp}-spp one: "
            f"{jd.jod(lo.image, hi.image):.2f} JOD",
            flush=True,
        )
        r = tk.renderer(name)
        for n in REFERENCE_CHECK_LADDER:
            # The seeds of the benchmark's ladder (denoise_stop.ladder_jod, seed 0).
            y = controller.render_pass_chunked(r, n, 50_000 + n).develop()
            albedo, normal = tk.render_features(r, n, 50_000 + n + 7)
            d = den.denoise(y, albedo=albedo, normal=normal)
            cells = []
            for spp, ref in refs.items():
                m = progressive.measure_error(
                    d, ref.image, settings=UNIT_SETTINGS, clip_negative=True
                )
                true = tk.debias(m, ref.residual_error(UNIT_SETTINGS))
                cells.append(
                    f"against {spp}: JOD {jd.jod(d, ref.image):.2f}, measured "
                    f"{m:.2f}, true {true:.2f}"
                )
            print(f"{name} {n} spp + OIDN: " + "; ".join(cells), flush=True)


def check_rejudge(scenes, results_dir=tk.RESULTS_DIR) -> None:
    import metric_core

    jd = _stop_judge()
    report = tk.read_json(results_dir / "denoise_stop_full.json")
    for name in scenes:
        spp = 2 * int(report["references"][name]["spp"])
        ref = references.reference(name, spp=spp)
        print(
            f"{name} reference {spp} spp: {ref.seconds:.0f} s (0 = cached), residual "
            f"{ref.residual_error(UNIT_SETTINGS):.2f} in the unit, half against half "
            f"{jd.jod(ref.half_a, ref.half_b):.2f} JOD",
            flush=True,
        )
        for row in (r for r in report["rows"] if r["scene"] == name):
            image = metric_core.read_image(BENCHMARKS_DIR / row["image"])
            print(
                f"{name} {row['preset']} seed {row['seed']} {row['mode']} {row['spp']} spp: "
                f"JOD {row['jod']:.2f} against the run's {spp // 2}-spp reference, "
                f"{jd.jod(image, ref.image):.2f} against {spp} (target {row['target_jod']:g})",
                flush=True,
            )


SIZE_WIDTHS = (128, 256)
SIZE_LADDER = (16, 64, 256)
SIZE_REFERENCE_SPP = 1 << 14


def check_size(scenes) -> None:
    jd = _stop_judge()
    den = dn.get_denoiser("oidn")
    for name in scenes:
        for width in SIZE_WIDTHS:
            ref = references.reference(name, width=width, spp=SIZE_REFERENCE_SPP)
            res = ref.residual_error(UNIT_SETTINGS)
            print(
                f"{name} {width} px: reference {ref.spp} spp, {ref.seconds:.0f} s (0 = cached), "
                f"residual {res:.2f}, half against half {jd.jod(ref.half_a, ref.half_b):.2f} "
                "JOD",
                flush=True,
            )
            r = tk.renderer(name, width=width)
            for n in SIZE_LADDER:
                y = controller.render_pass_chunked(r, n, 90_000 + n).develop()
                albedo, normal = tk.render_features(r, n, 91_000 + n)
                d = den.denoise(y, albedo=albedo, normal=normal)
                for kind, img in (("raw", y), ("oidn", d)):
                    true = tk.debias(
                        progressive.measure_error(
                            img, ref.image, settings=UNIT_SETTINGS, clip_negative=True
                        ),
                        res,
                    )
                    print(
                        f"  {width} px {n} spp {kind}: true {true:.2f} -> "
                        f"{jd.jod(img, ref.image):.2f} JOD",
                        flush=True,
                    )


HELD_OUT_WIDTH_PX = 128
#: The scenes of the checks on suite scenes when none are given (held-out: all of them).
DEFAULT_SCENES = "cornell_box,textured,indirect_fluorescent"


def check_held_out(names) -> None:
    from benchmarks import judged_references, realscenes
    from benchmarks.presets_bench import held_out_source

    jd = _stop_judge()
    manifest = realscenes.load_manifest()
    totals = {}
    for name in names or manifest:
        # presets_bench's source, so the two share one cached reference.
        src, w = held_out_source(manifest[name], HELD_OUT_WIDTH_PX), HELD_OUT_WIDTH_PX
        r = src.renderer()
        ref = judged_references.judged_reference(
            f"{name}-w{w}",
            src.identity,
            r,
            [jd],
            start_spp=4096,
            max_spp=16384,
            render_pass=controller.render_pass_chunked,
            mitsuba_version=adapter.mitsuba_version(),
            log=lambda m: print(m, flush=True),
        )
        ref_image = (ref.half_a + ref.half_b).develop()
        for preset in ("draft", "preview", "final"):
            for seed in (0, 1):
                for mode in ("none", "oidn"):
                    res = progressive.render_renderer(
                        r, preset=preset, seed=1000 + seed, overrides={"denoise": mode}
                    )
                    jod = jd.jod(res.image, ref_image)
                    out = (res.denoise or {}).get("output", "raw")
                    t = totals.setdefault((preset, mode), {"runs": 0, "met": 0, "spp": 0, "raw": 0})
                    t["runs"] += 1
                    t["met"] += jod >= res.settings.quality
                    t["spp"] += res.spp
                    t["raw"] += out == "raw"
                    print(
                        f"{name} {preset} seed {seed} {mode}: {res.spp} spp, {out}, "
                        f"JOD {jod:.2f} (target {res.settings.quality:g}), "
                        f"wall {res.wall_s:.1f} s",
                        flush=True,
                    )
    print(
        "| preset | JOD met: plain / denoised | total spp per seed: plain / denoised (ratio) "
        "| denoised stop returned the raw frame |"
    )
    print("|---|---|---|---|")
    for preset in ("draft", "preview", "final"):
        a, b = totals[(preset, "none")], totals[(preset, "oidn")]
        print(
            f"| {preset} | {a['met'] / a['runs']:.0%} / {b['met'] / b['runs']:.0%} | "
            f"{a['spp'] / 2:g} / {b['spp'] / 2:g} ({a['spp'] / b['spp']:.2f}×) | "
            f"{b['raw'] / b['runs']:.0%} |"
        )


def _held_out_names() -> tuple:
    from benchmarks import realscenes

    return tuple(realscenes.load_manifest())


CHECKS = {
    "sure": check_sure,
    "min-spp": None,
    "reference": check_reference,
    "rejudge": check_rejudge,
    "size": check_size,
    "held-out": check_held_out,
}
CLI = tk.Cli(
    __name__,
    __doc__,
    scenes=tk.Scenes(
        valid=lambda: (*tk.Scenes().valid_names(), *_held_out_names()),
        default=lambda args: (
            _held_out_names() if args.check == "held-out" else tuple(DEFAULT_SCENES.split(","))
        ),
        help=f"scenes (default {DEFAULT_SCENES}; held-out: all of the manifest)",
    ),
    judge=lambda args: args.check != "sure",
)
CLI.add_argument("check", choices=tuple(CHECKS), help="which check")


def _check(args) -> None:
    held_out = set(_held_out_names())
    wrong = [n for n in args.scenes if (n in held_out) != (args.check == "held-out")]
    if wrong:
        kind = "a suite scene" if args.check == "held-out" else "a held-out scene"
        raise tk.BadInput(
            f"{wrong[0]!r} is {kind}: the {args.check} check runs "
            + ("held-out scenes" if args.check == "held-out" else "suite scenes")
        )


def _main(args) -> int:
    adapter.select_variant("auto")
    if args.check == "min-spp":
        check_min_spp()
    else:
        CHECKS[args.check](args.scenes)
    return 0


main = CLI.entry(_main, check=_check)


if __name__ == "__main__":
    raise SystemExit(main())
