"""Does the JOD stop meet each preset's JOD, on the suite and held out, with fewer samples than every peer?

Issue 20, part 5: the presets' benchmark (:mod:`benchmarks.presets_bench`) with the stop under
test as a parameter, its peers in the same run and tables, and the issue's goals computed.

    nice -n 10 python -m benchmarks.jod_bench               # all that is missing, then the tables
    nice -n 10 python -m benchmarks.jod_bench --only data   # references and ladders (the long part)
    nice -n 10 python -m benchmarks.jod_bench --stops jod visibility
    nice -n 10 python -m benchmarks.jod_bench --stop jod-m16 unit=jod min_spp=16
    python -m benchmarks.jod_bench --reanalyse              # the tables again, from the JSON
    python -m benchmarks.jod_bench --small                  # CI-sized (the judge where installed)

Per scene (the suite, ``benchmarks/scenes``, and the held-out real scenes,
``benchmarks/realscenes.toml``, reported apart), each at its frame width (:data:`FULL`: 128 px,
64 px where a certified reference would cost too much at 128):

* a **reference** certified at every display judged: one half against the other scores
  >= 9.9 JOD (ColorVideoVDP) at 60 *and* 30 ppd (:mod:`benchmarks.judged_references`, grown
  until it does or its cap); a (scene, display) whose reference stays below is left out of
  that display's goals and listed;
* a **uniform ladder** per seed (:mod:`benchmarks.jod_estimator`'s pass ladders: 1, 2, 4, ...
  spp, each frame the sum of the passes before it = a fixed-spp render), judged at each display
  by both judges, raw and denoised (OIDN with albedo and normal at the rung's spp);
* **runs of each stop under test** (an *arm*: settings over the preset, e.g. ``unit = "jod"``),
  each preset, display and seed, as a user calls it: ``progressive.render_renderer(renderer,
  preset=P, seed=s, overrides={"viewing": "display", "ppd": ppd, **arm})``, judged by both.

The peers come from the ladders (no stop of theirs changes which samples are drawn): the *JOD
oracle* (per scene, the spp where the median ladder first reaches the target, linear in
log2 spp), the *fixed spp* (the smallest single spp meeting the target on every scene of the
group: the largest oracle), and a *Cycles-style relative stop* (the relative RMS change of pixel
luminance between rungs, ``metric_core`` model ``mse``, the stop of
:mod:`benchmarks.samples_saved`) at the one threshold per preset and display, tuned on the
suite, that meets the target in every suite run; the same threshold is used held out.

Tables and goals: :mod:`benchmarks.jod_bench_report`. Everything is cached under
``benchmarks/cache/jod_bench/`` (runs keyed by the package's source, so a changed stop reruns)
beside the shared ``judged_refs/`` and ``jod_ladders/``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

import metric_core
import progressive
from benchmarks import jod_bench_report as report
from benchmarks import jod_estimator, judged_references, presets_bench, realscenes
from benchmarks import toolkit as tk
from progressive import loop
from progressive import mitsuba as adapter

CACHE = tk.CACHE_DIR / "jod_bench"
PRESETS = presets_bench.PRESETS
JUDGES = ("cvvdp", "fvvdp")
#: Feature buffers of the denoised ladder get seeds of their own (the stop's come with its passes).
FEATURE_SEED = 0xFEA7


@dataclass(frozen=True)
class Arm:
    """A stop under test: settings laid over each preset (``unit``, ``denoise``, ...)."""

    name: str
    overrides: dict
    about: str = ""


#: The stops of the issue: the JOD stop (the presets' own since issue 20), today's visibility
#: stop, and both with the denoiser.
ARMS = {
    a.name: a
    for a in (
        Arm("jod", {"unit": "jod"}, "the JOD stop (issue 20)"),
        Arm(
            "visibility",
            {"unit": "visibility"},
            "the visibility stop (issue 11), quality -> threshold",
        ),
        Arm("jod+oidn", {"unit": "jod", "denoise": "oidn"}, "the JOD stop on the denoised frame"),
        Arm(
            "visibility+oidn",
            {"unit": "visibility", "denoise": "oidn"},
            "the visibility stop on the denoised frame",
        ),
    )
}


@dataclass(frozen=True)
class Scale:
    """The size of one run (full or CI-sized); frozen into the results."""

    name: str
    width: int  # frame width of every scene not in ``widths``
    widths: dict  # scene -> its own frame width
    ppds: tuple
    seeds: tuple  # the runs'
    ladder_seeds: tuple  # the uniform ladders' (jod_estimator's seeds)
    ladder_spp: dict  # scene -> the ladder's first top (default: ``ladder_max_spp``)
    ladder_max_spp: int  # it grows to here while the strictest target is unmet
    run_max_spp: int  # cap on every run's max_spp (the preset's own when smaller)
    reference_start_spp: int
    reference_max_spp: dict  # scene -> cap ("*": every other scene)
    suite: tuple
    held_out: tuple
    arms: tuple = ("jod", "visibility", "jod+oidn", "visibility+oidn")
    denoised_ladders: bool = True

    def width_of(self, scene: str) -> int:
        return int(self.widths.get(scene, self.width))

    def reference_cap(self, scene: str) -> int:
        return int(self.reference_max_spp.get(scene, self.reference_max_spp["*"]))


#: The four costliest suite scenes at 64 px: their references need 10^5 spp or more for 9.9 JOD
#: half against half (measured: the caustic's deficit at 64 px is within 0.05 JOD of 128 px's
#: at 4096-16384 spp, at a quarter of the cost).
SMALL_FRAME = {"downlights": 64, "wall_washers": 64, "indirect_fluorescent": 64, "caustic": 64}

FULL = Scale(
    "full",
    128,
    SMALL_FRAME,
    (60.0, 30.0),
    (0, 1),
    jod_estimator.SEEDS,
    {
        **jod_estimator.LADDER_SPP,
        "downlights": 8192,
        "wall_washers": 8192,
        "indirect_fluorescent": 32768,
        "caustic": 32768,
    },
    32768,
    16384,
    4096,
    {"*": 65536, **{s: 262144 for s in SMALL_FRAME}},
    presets_bench.FULL.suite,
    presets_bench.FULL.held_out,
)
SMALL = Scale(
    "small",
    32,
    {},
    (60.0, 30.0),
    (0,),
    (0,),
    {},
    32,
    32,
    64,
    {"*": 64},
    ("cornell_box", "textured"),
    (),
    ("jod", "visibility", "jod+oidn"),
    False,
)


# --- the stops under test -------------------------------------------------------------------


def parse_arm(words: list[str], *, option: str = "--stop") -> Arm:
    """``NAME KEY=VALUE ...`` (values in TOML: ``min_spp=16``, ``unit="jod"`` or ``unit=jod``);
    ``KEY+=VALUE`` adds to each preset's own value (``quality+=0.05``: a margin on its target).
    ``option`` is the command-line option the words came with, for the message of a bad one."""
    name, *pairs = words
    overrides = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise tk.BadInput(f"{option} {name}: {pair!r} is not KEY=VALUE (e.g. min_spp=16)")
        try:
            overrides[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            overrides[key] = text
    return Arm(name, overrides, "given on the command line")


def arm_settings(arm: Arm, preset: str) -> dict:
    """The arm's settings over ``preset``: its values, and its ``KEY+`` increments added to the
    preset's own (under the arm's other values)."""
    absolute = {k: v for k, v in arm.overrides.items() if not k.endswith("+")}
    own = progressive.resolve_settings(preset=preset, **absolute)
    for key, step in arm.overrides.items():
        if key.endswith("+"):
            name = key[:-1]
            if not hasattr(own, name) or isinstance(getattr(own, name), (str, bool)):
                raise ValueError(f"{name}+= needs a numeric setting, and {name!r} is not one")
            absolute[name] = getattr(own, name) + step
    return absolute


def check_arm(arm: Arm) -> None:
    """Refuse an arm whose settings do not resolve (before anything renders)."""
    for preset in PRESETS:
        try:
            progressive.resolve_settings(preset=preset, **arm_settings(arm, preset))
        except (ValueError, TypeError) as exc:
            raise tk.BadInput(f"stop {arm.name}: {exc}") from None


def run_overrides(arm: Arm, preset: str, ppd: float, scale: Scale) -> dict:
    mine = arm_settings(arm, preset)
    own = progressive.resolve_settings(preset=preset, **mine)
    return {
        "viewing": "display",
        "ppd": float(ppd),
        **mine,
        "max_spp": min(own.max_spp, scale.run_max_spp),
        "min_spp": min(own.min_spp, scale.run_max_spp),
    }


# --- scenes -----------------------------------------------------------------------------------


def sources(scale: Scale, names) -> list[presets_bench.Source]:
    """The scenes of the run, each at its frame width (presets_bench's identities, so the
    judged references and ladders of presets_bench and jod_estimator are shared)."""
    from benchmarks.scenes import scene_dict

    adapter.select_variant("auto")  # scene dicts hold Mitsuba transforms: the variant first
    manifest = realscenes.load_manifest()
    out = []
    for name in (*scale.suite, *scale.held_out):
        if name not in names:
            continue
        if name in manifest:
            out.append(presets_bench.held_out_source(manifest[name], scale.width_of(name)))
        else:
            d = scene_dict(name, width=scale.width_of(name))
            out.append(presets_bench.Source(name, "suite", d, None, f"suite|{d!r}"))
    return out


def code_version() -> str:
    """A hash of the package's source and data (progressive, metric_core): a run cached under
    another version is rerun."""
    digest = hashlib.sha256()
    for folder in ("progressive", "metric_core"):
        for path in sorted((tk.ROOT / folder).rglob("*")):
            if path.suffix in (".py", ".toml", ".json") and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(tk.ROOT)).encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


# --- the judges -----------------------------------------------------------------------------


class Judges:
    """Both judges at every display of the run, with their cache of JODs (keyed by what was
    judged against which reference)."""

    def __init__(self, ppds, cache_path: Path):
        self.cvvdp = {p: tk.judge(ppd=p) for p in ppds}
        self.fvvdp = {p: tk.fov_judge(ppd=p) for p in ppds}
        self.cache = tk.JsonCache(
            cache_path, version=f"cvvdp {tk.cvvdp_version()} fvvdp {tk.fvvdp_version()}"
        )

    def protocols(self) -> dict:
        return {
            "cvvdp": {str(p): j.protocol.as_dict() for p, j in self.cvvdp.items()},
            "fvvdp": {str(p): j.protocol.as_dict() for p, j in self.fvvdp.items()},
        }

    def jods(self, key: str, image, reference, ref_key: str) -> dict:
        """``{"cvvdp": {ppd: JOD}, "fvvdp": {ppd: JOD}}`` of ``image`` (``key`` names it)."""
        out = {}
        for name in JUDGES:
            out[name] = {}
            for ppd, judge in getattr(self, name).items():
                k = f"{key}|{ref_key}|{name}@{ppd:g}"
                if k not in self.cache:
                    self.cache[k] = judge.jod(image, reference)
                out[name][str(ppd)] = self.cache[k]
        return out


# --- references and ladders -----------------------------------------------------------------


def reference(src, renderer, judges: Judges | None, scale: Scale, log):
    """The scene's judged reference, grown until ColorVideoVDP certifies it at every display of
    the run (or its cap); FovVideoVDP's half-against-half score is recorded beside."""
    ref = judged_references.judged_reference(
        f"{src.name}-w{scale.width_of(src.name)}",
        src.identity,
        renderer,
        list(judges.cvvdp.values()) if judges else [],
        start_spp=scale.reference_start_spp,
        max_spp=scale.reference_cap(src.name),
        render_pass=loop.render_pass_chunked,
        mitsuba_version=adapter.mitsuba_version(),
        log=log,
    )
    record = {
        "spp": ref.spp,
        "seconds": ref.seconds,
        "key": f"{ref.key}:{ref.spp}",
        "half_jod": None,
        "certified": None,
    }
    if judges:
        half = judges.jods(
            f"half {ref.key}:{ref.spp}", ref.half_a.develop(), ref.half_b.develop(), "halves"
        )
        record["half_jod"] = half
        record["certified"] = {
            p: q >= judged_references.REFERENCE_JOD for p, q in half["cvvdp"].items()
        }
    return ref, record


