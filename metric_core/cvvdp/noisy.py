"""A reference known only up to noise: the masker without the noise's own energy.

ColorVideoVDP masks a band's difference by the contrast the *reference* has there (mutual
masking, ``min(|T|, |R|)``; [Mantiuk2024, Sect. 3]). A progressive renderer
has no converged image to judge its frame against, only the frame itself, whose Monte Carlo
noise is contrast too: in a band where noise dominates, the frame "masks" that noise by its own
noise, so a pair (frame + noise sample, frame) scores too well (optimistic by 0.1-0.3 JOD at 8-9
JOD on the benchmark suite, ``benchmarks/RESULTS.md``, "The stop reads JOD").

:func:`prepare_noisy` prepares such a frame as the reference with its masking contrast deflated
by the noise's expected local energy: per band and channel,
``|R| <- sqrt(max(R^2 - G_sigma[(N_w)^2], 0))``, where ``N_w`` is the CSF-weighted contrast of a
noise sample with the frame's own noise statistics and ``G_sigma`` a Gaussian mean over
``sigma_px`` samples of the band (the expectation of the noise's energy there, as in a
spectral-subtraction denoiser, [Boll1979]). Everything else of the prepared reference (its
CSF sensitivity, its contrast for the difference) is the frame's own.

References
----------
[Mantiuk2024], [Boll1979] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import _parallel, masking
from .model import ContrastPyramid, JodModel, PreparedReference

#: Width of the local mean of the noise's energy, in samples of each band (chosen by
#: measurement: 1, 2 and 4 give the same bias within 0.01 JOD on the suite).
NOISE_SIGMA_PX = 2.0


def prepare_noisy(
    model: JodModel, frame, noisy, *, sigma_px: float = NOISE_SIGMA_PX
) -> PreparedReference:
    """``frame`` prepared as a reference whose masker leaves out the noise of ``noisy``.

    Parameters
    ----------
    model : JodModel
    frame : array_like
        The noisy reference (H x W x 3 linear, non-negative), e.g. a render's current frame.
    noisy : array_like or ContrastPyramid
        ``frame`` plus an independent noise sample with the statistics of ``frame``'s own noise
        (same shape, non-negative): ``noisy - frame`` is taken as that noise. Its
        ``model.contrast(noisy)`` is taken too, so that the caller who scores ``noisy`` next
        computes it once.
    sigma_px : float
        Width of the Gaussian mean of the noise's energy, samples of each band.

    Returns
    -------
    PreparedReference
        For ``model.score(prepared, test)``.
    """
    if not sigma_px > 0:
        raise ValueError(f"sigma_px must be a positive number of samples, got {sigma_px!r}")
    import scipy.ndimage  # here: a render in another unit does not load it at start-up

    prepared = model.prepare(frame, masker=False)  # its masker is the deflated one below
    if not isinstance(noisy, ContrastPyramid):
        noisy = model.contrast(noisy)
    bands = noisy.bands
    if bands[0].shape[1:] != (prepared.height_px, prepared.width_px):
        raise ValueError(
            f"frame and noisy differ in size: {prepared.height_px}x"
            f"{prepared.width_px} against {bands[0].shape[1]}x{bands[0].shape[2]}"
        )
    deflated = [np.empty_like(r_w) for r_w in prepared.weighted]

    def deflate(task) -> None:
        # One band and channel (the Gaussian mean releases the GIL: the tasks share the cores).
        k, c = task
        r_w = prepared.weighted[k][c]
        noise_w = masking.weighted_contrast(bands[k][c], prepared.sensitivity[k][c], channel=c)
        noise_w -= r_w
        np.square(noise_w, out=noise_w)
        scipy.ndimage.gaussian_filter(noise_w, sigma_px, mode="mirror", output=noise_w)
        energy = deflated[k][c]
        np.square(r_w, out=energy)
        energy -= noise_w
        np.maximum(energy, 0, out=energy)
        np.sqrt(energy, out=energy)

    _parallel.run_all(
        deflate, [(k, c) for k, r_w in enumerate(prepared.weighted) for c in range(len(r_w))]
    )
    for energy in deflated:
        energy.setflags(write=False)
    return dataclasses.replace(prepared, weighted_abs=tuple(deflated))
