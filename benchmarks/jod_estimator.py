"""Which no-reference estimate of a frame's JOD matches the judge's, on the suite and held out?

    nice -n 10 python -m benchmarks.jod_estimator data      # references + ladders (cached)
    nice -n 10 python -m benchmarks.jod_estimator study     # every estimator on every rung
    nice -n 10 python -m benchmarks.jod_estimator denoised  # the same on denoised frames
    nice -n 10 python -m benchmarks.jod_estimator replay    # the presets' stop on the passes
    python -m benchmarks.jod_estimator report  # the tables, from the JSON files

Issue 20, part 1. After a pass the loop has two independent renders of the same pixels: the frame
before the pass (``A``, ``N_a`` spp) and the pass alone (``B``, ``N_b``); the frame is their
spp-weighted mean ``F``. ``d = (A - B) sqrt(N_a N_b) / N`` has, pixel by pixel, the variance of
``F``'s own Monte Carlo error (``sigma^2 / N``) and is uncorrelated with it, for any split.
The estimators below all judge a pair built from ``F`` and ``d`` with a JOD model (ColorVideoVDP
here, through one callable: :func:`cvvdp_jod`, swapped for ``metric_core``'s model by changing
:data:`JOD_FUNCTIONS`' default), and are compared with the judge's JOD of ``F`` against a
reference that scores >= 9.9 half against half (:mod:`benchmarks.judged_references`).

Data: per scene and seed, passes of 1, 1, 2, 4, ... spp, each pass of 2 or more rendered as two
halves with seeds of their own (``benchmarks/cache/jod_ladders/``), so that every rung has an
equal split (the frame before against the last pass, doubling) and a 3:1 split (the predictive
schedule's top-ups are a quarter to all of what the frame has).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import metric_core
from progressive import PassSums, pass_seed

from . import judged_references
from . import toolkit as tk
from .presets_bench import FULL, LUMINANCE_SCALE, Source, sources


def _mitsuba():
    """(Mitsuba backend module, chunked-pass function), the variant selected."""
    from progressive import loop
    from progressive import mitsuba as backend

    backend.select_variant("auto")
    return backend, loop.render_pass_chunked


CACHE = Path(__file__).parent / "cache" / "jod_ladders"
RESULTS = Path(__file__).parent / "results"
LADDER_SEED = 0x70D
PPDS = (60.0, 30.0)
#: Ladder length per scene (spp per seed): enough to pass 9.5 JOD at 30 ppd where the reference
#: allows it (the oracles of issue 11's run, ``presets_bench_full.json``), no more.
LADDER_SPP = {
    "downlights": 4096,
    "wall_washers": 4096,
    "indirect_fluorescent": 8192,
    "caustic": 8192,
    "cornell_box": 512,
    "textured": 512,
    "glossy_metal": 1024,
    "dim": 256,
    "tut_cbox": 2048,
    "tut_teapot": 128,
    "matpreview": 512,
    "veach_mis": 1024,
    "lego": 128,
}
SEEDS = (0, 1)


# --- JOD functions: (test, reference) -> JOD; the one place to swap the model -------------------


def cvvdp_jod(ppd: float):
    """ColorVideoVDP under the judge's protocol (the toolkit's: one PyTorch thread)."""
    return tk.judge(ppd=ppd, luminance_scale=LUMINANCE_SCALE).jod


class ModelJod:
    """metric_core's JOD model (ColorVideoVDP's image path in NumPy) as the JOD function, with
    the deflated-masker pair beside it (:meth:`deflated`)."""

    def __init__(self, ppd: float):
        from metric_core.cvvdp import JodModel

        self.model = JodModel(ppd=ppd, luminance_scale=LUMINANCE_SCALE)

    def __call__(self, test, reference) -> float:
        return self.model.judge(np.maximum(test, 0), np.maximum(reference, 0)).jod

    def deflated(self, frame, d, *, sigma_px: float = 2.0) -> float:
        """JOD of (frame + d, frame) with the masker's noise energy removed
        (:func:`metric_core.prepare_noisy`: ``sqrt(max(R^2 - <(T - R)^2>, 0))``, ``<.>`` a local
        Gaussian mean of ``sigma_px`` samples of each band)."""
        noisy = np.maximum(frame + d, 0)
        prepared = metric_core.prepare_noisy(
            self.model, np.maximum(frame, 0), noisy, sigma_px=sigma_px
        )
        return self.model.score(prepared, noisy).jod


def model_jod(ppd: float):
    return ModelJod(ppd)


JOD_FUNCTIONS = {"cvvdp": cvvdp_jod, "model": model_jod}


# --- data ---------------------------------------------------------------------------------------


@dataclass
class Ladder:
    """One seed's passes as raw sums: ``passes[j]`` is a list of one or two parts."""

    passes: list

    def prefix(self, j: int) -> PassSums:
        """The sum of passes 0..j (``2**j`` spp)."""
        out = None
        for parts in self.passes[: j + 1]:
            for p in parts:
                out = p if out is None else out + p
        return out


