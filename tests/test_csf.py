"""Contrast sensitivity functions against hand calculation from the paper's equations.

Expected values are computed here with :mod:`math`, straight from the formula quoted in each
comment, never by calling the function under test.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from metric_core import csf
from metric_core.csf import CSFS, contrast_sensitivity, get_csf

FREQS = [0.25, 0.5, 1.0, 2.0, 3.6, 6.25, 7.89, 12.0, 20.0, 30.0, 60.0]


# --- hand calculations -------------------------------------------------------------------------


def ms_hand(f: float, c: float) -> float:
    # Paper eq. (1) / Mannos & Sakrison 1974: A(f) = 2.6 (0.0192 + c f) exp(-(c f)^1.1).
    return 2.6 * (0.0192 + c * f) * math.exp(-((c * f) ** 1.1))


def daly_paper_hand(f: float) -> float:
    # Paper eq. (4) with sqrt(r) = f (r is the squared radial frequency):
    # A_D = (0.008 / f^3 + 1)^-0.2 * 1.42 f exp(-0.3 f) sqrt(1 + 0.06 exp(0.3 f)).
    return (
        (0.008 / f**3 + 1) ** -0.2
        * 1.42
        * f
        * math.exp(-0.3 * f)
        * math.sqrt(1 + 0.06 * math.exp(0.3 * f))
    )


def daly_hand(f: float, i: float, l: float, p: float = 250.0) -> float:
    # Daly 1993, the VDP CSF: S = P ((3.23 (f^2 i^2)^-0.3)^5 + 1)^-0.2
    #   * A_l eps f exp(-B_l eps f) sqrt(1 + 0.06 exp(B_l eps f)),
    # A_l = 0.801 (1 + 0.7 / l)^-0.2, B_l = 0.3 (1 + 100 / l)^0.15, eps = 0.9.
    a_l = 0.801 * (1 + 0.7 / l) ** -0.2
    b_l = 0.3 * (1 + 100 / l) ** 0.15
    eps = 0.9
    low = ((3.23 * (f**2 * i**2) ** -0.3) ** 5 + 1) ** -0.2
    return (
        p
        * low
        * a_l
        * eps
        * f
        * math.exp(-b_l * eps * f)
        * math.sqrt(1 + 0.06 * math.exp(b_l * eps * f))
    )


def ms_peak_x() -> float:
    """Where (0.0192 + x) exp(-x^1.1) peaks, x = c f: the root of 1.1 x^0.1 (0.0192 + x) = 1.

    d/dx [(0.0192 + x) e^(-x^1.1)] = e^(-x^1.1) (1 - 1.1 x^0.1 (0.0192 + x)); bisection by hand.
    """
    lo, hi = 0.1, 3.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 1.1 * mid**0.1 * (0.0192 + mid) < 1:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --- values ------------------------------------------------------------------------------------


@pytest.mark.parametrize("c", [0.144, 0.114])
@pytest.mark.parametrize("f", FREQS + [0.0])
def test_mannos_sakrison_matches_equation_1(f, c):
    assert csf.mannos_sakrison(f, c=c) == pytest.approx(ms_hand(f, c), rel=1e-12)


def test_mannos_sakrison_default_is_the_printed_constant():
    # The paper prints 0.144 in eq. (1); the default reproduces the paper as written.
    assert csf.MANNOS_SAKRISON_C_PAPER == 0.144
    assert csf.MANNOS_SAKRISON_C_1974 == 0.114
    assert csf.mannos_sakrison(5.0) == pytest.approx(ms_hand(5.0, 0.144), rel=1e-12)


def test_mannos_sakrison_at_zero_is_the_dc_term():
    # A(0) = 2.6 * 0.0192 = 0.04992: eq. (1) does not vanish at DC.
    assert csf.mannos_sakrison(0.0) == pytest.approx(0.04992, rel=1e-12)


@pytest.mark.parametrize("c, f_peak", [(0.114, 7.89), (0.144, 6.25)])
def test_mannos_sakrison_peak(c, f_peak):
    # Mannos & Sakrison 1974: with 0.114 the CSF peaks at 0.981 near 7.9 cycles/deg; with 0.144 the same height
    # at about 6.25 cycles/deg. The peak is at x*/c with x* from the derivative (ms_peak_x).
    x = ms_peak_x()
    assert x / c == pytest.approx(f_peak, abs=0.01)
    assert ms_hand(x / c, c) == pytest.approx(0.981, abs=5e-4)
    # The function under test: its value there, and its maximum over a fine grid.
    f = np.linspace(0.05, 40.0, 200_001)
    s = csf.mannos_sakrison(f, c=c)
    assert float(f[np.argmax(s)]) == pytest.approx(x / c, abs=1e-3)
    assert float(s.max()) == pytest.approx(0.981, abs=5e-4)
    assert float(csf.mannos_sakrison(x / c, c=c)) == pytest.approx(float(s.max()), rel=1e-9)


@pytest.mark.parametrize("f", FREQS)
def test_daly_paper_matches_equation_4(f):
    assert csf.daly_paper(f) == pytest.approx(daly_paper_hand(f), rel=1e-12)


def test_daly_paper_is_zero_at_dc():
    # The low-frequency factor (0.008 / f^3 + 1)^-0.2 -> 0 as f -> 0.
    assert float(csf.daly_paper(0.0)) == 0.0
    assert float(csf.daly_paper(1e-4)) == pytest.approx(daly_paper_hand(1e-4), rel=1e-9)


def test_daly_paper_peak():
    # Rushmeier et al. 1995: eq. (4) peaks near 3.6 cycles/deg (Daly's general form near 3.4).
    f = np.linspace(0.5, 10.0, 95_001)
    s = csf.daly_paper(f)
    f_peak = float(f[np.argmax(s)])
    assert f_peak == pytest.approx(3.6, abs=0.05)
    assert float(s.max()) == pytest.approx(daly_paper_hand(f_peak), rel=1e-9)


@pytest.mark.parametrize("f", FREQS)
def test_daly_general_at_35_deg_50_cd(f):
    value = csf.daly(f, image_deg=35, adaptation_cd_m2=50)
    assert value == pytest.approx(daly_hand(f, 35.0, 50.0), rel=1e-12)


@pytest.mark.parametrize("i, l", [(10.0, 5.0), (35.0, 500.0), (60.0, 0.5)])
def test_daly_general_other_conditions(i, l):
    for f in (0.5, 3.0, 15.0):
        value = csf.daly(f, image_deg=i, adaptation_cd_m2=l, peak_gain=1.0)
        assert value == pytest.approx(daly_hand(f, i, l, p=1.0), rel=1e-12)


def test_daly_low_frequency_term_at_35_deg_is_equation_4s():
    # Daly 1993: at i = 35 deg Daly's low-frequency term ((3.23 (f^2 i^2)^-0.3)^5 + 1)^-0.2
    # = (3.23^5 / 35^3 / f^3 + 1)^-0.2 = (0.00826 / f^3 + 1)^-0.2, the paper's
    # (0.008 / r^1.5 + 1)^-0.2 with r = f^2. The ratio of daly at i = 35 to daly at a huge image
    # (whose low-frequency term is 1) isolates that term in the function under test.
    assert 3.23**5 / 35**3 == pytest.approx(0.008, rel=0.04)
    f = np.array([0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0])
    low = csf.daly(f, image_deg=35, adaptation_cd_m2=50) / csf.daly(
        f, image_deg=1e6, adaptation_cd_m2=50
    )
    exact = np.array([(3.23**5 / 35**3 / x**3 + 1) ** -0.2 for x in f])
    paper = np.array([(0.008 / x**3 + 1) ** -0.2 for x in f])
    np.testing.assert_allclose(low, exact, rtol=1e-9)
    np.testing.assert_allclose(low, paper, rtol=0.01)  # 0.00826 vs 0.008: <= 0.7% apart


def test_daly_general_has_about_half_the_scale_of_equation_4():
    # Daly 1993: Daly's general formula (without P) gives about half eq. (4)'s scale, peak near
    # 3.4 cycles/deg vs 3.6.
    f = np.linspace(0.5, 10.0, 95_001)
    general = csf.daly(f, image_deg=35, adaptation_cd_m2=50, peak_gain=1.0)
    assert float(f[np.argmax(general)]) == pytest.approx(3.4, abs=0.05)
    assert 0.4 < general.max() / csf.daly_paper(f).max() < 0.6


# --- oblique effect ----------------------------------------------------------------------------


def test_daly_orientation_factor_by_hand():
    # r_theta = (1 - ob)/2 cos(4 theta) + (1 + ob)/2, ob = 0.78: 1 on the axes, 0.78 on diagonals.
    theta = np.array([0.0, np.pi / 8, np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi, -np.pi / 2])
    expected = [(1 - 0.78) / 2 * math.cos(4 * t) + (1 + 0.78) / 2 for t in theta]
    np.testing.assert_allclose(csf.daly_orientation_factor(theta), expected, rtol=1e-12)
    assert csf.daly_orientation_factor(np.pi / 4) == pytest.approx(0.78)


def test_oblique_csf_equal_on_all_axes():
    axes = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2])
    for f in (1.0, 5.0, 20.0):
        values = csf.mannos_sakrison_oblique(f, axes)
        np.testing.assert_allclose(values, ms_hand(f, 0.114), rtol=1e-12)


@pytest.mark.parametrize("f", [12.0, 20.0, 30.0])
def test_oblique_csf_lower_on_diagonals_at_high_frequency(f):
    diagonals = np.array([np.pi / 4, 3 * np.pi / 4, -np.pi / 4, -3 * np.pi / 4])
    values = csf.mannos_sakrison_oblique(f, diagonals)
    # Hand: the diagonal is Mannos-Sakrison (0.114) evaluated at f / 0.78.
    np.testing.assert_allclose(values, ms_hand(f / 0.78, 0.114), rtol=1e-12)
    assert np.all(values < ms_hand(f, 0.114))


def test_oblique_csf_is_lowest_on_the_diagonal():
    theta = np.linspace(0, np.pi / 2, 91)
    values = csf.mannos_sakrison_oblique(20.0, theta)
    assert int(np.argmin(values)) == 45  # pi / 4
    assert int(np.argmax(values)) in (0, 90)


# --- registry ----------------------------------------------------------------------------------


def test_registry_names_and_metadata():
    assert set(CSFS) == {
        "mannos_sakrison_paper",
        "mannos_sakrison_1974",
        "daly_paper",
        "daly",
        "mannos_sakrison_oblique",
    }
    for name, entry in CSFS.items():
        assert entry.name == name
        assert entry.source
    assert not CSFS["mannos_sakrison_oblique"].isotropic
    assert "standing in for" in CSFS["mannos_sakrison_oblique"].source
    assert "spline" not in CSFS["mannos_sakrison_oblique"].source


@pytest.mark.parametrize("spelling", ["daly_paper", "DALY_PAPER", "Daly_Paper"])
def test_registry_lookup_is_case_insensitive(spelling):
    assert get_csf(spelling) is CSFS["daly_paper"]
    assert contrast_sensitivity(3.0, method=spelling) == pytest.approx(daly_paper_hand(3.0))


def test_registry_dispatch_matches_each_function():
    f = np.array([0.5, 3.0, 10.0])
    np.testing.assert_allclose(
        contrast_sensitivity(f, method="mannos_sakrison_paper"), [ms_hand(x, 0.144) for x in f]
    )
    np.testing.assert_allclose(
        contrast_sensitivity(f, method="Mannos_Sakrison_1974"), [ms_hand(x, 0.114) for x in f]
    )
    np.testing.assert_allclose(
        contrast_sensitivity(f, method="daly", image_deg=20, adaptation_cd_m2=100),
        [daly_hand(x, 20.0, 100.0) for x in f],
    )
    np.testing.assert_allclose(
        contrast_sensitivity(f, method="mannos_sakrison_oblique", theta_rad=np.pi / 4),
        [ms_hand(x / 0.78, 0.114) for x in f],
    )


def test_registry_unknown_name_lists_valid_and_closest():
    with pytest.raises(
        ValueError,
        match=r"unknown CSF 'daly_papr'; did you mean 'daly_paper'\? "
        r"\(valid: mannos_sakrison_paper, mannos_sakrison_1974, daly_paper, daly, "
        r"mannos_sakrison_oblique\)",
    ):
        get_csf("daly_papr")
    with pytest.raises(ValueError, match=r"did you mean 'mannos_sakrison_1974'"):
        contrast_sensitivity(1.0, method="MANNOS_SAKRISON_1947")


def test_registry_unknown_name_without_close_match():
    with pytest.raises(ValueError, match=r"^unknown CSF 'zzz' \(valid: ") as info:
        get_csf("zzz")
    assert "did you mean" not in str(info.value)


def test_registry_name_must_be_a_string():
    with pytest.raises(TypeError, match=r"CSF must be a name \(str\), got int"):
        get_csf(3)


# --- shapes and non-finite input ---------------------------------------------------------------

FUNCTIONS = {
    "mannos_sakrison": lambda f: csf.mannos_sakrison(f),
    "daly_paper": csf.daly_paper,
    "daly": lambda f: csf.daly(f, image_deg=35, adaptation_cd_m2=50),
    "oblique": lambda f: csf.mannos_sakrison_oblique(f, 0.3),
}


@pytest.mark.parametrize("name", FUNCTIONS)
@pytest.mark.parametrize("shape", [(), (5,), (3, 4), (2, 3, 4)])
def test_n_dimensional_input_keeps_its_shape(name, shape):
    fn = FUNCTIONS[name]
    f = np.random.default_rng(7).uniform(0.1, 30.0, size=shape)
    out = np.asarray(fn(f))
    assert out.shape == shape
    expected = [float(fn(float(x))) for x in f.ravel()]
    np.testing.assert_allclose(out.ravel(), expected, rtol=1e-12)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_list_input(name):
    out = FUNCTIONS[name]([1.0, 2.0])
    assert np.asarray(out).shape == (2,)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_nan_in_nan_out_without_error(name):
    # The colour-science habit: NaN input gives NaN output, never an exception, and does not
    # touch its neighbours. NaN arithmetic raises no floating-point warning either.
    fn = FUNCTIONS[name]
    f = np.array([1.0, np.nan, 4.0, np.nan, 0.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = fn(f)
    assert np.isnan(out[[1, 3]]).all()
    np.testing.assert_allclose(out[[0, 2, 4]], [float(fn(x)) for x in (1.0, 4.0, 0.5)])
    assert np.isnan(fn(np.nan))


@pytest.mark.parametrize("name", FUNCTIONS)
def test_infinite_input_does_not_raise(name):
    # +-inf is no frequency. The functions do not raise (numpy may warn about inf * 0); the entry
    # is NaN or 0 (the limit at +inf), never a finite non-zero, and its neighbours are unaffected.
    fn = FUNCTIONS[name]
    f = np.array([2.0, np.inf, 3.0, -np.inf])
    with np.errstate(all="ignore"):
        out = fn(f)
    assert out.shape == (4,)
    for v in out[[1, 3]]:
        assert np.isnan(v) or v == 0
    np.testing.assert_allclose(out[[0, 2]], [float(fn(2.0)), float(fn(3.0))])
