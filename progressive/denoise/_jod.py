"""The denoised stop in JOD: the JOD of the denoised frame, estimated without a reference.

The ``jod`` unit has no energy form (a JOD does not add like a variance), so the denoised frame
``Y = f(y)`` is judged as the raw frame is (:mod:`progressive.units.jod`): ColorVideoVDP's JOD
of ``Y + r`` against ``Y``, the masker without ``r``'s energy (:func:`metric_core.prepare_noisy`),
where ``r`` stands for the denoised frame's own remaining error:

* its *shape* is the difference of the two halves denoised apart, ``f(a) - f(b)``, scaled to
  ``y``'s samples by ``sqrt(N_a N_b) / N`` (the blotches and lost texture the denoiser leaves, not
  white noise: the judge weighs those differently from raw noise of the same energy);
* its *size* is the denoised frame's visible error in the visibility unit as Monte Carlo SURE
  estimates it (:func:`progressive.denoise.sure_error`, bias included [Ramani2008],
  [Firmino2022]), floored by the denoised halves' own (as the visibility unit's denoised judge
  is): ``r`` is scaled until its visible energy is that.

Chosen by measurement (``benchmarks/jod_estimator.py denoised``; ``benchmarks/RESULTS.md``, "The
stop reads JOD"): on the suite and the held-out scenes this reads the judge's JOD of denoised
frames within +0.01 (median; p10-p90 -0.11 to +0.15) at 9.25-9.8 JOD, where the denoised halves
alone read +0.10 (they miss the bias) and the raw noise scaled to SURE -0.04 (p10 -0.44).

References
----------
[Ramani2008], [Firmino2022], [Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

import metric_core

from ..units import register_denoised_judge
from ..units.jod import jod_model
from ..units.visibility import VisibilityEnergy, visibility_kwargs
from ._estimators import sure_error
from ._judge import DenoisedJudge, DenoiseRecord

#: Denoise only when the raw JOD estimate is within this many JOD of the target: OIDN raised the
#: judge's JOD by at most 4.6 on the suite and the held-out scenes (downlights at 8 spp, 30 ppd;
#: ``benchmarks/jod_estimator.py denoised``).
PLAUSIBLE_GAIN_JOD = 5.0


class JodDenoisedEstimate(NamedTuple):
    """One pass's denoised estimate: the JOD, and what it was made of (visibility unit)."""

    error: float  # the denoised frame's estimated JOD (named as the loop reads it)
    tile_errors: np.ndarray | None
    sure_visibility: float
    halves_visibility: float
    denoise_calls: int


class JodDenoisedJudge(DenoisedJudge):
    """:class:`DenoisedJudge` with the denoised frame's estimate in JOD (module docstring).

    ``threshold`` is the JOD target; the settings give the display and luminance scale.
    """

    def __init__(
        self, denoiser, settings, *, threshold: float, seed: int = 0, clock=time.perf_counter
    ):
        energy = VisibilityEnergy(**visibility_kwargs(settings))
        super().__init__(
            denoiser,
            energy,
            threshold=threshold,
            seed=seed,
            clock=clock,
            stop_min_spp=settings.denoise_min_spp,
        )
        self.settings = settings
        self._model = None

    def plausible(self, raw_estimate: float | None, spp: int) -> bool:
        return (
            spp >= self.stop_min_spp
            and raw_estimate is not None
            and raw_estimate >= self.threshold - PLAUSIBLE_GAIN_JOD
        )

    def model(self, width_px: int) -> metric_core.JodModel:
        if self._model is None:
            self._model = jod_model(self.settings, width_px)
        return self._model

    def judge(
        self,
        half_a,
        half_b,
        *,
        spp_a: int,
        spp_b: int,
        albedo=None,
        normal=None,
        raw_estimate: float | None = None,
        pass_index: int = 0,
        tile_px: int | None = None,
    ):
        t0 = self.clock()
        a = np.asarray(half_a, np.float32)
        b = np.asarray(half_b, np.float32)
        n = spp_a + spp_b
        y = ((spp_a * a.astype(np.float64) + spp_b * b) / n).astype(np.float32)
        denoised = self.denoiser.denoise(y, albedo=albedo, normal=normal)
        unit = self.unit.anchored(self.unit.prepare(denoised))
        sure = sure_error(
            self.denoiser,
            a,
            b,
            unit=unit,
            denoised=denoised,
            albedo=albedo,
            normal=normal,
            spp_a=spp_a,
            spp_b=spp_b,
            probes=self.probes,
            epsilon=self.epsilon,
            seed=[self.seed & 0xFFFFFFFF, int(pass_index)],
        )
        da = self.denoiser.denoise(a, albedo=albedo, normal=normal)
        db = self.denoiser.denoise(b, albedo=albedo, normal=normal)
        r = ((da - db) * np.float32(math.sqrt(spp_a * spp_b) / n)).astype(np.float32)
        p_y = unit.prepare(denoised)
        v = unit.difference(unit.prepare(np.maximum(denoised + r, 0)), p_y)
        halves = unit.error(float(np.vdot(v, v).real), p_y)
        size = max(sure.error, halves)
        if halves > 0:
            r *= np.float32(size / halves)
        model = self.model(denoised.shape[1])
        noisy = model.contrast(np.maximum(denoised + r, 0).astype(np.float32))
        clean = np.maximum(denoised, 0).astype(np.float32)
        result = model.score(metric_core.prepare_noisy(model, clean, noisy), noisy, tile_px=tile_px)
        calls = sure.denoise_calls + 3
        est = JodDenoisedEstimate(
            float(result.jod), result.tile_jod, float(sure.error), float(halves), calls
        )
        seconds = self.clock() - t0
        self.seconds += seconds
        self.calls += calls
        self.records.append(DenoiseRecord(int(n), est.error, raw_estimate, calls, seconds))
        return denoised, est


def jod_denoised_judge(denoiser, settings, *, threshold: float, seed: int, clock):
    """The ``jod`` unit's denoised judge (:meth:`progressive.units.Unit.denoised_judge`)."""
    return JodDenoisedJudge(denoiser, settings, threshold=threshold, seed=seed, clock=clock)


register_denoised_judge("jod", jod_denoised_judge)
