"""The visible error of a *denoised* frame, estimated without a reference.

The loop's own estimate (the change between frames, :mod:`progressive.controller`) measures
the noise of the raw accumulation. A denoiser ``f`` removes most of that noise and adds a bias
(blur, lost texture, hallucinated detail), so the raw estimate says nothing about ``f(y)``.
Every estimator here starts from two independent *half-buffers* ``a`` and ``b`` of the same
pixels (``spp_a`` and ``spp_b`` samples; with the doubling schedule, the frame before the last
pass and the last pass alone), their combination ``y = (spp_a a + spp_b b) / (spp_a + spp_b)``
and its denoised image ``d = f(y)``.

Generic over the unit. An energy unit (:class:`progressive.units.EnergyUnit`; a unit's
``energy(settings)``) maps two images to their *visible difference*, a
vector whose squared norm is the difference energy (for the spectral models, the CSF-weighted
spectrum of the difference of the transformed images), and an energy to the stop's unit (for
the relative unit, ``sqrt(D / E(reference))``). Energies add like variances, so the
half-buffer scaling and Stein's identity carry over from pixels to any such unit. Below,
``Q(u - v)`` is the energy of the visible difference of ``u`` and ``v`` and ``<., .>`` the real
inner product of visible differences; the noise of ``y`` is ``n = y - x``.

- **Noise of the raw frame** (:func:`noise_error`): with per-half noise variance ``v / N_a``
  and ``v / N_b``, ``a - b`` has variance ``v (1/N_a + 1/N_b)`` and ``y`` has ``v / N``, so
  ``Q(n) = N_a N_b / N^2 · Q(a - b)`` (one quarter for equal halves).
- **SURE** (:func:`sure_error`): Stein's unbiased risk estimate (Stein 1981, Theorem 1 / eq.
  (4)) of the error of ``d`` in the unit's norm,
  ``E Q(d - x) = Q(d - y) - Q(n) + 2 tr(Q J_f Σ)``, with the divergence term estimated by Monte
  Carlo with the denoiser as a black box (Ramani, Blu & Unser 2008, eq. (10)):
  ``tr(Q J_f Σ) ≈ <f(y + ε b) - f(y), b> / ε`` for a random probe ``b`` of covariance ``Σ``
  (the noise's), averaged over ``probes`` probes, as Firmino, Frisvad & Jensen (2022, Sect. 4)
  do for OIDN. The probe is the halves' own noise with random signs per pixel,
  ``b = s ⊙ (a - b) sqrt(N_a N_b) / N``, ``s = ±1``: conditional on the halves its covariance is
  the per-pixel (and per-channel) noise covariance of ``y``, and for equal halves ``y ± b`` is
  a per-pixel mix of ``a`` and ``b``, a frame the denoiser has seen the like of.
  ``antithetic=True`` uses ``(f(y + ε b) - f(y - ε b)) / 2ε`` (twice the calls; cancels the
  curvature of ``f`` at the probe's scale).
- **Denoised half-buffers** (:func:`half_buffer_error`): ``f(a) - f(b)`` is the difference of
  two independent denoised frames, so its energy is ``Var f(a) + Var f(b)``; for a denoiser
  whose output noise falls like the input's, ``Var f(y) = N_a N_b / N^2 · Q(f(a) - f(b))``. It
  sees the noise the denoiser lets through and none of its bias.
- **Bias** (:func:`bias_error`): what the denoiser removed beyond the noise level,
  ``max(Q(y - d) - Q(n), 0)``. If ``d = x + β`` with the noise all gone,
  ``E Q(y - d) = Q(β) + Q(n)``, so this is ``Q(β)``. Noise let through lowers it.

Each returns a :class:`DenoisedError` with its parts, the denoise calls it took and their time.
Which one the stop uses is decided by measurement (``benchmarks/denoise_estimators.py``).

References
----------
[Stein1981], [Ramani2008], [Firmino2022], [Rushmeier1995] (the unit's metrics)
(entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

import metric_core

from ..units import EnergyUnit
from ._denoiser import Denoiser, check_rgb

#: The former name of :class:`progressive.units.EnergyUnit` (the protocol of the units these
#: estimators run on), kept for callers.
ErrorUnit = EnergyUnit


@dataclass(frozen=True)
class DenoisedError:
    """An estimate of the visible error of a denoised frame, and how it was made.

    Attributes
    ----------
    method : str
        ``sure``, ``half_buffer`` or ``bias`` (a key of :data:`ESTIMATORS`).
    error : float
        The estimate, in the unit (relative to the denoised frame for the relative unit).
    variance, bias : float or None
        The parts it was made of, each in the unit (``error^2 = variance^2 + bias^2`` where
        both are given); None where the method does not split them.
    noise : float
        The raw frame's own error in the same unit (what the denoiser had to remove).
    denoise_calls : int
        Denoiser calls beyond ``d = f(y)``.
    denoise_s : float
        Seconds in those calls.
    parameters : tuple of (str, value)
        The method's parameters (probes, epsilon, seed, ...).
    tile_errors : ndarray or None
        The estimate per ``tile_px`` region (SURE with ``tile_px``), in the unit, relative to
        the whole frame's energy (their RMS is ``error``, before the floor at 0).
    """

    method: str
    error: float
    variance: float | None
    bias: float | None
    noise: float
    denoise_calls: int
    denoise_s: float
    parameters: tuple = ()
    tile_errors: np.ndarray | None = None


def _energy(v: np.ndarray) -> float:
    return float(np.vdot(v, v).real)


def _inner(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.vdot(u, v).real)


def _check_spp(spp_a, spp_b) -> tuple[float, float]:
    for name, v in (("spp_a", spp_a), ("spp_b", spp_b)):
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float, np.integer, np.floating))
            or not v > 0
        ):
            raise ValueError(f"{name} must be a positive sample count, got {v!r}")
    return float(spp_a), float(spp_b)


class _Halves:
    """The two halves, their combination and its denoised frame, each prepared once."""

    def __init__(self, half_a, half_b, denoised, *, unit: EnergyUnit, spp_a, spp_b):
        self.a = check_rgb(half_a, name="half_a")
        self.b = check_rgb(half_b, name="half_b", like=self.a)
        n_a, n_b = _check_spp(spp_a, spp_b)
        n = n_a + n_b
        #: Q(n) / Q(a - b): the variance of y over that of a - b (module docstring).
        self.noise_factor = n_a * n_b / n**2
        self.y = ((n_a * self.a.astype(np.float64) + n_b * self.b) / n).astype(np.float32)
        self.d = check_rgb(denoised, name="denoised", like=self.a)
        self.p_d = unit.prepare(self.d)
        # A unit whose differences depend on a frame's adaptation takes them all at the
        # denoised frame's (VisibilityEnergy.anchored); the others are used as they are.
        anchored = getattr(unit, "anchored", None)
        self.unit = unit = anchored(self.p_d) if anchored is not None else unit
        self.p_a, self.p_b = unit.prepare(self.a), unit.prepare(self.b)
        self.p_y = unit.prepare(self.y)
        self.q_noise = self.noise_factor * _energy(unit.difference(self.p_a, self.p_b))
        self.q_removed = _energy(unit.difference(self.p_y, self.p_d))

    def to_unit(self, energy: float) -> float:
        return self.unit.error(energy, self.p_d)

    def noise(self) -> float:
        return self.to_unit(self.q_noise)

    def bias_energy(self) -> float:
        return max(self.q_removed - self.q_noise, 0.0)


def noise_error(half_a, half_b, *, unit: EnergyUnit, reference=None, spp_a=1, spp_b=1) -> float:
    """The error of the raw combination ``y`` of the halves, in the unit.

    Relative to ``reference`` (default ``y`` itself), ``sqrt(N_a N_b / N^2 · Q(a - b))`` in the
    unit's normalisation.
    """
    a = check_rgb(half_a, name="half_a")
    b = check_rgb(half_b, name="half_b", like=a)
    n_a, n_b = _check_spp(spp_a, spp_b)
    y = (n_a * a.astype(np.float64) + n_b * b) / (n_a + n_b)
    ref = unit.prepare(y if reference is None else check_rgb(reference, name="reference", like=a))
    q = n_a * n_b / (n_a + n_b) ** 2 * _energy(unit.difference(unit.prepare(a), unit.prepare(b)))
    return unit.error(q, ref)


def bias_error(half_a, half_b, *, unit: EnergyUnit, denoised, spp_a=1, spp_b=1) -> DenoisedError:
    """What the denoiser removed beyond the noise level: ``sqrt(max(Q(y - d) - Q(n), 0))``.

    No denoiser calls. A lower bound on the denoised error (it misses the noise let through).
    """
    h = _Halves(half_a, half_b, denoised, unit=unit, spp_a=spp_a, spp_b=spp_b)
    bias = h.to_unit(h.bias_energy())
    return DenoisedError("bias", bias, None, bias, h.noise(), 0, 0.0)


def half_buffer_error(
    denoiser: Denoiser,
    half_a,
    half_b,
    *,
    unit: EnergyUnit,
    denoised,
    albedo=None,
    normal=None,
    spp_a=1,
    spp_b=1,
    with_bias: bool = True,
    denoised_a=None,
) -> DenoisedError:
    """The denoised halves' difference, scaled to ``y``, plus (``with_bias``) the bias term.

    ``variance = sqrt(N_a N_b / N^2 · Q(f(a) - f(b)))``; ``error = sqrt(variance^2 + bias^2)``
    with :func:`bias_error`'s bias, or the variance alone. ``denoised_a`` reuses an ``f(a)``
    made earlier (the previous frame's, with the doubling schedule), saving one call.
    """
    h = _Halves(half_a, half_b, denoised, unit=unit, spp_a=spp_a, spp_b=spp_b)
    t0 = time.perf_counter()
    calls = 1
    if denoised_a is None:
        denoised_a = denoiser.denoise(h.a, albedo=albedo, normal=normal)
        calls = 2
    else:
        denoised_a = check_rgb(denoised_a, name="denoised_a", like=h.a)
    denoised_b = denoiser.denoise(h.b, albedo=albedo, normal=normal)
    seconds = time.perf_counter() - t0
    unit = h.unit
    q_var = h.noise_factor * _energy(
        unit.difference(unit.prepare(denoised_a), unit.prepare(denoised_b))
    )
    q_bias = h.bias_energy() if with_bias else 0.0
    variance = h.to_unit(q_var)
    bias = h.to_unit(q_bias) if with_bias else None
    return DenoisedError(
        "half_buffer",
        h.to_unit(q_var + q_bias),
        variance,
        bias,
        h.noise(),
        calls,
        seconds,
        (("with_bias", with_bias),),
    )


def sure_error(
    denoiser: Denoiser,
    half_a,
    half_b,
    *,
    unit: EnergyUnit,
    denoised,
    albedo=None,
    normal=None,
    spp_a=1,
    spp_b=1,
    probes: int = 2,
    epsilon: float = 0.5,
    antithetic: bool = False,
    seed: int = 0,
    tile_px: int | None = None,
) -> DenoisedError:
    """Monte Carlo SURE of ``d = f(y)`` with the denoiser as a black box (module docstring).

    ``Q(d - x) ≈ Q(d - y) - Q(n) + (2 / P) Σ_p <f(y + ε b_p) - f(y), b_p> / ε`` (Stein 1981;
    Ramani et al. 2008, eq. (10)), floored at 0. ``probes`` denoiser calls (twice as many with
    ``antithetic``); ``epsilon`` scales the probe against the noise (1 = the noise's own size).
    The defaults are the benchmark's choice: 2, 4 and 8 probes at 0.5 gave the same spread of
    estimate/true on the suite, and 0.5 was closer than 1 (``benchmarks/RESULTS.md``).

    With ``tile_px`` (and a unit with ``difference_image``), every term is also split by region:
    the same sums over the pixels of each region, which the region map shows.
    """
    if isinstance(probes, bool) or not isinstance(probes, int) or probes < 1:
        raise ValueError(f"probes must be a positive integer, got {probes!r}")
    if not (isinstance(epsilon, (int, float)) and 0 < epsilon <= 1):
        raise ValueError(f"epsilon must be in (0, 1] (a fraction of the noise), got {epsilon!r}")
    h = _Halves(half_a, half_b, denoised, unit=unit, spp_a=spp_a, spp_b=spp_b)
    unit = h.unit
    rng = np.random.default_rng(seed)
    spread = (h.a - h.b) * np.float32(math.sqrt(h.noise_factor))
    t_denoise, divergence = 0.0, 0.0
    split = tile_px is not None
    if split:
        image_of = unit.difference_image
        per_pixel = np.square(image_of(h.p_y, h.p_d)) - h.noise_factor * np.square(
            image_of(h.p_a, h.p_b)
        )
    for _ in range(probes):
        # One sign per pixel for all channels keeps the colour covariance of each pixel's noise.
        signs = rng.choice(np.array([-1.0, 1.0], np.float32), size=h.a.shape[:2] + (1,))
        probe = signs * spread
        t0 = time.perf_counter()
        plus = denoiser.denoise(np.maximum(h.y + epsilon * probe, 0), albedo=albedo, normal=normal)
        if antithetic:
            minus = denoiser.denoise(
                np.maximum(h.y - epsilon * probe, 0), albedo=albedo, normal=normal
            )
        t_denoise += time.perf_counter() - t0
        p_seen = unit.prepare(np.maximum(h.y + probe, 0))
        seen = unit.difference(p_seen, h.p_y)
        p_plus = unit.prepare(plus)
        if antithetic:
            p_base, scale = unit.prepare(minus), 1 / (2 * epsilon)
        else:
            p_base, scale = h.p_d, 1 / epsilon
        divergence += _inner(unit.difference(p_plus, p_base), seen) * scale
        if split:
            per_pixel += (2 * scale / probes) * (image_of(p_plus, p_base) * image_of(p_seen, h.p_y))
    divergence /= probes
    q = h.q_removed - h.q_noise + 2 * divergence
    tiles = None
    if split:
        pooled = metric_core.pool_tiles(per_pixel, tile_px=tile_px)
        tiles = unit.tile_error(pooled, h.p_d)
    calls = probes * (2 if antithetic else 1)
    return DenoisedError(
        "sure",
        h.to_unit(q),
        None,
        None,
        h.noise(),
        calls,
        t_denoise,
        (
            ("probes", probes),
            ("epsilon", float(epsilon)),
            ("antithetic", bool(antithetic)),
            ("seed", repr(seed)),
        ),
        tiles,
    )


#: The estimators by name (what a ``denoise_estimator`` setting may select).
ESTIMATORS = {"sure": sure_error, "half_buffer": half_buffer_error, "bias": bias_error}
