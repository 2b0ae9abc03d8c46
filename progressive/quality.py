"""Quality in JOD, mapped to the stop's threshold through a calibration against ColorVideoVDP.

A user asks for what the image should look like, ``quality = 9.5`` (JOD: 10 is "no visible
difference to a converged render", 9.5 half a just-objectionable difference below it), and the
stop needs a threshold in its own unit. The table that maps one to the other is package data,
``progressive/presets/quality.json``, written by ``python -m benchmarks.unit_study
--write-calibration`` from the suite's renders judged by ColorVideoVDP (Mantiuk et al. 2024) at
30, 60 and 90 pixels per degree and at 100 and 5 cd/m^2 per render unit. For each JOD it holds
the stop's threshold at which every (scene, display) curve of that study has reached the JOD
(the smallest of the thresholds at which they cross it): a fixed threshold in the visibility
unit means nearly the same JOD across scenes, displays and luminance (that is why the unit was
chosen; the crossings vary by a factor 1.8-2.2, see ``benchmarks/RESULTS.md``), and the minimum
covers that spread. The 10th percentile was tried first and left the glossy scene 0.03-0.07 JOD
short under the predictive schedule.

The same file names the unit and its options (:mod:`metric_core.visibility`: adaptation and
pooling), so the loop measures exactly the unit that was calibrated.

References
----------
.. [1] Mantiuk, R. K., Hanji, P., Ashraf, M., Asano, Y., & Chapiro, A. (2024). ColorVideoVDP: A
   visual difference predictor for image, video and display distortions. ACM Transactions on
   Graphics 43(4), 129. https://doi.org/10.1145/3658144
"""

from __future__ import annotations

import importlib.resources
import json
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: The calibration table, inside the package.
CALIBRATION_FILE = importlib.resources.files("progressive") / "presets" / "quality.json"


@dataclass(frozen=True)
class QualityCalibration:
    """The JOD -> threshold table of one unit, and what it was measured on.

    Attributes
    ----------
    unit : str
        The stop's unit the thresholds are in (``"visibility"``).
    unit_options : tuple
        (key, value) pairs for :func:`metric_core.prepare_visibility` and the pooling.
    jod : tuple of float
        Increasing JOD values of the table.
    threshold : tuple of float
        The threshold for each JOD (decreasing).
    statistic : str
        Which statistic of the per-curve crossings the table holds (``"min"``).
    source : str
        The command that wrote it and what it ran on.
    """

    unit: str
    unit_options: tuple
    jod: tuple
    threshold: tuple
    statistic: str
    source: str

    @property
    def jod_range(self) -> tuple[float, float]:
        return self.jod[0], self.jod[-1]

    def threshold_for(self, quality_jod: float) -> float:
        """The threshold for ``quality_jod``, interpolated linearly in ``log threshold``.

        Raises ValueError outside the calibrated range (the message gives it).
        """
        lo, hi = self.jod_range
        q = float(quality_jod)
        if not (math.isfinite(q) and lo <= q <= hi):
            raise ValueError(f"quality must be a JOD between {lo:g} and {hi:g} (the calibrated "
                             f"range; 10 = no visible difference), got {quality_jod!r}")
        return float(10 ** np.interp(q, self.jod, np.log10(self.threshold)))

    def quality_for(self, threshold: float) -> float | None:
        """The JOD a threshold of this unit stands for (None outside the table)."""
        t = float(threshold)
        logs = np.log10(self.threshold)[::-1]  # increasing
        if not (t > 0 and logs[0] <= math.log10(t) <= logs[-1]):
            return None
        return float(np.interp(math.log10(t), logs, np.asarray(self.jod)[::-1]))


@lru_cache(maxsize=1)
def calibration() -> QualityCalibration:
    """The shipped calibration (read once)."""
    data = json.loads(CALIBRATION_FILE.read_text(encoding="utf-8"))
    rows = sorted(data["table"], key=lambda r: r["jod"])
    return QualityCalibration(unit=data["unit"],
                              unit_options=tuple(sorted(data["unit_options"].items())),
                              jod=tuple(float(r["jod"]) for r in rows),
                              threshold=tuple(float(r["threshold"]) for r in rows),
                              statistic=data["statistic"], source=data["source"])
