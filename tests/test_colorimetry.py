"""steradian.colorimetry: exact colorimetry, the RGB model's estimate, Ra and Rf, against published values."""

from __future__ import annotations

import numpy as np
import pytest

from steradian import colorimetry as cm


@pytest.fixture(scope="module")
def chart():
    return [s for _, s in cm.colorchecker()]


# CIE 15:2004 [CIE15], table T.8.2 (colorimetric data of the fluorescent illuminants): general colour rendering
# index Ra of F2, F7 and F11, published rounded to the unit.
CIE15_RA = {"FL2": 64, "FL7": 90, "FL11": 83}


@pytest.mark.parametrize("name", sorted(CIE15_RA))
def test_ra_matches_cie15_published_values(name):
    ra, _ = cm.colour_rendering(cm.illuminant(name))
    assert abs(ra - CIE15_RA[name]) <= 1.0, (name, ra)


def test_ra_check_fails_on_a_changed_spectrum():
    # Negative control: FL11 without its 611 nm europium line (605-620 nm set to the neighbours' level) is a
    # different lamp; its Ra leaves the published value's +-1 window.
    light = cm.illuminant("FL11")
    values = light.values.copy()
    band = (light.wavelengths >= 605) & (light.wavelengths <= 620)
    values[band] = values[light.wavelengths == 600][0]
    ra, _ = cm.colour_rendering(cm.Spectrum(light.wavelengths, values))
    assert abs(ra - CIE15_RA["FL11"]) > 1.0, ra


def test_rf_is_100_for_its_own_references_and_lower_for_a_fluorescent_lamp():
    # TM-30-18 [TM30-18]: Rf = 100 when the light is its reference (Planckian below 4000 K, CIE daylight above
    # 5000 K); CIE D65 is the daylight formula at 6504 K (tabulated to 4 figures), CIE A the 2856 K Planckian.
    for name in ("A", "D65"):
        ra, rf = cm.colour_rendering(cm.illuminant(name))
        assert rf > 99.9 and ra > 99.9, (name, ra, rf)
    _, rf = cm.colour_rendering(cm.illuminant("FL2"))
    assert rf < 80, rf


# Published Rf (ANSI/IES TM-30-18 [TM30-18], whose Rf is CIE 224:2017's) of CIE F1 and F2, computed with the
# official calculators and recorded as expected values in colour-science's own tests (colour-science 0.4.7
# [colour-science], colour/quality/tests/test_cfi2017.py: CIE 224:2017's spreadsheet, files.cie.co.at/933_TC1-90.zip,
# F1 80.6 and F2 70.1 to one decimal; colour/quality/tests/test_tm3018.py: the IES TM-30-18 Excel calculator,
# media.ies.org/docs/errata/TM-30-18_tools_etc.zip, F2 70 to the unit). The spreadsheets compute the index
# independently of colour-science's code, which steradian calls.
PUBLISHED_RF = {"FL1": 80.6, "FL2": 70.1}
#: Tolerance: 0.05, the published values' rounding to 0.1, plus 0.1 for steradian evaluating the 5 nm tables at
#: 1 nm (linear between samples, colorimetry.Spectrum): colour-science on the 5 nm tables gives 80.64 and 70.12,
#: steradian's path 80.69 and 70.21 (measured; the interpolation smooths the lamps' mercury lines).
RF_TOLERANCE = 0.15


def _cie_table(name):
    import colour

    sd = colour.SDS_ILLUMINANTS[name]
    return cm.Spectrum(np.asarray(sd.wavelengths, float), np.asarray(sd.values, float))


@pytest.mark.parametrize("name", sorted(PUBLISHED_RF))
def test_rf_matches_the_published_tm30_values(name):
    _, rf = cm.colour_rendering(_cie_table(name))
    assert abs(rf - PUBLISHED_RF[name]) <= RF_TOLERANCE, (name, rf)
    if name == "FL2":
        assert abs(rf - 70) <= 0.5  # the TM-30-18 calculator's integer


