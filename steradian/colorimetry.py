"""Colorimetry without rendering: CIE XYZ, CIELAB and CIEDE2000 of reflectances under illuminants,
what an RGB model makes of them, and the colour rendering of a light (CIE 13.3 Ra, TM-30 Rf).

Everything here is float64 NumPy over tabulated spectra; no Mitsuba. colour-science
[colour-science] supplies the data and the colour-difference and colour-rendering formulas and is
imported only inside the functions that use it (its import takes about 2 s).

Public API
----------
- :class:`Spectrum`: wavelengths (nm, increasing) and values, linear between samples and zero outside
  them (Mitsuba's ``<spectrum>`` of ``wavelength:value`` pairs and its spectrum files mean the same).
- :data:`ILLUMINANTS`: the study's lights; :func:`illuminant` ``(name)``: its relative spectral
  power from colour-science's CIE tables (CIE 15 [CIE15]; LED-B3 from CIE 15:2018), 380-780 nm.
- :func:`colorchecker` ``() -> list[(name, Spectrum)]``: the 24 ColorChecker reflectances measured by
  Ohta [Ohta1997] (colour-science's ``ColorChecker N Ohta``), 380-780 nm at 5 nm.
- :func:`cmfs` ``(table)``: the CIE 1931 2-degree colour-matching functions [CIE1931] on the 1 nm
  grid 360-830 nm: ``"cie"`` the 1 nm table, ``"5nm"`` its 5 nm subset linearly interpolated (what
  Mitsuba 3.9's ``cie1931_xyz`` evaluates; :func:`steradian.spectral` callers check it).
- :func:`film_xyz` ``(reflectances, light, table)``: the CIE XYZ Mitsuba's film reports for the
  radiance R E / pi of a Lambertian reflector R under irradiance E (W m^-2 nm^-1), the exact integral
  of the piecewise-linear spectra (Simpson's rule, exact for their cubic product on each 1 nm step).
- :func:`lab` ``(xyz, white)``: CIELAB (CIE 15 [CIE15]) relative to the white ``white``;
  :func:`delta_e` ``(lab1, lab2)``: CIEDE2000 [Luo2001] [Sharma2005].
- :func:`reflectance_srgb`, :func:`emitter_srgb`: the linear sRGB a user (and Mitsuba's RGB loader)
  gives a reflectance (under D65, clipped to [0, 1]) and an emission (its XYZ); :func:`srgb_to_xyz`.
- :func:`rgb_estimate` ``(reflectances, light)``: the XYZ an RGB render makes (channel products).
- :func:`colour_errors` ``(reflectances, light)``: per reflector the CIEDE2000 an RGB model makes
  under ``light`` (the planner's figure).
- :func:`colour_rendering` ``(light) -> (Ra, Rf)``: CIE 13.3 general colour rendering index
  [CIE13-3] and ANSI/IES TM-30-18 fidelity index [TM30-18], as colour-science computes them.

Units: wavelengths in nm; an irradiance spectrum E in W m^-2 nm^-1 gives XYZ on Mitsuba's film
scale (Y = ybar-weighted mean spectral radiance, W m^-2 sr^-1 nm^-1, times MI_CIE_Y_NORMALIZATION's
scale; docs/radiometry.md); CIELAB and CIEDE2000 are dimensionless and independent of that scale.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["FILM_Y_NORMALIZATION", "ILLUMINANTS", "SRGB_TO_XYZ", "XYZ_TO_SRGB", "Spectrum", "cmfs", "colorchecker",
           "colour_errors", "colour_rendering", "delta_e", "display_srgb", "emitter_srgb", "film_xyz", "grid",
           "illuminant", "lab",
           "reflectance_srgb", "rgb_estimate", "srgb_to_xyz", "white_xyz"]

#: The study's lights: incandescent (CIE A), daylight (D65), three fluorescent lamps (CIE F2 cool white,
#: F7 broadband daylight, F11 narrow three-band; CIE 15 [CIE15]) and a phosphor white LED (CIE LED-B3).
ILLUMINANTS = ("A", "D65", "FL2", "FL7", "FL11", "LED-B3")

#: Mitsuba 3.9's XYZ -> linear sRGB matrix (``xyz_to_srgb``, src/core/spectrum.h: the sRGB primaries and
#: D65 white of IEC 61966-2-1); tests/test_colorimetry.py checks it against ``mi.xyz_to_srgb``.
XYZ_TO_SRGB = np.array([[3.240479, -1.537150, -0.498535],
                        [-0.969256, 1.875991, 0.041556],
                        [0.055648, -0.204043, 1.057311]])
SRGB_TO_XYZ = np.linalg.inv(XYZ_TO_SRGB)
#: Mitsuba 3.9's MI_CIE_Y_NORMALIZATION (1 / integral of its ybar; include/mitsuba/core/spectrum.h): the
#: film's Y of a spectral radiance S is FILM_Y_NORMALIZATION * integral ybar S d lambda.
FILM_Y_NORMALIZATION = 1.0 / 106.7502593994140625
_RANGE = (360.0, 830.0)  # nm: Mitsuba's CIE range, the colour-matching functions' table


def _colour():
    with warnings.catch_warnings():  # colour-science warns about optional packages it does not need here
        warnings.simplefilter("ignore")
        import colour
    return colour


@dataclass(frozen=True)
class Spectrum:
    """Samples of a spectrum: ``wavelengths`` (nm, strictly increasing) and ``values`` (any unit),
    linear between samples, zero outside them."""

    wavelengths: np.ndarray
    values: np.ndarray

    def at(self, wl) -> np.ndarray:
        return np.interp(np.asarray(wl, np.float64), self.wavelengths, self.values, left=0.0, right=0.0)

    def scaled(self, factor) -> "Spectrum":
        return Spectrum(self.wavelengths, self.values * factor)


def grid(step: float = 1.0) -> np.ndarray:
    """360, 360 + step, ..., 830 nm."""
    return np.linspace(*_RANGE, int(round((_RANGE[1] - _RANGE[0]) / step)) + 1)


def _sd(name_or_sd) -> Spectrum:
    sd = name_or_sd
    return Spectrum(np.asarray(sd.wavelengths, np.float64), np.asarray(sd.values, np.float64))


def illuminant(name: str) -> Spectrum:
    """Relative spectral power of a CIE illuminant (colour-science's ``SDS_ILLUMINANTS``), 380-780 nm at
    5 nm (the range of the reflectance data; CIE A and D65 are tabulated from 300 nm)."""
    if name not in ILLUMINANTS:
        raise ValueError(f"illuminant {name!r}: allowed {', '.join(ILLUMINANTS)}")
    s = _sd(_colour().SDS_ILLUMINANTS[name])
    keep = (s.wavelengths >= 380) & (s.wavelengths <= 780)
    return Spectrum(s.wavelengths[keep], s.values[keep])


def colorchecker() -> list[tuple[str, Spectrum]]:
    """The 24 ColorChecker patches (Ohta 1997 [Ohta1997]; colour-science's ``ColorChecker N Ohta``),
    in chart order (dark skin ... black), reflectance 0..1 at 380-780 nm every 5 nm."""
    data = _colour().SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    return [(name, _sd(sd)) for name, sd in data.items()]


@functools.lru_cache(maxsize=None)
def _cmf_table(table: str) -> np.ndarray:
    colour = _colour()
    cmf = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(colour.SpectralShape(*_RANGE, 1))
    values = np.asarray(cmf.values, np.float64)
    if table == "5nm":  # the 5 nm entries of the table, linear between them
        wl5 = grid(5.0)
        idx = np.searchsorted(grid(1.0), wl5)
        values = np.stack([np.interp(grid(1.0), wl5, values[idx, c]) for c in range(3)], axis=1)
    elif table != "cie":
        raise ValueError(f"colour-matching table {table!r}: allowed 'cie', '5nm'")
    values.setflags(write=False)
    return values


def cmfs(table: str = "cie", wavelengths=None) -> np.ndarray:
    """(n, 3) xbar, ybar, zbar [CIE1931] at ``wavelengths`` (default the 1 nm grid), linear between the
    1 nm entries, zero outside 360-830 nm. ``table``: ``"cie"`` (the CIE 1 nm table) or ``"5nm"``."""
    values = _cmf_table(table)
    wl = grid(1.0) if wavelengths is None else np.asarray(wavelengths, np.float64)
    return np.stack([np.interp(wl, grid(1.0), values[:, c], left=0.0, right=0.0) for c in range(3)], axis=1)


def _simpson_nodes() -> tuple[np.ndarray, np.ndarray]:
    """Nodes every 0.5 nm and Simpson weights over each 1 nm step: exact for a cubic on each step, which is
    what the product of three functions linear on each 1 nm step is (spectra sampled at whole nm)."""
    wl = grid(0.5)
    w = np.where(np.arange(wl.size) % 2 == 1, 4.0, 2.0)
    w[0] = w[-1] = 1.0
    return wl, w * (0.5 / 3.0)


def film_xyz(reflectances: list[Spectrum], light: Spectrum, table: str = "cie") -> np.ndarray:
    """(n, 3) CIE XYZ on Mitsuba's film scale of the radiance R E / pi of each Lambertian ``reflectances``
    under irradiance ``light`` (W m^-2 nm^-1): FILM_Y_NORMALIZATION / pi * integral cmf R E d lambda
    over 360-830 nm. Exact for spectra sampled at whole nm (:func:`_simpson_nodes`)."""
    wl, w = _simpson_nodes()
    weights = cmfs(table, wl) * (w * light.at(wl))[:, None] * (FILM_Y_NORMALIZATION / np.pi)
    return np.array([r.at(wl) @ weights for r in reflectances])


def white_xyz(light: Spectrum, table: str = "cie") -> np.ndarray:
    """(3,) the film XYZ of a perfect white diffuser (R = 1) under ``light``: the CIELAB white."""
    return film_xyz([Spectrum(grid(1.0), np.ones(grid(1.0).size))], light, table)[0]


def lab(xyz, white) -> np.ndarray:
    """CIELAB (CIE 15 [CIE15]) of ``xyz`` (..., 3) relative to ``white`` (3,) on the same scale."""
    colour = _colour()
    white = np.asarray(white, np.float64)
    xy = colour.XYZ_to_xy(white)
    with colour.utilities.domain_range_scale("ignore"):
        return colour.XYZ_to_Lab(np.asarray(xyz, np.float64) / white[1], xy)


def delta_e(lab1, lab2) -> np.ndarray:
    """CIEDE2000 colour difference [Luo2001] (kL = kC = kH = 1; the formulas as Sharma et al. [Sharma2005]
    test them)."""
    return np.asarray(_colour().delta_E(np.asarray(lab1, np.float64), np.asarray(lab2, np.float64),
                                        method="CIE 2000"))


def srgb_to_xyz(rgb) -> np.ndarray:
    """Linear sRGB (Mitsuba's primaries, :data:`XYZ_TO_SRGB`) -> CIE XYZ, channels last."""
    return np.asarray(rgb, np.float64) @ SRGB_TO_XYZ.T


def reflectance_srgb(reflectances: list[Spectrum]) -> np.ndarray:
    """(n, 3) linear sRGB of each reflectance as an RGB model takes it: its XYZ under D65 relative to the
    white's Y, through :data:`XYZ_TO_SRGB`, clipped to [0, 1] (so a perfect white is (1, 1, 1)).
    Mitsuba's RGB variants load a ``<spectrum>`` reflectance this way (with its own 1000-step sum and
    a warning when clipping); a user who looks up a patch's sRGB gets the same numbers."""
    d65 = _sd(_colour().SDS_ILLUMINANTS["D65"])
    xyz = film_xyz(reflectances, d65) / white_xyz(d65)[1]
    return np.clip(xyz @ XYZ_TO_SRGB.T, 0.0, 1.0)


def emitter_srgb(light: Spectrum) -> np.ndarray:
    """(3,) linear sRGB of an emission spectrum (its XYZ through :data:`XYZ_TO_SRGB`, unclipped), on the
    film's scale: what Mitsuba's RGB variants make of an emitter's ``<spectrum>``."""
    wl, w = _simpson_nodes()
    xyz = (cmfs("cie", wl) * (w * light.at(wl))[:, None]).sum(axis=0) * FILM_Y_NORMALIZATION
    return XYZ_TO_SRGB @ xyz


def rgb_estimate(reflectances: list[Spectrum], light: Spectrum) -> np.ndarray:
    """(n, 3) film XYZ an RGB render gives each Lambertian reflector under irradiance ``light``: radiance
    per channel rho_c E_c / pi (three independent bands), back to XYZ."""
    rgb = reflectance_srgb(reflectances) * emitter_srgb(light) / np.pi
    return srgb_to_xyz(rgb)


def colour_errors(reflectances: list[Spectrum], light: Spectrum) -> np.ndarray:
    """(n,) CIEDE2000 between the RGB model's colour (:func:`rgb_estimate`) and the exact colour
    (:func:`film_xyz`) of each reflector under ``light``, in CIELAB under the light's own white."""
    white = white_xyz(light)
    return delta_e(lab(rgb_estimate(reflectances, light), white), lab(film_xyz(reflectances, light), white))


def display_srgb(xyz, white) -> np.ndarray:
    """Gamma-encoded sRGB in [0, 1] for showing ``xyz`` (..., 3) seen under ``white`` on a D65 display: the
    CAT02 chromatic adaptation from the white to D65 (CIE 159 [CIE159]), then IEC 61966-2-1's transfer
    function, clipped. For pictures only; every figure judged is in CIELAB."""
    colour = _colour()
    white = np.asarray(white, np.float64)
    with colour.utilities.domain_range_scale("ignore"):
        rgb = colour.XYZ_to_sRGB(np.asarray(xyz, np.float64) / white[1], illuminant=colour.XYZ_to_xy(white),
                                 chromatic_adaptation_transform="CAT02")
    return np.clip(rgb, 0.0, 1.0)


def colour_rendering(light: Spectrum) -> tuple[float, float]:
    """(Ra, Rf) of a light's relative spectral power: the CIE 13.3 general colour rendering index
    [CIE13-3] (8 test colour samples against a Planckian or daylight reference of the same CCT) and the
    ANSI/IES TM-30-18 fidelity index [TM30-18] (99 samples in CAM02-UCS; equal to CIE 224:2017's Rf).
    Both from colour-science; the spectrum is resampled at 1 nm inside 380-780 nm."""
    colour = _colour()
    wl = np.arange(380.0, 781.0)
    sd = colour.SpectralDistribution(dict(zip(wl, light.at(wl))), name="light")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ra = float(colour.colour_rendering_index(sd))
        rf = float(colour.colour_fidelity_index(sd, method="ANSI/IES TM-30-18"))
    return ra, rf
