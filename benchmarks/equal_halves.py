"""Would an estimate always from equal halves of the frame read rare light as the judge does? (a study)

    python -m benchmarks.equal_halves --judge benchmarks/results/jod_bench_floor.json --out DIR

Issue 20. The stop's estimate judges ``F + d`` against the frame ``F``, ``d`` made from the frame
before the last pass and that pass. After a predictive top-up the two are unequal (a pass of a
quarter of the frame: a 3:1 split), and on heavy-tailed noise the same frame's estimate is then
much more optimistic than from a 1:1 split (``benchmarks/RESULTS.md``, "The split an estimate
comes from": p90 0.20 against 0.46 JOD over 220 rungs, ``tut_cbox`` +0.07 against +0.37).

The design this tests: the frame kept as two running halves. Every pass is rendered as two
parts of half its spp, each with a seed of its own (:class:`HalvesRenderer`: the first part keeps
the pass's seed, the second takes a seed derived from it), the larger part to the half with
fewer samples, so the halves never differ by more than a sample per pixel whatever the
schedule; the estimate's difference is ``d = (H_1 - H_2) sqrt(n_1 n_2) / N`` at every pass
(:class:`HalvesEstimator`, a unit of its own, ``jod_halves``, registered only while the study
runs). Both arms run on the two-part passes, so they judge the same samples: the shipped
estimator (``jod``, from the frame before the pass; it never reads the halves) and the halves'
(``halves``). Rendering a pass in two parts changes its samples, so the shipped arm here is not
the judged run's.

The runs are the judged benchmark's 156, judged as ``stop_trace --judge`` does
(:mod:`benchmarks.stop_trace`). Results in ``benchmarks/RESULTS.md``; nothing here ships.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from progressive.loop.schedule import pass_seed
from progressive.renderer import RunningSum
from progressive.units.jod import Jod, JodEstimator

from . import stop_trace
from . import toolkit as tk

#: Mixed into a pass's seed for its second part, with the index below (any constants: the
#: parts must only differ).
SECOND_PART_SALT = 0x5A5A5A5A
SECOND_PART_INDEX = 7


class HalvesRenderer:
    """A renderer whose every pass is rendered as two parts, each added to one running half.

    The runs of one scene share the renderer; each run's estimator starts the halves afresh
    (:meth:`reset`). Everything else is the wrapped renderer's."""

    #: The renderer the last estimator made reads (the study runs one render at a time).
    current: HalvesRenderer | None = None

    def __init__(self, inner):
        self.inner = inner
        self.reset()
        HalvesRenderer.current = self

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def reset(self) -> None:
        self.halves = [RunningSum(), RunningSum()]
        self.spp = [0, 0]

    def _add(self, i: int, part, spp: int) -> None:
        self.halves[i].add(part)
        self.spp[i] += spp

    def render_pass(self, spp: int, seed: int):
        fewer = 0 if self.spp[0] <= self.spp[1] else 1
        if spp < 2:
            part = self.inner.render_pass(spp, seed)
            self._add(fewer, part, spp)
            return part
        large, small = spp - spp // 2, spp // 2
        first = self.inner.render_pass(large, seed)
        second = self.inner.render_pass(
            small, pass_seed(seed ^ SECOND_PART_SALT, SECOND_PART_INDEX)
        )
        self._add(fewer, first, large)
        self._add(1 - fewer, second, small)
        return first + second

    def difference(self, spp: int) -> np.ndarray | None:
        """``(H_1 - H_2) sqrt(n_1 n_2) / N`` of a frame of ``spp`` samples, or None when the
        halves do not make up that frame (or one is empty)."""
        n1, n2 = self.spp
        if n1 + n2 != spp or n1 == 0 or n2 == 0:
            return None
        a, b = (h.total.develop() for h in self.halves)
        return ((a - b) * np.float32(math.sqrt(n1 * n2) / (n1 + n2))).astype(np.float32)


class HalvesEstimator(JodEstimator):
    """The shipped estimator with ``d`` from the running halves (the module docstring)."""

    def __init__(self, settings):
        super().__init__(settings)
        self.renderer = HalvesRenderer.current
        if self.renderer is not None:
            self.renderer.reset()

    def judge(self, frame, d, *, current=None, spp=None) -> float:
        halves = None if self.renderer is None or spp is None else self.renderer.difference(spp)
        if halves is not None:
            d = halves * np.float32(self.settings.calibration)
        return super().judge(frame, d, current=current, spp=spp)


class HalvesJod(Jod):
    """The ``jod`` unit with :class:`HalvesEstimator` (this study's own registration)."""

    name = "jod_halves"
    description = "the jod unit, its pair from equal running halves (a study)"

    def estimator(self, settings) -> HalvesEstimator:
        return HalvesEstimator(settings)


CLI = tk.Cli(__name__, __doc__, out=True)
stop_trace.add_judge_option(CLI)


def _main(args) -> int:
    stop_trace.judge_study(
        args.judge,
        units=[HalvesJod()],
        variants=[("halves", HalvesJod.name)],
        out=Path(args.out),
        prefix="halves",
        command="python -m benchmarks.equal_halves",
        renderer_wrapper=HalvesRenderer,
        record={"second_part_seed": {"salt": SECOND_PART_SALT, "index": SECOND_PART_INDEX}},
    )
    return 0


main = CLI.entry(_main)

if __name__ == "__main__":
    raise SystemExit(main())