def test_rf_check_fails_on_another_lamp():
    # Negative control: each lamp's Rf against the other's published value is far outside the tolerance.
    _, rf1 = cm.colour_rendering(_cie_table("FL1"))
    _, rf2 = cm.colour_rendering(_cie_table("FL2"))
    assert abs(rf1 - PUBLISHED_RF["FL2"]) > RF_TOLERANCE and abs(rf2 - PUBLISHED_RF["FL1"]) > RF_TOLERANCE


def test_ciede2000_matches_sharma_test_data():
    # Sharma, Wu and Dalal (2005) [Sharma2005], table 1, pairs 1 and 17.
    lab1 = np.array([[50.0, 2.6772, -79.7751], [50.0, 2.5, 0.0]])
    lab2 = np.array([[50.0, 0.0, -82.7485], [73.0, 25.0, -18.0]])
    assert np.allclose(cm.delta_e(lab1, lab2), [2.0425, 27.1492], atol=1e-4)


def test_film_xyz_is_the_exact_integral_of_the_piecewise_linear_spectra(chart):
    # Simpson's rule on 0.5 nm nodes against a 0.01 nm trapezoid sum of the same linear interpolants
    # (its error ~ h^2 = 1e-4 nm^2 of the second derivative: below 1e-6 relative).
    light = cm.illuminant("FL11")
    wl = np.arange(360.0, 830.0 + 1e-9, 0.01)
    f = chart[5].at(wl)[:, None] * light.at(wl)[:, None] * cm.cmfs("cie", wl)
    fine = ((f[1:] + f[:-1]) * 0.005).sum(axis=0) * cm.FILM_Y_NORMALIZATION / np.pi
    assert np.allclose(cm.film_xyz([chart[5]], light)[0], fine, rtol=1e-6)
    coarse = (f[::500] * 5.0).sum(axis=0) * cm.FILM_Y_NORMALIZATION / np.pi  # 5 nm rectangles: not exact
    assert not np.allclose(coarse, fine, rtol=1e-4)


def test_rgb_model_is_exact_under_d65_inside_the_gamut_and_not_under_fl11(chart):
    # Under D65 the channel products reproduce the colour (the reflectance's RGB was taken under D65) except
    # where the clip to [0, 1] changed it (cyan: linear R = -0.033). The scene's D65 stops at 380 nm, the
    # conversion's runs from 300 nm: that difference only, well below 0.1.
    names = [n for n, _ in cm.colorchecker()]
    de = cm.colour_errors(chart, cm.illuminant("D65"))
    inside = [i for i, n in enumerate(names) if n != "cyan"]
    assert de[inside].max() < 0.1
    assert de[names.index("cyan")] > 2.0
    fl11 = cm.colour_errors(chart, cm.illuminant("FL11"))
    assert fl11.max() > 5.0 and np.median(fl11) > 2.0


def test_mitsuba_constants_are_mitsubas():
    import mitsuba as mi

    import steradian

    steradian.set_variant("llvm_ad_spectral")
    m = np.array([np.array(mi.xyz_to_srgb(mi.Color3f(*[float(v) for v in e])), np.float64).ravel()
                  for e in np.eye(3)]).T
    assert np.allclose(m, cm.XYZ_TO_SRGB, atol=1e-6)
    assert cm.FILM_Y_NORMALIZATION == pytest.approx(float(mi.MI_CIE_Y_NORMALIZATION), rel=1e-7)
    wl = cm.grid(0.25)
    table = np.array(mi.cie1931_xyz(mi.Float(wl.astype(np.float32))), np.float64).T
    # Mitsuba's colour-matching functions are the CIE 5 nm entries, linear between them (float32 table)...
    assert np.abs(table - cm.cmfs("5nm", wl)).max() < 1e-5
    # ... not the CIE 1 nm table (up to 0.016 apart, zbar near 450 nm).
    assert np.abs(table - cm.cmfs("cie", wl)).max() > 1e-2
