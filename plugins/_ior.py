"""Indices of refraction from Mitsuba's data (not a plugin itself), as Mitsuba 3's
``render/ior.h``: the measured conductors it ships (``data/ior/<name>.eta.spd`` and ``.k.spd``),
their spectra as textures of the current variant, and named dielectric indices.

- :func:`available_conductors`: the names with both files;
- :func:`ior_texture`: the texture Mitsuba's ``ior_from_file`` builds from one file;
- :func:`ior_value`: a dielectric index given as a number or a name Mitsuba knows, checked.
"""

from __future__ import annotations

import os

from ._props import first, is_finite32

__all__ = ["available_conductors", "ior_texture", "ior_value"]


def available_conductors() -> list[str]:
    import mitsuba as mi
    d = os.path.join(os.path.dirname(mi.__file__), "data", "ior")
    try:
        names = {f[: -len(".k.spd")] for f in os.listdir(d) if f.endswith(".k.spd")}
    except OSError:
        return []
    return sorted(n for n in names if os.path.exists(os.path.join(d, n + ".eta.spd")))


def ior_texture(filename):
    """The texture Mitsuba's ``ior_from_file`` (render/ior.h) builds from a
    measured spectrum: irregular in spectral variants, unbounded sRGB in RGB
    variants, its luminance in mono variants."""
    import mitsuba as mi
    wavelengths, values = mi.spectrum_from_file(filename)
    if mi.is_spectral:
        return mi.load_dict({"type": "irregular",
                             "wavelengths": ", ".join(repr(float(w)) for w in wavelengths),
                             "values": ", ".join(repr(float(v)) for v in values)})
    color = mi.spectrum_list_to_srgb(wavelengths, values, False, False)
    if mi.is_monochromatic:
        return mi.load_dict({"type": "uniform", "value": first(mi.luminance(color))})
    return mi.load_dict({"type": "srgb", "color": color, "unbounded": True})


def ior_value(props, plugin: str, key: str, default_name: str, default: float) -> float:
    """``key`` as a float > 0: a number or a name Mitsuba's ``lookup_ior`` knows; ValueError
    with one line naming ``plugin`` and ``key`` otherwise."""
    import mitsuba as mi
    if key not in props:
        return default
    if props.type(key) == mi.Properties.Type.Float:
        v = float(props.get(key))
    else:
        try:
            v = float(mi.lookup_ior(props, key, default_name))
        except Exception as e:  # Mitsuba lists the known names
            raise ValueError(f"{plugin}: {key}: {str(e).splitlines()[-1]}") from None
    if not (is_finite32(v) and v > 0):
        raise ValueError(f"{plugin}: {key} = {v} is out of range; allowed: a finite number > 0")
    return v
