"""Sampling warps shared by the plugins (one implementation each).

All functions take Dr.Jit values of the current variant and return local
directions (the lobe's or cone's axis is +z). Densities are per steradian.

- :func:`pow_cos_from_gap` and :func:`pow_cos_from_tan2`: ``cos^n`` of an angle given by
  ``1 - cos`` or ``tan^2``, the forms that keep float32's relative precision near the peak
  (``cos^n`` of a float32 cosine carries ``n`` times its rounding, 6 % at ``n = 1e6``);
- :func:`log1p` and :func:`expm1`: ``log(1 + x)`` and ``exp(x) - 1`` accurate for small ``x``
  (Goldberg 1991 [Goldberg1991]; Kahan, in Higham 2002 [Higham2002]);
- :func:`sample_power_cosine` / :func:`power_cosine_density`: the power-cosine
  lobe ``(n+1)/(2 pi) cos^n(theta)`` (Lafortune & Willems 1994
  [LafortuneWillems1994]), used by
  ``phong`` (about the mirror direction), ``blinn`` (half vectors) and
  ``cooktorrance``'s Phong microfacet distribution (``D cos``, exponent n+1);
- :func:`sample_warn_cone`: Warn's (1983) [Warn1983] spot lobe ``cos^s(theta)`` cut at
  ``theta_c``, sampled exactly (``warnspot`` and ``attenuatedpoint``);
- :func:`rejected_direction`: the direction a BSDF returns for a rejected sample.

References (docs/references.md):

- [LafortuneWillems1994] E. P. Lafortune and Y. D. Willems, "Using the modified
  Phong reflectance model for physically based rendering", Tech. Rep. CW197,
  KU Leuven, 1994.
- [Walter2007] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet models
  for refraction through rough surfaces", EGSR 2007.
- [Warn1983] D. R. Warn, "Lighting controls for synthetic images", SIGGRAPH 1983.
- [Goldberg1991] D. Goldberg, "What every computer scientist should know about
  floating-point arithmetic", ACM Computing Surveys 23(1), 1991.
- [Higham2002] N. J. Higham, "Accuracy and Stability of Numerical Algorithms", 2nd ed.,
  SIAM, 2002.
"""

from __future__ import annotations

import math

__all__ = ["INV_TWO_PI", "log1p", "expm1", "pow_cos_from_gap", "pow_cos_from_tan2", "tan2_theta", "sample_power_cosine",
           "power_cosine_density", "sample_warn_cone", "rejected_direction"]

INV_TWO_PI = 0.5 / math.pi


def log1p(x):
    """``log(1 + x)``, accurate to a few ulps for small ``|x|`` where ``log(1 + x)`` loses every
    digit of ``x`` below ``eps``: ``log(u) x / (u - 1)``, ``u = 1 + x`` rounded (Goldberg 1991
    [Goldberg1991], Theorem 4; Dr.Jit has no log1p); ``-inf`` where ``u <= 0``. Every operand is
    guarded: scalar variants compute both branches of a select in Python floats."""
    import drjit as dr

    u = 1.0 + x
    exact = u == 1.0
    pos = u > 0.0
    ratio = dr.log(dr.select(pos, u, 1.0)) * x / dr.select(exact, 1.0, u - 1.0)
    return dr.select(exact, x, dr.select(pos, ratio, -math.inf))


def expm1(x):
    """``exp(x) - 1`` to float32 precision for small ``|x|`` (W. Kahan's form, as in Higham,
    "Accuracy and Stability of Numerical Algorithms", 2nd ed., sec. 1.14.1 [Higham2002]):
    ``(e - 1) x / log(e)``, ``e = exp(x)`` rounded; ``-1`` where ``e`` is 0 (operands guarded,
    as in :func:`log1p`)."""
    import drjit as dr

    e = dr.exp(x)
    regular = (e != 1.0) & (e > 0.0)
    ratio = (e - 1.0) * x / dr.log(dr.select(regular, e, math.e))
    return dr.select(e == 1.0, x, dr.select(e > 0.0, ratio, -1.0))


def pow_cos_from_gap(gap, n):
    """``cos^n(theta) = exp(n log1p(-gap))`` from ``gap = 1 - cos(theta)`` in [0, 2]; 0 where
    ``gap >= 1`` (cos <= 0). For a lobe about an axis ``r`` the caller takes
    ``gap = |r - w|^2 / 2`` (unit vectors), which keeps full relative precision as ``w -> r``;
    ``1 - dot(r, w)`` has an absolute error of float32's eps (6e-8), ``n`` eps of the value."""
    import drjit as dr

    ok = gap < 1.0
    x = dr.clip(dr.select(ok, gap, 0.0), 0.0, 1.0)
    return dr.select(ok, dr.exp(n * log1p(-x)), 0.0)


