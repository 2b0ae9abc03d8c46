"""Would a firefly-deficit term in the JOD estimate catch the rare light the stop misses? (a study)

    python -m benchmarks.firefly_deficit --judge benchmarks/results/jod_bench_floor.json --out DIR
    python -m benchmarks.firefly_deficit --blocks --out DIR     # the caustic's frames, in blocks

Issue 20. The stop's estimate judges the pair (``F + d``, ``F``), ``d`` the pass's change scaled
to the frame's own Monte Carlo error (``progressive.units.jod``): ``d`` has the error's variance
pixel by pixel, and it is symmetric. A pixel lit by a rare path (a caustic found by a BSDF sample
hitting a small light) is not: most frames of a few samples miss the path there and are too
dark, and a few pixels have a firefly, one sample's light worth many times the mean. So the
error of a *typical* frame is a broad deficit around fireflies, which a symmetric ``d`` does not
have (and the fireflies themselves sit in the frame that masks them).

``--blocks`` shows it on the suite's caustic (the judged benchmark's ladders and reference): the
frames' luminance over the reference's in 4 x 4 pixel blocks, at 16, 32 and 256 spp.

The term. After a pass the loop has the frame before it, ``A`` (``N_a`` spp), and the frame
``F`` (``N``); the pass alone is ``B = (N F - N_a A) / k``. A pixel is a *spike* where
``|Y_A - Y_B|`` exceeds :attr:`Variant.threshold` robust deviations of it around the pixel
(1.4826 times the median over 7 x 7) and the smaller of ``Y_A``, ``Y_B`` is under
:attr:`Variant.ratio` times the larger: one side found light the other did not (a bright light
both sides see is no spike, whatever its noise). The spike's excess in ``F`` over the other
side, ``X``, is light a typical frame of this many samples lacks around it: the term spreads it
over a Gaussian footprint of :attr:`Variant.sigma_px` and takes it from the pair's difference,
``d' = d - G * X`` (variant ``all``), or one hit's worth per footprint, ``d' = d - (G * X) /
max(H, 1)`` with ``H`` the spikes in the footprint (``per-hit``: having seen ``h`` hits, the mean
is ``h + 1`` hits under a flat prior, so a typical frame lacks about one).

Each variant is a unit of its own, registered while the study runs (:func:`registered`;
``jod_firefly_all``, ...): the shipped ``jod`` unit with the term in its estimator. The runs are the judged benchmark's 156
(:func:`benchmarks.stop_trace.trace`), the shipped stop first, judged against its cached
certified references, with its rows (met, spp over the oracle, |est - judged|). Results in
``benchmarks/RESULTS.md``; nothing here ships.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from metric_core.luminance import REC709_Y
from progressive.units.jod import Jod, JodEstimator

from . import jod_bench, stop_trace
from . import toolkit as tk


@dataclass(frozen=True)
class Variant:
    """The firefly-deficit term's parameters (the module docstring)."""

    name: str
    threshold: float = 20.0  # robust deviations of |Y_A - Y_B| for a spike
    ratio: float = 0.2  # the dark side under this times the bright one
    sigma_px: float = 4.0  # the footprint a spike's light is spread over
    per_hit: bool = False  # one hit's worth per footprint instead of every spike's

    @property
    def unit(self) -> str:
        return "jod_firefly_" + self.name.replace("-", "_")


VARIANTS = (Variant("all"), Variant("per-hit", per_hit=True))


def deficit(frame, before, *, spp_before: int, pass_spp: int, variant: Variant):
    """``(G * X)`` (or per hit, the module docstring) as an H x W x 3 float32 array and the
    number of spikes; ``(None, 0)`` without any."""
    f = np.asarray(frame, np.float32)
    a = np.asarray(before, np.float32)
    n = spp_before + pass_spp
    b = (n * f - spp_before * a) / pass_spp  # the pass alone
    ya, yb = a @ REC709_Y, b @ REC709_Y
    diff = np.abs(ya - yb)
    spread = 1.4826 * ndimage.median_filter(diff, size=7)
    floor = 1e-3 * max(float(np.median(f @ REC709_Y)), 1e-6)  # flat, noiseless regions
    bright, dark = np.maximum(ya, yb), np.maximum(np.minimum(ya, yb), 0)
    spike = (diff > variant.threshold * np.maximum(spread, floor)) & (dark < variant.ratio * bright)
    count = int(spike.sum())
    if count == 0:
        return None, 0
    other = np.where((ya > yb)[..., None], b, a)
    excess = np.where(spike[..., None], np.maximum(f - other, 0), 0).astype(np.float32)
    sigma = variant.sigma_px
    low = ndimage.gaussian_filter(excess, sigma=(sigma, sigma, 0), mode="reflect")
    if variant.per_hit:
        # Spikes in the footprint: the density times the kernel's effective area 4 pi sigma^2.
        hits = ndimage.gaussian_filter(spike.astype(np.float32), sigma=sigma, mode="reflect")
        low = low / np.maximum(hits * (4 * np.pi * sigma * sigma), 1.0)[..., None]
    return low.astype(np.float32), count


