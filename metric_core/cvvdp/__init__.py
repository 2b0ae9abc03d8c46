"""A JOD model of our own: ColorVideoVDP's still-image path in NumPy and SciPy.

ColorVideoVDP [Mantiuk2024] predicts how a test image differs in quality from a
reference as seen on a stated display, in JOD (just-objectionable differences: 10 = no visible
difference). This package computes its image path -- display photometry, DKL colour channels, a
Weber-contrast Laplacian pyramid, castleCSF [Ashraf2024], mutual cross-channel masking,
pooling and the JOD regression -- without PyTorch, with the calibrated parameters of cvvdp 0.5.7
(model ``cvvdp_mult_mutual``, shipped as package data with their MIT licence, ``data/``).
``docs/jod.md`` gives its agreement with cvvdp 0.5.7 and its cost.

Citations. Each formula names the part of [Mantiuk2024] it belongs to and the function of cvvdp
0.5.7 (the ``pycvvdp`` package: ``cvvdp_metric.py``, ``lpyr_dec.py``, ``csf.py``,
``display_model.py``) whose numbers it reproduces, written ``cvvdp 0.5.7 <function>``. "cvvdp
0.5.7 code" marks a rule read from that code that is an implementation device (the pyramid's
edge rule, the softened power, the JOD regression's chord near 0, the CSF table's extrapolation).
The paper's equation numbers are not cited yet, and its section ("Sect. 3") is not checked
either: neither has been read from its text (docs/jod.md, "Citations").

>>> import numpy as np, metric_core
>>> ref = np.full((16, 16, 3), 0.5, dtype=np.float32)
>>> metric_core.jod(ref, ref, ppd=60)
10.0

References
----------
[Mantiuk2024], [Ashraf2024] (entries in :mod:`metric_core.references`)
"""

from .display import DISPLAY_NAME, SOURCE_COLORSPACE
from .model import ContrastPyramid, JodModel, JodResult, PreparedReference, jod, jod_map
from .noisy import NOISE_SIGMA_PX, prepare_noisy
from .parameters import Parameters, default_parameters
from .pooling import jod_from_q, q_from_jod

__all__ = [
    "ContrastPyramid",
    "DISPLAY_NAME",
    "JodModel",
    "JodResult",
    "NOISE_SIGMA_PX",
    "Parameters",
    "PreparedReference",
    "prepare_noisy",
    "SOURCE_COLORSPACE",
    "default_parameters",
    "jod",
    "jod_from_q",
    "jod_map",
    "q_from_jod",
]
