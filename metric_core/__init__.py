"""metric_core: the image metrics of [Rushmeier1995], for HDR luminance images.

Images and eyes only; nothing here knows a renderer.

>>> import numpy as np, metric_core
>>> ref = np.full((64, 64), 100.0)
>>> metric_core.distance(ref, ref, model="model3", fov_deg=35)
0.0

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from . import csf, cvvdp
from ._validation import closest_name, lookup
from .csf import CSFS
from .cvvdp import JodModel, JodResult, jod, jod_map, prepare_noisy
from .errormap import error_map, error_map_prepared, pool_tiles, relative_tile_error
from .geometry import ViewingGeometry
from .io import read_exr_attributes, read_image, tonemap_srgb, write_exr, write_map_png, write_png
from .luminance import luminance
from .metrics import (
    BOUNDARIES,
    MODELS,
    Metric,
    Prepared,
    compare,
    daly_amplitude_nonlinearity,
    difference_energy,
    distance,
    get_boundary,
    get_model,
    prepare,
    relative_error,
)
from .protocol import flat_image, random_image, ratios
from .visibility import (
    Display,
    VisibilityFrame,
    pool_regions,
    prepare_visibility,
    visible_contrast,
    visible_difference,
    visible_error,
    visible_error_map,
    visible_region_error,
)

__all__ = [
    "BOUNDARIES",
    "CSFS",
    "MODELS",
    "Metric",
    "Prepared",
    "ViewingGeometry",
    "closest_name",
    "compare",
    "csf",
    "daly_amplitude_nonlinearity",
    "difference_energy",
    "distance",
    "error_map",
    "error_map_prepared",
    "relative_tile_error",
    "flat_image",
    "get_boundary",
    "get_model",
    "lookup",
    "luminance",
    "pool_tiles",
    "prepare",
    "random_image",
    "ratios",
    "read_exr_attributes",
    "read_image",
    "relative_error",
    "tonemap_srgb",
    "write_exr",
    "write_map_png",
    "write_png",
    # the threshold-scaled unit
    "Display",
    "VisibilityFrame",
    "pool_regions",
    "prepare_visibility",
    "visible_contrast",
    "visible_difference",
    "visible_error",
    "visible_error_map",
    "visible_region_error",
    # ColorVideoVDP's image path, our own (issue 19)
    "JodModel",
    "JodResult",
    "cvvdp",
    "jod",
    "jod_map",
    "prepare_noisy",
]

__version__ = "0.1.0"
