"""What a stop unit is: the registry entry (:class:`Unit`), its per-run estimator
(:class:`FrameEstimator`), the energy form the denoised estimators run on (:class:`EnergyUnit`),
and the registry itself.

The defaults of :class:`Unit` and :class:`FrameEstimator` are those of a Monte Carlo *error*:
lower is better, it falls like ``1/sqrt(N)`` (so the schedule predicts the need by that power law
and the decay guard floors a faster fall), and a ``quality`` in JOD becomes its threshold through
the calibration table of the same name (:mod:`progressive.quality`). A unit that differs (a
quality that rises towards 10 JOD) overrides what differs.

This module imports nothing of :mod:`progressive` but :mod:`progressive.quality`: settings, the
denoised estimators and the loop all import the registry, so a unit receives a settings object
(and, where it needs one, a denoiser) as an argument.

References
----------
[Rushmeier1995], [Dammertz2010] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

import metric_core

from .. import quality as quality_mod


@runtime_checkable
class EnergyUnit(Protocol):
    """A unit whose squared value adds like a variance: what the denoised estimators
    (:mod:`progressive.denoise`: SURE, the denoised half-buffers) run on.

    Optional, used where present: ``difference_image(a, b)`` (the visible difference in image
    space, for per-region splits), ``tile_error(mean_square, reference)`` and
    ``anchored(frame)`` (every difference taken at one frame's adaptation).
    """

    def prepare(self, image: np.ndarray) -> Any:
        """Whatever the unit computes once per image."""
        ...

    def difference(self, a: Any, b: Any) -> np.ndarray:
        """The visible difference of prepared ``a`` minus ``b``: its squared norm is their
        difference energy, and it is linear in ``a - b`` to first order."""
        ...

    def error(self, energy: float, reference: Any) -> float:
        """A difference energy in the unit, relative to the prepared ``reference``."""
        ...


#: How much faster than 1/sqrt(N) an estimate may fall before the decay guard holds it. Early
#: estimates read high (the nonlinear transforms of very noisy frames add a bias difference), and
#: a floor of exactly 1/sqrt(N) would carry that over-read to the end; 0.7 lets an estimate halve
#: per doubling (against the regular factor 0.71) and still catches a frame pair that missed a
#: rare path, whose estimate falls much faster.
DECAY_GUARD_SLACK = 0.7


def decay_guard(estimate, previous, *, spp_before: int, spp_after: int, noise_ceiling: float = 1.0):
    """The estimate, floored at ``DECAY_GUARD_SLACK * previous * sqrt(spp_before / spp_after)``.

    Monte Carlo error cannot fall faster than 1/sqrt(N). When the estimate does, a rare light
    path (a caustic, a small light in a mirror) was missed by both frames, so they agree and
    their difference under-reads. The floor costs nothing when the error behaves, and stops the
    render from quitting on such a lucky pair. A previous estimate above ``noise_ceiling`` floors
    nothing: in the relative unit (ceiling 1) that is more noise than signal, where the estimate
    itself is mostly noise; the visibility unit has no such regime (ceiling inf,
    :attr:`FrameEstimator.noise_ceiling`). Works on scalars and on per-region arrays alike.
    """
    if estimate is None or previous is None:
        return estimate
    previous = np.asarray(previous, dtype=np.float64)
    floor = (
        DECAY_GUARD_SLACK
        * np.where(previous <= noise_ceiling, previous, 0.0)
        * np.sqrt(spp_before / spp_after)
    )
    return np.maximum(estimate, floor)


class FrameEstimator:
    """One run's estimator: prepares each frame once and estimates the remaining error of the
    newer of two frames (:mod:`progressive.loop.estimate` explains the ``sqrt(N / k)`` rule).

    A subclass defines :meth:`_prepare`, :meth:`estimate` and :meth:`tile_estimates`; it may keep
    state across passes. ``noise_ceiling`` is the estimate above which the decay guard floors
    nothing (:func:`decay_guard`); ``divides_by_mean`` says whether a black frame has nothing to
    judge yet.
    """

    noise_ceiling: float = 1.0
    divides_by_mean: bool = True

    def __init__(self, settings):
        self.settings = settings

    def prepare(self, image: np.ndarray):
        """The frame's prepared transform, or None for a black frame (nothing to judge yet)."""
        # Filters with negative lobes (Mitchell, Lanczos) can undershoot below 0; the eye sees
        # black there, and the metrics refuse negative luminance.
        image = np.maximum(image, 0.0)
        if self.divides_by_mean:
            # No sample has reached a light yet: wait for the next pass (a model that divides by
            # the mean cannot judge it, and two black frames agreeing mean nothing).
            lum = metric_core.luminance(image, luminance_scale=self.settings.luminance_scale)
            if not float(lum.mean(dtype=np.float64)) > 0:
                return None
        return self._prepare(image)

    def _prepare(self, image: np.ndarray):
        raise NotImplementedError

    def estimate(self, current, previous, *, spp_before: int, pass_spp: int) -> float | None:
        """The remaining error of ``current`` (None until two frames can be judged)."""
        raise NotImplementedError

    def tile_estimates(self, current, previous, *, correction=1.0):
        """Each region's estimate (``settings.tile_px`` tiles; None until two frames can be
        judged). ``correction`` is the ``sqrt(N / k)`` factor, a scalar or one per region.
        It must not change the estimator's state: a live view may call it from another thread.
        A unit without per-region estimates (``Unit.supports_regions`` False) returns None."""
        raise NotImplementedError

    def live_tile_estimates(self, current, previous, *, correction=1.0, spp: int):
        """What the live view shows of each region of the frame at ``spp``: by default
        :meth:`tile_estimates`; a unit whose estimate is predicted between costly evaluations
        predicts its regions the same way. Called from the view's thread: no state changes."""
        return self.tile_estimates(current, previous, correction=correction)

    def state(self) -> dict:
        """What a checkpoint must carry for a resumed run to estimate as this one: a dict of
        numpy arrays (names unique to the unit; empty for a stateless estimator)."""
        return {}

    def record(self) -> dict | None:
        """What the result's JSON says of this run's estimator (``RenderResult.estimator``);
        None for an estimator with nothing to add."""
        return None

    def restore(self, state: dict) -> None:
        """Take back :meth:`state`'s arrays from a checkpoint (``state`` may hold other keys)."""

    def guard(self, estimate, previous, *, spp_before, spp_after):
        """The decay guard of this unit: :func:`decay_guard` below :attr:`noise_ceiling`."""
        return decay_guard(
            estimate,
            previous,
            spp_before=spp_before,
            spp_after=spp_after,
            noise_ceiling=self.noise_ceiling,
        )


class Unit:
    """A registry entry: everything the stop's unit means, asked for by the loop, the settings,
    the outputs and the denoised stop instead of branching on the unit's name.

    The defaults are a lower-is-better Monte Carlo error calibrated in
    ``progressive/presets/quality.json`` under :attr:`name`. Subclasses set the attributes and
    override :meth:`estimator`, :meth:`measure` and :meth:`energy` (and whatever else differs).

    Attributes
    ----------
    name : str
        The registry key, lower case (``unit = "..."`` in settings).
    description : str
        One line: the CLI's ``--unit`` help, the plugin's table, ``docs/settings.md``.
    label : str
        The quantity's name: the convergence plot's y axis.
    symbol : str
        Appended to a formatted value (``""`` for the error units).
    higher_is_better : bool
        False for an error (stop when the estimate is at or below the target).
    log_axis : bool
        Whether the convergence plot's y axis is logarithmic.
    supports_regions : bool
        Whether its estimator has per-region estimates (the region-adaptive loop needs them;
        the settings refuse ``adaptive = true`` otherwise).
    """

    name: str = ""
    description: str = ""
    label: str = ""
    symbol: str = ""
    higher_is_better: bool = False
    log_axis: bool = True
    supports_regions: bool = True

    def __repr__(self) -> str:
        return f"<unit {self.name!r}: {self.description}>"

    # -- text ----------------------------------------------------------------------------

    def format(self, value: float, spec: str = ".4g") -> str:
        """``value`` as text in this unit (``"0.5123"``; a unit with a symbol appends it)."""
        text = format(value, spec)
        return f"{text} {self.symbol}" if self.symbol else text

    def title(self, settings) -> str:
        """The metric's name in the convergence plot's title."""
        return self.name

    # -- direction -----------------------------------------------------------------------

    def meets(self, estimate, target):
        """Whether ``estimate`` reaches ``target`` (scalars or per-region arrays)."""
        return estimate <= target

    def short_of(self, estimate, target):
        """Whether ``estimate`` is still short of ``target`` (NaN is neither short nor met)."""
        return estimate > target

    def better(self, a, b) -> bool:
        """Whether estimate ``a`` is strictly better than ``b`` (the denoised stop keeps the
        better of the raw and the denoised frame)."""
        return a < b

    def pool_regions(self, estimates: np.ndarray, pixels: np.ndarray | None = None) -> float:
        """The whole frame's estimate from its regions' (the region-adaptive loop's record):
        the RMS over regions for an error (an energy per region; ``pixels``, each region's
        pixel count, is not used, as the loop has always pooled)."""
        return float(np.sqrt(np.mean(np.square(estimates))))

    def jod_of(self, estimate: float) -> float | None:
        """The JOD an estimate in this unit is (``RenderResult.estimated_jod``); None for an
        error unit, whose JOD varies from scene to scene at the same value."""
        return None

    # -- the target ----------------------------------------------------------------------

    def check_target(self, target: float) -> None:
        """Raise ValueError, in one line with the fix, for a target this unit cannot stop at."""
        if not target > 0:
            raise ValueError(
                f"threshold must be positive (in the unit '{self.name}'), got "
                f"{target}; or give quality (a JOD such as 9.5)"
            )

    def target_for(self, quality_jod: float) -> float:
        """The target in this unit for a quality in JOD (the calibration's table; ValueError
        outside its range or without a table)."""
        return quality_mod.calibration().threshold_for(quality_jod, unit=self.name)

    def quality_for(self, target: float) -> float | None:
        """The JOD a target in this unit stands for (None outside the table)."""
        return quality_mod.calibration().quality_for(target, unit=self.name)

    def jod_range(self) -> tuple[float, float]:
        """The qualities (JOD) a target may be asked for in."""
        return quality_mod.calibration().jod_range(self.name)

    def denoised_margin(self, quality_jod: float | None) -> float:
        """How much stricter than the target the *denoised* estimate must be (>= 1; 1 without a
        JOD or without a denoised table for this unit)."""
        return quality_mod.calibration().denoised_margin(quality_jod, unit=self.name)

    # -- one run -------------------------------------------------------------------------

    def estimator(self, settings) -> FrameEstimator:
        """The frame estimator of one run under ``settings``."""
        raise NotImplementedError

    def spp_needed(self, spp, estimate, target, *, margin: float = 1.0):
        """Samples per pixel in all at which ``estimate`` (after ``spp``) reaches ``target``:
        ``spp * margin * (estimate / target)^2``, from error ~ 1/sqrt(N) [Dammertz2010]. Scalars or
        arrays; may be inf or NaN where the estimate is."""
        spp = np.asarray(spp, dtype=np.float64)
        with np.errstate(invalid="ignore", over="ignore"):
            need = spp * margin * np.square(np.asarray(estimate, float) / target)
        return float(need) if need.ndim == 0 else need

    def denoised_guard(self, estimate, previous, *, spp_before, spp_after):
        """The decay guard of the denoised stop's own chain of estimates (between consecutive
        judged passes): :func:`decay_guard` with its default ceiling of 1 in every error unit
        (the denoised chain has always been floored so; the raw chain's ceiling is the
        estimator's)."""
        return decay_guard(estimate, previous, spp_before=spp_before, spp_after=spp_after)

    # -- the truth -----------------------------------------------------------------------

    def measure(self, image, reference, *, settings) -> float:
        """The true value of ``image`` against ``reference`` in this unit: what the estimate
        estimates (:func:`progressive.measure_error`)."""
        raise NotImplementedError

    # -- the denoised stop ---------------------------------------------------------------

    def energy(self, settings) -> EnergyUnit | None:
        """The energy form the denoised estimators run on, or None (then
        :meth:`denoised_judge` supplies the denoised stop's judge)."""
        return None

    def denoised_judge(self, denoiser, settings, *, threshold: float, seed: int, clock):
        """The denoised stop's judge for a unit without an energy form: an object with
        :class:`progressive.denoise.DenoisedJudge`'s interface, made by the factory registered
        for this unit (:func:`register_denoised_judge`; the denoise package registers its
        own, as it imports the registry). Only called when :meth:`energy` is None."""
        factory = DENOISED_JUDGES.get(self.name)
        if factory is None:
            raise ValueError(
                f"unit '{self.name}' has no denoised estimator: set denoise = "
                '"none", or use another unit'
            )
        return factory(denoiser, settings, threshold=threshold, seed=seed, clock=clock)


#: The registered units by name, in registration order.
UNITS: dict[str, Unit] = {}


#: Denoised judges of the units without an energy form, by unit name: ``factory(denoiser,
#: settings, *, threshold, seed, clock)``. Registered where the judge is defined
#: (:mod:`progressive.denoise`), which imports this registry, not the other way round.
DENOISED_JUDGES: dict = {}


def register_denoised_judge(unit_name: str, factory):
    """Register the denoised stop's judge of unit ``unit_name`` (one call beside its class)."""
    DENOISED_JUDGES[unit_name] = factory
    return factory


def register_unit(unit: Unit) -> Unit:
    """Add ``unit`` to the registry under ``unit.name`` (one call in the unit's own module)."""
    if not isinstance(unit, Unit):
        raise TypeError(f"a unit must be a progressive.units.Unit, got {type(unit).__name__}")
    name = unit.name
    if not name or name != name.lower():
        raise ValueError(f"a unit's name must be non-empty and lower case, got {name!r}")
    if name in UNITS and type(UNITS[name]) is not type(unit):
        raise ValueError(f"unit '{name}' is already registered ({type(UNITS[name]).__name__})")
    UNITS[name] = unit
    return unit


def get_unit(name: str) -> Unit:
    """The unit registered as ``name`` (case-insensitive); the error lists the valid names."""
    return metric_core.lookup(name, UNITS, "unit")


def unit_names() -> tuple[str, ...]:
    """The registered units' names, in registration order."""
    return tuple(UNITS)
