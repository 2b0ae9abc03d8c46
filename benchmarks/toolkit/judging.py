"""The independent judge of issue 11: ColorVideoVDP under one fixed protocol, with FLIP beside it.

The benchmarks' judge, set up in this one place (``tk.judge(ppd=...)``); the command
``python -m benchmarks.judge TEST.exr REFERENCE.exr`` judges two files with it.

The stop rule is judged by a metric it does not contain. ColorVideoVDP (Mantiuk et al. 2024) is
calibrated on human quality and detection data; its unit is the JOD (just-objectionable
difference): 10 is "no visible difference", each unit below is one JOD of quality lost. The
controller never runs it; the benchmarks do.

Protocol (issue 11, part 1), the same for every run so that results compare across runs:

* display photometry ``vvdp_display_photo_eotf(Y_peak=1000, contrast=1e5,
  source_colorspace="BT.709-linear", E_ambient=10, exposure=luminance_scale)``: a 1000 cd/m^2
  HDR display with a 0.01 cd/m^2 black level in a dim (10 lux) room, showing the render's linear
  Rec. 709 values times ``luminance_scale`` cd/m^2 (the render's own unit, as the stop reads it);
  ``display_name="standard_hdr_linear"`` is named too (pycvvdp ignores the name when a
  photometry object is given; it is recorded so that a reader knows the family);
* display geometry ``vvdp_display_geometry((W, H), ppd=ppd)``: the run's pixels per degree;
* linear HDR input, H x W x 3 float32, negative values (filter undershoot) clamped to 0, the test
  image first and the reference second.

ColorVideoVDP ships its parameters, CSF tables and display models inside the package
(``pycvvdp/vvdp_data``, ``pycvvdp/csf_cache``), and this module touches only those: no network
at run time. ``import pycvvdp`` also imports ``huggingface_hub`` (for the machine-learned
variants, unused here); ``HF_HUB_OFFLINE=1`` is set before that import so that nothing there can
try to download either. ``tests/test_judge.py`` runs the judge with sockets disabled.

The judge is an optional extra (``pip install -e ".[judge]"``, which pulls PyTorch, ~3 GB), not
in CI's install: :func:`require` raises :class:`JudgeMissing` with the fix, and every benchmark's
command line (:class:`benchmarks.toolkit.Cli`) prints that one line and exits with 2.

FLIP (Andersson et al. 2020, HDR mode, at the same pixels per degree) is reported beside the JOD:
a second, differently built opinion.

References
----------
[Mantiuk2024], [Andersson2020], [Andersson2021] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import logging
import os
from dataclasses import asdict, dataclass, field
from functools import cache, lru_cache

import numpy as np

#: The extra that installs the judge, and the package it imports.
EXTRA = "judge"
PACKAGE = "cvvdp"

#: The protocol's display (issue 11, part 1).
DISPLAY_NAME = "standard_hdr_linear"
Y_PEAK_CD_M2 = 1000.0
DISPLAY_CONTRAST = 1e5
SOURCE_COLORSPACE = "BT.709-linear"
E_AMBIENT_LUX = 10.0
#: pycvvdp's default screen reflectivity (``k_refl``), stated so that the record is complete.
K_REFL = 0.005
#: PyTorch CPU threads of the judge (``BENCHMARKS_JUDGE_THREADS`` overrides). One: on this
#: shared 2-core machine under load, torch's default (one per core) judged a 128 x 90 pair in
#: 3.3-6.6 s against 0.4-0.5 s with one thread, 256 x 256 in 6.1 s against 0.9 s, with
#: bit-identical JODs (measured 2026-12-19, load 6-10; noted by engineer jodstop).
THREADS = int(os.environ.get("BENCHMARKS_JUDGE_THREADS", "1"))


class JudgeMissing(RuntimeError):
    """ColorVideoVDP is not installed (the ``[judge]`` extra)."""


@dataclass(frozen=True)
class JudgeProtocol:
    """Everything that decides a judgement besides the two images.

    Attributes
    ----------
    ppd : float
        Pixels per degree of the display (``vvdp_display_geometry(..., ppd=ppd)``).
    luminance_scale : float
        cd/m^2 per render unit: the photo EOTF's ``exposure``.
    y_peak_cd_m2, contrast, e_ambient_lux, k_refl, source_colorspace, display_name
        The display photometry (see the module docstring).
    cvvdp_version : str
        The installed ColorVideoVDP (``cvvdp``) release.
    torch_threads : int
        PyTorch CPU threads the judge ran with (:data:`THREADS`; the JOD does not depend on it,
        measured; recorded as the lead asked, so that a timing can be read).
    """

    ppd: float
    luminance_scale: float
    y_peak_cd_m2: float = Y_PEAK_CD_M2
    contrast: float = DISPLAY_CONTRAST
    e_ambient_lux: float = E_AMBIENT_LUX
    k_refl: float = K_REFL
    source_colorspace: str = SOURCE_COLORSPACE
    display_name: str = DISPLAY_NAME
    cvvdp_version: str = ""
    torch_threads: int = THREADS

    def __post_init__(self):
        for key in ("ppd", "luminance_scale"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a positive number, got {value!r}")

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Judgement:
    """One judged pair: ColorVideoVDP's JOD and FLIP's mean, with the protocol that made them.

    Attributes
    ----------
    jod : float
        ColorVideoVDP quality in JOD (10 = no visible difference to the reference).
    flip_mean : float or None
        Mean HDR-FLIP error (0 = identical); None where FLIP was not asked for.
    width_px, height_px : int
        Size of the judged images.
    protocol : JudgeProtocol
    """

    jod: float
    flip_mean: float | None
    width_px: int
    height_px: int
    protocol: JudgeProtocol = field(repr=False)

    def as_dict(self) -> dict:
        return {
            "jod": self.jod,
            "flip_mean": self.flip_mean,
            "width_px": self.width_px,
            "height_px": self.height_px,
            "protocol": self.protocol.as_dict(),
        }


def _drop_scale_warning(record: logging.LogRecord) -> bool:
    # pycvvdp warns when the *input's* mean is below 1, "not in absolute photometric units";
    # here the input is in render units and the protocol's exposure makes it absolute.
    return "may not be scaled in absolute photometric units" not in record.getMessage()


def require():
    """The ``pycvvdp`` module, imported offline; :class:`JudgeMissing` (with the fix) if absent."""
    # Before the first import: pycvvdp imports huggingface_hub, which must never go online here.
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    try:
        import pycvvdp
    except ImportError:
        raise JudgeMissing(
            f'the judge needs ColorVideoVDP, which is not installed: pip install -e ".[{EXTRA}]" '
            f"(or pip install {PACKAGE}; it pulls PyTorch, ~3 GB)"
        ) from None
    root = logging.getLogger()
    if _drop_scale_warning not in root.filters:
        root.addFilter(_drop_scale_warning)
    return pycvvdp


def available() -> bool:
    """Whether the judge can run (ColorVideoVDP installed)."""
    try:
        require()
    except JudgeMissing:
        return False
    return True


def installed_version(package: str) -> str:
    """The installed release of ``package``; "" where it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return ""