def _ladder_path(src: Source, seed: int) -> Path:
    key = judged_references.cache_key(
        f"{src.identity}|ladder {LADDER_SEED}+{seed}", _mitsuba()[0].mitsuba_version()
    )
    return CACHE / f"{src.name}-w{FULL.width}-s{seed}.{key}.npz"


def load_ladder(src: Source, seed: int) -> Ladder | None:
    path = _ladder_path(src, seed)
    if not path.exists():
        return None
    with np.load(path) as z:
        n = int(z["n"])
        passes = []
        for j in range(n):
            parts = []
            for h in range(int(z[f"p{j}_parts"])):
                parts.append(PassSums(z[f"p{j}_{h}_w"], z[f"p{j}_{h}_n"]))
            passes.append(parts)
    return Ladder(passes)


def render_ladder(src: Source, renderer, seed: int, max_spp: int, log) -> Ladder:
    have = load_ladder(src, seed)
    passes = [] if have is None else have.passes
    _, render_pass = _mitsuba()
    spp = 2 ** (len(passes) - 1) if passes else 0
    base = LADDER_SEED + 1000 * seed
    t0 = time.perf_counter()
    while spp < max_spp:
        j = len(passes)
        size = 1 if j == 0 else 2 ** (j - 1)
        if size == 1:
            parts = [render_pass(renderer, 1, pass_seed(base, 2 * j))]
        else:
            parts = [render_pass(renderer, size // 2, pass_seed(base, 2 * j + h)) for h in (0, 1)]
        passes.append(parts)
        spp += size
        _save_ladder(_ladder_path(src, seed), passes)
    log(f"ladder {src.name} seed {seed}: {spp} spp ({time.perf_counter() - t0:.0f} s)")
    # What is on disk (float32 sums), so that a fresh ladder and a cached one are the same data.
    return load_ladder(src, seed) if passes else Ladder(passes)


def _save_ladder(path: Path, passes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"n": len(passes)}
    for j, parts in enumerate(passes):
        arrays[f"p{j}_parts"] = len(parts)
        for h, p in enumerate(parts):
            arrays[f"p{j}_{h}_w"] = p.weighted.astype(np.float32)
            arrays[f"p{j}_{h}_n"] = p.weight.astype(np.float32)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def reference_of(src: Source, renderer, log, *, max_spp: int = 32768):
    """The scene's judged reference (shared with presets_bench's cache), grown for 60 ppd."""
    adapter, render_pass = _mitsuba()
    judges = {p: tk.judge(ppd=p, luminance_scale=LUMINANCE_SCALE) for p in PPDS}
    return judged_references.judged_reference(
        f"{src.name}-w{FULL.width}",
        src.identity,
        renderer,
        [judges[60.0]],
        also=[judges[30.0]],
        start_spp=FULL.reference_start_spp,
        max_spp=max_spp,
        render_pass=render_pass,
        mitsuba_version=adapter.mitsuba_version(),
        log=log,
    )


# --- the estimators ---------------------------------------------------------------------------


def split(a: PassSums, b: PassSums):
    """(frame F, half-difference d with F's error variance, N_a, N_b) of two independent parts."""
    na, nb = float(a.weight.mean()), float(b.weight.mean())
    fa, fb = a.develop(), b.develop()
    n = na + nb
    frame = (na * fa + nb * fb) / n
    d = (fa - fb) * math.sqrt(na * nb) / n
    return frame.astype(np.float32), d.astype(np.float32), na, nb


def estimates(frame, d, jod, rng) -> dict:
    """Every candidate estimate of ``frame``'s JOD against the converged image."""
    out = {}
    plus = jod(np.maximum(frame + d, 0), frame)
    minus = jod(np.maximum(frame - d, 0), frame)
    out["pair"] = plus
    out["pair_sym"] = 0.5 * (plus + minus)
    # The masker F carries noise of F's own variance v, so it masks more than the converged image
    # would: judge the same pair on a masker with 2v (independent noise: d with random signs),
    # and extrapolate linearly in the masker's noise variance to 0.
    sign = rng.choice(np.array([-1.0, 1.0], np.float32), size=d.shape[:2])[..., None]
    masker = np.maximum(frame + sign * d, 0)
    twice = jod(np.maximum(masker + d, 0), masker)
    out["masker_2v"] = twice
    out["extrap"] = 2 * plus - twice
    # Noise at twice the variance on the same masker: the slope of JOD in noise energy.
    out["double"] = jod(np.maximum(frame + math.sqrt(2) * d, 0), frame)
    if hasattr(jod, "deflated"):
        for sigma in (1.0, 2.0, 4.0):
            out[f"deflated_{sigma:g}"] = jod.deflated(frame, d, sigma_px=sigma)
    return out


def study(names, jod_name: str, log) -> dict:
    rng = np.random.default_rng(20)
    rows = []
    jods = {p: JOD_FUNCTIONS[jod_name](p) for p in PPDS}
    # The judge is ColorVideoVDP itself (pycvvdp), whatever the estimators' JOD function.
    truth = {p: cvvdp_jod(p) for p in PPDS}
    for src in sources(FULL):
        if names and src.name not in names:
            continue
        renderer = src.renderer()
        ref = reference_of(src, renderer, log)
        reference = ref.image
        for seed in SEEDS:
            lad = load_ladder(src, seed)
            if lad is None:
                log(f"{src.name} seed {seed}: no ladder, skipped")
                continue
            t0 = time.perf_counter()
            for j in range(1, len(lad.passes)):
                a = lad.prefix(j - 1)
                cases = [("1:1", a, _sum(lad.passes[j]))]
                if len(lad.passes[j]) == 2:
                    cases.append(("3:1", a + lad.passes[j][0], lad.passes[j][1]))
                for kind, pa, pb in cases:
                    frame, d, na, nb = split(pa, pb)
                    for ppd in PPDS:
                        row = {
                            "scene": src.name,
                            "group": src.group,
                            "seed": seed,
                            "split": kind,
                            "spp": na + nb,
                            "ppd": ppd,
                            "true": truth[ppd](frame, reference),
                            "ref_half_jod": ref.half_jod.get(ppd),
                        }
                        row.update(estimates(frame, d, jods[ppd], rng))
                        rows.append(row)
            log(
                f"{src.name} seed {seed}: {len(lad.passes) - 1} rungs "
                f"({time.perf_counter() - t0:.0f} s)"
            )
    return {"jod_function": jod_name, "rows": rows}


#: Rungs of the denoised study (spp of the frame; the denoised stop may stop from 32 on).
DENOISED_SPP = (8, 32, 128, 512, 2048)


def _energy_error(unit, image, reference) -> float:
    """``image``'s error against ``reference`` in a denoise energy unit (both prepared)."""
    pr = unit.prepare(reference)
    v = unit.difference(unit.prepare(image), pr)
    return unit.error(float(np.vdot(v, v).real), pr)


def denoised_estimates(half_a, half_b, na, nb, albedo, normal, jod, settings, seed) -> dict:
    """Candidate no-reference JODs of the denoised frame (SURE from progressive.denoise)."""
    from progressive import denoise

    den = denoise.get_denoiser("oidn")
    frame = ((na * half_a + nb * half_b) / (na + nb)).astype(np.float32)
    y = den.denoise(frame, albedo=albedo, normal=normal)
    unit = denoise.VisibilityUnit(**settings.visibility_kwargs()).anchored(
        denoise.VisibilityUnit(**settings.visibility_kwargs()).prepare(y)
    )
    sure = denoise.sure_error(
        den,
        half_a,
        half_b,
        unit=unit,
        denoised=y,
        albedo=albedo,
        normal=normal,
        spp_a=na,
        spp_b=nb,
        seed=seed,
    ).error
    d = ((half_a - frame) * math.sqrt(na / nb)).astype(np.float32)
    e_raw = _energy_error(unit, frame + d, frame)
    da = den.denoise(half_a, albedo=albedo, normal=normal)
    db = den.denoise(half_b, albedo=albedo, normal=normal)
    r = ((da - db) * (math.sqrt(na * nb) / (na + nb))).astype(np.float32)
    e_r = _energy_error(unit, y + r, y)
    floor = max(sure, e_r)

    def pair(noise):
        noisy = np.maximum(y + noise, 0)
        return jod.model.score(metric_core.prepare_noisy(jod.model, y, noisy), noisy).jod

    out = {
        "sure_vis": sure,
        "raw_vis": e_raw,
        "halves_vis": e_r,
        "den_halves": pair(r),
        "den_halves_sure": pair(r * np.float32(floor / e_r)) if e_r > 0 else 10.0,
        "den_raw_sure": pair(d * np.float32(floor / e_raw)) if e_raw > 0 else 10.0,
    }
    return y, out


def denoised_study(names, log) -> dict:
    import metric_core as _mc  # noqa: F401  (the model's prepare_noisy, through ModelJod)
    from progressive.settings import Settings

    rows = []
    truth = {p: cvvdp_jod(p) for p in PPDS}
    jods = {p: ModelJod(p) for p in PPDS}
    for src in sources(FULL):
        if names and src.name not in names:
            continue
        renderer = src.renderer()
        ref = reference_of(src, renderer, log)
        albedo, normal = tk.render_features(renderer, 16, pass_seed(LADDER_SEED, 77))
        for seed in SEEDS:
            lad = load_ladder(src, seed)
            if lad is None:
                continue
            t0 = time.perf_counter()
            for j in range(1, len(lad.passes)):
                n = 2**j
                if n not in DENOISED_SPP:
                    continue
                a, b = lad.prefix(j - 1), _sum(lad.passes[j])
                na, nb = float(a.weight.mean()), float(b.weight.mean())
                for ppd in PPDS:
                    settings = Settings(
                        unit="visibility", quality=0.0, threshold=1.0, viewing="display", ppd=ppd
                    )
                    y, est = denoised_estimates(
                        a.develop(),
                        b.develop(),
                        na,
                        nb,
                        albedo,
                        normal,
                        jods[ppd],
                        settings,
                        seed=[seed, j],
                    )
                    rows.append(
                        {
                            "scene": src.name,
                            "group": src.group,
                            "seed": seed,
                            "spp": na + nb,
                            "ppd": ppd,
                            "true": truth[ppd](y, ref.image),
                            "true_raw": truth[ppd]((a + b).develop(), ref.image),
                            "ref_half_jod": ref.half_jod.get(ppd),
                            **est,
                        }
                    )
            log(f"denoised {src.name} seed {seed} ({time.perf_counter() - t0:.0f} s)")
    return {"rows": rows}


class LadderReplay:
    """A renderer that serves a cached ladder's passes in order (the doubling schedule's: 1, 1,
    2, 4, ... spp with ``initial_spp = 1``), so the real controller runs on rendered passes
    without rendering. A pass it cannot serve exactly is an error, never an approximation."""

    channels = 3
    fov_x_deg = None
    filter_is_box = False

    def __init__(self, ladder: Ladder, width: int, height: int):
        self.parts = [p for parts in ladder.passes for p in parts]
        self.sizes = [
            (1 if j == 0 else 2 ** (j - 1)) // len(parts)
            for j, parts in enumerate(ladder.passes)
            for _ in parts
        ]
        self.width, self.height, self.i = width, height, 0
        self.capacity = sum(self.sizes)

    def render_pass(self, spp: int, seed: int) -> PassSums:
        out, n = None, 0
        while n < spp and self.i < len(self.parts):
            out = self.parts[self.i] if out is None else out + self.parts[self.i]
            n += self.sizes[self.i]
            self.i += 1
        if n != spp:
            raise RuntimeError(f"the ladder cannot serve a pass of {spp} spp here ({n})")
        return out


def replay_study(names, log) -> dict:
    """The real controller (each preset, doubling schedule) on every cached ladder, judged."""
    import progressive
    from progressive.loop import schedule

    schedule.CHUNK_SAMPLES = 1 << 40  # one call per pass: the replay serves whole passes
    rows = []
    truth = {p: cvvdp_jod(p) for p in PPDS}
    for src in sources(FULL):
        if names and src.name not in names:
            continue
        renderer = src.renderer()
        ref = reference_of(src, renderer, log)
        for seed in SEEDS:
            lad = load_ladder(src, seed)
            if lad is None:
                continue
            for ppd in PPDS:
                for preset in ("draft", "preview", "final"):
                    rep = LadderReplay(lad, renderer.width, renderer.height)
                    own = progressive.resolve_settings(preset=preset).min_spp
                    res = progressive.render_renderer(
                        rep,
                        preset=preset,
                        overrides=dict(
                            schedule="doubling",
                            initial_spp=1,
                            viewing="display",
                            ppd=ppd,
                            max_spp=rep.capacity,
                            min_spp=min(own, rep.capacity),
                        ),
                    )
                    rows.append(
                        {
                            "scene": src.name,
                            "group": src.group,
                            "seed": seed,
                            "ppd": ppd,
                            "preset": preset,
                            "spp": res.spp,
                            "stop_reason": res.stop_reason,
                            "estimated_jod": res.estimated_jod,
                            "true": truth[ppd](res.image, ref.image),
                            "target": res.settings.threshold,
                            "evaluations": res.estimator["model_evaluations"],
                            "ref_half_jod": ref.half_jod.get(ppd),
                        }
                    )
            log(f"replay {src.name} seed {seed}")
    return {"rows": rows}


def _sum(parts):
    out = parts[0]
    for p in parts[1:]:
        out = out + p
    return out


def _scene_names() -> tuple:
    return tuple(LADDER_SPP)


CLI = tk.Cli(__name__, __doc__, scenes=tk.Scenes(valid=_scene_names), out=True, judge=True)
CLI.add_argument(
    "step",
    choices=("data", "study", "denoised", "replay", "report"),
    help="data: render references and ladders; study / denoised: every estimator "
    "on every rung (raw / denoised frames); replay: the presets' stop on the cached "
    "passes (doubling); report: the tables from the JSON files",
)
CLI.add_argument(
    "--jod",
    default="model",
    choices=sorted(JOD_FUNCTIONS),
    help="the estimators' JOD function (default: metric_core's model)",
)


def run(args) -> int:
    log = tk.log
    study_json = args.out / "jod_estimator_study.json"
    denoised_json = args.out / "jod_estimator_denoised.json"
    if args.step == "data":
        by_name = {s.name: s for s in sources(FULL)}
        for src in [by_name[n] for n in args.scenes]:
            renderer = src.renderer()
            for seed in SEEDS:
                render_ladder(src, renderer, seed, LADDER_SPP[src.name], log)
            reference_of(src, renderer, log)
        return 0
    from .jod_estimator_report import (
        corrections_report,
        denoised_report,
        replay_figure,
        replay_report,
        report,
        split_report,
    )

    replay_json = args.out / "jod_estimator_replay.json"
    if args.step in ("study", "denoised", "replay"):
        out = {"study": study_json, "denoised": denoised_json, "replay": replay_json}[args.step]
        make = {
            "study": lambda: study(args.scenes, args.jod, log),
            "denoised": lambda: denoised_study(args.scenes, log),
            "replay": lambda: replay_study(args.scenes, log),
        }[args.step]
        data = make()
        old = tk.read_json(out) if out.exists() else {"rows": []}
        done = {r["scene"] for r in data["rows"]}
        data["rows"] = [r for r in old["rows"] if r["scene"] not in done] + data["rows"]
        data["command"] = args.command
        tk.write_json(out, data, indent=0)
    data = tk.read_json(study_json)
    print(report(data))
    print(corrections_report(data))
    print(split_report(data))
    if denoised_json.exists():
        print(denoised_report(tk.read_json(denoised_json)))
    if replay_json.exists():
        replay = tk.read_json(replay_json)
        print(replay_report(replay))
        replay_figure(replay, args.out / "jod_estimator_replay.png")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
