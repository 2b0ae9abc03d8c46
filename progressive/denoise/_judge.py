"""The denoised stop's judgement of one pass: is a stop plausible, and if so, how far is the
denoised frame from converged?

The loop hands over the two independent halves a pass leaves (the frame before it, ``spp_a``
samples, and the pass alone, ``spp_b``), the accumulated feature buffers and the raw frame's own
estimate. :class:`DenoisedJudge` denoises only when a stop is plausible (the raw estimate within
:data:`PLAUSIBLE_GAIN` of the threshold: the denoiser cannot gain more than that, see
``benchmarks/RESULTS.md``), then estimates the denoised frame's error with Monte Carlo SURE
(:func:`progressive.denoise.sure_error`, chosen by measurement in
``benchmarks/denoise_estimators.py``). The output frame is denoised once more at the end, at
the output quality.

References
----------
[Firmino2022] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import numpy as np

from ..units import EnergyUnit
from ._denoiser import Denoiser
from ._estimators import DenoisedError, half_buffer_error, sure_error

#: Denoise only when the raw estimate is within this factor of the threshold: OIDN lowered the
#: true error by at most 9.1x on the suite (indirect_fluorescent; 1.8-2.5x on the others;
#: benchmarks/RESULTS.md). A gain measured by the run itself is no tighter bound: at low spp
#: SURE over-reads (1.5x on the Cornell box at 4 spp), so it would shut the gate too early.
PLAUSIBLE_GAIN = 10.0
#: The denoised estimate may stop a render from this many samples per pixel on (the default of
#: the ``denoise_min_spp`` setting, :attr:`DenoisedJudge.stop_min_spp`). Below it SURE
#: scatters too much to stop on: its 10th percentile of estimate/true was 0.34-0.47 at 4-16 spp
#: on the suite, 0.61 at 64 and 0.75 at 128 (benchmarks/RESULTS.md); a stop on the lowest of a
#: few noisy estimates lands well above the target. Earlier stops are the raw estimate's.
STOP_MIN_SPP = 32
#: SURE's probes and their scale (fraction of the noise); chosen in the benchmark.
SURE_PROBES = 2
SURE_EPSILON = 0.5
#: Floor SURE by the denoised half-buffers' variance (two more denoiser calls per judged pass).
HALF_BUFFER_FLOOR = True


class DenoiseRecord(NamedTuple):
    """One pass's denoised judgement: spp, the estimate, the raw one, calls and seconds."""

    spp_total: int
    estimated_error: float
    raw_error: float | None
    calls: int
    seconds: float


class DenoisedJudge:
    """Judges the denoised frame of each pass where a stop is plausible.

    Parameters
    ----------
    denoiser : Denoiser
        The one whose output is returned (estimates use it too: SURE needs the very function
        whose error it estimates).
    unit : EnergyUnit
        The stop's unit.
    threshold : float
        The denoised frame's threshold in that unit: the stop's, divided by the calibration's
        denoised margin (``Settings.denoised_margin``).
    seed : int
        Seed of SURE's random probes (each pass derives its own).
    floor : bool
        Floor SURE by the denoised half-buffers' variance (:data:`HALF_BUFFER_FLOOR`).
    clock : callable
        Seconds, for the time spent denoising (the loop's own clock, so that it counts against
        the time limit in the same currency).
    stop_min_spp : int
        Samples per pixel from which the denoised estimate may stop a render (the
        ``denoise_min_spp`` setting; :data:`STOP_MIN_SPP`).
    """

    def __init__(
        self,
        denoiser: Denoiser,
        unit: EnergyUnit,
        *,
        threshold: float,
        seed: int = 0,
        probes: int = SURE_PROBES,
        epsilon: float = SURE_EPSILON,
        floor: bool = HALF_BUFFER_FLOOR,
        clock=time.perf_counter,
        stop_min_spp: int = STOP_MIN_SPP,
    ):
        self.clock = clock
        self.stop_min_spp = int(stop_min_spp)
        self.denoiser = denoiser
        self.unit = unit
        self.threshold = float(threshold)
        self.seed = int(seed)
        self.probes = probes
        self.epsilon = epsilon
        self.floor = bool(floor)
        self.records: list[DenoiseRecord] = []
        self.seconds = 0.0
        self.calls = 0

    def plausible(self, raw_estimate: float | None, spp: int) -> bool:
        """Whether denoising a pass that leaves ``spp`` could lead to a stop."""
        return (
            spp >= self.stop_min_spp
            and raw_estimate is not None
            and raw_estimate <= PLAUSIBLE_GAIN * self.threshold
        )

    def denoise(self, image, albedo=None, normal=None) -> np.ndarray:
        t0 = self.clock()
        out = self.denoiser.denoise(image, albedo=albedo, normal=normal)
        self.seconds += self.clock() - t0
        self.calls += 1
        return out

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
        """The denoised frame and its estimate (a :class:`DenoisedError`)."""
        t0 = self.clock()
        y = ((spp_a * half_a.astype(np.float64) + spp_b * half_b) / (spp_a + spp_b)).astype(
            np.float32
        )
        denoised = self.denoiser.denoise(y, albedo=albedo, normal=normal)
        est: DenoisedError = sure_error(
            self.denoiser,
            half_a,
            half_b,
            unit=self.unit,
            denoised=denoised,
            albedo=albedo,
            normal=normal,
            spp_a=spp_a,
            spp_b=spp_b,
            probes=self.probes,
            epsilon=self.epsilon,
            seed=[self.seed & 0xFFFFFFFF, int(pass_index)],
            tile_px=tile_px,
        )
        if self.floor:
            # SURE subtracts the raw noise energy from what the denoiser removed; where the raw
            # noise is many times the denoised error the difference drowns in their scatter
            # and reads 0 (indirect_fluorescent at 64-256 spp in the visibility unit: raw
            # 18-37, denoised 4.6-6.1, SURE 0.0-0.9; benchmarks/RESULTS.md). The noise the
            # denoiser lets through, from the denoised halves, is a lower bound of the error
            # that does not cancel: the estimate is floored by it.
            half = half_buffer_error(
                self.denoiser,
                half_a,
                half_b,
                unit=self.unit,
                denoised=denoised,
                albedo=albedo,
                normal=normal,
                spp_a=spp_a,
                spp_b=spp_b,
                with_bias=False,
            )
            est = dataclasses.replace(
                est,
                error=max(est.error, half.variance),
                variance=half.variance,
                denoise_calls=est.denoise_calls + half.denoise_calls,
                denoise_s=est.denoise_s + half.denoise_s,
            )
        seconds = self.clock() - t0
        self.seconds += seconds
        self.calls += est.denoise_calls + 1
        self.records.append(
            DenoiseRecord(
                int(spp_a + spp_b), est.error, raw_estimate, est.denoise_calls + 1, seconds
            )
        )
        return denoised, est
