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

The costly JOD model runs only where the stop or the schedule needs it. Every pass measures the
cheap visibility unit of the same change (:mod:`progressive.units.visibility`: a noise amplitude
``e``); the model is evaluated when no JOD is known yet, and whenever the JOD predicted from the
last evaluation, ``10 - (10 - J_a) (e / e_a)^(2 ALPHA)`` (the deficit falls like ``N^-ALPHA``,
``e`` like ``N^-1/2``), could be within :data:`EVALUATE_WITHIN` of the target's deficit. A
prediction is returned only when it is clearly short of the target, so every stop is on an
evaluated JOD.

"Not yet known" (an estimate of None, which never stops a render): the first estimate of a run
(nothing to check it against), and a pass whose visible change jumps above what Monte Carlo
noise allows (``e sqrt(N)`` grows by more than :data:`RISE_FACTOR`: light paths no earlier pass
had found, e.g. a caustic both earlier halves missed, just appeared). The decay guard acts on the
noise amplitude before the model sees it: ``e`` is floored at ``0.7 e_prev sqrt(N_prev / N)``
(Monte Carlo error cannot fall faster than ``1/sqrt(N)``; a faster fall means both halves
missed a rare path [Dammertz2010]) and ``d`` is scaled up to the floor, so the JOD judged is that of noise at
least as large as the previous pass allows.

References
----------
[Mantiuk2024], [Dammertz2010] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

import metric_core
from metric_core.cvvdp import default_parameters, jod_from_q, q_from_jod

from ._base import DECAY_GUARD_SLACK, FrameEstimator, Unit, register_unit
from .visibility import pooling as visibility_pooling
from .visibility import visibility_kwargs

#: The JOD of an image identical to the converged one.
JOD_MAX = 10.0
#: The JOD deficit ``10 - JOD`` falls like ``N^-ALPHA`` near the presets' targets: the median
#: slope of the benchmark suite's and held-out scenes' uniform ladders between 7.5 and 9.8 JOD
#: (0.63 at 60 ppd, 0.59 at 30; 0.5-0.73 per scene; ``benchmarks/RESULTS.md``).
ALPHA = 0.6
#: The model is evaluated when the predicted deficit is at most this many times the target's.
EVALUATE_WITHIN = 1.5
#: A pass whose noise amplitude ``e sqrt(N)`` grows by more than this over the previous pass's
#: found light paths the earlier passes had not: its estimate is "not yet known". Between two
#: passes of the same light ``e sqrt(N)`` fluctuates by a few percent (thousands of pixels).
RISE_FACTOR = 1.5


class JodFrame(NamedTuple):
    """A prepared frame: the image (H x W x 3 float32, non-negative) and its visibility frame
    (the cheap noise tracker's)."""

    image: np.ndarray
    visibility: object


