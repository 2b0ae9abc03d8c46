"""Quality in JOD, mapped to the stop's threshold through a calibration against ColorVideoVDP.

A user asks for what the image should look like, ``quality = 9.5`` (JOD: 10 is "no visible
difference to a converged render", 9.5 half a just-objectionable difference below it), and the
stop needs a threshold in its own unit. The table that maps one to the other is package data,
``progressive/presets/quality.json``, written by ``python -m benchmarks.unit_study
--write-calibration`` from the suite's renders judged by ColorVideoVDP [Mantiuk2024] at
30, 60 and 90 pixels per degree and at 100 and 5 cd/m^2 per render unit. For each JOD it holds
the stop's threshold at which every (scene, display) curve of that study has reached the JOD
(the smallest of the thresholds at which they cross it): a fixed threshold in the visibility
unit means nearly the same JOD across scenes, displays and luminance (that is why the unit was
chosen; the crossings vary by a factor 1.8-2.2, see ``benchmarks/RESULTS.md``), and the minimum
covers that spread. The 10th percentile was tried first and left the glossy scene 0.03-0.07 JOD
short under the predictive schedule.

It also holds a *denoised table* (``python -m benchmarks.denoise_units --write-calibration``):
the thresholds at which the suite's OIDN-denoised frames, judged the same way, reach each JOD.
What a denoiser leaves (blotches, blurred edges) weighs more with the judge than raw noise of
the same size in the unit, so the denoised stop holds its denoised estimate to this stricter
table (:meth:`QualityCalibration.denoised_margin`).

The same file names the unit and its options (:mod:`metric_core.visibility`: adaptation and
pooling), so the loop measures exactly the unit that was calibrated.

References
----------
[Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import importlib.resources
import json
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np


def asked_target(quality, threshold):
    """The target a user asked for: the quality in JOD where one was given (a quality of 0 or
    None is none), else the threshold in the stop's own unit. What the summary line and the
    progress bar name; the ``jod`` unit's stop waits for a level a margin above a quality."""
    return quality if quality else threshold


#: The calibration table, inside the package.
CALIBRATION_FILE = importlib.resources.files("progressive") / "presets" / "quality.json"


@dataclass(frozen=True)
class QualityCalibration:
    """The JOD -> threshold tables, one per stop unit, and what they were measured on.

    Attributes
    ----------
    unit : str
        The unit the study chose (``"visibility"``); the presets' quality targets use it.
    unit_options : tuple
        (key, value) pairs of that unit for :func:`metric_core.prepare_visibility` and pooling.
    tables : tuple
        ``(unit, jod, threshold)`` per unit: increasing JOD values and the threshold for each
        (decreasing). The relative unit's table serves a ``quality`` asked for with ``unit =
        "relative"``; its crossings spread 5-6x, so its thresholds are far stricter than most
        scenes need. The denoised table of a unit is named ``"<unit>+denoised"``.
    statistic : str
        Which statistic of the per-curve crossings the tables hold (``"min"``).
    source : str
        The command that wrote it and what it ran on.
    """

    unit: str
    unit_options: tuple
    tables: tuple
    statistic: str
    source: str

    def _table(self, unit: str | None):
        unit = self.unit if unit is None else unit
        for name, jod, threshold in self.tables:
            if name == unit:
                return jod, threshold
        raise ValueError(
            f'quality (JOD) has no calibration for unit "{unit}" (calibrated: '
            f"{', '.join(t[0] for t in self.tables)}): give a threshold instead"
        )

    def jod_range(self, unit: str | None = None) -> tuple[float, float]:
        jod, _ = self._table(unit)
        return jod[0], jod[-1]

    def threshold_for(self, quality_jod: float, unit: str | None = None) -> float:
        """The threshold for ``quality_jod`` in ``unit`` (default the chosen one), interpolated
        linearly in ``log threshold``. Raises ValueError outside the calibrated range."""
        jod, threshold = self._table(unit)
        lo, hi = jod[0], jod[-1]
        q = float(quality_jod)
        if not (math.isfinite(q) and lo <= q <= hi):
            raise ValueError(
                f"quality must be a JOD between {lo:g} and {hi:g} (the calibrated "
                f"range; 10 = no visible difference), got {quality_jod!r}"
            )
        return float(10 ** np.interp(q, jod, np.log10(threshold)))

    def denoised_margin(self, quality_jod: float | None, unit: str | None = None) -> float:
        """How much stricter than ``unit``'s threshold the denoised estimate must be at
        ``quality_jod``: the raw table's threshold over the denoised table's (>= 1), clamped to
        the calibrated range; 1 without a JOD or without a denoised table for the unit."""
        unit = self.unit if unit is None else unit
        if quality_jod is None or not any(t[0] == f"{unit}+denoised" for t in self.tables):
            return 1.0
        lo, hi = self.jod_range(unit)
        q = min(max(float(quality_jod), lo), hi)
        return max(1.0, self.threshold_for(q, unit) / self.threshold_for(q, f"{unit}+denoised"))

    def quality_for(self, threshold: float, unit: str | None = None) -> float | None:
        """The JOD a threshold of ``unit`` stands for (None outside the table)."""
        jod, table = self._table(unit)
        t = float(threshold)
        logs = np.log10(table)[::-1]  # increasing
        if not (t > 0 and logs[0] <= math.log10(t) <= logs[-1]):
            return None
        return float(np.interp(math.log10(t), logs, np.asarray(jod)[::-1]))


def _rows(rows) -> tuple:
    rows = sorted(rows, key=lambda r: r["jod"])
    return tuple(float(r["jod"]) for r in rows), tuple(float(r["threshold"]) for r in rows)


@lru_cache(maxsize=1)
def calibration() -> QualityCalibration:
    """The shipped calibration (read once)."""
    data = json.loads(CALIBRATION_FILE.read_text(encoding="utf-8"))
    tables = {data["unit"]: _rows(data["table"])}
    if "relative_table" in data:  # the relative unit's own table, unless it is the chosen one
        tables.setdefault("relative", _rows(data["relative_table"]))
    if "denoised_table" in data:
        tables[f"{data['unit']}+denoised"] = _rows(data["denoised_table"])
    return QualityCalibration(
        unit=data["unit"],
        unit_options=tuple(sorted(data["unit_options"].items())),
        tables=tuple((name, *rows) for name, rows in tables.items()),
        statistic=data["statistic"],
        source=data["source"],
    )
