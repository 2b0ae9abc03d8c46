"""Which estimate of a denoised frame's visible error can a stop trust? (issue 12, part 3)

    python -m benchmarks.denoise_estimators                # the full run (RESULTS.md)
    python -m benchmarks.denoise_estimators --small        # a quick look: 2 scenes, 1 seed

For a few suite scenes, at a ladder of spp N and a few seeds, two independent half-buffers of
N/2 spp each are rendered with Mitsuba (independent seeds), plus albedo and shading normal of
the first hit through Mitsuba's ``aov`` integrator at N spp. Their mean ``y`` is denoised with
OIDN (``quality="high"``, albedo + normal) into ``d``. Each estimator of
:mod:`progressive.denoise` then estimates the visible error of ``d`` from the halves alone, and
is compared with the **true** error of ``d``: ``progressive.measure_error(d, reference)`` in
the stop's unit, against a high-spp reference (``benchmarks.references``), the reference's own
residual (from its two halves) removed in quadrature.

Estimators compared (all in the stop's unit, the relative perceptual RMS error):

* ``sure``: Monte Carlo SURE, 4 probes at the noise's own scale (epsilon 1);
* ``sure_eps0.5``, ``sure_eps0.25``: the same with probes at half (a quarter of) the noise's
  scale; ``sure_eps0.5_p8``, ``sure_eps0.5_p2``: 8 and 2 probes;
* ``sure_anti``: antithetic SURE, 2 probe pairs (4 calls);
* ``half``: the denoised halves' difference (variance only);
* ``half+bias``: that plus the bias term in quadrature;
* ``bias``: the bias term alone;
* ``successive``: the loop's frame-to-frame estimate applied to denoised frames,
  ``Q(f(y) - f(a))`` (what a loop that simply denoises every frame would compute);
* ``*_fast``: ``sure_eps0.5`` and ``half+bias`` with OIDN's ``fast`` quality for every call
  (including the base ``f(y)``), against the true error of the ``high`` output.

Reported per estimator: the median and the 10th-90th percentiles of estimate/true over all
(scene, spp, seed), and over the cases near a stop (true error between 0.03 and 0.3), plus the
denoiser calls and seconds. Also, per scene, the spp at which the raw and the denoised frame
reach a few thresholds (median over seeds, interpolated in log-log), and their ratio: a first
look at how many samples a denoised stop can save.
"""

from __future__ import annotations

import math
import time

import numpy as np

import progressive
from benchmarks import references
from benchmarks import toolkit as tk
from progressive import denoise as dn
from progressive import loop as controller
from progressive import mitsuba as adapter
from progressive.settings import Settings

FULL = dict(
    scenes=("cornell_box", "textured", "glossy_metal", "indirect_fluorescent", "caustic"),
    ladder=(4, 8, 16, 32, 64, 128, 256, 512),
    seeds=3,
    reference_spp=8192,
)
SMALL = dict(scenes=("cornell_box", "textured"), ladder=(8, 32, 128), seeds=1, reference_spp=2048)
#: The stop's unit: Model 3, relative, at a desktop display of 60 pixels per degree (issue 11's
#: default viewing).
UNIT_SETTINGS = Settings(viewing="display", ppd=60.0, model="model3", luminance_scale=100.0)
#: True errors in this range count as "near a stop" (draft to beyond final).
NEAR_STOP = (0.03, 0.3)
THRESHOLDS = (0.3, 0.15, 0.07)


def _energy_unit_error(unit, image, reference) -> float:
    pr = unit.prepare(reference)
    v = unit.difference(unit.prepare(image), pr)
    return unit.error(float(np.vdot(v, v).real), pr)


