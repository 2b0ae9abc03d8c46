"""The ``jod`` unit (the presets'): the JOD a person's eye would give the frame, estimated at every
pass without a reference; the stop is at the target JOD itself.

After a pass the loop has the frame ``F`` (``N`` spp) and the frame before the pass (``N_a``); the
pass alone has ``k = N - N_a``. ``d = (F_before - F) sqrt(N_a / k)`` has, pixel by pixel, the
variance of ``F``'s own Monte Carlo error and is uncorrelated with it (the change of a pass times
``sqrt(N / k)``, as in :mod:`progressive.loop.estimate`). The estimate is ColorVideoVDP's JOD
(:class:`metric_core.JodModel`, [Mantiuk2024]) of ``F + d`` against ``F``: a second
image whose difference from ``F`` is distributed as ``F``'s from the converged image. ``F`` is a
noisy reference, though, and ColorVideoVDP masks a difference by the reference's contrast, so
``F`` would mask its own noise; the reference is therefore prepared with the noise's energy
removed from its masker (:func:`metric_core.prepare_noisy`). Measured on the benchmark suite and
checked on held-out real scenes (``benchmarks/RESULTS.md``, "The stop reads JOD"), this reads
the judge's JOD within a few hundredths at 8.5-9.8 JOD without a fitted correction, where the
plain pair was optimistic by 0.1-0.3.

The costly JOD model runs only where the stop or the schedule needs it. Every pass measures a
cheap noise amplitude of the same change, ``e``: the RMS over the pixels of ``d``'s luminance as
Weber contrast against the background before the pass (8-pixel block means, floored at 1%
of the mean), one pass over the pixels (the visibility unit's CSF filtering costs as much as the
JOD model at 1080p); it serves the decay guard and "not yet known" below. The model is
evaluated (from ``min_spp`` on: below it no estimate can stop the render) when no JOD is
known yet, and whenever the JOD predicted from the last evaluation,
``10 - (10 - J_a) (N / N_a)^-ALPHA`` (the deficit falls like ``N^-ALPHA``), could be within
:data:`EVALUATE_WITHIN` of the target's deficit, or is :data:`ANCHOR_REACH` times the samples
away. A prediction is returned only when it is clearly short of the target, so every stop is
on an evaluated JOD.

"Not yet known" (an estimate of None, which never stops a render): the first estimate of a run
(nothing to check it against), a pass whose change jumps above what Monte Carlo noise allows
(``e sqrt(N)`` grows by more than :data:`RISE_FACTOR`: light paths no earlier pass had found,
e.g. a caustic both earlier halves missed, just appeared), and a pass that changed nothing after
one that did. The decay guard (:meth:`JodEstimator.guard`) floors the JOD deficit at the fall
Monte Carlo allows, ``0.7^(2 ALPHA) D_prev (N_prev / N)^ALPHA`` (an error cannot fall faster
than ``1/sqrt(N)``; a faster fall means both halves missed a rare path [Dammertz2010]).

References
----------
[Mantiuk2024], [Dammertz2010], [ITU2015] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

import metric_core
from metric_core.cvvdp import default_parameters, jod_from_q, q_from_jod
from metric_core.luminance import REC709_Y  # Rec. 709 luminance weights [ITU2015]

from ._base import DECAY_GUARD_SLACK, FrameEstimator, Unit, register_unit

#: The JOD of an image identical to the converged one.
JOD_MAX = 10.0
#: The JOD deficit ``10 - JOD`` falls like ``N^-ALPHA`` near the presets' targets: the median
#: slope of the benchmark suite's and held-out scenes' uniform ladders between 7.5 and 9.8 JOD
#: (0.63 at 60 ppd, 0.59 at 30; 0.5-0.73 per scene; ``benchmarks/RESULTS.md``).
ALPHA = 0.6
#: The model is evaluated when the predicted deficit is at most this many times the target's.
EVALUATE_WITHIN = 1.5
#: A prediction reaches this many times the samples of the evaluation it starts from; beyond,
#: the model is evaluated again (the deficit's slope ALPHA is the suite's median, not the
#: scene's: 0.5-0.73 per scene, so four times the samples keep a prediction within ~15%).
ANCHOR_REACH = 4.0
#: A pass whose noise amplitude ``e sqrt(N)`` grows by more than this over the previous pass's
#: found light paths the earlier passes had not: its estimate is "not yet known". Between two
#: passes of the same light ``e sqrt(N)`` fluctuates by a few percent (thousands of pixels).
RISE_FACTOR = 1.5


#: The stop waits for an estimate this much above the quality asked for. The estimate is
#: unbiased near the presets' targets (median +0.01 to +0.02 JOD), so a stop at the first pass
#: whose estimate reaches the quality itself lands the judged JOD on both sides of it: in the
#: judged benchmark 23 of 150 runs missed without a margin, 15 of them by at most 0.06 JOD; with
#: this one 11 missed (4 by at most 0.06), for 1.0-1.3x the samples (``benchmarks/RESULTS.md``,
#: "Does the JOD stop meet each preset's JOD": the arm ``jod-q05`` is this configuration).
STOP_MARGIN_JOD = 0.05


#: The noise amplitude's contrast is taken against the frame's luminance floored at this share
#: of its mean: black pixels would make any change infinite contrast.
CONTRAST_FLOOR = 0.01
#: Side of the blocks whose mean luminance is the background of the noise amplitude's contrast
#: (8 pixels: about the eye's adaptation pool at 60 ppd, a 0.13 degree neighbourhood).
BACKGROUND_PX = 8


def predict_jod(jod_a, spp_a, spp):
    """The JOD at ``spp`` of a frame (or regions) judged ``jod_a`` at ``spp_a``, the deficit
    falling like ``N^-ALPHA``: ``10 - (10 - J_a) (N / N_a)^-ALPHA`` (scalars or arrays; a JOD
    above 10 reads as 10)."""
    deficit = JOD_MAX - np.minimum(jod_a, JOD_MAX)
    return JOD_MAX - deficit * (spp / spp_a) ** (-ALPHA)


def jod_model(settings, width_px: int) -> metric_core.JodModel:
    """The JOD model of the settings' display for a frame ``width_px`` wide (its ppd from the
    viewing geometry, its cd/m^2 per unit from ``luminance_scale``): the one the estimate, the
    denoised estimate and :meth:`Jod.measure` judge with."""
    ppd = metric_core.ViewingGeometry.resolve(width_px=width_px, **settings.view_kwargs()).ppd
    return metric_core.JodModel(ppd=ppd, luminance_scale=settings.luminance_scale)


class JodFrame(NamedTuple):
    """A prepared frame: the image (H x W x 3 float32, non-negative), its luminance and the
    mean luminance of each :data:`BACKGROUND_PX` block (floored), against which the noise
    amplitude's contrast is taken."""

    image: np.ndarray
    luminance: np.ndarray
    background: np.ndarray


