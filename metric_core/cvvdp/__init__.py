"""A JOD model of our own: ColorVideoVDP's still-image path in NumPy and SciPy.

ColorVideoVDP (Mantiuk et al. 2024) predicts how a test image differs in quality from a
reference as seen on a stated display, in JOD (just-objectionable differences: 10 = no visible
difference). This package computes its image path -- display photometry, DKL colour channels, a
Weber-contrast Laplacian pyramid, castleCSF (Ashraf et al. 2024), mutual cross-channel masking,
pooling and the JOD regression -- without PyTorch, with the calibrated parameters of cvvdp 0.5.7
(model ``cvvdp_mult_mutual``, shipped as package data with their MIT licence, ``data/``).
``docs/jod.md`` gives its agreement with cvvdp 0.5.7 and its cost.

>>> import numpy as np, metric_core
>>> ref = np.full((16, 16, 3), 0.5, dtype=np.float32)
>>> metric_core.jod(ref, ref, ppd=60)
10.0

References
----------
.. [1] Mantiuk, R. K., Hanji, P., Ashraf, M., Asano, Y., & Chapiro, A. (2024). ColorVideoVDP: A
   visual difference predictor for image, video and display distortions. ACM Transactions on
   Graphics 43(4), 129. https://doi.org/10.1145/3658144
.. [2] Ashraf, M., Mantiuk, R. K., Chapiro, A., & Wuerger, S. (2024). castleCSF -- A contrast
   sensitivity function of color, area, spatio-temporal frequency, luminance and eccentricity.
   Journal of Vision 24(4), 5. https://doi.org/10.1167/jov.24.4.5
"""

from .display import DISPLAY_NAME, SOURCE_COLORSPACE
from .model import JodModel, JodResult, PreparedReference, jod, jod_map
from .noisy import NOISE_SIGMA_PX, prepare_noisy
from .parameters import Parameters, default_parameters
from .pooling import jod_from_q, q_from_jod

__all__ = ["DISPLAY_NAME", "JodModel", "JodResult", "NOISE_SIGMA_PX", "Parameters",
           "PreparedReference", "prepare_noisy",
           "SOURCE_COLORSPACE", "default_parameters", "jod", "jod_from_q", "jod_map",
           "q_from_jod"]