def estimate_all(half_a, half_b, albedo, normal, *, high, fast, unit, seed: int) -> tuple:
    """Every estimator on one pair of halves; returns (denoised, {name: (estimate, calls, s)})."""
    y = (0.5 * (half_a.astype(np.float64) + half_b)).astype(np.float32)
    t0 = time.perf_counter()
    d = high.denoise(y, albedo=albedo, normal=normal)
    base_s = time.perf_counter() - t0
    kw = dict(unit=unit, albedo=albedo, normal=normal)
    out = {}
    s = dn.sure_error(high, half_a, half_b, denoised=d, probes=4, seed=seed, **kw)
    out["sure"] = (s.error, s.denoise_calls, s.denoise_s)
    s = dn.sure_error(high, half_a, half_b, denoised=d, probes=4, epsilon=0.5, seed=seed, **kw)
    out["sure_eps0.5"] = (s.error, s.denoise_calls, s.denoise_s)
    s = dn.sure_error(high, half_a, half_b, denoised=d, probes=4, epsilon=0.25, seed=seed, **kw)
    out["sure_eps0.25"] = (s.error, s.denoise_calls, s.denoise_s)
    s = dn.sure_error(high, half_a, half_b, denoised=d, probes=8, epsilon=0.5, seed=seed, **kw)
    out["sure_eps0.5_p8"] = (s.error, s.denoise_calls, s.denoise_s)
    s = dn.sure_error(high, half_a, half_b, denoised=d, probes=2, epsilon=0.5, seed=seed, **kw)
    out["sure_eps0.5_p2"] = (s.error, s.denoise_calls, s.denoise_s)
    s = dn.sure_error(high, half_a, half_b, denoised=d, probes=2, antithetic=True, seed=seed, **kw)
    out["sure_anti"] = (s.error, s.denoise_calls, s.denoise_s)
    t0 = time.perf_counter()
    d_a = high.denoise(half_a, albedo=albedo, normal=normal)
    da_s = time.perf_counter() - t0
    h = dn.half_buffer_error(high, half_a, half_b, denoised=d, denoised_a=d_a, **kw)
    out["half"] = (h.variance, 2, h.denoise_s + da_s)
    out["half+bias"] = (h.error, 2, h.denoise_s + da_s)
    out["bias"] = (h.bias, 0, 0.0)
    out["successive"] = (_energy_unit_error(unit, d, d_a), 1, da_s)
    t0 = time.perf_counter()
    d_fast = fast.denoise(y, albedo=albedo, normal=normal)
    fast_base_s = time.perf_counter() - t0
    s = dn.sure_error(fast, half_a, half_b, denoised=d_fast, probes=4, epsilon=0.5, seed=seed, **kw)
    out["sure_fast"] = (s.error, s.denoise_calls + 1, s.denoise_s + fast_base_s)
    h = dn.half_buffer_error(fast, half_a, half_b, denoised=d_fast, **kw)
    out["half+bias_fast"] = (h.error, h.denoise_calls + 1, h.denoise_s + fast_base_s)
    return d, h.noise, base_s, out


def run_scene(name: str, cfg: dict, *, high, fast, unit, log) -> list[dict]:
    ref = references.reference(name, spp=cfg["reference_spp"])
    renderer = tk.renderer(name)
    residual = ref.residual_error(UNIT_SETTINGS)
    rows = []
    for seed in range(cfg["seeds"]):
        sums_a = sums_b = None
        have = 0
        for level, n in enumerate(cfg["ladder"]):
            # Top both halves up to n/2 each: every level is a fixed-spp render of n spp.
            k = n // 2 - have
            pa = controller.render_pass_chunked(renderer, k, controller.pass_seed(seed, 2 * level))
            pb = controller.render_pass_chunked(
                renderer, k, controller.pass_seed(seed, 2 * level + 1)
            )
            sums_a = pa if sums_a is None else sums_a + pa
            sums_b = pb if sums_b is None else sums_b + pb
            have = n // 2
            half_a, half_b = sums_a.develop(), sums_b.develop()
            albedo, normal = tk.render_features(
                renderer, n, controller.pass_seed(seed, 9000 + level)
            )
            d, noise_est, base_s, est = estimate_all(
                half_a, half_b, albedo, normal, high=high, fast=fast, unit=unit, seed=seed
            )
            y = (0.5 * (half_a + half_b)).astype(np.float32)

            def true(img):
                return tk.debias(
                    progressive.measure_error(
                        img, ref.image, settings=UNIT_SETTINGS, clip_negative=True
                    ),
                    residual,
                )

            row = dict(
                scene=name,
                seed=seed,
                spp=n,
                true=true(d),
                true_raw=true(y),
                true_fast=None,
                noise_estimate=noise_est,
                denoise_s=base_s,
                reference_residual=residual,
                estimates={k: v[0] for k, v in est.items()},
                calls={k: v[1] for k, v in est.items()},
                seconds={k: v[2] for k, v in est.items()},
            )
            rows.append(row)
            log(
                f"{name} seed {seed} spp {n}: true {row['true']:.4f} raw {row['true_raw']:.4f} "
                + " ".join(
                    f"{k}={v / row['true']:.2f}"
                    for k, v in row["estimates"].items()
                    if row["true"] > 0
                )
            )
    return rows


def _ratio_stats(rows, name, *, near_stop: bool) -> dict:
    r = [
        row["estimates"][name] / row["true"]
        for row in rows
        if row["true"] > 0 and (not near_stop or NEAR_STOP[0] <= row["true"] <= NEAR_STOP[1])
    ]
    if not r:
        return {"n": 0}
    r = np.asarray(r)
    return {
        "n": int(r.size),
        "median": float(np.median(r)),
        "p10": float(np.percentile(r, 10)),
        "p90": float(np.percentile(r, 90)),
        "share_in_0.8_1.25": float(np.mean((r >= 0.8) & (r <= 1.25))),
    }


def _spp_at(spps, errors, threshold):
    """The spp where a (median) error curve first reaches ``threshold``, log-log interpolated."""
    for i, (n, e) in enumerate(zip(spps, errors)):
        if e <= threshold:
            if i == 0:
                return float(n)
            n0, e0 = spps[i - 1], errors[i - 1]
            t = (math.log(e0) - math.log(threshold)) / (math.log(e0) - math.log(e))
            return float(math.exp(math.log(n0) + t * (math.log(n) - math.log(n0))))
    return None


