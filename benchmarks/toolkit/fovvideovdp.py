"""The second judge: FovVideoVDP (``pyfvvdp``) at the display of the first (issue 20, part 5).

ColorVideoVDP (:mod:`benchmarks.toolkit.judging`) is the judge of every goal; FovVideoVDP
[Mantiuk2021] is an older, achromatic model of the same group, built on other CSF and masking
data. A stop tuned to one model's quirks shows as a gap between the two judges' tables. The brief
of the team measured it reading render noise a median 0.18 JOD more leniently than ColorVideoVDP:
a side view, never a goal.

The display is the first judge's, in pyfvvdp's terms:

* photometry ``fvvdp_display_photo_eotf(Y_peak=1000, contrast=1e5, EOTF="linear",
  E_ambient=10, k_refl=0.005)``: the input is absolute (the render's linear Rec. 709 values
  times ``luminance_scale`` cd/m^2); pyfvvdp clips each channel to [0.005, Y_peak] and adds the
  black level, then takes luminance with the sRGB (= Rec. 709) primaries;
* geometry ``fvvdp_display_geometry((W, H), distance_m=1, fov_horizontal=...)``, with the field of
  view chosen so that the centre of the screen has exactly ``ppd`` pixels per degree (pyfvvdp has
  no ppd argument): ``fov = 2 atan(W tan(1 / (2 ppd) deg))``; non-foveated (the whole image is
  looked at, as ColorVideoVDP does).

Like the first judge: offline (``HF_HUB_OFFLINE``), CPU, one PyTorch thread
(:data:`benchmarks.toolkit.judging.THREADS`), negative values clamped to 0, test first.
:class:`FovJudgeMissing` names the fix when pyfvvdp is not installed.

References
----------
[Mantiuk2021] (an entry in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from functools import cache, lru_cache

import numpy as np

from .judging import (
    LUMINANCE_SCALE,
    THREADS,
    JudgeMissing,
    JudgeProtocol,
    _as_rgb,
    installed_version,
)
from .judging import require as require_cvvdp

PACKAGE = "pyfvvdp"


class FovJudgeMissing(JudgeMissing):
    """FovVideoVDP (``pyfvvdp``) is not installed."""


def require():
    """The ``pyfvvdp`` module, imported offline; :class:`FovJudgeMissing` (with the fix) if absent."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    # Both packages put their own folder on sys.path and import a top-level ``interp``; the first
    # import wins. ColorVideoVDP's has every function either needs (pyfvvdp's lacks
    # ``interp1dim2``), so it is imported first where it is installed; pyfvvdp's JODs are the
    # same either way (tests/test_jod_bench.py).
    try:
        require_cvvdp()
    except JudgeMissing:
        pass
    try:
        import pyfvvdp
    except ImportError:
        raise FovJudgeMissing(
            f"the second judge needs FovVideoVDP, which is not installed: pip "
            f"install {PACKAGE} (after torch, as for the judge)"
        ) from None
    return pyfvvdp


def available() -> bool:
    """Whether the second judge can run (pyfvvdp installed)."""
    try:
        require()
    except FovJudgeMissing:
        return False
    return True


@lru_cache(maxsize=1)
def fvvdp_version() -> str:
    return installed_version(PACKAGE)


def fov_for_ppd(width_px: int, ppd: float) -> float:
    """Horizontal field of view (degrees) at which a ``width_px`` wide screen has ``ppd`` pixels
    per degree at its centre (pyfvvdp's ``ppd_centre``)."""
    return 2 * math.degrees(math.atan(width_px * math.tan(math.radians(0.5 / ppd))))


@dataclass(frozen=True)
class FovJudgeProtocol:
    """The second judge's set-up, recorded with its results: the first judge's display
    (``display``, one declaration of it, with the PyTorch thread count) and what pyfvvdp adds."""

    display: JudgeProtocol
    eotf: str = "linear"
    color_space: str = "sRGB"
    foveated: bool = False
    fvvdp_version: str = ""

    @property
    def ppd(self) -> float:
        return self.display.ppd

    def as_dict(self) -> dict:
        return {**asdict(self), "display": self.display.as_dict()}


class FovJudge:
    """FovVideoVDP at one display: ``FovJudge(ppd=60, luminance_scale=100).jod(test, ref)``."""

    def __init__(
        self, *, ppd: float, luminance_scale: float = LUMINANCE_SCALE, threads: int | None = THREADS
    ):
        self._pyfvvdp = require()
        import torch

        if threads:
            torch.set_num_threads(int(threads))
        # JudgeProtocol checks the numbers (ValueError).
        display = JudgeProtocol(ppd=float(ppd), luminance_scale=float(luminance_scale))
        self.protocol = FovJudgeProtocol(display=display, fvvdp_version=fvvdp_version())
        self._metrics = {}

    def _metric(self, width: int, height: int):
        if (width, height) not in self._metrics:
            import torch

            p, d, fv = self.protocol, self.protocol.display, self._pyfvvdp
            photometry = fv.fvvdp_display_photo_eotf(
                d.y_peak_cd_m2,
                contrast=d.contrast,
                EOTF=p.eotf,
                E_ambient=d.e_ambient_lux,
                k_refl=d.k_refl,
            )
            geometry = fv.fvvdp_display_geometry(
                (width, height), distance_m=1.0, fov_horizontal=fov_for_ppd(width, d.ppd)
            )
            self._metrics[(width, height)] = fv.fvvdp(
                display_photometry=photometry,
                display_geometry=geometry,
                color_space=p.color_space,
                foveated=p.foveated,
                quiet=True,
                device=torch.device("cpu"),
            )
        return self._metrics[(width, height)]

    def jod(self, test, reference) -> float:
        """FovVideoVDP's JOD of ``test`` against ``reference`` (linear render units)."""
        scale = np.float32(self.protocol.display.luminance_scale)
        test = _as_rgb(test, "test") * scale
        reference = _as_rgb(reference, "reference") * scale
        if test.shape != reference.shape:
            raise ValueError(f"test {test.shape} and reference {reference.shape} differ in shape")
        import torch

        with torch.no_grad():
            q, _ = self._metric(test.shape[1], test.shape[0]).predict(
                torch.from_numpy(test), torch.from_numpy(reference), dim_order="HWC"
            )
        return float(q)


def fov_judge(*, ppd: float, luminance_scale: float = LUMINANCE_SCALE) -> FovJudge:
    """The second judge at one display, one per (ppd, luminance) per process."""
    require()
    return _fov_judge_at(float(ppd), float(luminance_scale))


@cache
def _fov_judge_at(ppd: float, luminance_scale: float) -> FovJudge:
    return FovJudge(ppd=ppd, luminance_scale=luminance_scale)
