"""Photometry: lux, candela and lumen from steradian's radiometric figures.

Public API
----------
- :data:`K_M`: the maximum luminous efficacy of photopic vision, 683 lm/W
  (CIE S 010/E:2004 [CIES010]; the SI definition of the candela fixes
  683 lm/W at 540 THz, about 555 nm), from ``colour.constants.CONSTANT_K_M``
  [colour-science].
- :data:`PHOTOMETRIC`: radiometric quantity -> photometric quantity
  (irradiance -> illuminance, intensity -> luminous_intensity,
  flux -> luminous_flux, radiance -> luminance); units in
  :data:`steradian.spectral.UNITS` (lx, cd, lm, cd m^-2).
- :func:`wavelength_grid`: the 1 nm grid 360..830 nm on which spectral
  variants integrate (the CIE tables' own grid and Mitsuba's CIE range).
- :func:`v_lambda`: the CIE 1924 photopic luminous efficiency V(lambda)
  [CIE1924] on that grid, from colour-science [colour-science]
  (``SDS_LEFS_PHOTOPIC``).
- :func:`luminous_from_spectrum`: ``683 * sum V(lambda) S(lambda) dlambda``
  for values on the grid (spectral variants).
- :func:`luminous_from_color`: ``683 * (w . C)`` for RGB/mono figures.
- :func:`assumption`: the one-line statement of the weighting used, for
  headers and documents.

Applying this weighting to Mitsuba's outputs (spectra on the grid, rendered
films) and naming the output channels is :mod:`steradian.spectral`.

Weighting per variant
---------------------
- Spectral variants: exact, ``X_v = K_m integral V(lambda) X_e,lambda dlambda``
  (CIE 15:2004 [CIE15]; CIE S 010/E:2004 [CIES010]), the spectral figure evaluated at every
  1 nm of 360..830 nm (a Riemann sum on the CIE grid).
- RGB variants: an assumption. Mitsuba's RGB channels carry no wavelengths;
  steradian reads a triple (R, G, B) in linear Rec.709/sRGB primaries and
  takes its luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` (ITU-R BT.709-6
  [BT709], the second row of the RGB->XYZ matrix) as W of 555 nm-equivalent
  radiation: ``X_v = 683 Y``. So RGB (1, 1, 1) W reads 683 lm.
- Mono variants: the single channel is taken as that luminance, ``X_v = 683 Y``.

References (docs/references.md)
-------------------------------
- [CIE15] CIE 15:2004, Colorimetry, 3rd ed., 2004.
- [CIES010] CIE S 010/E:2004, Photometry: the CIE system of physical
  photometry, 2004.
- [CIE1924] The CIE 1924 photopic luminous efficiency function V(lambda).
- [BT709] Recommendation ITU-R BT.709-6, Parameter values for the HDTV
  standards for production and international programme exchange, 2015.
- [colour-science] Colour Developers, Colour (colour-science), version 0.4.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

__all__ = ["GRID_MAX_NM", "GRID_MIN_NM", "GRID_STEP_NM", "K_M", "PHOTOMETRIC", "assumption", "k_m",
           "luminaire_notes", "luminance_weights", "luminous_from_color", "luminous_from_spectrum", "v_lambda",
           "wavelength_grid"]

#: radiometric quantity -> photometric quantity (units in steradian.spectral.UNITS).
PHOTOMETRIC = {
    "irradiance": "illuminance",
    "intensity": "luminous_intensity",
    "flux": "luminous_flux",
    "radiance": "luminance",
}

#: Spacing of :func:`wavelength_grid`, nm.
GRID_STEP_NM = 1.0
GRID_MIN_NM = 360.0
GRID_MAX_NM = 830.0


def _colour():
    with warnings.catch_warnings():  # colour-science warns that SciPy is absent; not needed here
        warnings.simplefilter("ignore")
        import colour
    return colour


@functools.lru_cache(maxsize=None)
def _k_m() -> float:
    return float(_colour().constants.CONSTANT_K_M)


K_M = 683.0  # lm/W; checked against colour-science in :func:`k_m`


def k_m() -> float:
    """K_m in lm/W from colour-science (683)."""
    return _k_m()


def wavelength_grid() -> np.ndarray:
    """360, 361, ..., 830 nm (471 values)."""
    return np.arange(GRID_MIN_NM, GRID_MAX_NM + 0.5 * GRID_STEP_NM, GRID_STEP_NM)


@functools.lru_cache(maxsize=None)
def _v_table() -> tuple[np.ndarray, np.ndarray]:
    sd = _colour().colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"]
    return np.asarray(sd.wavelengths, dtype=np.float64), np.asarray(sd.values, dtype=np.float64)


def v_lambda(wavelengths: np.ndarray | None = None) -> np.ndarray:
    """CIE 1924 V(lambda) [CIE1924] (dimensionless, peak 1 at 555 nm); linear
    interpolation of the 1 nm table, 0 outside 360..830 nm."""
    wl, v = _v_table()
    if wavelengths is None:
        wavelengths = wavelength_grid()
    return np.interp(np.asarray(wavelengths, dtype=np.float64), wl, v, left=0.0, right=0.0)


@functools.lru_cache(maxsize=None)
def luminance_weights() -> np.ndarray:
    """(0.2126, 0.7152, 0.0722): the Y row of colour-science's [colour-science]
    sRGB RGB->XYZ matrix (ITU-R BT.709 [BT709] primaries, D65 white)."""
    return np.asarray(_colour().RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ[1], dtype=np.float64)


def luminous_from_spectrum(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """``683 * sum_lambda V(lambda) values(lambda) * 1 nm`` along ``axis``,
    for spectral densities (per nm) sampled on :func:`wavelength_grid`."""
    values = np.asarray(values, dtype=np.float64)
    v = v_lambda()
    if values.shape[axis] != v.size:
        raise ValueError(f"expected {v.size} values on the 360..830 nm grid along axis {axis}, "
                         f"got {values.shape[axis]}")
    return k_m() * np.tensordot(np.moveaxis(values, axis, -1), v, axes=([-1], [0])) * GRID_STEP_NM


def luminous_from_color(values: np.ndarray) -> np.ndarray:
    """``683 * Y`` for (..., 3) linear Rec.709 RGB or (..., 1) mono figures;
    returns (..., 1)."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape[-1] == 3:
        y = values @ luminance_weights()
    elif values.shape[-1] == 1:
        y = values[..., 0]
    else:
        raise ValueError(f"expected 1 (mono) or 3 (RGB) channels, got {values.shape[-1]}")
    return (k_m() * y)[..., None]


def assumption(variant: str) -> str:
    """One line stating how ``variant``'s figures were weighted."""
    if "spectral" in variant:
        return "photometric: 683 lm/W x CIE 1924 V(lambda), integrated at 1 nm over 360-830 nm"
    if "mono" in variant:
        return "photometric: 683 lm/W x the mono channel, read as luminance (an assumption: no wavelengths)"
    return ("photometric: 683 lm/W x Rec.709/sRGB luminance 0.2126 R + 0.7152 G + 0.0722 B "
            "(an assumption: RGB channels carry no wavelengths)")


def luminaire_notes(scene) -> list[str]:
    """The units statement of every emitter that carries one, each once: the ``photometric``
    emitter's ``conversion_note`` (candela -> W sr^-1 through K_m = 683 lm/W). Outputs of a
    scene with luminaires carry these in their header (``luminaire_units``)."""
    notes: list[str] = []
    for emitter in scene.emitters():
        note = getattr(emitter, "conversion_note", None)
        if isinstance(note, str) and note and note not in notes:
            notes.append(note)
    return notes
