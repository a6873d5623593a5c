r"""Cook-Torrance microfacet BRDF (``cooktorrance``)
==================================================

.. pluginparameters::

 * - distribution
   - string
   - ``beckmann``, ``ggx`` or ``blinn`` (Walter et al.'s [Walter2007] Phong
     distribution with exponent n = 2/alpha^2 - 2). (Default: beckmann)
   - -
 * - alpha, alpha_u, alpha_v
   - float or texture
   - Roughness (RMS slope for Beckmann). ``alpha_u``/``alpha_v`` give an
     anisotropic surface (not for ``blinn``). Allowed: finite and >= 0
     (``blinn``: <= 1). Values below 1e-4 act as 1e-4, as in Mitsuba's
     built-ins. (Default: alpha = 0.1)
   - |exposed|, |differentiable|, |discontinuous|
 * - masking
   - string
   - ``smith`` (separable Smith G1(wi) G1(wo)) or ``vcavity`` (Cook &
     Torrance's [CookTorrance1982] V-cavity term). (Default: smith)
   - -
 * - fresnel
   - string
   - ``conductor``, ``dielectric`` or ``schlick``. (Default: conductor)
   - -
 * - eta, k
   - spectrum or texture
   - ``fresnel=conductor``: real and imaginary part of the conductor's
     complex index of refraction relative to the outside. Allowed: finite
     and >= 0. ``fresnel=dielectric``: ``eta`` is exposed as the float
     ratio int_ior / ext_ior (not differentiable). (Default: 0 and 1, a
     perfect mirror, as Mitsuba's ``roughconductor``)
   - |exposed|, |differentiable|, |discontinuous|
 * - material
   - string
   - ``fresnel=conductor``: name of one of Mitsuba's measured conductors
     (``Au``, ``Ag``, ``Al``, ``Cu``, ... the files ``data/ior/<name>.eta.spd``
     and ``.k.spd``), exposed as ``eta`` and ``k``. Spectral in spectral
     variants; in RGB/mono variants the same sRGB/luminance projection as
     ``roughconductor``. Not together with ``eta``/``k``. (Default: none)
   - -
 * - int_ior, ext_ior
   - float or string
   - ``fresnel=dielectric``: interior and exterior index of refraction, a
     finite number > 0 or a name Mitsuba knows; exposed as their ratio
     ``eta``. (Default: ``bk7``/1.5046 and ``air``/1.000277)
   - -
 * - f0
   - spectrum or texture
   - ``fresnel=schlick``: reflectance at normal incidence in [0, 1].
     (Default: 0.04)
   - |exposed|, |differentiable|
 * - specular_reflectance
   - spectrum or texture
   - Scale on the specular lobe in [0, 1]. Not a physical quantity: a real
     surface's specular colour comes from its Fresnel term. Exposed only
     when given. (Default: 1)
   - |exposed|, |differentiable|
 * - diffuse_reflectance
   - spectrum or texture
   - Lambertian base rho_d / pi in [0, 1]. For constant values
     ``diffuse_reflectance + specular_reflectance`` must not exceed 1 (the
     sufficient condition for energy conservation). Exposed only when
     given. (Default: 0, no base)
   - |exposed|, |differentiable|
 * - sample_visible
   - boolean
   - Sample visible normals (Heitz & d'Eon 2014 [HeitzDEon2014]) instead of D cos. The
     Phong (``blinn``) distribution has no closed-form visible-normal
     sampler and always samples D cos. For Beckmann, Mitsuba's sampler draws
     the visible normals of the exact Smith G1(wi) (Walter 2007 [Walter2007],
     eq. 25) while Mitsuba's pdf and weights use its rational approximation
     (eq. 27); here pdf and weights carry the exact G1(wi), so the mean
     weight is the integral of ``eval`` (that of Mitsuba's ``roughconductor``
     is off by up to 0.31 %, beyond 1e-4 where alpha tan(theta_i) > 0.46) and the pdf
     differs from ``roughconductor``'s by that ratio. ``false`` draws D cos
     with sin(theta_m) = tan cos (``_d_cos_sample``), exact to float32 at
     any alpha, where Mitsuba's own D cos sampler rounds the normals of
     lobes below alpha ~ 1e-3. (Default: true)
   - -
 * - energy_compensation
   - boolean
   - Add Kulla & Conty's (2017) [KullaConty2017] multiple-scattering lobe
     to the specular layer, so that a white furnace (F = 1) reflects 1 at
     every roughness instead of losing the energy of the inter-reflections
     between microfacets that single scattering drops (up to 69 % for GGX
     at alpha 1). Isotropic roughness only; a construction flag, not
     traversed. (Default: false, the classic single-scattering model)
   - -

A texture's stored values (bitmap data, checkerboard colours) are
range-checked like constants, in RGB and mono variants; the sum
``diffuse_reflectance + specular_reflectance`` only for constants. Every
number must be finite in float32.

The model (Cook & Torrance 1982 [CookTorrance1982]; Walter et al. 2007
[Walter2007], eq. 20)::

    f(wi, wo) = specular_reflectance * D(h) G(wi, wo, h) F(wi . h) / (4 cos_i cos_o)
                + diffuse_reflectance / pi,       h = (wi + wo) / |wi + wo|

- D: Beckmann (Beckmann & Spizzichino 1963 [BeckmannSpizzichino1963]; Walter
  et al. 2007 [Walter2007], eq. 25), GGX (Walter eq. 33, Trowbridge & Reitz
  1975 [TrowbridgeReitz1975]), or Phong ``(n + 2)/(2 pi) cos^n theta_h``
  (Walter eq. 30, the Blinn-Phong lobe (Blinn 1977) [Blinn1977] normalized as
  a microfacet distribution, with n = 2/alpha^2 - 2 (Walter sec. 5.2) so that
  alpha means the same roughness), evaluated as (1 + tan^2 theta_h)^(-n/2) with
  tan^2 from the half vector's components, which keeps float32 precision where
  cos theta_h rounds to 1 (n = 2e8 at alpha 1e-4).
- G, ``smith``: G1(wi) G1(wo) from Mitsuba's ``MicrofacetDistribution``: for
  Beckmann (and for Phong, as Walter et al. 2007 [Walter2007], sec. 5.2,
  recommends) Walter's rational approximation of the Smith G1 (eq. 27,
  < 0.35 % error), so the values equal Mitsuba's built-ins; for GGX the exact
  G1 (Walter eq. 34).
  For the Phong distribution this is an approximation that creates energy at
  grazing incidence for alpha > 0.3 (albedo up to 1.34 for a mirror at alpha
  1); such a material is labelled non-physical (``self.nonphysical``).
- G, ``vcavity``: min(1, 2 (n.h)(n.wo)/(wi.h), 2 (n.h)(n.wi)/(wi.h))
  (Cook & Torrance 1982 [CookTorrance1982], eq. in sec. "The reflectance
  model"; Torrance & Sparrow 1967 [TorranceSparrow1967]), with wi.h = wo.h taken as
  |wi + wo|/2 (``half_cosine``; also for F), so that f stays reciprocal to float32
  precision at grazing incidence.
- F, ``conductor``: exact unpolarized Fresnel reflectance of a conductor
  (Moeller, *Optics*, 1988 [Moeller1988], as in Mitsuba's ``fresnel_conductor``);
  ``dielectric``: exact unpolarized dielectric Fresnel (``mi.fresnel``);
  ``schlick``: F = f0 + (1 - f0)(1 - wi.h)^5 (Schlick 1994 [Schlick1994], eq. 24).

Energy compensation (``energy_compensation=true``; Kulla & Conty 2017
[KullaConty2017], sec. "Energy compensation")::

    f_ms(wi, wo) = specular_reflectance * F_ms * (1 - E(mu_o)) (1 - E(mu_i)) / (pi (1 - E_avg))
    F_ms = F_avg^2 E_avg / (1 - F_avg (1 - E_avg)),   F_avg = 2 int_0^1 F(mu) mu dmu

with E(mu) the directional albedo of the F = 1 single-scattering lobe and E_avg = 2 int E mu dmu,
tabulated once per (distribution, masking) on a 48 x 48 (mu, alpha) grid (alpha logarithmic
from 1e-4 to 0.03, then to 2, to 1 for ``blinn``; larger alphas read the last row; the mu nodes
of each alpha crowd towards grazing incidence as alpha falls) by Gauss-Legendre quadrature (``plugins/_ms_tables.py``)
and read linearly, E_avg on 1024 alphas as the average of E as read; F_avg by 8-point Gauss-Legendre on
the material's own Fresnel term. F_ms is the energy of the second and later bounces, the series
sum_k F_avg^k E_avg (1 - E_avg)^(k-1) from k = 2 divided by the lobe's own energy 1 - E_avg; for
F = 1 it is 1. f_ms is sampled in proportion to its own dependence on wo, (1 - E(mu_o)) mu_o
(``plugins/_ms_tables.py``, ``sampling_tables``): mu_o from row j or j + 1 of a tabulated density
(377 roughnesses uniform in the tables' roughness coordinate, each piecewise linear over 64 bins of
its incidence coordinate), chosen with the linear interpolation weight about alpha, so that
``pdf()`` is the density of that mixture exactly; the azimuth uniform. Its weight f_ms cos / p is
specular_reflectance F_ms (1 - E(mu_i)) times the ratio of (1 - E(mu_o)) mu_o / (1 - E_avg) to the
tabulated density, at most ``_ms_tables.SAMPLE_BOUND`` = 2 (measured: 1.82 at most, 1.26 for GGX with
Smith). The microfacet sampler, this one and the diffuse base are chosen with probabilities in
proportion to w_s = mean(specular_reflectance F(cos_i)) E(mu_i), w_ms = mean(specular_reflectance
F_ms) (1 - E(mu_i)) and w_d = mean(diffuse_reflectance), so that for a white mirror with
Smith masking and visible-normal sampling (the microfacet lobe's own weight G1(wo) <= 1) every
weight is at most max(1 / E(mu_i), 2) (1.11 at alpha 1e-3 and
89.9 degrees, where cosine-weighted directions for f_ms drew weights up to 7.9e3).

``eval`` returns f cos(theta_o); ``sample`` picks the specular lobe with
probability P_s = w_s / (w_s + w_d), w_s = mean(specular_reflectance *
F(cos_i)), w_d = mean(diffuse_reflectance) (P_s = 1 without a base; with
``energy_compensation`` the three lobes above), draws
h from the visible normals or from D cos, reflects wi about it (Jacobian
1/(4 wo.h), Walter et al. 2007 [Walter2007], eq. 14) and returns the weight
f cos / pdf of the mixture.
The material is one-sided (black from below), like ``roughconductor``.
Polarized variants are not supported.

XML example::

    <bsdf type="cooktorrance">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.2"/>
        <string name="material" value="Au"/>
    </bsdf>

    <bsdf type="cooktorrance">
        <string name="fresnel" value="dielectric"/>
        <float name="int_ior" value="1.5"/>
        <string name="masking" value="vcavity"/>
        <rgb name="diffuse_reflectance" value="0.5, 0.1, 0.1"/>
        <float name="specular_reflectance" value="0.5"/>
    </bsdf>

References (docs/references.md):

- [CookTorrance1982] R. L. Cook and K. E. Torrance, "A Reflectance Model for
  Computer Graphics", ACM TOG 1(1), 1982.
- [TorranceSparrow1967] K. E. Torrance and E. M. Sparrow, "Theory for
  off-specular reflection from roughened surfaces", JOSA 57(9), 1967.
- [Walter2007] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet Models
  for Refraction through Rough Surfaces", EGSR 2007.
- [BeckmannSpizzichino1963] P. Beckmann and A. Spizzichino, The Scattering of
  Electromagnetic Waves from Rough Surfaces, Pergamon, 1963.
- [TrowbridgeReitz1975] T. S. Trowbridge and K. P. Reitz, "Average
  irregularity representation of a rough surface for ray reflection", JOSA
  65(5), 1975.
- [Blinn1977] J. F. Blinn, "Models of light reflection for computer
  synthesized pictures", SIGGRAPH 1977.
- [HeitzDEon2014] E. Heitz and E. d'Eon, "Importance Sampling Microfacet-Based
  BSDFs using the Distribution of Visible Normals", EGSR 2014.
- [Heitz2014] E. Heitz, "Understanding the Masking-Shadowing Function in
  Microfacet-Based BRDFs", JCGT 3(2), 2014.
- [Schlick1994] C. Schlick, "An Inexpensive BRDF Model for Physically-based
  Rendering", Computer Graphics Forum 13(3), 1994.
- [Moeller1988] K. D. Moeller, Optics, University Science Books, 1988.
- [KullaConty2017] C. Kulla and A. Conty, "Revisiting Physically Based
  Shading at Imageworks", SIGGRAPH 2017 course: Physically Based Shading
  in Theory and Practice.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Callable

from steradian.quadrature import gauss_legendre

from ._props import (boolean, channel_mean, check_constant, check_texture, choice, first, float_table, fmt_repr,
                     gather_table, is_finite32, kernel_value, texture_range, traversable_float)
from ._ms_tables import (ALPHA_GRID_MAX, N_ALPHA, N_AVG, N_MU, N_SAMPLE_ALPHA, N_SAMPLE_BINS, alpha_coordinate,
                         loss_tables, read_position, row_alpha, sampling_tables, texel_position)
from ._warps import INV_TWO_PI, expm1, log1p, pow_cos_from_tan2, rejected_direction, sample_power_cosine, tan2_theta

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "DISTRIBUTIONS", "MASKINGS", "FRESNELS", "ALPHA_MIN",
           "BLINN_SMITH_ALPHA_MAX", "Distribution", "Masking", "Fresnel", "CookTorranceParams",
           "fresnel_conductor", "fresnel_schlick", "vcavity_g", "beckmann_smith_g1", "half_cosine", "phong_exponent",
           "phong_d",
           "make_plugin"]

PLUGIN_NAME = "cooktorrance"
PLUGIN_KIND = "bsdf"

#: Mitsuba's MicrofacetDistribution clamps roughness to this; we do the same.
ALPHA_MIN = 1e-4
#: Above this roughness the Phong distribution with Beckmann's Smith G1
#: (Walter 2007 [Walter2007], sec. 5.2) creates energy at grazing incidence (measured: albedo
#: 1.006 at alpha 0.35, 1.02 at 0.4, 1.34 at 1.0, for F = 1 at 89.9 degrees).
BLINN_SMITH_ALPHA_MAX = 0.3


# ---------------------------------------------------------------------------
# Formulas (type-generic: Python floats, Dr.Jit scalars, JIT arrays, spectra)
# ---------------------------------------------------------------------------

def fresnel_conductor(cos_theta_i, eta, k):
    """Unpolarized Fresnel reflectance of a conductor with index eta + i k.

    K. D. Moeller, *Optics* (University Science Books, 1988) [Moeller1988], in the form of
    Mitsuba 3's ``fresnel_conductor`` (render/fresnel.h); written here so that
    it broadcasts over RGB and spectral arrays, which Mitsuba's binding does
    not (it takes one Float channel).
    """
    import drjit as dr
    c2 = cos_theta_i * cos_theta_i
    s2 = 1.0 - c2
    s4 = s2 * s2
    temp_1 = eta * eta - k * k - s2
    a_2_pb_2 = dr.safe_sqrt(temp_1 * temp_1 + 4.0 * k * k * eta * eta)
    a = dr.safe_sqrt(0.5 * (a_2_pb_2 + temp_1))
    term_1 = a_2_pb_2 + c2
    term_2 = 2.0 * cos_theta_i * a
    r_s = (term_1 - term_2) / (term_1 + term_2)
    term_3 = a_2_pb_2 * c2 + s4
    term_4 = term_2 * s2
    r_p = r_s * (term_3 - term_4) / (term_3 + term_4)
    return 0.5 * (r_s + r_p)


def fresnel_schlick(cos_theta_i, f0):
    """Schlick (1994, eq. 24) [Schlick1994]: F = f0 + (1 - f0)(1 - cos)^5."""
    import drjit as dr
    m = dr.clip(1.0 - cos_theta_i, 0.0, 1.0)
    m2 = m * m
    return f0 + (1.0 - f0) * (m2 * m2 * m)


def vcavity_g(cos_i, cos_o, cos_h, wi_dot_h):
    """Cook & Torrance (1982) [CookTorrance1982] V-cavity masking-shadowing
    G = min(1, 2 (n.h)(n.v)/(v.h), 2 (n.h)(n.l)/(v.h)); v.h = l.h for a
    reflection half vector (pass :func:`half_cosine`, symmetric in the two
    directions). Zero where the half vector faces away."""
    import drjit as dr
    inv = dr.select(wi_dot_h > 0, 2.0 * cos_h / wi_dot_h, 0.0)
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
    g1 = 2.0 / (1.0 + dr.erf(a) + dr.exp(-a * a) / (a * math.sqrt(math.pi)))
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


# ---------------------------------------------------------------------------
# The terms, chosen by name (one mapping per choice)
# ---------------------------------------------------------------------------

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
    return distr.sample(wi, u) if distr.sample_visible() else _d_cos_sample(distr, u)


def _d_cos_sample(distr, u):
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
    return dr.select(g1 > 0, _vcavity_G(distr, wi, wo, m) / g1, 0.0)


MASKINGS = {
    "smith": Masking(_smith_G, _smith_visible_weight),
    "vcavity": Masking(_vcavity_G, _vcavity_visible_weight),
}


@dataclass(frozen=True)
class Fresnel:
    """A Fresnel term: the properties it owns, how they are read (a dict of
    :class:`CookTorranceParams` fields) and how F is evaluated on the BSDF."""

    keys: tuple
    read: Callable   # (props) -> dict
    eval: Callable   # (bsdf, si, cos_theta, active) -> F


def _err(msg: str) -> ValueError:
    return ValueError(f"{PLUGIN_NAME}: {msg}")


def _range_message(key, what):
    return lambda vals: f"{PLUGIN_NAME}: {key} = {fmt_repr(vals)} is out of range; allowed: {what}"


def _texture_message(key, what):
    return lambda bad: f"{PLUGIN_NAME}: {key} texture reaches {bad:g}, out of range; allowed: {what}"


def _checked(props, key, lo, hi, what):
    check_constant(props, key, lo, hi, _range_message(key, what))


def _checked_texture(key, tex, lo, hi, what):
    return check_texture(tex, lo, hi, _texture_message(key, what))


def _available_conductors() -> list[str]:
    import mitsuba as mi
    d = os.path.join(os.path.dirname(mi.__file__), "data", "ior")
    try:
        names = {f[: -len(".k.spd")] for f in os.listdir(d) if f.endswith(".k.spd")}
    except OSError:
        return []
    return sorted(n for n in names if os.path.exists(os.path.join(d, n + ".eta.spd")))


def _ior_texture(filename):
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


def _read_conductor(props):
    material = None
    if "material" in props:
        name = str(props.get("material"))
        if "eta" in props or "k" in props:
            raise _err("give either material or eta/k, not both")
        if name.lower() != "none":
            known = _available_conductors()
            if name not in known:
                raise _err(f"unknown material {name!r}; allowed: {', '.join(known)}")
            return {"eta_tex": _ior_texture(f"data/ior/{name}.eta.spd"),
                    "k_tex": _ior_texture(f"data/ior/{name}.k.spd"), "material": name}
    what = "finite and >= 0"
    for key in ("eta", "k"):
        _checked(props, key, 0.0, math.inf, what)
    return {"eta_tex": _checked_texture("eta", props.get_unbounded_texture("eta", 0.0), 0.0, math.inf, what),
            "k_tex": _checked_texture("k", props.get_unbounded_texture("k", 1.0), 0.0, math.inf, what),
            "material": material}


def _ior_value(props, key, default_name, default):
    import mitsuba as mi
    if key not in props:
        return default
    if props.type(key) == mi.Properties.Type.Float:
        v = float(props.get(key))
    else:
        try:
            v = float(mi.lookup_ior(props, key, default_name))
        except Exception as e:  # Mitsuba lists the known names
            raise _err(f"{key}: {str(e).splitlines()[-1]}") from None
    if not (is_finite32(v) and v > 0):
        raise _err(f"{key} = {v} is out of range; allowed: a finite number > 0")
    return v


def _read_dielectric(props):
    int_ior = _ior_value(props, "int_ior", "bk7", 1.5046)
    ext_ior = _ior_value(props, "ext_ior", "air", 1.000277)
    return {"int_ior": int_ior, "ext_ior": ext_ior, "eta": int_ior / ext_ior}


def _read_schlick(props):
    _checked(props, "f0", 0.0, 1.0, "[0, 1]")
    return {"f0": _checked_texture("f0", props.get_texture("f0", 0.04), 0.0, 1.0, "[0, 1]")}


def _conductor_F(bsdf, si, cos_theta, active):
    return fresnel_conductor(cos_theta, bsdf.m_eta_tex.eval(si, active), bsdf.m_k_tex.eval(si, active))


def _dielectric_F(bsdf, si, cos_theta, active):
    import mitsuba as mi
    return mi.fresnel(cos_theta, kernel_value(bsdf.m_eta))[0]


def _schlick_F(bsdf, si, cos_theta, active):
    return fresnel_schlick(cos_theta, bsdf.m_f0.eval(si, active))


FRESNELS = {
    "conductor": Fresnel(("eta", "k", "material"), _read_conductor, _conductor_F),
    "dielectric": Fresnel(("int_ior", "ext_ior"), _read_dielectric, _dielectric_F),
    "schlick": Fresnel(("f0",), _read_schlick, _schlick_F),
}


# ---------------------------------------------------------------------------
# The parameters (pbrt-v4's Create() pattern: read and checked once)
# ---------------------------------------------------------------------------

def _read_roughness(props, distribution: str) -> dict:
    """Roughness: float or texture, isotropic or anisotropic (the rules of
    Mitsuba's ``MicrofacetDistribution(props)``)."""
    d = DISTRIBUTIONS[distribution]
    a_hi = d.alpha_max
    a_range = "a finite number in [0, 1] (distribution=blinn needs n = 2/alpha^2 - 2 >= 0)" \
        if math.isfinite(a_hi) else "a finite number >= 0"
    if "alpha_u" in props or "alpha_v" in props:
        if "alpha_u" not in props or "alpha_v" not in props:
            raise _err("give both alpha_u and alpha_v (or alpha alone)")
        if "alpha" in props:
            raise _err("give either alpha or alpha_u/alpha_v, not both")
        if d.isotropic:
            raise _err(f"distribution={distribution} is isotropic: give alpha, not alpha_u/alpha_v")
        for key in ("alpha_u", "alpha_v"):
            _checked(props, key, 0.0, a_hi, a_range)
        return {"alpha_u": _checked_texture("alpha_u", props.get_texture("alpha_u"), 0.0, a_hi, a_range),
                "alpha_v": _checked_texture("alpha_v", props.get_texture("alpha_v"), 0.0, a_hi, a_range),
                "anisotropic": True}
    _checked(props, "alpha", 0.0, a_hi, a_range)
    alpha = _checked_texture("alpha", props.get_texture("alpha", 0.1), 0.0, a_hi, a_range)
    return {"alpha_u": alpha, "alpha_v": alpha, "anisotropic": False}


def _phong_smith_note(distribution, masking, alpha_tex) -> str | None:
    """The non-physical label of the Phong distribution with Smith masking at alpha > 0.3."""
    if distribution != "blinn" or masking != "smith":
        return None
    # Texture::max() raises for a bitmap in Mitsuba 3.9: read the stored
    # values instead; where they cannot be read, label conservatively.
    alpha_max = texture_range(alpha_tex)[1]
    if alpha_max is not None and alpha_max <= BLINN_SMITH_ALPHA_MAX + 1e-6:
        return None
    # Measured (tests/test_cooktorrance.py): albedo up to 1.34 for a perfect
    # mirror at alpha = 1, 89.9 degrees.
    return (f"cooktorrance: distribution=blinn with masking=smith (Walter's Beckmann G1 "
            f"approximation) gains energy at grazing angles for alpha > "
            f"{BLINN_SMITH_ALPHA_MAX}; masking=vcavity does not")


def _read_reflectances(props) -> dict:
    """The specular scale and the Lambertian base (None where not given)."""
    rs = check_constant(props, "specular_reflectance", 0.0, 1.0, _range_message("specular_reflectance", "[0, 1]"))
    rd = check_constant(props, "diffuse_reflectance", 0.0, 1.0, _range_message("diffuse_reflectance", "[0, 1]"))
    if rd is not None:
        # Sufficient condition for albedo <= 1: the specular lobe's albedo is
        # at most specular_reflectance (F <= 1, and Smith's G1 normalization,
        # Heitz 2014 [Heitz2014] eq. 8), so rho_d + rho_s <= 1.
        rs_ = rs if rs is not None else ([1.0] if "specular_reflectance" not in props else None)
        if rs_ is not None:
            n = max(len(rs_), len(rd))
            tot = max(rs_[i % len(rs_)] + rd[i % len(rd)] for i in range(n))
            if tot > 1.0 + 1e-6:
                raise _err(f"diffuse_reflectance + specular_reflectance = {tot:g} (specular_reflectance "
                           "defaults to 1); allowed: a sum <= 1 per channel, so that no energy is created")
    out = {"specular": None, "diffuse": None}
    for field, key, default in (("specular", "specular_reflectance", 1.0), ("diffuse", "diffuse_reflectance", 0.0)):
        if key in props:
            out[field] = _checked_texture(key, props.get_texture(key, default), 0.0, 1.0 + 1e-6, "[0, 1]")
    return out


@dataclass(frozen=True)
class CookTorranceParams:
    """The checked parameters of a ``cooktorrance`` BSDF (textures are Mitsuba objects)."""

    distribution: str
    masking: str
    fresnel: str
    alpha_u: object
    alpha_v: object
    anisotropic: bool
    sample_visible: bool
    specular: object = None     # texture or None (no scale)
    diffuse: object = None      # texture or None (no base)
    eta_tex: object = None      # fresnel=conductor
    k_tex: object = None
    material: str | None = None
    int_ior: float | None = None  # fresnel=dielectric
    ext_ior: float | None = None
    eta: float | None = None
    f0: object = None           # fresnel=schlick
    nonphysical: str | None = None
    energy_compensation: bool = False  # Kulla & Conty 2017 [KullaConty2017] multiple-scattering lobe

    @classmethod
    def from_props(cls, props) -> "CookTorranceParams":
        """Read ``props``; ValueError with one line naming the parameter and its allowed values."""
        distribution = choice(props, PLUGIN_NAME, "distribution", "beckmann", tuple(DISTRIBUTIONS))
        masking = choice(props, PLUGIN_NAME, "masking", "smith", tuple(MASKINGS))
        fresnel = choice(props, PLUGIN_NAME, "fresnel", "conductor", tuple(FRESNELS))
        fields = _read_roughness(props, distribution)
        nonphysical = _phong_smith_note(distribution, masking, fields["alpha_u"])
        for name, term in FRESNELS.items():
            if name == fresnel:
                fields.update(term.read(props))
                continue
            for key in term.keys:
                if key in props:
                    raise _err(f"{key} applies only to fresnel={name} (fresnel is {fresnel})")
        fields.update(_read_reflectances(props))
        sample_visible = boolean(props, PLUGIN_NAME, "sample_visible", True) \
            and DISTRIBUTIONS[distribution].visible_normals
        compensate = boolean(props, PLUGIN_NAME, "energy_compensation", False)
        if compensate and fields["anisotropic"]:
            raise _err("energy_compensation = true needs an isotropic roughness (alpha), "
                       "not alpha_u/alpha_v: its albedo tables are isotropic")
        return cls(distribution=distribution, masking=masking, fresnel=fresnel, sample_visible=sample_visible,
                   nonphysical=nonphysical, energy_compensation=compensate, **fields)


#: 8-point Gauss-Legendre nodes and weights on [0, 1] for F_avg (Python floats, baked into kernels).
_FAVG_NODES = tuple(zip(*(v.tolist() for v in gauss_legendre(8, 0.0, 1.0))))


def make_plugin():
    import drjit as dr
    import mitsuba as mi

    jit = dr.is_jit_v(mi.Float)

    class CookTorrance(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            p = CookTorranceParams.from_props(props)
            self.m_distribution, self.m_masking, self.m_fresnel = p.distribution, p.masking, p.fresnel
            self._D_terms, self._G_terms, self._F_terms = (DISTRIBUTIONS[p.distribution], MASKINGS[p.masking],
                                                           FRESNELS[p.fresnel])
            self.m_alpha_u, self.m_alpha_v, self.m_anisotropic = p.alpha_u, p.alpha_v, p.anisotropic
            self.m_eta_tex, self.m_k_tex, self.m_material = p.eta_tex, p.k_tex, p.material
            self.m_int_ior, self.m_ext_ior, self.m_f0 = p.int_ior, p.ext_ior, p.f0
            if p.eta is not None:  # traversable in every variant (a plain float is not, in scalar ones)
                self.m_eta = traversable_float(p.eta)
            self.m_specular, self.m_diffuse = p.specular, p.diffuse
            self.m_sample_visible = p.sample_visible
            self.m_type = getattr(mi.MicrofacetType, self._D_terms.mitsuba_type)
            if p.nonphysical:
                self.nonphysical = p.nonphysical
            self.m_ms_E = self.m_ms_Eavg = None
            if p.energy_compensation:
                # the losses 1 - E and 1 - E_avg (plugins/_ms_tables.py): float32 keeps their precision
                table, avg = loss_tables(p.distribution, p.masking)
                linear = dict(filter_mode=dr.FilterMode.Linear, wrap_mode=dr.WrapMode.Clamp)
                self.m_ms_E = mi.Texture2f(mi.TensorXf(table.astype("float32")[..., None]), **linear)
                self.m_ms_Eavg = mi.Texture1f(mi.TensorXf(avg.astype("float32")[:, None]), **linear)
                self.m_ms_alpha_max = ALPHA_GRID_MAX[p.distribution]
                # the sampler of the compensation lobe, in proportion to (1 - E(mu_o)) mu_o
                tables = sampling_tables(p.distribution, p.masking)
                self.m_ms_k, self.m_ms_log_scale = float_table(tables.k), float_table(tables.log_scale)
                self.m_ms_density, self.m_ms_cdf = float_table(tables.density), float_table(tables.cdf)

            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            if self.m_anisotropic:
                glossy = glossy | mi.BSDFFlags.Anisotropic
            self.m_components = [glossy]
            flags = glossy
            if self.m_diffuse is not None:
                diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
                self.m_components.append(diffuse)
                flags = flags | diffuse
            self.m_flags = flags


        # ---- the pieces -----------------------------------------------------

        def _alphas(self, si, active):
            au = dr.maximum(self.m_alpha_u.eval_1(si, active), ALPHA_MIN)
            av = au if not self.m_anisotropic else dr.maximum(self.m_alpha_v.eval_1(si, active), ALPHA_MIN)
            return au, av

        def _smith(self, au, av):
            """Mitsuba's distribution for D (Beckmann/GGX) and Smith G1; for
            the Phong distribution its Beckmann G1 (Walter 2007 [Walter2007], sec. 5.2)."""
            return mi.MicrofacetDistribution(self.m_type, au, av, self.m_sample_visible)

        def _visible_scale(self, distr, wi, au, av):
            """The density of Mitsuba's visible-normal samples over the one its ``pdf`` and
            ``smith_g1`` give: Heitz & d'Eon's (2014) [HeitzDEon2014] D_wi(m) = G1(wi) D(m)
            (wi.m) / cos_i, which Mitsuba's Beckmann sampler draws with the exact G1(wi)
            (:func:`beckmann_smith_g1`) while its pdf and the weight G / G1(wi) use the rational
            approximation: within 0.31 % of 1, beyond 1e-4 where alpha tan(theta_i) > 0.46 (1/a,
            a the argument of G1; the approximation is 1 from a = 1.6 on, G1 0.9982 there;
            measured: the mean weight then differs from the integral of eval by this ratio).
            1 for GGX (exact G1)."""
            if not self.m_sample_visible or self.m_type != mi.MicrofacetType.Beckmann:
                return 1.0
            return beckmann_smith_g1(wi, au, av) / distr.smith_g1(wi, mi.Vector3f(0.0, 0.0, 1.0))

        def _D(self, distr, au, m):
            return self._D_terms.D(distr, au, m)

        def _G(self, distr, wi, wo, m):
            return self._G_terms.G(distr, wi, wo, m)

        def _F(self, si, cos_theta, active):
            return self._F_terms.eval(self, si, cos_theta, active)

        def _pdf_m(self, distr, au, wi, m):
            """Density of the sampled microfacet normal (solid angle of m)."""
            return self._D_terms.pdf_m(distr, au, wi, m)

        def _sample_m(self, distr, au, wi, u):
            return self._D_terms.sample_m(distr, au, wi, u)

        def _alpha_position(self, au, n):
            # the tables' alpha nodes are uniform in alpha_coordinate (plugins/_ms_tables.py)
            return texel_position(alpha_coordinate(au, self.m_ms_alpha_max), n)

        def _loss(self, mu, au):
            """1 - E(mu) of the F = 1 single-scattering lobe at roughness au, from the table: its
            rows j and j + 1 about au (linear in its roughness coordinate), each read where its cosine has the
            same alpha / mu for smooth surfaces (plugins/_ms_tables.py, read_position; _read there
            is the same in float64)."""
            y = alpha_coordinate(au, self.m_ms_alpha_max) * (N_ALPHA - 1)
            j = dr.minimum(dr.floor(y), N_ALPHA - 2)
            t = y - j
            out = 0.0
            for offset, weight in ((0.0, 1.0 - t), (1.0, t)):
                row = j + offset
                x = dr.minimum(read_position(mu, au, row_alpha(row, self.m_ms_alpha_max)), 1.0)
                # (row + 0.5) / N_ALPHA is a row's centre: the bilinear read takes that row alone
                pos = mi.Point2f(texel_position(x, N_MU), (row + 0.5) / N_ALPHA)
                out = out + weight * self.m_ms_E.eval(pos)[0]
            return out

        def _ms_terms(self, si, cos_i, au, active):
            """(specular_reflectance * F_ms, 1 - E(mu_i), 1 - E_avg) of Kulla & Conty's (2017)
            [KullaConty2017] multiple-scattering lobe."""
            loss_avg = self.m_ms_Eavg.eval(mi.Point1f(self._alpha_position(au, N_AVG)))[0]
            f_avg = 0.0
            for mu, w in _FAVG_NODES:  # F_avg = 2 int F(mu) mu dmu
                f_avg = f_avg + (2.0 * w * mu) * self._F(si, mi.Float(mu), active)
            # F_ms = F_avg^2 E_avg / (1 - F_avg (1 - E_avg))
            f_ms = f_avg * f_avg * (1.0 - loss_avg) / (1.0 - f_avg * loss_avg)
            if self.m_specular is not None:
                f_ms = f_ms * self.m_specular.eval(si, active)
            return f_ms, self._loss(cos_i, au), loss_avg

        def _ms_value(self, si, cos_i, cos_o, au, active):
            """f_ms cos(theta_o); zero where the table loses nothing (1 - E_avg = 0)."""
            f_ms, loss_i, loss_avg = self._ms_terms(si, cos_i, au, active)
            loss_o = self._loss(cos_o, au)
            value = f_ms * (loss_o * loss_i * cos_o / (math.pi * dr.maximum(loss_avg, 1e-30)))
            return dr.select(active & (loss_avg > 0), value, 0.0)

        def _lobe_probs(self, si, cos_i, au, has_diff, active):
            """(P_s, P_ms, P_d): the probabilities of sampling the microfacet lobe, the
            multiple-scattering lobe and the diffuse base, each in proportion to its energy for a
            grey material (w_s = F(cos_i) E(mu_i), w_ms = F_ms (1 - E(mu_i)), w_d = rho_d, each
            times specular_reflectance where it applies; E = 1 without compensation), so that
            the mixture's weight f cos / pdf stays within about (w_s + w_ms + w_d) times the
            larger of each lobe's own weight over its energy (detached: a sampling decision,
            not part of the model). P_d = 1 - P_s - P_ms with a base, P_ms = 1 - P_s without:
            the intervals of sample1 that :meth:`sample` uses."""
            has_ms = self.m_ms_E is not None
            if not has_diff and not has_ms:
                return 1.0, 0.0, 0.0
            ws = self._F(si, cos_i, active)
            if self.m_specular is not None:
                ws = ws * self.m_specular.eval(si, active)
            wms = 0.0
            if has_ms:
                f_ms, loss_i, loss_avg = self._ms_terms(si, cos_i, au, active)
                ws = ws * (1.0 - loss_i)
                wms = dr.select(loss_avg > 0, channel_mean(f_ms) * loss_i, 0.0)
            ws = channel_mean(ws)
            wd = channel_mean(self.m_diffuse.eval(si, active)) if has_diff else 0.0
            tot = ws + wms + wd
            ps = dr.detach(dr.select(tot > 0, ws / dr.maximum(tot, 1e-20), 1.0))
            if not has_diff:
                return ps, 1.0 - ps, 0.0
            if not has_ms:
                return ps, 0.0, 1.0 - ps
            pms = dr.detach(dr.select(tot > 0, wms / dr.maximum(tot, 1e-20), 0.0))
            return ps, pms, dr.maximum(1.0 - ps - pms, 0.0)

        def _ms_rows(self, au):
            """(j, t): the compensation sampler draws from row j or j + 1 of its tables with
            probabilities 1 - t and t (linear in the roughness coordinate, plugins/_ms_tables.py)."""
            y = alpha_coordinate(au, self.m_ms_alpha_max) * (N_SAMPLE_ALPHA - 1)
            j = dr.minimum(dr.floor(y), N_SAMPLE_ALPHA - 2)
            return mi.UInt32(j), y - j

        def _ms_row_pdf(self, row, mu):
            """Density per unit mu of one row of the compensation sampler: the piecewise-linear
            density in the row's p = log(1 + mu/k) / log(1 + 1/k), each bin with the probability
            of its CDF step (exactly what :meth:`_ms_sample_mu` draws), times dp/dmu."""
            k = gather_table(self.m_ms_k, row)
            scale = gather_table(self.m_ms_log_scale, row)
            x = dr.clip(log1p(mu / k) / scale, 0.0, 1.0) * N_SAMPLE_BINS
            b = dr.minimum(dr.floor(x), N_SAMPLE_BINS - 1)
            s = x - b
            at = row * (N_SAMPLE_BINS + 1) + mi.UInt32(b)
            h0, h1 = gather_table(self.m_ms_density, at), gather_table(self.m_ms_density, at + 1)
            step = gather_table(self.m_ms_cdf, at + 1) - gather_table(self.m_ms_cdf, at)
            in_p = step * N_SAMPLE_BINS * (h0 + s * (h1 - h0)) / (0.5 * (h0 + h1))
            return in_p / ((mu + k) * scale)

        def _ms_pdf(self, au, cos_o, active):
            """Solid-angle density of the compensation sampler (the mixture of its two rows
            about au, uniform in azimuth): the density in mu over 2 pi."""
            j, t = self._ms_rows(au)
            mu = dr.clip(cos_o, 0.0, 1.0)  # guarded: scalar variants evaluate inactive lanes too
            p = (1.0 - t) * self._ms_row_pdf(j, mu) + t * self._ms_row_pdf(j + 1, mu)
            return dr.select(active, p * INV_TWO_PI, 0.0)

        def _ms_sample_mu(self, au, u_row, u_mu):
            """mu drawn from the compensation sampler's density (Kulla & Conty 2017
            [KullaConty2017]: in proportion to (1 - E(mu)) mu): row j + 1 where u_row < t, else
            row j; the bin by the row's CDF; within the bin p by inverting the linear density's
            quadratic CDF; mu = k expm1(p log(1 + 1/k))."""
            j, t = self._ms_rows(au)
            row = dr.select(u_row < t, j + 1, j)
            base = row * (N_SAMPLE_BINS + 1)
            b = dr.binary_search(0, N_SAMPLE_BINS - 1,
                                 lambda i: gather_table(self.m_ms_cdf, base + i + 1) <= u_mu)
            at = base + b
            c0, c1 = gather_table(self.m_ms_cdf, at), gather_table(self.m_ms_cdf, at + 1)
            h0, h1 = gather_table(self.m_ms_density, at), gather_table(self.m_ms_density, at + 1)
            r = dr.clip((u_mu - c0) / (c1 - c0), 0.0, 1.0)
            # the root s in [0, 1] of h0 s + (h1 - h0) s^2 / 2 = r (h0 + h1) / 2, in the form
            # without cancellation (h0 = h1 gives s = r; h0 = 0 gives sqrt(r))
            s = r * (h0 + h1) / (h0 + dr.sqrt(dr.maximum(h0 * h0 + r * (h1 * h1 - h0 * h0), 0.0)))
            p = (mi.Float(b) + dr.minimum(s, 1.0)) * (1.0 / N_SAMPLE_BINS)
            k = gather_table(self.m_ms_k, row)
            return dr.minimum(k * expm1(p * gather_table(self.m_ms_log_scale, row)), 1.0)

        def _ms_sample(self, au, u_row, sample2):
            """A direction drawn from the compensation sampler: mu by :meth:`_ms_sample_mu`,
            the azimuth uniform."""
            mu = self._ms_sample_mu(au, u_row, sample2.x)
            sin_o = dr.safe_sqrt((1.0 - mu) * (1.0 + mu))
            s_phi, c_phi = dr.sincos(2.0 * math.pi * sample2.y)
            return mi.Vector3f(sin_o * c_phi, sin_o * s_phi, mu)

        def _eval_pdf(self, ctx, si, wo, active, want_value=True, want_pdf=True):
            wi = si.wi
            cos_i = mi.Frame3f.cos_theta(wi)
            cos_o = mi.Frame3f.cos_theta(wo)
            active = active & (cos_i > 0) & (cos_o > 0)
            has_spec = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            has_diff = self.m_diffuse is not None and ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 1)

            value = mi.UnpolarizedSpectrum(0.0)
            pdf_s = mi.Float(0.0)
            if has_spec:
                H = dr.normalize(wi + wo)
                au, av = self._alphas(si, active)
                distr = self._smith(au, av)
                ok = active & (dr.dot(wi, H) > 0) & (dr.dot(wo, H) > 0)
                D = self._D(distr, au, H)
                if want_value:
                    G = self._G(distr, wi, wo, H)
                    # F at the reciprocal wi . h (half_cosine), as G
                    spec = self._F(si, half_cosine(wi, wo), ok) * (D * G / (4.0 * cos_i))
                    if self.m_specular is not None:
                        spec = spec * self.m_specular.eval(si, ok)
                    value = dr.select(ok & (D != 0), spec, 0.0)
                if want_pdf:
                    if self.m_sample_visible:
                        # Heitz & d'Eon (2014) [HeitzDEon2014]: p(m) = D G1(wi) (wi.m) / cos_i; 1/(4 wo.m).
                        p = D * distr.smith_g1(wi, H) * self._visible_scale(distr, wi, au, av) / (4.0 * cos_i)
                    else:
                        p = self._pdf_m(distr, au, wi, H) / (4.0 * dr.dot(wo, H))
                    pdf_s = dr.select(ok, p, 0.0)
            has_ms = has_spec and self.m_ms_E is not None
            if not has_diff and not has_ms:
                return value, pdf_s
            if has_ms and want_value:
                value = value + self._ms_value(si, cos_i, cos_o, au, active)
            if has_diff and want_value:
                rd = self.m_diffuse.eval(si, active)
                value = value + dr.select(active, rd * (cos_o / math.pi), 0.0)
            pdf = pdf_s
            if want_pdf:
                pdf_d = dr.select(active, cos_o / math.pi, 0.0)
                if has_spec:
                    ps, pms, pd = self._lobe_probs(si, cos_i, au, has_diff, active)
                    pdf = ps * pdf_s
                    if has_ms:
                        pdf = pdf + pms * self._ms_pdf(au, cos_o, active)
                    if has_diff:
                        pdf = pdf + pd * pdf_d
                else:
                    pdf = pdf_d
            return value, pdf

        # ---- Mitsuba's BSDF interface ---------------------------------------

        def sample(self, ctx, si, sample1, sample2, active=True):
            wi = si.wi
            cos_i = mi.Frame3f.cos_theta(wi)
            active = active & (cos_i > 0)
            has_spec = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            has_diff = self.m_diffuse is not None and ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 1)
            bs = mi.BSDFSample3f()
            bs.eta = 1.0
            if not has_spec and not has_diff:
                bs.wo = mi.Vector3f(0.0, 0.0, -1.0)  # nothing sampled: below the horizon
                bs.pdf = mi.Float(0.0)
                return bs, mi.Spectrum(0.0)

            if has_spec:
                au, av = self._alphas(si, active)
                distr = self._smith(au, av)
                m, pdf_m = self._sample_m(distr, au, wi, sample2)
                wo_s = mi.reflect(wi, m)

            if has_spec and not has_diff and self.m_ms_E is None:
                # Pure specular lobe: the weight in closed form (D cancels), as
                # Mitsuba's roughconductor.
                wo = wo_s
                cos_o = mi.Frame3f.cos_theta(wo)
                wi_m = dr.dot(wi, m)
                ok = active & (pdf_m > 0) & (cos_o > 0) & (wi_m > 0)
                if self.m_sample_visible:
                    # the samples' density carries the exact G1(wi) (_visible_scale); so do pdf and weight
                    scale = self._visible_scale(distr, wi, au, av)
                    w = self._G_terms.visible_weight(distr, wi, wo, m) / scale
                    pdf_m = pdf_m * scale
                else:
                    w = self._G(distr, wi, wo, m) * wi_m / (cos_i * mi.Frame3f.cos_theta(m))
                weight = self._F(si, wi_m, ok) * w
                if self.m_specular is not None:
                    weight = weight * self.m_specular.eval(si, ok)
                # A rejected sample gets a finite direction below the horizon
                # (blendbsdf re-evaluates its other BSDF there; _warps.rejected_direction)
                bs.wo = rejected_direction(wo, ok)
                bs.pdf = dr.select(ok, pdf_m / (4.0 * dr.dot(wo, m)), 0.0)
                bs.sampled_component = mi.UInt32(0)
                bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
                return bs, dr.select(ok, mi.Spectrum(weight), 0.0)

            # One-sample mixture of the microfacet lobe, the multiple-scattering lobe and the
            # Lambertian base: sample1 in [0, P_s), [P_s, P_s + P_ms), the rest
            if has_spec:
                ps, pms, _ = self._lobe_probs(si, cos_i, au, has_diff, active)
                pick_s = sample1 < ps
                wo = wo_s
                if self.m_ms_E is not None:
                    # sample1 >= ps, not ~pick_s: scalar variants' masks are Python bools
                    pick_ms = (sample1 >= ps) & (sample1 < ps + pms) if has_diff else sample1 >= ps
                    u_row = (sample1 - ps) / dr.maximum(pms, 1e-30)
                    wo = dr.select(pick_ms, self._ms_sample(au, u_row, sample2), wo)
                else:
                    pick_ms = mi.Bool(False) if jit else False
                if has_diff:
                    wo = dr.select(pick_s | pick_ms, wo, mi.warp.square_to_cosine_hemisphere(sample2))
            else:
                pick_s = pick_ms = mi.Bool(False) if jit else False
                wo = mi.warp.square_to_cosine_hemisphere(sample2)
            value, pdf = self._eval_pdf(ctx, si, wo, active)
            ok = active & (pdf > 0) & (mi.Frame3f.cos_theta(wo) > 0)
            bs.wo = rejected_direction(wo, ok)
            bs.pdf = dr.select(ok, pdf, 0.0)
            glossy = pick_s | pick_ms  # the multiple-scattering lobe belongs to the specular layer
            bs.sampled_component = dr.select(glossy, mi.UInt32(0), mi.UInt32(1))
            bs.sampled_type = dr.select(glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                        mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
            return bs, dr.select(ok, mi.Spectrum(value / dr.maximum(pdf, 1e-30)), 0.0)

        def eval(self, ctx, si, wo, active=True):
            return mi.Spectrum(self._eval_pdf(ctx, si, wo, active, True, False)[0])

        def pdf(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active, False, True)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            value, pdf = self._eval_pdf(ctx, si, wo, active, True, True)
            return mi.Spectrum(value), pdf

        def traverse(self, cb):
            dflags = mi.ParamFlags.Differentiable
            disc = mi.ParamFlags.Differentiable | mi.ParamFlags.Discontinuous
            if self.m_anisotropic:
                cb.put("alpha_u", self.m_alpha_u, disc)
                cb.put("alpha_v", self.m_alpha_v, disc)
            else:
                cb.put("alpha", self.m_alpha_u, disc)
            if self.m_fresnel == "conductor":
                cb.put("eta", self.m_eta_tex, disc)
                cb.put("k", self.m_k_tex, disc)
            elif self.m_fresnel == "dielectric":
                cb.put("eta", self.m_eta, mi.ParamFlags.NonDifferentiable | mi.ParamFlags.Discontinuous)
            else:
                cb.put("f0", self.m_f0, dflags)
            if self.m_specular is not None:
                cb.put("specular_reflectance", self.m_specular, dflags)
            if self.m_diffuse is not None:
                cb.put("diffuse_reflectance", self.m_diffuse, dflags)

        def parameters_changed(self, keys=[]):
            # Keep the scalar parameter opaque so that a new value reuses the
            # compiled kernel instead of being baked in as a literal; textures
            # do the same for their own values.
            if jit and self.m_fresnel == "dielectric":
                dr.make_opaque(self.m_eta)

        def to_string(self):
            def ind(obj):
                return str(obj).replace("\n", "\n  ")
            lines = [f"distribution = {self.m_distribution}", f"masking = {self.m_masking}",
                     f"fresnel = {self.m_fresnel}",
                     f"sample_visible = {str(self.m_sample_visible).lower()}",
                     f"energy_compensation = {str(self.m_ms_E is not None).lower()}"]
            if self.m_anisotropic:
                lines += [f"alpha_u = {ind(self.m_alpha_u)}", f"alpha_v = {ind(self.m_alpha_v)}"]
            else:
                lines.append(f"alpha = {ind(self.m_alpha_u)}")
            if self.m_fresnel == "conductor":
                if self.m_material:
                    lines.append(f"material = {self.m_material}")
                lines += [f"eta = {ind(self.m_eta_tex)}", f"k = {ind(self.m_k_tex)}"]
            elif self.m_fresnel == "dielectric":
                lines += [f"int_ior = {self.m_int_ior}", f"ext_ior = {self.m_ext_ior}"]
            else:
                lines.append(f"f0 = {ind(self.m_f0)}")
            if self.m_specular is not None:
                lines.append(f"specular_reflectance = {ind(self.m_specular)}")
            if self.m_diffuse is not None:
                lines.append(f"diffuse_reflectance = {ind(self.m_diffuse)}")
            return "CookTorrance[\n  " + ",\n  ".join(lines) + "\n]"

    return CookTorrance
