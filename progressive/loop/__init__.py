"""The progressive loop: pass sizes and seeds, the error estimate, the uniform and adaptive loops.

:func:`run` is the entry; the other names are the building blocks the tests and benchmarks use.
"""

from .estimate import (
    DECAY_GUARD_SLACK,
    ErrorEstimator,
    decay_guard,
    effective_settings,
    session,
    signal_relative,
    tile_errors,
)
from .run import run
from .schedule import (
    CHUNK_SAMPLES,
    NEED_MARGIN,
    next_pass_spp,
    pass_seed,
    predicted_pass_spp,
    predicted_spp,
    render_pass_chunked,
)

__all__ = [
    "CHUNK_SAMPLES",
    "DECAY_GUARD_SLACK",
    "ErrorEstimator",
    "NEED_MARGIN",
    "decay_guard",
    "effective_settings",
    "next_pass_spp",
    "pass_seed",
    "predicted_pass_spp",
    "predicted_spp",
    "render_pass_chunked",
    "run",
    "session",
    "signal_relative",
    "tile_errors",
]