class FireflyEstimator(JodEstimator):
    """The shipped estimator with the term taken from the pair's difference."""

    def __init__(self, settings, variant: Variant):
        super().__init__(settings)
        self.variant = variant
        self._pair = None
        self.spiked = 0  # evaluations with a spike

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int):
        self._pair = None if previous is None else (previous.image, spp_before, pass_spp)
        try:
            return super().estimate(current, previous, spp_before=spp_before, pass_spp=pass_spp)
        finally:
            self._pair = None  # the regions' evaluations (live view, adaptive) keep d as it is

    def judge(self, frame, d, *, current=None, spp=None) -> float:
        if self._pair is not None:
            before, spp_before, pass_spp = self._pair
            low, _ = deficit(
                frame, before, spp_before=spp_before, pass_spp=pass_spp, variant=self.variant
            )
            if low is not None:
                self.spiked += 1
                d = (d - low).astype(np.float32)
        return super().judge(frame, d, current=current, spp=spp)


class FireflyJod(Jod):
    """The ``jod`` unit with :class:`FireflyEstimator` (this study's own registration)."""

    def __init__(self, variant: Variant):
        self.variant = variant
        self.name = variant.unit
        self.description = f"the jod unit with the firefly-deficit term ({variant.name}; a study)"

    def estimator(self, settings) -> FireflyEstimator:
        return FireflyEstimator(settings, self.variant)


def registered():
    """The variants' units in the registry while the study runs, and only then
    (:func:`benchmarks.stop_trace.registered`)."""
    return stop_trace.registered([FireflyJod(v) for v in VARIANTS])


# --- the caustic in blocks --------------------------------------------------------------------


def blocks(block_px: int = 4, spps=(16, 32, 256)) -> str:
    """The caustic's ladder frames' luminance over the reference's, in blocks (markdown)."""

    scale = jod_bench.FULL
    (src,) = jod_bench.sources(scale, ["caustic"])
    ref = jod_bench.required_reference(src, scale, option="--blocks")
    y_ref = np.asarray(ref.image, np.float64) @ REC709_Y

    def pooled(y):
        h, w = (s // block_px * block_px for s in y.shape)
        return y[:h, :w].reshape(h // block_px, block_px, w // block_px, block_px).mean((1, 3))

    lines = []
    for seed in scale.ladder_seeds:
        ladder = jod_bench.required_ladder(src, seed, option="--blocks")
        for j in range(len(ladder.passes)):
            sums = ladder.prefix(j)
            spp = int(round(float(sums.weight.mean())))
            if spp not in spps:
                continue
            ratio = pooled(sums.develop().astype(np.float64) @ REC709_Y) / pooled(y_ref)
            lines += [f"seed {seed}, {spp} spp:", "```"]
            lines += [" ".join(f"{v:5.2f}" for v in row) for row in ratio]
            lines += ["```", ""]
    return "\n".join(lines)


# --- the command ------------------------------------------------------------------------------

CLI = tk.Cli(__name__, __doc__, out=True)
stop_trace.add_judge_option(CLI)
CLI.add_argument("--blocks", action="store_true", help="only the caustic's frames in blocks")


def _main(args) -> int:
    out = Path(args.out)
    if args.blocks:
        text = blocks()
        tk.write_text(out / "firefly_blocks.md", text)
        print(text)
        return 0
    stop_trace.judge_study(
        args.judge,
        units=[FireflyJod(v) for v in VARIANTS],
        variants=[(v.name, v.unit) for v in VARIANTS],
        out=out,
        prefix="firefly",
        command="python -m benchmarks.firefly_deficit",
        record={"variants": [asdict(v) for v in VARIANTS]},
    )
    return 0


main = CLI.entry(_main)

if __name__ == "__main__":
    raise SystemExit(main())