class JodEstimator(FrameEstimator):
    """One run's JOD estimates (see the module docstring), with its state across passes."""

    # The JOD unit guards inside :meth:`estimate` (on the noise amplitude); the loop's guard
    # call passes the estimate through.
    noise_ceiling = math.inf
    divides_by_mean = True

    def __init__(self, settings):
        super().__init__(settings)
        self.target = float(settings.threshold)
        self.visibility_kwargs = visibility_kwargs(settings)
        self.pooling = visibility_pooling()
        self.model: metric_core.JodModel | None = None  # made at the first frame (its ppd)
        self.e_prev: float | None = None    # the last pass's (guarded) noise amplitude
        self.spp_prev: int | None = None    # and the spp it was measured at
        self.anchor: tuple | None = None    # (e, JOD) of the last evaluation
        self.evaluations = 0
        self.model_s = 0.0
        self._tiles = None  # (prepared frame, its regions' JODs) of the last evaluation

    # -- frames --------------------------------------------------------------------------

    def _prepare(self, image):
        if self.model is None:
            ppd = metric_core.ViewingGeometry.resolve(
                width_px=image.shape[1], **self.settings.view_kwargs()).ppd
            self.model = metric_core.JodModel(ppd=ppd,
                                              luminance_scale=self.settings.luminance_scale)
        rgb = np.ascontiguousarray(np.asarray(image, dtype=np.float32)[..., :3])
        return JodFrame(rgb, metric_core.prepare_visibility(rgb, **self.visibility_kwargs))

    # -- the estimate --------------------------------------------------------------------

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int) -> float | None:
        if current is None or previous is None:
            return None
        spp = spp_before + pass_spp
        scale = self.settings.calibration * math.sqrt(spp_before / pass_spp)
        e = scale * metric_core.visible_error(current.visibility, previous.visibility,
                                              pooling=self.pooling,
                                              tile_px=self.settings.tile_px)
        first = self.e_prev is None or self.spp_prev != spp_before
        gain = 1.0
        if not first and self.settings.decay_guard:
            floor = DECAY_GUARD_SLACK * self.e_prev * math.sqrt(spp_before / spp)
            if e < floor:
                gain = floor / e if e > 0 else math.inf
        risen = not first and e * math.sqrt(spp) > RISE_FACTOR * self.e_prev * math.sqrt(
            spp_before)
        if not math.isfinite(gain):
            # Nothing changed although the previous pass saw noise: both frames missed the
            # same light; the noise cannot be known from this pair.
            self.e_prev, self.spp_prev = self.e_prev * math.sqrt(spp_before / spp), spp
            return None
        e_guarded = e * gain
        self.e_prev, self.spp_prev = e_guarded, spp
        if first or risen:
            return None
        predicted = self.predicted(e_guarded)
        if predicted is not None and (JOD_MAX - predicted) > EVALUATE_WITHIN * self.deficit_target():
            return predicted
        d = (previous.image - current.image) * np.float32(scale * gain)
        value = self.judge(current.image, d, current=current)
        self.anchor = (e_guarded, value)
        return value

    def judge(self, frame: np.ndarray, d: np.ndarray, *, current=None) -> float:
        """The JOD of ``frame + d`` against ``frame``, the masker without ``d``'s energy; with
        ``current`` (the prepared frame) its regions' JODs are kept for :meth:`tile_estimates`."""
        start = time.perf_counter()
        value, tiles = self._evaluate(frame, d, tiles=current is not None)
        self._tiles = None if current is None else (current, tiles)
        self.model_s += time.perf_counter() - start
        self.evaluations += 1
        return value

    def predicted(self, e: float) -> float | None:
        """The JOD at noise amplitude ``e`` from the last evaluation (None before one)."""
        if self.anchor is None:
            return None
        e_a, j_a = self.anchor
        if not e_a > 0:
            return JOD_MAX if e == 0 else None
        return JOD_MAX - (JOD_MAX - j_a) * (e / e_a) ** (2 * ALPHA)

    def deficit_target(self) -> float:
        return max(JOD_MAX - self.target, 1e-3)

    def guard(self, estimate, previous, *, spp_before, spp_after):
        """The decay guard in JOD: the deficit ``10 - JOD`` cannot fall faster than Monte Carlo
        noise allows, ``D >= 0.7^(2 ALPHA) D_prev (N_before / N_after)^ALPHA`` (the error
        units' floor ``0.7 e_prev sqrt(N_before / N_after)`` through ``D ~ e^(2 ALPHA)``).
        Scalars or per-region arrays. The whole-frame estimate is guarded on its noise
        amplitude already (:meth:`estimate`); this floor only bites on a fall of more than
        half the deficit per doubling."""
        if estimate is None or previous is None:
            return estimate
        previous = np.asarray(previous, dtype=np.float64)
        ratio = np.asarray(spp_before, dtype=np.float64) / np.asarray(spp_after, np.float64)
        floor = DECAY_GUARD_SLACK ** (2 * ALPHA) * (JOD_MAX - previous) * ratio ** ALPHA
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
        if self._tiles is not None and self._tiles[0] is current and np.ndim(correction) == 0:
            return self._tiles[1]  # the last estimate's own evaluation of this very frame
        scale = np.asarray(correction, dtype=np.float64) * self.settings.calibration
        if scale.ndim == 2:  # one per region -> one per pixel
            h, w = current.image.shape[:2]
            scale = np.repeat(np.repeat(scale, t, axis=0), t, axis=1)[:h, :w, None]
        d = (previous.image - current.image) * scale.astype(np.float32)
        return self._evaluate(current.image, d.astype(np.float32), tiles=True)[1]

    def _evaluate(self, frame: np.ndarray, d: np.ndarray, *, tiles: bool):
        """(JOD, per-region JODs or None) of ``frame + d`` against ``frame``, the masker without
        ``d``'s energy."""
        noisy = np.maximum(frame + d, 0.0)
        prepared = metric_core.prepare_noisy(self.model, frame, noisy)
        result = self.model.score(prepared, noisy,
                                  tile_px=self.settings.tile_px if tiles else None)
        return float(result.jod), result.tile_jod

    # -- checkpoints ---------------------------------------------------------------------

    def state(self) -> dict:
        anchor = (np.nan, np.nan) if self.anchor is None else self.anchor
        values = [np.nan if self.e_prev is None else self.e_prev,
                  np.nan if self.spp_prev is None else self.spp_prev, *anchor]
        return {"jod_state": np.array(values, dtype=np.float64)}

    def restore(self, state: dict) -> None:
        if not state or "jod_state" not in state:
            return
        e_prev, spp_prev, e_a, j_a = (float(x) for x in state["jod_state"])
        self.e_prev = None if math.isnan(e_prev) else e_prev
        self.spp_prev = None if math.isnan(spp_prev) else int(spp_prev)
        self.anchor = None if math.isnan(e_a) else (e_a, j_a)

    def record(self) -> dict:
        """What the result's JSON says of the estimator: model evaluations and their time."""
        return {"model_evaluations": self.evaluations, "model_s": self.model_s,
                "alpha": ALPHA, "evaluate_within": EVALUATE_WITHIN, "rise_factor": RISE_FACTOR}


