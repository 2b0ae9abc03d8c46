"""The stop's units: one registry, one module per unit, and nothing that branches on a name.

A unit is a :class:`Unit` registered with :func:`register_unit` at the end of its own module
(colour-science's registry habit). The settings take their list of units and the JOD -> target
mapping from it, the loop its frame estimator, direction and prediction, :func:`progressive.
measure_error` the true value, the denoised stop the energy form, the outputs the label and the
plot's axis:

- ``jod`` (:mod:`progressive.units.jod`, the presets'): the JOD a person would give the frame,
  estimated without a reference; its target is the quality itself;
- ``visibility`` (:mod:`progressive.units.visibility`): RMS visible difference in multiples of
  the detection threshold;
- ``relative`` (:mod:`progressive.units.relative`, the paper's): the relative perceptual RMS
  error of Models 1/3.

Look-ups are case-insensitive (:func:`get_unit`); an unknown name lists the valid ones.
``docs/stop-rule.md`` describes the units and how to add one.
"""

from ._base import (
    DECAY_GUARD_SLACK,
    DENOISED_JUDGES,
    UNITS,
    EnergyUnit,
    FrameEstimator,
    Unit,
    decay_guard,
    get_unit,
    register_denoised_judge,
    register_unit,
    unit_names,
)

# Each unit registers itself when its module is imported; the order is the registry's.
# isort: off
from . import visibility, relative, jod  # noqa: F401 (registered on import)
# isort: on

__all__ = [
    "DECAY_GUARD_SLACK",
    "DENOISED_JUDGES",
    "UNITS",
    "EnergyUnit",
    "FrameEstimator",
    "Unit",
    "decay_guard",
    "get_unit",
    "register_denoised_judge",
    "register_unit",
    "unit_names",
]
