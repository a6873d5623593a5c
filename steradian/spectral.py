"""Output colour of spectral and RGB figures: what each output channel means.

steradian's measurements and ``render`` layers report linear sRGB (or one
luminous channel) whatever the variant; this module is the one home of that
conversion and of the words and units that describe it. Photometric weighting
itself (V(lambda), 683 lm/W, Rec.709 luminance) is :mod:`steradian.photometry`;
this module applies it to Mitsuba's outputs.

Public API
----------
- :func:`channel_names` ``(n_channels) -> list[str]``: the channel suffixes
  of an image or figure (``Y``; ``R, G, B``; ``R, G, B, A``; else ``chNN``).
- :func:`color_channels` ``(photometric=False) -> list[str]``: ``["Y"]`` or
  ``["R", "G", "B"]`` in the current variant.
- :func:`output_units` ``(quantity) -> str``: the unit of the output channels
  (:data:`UNITS`, per nm for radiometric figures in spectral
  variants).
- :func:`channel_meaning` ``(quantity) -> str``: one line saying exactly what
  each channel is (for headers, JSON and messages);
  :func:`render_channel_meaning` and :func:`render_photometric_assumption`:
  the same for ``steradian render`` layers.
- :func:`grid_groups`: the 1 nm grid of :func:`steradian.photometry.wavelength_grid`
  in lanes of 4 wavelengths (Mitsuba's spectral width).
- :func:`spectral_to_output` ``(spec, photometric)``: (..., 471) spectral
  densities on the grid -> (..., 3) linear sRGB or (..., 1) luminous.
- :func:`color_to_output` ``(values, photometric)``: RGB/mono figures ->
  themselves or luminous.
- :func:`film_to_luminous` ``(values)``: a rendered film's channels -> the
  luminous figure.
- :func:`to_output_color` ``(spec, wavelengths, active)``: a Dr.Jit Spectrum
  -> the film's colour (inside a plugin: identity in RGB/mono variants, linear
  sRGB in spectral ones).
- :func:`texture_params` ``(obj)``: a Mitsuba object's textures by parameter name;
  :func:`texture_spectrum` ``(texture)``: one on the 1 nm grid (spectral variants).
- :func:`colour_rendering_notes` ``(scene, emitter_id)``: the Ra and Rf of each emitter whose
  emission is spectral data (``measure --photometric``).

Spectral variants evaluate every figure at each 1 nm of 360..830 nm (exact
wavelength quadrature, so delta lights stay exact) and report linear sRGB
from the CIE 1931 functions [CIE1931] as Mitsuba's film does (``MI_CIE_Y_NORMALIZATION``):
a ybar-weighted mean spectral density, per nm, not watts integrated over
wavelength; or lumens etc. with V(lambda) (:mod:`steradian.photometry`).
The CIE 1931 functions and the XYZ->sRGB matrix are Mitsuba's own
(``mi.cie1931_xyz``, ``mi.xyz_to_srgb``), so the figures match its film.

References (docs/references.md)
-------------------------------
- [CIE1931] The CIE 1931 standard colorimetric observer (xbar, ybar, zbar),
  as tabulated in [CIE15]; here Mitsuba's own tables [Mitsuba3].
- [CIE15] CIE 15:2004, Colorimetry, 3rd ed., 2004.
- [CIE1924] The CIE 1924 photopic luminous efficiency function V(lambda).
- [JakobHanika2019] W. Jakob, J. Hanika, "A low-dimensional function space
  for efficient spectral upsampling", Computer Graphics Forum 38(2), 2019.
- [Mitsuba3] W. Jakob et al., Mitsuba 3 renderer, version 3.9.1.
- [colour-science] Colour Developers, Colour (colour-science), version 0.4.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["UNITS", "channel_meaning", "channel_names", "color_channels", "color_to_output", "colour_rendering_notes",
           "film_colour_factor", "film_to_luminous", "grid_groups", "output_units", "render_channel_meaning",
           "render_photometric_assumption", "spectral_to_output", "texture_params", "texture_spectrum",
           "to_output_color"]


#: SI units of each radiometric (and photometric) quantity steradian writes.
UNITS = {
    "radiance": "W m^-2 sr^-1",
    "irradiance": "W m^-2",
    "intensity": "W sr^-1",
    "flux": "W",
    "luminance": "cd m^-2",
    "illuminance": "lx",
    "luminous_intensity": "cd",
    "luminous_flux": "lm",
}


def _mi():
    import mitsuba as mi
    return mi


def _jit() -> bool:
    import drjit as dr
    mi = _mi()
    return dr.is_jit_v(mi.Float)


def channel_names(n_channels: int) -> list[str]:
    """Channel suffixes for an image or figure with ``n_channels`` channels."""
    if n_channels == 1:
        return ["Y"]
    if n_channels == 3:
        return ["R", "G", "B"]
    if n_channels == 4:
        return ["R", "G", "B", "A"]
    return [f"ch{i:02d}" for i in range(n_channels)]


def color_channels(photometric: bool = False) -> list[str]:
    """The output channel names in the current variant: ``Y`` (photometric or
    mono) or ``R, G, B``."""
    return channel_names(1 if photometric or _mi().is_monochromatic else 3)


def output_units(quantity: str) -> str:
    """Unit of the output channels of ``quantity`` in the current variant.

    :data:`UNITS` in RGB and mono variants and for photometric
    quantities. In spectral variants the radiometric R, G, B channels are
    Mitsuba's film colour of a spectral density S(lambda) (see
    :func:`channel_meaning`), so their unit is S's: per nm.
    """
    from . import photometry

    unit = UNITS[quantity]
    if _mi().is_spectral and quantity not in photometry.PHOTOMETRIC.values():
        return unit + " nm^-1"
    return unit


def channel_meaning(quantity: str) -> str:
    """One line saying exactly what each output channel of ``quantity`` is in
    the current variant (for headers, JSON and messages)."""
    from . import photometry

    mi = _mi()
    u = output_units(quantity)
    if quantity in photometry.PHOTOMETRIC.values():
        return f"{quantity}.Y in {u}: {photometry.assumption(mi.variant())}"
    if mi.is_spectral:
        k = 1.0 / float(mi.MI_CIE_Y_NORMALIZATION)
        return (f"{quantity}.R,G,B: linear sRGB of CIE 1931 XYZ = (1/{k:.3f} nm) x integral over 360-830 nm "
                f"of cmf(lambda) S(lambda) dlambda, as Mitsuba's film (MI_CIE_Y_NORMALIZATION), S the spectral "
                f"{quantity} in {u}: Y is a ybar-weighted mean spectral density (a flat S = 1 reads Y = 1.001), "
                f"not the wavelength-integrated {UNITS[quantity]}; --photometric integrates with "
                f"683 lm/W x V(lambda)")
    if mi.is_monochromatic:
        return f"{quantity}.Y in {u}: Mitsuba's single mono band (no wavelengths)"
    return (f"{quantity}.R,G,B in {u} each: Mitsuba's three RGB bands, computed independently "
            f"(no wavelengths; emitters given as rgb values are linear Rec.709/sRGB)")


def grid_groups():
    """Spectral variants: the 1 nm grid split into lanes of 4 wavelengths
    (Mitsuba's spectral width); the last group is padded (weight 0)."""
    from . import photometry

    grid = photometry.wavelength_grid()
    g = -(-grid.size // 4)
    padded = np.full(g * 4, grid[-1])
    padded[:grid.size] = grid
    return grid, padded.reshape(g, 4)


def _cie_xyz_on_grid() -> np.ndarray:
    """Mitsuba's CIE 1931 functions on the 1 nm grid, (471, 3) (read-only;
    built once per variant)."""
    return _cie_xyz_table(_mi().variant())


@functools.lru_cache(maxsize=None)
def _cie_xyz_table(variant: str) -> np.ndarray:
    from . import photometry

    mi = _mi()
    grid = photometry.wavelength_grid()
    if _jit():
        table = np.array(mi.cie1931_xyz(mi.Float(grid.astype(np.float32)))).T.astype(np.float64)
    else:
        table = np.array([np.array(mi.cie1931_xyz(float(w))) for w in grid], dtype=np.float64)
    table.setflags(write=False)
    return table


def _xyz_to_srgb_matrix() -> np.ndarray:
    """Mitsuba's XYZ->linear sRGB matrix, (3, 3) (read-only; built once per variant)."""
    return _xyz_to_srgb_table(_mi().variant())


@functools.lru_cache(maxsize=None)
def _xyz_to_srgb_table(variant: str) -> np.ndarray:
    mi = _mi()
    cols = []
    for e in np.eye(3):
        c = mi.xyz_to_srgb(mi.Color3f(*[float(v) for v in e]))
        cols.append(np.array(c, dtype=np.float64).reshape(-1)[:3])
    m = np.array(cols).T
    m.setflags(write=False)
    return m


def spectral_to_output(spec: np.ndarray, photometric: bool) -> np.ndarray:
    """(..., 471) spectral densities on the grid -> (..., 3) linear sRGB (as
    Mitsuba's film: XYZ = sum cmf S dlambda * MI_CIE_Y_NORMALIZATION) or
    (..., 1) luminous figures (683 V(lambda))."""
    from . import photometry

    if photometric:
        return photometry.luminous_from_spectrum(spec)[..., None]
    mi = _mi()
    xyz = spec @ _cie_xyz_on_grid() * (photometry.GRID_STEP_NM * float(mi.MI_CIE_Y_NORMALIZATION))
    return xyz @ _xyz_to_srgb_matrix().T


def film_to_luminous(values: np.ndarray) -> np.ndarray:
    """(..., C) channels of a rendered film -> (..., 1) luminous figure.

    RGB and mono variants: :func:`steradian.photometry.luminous_from_color`
    (683 x Rec.709 luminance, or 683 x the mono channel). Spectral variants:
    Mitsuba's film already integrated the spectrum against CIE 1931 ybar
    [CIE1931] (= V(lambda) [CIE1924], CIE 15:2004 [CIE15] sec. 7.1) and stored linear sRGB of
    ``XYZ * MI_CIE_Y_NORMALIZATION``; the Y row of the inverse of Mitsuba's
    own XYZ->sRGB matrix recovers Y, and ``683 * Y / MI_CIE_Y_NORMALIZATION``
    is ``683 integral ybar(lambda) S(lambda) dlambda`` (K_m from
    colour-science [colour-science]). Linear, so it may be applied to each pass.
    """
    from . import photometry

    values = np.asarray(values, dtype=np.float64)
    mi = _mi()
    if mi.is_spectral:
        y_row = np.linalg.inv(_xyz_to_srgb_matrix())[1]
        y = values[..., :3] @ y_row
        return (photometry.k_m() / float(mi.MI_CIE_Y_NORMALIZATION) * y)[..., None]
    return photometry.luminous_from_color(values)


def render_photometric_assumption() -> str:
    """One line: how ``steradian render --photometric`` weighted the film in
    the current variant (RGB/mono: :func:`steradian.photometry.assumption`)."""
    from . import photometry

    mi = _mi()
    if mi.is_spectral:
        return ("photometric: 683 lm/W x the film's CIE 1931 Y / MI_CIE_Y_NORMALIZATION = 683 x integral of "
                "ybar(lambda) S(lambda) over 360-830 nm (ybar = CIE 1924 V(lambda); Mitsuba's wavelength sampling)")
    return photometry.assumption(mi.variant())


def render_channel_meaning(quantity: str) -> str:
    """:func:`channel_meaning` for ``steradian render`` layers: a spectral
    photometric render is weighted by the film's CIE 1931 ybar, not by
    steradian's 1 nm quadrature."""
    from . import photometry

    mi = _mi()
    per_pixel = " per pixel" if quantity in ("flux", "luminous_flux") else ""
    if quantity in photometry.PHOTOMETRIC.values() and mi.is_spectral:
        return (f"{quantity}.Y in {output_units(quantity)}{per_pixel}: photometric: 683 lm/W x integral over "
                f"360-830 nm of ybar(lambda) S(lambda) dlambda, from the film's CIE 1931 Y / MI_CIE_Y_NORMALIZATION "
                f"(Mitsuba's ybar table = CIE 1924 V(lambda) to 2.2e-3 absolute), S the spectral "
                f"{next(k for k, v in photometry.PHOTOMETRIC.items() if v == quantity)} per nm; converted per pass, "
                f"stderr over the converted passes")
    text = channel_meaning(quantity)
    if quantity in photometry.PHOTOMETRIC.values():
        text += "; converted per pass, stderr over the converted passes"
    if per_pixel:
        head, sep, tail = text.partition(":")
        text = head + per_pixel + sep + tail
    return text


def color_to_output(values: np.ndarray, photometric: bool) -> np.ndarray:
    """(..., C) RGB/mono figures -> themselves, or (..., 1) luminous figures
    (:func:`steradian.photometry.luminous_from_color`) with ``photometric``."""
    from . import photometry

    return photometry.luminous_from_color(values) if photometric else values


def to_output_color(spec, wavelengths, active=True):
    """A Dr.Jit Spectrum as the film's colour: identity in RGB/mono variants;
    linear sRGB in spectral ones (weight 1 / pdf of Mitsuba's RGB wavelength
    sampling, then CIE 1931 -> sRGB as Mitsuba's film does)."""
    mi = _mi()
    if not mi.is_spectral:
        return spec
    weight = 1.0 / mi.pdf_rgb_spectrum(wavelengths)
    return mi.spectrum_to_srgb(mi.unpolarized_spectrum(spec) * weight, wavelengths, active)


def texture_params(obj, keep_d65: bool = True) -> dict[str, object]:
    """{parameter name: texture} of a Mitsuba object: the texture of the shortest key per parameter (the
    ``d65`` wrapper of an RGB emission rather than the D65 table inside it). ``keep_d65=False`` leaves
    out the emissions Mitsuba built from an RGB value (D65 times the upsampled colour): not the
    scene's own spectral data."""
    mi = _mi()
    out: dict[str, tuple[int, object]] = {}
    for key, entry in mi.traverse(obj).properties.items():
        node, parts = entry[2], key.split(".")[:-1]
        if not keep_d65 and ("d65" in parts or isinstance(node, mi.Texture) and node.class_name() == "D65Spectrum"):
            continue
        parts = [p for p in parts if p != "d65"]
        if not parts or not isinstance(node, mi.Texture):
            continue
        if parts[-1] not in out or len(key) < out[parts[-1]][0]:
            out[parts[-1]] = (len(key), node)
    return {k: v[1] for k, v in out.items()}


def colour_rendering_notes(scene, emitter_id: str | None = None) -> list[str]:
    """Spectral variants: one line per emitter (``emitter_id`` only, if given) whose emission is spectral data
    (not an RGB value): its CIE 13.3 Ra and TM-30-18 Rf (:func:`steradian.colorimetry.colour_rendering`)."""
    from . import colorimetry

    mi = _mi()
    if not mi.is_spectral:
        return []
    out = []
    for e in scene.emitters():
        if emitter_id is not None and emitter_id not in (e.id(), e.get_shape().id() if e.get_shape() else None):
            continue
        for name, tex in texture_params(e, keep_d65=False).items():
            if name in ("radiance", "intensity", "irradiance"):
                ra, rf = colorimetry.colour_rendering(colorimetry.Spectrum(grid_groups()[0], texture_spectrum(tex)))
                out.append(f"colour rendering of emitter {e.id()!r} ({name}): Ra {ra:.1f} (CIE 13.3), "
                           f"Rf {rf:.1f} (ANSI/IES TM-30-18)")
    return out


def texture_spectrum(texture) -> np.ndarray:
    """(471,) a Mitsuba texture's values on the 1 nm grid 360..830 nm (JIT spectral variants), at its centre
    (uv = 0.5, 0.5): a reflectance, an emission spectrum, a conductor's eta or k."""
    import drjit as dr

    mi = _mi()
    grid, groups = grid_groups()
    si = dr.zeros(mi.SurfaceInteraction3f, groups.shape[0])
    si.wavelengths = mi.UnpolarizedSpectrum(*[mi.Float(groups[:, j]) for j in range(4)])
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.wi = mi.Vector3f(0, 0, 1)
    si.uv = mi.Point2f(0.5, 0.5)
    values = np.array(texture.eval(si), dtype=np.float64).reshape(4, -1)  # a uniform texture gives one lane
    return np.broadcast_to(values, (4, groups.shape[0])).T.ravel()[:grid.size]


def film_colour_factor() -> float:
    """The channel mean the film reports for an emitter given as ``<rgb value="1"/>``: 1 in RGB and mono variants.

    Spectral variants: Mitsuba upsamples the rgb value to a spectrum (Jakob &
    Hanika 2019 [JakobHanika2019], times D65 for emitters) and the film
    converts back (CIE 1931 [CIE1931], MI_CIE_Y_NORMALIZATION, Mitsuba's
    XYZ->sRGB; docs/radiometry.md). The round trip is not exact: 0.9998909 for white in Mitsuba 3.9.1 (linear sRGB
    0.999982, 0.999876, 0.999814). It is computed here by evaluating an area
    emitter's spectrum on the 1 nm grid and converting it with
    :func:`spectral_to_output`. Every validation case's emitters and
    reflectances are grey rgb values (flat upsampled spectra), so its film value
    is the analytic value times this factor (steradian.compare.validation.judge judges
    against that product).
    """
    mi = _mi()
    if not mi.variant() or not mi.is_spectral:
        return 1.0
    return _film_colour_factor(mi.variant())


@functools.lru_cache(maxsize=None)
def _film_colour_factor(variant: str) -> float:
    import drjit as dr

    mi = _mi()
    scene = mi.load_dict({"type": "scene", "e": {"type": "rectangle",
                                                 "emitter": {"type": "area", "radiance": {"type": "rgb",
                                                                                          "value": 1.0}}}})
    grid, groups = grid_groups()
    vals = []
    for g in groups:  # one lane of 4 wavelengths at a time (works in scalar and JIT variants)
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wavelengths = mi.UnpolarizedSpectrum([float(w) for w in g]) if not hasattr(mi.Float, "__len__") \
            else mi.UnpolarizedSpectrum(*[mi.Float(float(w)) for w in g])
        si.n = mi.Normal3f(0, 0, 1)
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        si.wi = mi.Vector3f(0, 0, 1)
        si.uv = mi.Point2f(0.5, 0.5)
        vals.extend(np.array(scene.emitters()[0].eval(si), dtype=np.float64).reshape(-1)[:4])
    spec = np.array(vals[:grid.size])
    return float(spectral_to_output(spec[None, :], False)[0].mean())