def cached_reference(src, scale: Scale):
    """The scene's reference as :func:`reference` left it in the cache (None where this machine
    has none): to judge against without growing or rendering one."""
    return judged_references.cached_reference(
        f"{src.name}-w{scale.width_of(src.name)}",
        src.identity,
        mitsuba_version=adapter.mitsuba_version(),
    )


def required_reference(src, scale: Scale, *, option: str):
    """:func:`cached_reference`, or a study's one line of bad input (``option`` names the
    command-line option that needed it) where this machine has none."""
    ref = cached_reference(src, scale)
    if ref is None:
        raise tk.BadInput(
            f"{option}: no certified reference of {src.name} in benchmarks/cache: make it "
            "with python -m benchmarks.jod_bench --only data"
        )
    return ref


def required_ladder(src, seed: int, *, option: str):
    """The scene's cached uniform ladder of ``seed`` (:func:`benchmarks.jod_estimator.load_ladder`),
    or a study's one line of bad input where this machine has none."""
    ladder = jod_estimator.load_ladder(src, seed)
    if ladder is None:
        raise tk.BadInput(f"{option}: no ladder of {src.name} seed {seed} in benchmarks/cache")
    return ladder


def _ladder_key(src, seed: int) -> str:
    return tk.cache_key(f"{src.identity}|ladder {jod_estimator.LADDER_SEED}+{seed}")


