"""What the atlas's measurements share: the Mitsuba import, directions, NumPy <-> Mitsuba
arrays, surface interactions for a BSDF, and the count of NaN, Inf and negative values.

Mitsuba and Dr.Jit are imported inside the functions (:func:`mi_dr`): a measurement needs a
variant set (:func:`steradian.compare.sweep.init_worker` in a worker), and the modules that
judge and report import none of this.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mi_dr", "direction", "bad_counts", "finite_or_none", "surface_interaction", "vec3", "channel_mean"]


def mi_dr():
    """(mitsuba, drjit), in the variant already set."""
    import drjit as dr
    import mitsuba as mi
    return mi, dr


def direction(theta_deg: float) -> list[float]:
    """The unit vector at ``theta_deg`` from +z in the x-z plane (azimuth 0)."""
    t = math.radians(theta_deg)
    return [math.sin(t), 0.0, math.cos(t)]


def bad_counts(*arrays) -> tuple[int, int, int]:
    """(NaN, Inf, negative) counts over numpy arrays."""
    nan = inf = neg = 0
    for a in arrays:
        a = np.asarray(a, float)
        nan += int(np.isnan(a).sum())
        inf += int(np.isinf(a).sum())
        neg += int((a < 0).sum())
    return nan, inf, neg


def finite_or_none(x):
    """``x`` as a float, or None where it is not finite (results.json writes null)."""
    x = float(x)
    return x if math.isfinite(x) else None


def surface_interaction(mi, dr, wi, n):
    """``n`` zeroed surface interactions with the local incidence ``wi`` (one vector or an (n, 3)
    array; BSDFs work in the local frame), uv (0.5, 0.5), four wavelengths in spectral variants."""
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(wi) if not isinstance(wi, np.ndarray) else vec3(mi, wi)
    si.uv = mi.Point2f(0.5, 0.5)
    if mi.is_spectral:
        si.wavelengths = mi.Spectrum(450.0, 520.0, 610.0, 680.0)
    return si


def vec3(mi, a):
    """An (n, 3) NumPy array as a float32 ``mi.Vector3f``."""
    a = np.ascontiguousarray(np.asarray(a, np.float32).T)
    return mi.Vector3f(a[0], a[1], a[2])


def channel_mean(x) -> np.ndarray:
    """The mean over colour channels of a Mitsuba colour array (as float64), or the array itself."""
    a = np.asarray(x, np.float64)
    return a.mean(axis=0) if a.ndim == 2 else a
