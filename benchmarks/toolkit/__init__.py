"""The benchmarks' toolkit: what every benchmark script shares, in one place.

One harness for scripts that each answer one question (the shape of numpy's and scikit-image's
asv suites: common set-up in one place, a file per question, results machine-readable):

- :mod:`~benchmarks.toolkit.cli`: the command line (:class:`Cli`: ``--scenes``, ``--small``,
  ``--out``, ``--reanalyse``; the one-line refusal with exit code 2);
- :mod:`~benchmarks.toolkit.store`: the results folder and the cache, atomic writes;
- :mod:`~benchmarks.toolkit.judging`: ColorVideoVDP under issue 11's protocol (:func:`judge`);
- :mod:`~benchmarks.toolkit.fovvideovdp`: FovVideoVDP at the same display, the second judge
  (:func:`fov_judge`);
- :mod:`~benchmarks.toolkit.measure`: renderers of suite scenes, the denoiser's guides, true
  error without the reference's noise, the JOD oracle's interpolation;
- :mod:`~benchmarks.toolkit.figures`: matplotlib off-screen, saving, the comparison picture.

Scripts import ``from benchmarks import toolkit as tk`` and use the names below; they import
only public names of ``progressive`` and ``metric_core``.
"""

from .cli import Cli, Scenes, log, saved_results
from .errors import BadInput
from .figures import DPI, comparison_figure, pyplot, save_figure
from .fovvideovdp import (
    FovJudge,
    FovJudgeMissing,
    fov_judge,
    fvvdp_version,
)
from .fovvideovdp import available as fov_judge_available
from .judging import (
    Judge,
    Judgement,
    JudgeMissing,
    JudgeProtocol,
    cvvdp_version,
    flip_mean,
    judge,
)
from .judging import available as judge_available
from .measure import crossing_spp, debias, doubling, fmt, render_features, renderer
from .store import (
    CACHE_DIR,
    RESULTS_DIR,
    ROOT,
    JsonCache,
    cache_key,
    cached_arrays,
    read_json,
    write_json,
    write_text,
)

__all__ = [
    "BadInput",
    "CACHE_DIR",
    "Cli",
    "DPI",
    "FovJudge",
    "FovJudgeMissing",
    "Judge",
    "JudgeMissing",
    "JudgeProtocol",
    "Judgement",
    "JsonCache",
    "RESULTS_DIR",
    "ROOT",
    "Scenes",
    "cache_key",
    "cached_arrays",
    "comparison_figure",
    "crossing_spp",
    "cvvdp_version",
    "debias",
    "doubling",
    "flip_mean",
    "fmt",
    "fov_judge",
    "fov_judge_available",
    "fvvdp_version",
    "judge",
    "judge_available",
    "log",
    "pyplot",
    "read_json",
    "render_features",
    "renderer",
    "save_figure",
    "saved_results",
    "write_json",
    "write_text",
]
