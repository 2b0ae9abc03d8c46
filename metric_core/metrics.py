"""The paper's metrics, by name: the registry :data:`MODELS` and the functions that use it.

Every metric is split in two so that the progressive controller never transforms a frame twice:

* ``prepare(image)`` computes the per-image features once (a :class:`Prepared`);
* ``compare(a, b)`` computes the distance between two prepared images.

The metrics are those of [Rushmeier1995], one module per model: the Table 1 stages
(:mod:`metric_core.table1`), Model 1 (:mod:`~metric_core.model1`, after [MannosSakrison1974]),
Model 2 (:mod:`~metric_core.model2`, after [Gervais1984]) and Model 3 (:mod:`~metric_core.model3`,
after [Daly1993]); what they share, the normalised DFT included, is in
:mod:`metric_core._features`, and the frame's edges in :mod:`metric_core.boundary`.

References
----------
[Rushmeier1995], [MannosSakrison1974], [Gervais1984], [Daly1993] (entries in
:mod:`metric_core.references`)
"""

from __future__ import annotations

import numpy as np

from ._features import FFT_WORKERS, Metric, Prepared, check_compatible, check_prepared, pixel_mse
from ._validation import as_float_image, check_same_shape, lookup
from .boundary import BOUNDARIES, TUKEY_ALPHA, Boundary, get_boundary, mirror_extend, tukey_window
from .geometry import ViewingGeometry
from .luminance import luminance
from .model1 import MODEL1
from .model2 import MODEL2
from .model3 import (
    DALY_NONLINEARITY_C,
    DALY_NONLINEARITY_EXPONENT,
    MODEL3,
    daly_amplitude_nonlinearity,
)
from .table1 import CUBE_ROOT, FFT, MSE, NORM

__all__ = [
    "BOUNDARIES",
    "DALY_NONLINEARITY_C",
    "DALY_NONLINEARITY_EXPONENT",
    "FFT_WORKERS",
    "MODELS",
    "TUKEY_ALPHA",
    "Boundary",
    "Metric",
    "Prepared",
    "as_float_image",
    "check_same_shape",
    "compare",
    "daly_amplitude_nonlinearity",
    "difference_energy",
    "distance",
    "get_boundary",
    "get_model",
    "mirror_extend",
    "prepare",
    "relative_error",
    "tukey_window",
]

#: The registered metrics, in the order of the paper: Table 1's stages, then Models 1-3.
MODELS: dict[str, Metric] = {m.name: m for m in (MSE, NORM, CUBE_ROOT, FFT, MODEL1, MODEL2, MODEL3)}


def get_model(name: str) -> Metric:
    """The registered metric of that name (case-insensitive); the error lists valid names."""
    return lookup(name, MODELS, "model")


# --- the public functions ----------------------------------------------------------------------


def prepare(
    image,
    *,
    model: str = "model3",
    fov_deg=None,
    ppd=None,
    luminance_scale: float = 1.0,
    csf: str | None = None,
    adaptation_cd_m2: float = 50.0,
    boundary: str = "periodic",
    name: str = "image",
) -> Prepared:
    """Check an image and compute its features under ``model``, once.

    Parameters
    ----------
    image : array_like
        H x W luminance (image units) or H x W x 3 linear RGB (Rec. 709 primaries).
    model : str
        A name in :data:`MODELS`.
    fov_deg, ppd : float
        Exactly one: horizontal field of view of the displayed image in degrees (life-size), or
        pixels per degree of a display. See :mod:`metric_core.geometry`.
    luminance_scale : float
        cd/m^2 per image unit (matters for Model 3 only).
    csf : str, optional
        Override the model's CSF with a name from :data:`metric_core.csf.CSFS`.
    adaptation_cd_m2 : float
        Adaptation luminance for the ``daly`` CSF, cd/m^2 (the paper uses 50).
    boundary : str
        How the spectral models' FFT treats the frame's edges, a name in :data:`BOUNDARIES`:
        ``"periodic"`` (default, the paper's eq. 2), ``"mirror"`` or ``"window"``. The pixel
        stages ignore it; Model 2's phases then belong to the extended or tapered frame.
    """
    metric = get_model(model)
    lum = luminance(image, luminance_scale=luminance_scale, name=name)
    geometry = ViewingGeometry.resolve(width_px=lum.shape[1], fov_deg=fov_deg, ppd=ppd)
    return metric.prepare(
        lum, geometry, csf=csf, adaptation_cd_m2=adaptation_cd_m2, boundary=boundary, name=name
    )