def ladder(
    src, renderer, ref, ref_record, judges: Judges | None, scale: Scale, targets: dict, log
) -> dict:
    """Per ladder seed, every rung: spp, the relative change (the Cycles-style peer's value),
    and (with the judges) both judges' JODs, raw and denoised. Grown (doubling) up to
    ``scale.ladder_max_spp`` while the median JOD at some display is below the top target."""
    top = scale.ladder_spp.get(src.name, scale.ladder_max_spp)
    strictest = max(targets.values())
    while True:
        seeds = {}
        for seed in scale.ladder_seeds:
            lad = jod_estimator.render_ladder(src, renderer, seed, top, log)
            seeds[str(seed)] = _rungs(src, renderer, lad, seed, ref, ref_record, judges, scale)
        if judges is None or top >= scale.ladder_max_spp:
            break
        # Grow only for the displays where the reference is certified: against a noisy one the
        # ladder may never get there, whatever its spp.
        last = [
            np.median([s[-1]["jod"]["cvvdp"][str(p)] for s in seeds.values()])
            for p in scale.ppds
            if ref_record["certified"][str(p)]
        ]
        if not last or min(last) >= strictest:
            break
        top *= 2
    if judges is not None:
        judges.cache.save()
    return {"seeds": seeds}


def _rungs(src, renderer, lad, seed, ref, ref_record, judges, scale) -> list:
    from progressive.denoise import get_denoiser

    key = _ladder_key(src, seed)
    denoiser = get_denoiser("oidn") if scale.denoised_ladders and judges else None
    rungs, previous = [], None
    for j in range(len(lad.passes)):
        sums = lad.prefix(j)
        spp = int(round(float(sums.weight.mean())))
        image = sums.develop()
        prepared = metric_core.prepare(image, model="mse", ppd=1.0)
        change = None
        if previous is not None:
            # The change of the pass times sqrt(N_before / k): the remaining error's estimate.
            change = metric_core.relative_error(prepared, previous[0]) * math.sqrt(
                previous[1] / (spp - previous[1])
            )
        previous = (prepared, spp)
        rung = {"spp": spp, "relative_change": change, "jod": None, "denoised_jod": None}
        if judges is not None:
            rung["jod"] = judges.jods(f"{key}:{j}", image, ref.image, ref_record["key"])
            if denoiser is not None:
                dkey = f"{key}:{j}|oidn {FEATURE_SEED}"
                if not all(
                    f"{dkey}|{ref_record['key']}|{n}@{p:g}" in judges.cache
                    for n in JUDGES
                    for p in scale.ppds
                ):
                    albedo, normal = tk.render_features(
                        renderer, spp, FEATURE_SEED + 1000 * seed + j
                    )
                    image = denoiser.denoise(image, albedo=albedo, normal=normal)
                rung["denoised_jod"] = judges.jods(dkey, image, ref.image, ref_record["key"])
        rungs.append(rung)
    return rungs


