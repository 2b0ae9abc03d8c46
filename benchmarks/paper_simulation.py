"""The simulation's input errors and its coarser models, for the modelling-error experiment.

:func:`draw_model_error` draws the input errors of a lighting simulation that the paper lists
in its Sect. 1.2 (luminaire output and aim, surface reflectances, camera registration) from a
seeded generator; :class:`ModelError` turns one draw into the room's scene variants
(:mod:`benchmarks.scenes.room`). :func:`ambient_term` is the constant ambient term of the
coarser models (VB, B) of :mod:`benchmarks.paper_tables`.

References
----------
[Rushmeier1995], [Cohen1988] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmarks.paper_findings import SETUPS, VIEWS

#: Each luminaire's output is off by a relative amount drawn from this range, with a random sign
#: (the issue's +-20-30%; the paper: fixture data and lamp output are uncertain).
LIGHT_ERROR_FRAC = (0.20, 0.30)
#: Each surface's reflectance is scaled by U(1 - x, 1 + x) (the paper: "significant variations
#: exist in all of the surfaces due to texture, aging and dirt").
ALBEDO_ERROR_FRAC = 0.10
#: Each spot's aim is tilted by U(-x, x) degrees about x and about z ("a few degrees uncertainty
#: in the orientation of the bulb").
AIM_ERROR_DEG = 2.0
#: Each view's camera is shifted sideways by this fraction of the view's width, random sign: a
#: small misregistration of the simulated camera against the measured one (0.2-0.5% is 0.5-1.3
#: px at 256 px), the same for every set-up of a view (one camera per view).
CAMERA_ERROR_FRAC = (0.002, 0.005)
#: Seed of the modelling-error generator.
MODEL_ERROR_SEED = 1995


@dataclass(frozen=True)
class ModelError:
    """One draw of the simulation's input errors: what makes S differ from M in the paper.

    Attributes
    ----------
    seed : int
    light_scale : dict
        Set-up -> one output factor per luminaire (:data:`benchmarks.scenes.room.LUMINAIRES`).
    aim_deg : dict
        Set-up -> one (x_deg, z_deg) tilt per luminaire, or None (the uplit tubes have no aim).
    albedo_scale : dict
        Surface (:data:`benchmarks.scenes.room.ALBEDO` key) -> reflectance factor, one room.
    camera_shift_frac : dict
        View -> sideways camera shift, fraction of the view's width.
    """

    seed: int
    light_scale: dict
    aim_deg: dict
    albedo_scale: dict
    camera_shift_frac: dict

    def variant(self, setup: str, view: str, *, registered: bool = False) -> dict:
        """Scene variant keywords of the simulation of ``setup`` in ``view``.

        ``registered`` drops the camera misregistration and keeps every other error: the
        paper's warped image W, whose geometry was warped onto the measured one.
        """
        return {
            "light_scale": self.light_scale[setup],
            "aim_deg": self.aim_deg[setup],
            "albedo_scale": self.albedo_scale,
            "camera_shift_frac": 0.0 if registered else self.camera_shift_frac[view],
        }


def draw_model_error(seed: int = MODEL_ERROR_SEED) -> ModelError:
    """The simulation's input errors, drawn from ``numpy.random.default_rng(seed)``."""
    from benchmarks.scenes import room

    rng = np.random.default_rng(seed)

    def signed(lo, hi, n):
        return [float(x) for x in rng.uniform(lo, hi, n) * rng.choice([-1.0, 1.0], n)]

    light, aim = {}, {}
    for setup in SETUPS:
        n = room.LUMINAIRES[setup]
        light[setup] = [1.0 + e for e in signed(*LIGHT_ERROR_FRAC, n)]
        tilts = rng.uniform(-AIM_ERROR_DEG, AIM_ERROR_DEG, (n, 2))
        aim[setup] = (
            None if setup == "indirect_fluorescent" else [[float(a), float(b)] for a, b in tilts]
        )
    albedo = {
        k: float(rng.uniform(1 - ALBEDO_ERROR_FRAC, 1 + ALBEDO_ERROR_FRAC)) for k in room.ALBEDO
    }
    camera = dict(zip(VIEWS, signed(*CAMERA_ERROR_FRAC, len(VIEWS))))
    return ModelError(seed, light, aim, albedo, camera)


def ambient_term(unshot: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """Cohen et al.'s (1988) ambient radiance, per channel: ``mean(unshot) / (1 - mean(albedo))``.

    The light not yet propagated (``unshot``, the radiance of the last bounce computed), spread
    evenly over a closed room of mean reflectance ``rho`` and interreflected without end
    (``1 + rho + rho^2 + ... = 1 / (1 - rho)``). A pixel of albedo ``a`` then gets ``a * ambient``
    more light. Means are over the image, standing in for the paper's area-weighted means over
    the surfaces.
    """
    rho = albedo.reshape(-1, 3).mean(axis=0, dtype=np.float64)
    return (unshot.reshape(-1, 3).mean(axis=0, dtype=np.float64) / (1.0 - rho)).astype(np.float32)
