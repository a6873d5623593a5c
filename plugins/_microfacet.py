"""Microfacet distributions D and masking-shadowing terms G (not a plugin itself), as Mitsuba 3
keeps them in ``render/microfacet.h``: the physics ``cooktorrance`` is built from.

- :func:`phong_exponent`, :func:`phong_d`: Walter et al.'s [Walter2007] Phong distribution;
- :func:`beckmann_smith_g1`: the exact Beckmann Smith G1 (Mitsuba's is the rational approximation);
- :func:`vcavity_g`, :func:`half_cosine`: Cook & Torrance's [CookTorrance1982] V-cavity G and the
  reciprocal wi . h it reads;
- :func:`d_cos_sample`: D cos sampling of Mitsuba's Beckmann or GGX distribution, precise at any alpha;
- :func:`visible_scale`: the density of Mitsuba's Beckmann visible-normal samples over the one its
  ``pdf`` gives;
- :class:`Distribution` and :data:`DISTRIBUTIONS`, :class:`Masking` and :data:`MASKINGS`: the terms
  by the names a scene gives them (one entry per choice).

Formulas are type-generic (Python floats, Dr.Jit scalars, JIT arrays, spectra). ``distr`` is
Mitsuba's ``MicrofacetDistribution`` (its D, pdf, sampler and Smith G1), ``alpha`` the isotropic
roughness.

References (docs/references.md):

- [CookTorrance1982] R. L. Cook and K. E. Torrance, "A Reflectance Model for Computer Graphics",
  ACM TOG 1(1), 1982.
- [Walter2007] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet Models for Refraction
  through Rough Surfaces", EGSR 2007.
- [BeckmannSpizzichino1963] P. Beckmann and A. Spizzichino, The Scattering of Electromagnetic
  Waves from Rough Surfaces, Pergamon, 1963.
- [TrowbridgeReitz1975] T. S. Trowbridge and K. P. Reitz, "Average irregularity representation of
  a rough surface for ray reflection", JOSA 65(5), 1975.
- [HeitzDEon2014] E. Heitz and E. d'Eon, "Importance Sampling Microfacet-Based BSDFs using the
  Distribution of Visible Normals", EGSR 2014.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ._warps import INV_TWO_PI, log1p, pow_cos_from_tan2, sample_power_cosine, tan2_theta

__all__ = ["safe_quotient", "vcavity_g",
           "beckmann_smith_g1", "half_cosine", "phong_exponent", "phong_d", "d_cos_sample",
           "visible_scale", "Distribution", "DISTRIBUTIONS", "Masking", "MASKINGS"]


def safe_quotient(num, den):
    """``num / den`` where ``den != 0``, else 0 (type-generic). Where a JIT lane divides by zero
    it holds inf or NaN until a ``dr.select`` drops it; a scalar variant's Python floats raise
    ZeroDivisionError instead, so every denominator that is 0 only in lanes selected away (below
    the horizon, a rejected sample) goes through here."""
    import drjit as dr
    nonzero = den != 0
    return dr.select(nonzero, num / dr.select(nonzero, den, 1.0), 0.0)


def vcavity_g(cos_i, cos_o, cos_h, wi_dot_h):
    """Cook & Torrance (1982) [CookTorrance1982] V-cavity masking-shadowing
    G = min(1, 2 (n.h)(n.v)/(v.h), 2 (n.h)(n.l)/(v.h)); v.h = l.h for a
    reflection half vector (pass :func:`half_cosine`, symmetric in the two
    directions). Zero where the half vector faces away."""
    import drjit as dr
    # the denominator made safe before the division: a scalar variant's Python floats raise
    # ZeroDivisionError where a JIT array's lane would only be selected away
    inv = dr.select(wi_dot_h > 0, 2.0 * cos_h / dr.select(wi_dot_h > 0, wi_dot_h, 1.0), 0.0)
    g = dr.minimum(1.0, dr.minimum(inv * cos_o, inv * cos_i))
    return dr.select((wi_dot_h > 0) & (cos_h > 0), g, 0.0)


def beckmann_smith_g1(v, alpha_u, alpha_v):
    """The exact Smith G1 of the Beckmann distribution for a direction ``v`` in the local
    frame (``v.z > 0``), Walter et al. (2007, eq. 25) [Walter2007]:
    G1 = 2 / (1 + erf(a) + exp(-a^2) / (a sqrt(pi))), a = cos(theta) / sqrt(alpha_u^2 v.x^2 +
    alpha_v^2 v.y^2) (the roughness projected on v's azimuth; 1 at normal incidence). Mitsuba's
    ``smith_g1`` is Walter's rational approximation of it (eq. 27, < 0.35 % error)."""
    import drjit as dr
    xy = dr.square(alpha_u * v.x) + dr.square(alpha_v * v.y)
    a = v.z * dr.rsqrt(dr.maximum(xy, 1e-30))
    a = dr.select(xy > 0, a, 1.0)  # safe before dividing (scalar variants raise on 1 / 0)
    d = 1.0 + dr.erf(a) + dr.exp(-a * a) / (a * math.sqrt(math.pi))  # 0 only below the horizon (a -> -inf)
    g1 = dr.select(d > 0, 2.0 / dr.select(d > 0, d, 1.0), 0.0)
    return dr.select(xy > 0, g1, 1.0)


def half_cosine(wi, wo):
    """wi . h = wo . h = |wi + wo| / 2 for unit wi, wo and h = (wi + wo)/|wi + wo|, since
    |wi + wo|^2 = 2 (1 + wi . wo) (Walter et al. 2007 [Walter2007], eq. 13, the half vector).

    dot(wi, h) = (|wi|^2 + wi . wo)/|wi + wo| instead carries the float32 rounding of |wi|^2
    (eps = 1.2e-7) divided by |wi + wo|, and dot(wo, h) that of |wo|^2: at grazing incidence
    with wo on the far side (wi . h = 1e-3) the two differ by 3 %, and a G or F that reads one of
    them is not reciprocal. |wi + wo| is symmetric and loses nothing to cancellation (the sum of
    nearly opposite components is exact in floating point)."""
    import drjit as dr
    return 0.5 * dr.norm(wi + wo)


def phong_exponent(alpha):
    """Walter et al. (2007, sec. 5.2) [Walter2007]: the Phong exponent n = 2/alpha^2 - 2
    that matches Beckmann roughness alpha."""
    return 2.0 / (alpha * alpha) - 2.0


def phong_d(tan2_m, n):
    """Walter et al. (2007, eq. 30) [Walter2007]: D(m) = (n + 2)/(2 pi) cos^n(theta_m), with
    normalization integral D(m) cos(theta_m) dm = 1 over the hemisphere, given
    tan^2(theta_m): cos^n = exp(-(n/2) log1p(tan^2)) keeps float32's relative precision where
    cos(theta_m) rounds to 1 (n = 2/alpha^2 - 2 = 2e8 at alpha 1e-4; plugins/_warps.py)."""
    return (n + 2.0) * INV_TWO_PI * pow_cos_from_tan2(tan2_m, n)


def _cos(v):
    import mitsuba as mi
    return mi.Frame3f.cos_theta(v)


@dataclass(frozen=True)
class Distribution:
    """A microfacet distribution D: its value, the density of its sampled
    normals and its sampler. ``distr`` is Mitsuba's ``MicrofacetDistribution``
    of type ``mitsuba_type`` (it also gives the Smith G1), ``alpha`` the
    (isotropic) roughness."""

    mitsuba_type: str
    D: Callable              # (distr, alpha, m) -> D(m)
    pdf_m: Callable          # (distr, alpha, wi, m) -> density of m (D cos sampling)
    sample_m: Callable       # (distr, alpha, wi, u) -> (m, pdf of m)
    visible_normals: bool    # a closed-form visible-normal sampler exists
    alpha_max: float         # largest roughness the distribution takes
    isotropic: bool


def _phong_D(distr, alpha, m):
    return phong_d(tan2_theta(m), phong_exponent(alpha))


def _phong_sample(distr, alpha, wi, u):
    # Walter (2007, eq. 31) [Walter2007]: cos(theta_m) = u1^(1/(n+2)), phi = 2 pi u2: the
    # power-cosine warp of exponent n + 1, density D(m) cos(theta_m).
    m = sample_power_cosine(u, phong_exponent(alpha) + 1.0)
    return m, _phong_D(distr, alpha, m) * _cos(m)


def _phong_pdf(distr, alpha, wi, m):
    import drjit as dr
    return _phong_D(distr, alpha, m) * dr.maximum(_cos(m), 0.0)


def _mitsuba_D(distr, alpha, m):
    return distr.eval(m)


def _mitsuba_sample(distr, alpha, wi, u):
    return distr.sample(wi, u) if distr.sample_visible() else d_cos_sample(distr, u)


def d_cos_sample(distr, u):
    """(m, pdf) drawn from D(m) cos(theta_m) of Mitsuba's Beckmann or GGX distribution (Walter et al.
    2007 [Walter2007], eqs. 28-29 and 35-36; the anisotropic azimuth as Mitsuba's
    ``MicrofacetDistribution::sample``), with sin(theta_m) = tan cos. Mitsuba's own sampler takes
    sin = sqrt(1 - cos^2) of a float32 cosine, which rounds to 1 below tan = 2.4e-4: at alpha 1e-4,
    90 % of its normals were exactly the surface normal, and at 1e-3 sin came in steps of 3.5e-4 (a
    third of the lobe's width). The density is Mitsuba's ``pdf``, D cos (precise: D reads m.x, m.y)."""
    import drjit as dr
    import mitsuba as mi

    au, av = distr.alpha_u(), distr.alpha_v()
    if distr.is_anisotropic():
        phi = dr.atan(av / au * dr.tan(dr.pi + 2.0 * dr.pi * u.y)) + dr.pi * dr.floor(2.0 * u.y + 0.5)
        s_phi, c_phi = dr.sincos(phi)
        alpha2 = 1.0 / (dr.square(c_phi / au) + dr.square(s_phi / av))
    else:
        s_phi, c_phi = dr.sincos(2.0 * dr.pi * u.y)
        alpha2 = au * au
    if distr.type() == mi.MicrofacetType.Beckmann:
        tan2 = -alpha2 * log1p(-u.x)  # Walter eq. 28 (log1p: exact for small u.x)
    else:
        tan2 = alpha2 * u.x / (1.0 - u.x)  # Walter eq. 35
    cos_t = dr.rsqrt(1.0 + tan2)
    sin_t = dr.sqrt(tan2) * cos_t
    m = mi.Vector3f(c_phi * sin_t, s_phi * sin_t, cos_t)
    return m, distr.pdf(mi.Vector3f(0.0, 0.0, 1.0), m)


def _mitsuba_pdf(distr, alpha, wi, m):
    return distr.pdf(wi, m)


DISTRIBUTIONS = {
    # Beckmann & Spizzichino 1963 [BeckmannSpizzichino1963] (Walter eq. 25), Mitsuba's evaluation and samplers
    "beckmann": Distribution("Beckmann", _mitsuba_D, _mitsuba_pdf, _mitsuba_sample, True, math.inf, False),
    # Trowbridge-Reitz [TrowbridgeReitz1975] / GGX (Walter eq. 33)
    "ggx": Distribution("GGX", _mitsuba_D, _mitsuba_pdf, _mitsuba_sample, True, math.inf, False),
    # Phong (Walter [Walter2007] eq. 30) with Beckmann's Smith G1 (Walter sec. 5.2);
    # n = 2/alpha^2 - 2 >= 0 needs alpha <= 1
    "blinn": Distribution("Beckmann", _phong_D, _phong_pdf, _phong_sample, False, 1.0, True),
}


@dataclass(frozen=True)
class Masking:
    """A masking-shadowing term G and the weight G / G1(wi) of a visible-normal sample."""

    G: Callable               # (distr, wi, wo, m) -> G
    visible_weight: Callable  # (distr, wi, wo, m) -> G / G1(wi)


def _smith_G(distr, wi, wo, m):
    return distr.G(wi, wo, m)


def _smith_visible_weight(distr, wi, wo, m):
    return distr.smith_g1(wo, m)  # separable Smith: G / G1(wi) = G1(wo)


def _vcavity_G(distr, wi, wo, m):
    # m is the half vector of (wi, wo) (eval) or the sampled normal wo reflects about (sample):
    # either way wi . m = |wi + wo| / 2, taken in the reciprocal form
    return vcavity_g(_cos(wi), _cos(wo), _cos(m), half_cosine(wi, wo))


def _vcavity_visible_weight(distr, wi, wo, m):
    import drjit as dr
    g1 = distr.smith_g1(wi, m)
    return dr.select(g1 > 0, _vcavity_G(distr, wi, wo, m) / dr.select(g1 > 0, g1, 1.0), 0.0)


MASKINGS = {
    "smith": Masking(_smith_G, _smith_visible_weight),
    "vcavity": Masking(_vcavity_G, _vcavity_visible_weight),
}


def visible_scale(distr, wi, au, av, sample_visible: bool):
    """The density of Mitsuba's visible-normal samples over the one its ``pdf`` and
    ``smith_g1`` give: Heitz & d'Eon's (2014) [HeitzDEon2014] D_wi(m) = G1(wi) D(m)
    (wi.m) / cos_i, which Mitsuba's Beckmann sampler draws with the exact G1(wi)
    (:func:`beckmann_smith_g1`) while its pdf and the weight G / G1(wi) use the rational
    approximation: within 0.31 % of 1, beyond 1e-4 where alpha tan(theta_i) > 0.46 (1/a,
    a the argument of G1; the approximation is 1 from a = 1.6 on, G1 0.9982 there;
    measured: the mean weight then differs from the integral of eval by this ratio).
    1 for GGX (exact G1) and for D cos sampling."""
    import mitsuba as mi
    if not sample_visible or distr.type() != mi.MicrofacetType.Beckmann:
        return 1.0
    return safe_quotient(beckmann_smith_g1(wi, au, av), distr.smith_g1(wi, mi.Vector3f(0.0, 0.0, 1.0)))