def block_background(y: np.ndarray, floor: float) -> np.ndarray:
    """``y``'s mean over :data:`BACKGROUND_PX`-pixel blocks (the last ones cut at the edge),
    floored: what the eye adapts to around a pixel, at the cost of one pass over the pixels."""
    b = BACKGROUND_PX
    h, w = y.shape
    rows = np.add.reduceat(y, np.arange(0, h, b), axis=0, dtype=np.float64)
    sums = np.add.reduceat(rows, np.arange(0, w, b), axis=1)
    counts = np.outer(
        np.diff(np.append(np.arange(0, h, b), h)), np.diff(np.append(np.arange(0, w, b), w))
    )
    return np.maximum(sums / counts, floor).astype(np.float32)


def noise_amplitude(current: JodFrame, previous: JodFrame) -> float:
    """RMS Weber contrast of the luminance change from ``previous`` to ``current``, against
    ``previous``'s block background: the cheap tracker of the noise between passes. Against
    what was around before, light that a pass found where the frame was dark reads as the
    large change it is."""
    b = BACKGROUND_PX
    diff = previous.luminance - current.luminance
    h, w = diff.shape
    padded = np.zeros((-(-h // b) * b, -(-w // b) * b), np.float32)
    padded[:h, :w] = diff
    blocks = padded.reshape(padded.shape[0] // b, b, padded.shape[1] // b, b)
    energy = np.square(blocks).sum(axis=(1, 3), dtype=np.float64)
    return float(np.sqrt((energy / np.square(previous.background)).sum() / (h * w)))


class _Kept:
    """The last evaluation of a run's frame: the prepared frame, the model's result (its band
    differences kept) and the frame's spp; its regions' JODs pooled once, when first asked."""

    __slots__ = ("frame", "result", "spp", "_regions")

    def __init__(self, frame, result, spp):
        self.frame, self.result, self.spp, self._regions = frame, result, spp, None

    def regions(self, tile_px: int) -> np.ndarray:
        cached = self._regions
        if cached is None or cached[0] != tile_px:
            cached = self._regions = (tile_px, self.result.tile_jods(tile_px))
        return cached[1]


class JodEstimator(FrameEstimator):
    """One run's JOD estimates (see the module docstring), with its state across passes."""

    noise_ceiling = math.inf
    divides_by_mean = True

    def __init__(self, settings):
        super().__init__(settings)
        self.target = float(settings.threshold)
        self.model: metric_core.JodModel | None = None  # made at the first frame (its ppd)
        self.e_prev: float | None = None  # the last pass's noise amplitude
        self.spp_prev: int | None = None  # and the spp it was measured at
        self.anchor: tuple | None = None  # (e, JOD) of the last evaluation
        self.evaluations = 0
        self.model_s = 0.0
        self._tiles = None  # (prepared frame, its regions' JODs) of the last evaluation

    # -- frames --------------------------------------------------------------------------

    def prepare(self, image):
        """The base's preparation (negative values clipped; None for a black frame, which has
        nothing to judge yet), its black-frame test read off the luminance this unit computes
        anyway: one luminance and one mean per pass, not two."""
        rgb = np.asarray(image, dtype=np.float32)
        rgb = np.maximum(rgb if rgb.shape[-1] == 3 else rgb[..., :3], np.float32(0))
        y = rgb @ REC709_Y
        mean = float(y.mean(dtype=np.float64))
        if not mean > 0:
            return None
        if self.model is None:
            self.model = jod_model(self.settings, rgb.shape[1])
        return JodFrame(rgb, y, block_background(y, CONTRAST_FLOOR * mean))

    # -- the estimate --------------------------------------------------------------------

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int) -> float | None:
        if current is None or previous is None:
            return None
        spp = spp_before + pass_spp
        scale = self.settings.calibration * math.sqrt(spp_before / pass_spp)
        e = scale * noise_amplitude(current, previous)
        first = self.e_prev is None or self.spp_prev != spp_before
        risen = not first and e * math.sqrt(spp) > RISE_FACTOR * self.e_prev * math.sqrt(spp_before)
        vanished = not first and e == 0 < self.e_prev
        self.e_prev, self.spp_prev = e, spp
        if first or risen or vanished:
            # A first pair has nothing to check it by; new light changes how the noise reads;
            # a pass that changed nothing after one that did missed what the other saw. The
            # next known estimate is evaluated afresh.
            self.anchor = None
            return None
        if spp < self.settings.min_spp:
            # Below min_spp no estimate can stop the render, and the schedule goes straight to
            # min_spp whatever it says (at most doubling): the model would run for nothing.
            return None
        predicted = self.predicted(spp)
        far = EVALUATE_WITHIN * self.deficit_target()
        if predicted is not None and JOD_MAX - predicted > far:
            return predicted
        d = (previous.image - current.image) * np.float32(scale)
        value = self.judge(current.image, d, current=current, spp=spp)
        self.anchor = (e, value, spp)
        return value

    def judge(self, frame: np.ndarray, d: np.ndarray, *, current=None, spp=None) -> float:
        """The JOD of ``frame + d`` against ``frame``, the masker without ``d``'s energy; with
        ``current`` (the prepared frame) the evaluation is kept, so that :meth:`tile_estimates`
        of the same frame pools its regions from it (only then: a whole-frame render with no
        live view never asks), and, with ``spp`` (the frame's), :meth:`live_tile_estimates` of
        later frames predicts theirs from it."""
        start = time.perf_counter()
        # The last evaluation's band differences go first: two sets at once would double the
        # model's peak memory on a large frame (about 16 bytes per pixel each).
        self._tiles = None
        result = self._evaluate(frame, d, keep=current is not None)
        self._tiles = None if current is None else _Kept(current, result, spp)
        self.model_s += time.perf_counter() - start
        self.evaluations += 1
        return float(result.jod)

    def predicted(self, spp: int) -> float | None:
        """The JOD at ``spp`` from the last evaluation, ``10 - (10 - J_a) (N / N_a)^-ALPHA``
        (None before one, or when that was more than :data:`ANCHOR_REACH` times fewer samples
        ago). From the samples, not the noise amplitude: that jumps with every firefly."""
        if self.anchor is None or spp > ANCHOR_REACH * self.anchor[2]:
            return None
        _, j_a, spp_a = self.anchor
        return float(predict_jod(j_a, spp_a, spp))

    def deficit_target(self) -> float:
        return max(JOD_MAX - self.target, 1e-3)

    def guard(self, estimate, previous, *, spp_before, spp_after):
        """The decay guard in JOD: the deficit ``10 - JOD`` cannot fall faster than Monte Carlo
        noise allows, ``D >= 0.7^(2 ALPHA) D_prev (N_before / N_after)^ALPHA`` (the error
        units' floor ``0.7 e_prev sqrt(N_before / N_after)`` through ``D ~ e^(2 ALPHA)``).
        Scalars or per-region arrays. It bites only on a fall of more than half the deficit per
        doubling (the regular fall is a third)."""
        if estimate is None or previous is None:
            return estimate
        previous = np.asarray(previous, dtype=np.float64)
        ratio = np.asarray(spp_before, dtype=np.float64) / np.asarray(spp_after, np.float64)
        floor = DECAY_GUARD_SLACK ** (2 * ALPHA) * (JOD_MAX - previous) * ratio**ALPHA
        out = np.minimum(estimate, JOD_MAX - floor)
        return float(out) if np.ndim(out) == 0 else out

    def tile_estimates(self, current, previous, *, correction=1.0):
        """Each region's estimated JOD (``settings.tile_px`` squares): the same pair as
        :meth:`estimate`, with each region's own ``sqrt(N / k)`` (``correction``, a scalar or
        one per region), pooled region by region (:mod:`metric_core.cvvdp.tiles`). Changes
        nothing of the estimator's state."""
        if current is None or previous is None:
            return None
        t = self.settings.tile_px
        kept = self._tiles  # once: the live view calls this from its own thread
        if kept is not None and kept.frame is current and np.ndim(correction) == 0:
            return kept.regions(t)  # the last estimate's own evaluation of this very frame
        scale = np.asarray(correction, dtype=np.float64) * self.settings.calibration
        if scale.ndim == 2:  # one per region -> one per pixel
            h, w = current.image.shape[:2]
            scale = np.repeat(np.repeat(scale, t, axis=0), t, axis=1)[:h, :w, None]
        d = (previous.image - current.image) * scale.astype(np.float32)
        return self._evaluate(current.image, d.astype(np.float32), keep=True).tile_jods(t)

    def live_tile_estimates(self, current, previous, *, correction=1.0, spp: int):
        """The live view's regions: the evaluated frame's own, or, for a frame whose estimate
        was predicted (no evaluation since the last one), each region predicted from that
        evaluation as the frame is, ``10 - (10 - J_a) (N / N_a)^-ALPHA``, instead of a full
        evaluation of the model on the view's thread for every pass (which would take a core
        from the render). Anything else (no evaluation kept, an estimate not yet known, a
        frame beyond the prediction's reach) is evaluated as :meth:`tile_estimates` is."""
        kept, anchor = self._tiles, self.anchor  # once each: called from the view's thread
        if (
            kept is not None
            and kept.frame is not current  # an evaluated frame's own: tile_estimates below
            and kept.spp is not None
            and anchor is not None
            and anchor[2] == kept.spp
            and kept.spp <= spp <= ANCHOR_REACH * kept.spp
        ):
            return predict_jod(kept.regions(self.settings.tile_px), kept.spp, spp)
        return self.tile_estimates(current, previous, correction=correction)

    def _evaluate(self, frame: np.ndarray, d: np.ndarray, *, keep: bool):
        """ColorVideoVDP's result of ``frame + d`` against ``frame``, the masker without ``d``'s
        energy (with its band differences when ``keep``, for the regions' JODs)."""
        noisy = self.model.contrast(np.maximum(frame + d, 0.0))  # once, for both uses
        prepared = metric_core.prepare_noisy(self.model, frame, noisy)
        return self.model.score(prepared, noisy, keep_differences=keep)

    # -- checkpoints ---------------------------------------------------------------------

    def state(self) -> dict:
        anchor = (np.nan, np.nan, np.nan) if self.anchor is None else self.anchor
        values = [
            np.nan if self.e_prev is None else self.e_prev,
            np.nan if self.spp_prev is None else self.spp_prev,
            *anchor,
        ]
        return {"jod_state": np.array(values, dtype=np.float64)}

    def restore(self, state: dict) -> None:
        if not state or "jod_state" not in state:
            return
        e_prev, spp_prev, e_a, j_a, spp_a = (float(x) for x in state["jod_state"])
        self.e_prev = None if math.isnan(e_prev) else e_prev
        self.spp_prev = None if math.isnan(spp_prev) else int(spp_prev)
        self.anchor = None if math.isnan(e_a) else (e_a, j_a, spp_a)

    def record(self) -> dict:
        """What the result's JSON says of the estimator: model evaluations and their time."""
        return {
            "model_evaluations": self.evaluations,
            "model_s": self.model_s,
            "alpha": ALPHA,
            "evaluate_within": EVALUATE_WITHIN,
            "anchor_reach": ANCHOR_REACH,
            "rise_factor": RISE_FACTOR,
            "stop_margin_jod": STOP_MARGIN_JOD,
        }


class Jod(Unit):
    """The registry entry of ``unit = "jod"``: a quality in JOD, higher is better."""

    name = "jod"
    description = (
        "the JOD a person would give the frame against the converged image "
        "(ColorVideoVDP; 10 = no visible difference), estimated without a reference"
    )
    label = "estimated quality (JOD, ColorVideoVDP)"
    symbol = "JOD"
    higher_is_better = True
    log_axis = False
    supports_regions = True

    def format(self, value: float, spec: str = ".2f") -> str:
        # JODs read to two decimals ("9.52 JOD"); a target asked for as "g" as given ("9.5").
        return super().format(value, "g" if spec == "g" else ".2f")

    def jod_of(self, estimate: float) -> float:
        return float(estimate)

    def pool_regions(self, estimates, pixels=None) -> float:
        """The frame's JOD from its regions': each region's JOD back to ColorVideoVDP's pooled
        ``Q``, pooled over the pixels as the model pools them (a mean of ``Q^beta``,
        ``beta`` = 2), and to JOD again. Within 0.01 JOD of the whole frame's own score on
        the test pattern of ``tests/test_jod_stop.py``."""
        params = default_parameters()
        j = np.asarray(estimates, dtype=np.float64)
        q = np.vectorize(lambda v: q_from_jod(min(v, JOD_MAX), params))(j)
        w = np.ones_like(q) if pixels is None else np.asarray(pixels, np.float64).reshape(q.shape)
        pooled = (np.sum(w * q**params.beta) / np.sum(w)) ** (1.0 / params.beta)
        return float(jod_from_q(pooled, params))

    def title(self, settings) -> str:
        return "JOD (ColorVideoVDP, no reference)"

    # -- direction -----------------------------------------------------------------------

    def meets(self, estimate, target):
        return estimate >= target

    def short_of(self, estimate, target):
        return estimate < target

    def better(self, a, b) -> bool:
        return a > b

    # -- the target is the quality itself ------------------------------------------------

    def check_target(self, target: float) -> None:
        if not (math.isfinite(target) and 0 < target < JOD_MAX):
            raise ValueError(
                f"quality must be a JOD between 0 and {JOD_MAX:g}, not including "
                f"{JOD_MAX:g} (no visible difference, which a render only "
                f"approaches; draft 8, final 9.5), got {target}"
            )

    def target_for(self, quality_jod: float) -> float:
        """The estimate the stop waits for: the quality plus :data:`STOP_MARGIN_JOD` (at most
        half the way to 10, so that a quality near 10 stays reachable)."""
        self.check_target(quality_jod)
        q = float(quality_jod)
        return min(q + STOP_MARGIN_JOD, (q + JOD_MAX) / 2)

    def quality_for(self, target: float) -> float | None:
        t = float(target)
        return max(t - STOP_MARGIN_JOD, 2 * t - JOD_MAX)

    def jod_range(self) -> tuple[float, float]:
        return (0.0, JOD_MAX)

    def denoised_margin(self, quality_jod) -> float:
        return 1.0

    # -- one run -------------------------------------------------------------------------

    def estimator(self, settings) -> JodEstimator:
        return JodEstimator(settings)

    def spp_needed(self, spp, estimate, target, *, margin: float = 1.0):
        """``spp * margin * (D / D_target)^(1 / ALPHA)``, ``D = 10 - JOD``: the deficit falls
        like ``N^-ALPHA`` (:data:`ALPHA`). Scalars or arrays; NaN where the estimate is."""
        spp = np.asarray(spp, dtype=np.float64)
        deficit = JOD_MAX - np.asarray(estimate, dtype=np.float64)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            need = (
                spp * margin * np.power(np.maximum(deficit, 0.0) / (JOD_MAX - target), 1.0 / ALPHA)
            )
        return float(need) if need.ndim == 0 else need

    def denoised_guard(self, estimate, previous, *, spp_before, spp_after):
        return estimate

    # -- the truth -----------------------------------------------------------------------

    def measure(self, image, reference, *, settings) -> float:
        """ColorVideoVDP's JOD (:class:`metric_core.JodModel`) of ``image`` against
        ``reference`` at the settings' display."""
        ref = np.asarray(reference, dtype=np.float32)
        model = jod_model(settings, ref.shape[1])
        return float(
            model.judge(np.maximum(np.asarray(image, np.float32), 0), np.maximum(ref, 0)).jod
        )


register_unit(Jod())