class Jod(Unit):
    """The registry entry of ``unit = "jod"``: a quality in JOD, higher is better."""

    name = "jod"
    description = ("the JOD a person would give the frame against the converged image "
                   "(ColorVideoVDP; 10 = no visible difference), estimated without a reference")
    label = "estimated quality (JOD, ColorVideoVDP)"
    symbol = "JOD"
    higher_is_better = True
    log_axis = False
    supports_regions = True

    def format(self, value: float, spec: str = ".2f") -> str:
        # JODs read to two decimals ("9.52 JOD"); a target given as "g" stays as given ("9.5").
        return super().format(value, spec if spec.endswith("g") else ".2f")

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
        pooled = (np.sum(w * q ** params.beta) / np.sum(w)) ** (1.0 / params.beta)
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
            raise ValueError(f"quality must be a JOD between 0 and {JOD_MAX:g}, not including "
                             f"{JOD_MAX:g} (no visible difference, which a render only "
                             f"approaches; draft 8, final 9.5), got {target}")

    def target_for(self, quality_jod: float) -> float:
        self.check_target(quality_jod)
        return float(quality_jod)

    def quality_for(self, target: float) -> float | None:
        return float(target)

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
            need = spp * margin * np.power(np.maximum(deficit, 0.0) / (JOD_MAX - target),
                                           1.0 / ALPHA)
        return float(need) if need.ndim == 0 else need

    def denoised_guard(self, estimate, previous, *, spp_before, spp_after):
        return estimate

    # -- the truth -----------------------------------------------------------------------

    def measure(self, image, reference, *, settings) -> float:
        """ColorVideoVDP's JOD (:class:`metric_core.JodModel`) of ``image`` against
        ``reference`` at the settings' display."""
        ref = np.asarray(reference, dtype=np.float32)
        ppd = metric_core.ViewingGeometry.resolve(width_px=ref.shape[1],
                                                  **settings.view_kwargs()).ppd
        model = metric_core.JodModel(ppd=ppd, luminance_scale=settings.luminance_scale)
        return float(model.judge(np.maximum(np.asarray(image, np.float32), 0),
                                 np.maximum(ref, 0)).jod)


register_unit(Jod())