def compare(a: Prepared, b: Prepared) -> float:
    """Distance between two prepared images (the model they were prepared with)."""
    check_prepared(a, b)
    return get_model(a.model).compare(a, b)


def distance(
    reference,
    test,
    *,
    model: str = "model3",
    fov_deg=None,
    ppd=None,
    luminance_scale: float = 1.0,
    csf: str | None = None,
    adaptation_cd_m2: float = 50.0,
    boundary: str = "periodic",
) -> float:
    """Distance M(reference; test) under one of the paper's metrics; 0 for identical images.

    Parameters
    ----------
    reference, test : array_like
        Two H x W luminance arrays (cd/m^2 once scaled) or two H x W x 3 linear-RGB arrays.
    model, fov_deg, ppd, luminance_scale, csf, adaptation_cd_m2, boundary
        As in :func:`prepare`.

    Returns
    -------
    float
        The distance; lower is better for every registered model.
    """
    reference = as_float_image(reference, name="reference")
    test = as_float_image(test, name="test")
    check_same_shape(reference, test)
    kwargs = dict(
        model=model,
        fov_deg=fov_deg,
        ppd=ppd,
        luminance_scale=luminance_scale,
        csf=csf,
        adaptation_cd_m2=adaptation_cd_m2,
        boundary=boundary,
    )
    return compare(
        prepare(reference, name="reference", **kwargs), prepare(test, name="test", **kwargs)
    )


def difference_energy(a: Prepared, b: Prepared) -> float:
    """``sum_k |G_a,k - G_b,k|^2``: the energy of the CSF-filtered *difference* (complex).

    The CSF weighting is linear, so this is the mean square of the CSF-filtered difference of the
    transformed images in image space (Parseval). Unlike the paper's magnitude distance it does
    not discard the phase of the noise, so it adds up like a variance: the basis of the
    controller's error estimate.
    """
    check_prepared(a, b)
    metric = get_model(a.model)
    check_compatible(metric, a, b)
    if not metric.spectral:
        if a.pixels is None:
            linear = " or ".join(
                n for n, m in MODELS.items() if m.spectral and m.default_csf is not None
            )
            raise ValueError(f"model '{a.model}' has no linear spectrum; use {linear}")
        return pixel_mse(a, b)
    d = (a.spectrum - b.spectrum).ravel()
    return float(np.vdot(d, d).real)


def relative_error(current: Prepared, previous: Prepared, *, estimator: str = "complex") -> float:
    """Relative perceptual RMS difference ``sqrt(D(current, previous) / E(current))``.

    ``D`` is :func:`difference_energy` (``estimator="complex"``) or the model's own distance
    (``"magnitude"``, the paper's M); ``E`` is the energy of ``current``'s CSF-weighted spectrum,
    ``sum_k |g_k|^2``. The ratio has no unit and does not change with resolution: 0.05 means the
    visible difference is 5% of the visible signal.
    """
    check_prepared(current, previous, names=("current", "previous"))
    if estimator == "complex":
        d = difference_energy(current, previous)
    elif estimator == "magnitude":
        d = compare(current, previous)
    else:
        raise ValueError(f"unknown estimator '{estimator}' (valid: complex, magnitude)")
    if not current.energy > 0:
        raise ValueError(
            "the image has no perceptual energy (it is black under this model); "
            "check the exposure or luminance_scale"
        )
    return float(np.sqrt(d / current.energy))