def pow_cos_from_tan2(tan2, n):
    """``cos^n(theta) = (1 + tan^2)^(-n/2) = exp(-(n/2) log1p(tan^2))`` from ``tan^2(theta)``
    (>= 0; +inf gives 0), for half-vector and microfacet lobes whose ``tan^2 = (x^2 + y^2)/z^2``
    comes from the vector's components without forming ``1 - cos``."""
    import drjit as dr

    t = dr.maximum(tan2, 0.0)
    finite = dr.isfinite(t)
    return dr.select(finite, dr.exp(-0.5 * n * log1p(dr.select(finite, t, 0.0))), 0.0)


def tan2_theta(v):
    """``tan^2`` of the angle between ``v`` (any length) and +z, ``(x^2 + y^2)/z^2``; +inf where
    ``z <= 0``. Exact to a few ulps of ``v``'s components, also as ``v -> +z``."""
    import drjit as dr

    up = v.z > 0
    z = dr.select(up, v.z, 1.0)
    return dr.select(up, (v.x * v.x + v.y * v.y) / (z * z), dr.inf)


def sample_power_cosine(u, n):
    """Local direction with density ``(n+1)/(2 pi) cos^n(theta)`` about +z.

    Inversion of the CDF: ``cos(theta) = u.x^(1/(n+1))``, ``phi = 2 pi u.y``
    (Lafortune & Willems 1994 [LafortuneWillems1994], sec. 3; Walter et al.
    2007 [Walter2007], eq. 30-31 for the same warp of a Phong microfacet
    distribution). ``1 - cos(theta)`` is computed as
    ``-expm1(log(u.x)/(n+1))`` (a 3-term series where the argument is small),
    so that ``sin(theta)`` keeps float32 precision for sharp lobes; without it
    ``1 - cos`` cancels to 0 for ``n`` above about 1e5.
    """
    import drjit as dr
    import mitsuba as mi

    t = dr.log(dr.maximum(u.x, 1e-30)) / (n + 1.0)  # log(cos theta) <= 0
    series = -t * (1.0 + t * (0.5 + t * (1.0 / 6.0)))  # -expm1(t) for |t| small
    one_minus_cos = dr.select(t > -1e-2, series, 1.0 - dr.exp(t))
    cos_t = 1.0 - one_minus_cos
    sin_t = dr.safe_sqrt(one_minus_cos * (2.0 - one_minus_cos))
    s, c = dr.sincos(2.0 * dr.pi * u.y)
    return mi.Vector3f(c * sin_t, s * sin_t, cos_t)


def power_cosine_density(cos_pow_n, n):
    """Density of :func:`sample_power_cosine` in sr^-1, ``(n+1)/(2 pi) cos^n(theta)``, given
    ``cos^n(theta)`` (from :func:`pow_cos_from_gap` or :func:`pow_cos_from_tan2`)."""
    return (n + 1.0) * INV_TWO_PI * cos_pow_n


def sample_warn_cone(u, s, k, inv_s1):
    """Local direction with density ``(s+1) cos^s(theta) / (2 pi k)`` inside the
    cone ``cos(theta) >= c``, ``k = 1 - c^(s+1)``, ``inv_s1 = 1/(s+1)``.

    The exact inverse of the cone's cumulative flux (Warn 1983's [Warn1983] lobe
    integrated): ``cos(theta) = (c^(s+1) + u (1 - c^(s+1)))^(1/(s+1))``,
    written as ``(1 - (1 - u) k)^(1/(s+1))``; ``phi = 2 pi u'``. For ``s = 0``
    (the uniform cone) the cosine is linear in ``u`` and ``c`` may be negative
    (cones wider than a hemisphere).
    """
    import drjit as dr
    import mitsuba as mi

    base = 1.0 - (1.0 - u.x) * k
    cos_t = dr.select(s > 0, dr.power(dr.maximum(base, 0.0), inv_s1), base)
    sin_t = dr.safe_sqrt((1.0 - cos_t) * (1.0 + cos_t))
    s_phi, c_phi = dr.sincos(2.0 * dr.pi * u.y)
    return mi.Vector3f(c_phi * sin_t, s_phi * sin_t, cos_t)


def rejected_direction(wo, ok):
    """``wo`` where the sample is valid; for a rejected one a direction below
    the horizon, where a reflection-only BSDF evaluates to zero.

    Mitsuba 3.9's ``blendbsdf`` evaluates its *other* BSDF at the returned
    direction even when the sample was rejected (``bs.pdf = 0``), so that
    direction must be one where BSDFs are zero: the built-in microfacet BSDFs
    return the reflected direction, which is below the horizon when a sample
    is rejected for that reason; that is kept (spread as the built-ins'), and
    any other rejected direction (above the horizon, or NaN: Mitsuba's GGX
    visible-normal sampler at wi = n, u2 = 0) becomes the nadir (0, 0, -1).
    """
    import drjit as dr
    import mitsuba as mi

    below = (wo.z < 0) & dr.isfinite(wo.x) & dr.isfinite(wo.y) & dr.isfinite(wo.z)
    return dr.select(ok | below, wo, mi.Vector3f(0.0, 0.0, -1.0))
