"""The denoised stop: the whole-frame loop judges the *denoised* frame (``denoise = "oidn"``).

After each pass the loop has two independent halves of the same pixels: the frame before the
pass (``N_a`` spp) and the pass alone (``N_b``). :class:`DenoisedStop` hands them, with the
accumulated albedo and normal, to :class:`progressive.denoise.DenoisedJudge` when a stop is
plausible, which denoises their combination and estimates its visible error with Monte Carlo
SURE ([Firmino2022]; chosen by measurement, ``benchmarks/RESULTS.md``). The
stop's estimate is the lower of the raw and the denoised estimate, and the output is the frame
it belongs to: at high spp a denoiser can make an image worse (its bias stays while the noise
goes), and then the raw frame is returned and the result says so.

The denoised estimate is held to a stricter threshold than the raw one,
``threshold / settings.denoised_margin()`` (the calibration's denoised table: what OIDN leaves
weighs more with the judge than raw noise of the same size in the unit). To the loop, which
compares one number with ``threshold``, the denoised side reports it times the margin. The
margin only decides when to stop; the frame returned is still the one whose own estimate is
lower, and the result's estimate is that image's own, in the unit.

The raw estimate keeps its own chain (its decay guard floors it by the previous *raw*
estimate); the denoised estimate has one too, applied only between consecutive judged passes.
Both chains travel in the checkpoint, so a resumed render stops where an uninterrupted one does.

References
----------
[Firmino2022] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math

import numpy as np

from ..denoise import DenoisedJudge, get_denoiser
from ..errors import FeaturesUnavailable
from ..renderer import PassSums, Renderer
from ..settings import Settings
from ..units import get_unit


def make_judge(renderer: Renderer, settings: Settings, *, seed: int, clock) -> DenoisedJudge:
    """The judge of a ``denoise`` run, made (and the renderer's features switched on) before any
    pass, so a missing package or an unfit scene fails before rendering."""
    denoiser = get_denoiser(settings.denoise)
    enable = getattr(renderer, "enable_features", None)
    if enable is None:
        raise FeaturesUnavailable(
            f'denoise = "{settings.denoise}" needs albedo and normal feature buffers, which '
            f'{type(renderer).__name__} cannot render; set denoise = "none"'
        )
    enable()
    # The denoised frame is judged in the stop's own unit, against the denoised threshold: SURE
    # over the unit's energy form, or the unit's own judge where it has none.
    unit = get_unit(settings.unit)
    threshold = settings.threshold / settings.denoised_margin()
    energy = unit.energy(settings)
    if energy is None:
        return unit.denoised_judge(
            denoiser, settings, threshold=threshold, seed=seed, clock=clock
        )  # reads settings.denoise_min_spp itself
    return DenoisedJudge(
        denoiser,
        energy,
        threshold=threshold,
        seed=seed,
        clock=clock,
        stop_min_spp=settings.denoise_min_spp,
    )


_STATE_KEYS = ("raw", "denoised", "denoised_spp")


class DenoisedStop:
    """The denoised side of one run of the whole-frame loop."""

    def __init__(self, judge: DenoisedJudge, settings: Settings):
        self.judge = judge
        self.settings = settings
        self.unit = get_unit(settings.unit)
        self.raw: float | None = None  # the raw chain's last estimate
        self.denoised: float | None = None  # the last judged pass's denoised estimate
        self.denoised_spp: int | None = None
        self.frame: np.ndarray | None = None  # that pass's denoised frame
        self.tile_errors = None
        self.margin = settings.denoised_margin()

    # -- checkpoint state ----------------------------------------------------------------

    def state(self) -> dict:
        """What a checkpoint must carry for a resumed run to judge exactly as this one."""
        values = (self.raw, self.denoised, self.denoised_spp)
        return {"denoise_state": np.array([np.nan if v is None else float(v) for v in values])}

    def restore(self, extra: dict | None, passes) -> None:
        values = None if not extra or "denoise_state" not in extra else extra["denoise_state"]
        if values is None:
            self.raw = passes[-1].estimated_error if passes else None
            return
        v = dict(zip(_STATE_KEYS, (None if math.isnan(x) else float(x) for x in values)))
        self.raw, self.denoised = v["raw"], v["denoised"]
        self.denoised_spp = None if v["denoised_spp"] is None else int(v["denoised_spp"])

    # -- per pass ------------------------------------------------------------------------

    def after_pass(
        self,
        raw: float | None,
        *,
        previous_frame,
        pass_sums: PassSums,
        sums: PassSums,
        spp_before: int,
        spp: int,
        index: int,
        force: bool = False,
    ) -> float | None:
        """The stop's estimate after a pass: the lower of ``raw`` and the denoised estimate."""
        self.raw = raw
        if previous_frame is None or not (force or self.judge.plausible(raw, spp)):
            return raw
        features = sums.develop_features()
        albedo, normal = features if features is not None else (None, None)
        frame, est = self.judge.judge(
            previous_frame,
            pass_sums.develop(),
            spp_a=spp_before,
            spp_b=spp - spp_before,
            albedo=albedo,
            normal=normal,
            raw_estimate=raw,
            pass_index=index,
            tile_px=self.settings.tile_px,
        )
        e = est.error
        if self.settings.decay_guard and self.denoised_spp == spp_before:
            e = float(
                self.unit.denoised_guard(e, self.denoised, spp_before=spp_before, spp_after=spp)
            )
        self.denoised, self.denoised_spp, self.frame = e, spp, frame
        self.tile_errors = est.tile_errors
        if spp < self.judge.stop_min_spp:
            return raw
        # On the raw threshold's scale, for the loop's one comparison (module docstring).
        stop_e = e * self.margin
        return raw if raw is not None and self.unit.better(raw, stop_e) else stop_e

    def reserve_s(self) -> float:
        """Seconds to keep free before the time limit: one more judgement and the output."""
        recs = self.judge.records
        return 2 * recs[-1].seconds if recs else 0.0

    def finish(
        self,
        frame: np.ndarray | None,
        sums: PassSums | None,
        *,
        spp: int,
        previous_frame,
        pass_sums: PassSums | None,
        spp_before: int,
        index: int,
    ):
        """The output image, the stop's final estimate (None: keep the loop's) and the record.

        A last pass that was not judged (no stop was plausible, or the loop ended on a cap, the
        time limit or an interrupt) is judged now, so the result always carries the estimate of
        the image it returns.
        """
        if frame is None:
            return None, None, self.info("raw")
        if self.denoised_spp != spp and previous_frame is not None and pass_sums is not None:
            self.after_pass(
                self.raw,
                previous_frame=previous_frame,
                pass_sums=pass_sums,
                sums=sums,
                spp_before=spp_before,
                spp=spp,
                index=index,
                force=True,
            )
        if self.denoised_spp != spp:
            # Nothing to judge from (one pass, or resumed at the end): denoise, estimate unknown.
            features = sums.develop_features()
            albedo, normal = features if features is not None else (None, None)
            return self.judge.denoise(frame, albedo, normal), None, self.info("denoised")
        # The margin decides when to stop, not which frame to return: at a stop the raw
        # estimate made, the denoised frame is still the better one where its own estimate is
        # lower (on issue 11's held-out scenes the judge preferred it every time; holding it to
        # the margin here returned the raw frame on all of them).
        if self.raw is not None and self.unit.better(self.raw, self.denoised):
            return frame, self.raw, self.info("raw")
        return self.frame, self.denoised, self.info("denoised")

    def info(self, output: str) -> dict:
        """The JSON record of the denoiser: name, version, settings, time, per-pass estimates."""
        den, judge = self.judge.denoiser, self.judge
        return {
            "denoiser": den.name,
            "version": den.version,
            "settings": den.settings(),
            "estimator": {
                "method": "sure",
                "probes": judge.probes,
                "epsilon": judge.epsilon,
                "floor": "half_buffer" if judge.floor else None,
            },
            "threshold": judge.threshold,
            "margin": self.margin,
            "output": output,
            "seconds": judge.seconds,
            "calls": judge.calls,
            "passes": [r._asdict() for r in judge.records if r.calls],
        }
