"""castleCSF as ColorVideoVDP reads it: interpolation in a table of log sensitivity.

castleCSF [Ashraf2024] gives the contrast sensitivity ``S`` (1 / threshold contrast) of
each colour channel as a function of spatial frequency, temporal frequency, background
luminance and stimulus area. ColorVideoVDP does not evaluate the model per pixel; it reads a
table made from it, ``csf_lut_weber_fixed_size.json`` (shipped in ``data/``, cvvdp 0.5.7, MIT):
``log10 S`` at 32 background luminances ``L`` (0.005-10000 cd/m^2, evenly spaced in ``log10 L``)
and 32 spatial frequencies ``rho`` (0.1-64 cycles/deg, evenly spaced in ``log10 rho``), for a
fixed stimulus size, per channel (achromatic, red-green, yellow-violet; sustained, 0 Hz, which
is all a still image has).

The reading ([Mantiuk2024], Sect. 3, contrast sensitivity; cvvdp 0.5.7
``castleCSF.sensitivity``). The table and its interpolation are cvvdp 0.5.7 code: no formula of
castleCSF [Ashraf2024] is evaluated here, only the values it put in the table.

1. along frequency, for each table luminance: linear in ``log10 rho``, from the two nearest
   table frequencies, *extrapolated* linearly beyond the table's ends (a band above 64
   cycles/deg, ppd > 128, continues the last slope; cvvdp 0.5.7 ``interp.batch_interp1d``);
2. along luminance, at each pixel's ``log10 L_bkg``: linear between the two nearest table
   luminances, *clamped* to the table's ends (cvvdp 0.5.7 ``interp.interp1q``);
3. ``S = 10^(log10 S) * 10^(sensitivity_correction / 20)`` (the calibrated gain in dB; cvvdp
   0.5.7 ``process_block_of_frames``).

References
----------
[Ashraf2024], [Mantiuk2024] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .parameters import read_data

LUT_FILE = "csf_lut_weber_fixed_size.json"
#: The sustained (0 Hz) tables of the three channels, in the model's channel order.
LUT_FIELDS = ("o0_c1", "o0_c2", "o0_c3")


@dataclass(frozen=True, eq=False)
class CSFTable:
    """The castleCSF look-up table of the sustained channels.

    Attributes
    ----------
    log_luminance : ndarray
        log10 background luminance of the rows, cd/m^2 (32, evenly spaced).
    log_frequency : ndarray
        log10 spatial frequency of the columns, cycles/deg (32, increasing).
    log_sensitivity : ndarray
        3 x 32 x 32 log10 sensitivity: channel, luminance, frequency.
    """

    log_luminance: np.ndarray
    log_frequency: np.ndarray
    log_sensitivity: np.ndarray

    def at_frequency(self, rho_cpd: float) -> np.ndarray:
        """Step 1: 3 x 32 log10 sensitivity at ``rho_cpd`` for every table luminance.

        Linear in ``log10 rho`` from the two nearest columns, extrapolated past the ends (cvvdp
        0.5.7 ``interp.batch_interp1d``).
        """
        x = np.log10(np.float64(rho_cpd))
        xp = self.log_frequency
        i = int(np.clip(np.searchsorted(xp, x) - 1, 0, xp.size - 2))
        t = (x - xp[i]) / (xp[i + 1] - xp[i])  # outside [0, 1] where extrapolated
        s = self.log_sensitivity
        return s[:, :, i] + (s[:, :, i + 1] - s[:, :, i]) * t

    def luminance_index(self, log_bkg: np.ndarray) -> tuple:
        """Step 2's position: lower row and weight of each ``log10 L_bkg`` (the upper row is
        the next, or the last row itself at the table's top, where the weight is 0).

        The table's rows are evenly spaced in ``log10 L``; the position is clamped to them (cvvdp
        0.5.7 ``interp.get_interpolants_quick``). The rows are int32: 32 rows need no more, and
        the per-pixel index takes half the memory of a pointer-sized one.
        """
        x0, x1 = self.log_luminance[0], self.log_luminance[-1]
        n = self.log_luminance.size
        pos = np.asarray((log_bkg - np.float32(x0)) * np.float32((n - 1) / (x1 - x0)))
        np.clip(pos, np.float32(0), np.float32(n - 1), out=pos)
        lo = pos.astype(np.int32)
        frac = pos - lo
        return lo, frac.astype(np.float32, copy=False)


@lru_cache(maxsize=1)
def table() -> CSFTable:
    """The shipped table (read once)."""
    data = read_data(LUT_FILE)
    s = np.stack([np.asarray(data[f], dtype=np.float64) for f in LUT_FIELDS])
    t = CSFTable(
        log_luminance=np.log10(np.asarray(data["L_bkg"], dtype=np.float64)),
        log_frequency=np.log10(np.asarray(data["rho"], dtype=np.float64)),
        log_sensitivity=s,
    )
    for a in (t.log_luminance, t.log_frequency, t.log_sensitivity):
        a.setflags(write=False)
    return t


def sensitivity(rho_cpd: float, log_bkg: np.ndarray, *, correction_db: float) -> np.ndarray:
    """castleCSF sensitivity of the three channels at one frequency, per background pixel.

    Parameters
    ----------
    rho_cpd : float
        Spatial frequency, cycles per degree.
    log_bkg : ndarray
        log10 background luminance, cd/m^2 (any shape; a 0-d array for the base band).
    correction_db : float
        Sensitivity correction, dB (:attr:`Parameters.sensitivity_correction_db`).

    Returns
    -------
    ndarray
        float32, shape ``(3,) + log_bkg.shape``: ``S`` of the achromatic, red-green and
        yellow-violet channels.
    """
    lut = table()
    by_lum = lut.at_frequency(rho_cpd).astype(np.float32)  # 3 x 32
    # Each row's step to the next (0 past the last row, where the position is clamped): the
    # same float32 difference the interpolation would take per pixel, taken once per row.
    step = np.zeros_like(by_lum)
    step[:, :-1] = by_lum[:, 1:] - by_lum[:, :-1]
    log_bkg = np.asarray(log_bkg, dtype=np.float32)
    lo, frac = lut.luminance_index(log_bkg)
    from ._parallel import run_all

    gain = np.float32(10.0 ** (correction_db / 20.0))
    ln10 = np.float32(np.log(10.0))
    out = np.empty((3,) + log_bkg.shape, dtype=np.float32)

    def channel(c: int) -> None:
        # Steps 2-3 (module docstring); 10^v as exp(v ln 10), which NumPy vectorises (its
        # float32 power it does not): within 1e-6 relative of 10^v.
        v = out[c, ...]  # computed in place, channel by channel (a view, also when 0-d)
        np.take(step[c], lo, out=v)
        v *= frac
        v += np.take(by_lum[c], lo)
        v *= ln10
        np.exp(v, out=v)
        v *= gain

    run_all(channel, range(3))
    return out