# --- the runs -------------------------------------------------------------------------------


def run_one(
    src, renderer, arm: Arm, preset: str, ppd: float, seed: int, scale: Scale, version: str
) -> tuple[dict, np.ndarray | None]:
    """One run of a stop (cached: the record and the image it returned)."""
    overrides = run_overrides(arm, preset, ppd, scale)
    settings = progressive.resolve_settings(preset=preset, **overrides)
    key = tk.cache_key(
        json.dumps(
            {"code": version, "scene": src.identity, "seed": seed, "settings": settings.as_dict()},
            sort_keys=True,
            default=str,
        )
    )
    path = CACHE / "runs" / f"{src.name}-{key}.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as z:
            return json.loads(str(z["record"])), z["image"]
    t0 = time.perf_counter()
    try:
        result = progressive.render_renderer(
            renderer, preset=preset, seed=seed, overrides=overrides
        )
    except ValueError as exc:
        # A stop the package cannot run yet (e.g. a unit without a denoised estimator): the
        # arm is reported as not available, with the package's own message.
        return {"unavailable": str(exc)}, None
    record = {
        "key": key,
        "spp": int(result.spp),
        "stop_reason": result.stop_reason,
        "estimate": result.estimated_error,
        "unit": result.settings.unit,
        "estimated_jod": getattr(result, "estimated_jod", None),
        "estimator": getattr(result, "estimator", None),
        "target": result.settings.target(),
        "wall_s": time.perf_counter() - t0,
        "passes": [[int(p.spp_total), p.estimated_error] for p in result.passes],
        "notes": list(result.notes),
        "denoise": result.denoise
        and {k: v for k, v in result.denoise.items() if isinstance(v, (str, int, float))},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(
        tmp,
        image=np.asarray(result.image, np.float32),
        record=np.array(json.dumps(record, default=str)),
    )
    tmp.replace(path)
    return record, result.image


# --- the whole benchmark --------------------------------------------------------------------


@dataclass
class Plan:
    scale: Scale
    names: list
    arms: list
    only: str | None = None
    judged: bool = True
    out: Path = tk.RESULTS_DIR
    log: object = print
    data: dict = field(default_factory=dict)


def run(plan: Plan, *, on_progress=None) -> dict:
    scale, log = plan.scale, plan.log
    adapter.select_variant("auto")
    judges, missing = None, ""
    if plan.judged:
        try:
            judges = Judges(scale.ppds, CACHE / f"judged-{scale.name}.json")
        except tk.JudgeMissing as exc:
            missing = str(exc)
    targets = {p: presets_bench.preset_target(p) for p in PRESETS}
    data = {
        "scale": asdict(scale),
        "variant": adapter.select_variant("auto")[0],
        "mitsuba": adapter.mitsuba_version(),
        "code": code_version(),
        "complete": False,
        "judges": {
            "available": judges is not None,
            "missing": missing,
            "protocols": judges.protocols() if judges else None,
        },
        "targets": targets,
        "presets": {
            p: {
                k: v
                for k, v in progressive.resolve_settings(preset=p).as_dict().items()
                if k in ("unit", "quality", "min_spp", "max_spp", "schedule", "initial_spp")
            }
            for p in PRESETS
        },
        "arms": {
            a.name: {"overrides": a.overrides, "about": a.about, "unavailable": None}
            for a in plan.arms
        },
        "scenes": [],
        "references": {},
        "ladders": {},
        "runs": [],
        "seconds": 0.0,
    }
    start = time.perf_counter()
    srcs = sources(scale, plan.names)
    prepared = {}

    def progress():
        data["seconds"] = time.perf_counter() - start
        if on_progress:
            on_progress(data)

    for src in srcs:  # references and ladders first: the long part, needed by every table
        t0 = time.perf_counter()
        renderer = src.renderer()
        ref, ref_record = reference(src, renderer, judges, scale, log)
        data["scenes"].append(
            {
                "name": src.name,
                "group": src.group,
                "size": [renderer.width, renderer.height],
                "load_s": time.perf_counter() - t0,
            }
        )
        data["references"][src.name] = ref_record
        data["ladders"][src.name] = ladder(
            src, renderer, ref, ref_record, judges, scale, targets, log
        )
        prepared[src.name] = (renderer, ref, ref_record)
        progress()
    if plan.only == "data":
        data["complete"] = True
        return data
    version = code_version()
    for arm in plan.arms:
        for ppd in scale.ppds:
            for src in srcs:
                renderer, ref, ref_record = prepared[src.name]
                for preset in PRESETS:
                    for seed in scale.seeds:
                        if data["arms"][arm.name]["unavailable"]:
                            continue
                        rec, image = run_one(src, renderer, arm, preset, ppd, seed, scale, version)
                        if "unavailable" in rec:
                            data["arms"][arm.name]["unavailable"] = rec["unavailable"]
                            log(f"stop {arm.name}: not available ({rec['unavailable']})")
                            continue
                        jods = (
                            judges.jods(f"run {rec['key']}", image, ref.image, ref_record["key"])
                            if judges
                            else None
                        )
                        data["runs"].append(
                            {
                                **{k: v for k, v in rec.items() if k != "key"},
                                "arm": arm.name,
                                "scene": src.name,
                                "group": src.group,
                                "ppd": ppd,
                                "preset": preset,
                                "seed": seed,
                                "jod": None
                                if jods is None
                                else {n: jods[n][str(ppd)] for n in JUDGES},
                            }
                        )
                if judges:
                    judges.cache.save()
                log(
                    f"{arm.name} @ {ppd:g} ppd {src.name}: "
                    + ", ".join(
                        f"{r['preset']} {r['spp']} spp"
                        + ("" if r["jod"] is None else f" {r['jod']['cvvdp']:.2f}")
                        for r in data["runs"]
                        if r["arm"] == arm.name
                        and r["scene"] == src.name
                        and r["ppd"] == ppd
                        and r["seed"] == scale.seeds[0]
                    )
                )
                progress()
    data["complete"] = True
    data["seconds"] = time.perf_counter() - start
    return data


# --- the command line -----------------------------------------------------------------------


def _default_names(args) -> tuple:
    scale = SMALL if args.small else FULL
    return (*scale.suite, *scale.held_out)


CLI = tk.Cli(
    __name__,
    __doc__,
    small=True,
    out=True,
    reanalyse="jod_bench_<scale>.json in --out",
    judge=lambda args: not (args.small or args.reanalyse),
    scenes=tk.Scenes(
        valid=lambda: (*tk.Scenes().valid_names(), *realscenes.load_manifest()),
        default=_default_names,
        help="suite and held-out scenes (default: all of the scale)",
    ),
)
CLI.add_argument(
    "--stops",
    nargs="+",
    metavar="NAME",
    help=f"the stops to run (default: the scale's; known: {', '.join(ARMS)})",
)
CLI.add_argument(
    "--stop",
    nargs="+",
    action="append",
    default=[],
    metavar="NAME KEY=VALUE",
    help="a stop of your own: a name and settings over each preset "
    "(e.g. --stop jod-m16 unit=jod min_spp=16); repeatable",
)
CLI.add_argument(
    "--only", choices=("data",), help="data: the references and ladders only (judged), no runs"
)
CLI.add_argument(
    "--no-judge",
    action="store_true",
    help="render and count samples only (what CI does without the judge)",
)


def _arms(args, scale: Scale) -> list[Arm]:
    names = args.stops or list(scale.arms)
    unknown = [n for n in names if n not in ARMS]
    if unknown:
        raise tk.BadInput(
            f"unknown stop {unknown[0]!r} (known: {', '.join(ARMS)}; or define "
            f"one with --stop NAME KEY=VALUE ...)"
        )
    arms = [ARMS[n] for n in names] + [parse_arm(words) for words in args.stop]
    for arm in arms:
        check_arm(arm)
    return arms


def _check(args) -> None:
    if not args.reanalyse:
        _arms(args, SMALL if args.small else FULL)


def _main(args) -> int:
    scale = SMALL if args.small else FULL
    name = f"jod_bench_{scale.name}.json"
    if (saved := tk.saved_results(args, name)) is not None:
        data = tk.read_json(saved)
    else:
        plan = Plan(
            scale,
            list(args.scenes),
            _arms(args, scale),
            only=args.only,
            judged=not args.no_judge,
            out=args.out,
            log=tk.log,
        )
        try:
            data = run(plan, on_progress=lambda partial: report.write(partial, args.out, name))
        except (realscenes.RealSceneError, OSError) as exc:
            raise tk.BadInput(exc) from None
    text = report.write(data, args.out, name)
    report.figures(data, args.out)
    print(text)
    return 0


main = CLI.entry(_main, check=_check)

if __name__ == "__main__":
    raise SystemExit(main())