def summarise(rows, cfg) -> dict:
    names = list(rows[0]["estimates"])
    summary = {
        "all": {k: _ratio_stats(rows, k, near_stop=False) for k in names},
        "near_stop": {k: _ratio_stats(rows, k, near_stop=True) for k in names},
        "calls": {k: rows[0]["calls"][k] for k in names},
        "seconds_mean": {k: float(np.mean([r["seconds"][k] for r in rows])) for k in names},
        "denoise_s_mean": float(np.mean([r["denoise_s"] for r in rows])),
    }
    per_scene = {}
    for scene in cfg["scenes"]:
        mine = [r for r in rows if r["scene"] == scene]
        spps = sorted({r["spp"] for r in mine})
        med = lambda key: [
            float(np.median([r[key] for r in mine if r["spp"] == n]))  # noqa: E731
            for n in spps
        ]
        raw, den = med("true_raw"), med("true")
        per_scene[scene] = {
            "spp": spps,
            "true_raw": raw,
            "true_denoised": den,
            "spp_to_reach": {
                str(t): {"raw": _spp_at(spps, raw, t), "denoised": _spp_at(spps, den, t)}
                for t in THRESHOLDS
            },
            "near_stop": {k: _ratio_stats(mine, k, near_stop=True) for k in names},
        }
    summary["per_scene"] = per_scene
    return summary


def markdown(summary, cfg, seconds: float) -> str:
    lines = [
        "| estimator | calls | s / estimate | all: median (p10–p90) | near a stop: median "
        "(p10–p90) | near a stop: share in [0.8, 1.25] |",
        "|---|---|---|---|---|---|",
    ]
    for k, a in summary["all"].items():
        n = summary["near_stop"][k]
        fmt = lambda s: (
            f"{s['median']:.2f} ({s['p10']:.2f}–{s['p90']:.2f})"  # noqa: E731
            if s.get("n")
            else "–"
        )
        share = f"{n['share_in_0.8_1.25']:.0%}" if n.get("n") else "–"
        lines.append(
            f"| `{k}` | {summary['calls'][k]} | {summary['seconds_mean'][k]:.3f} | "
            f"{fmt(a)} | {fmt(n)} | {share} |"
        )
    lines += [
        "",
        "Per scene, near a stop, estimate/true median (p10–p90):",
        "",
        "| scene | "
        + " | ".join(f"`{k}`" for k in ("sure", "half+bias", "half", "successive"))
        + " |",
        "|---|---|---|---|---|",
    ]
    for scene, s in summary["per_scene"].items():
        cells = []
        for k in ("sure", "half+bias", "half", "successive"):
            st = s["near_stop"][k]
            cells.append(
                f"{st['median']:.2f} ({st['p10']:.2f}–{st['p90']:.2f})" if st.get("n") else "–"
            )
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "True error (median over seeds) and spp to reach a threshold, raw vs denoised:",
        "",
        "| scene | " + " | ".join(f"T={t}: raw / denoised spp (ratio)" for t in THRESHOLDS) + " |",
        "|---|" + "---|" * len(THRESHOLDS),
    ]
    for scene, s in summary["per_scene"].items():
        cells = []
        for t in THRESHOLDS:
            v = s["spp_to_reach"][str(t)]
            raw, den = v["raw"], v["denoised"]
            f = lambda x: f"{x:.0f}" if x is not None else f">{max(s['spp'])}"  # noqa: E731
            ratio = f" ({raw / den:.1f}×)" if raw and den else ""
            cells.append(f"{f(raw)} / {f(den)}{ratio}")
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Scenes {', '.join(cfg['scenes'])}; spp {list(cfg['ladder'])}; "
        f"{cfg['seeds']} seed(s); reference {cfg['reference_spp']} spp; "
        f"{seconds / 60:.1f} min.",
    ]
    return "\n".join(lines)


CLI = tk.Cli(
    __name__,
    __doc__,
    small=True,
    out=True,
    scenes=tk.Scenes(default=lambda args: (SMALL if args.small else FULL)["scenes"]),
)


def _main(args) -> int:
    cfg = dict(SMALL if args.small else FULL)
    cfg["scenes"] = tuple(args.scenes)
    adapter.select_variant("auto")
    high = dn.OIDNDenoiser(quality="high")
    fast = high.replace(quality="fast")
    unit = dn.SpectralUnit(**UNIT_SETTINGS.metric_kwargs())
    start = time.perf_counter()
    rows = []
    for name in cfg["scenes"]:
        rows += run_scene(name, cfg, high=high, fast=fast, unit=unit, log=tk.log)
    seconds = time.perf_counter() - start
    summary = summarise(rows, cfg)
    tag = "small" if args.small else "full"
    report = {
        "config": {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()},
        "unit_settings": UNIT_SETTINGS.as_dict(),
        "denoiser": {"name": high.name, "version": high.version, "settings": high.settings()},
        "seconds": seconds,
        "summary": summary,
        "rows": rows,
    }
    tk.write_json(args.out / f"denoise_estimators_{tag}.json", report)
    text = markdown(summary, cfg, seconds)
    tk.write_text(args.out / f"denoise_estimators_{tag}.md", text + "\n")
    print(text)
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    raise SystemExit(main())
