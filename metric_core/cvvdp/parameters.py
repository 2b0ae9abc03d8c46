"""The calibrated parameters of ColorVideoVDP's model ``cvvdp_mult_mutual`` (cvvdp 0.5.7).

The values are data, read from ``data/cvvdp_parameters.json`` (copied from the ``cvvdp`` 0.5.7
package, MIT licence; see ``data/README.md``). Only the parameters of the still-image path are
kept; the temporal ones (``sigma_tf``, ``beta_tf``, ``ch_trans_w``, ``beta_t``) are left out
because a single frame has no temporal channels.

A few constants of the model are not in that file but in ColorVideoVDP's code; they are named
here with where they act, so that every number the model uses has one place.

References
----------
[Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from importlib import resources

#: The model this package implements; any other file is refused rather than misread.
MODEL_NAME = "cvvdp_mult_mutual"
MASKING_MODEL = "mult-mutual"
CONTRAST = "weber_g1"
CSF_NAME = "weber_fixed_size"
DIFFERENCE_CLAMP = "soft"

# Constants of ColorVideoVDP 0.5.7's code (not in the JSON), each with the function it acts in.
#: Per-channel gain of the CSF-weighted contrast before masking (achromatic, red-green,
#: yellow-violet), model ``mult-mutual`` (cvvdp 0.5.7 ``apply_masking_model``).
CHANNEL_GAIN = (1.0, 1.45, 1.0)
#: Weber contrast is clamped at this value (a near-black background makes it unbounded; cvvdp
#: 0.5.7 ``weber_contrast_pyr.decompose``).
CONTRAST_MAX = 1000.0
#: Background luminance floor for the contrast and the CSF, cd/m^2 (DKL achromatic units; cvvdp
#: 0.5.7 ``weber_contrast_pyr.decompose``).
BACKGROUND_MIN_CD_M2 = 0.01
#: The epsilon of the differentiable power (x + eps)^p - eps^p used in masking and pooling
#: (cvvdp 0.5.7 ``safe_pow``).
POWER_EPSILON = 1e-5
#: Below this pooled Q the JOD regression is the chord from (0, 10) to the power law at this Q
#: (a finite slope at 0; cvvdp 0.5.7 code, ``met2jod``).
JOD_LINEAR_BELOW_Q = 0.1


@dataclass(frozen=True)
class Parameters:
    """The still-image parameters of one calibrated ColorVideoVDP model.

    Attributes
    ----------
    version : str
        The release the values come from (``"0.5.7"``).
    model_name : str
        ColorVideoVDP's internal model name (``"cvvdp_mult_mutual"``).
    mask_p : float
        Exponent of the band difference before masking (excitation).
    mask_c : float
        log10 gain of the mutual mask (content masking adjustment).
    mask_q : tuple of float
        Per-channel exponent of the mask (inhibition), achromatic, red-green, yellow-violet.
    pu_dilate_px : float
        Standard deviation of the phase-uncertainty blur of the mask, pixels of the band.
    xcm_weights_log2 : tuple of float
        4 x 4 cross-channel masking weights, log2, row-major (mask channel, masked channel).
    sensitivity_correction_db : float
        CSF gain in dB (negative: less sensitive than the CSF of the data).
    d_max_log10 : float
        log10 of the soft clamp of the masked difference.
    beta : float
        Exponent of the spatial (pixel) pooling.
    beta_sch : float
        Exponent of the pooling across spatial bands.
    beta_tch : float
        Exponent of the pooling across colour channels.
    ch_chrom_w : float
        Weight of the two chromatic channels in the pooling.
    baseband_weight : tuple of float
        Weight of the base band per channel (achromatic, red-green, yellow-violet).
    image_int : float
        Integration correction for a still image (a single frame), multiplies the pooled Q.
    jod_a, jod_exp : float
        The JOD regression ``JOD = 10 - jod_a Q^jod_exp``.
    """

    version: str
    model_name: str
    mask_p: float
    mask_c: float
    mask_q: tuple
    pu_dilate_px: float
    xcm_weights_log2: tuple
    sensitivity_correction_db: float
    d_max_log10: float
    beta: float
    beta_sch: float
    beta_tch: float
    ch_chrom_w: float
    baseband_weight: tuple
    image_int: float
    jod_a: float
    jod_exp: float

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def label(self) -> str:
        """``"cvvdp_mult_mutual (cvvdp 0.5.7)"``: what a record names."""
        return f"{self.model_name} (cvvdp {self.version})"


def _expect(data: dict, key: str, value: str, source: str) -> None:
    if data.get(key) != value:
        raise ValueError(
            f"{source}: {key} is {data.get(key)!r}, but this package implements "
            f"only {key} {value!r} (ColorVideoVDP model {MODEL_NAME})"
        )


def parameters_from_dict(data: dict, *, source: str = "parameters") -> Parameters:
    """:class:`Parameters` from the contents of a ``cvvdp_parameters.json``."""
    _expect(data, "masking_model", MASKING_MODEL, source)
    _expect(data, "contrast", CONTRAST, source)
    _expect(data, "csf", CSF_NAME, source)
    _expect(data, "dclamp_type", DIFFERENCE_CLAMP, source)
    _expect(data, "xchannel_masking", "on", source)
    return Parameters(
        version=str(data["version"]),
        model_name=str(data["internal_model_name"]),
        mask_p=float(data["mask_p"]),
        mask_c=float(data["mask_c"]),
        mask_q=tuple(float(v) for v in data["mask_q"][:3]),
        pu_dilate_px=float(data["pu_dilate"]),
        xcm_weights_log2=tuple(float(v) for v in data["xcm_weights"]),
        sensitivity_correction_db=float(data["sensitivity_correction"]),
        d_max_log10=float(data["d_max"]),
        beta=float(data["beta"]),
        beta_sch=float(data["beta_sch"]),
        beta_tch=float(data["beta_tch"]),
        ch_chrom_w=float(data["ch_chrom_w"]),
        baseband_weight=tuple(float(v) for v in data["baseband_weight"][:3]),
        image_int=float(data["image_int"]),
        jod_a=float(data["jod_a"]),
        jod_exp=float(data["jod_exp"]),
    )


def read_data(name: str) -> dict:
    """One JSON file of ``data/`` (package data: a wheel carries it)."""
    with resources.files(__package__).joinpath("data", name).open("r", encoding="utf-8") as f:
        return json.load(f)


@lru_cache(maxsize=1)
def default_parameters() -> Parameters:
    """The parameters shipped with this package: ``cvvdp_mult_mutual`` of cvvdp 0.5.7."""
    return parameters_from_dict(
        read_data("cvvdp_parameters.json"), source="metric_core/cvvdp/data/cvvdp_parameters.json"
    )