@lru_cache(maxsize=1)
def cvvdp_version() -> str:
    return installed_version(PACKAGE)


def _as_rgb(image, name: str) -> np.ndarray:
    array = np.asarray(image, dtype=np.float32)
    if array.ndim == 2:
        array = np.repeat(array[..., None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ValueError(
            f"{name} must be H x W x 3 linear RGB (or H x W luminance), got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has NaN/Inf values: fix the render before judging it")
    # Filters with negative lobes undershoot below 0; a display shows black there.
    return np.ascontiguousarray(np.maximum(array[..., :3], 0.0))


def flip_mean(reference: np.ndarray, test: np.ndarray, ppd: float) -> float:
    """Mean HDR-FLIP error of ``test`` against ``reference`` at ``ppd`` pixels per degree."""
    import flip_evaluator

    _, mean, _ = flip_evaluator.evaluate(
        np.maximum(reference, 0),
        np.maximum(test, 0),
        "HDR",
        applyMagma=False,
        parameters={"ppd": float(ppd)},
    )
    return float(mean)


class Judge:
    """ColorVideoVDP (and FLIP) at one display: ``Judge(ppd=60, luminance_scale=100)``.

    Keeps one metric object per image size (pycvvdp builds its pyramid per size), on the CPU
    unless ``device`` says otherwise, with :data:`THREADS` PyTorch threads (``threads``; the
    setting is PyTorch's, for the whole process).
    """

    def __init__(
        self,
        *,
        ppd: float,
        luminance_scale: float,
        with_flip: bool = True,
        device: str = "cpu",
        threads: int | None = THREADS,
    ):
        self._pycvvdp = require()
        import torch  # pycvvdp has imported it already

        if threads:
            torch.set_num_threads(int(threads))
        self.protocol = JudgeProtocol(
            ppd=float(ppd),
            luminance_scale=float(luminance_scale),
            cvvdp_version=cvvdp_version(),
            torch_threads=torch.get_num_threads(),
        )
        self.with_flip = with_flip
        self.device = device
        self._metrics = {}

    def _metric(self, width: int, height: int):
        key = (width, height)
        if key not in self._metrics:
            import torch

            p, vv = self.protocol, self._pycvvdp
            photometry = vv.vvdp_display_photo_eotf(
                p.y_peak_cd_m2,
                contrast=p.contrast,
                source_colorspace=p.source_colorspace,
                E_ambient=p.e_ambient_lux,
                k_refl=p.k_refl,
                exposure=p.luminance_scale,
            )
            geometry = vv.vvdp_display_geometry((width, height), ppd=p.ppd)
            self._metrics[key] = vv.cvvdp(
                display_name=p.display_name,
                display_photometry=photometry,
                display_geometry=geometry,
                quiet=True,
                device=torch.device(self.device),
            )
        return self._metrics[key]

    def jod(self, test, reference) -> float:
        """ColorVideoVDP's JOD of ``test`` against ``reference`` (the reference second)."""
        test = _as_rgb(test, "test")
        reference = _as_rgb(reference, "reference")
        if test.shape != reference.shape:
            raise ValueError(f"test {test.shape} and reference {reference.shape} differ in shape")
        import torch

        with torch.no_grad():
            q, _ = self._metric(test.shape[1], test.shape[0]).predict(
                test, reference, dim_order="HWC"
            )
        return float(q)

    def judge(self, test, reference) -> Judgement:
        """The JOD and (with ``with_flip``) FLIP's mean, with the protocol."""
        q = self.jod(test, reference)
        flip = (
            flip_mean(_as_rgb(reference, "reference"), _as_rgb(test, "test"), self.protocol.ppd)
            if self.with_flip
            else None
        )
        h, w = np.shape(test)[:2]
        return Judgement(
            jod=q, flip_mean=flip, width_px=int(w), height_px=int(h), protocol=self.protocol
        )


def judge_pair(
    test, reference, *, ppd: float, luminance_scale: float, with_flip: bool = True
) -> Judgement:
    """Judge one pair (builds a :class:`Judge`; reuse one for many pairs of a size)."""
    return Judge(ppd=ppd, luminance_scale=luminance_scale, with_flip=with_flip).judge(
        test, reference
    )


#: cd/m^2 per render unit at which the benchmarks judge unless they say otherwise (the presets'
#: display, issue 11).
LUMINANCE_SCALE = 100.0


def judge(*, ppd: float, luminance_scale: float = LUMINANCE_SCALE, flip: bool = False) -> Judge:
    """The protocol's judge at one display, one per (ppd, luminance, flip) per process.

    :class:`JudgeMissing` (with the fix) when ColorVideoVDP is not installed.
    """
    require()  # every call: a judge made before is no proof that the judge is still there
    return _judge_at(float(ppd), float(luminance_scale), bool(flip))


@cache
def _judge_at(ppd: float, luminance_scale: float, flip: bool) -> Judge:
    return Judge(ppd=ppd, luminance_scale=luminance_scale, with_flip=flip)
