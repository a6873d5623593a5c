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
     complex index of refraction relative to the outside. Allowed: 0 to
     1e9 (float32: the conductor's Fresnel term takes fourth powers; measured
     finite to 2e9, NaN from 4e9). ``fresnel=dielectric``: ``eta`` is exposed as the float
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
     with sin(theta_m) = tan cos (``_microfacet.d_cos_sample``), exact to float32 at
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
from dataclasses import dataclass
from typing import Callable

from ._fresnel import fresnel_average, fresnel_conductor, fresnel_dielectric, fresnel_schlick
from ._ior import available_conductors, ior_texture, ior_value
from ._microfacet import DISTRIBUTIONS, MASKINGS, half_cosine, safe_quotient, visible_scale
from ._ms_tables import Compensation, multiple_scattering_fresnel
from ._props import Spec, channel_mean, kernel_value, param, texture_range, traversable_float
from ._warps import rejected_direction

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "FRESNELS", "SPEC", "ALPHA_MIN", "BLINN_SMITH_ALPHA_MAX",
           "Fresnel", "CookTorranceParams", "make_plugin"]

PLUGIN_NAME = "cooktorrance"
PLUGIN_KIND = "bsdf"

#: Mitsuba's MicrofacetDistribution clamps roughness to this; we do the same.
ALPHA_MIN = 1e-4
#: Above this roughness the Phong distribution with Beckmann's Smith G1
#: (Walter 2007 [Walter2007], sec. 5.2) creates energy at grazing incidence (measured: albedo
#: 1.006 at alpha 0.35, 1.02 at 0.4, 1.34 at 1.0, for F = 1 at 89.9 degrees).
BLINN_SMITH_ALPHA_MAX = 0.3


# ---------------------------------------------------------------------------
# The Fresnel terms by name: the properties each owns, how they are read, F on the BSDF
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Fresnel:
    """A Fresnel term: the properties it owns, how they are read (a dict of
    :class:`CookTorranceParams` fields) and how F is evaluated on the BSDF."""

    keys: tuple
    read: Callable   # (props) -> dict
    eval: Callable   # (bsdf, si, cos_theta, active) -> F


def _read_conductor(props):
    material = None
    if "material" in props:
        name = str(props.get("material"))
        if "eta" in props or "k" in props:
            raise SPEC.error("give either material or eta/k, not both")
        if name.lower() != "none":
            known = available_conductors()
            if name not in known:
                raise SPEC.error(f"unknown material {name!r}; allowed: {', '.join(known)}")
            return {"eta_tex": ior_texture(f"data/ior/{name}.eta.spd"),
                    "k_tex": ior_texture(f"data/ior/{name}.k.spd"), "material": name}
    for key in ("eta", "k"):
        SPEC.constant(props, key)
    return {"eta_tex": SPEC.texture(props.get_unbounded_texture("eta", SPEC["eta"].default), "eta"),
            "k_tex": SPEC.texture(props.get_unbounded_texture("k", SPEC["k"].default), "k"),
            "material": material}


def _read_ior(props, key):
    return SPEC.value(key, ior_value(props, PLUGIN_NAME, key, _IOR_NAMES[key], SPEC[key].default))


#: The names of the default indices (Mitsuba's lookup_ior table).
_IOR_NAMES = {"int_ior": "bk7", "ext_ior": "air"}


def _read_dielectric(props):
    int_ior, ext_ior = _read_ior(props, "int_ior"), _read_ior(props, "ext_ior")
    return {"int_ior": int_ior, "ext_ior": ext_ior, "eta": int_ior / ext_ior}


def _read_schlick(props):
    SPEC.constant(props, "f0")
    return {"f0": SPEC.texture(props.get_texture("f0", SPEC["f0"].default), "f0")}


def _conductor_F(bsdf, si, cos_theta, active):
    return fresnel_conductor(cos_theta, bsdf.m_eta_tex.eval(si, active), bsdf.m_k_tex.eval(si, active))


def _dielectric_F(bsdf, si, cos_theta, active):
    return fresnel_dielectric(cos_theta, kernel_value(bsdf.m_eta))


def _schlick_F(bsdf, si, cos_theta, active):
    return fresnel_schlick(cos_theta, bsdf.m_f0.eval(si, active))


FRESNELS = {
    "conductor": Fresnel(("eta", "k", "material"), _read_conductor, _conductor_F),
    "dielectric": Fresnel(("int_ior", "ext_ior"), _read_dielectric, _dielectric_F),
    "schlick": Fresnel(("f0",), _read_schlick, _schlick_F),
}


# ---------------------------------------------------------------------------
# The parameters: declared once (plugins/_props.py), read and checked once
# ---------------------------------------------------------------------------

_ALPHA = dict(lo=0.0, allowed="a finite number >= 0")
#: The conductor's eta and k: its Fresnel term (Mitsuba's fresnel_conductor) takes fourth powers of them,
#: which overflow float32 near (3.4e38 / 4)^(1/4) ~ 3e9; measured (eval at 200 angles, eta = k): finite
#: to 2e9, NaN from 4e9.
ETA_K_MAX = 1e9
_ETA_K = "[0, 1e9] (float32: the conductor's Fresnel term takes fourth powers)"
_BLINN_ALPHA = "a finite number in [0, 1] (distribution=blinn needs n = 2/alpha^2 - 2 >= 0)"
_UNIT = dict(lo=0.0, hi=1.0, allowed="[0, 1]")

SPEC = Spec(PLUGIN_NAME, (
    param("distribution", "string", default="beckmann", choices=tuple(DISTRIBUTIONS)),
    param("alpha", "float or texture", "exposed differentiable discontinuous nonphysical", default=0.1, **_ALPHA),
    param("alpha_u", "float or texture", "exposed differentiable discontinuous", **_ALPHA),
    param("alpha_v", "float or texture", "exposed differentiable discontinuous", **_ALPHA),
    param("masking", "string", default="smith", choices=tuple(MASKINGS)),
    param("fresnel", "string", default="conductor", choices=tuple(FRESNELS)),
    param("eta", "spectrum or texture", "exposed differentiable discontinuous", lo=0.0, hi=ETA_K_MAX, default=0.0,
          allowed=_ETA_K),
    param("k", "spectrum or texture", "exposed differentiable discontinuous", lo=0.0, hi=ETA_K_MAX, default=1.0,
          allowed=_ETA_K),
    param("material", "string"),
    param("int_ior", "float or string", lo=0.0, lo_open=True, default=1.5046, allowed="a finite number > 0"),
    param("ext_ior", "float or string", lo=0.0, lo_open=True, default=1.000277, allowed="a finite number > 0"),
    param("f0", "spectrum or texture", "exposed differentiable", default=0.04, **_UNIT),
    param("specular_reflectance", "spectrum or texture", "exposed differentiable", default=1.0, **_UNIT),
    param("diffuse_reflectance", "spectrum or texture", "exposed differentiable", default=0.0, **_UNIT),
    param("sample_visible", "boolean", default=True),
    param("energy_compensation", "boolean", default=False),
))


def _read_roughness(props, distribution: str) -> dict:
    """Roughness: float or texture, isotropic or anisotropic (the rules of
    Mitsuba's ``MicrofacetDistribution(props)``)."""
    d = DISTRIBUTIONS[distribution]
    a_hi = d.alpha_max
    a_range = _BLINN_ALPHA if math.isfinite(a_hi) else None
    if "alpha_u" in props or "alpha_v" in props:
        if "alpha_u" not in props or "alpha_v" not in props:
            raise SPEC.error("give both alpha_u and alpha_v (or alpha alone)")
        if "alpha" in props:
            raise SPEC.error("give either alpha or alpha_u/alpha_v, not both")
        if d.isotropic:
            raise SPEC.error(f"distribution={distribution} is isotropic: give alpha, not alpha_u/alpha_v")
        for key in ("alpha_u", "alpha_v"):
            SPEC.constant(props, key, a_hi, a_range)
        return {"alpha_u": SPEC.texture(props.get_texture("alpha_u"), "alpha_u", a_hi, a_range),
                "alpha_v": SPEC.texture(props.get_texture("alpha_v"), "alpha_v", a_hi, a_range),
                "anisotropic": True}
    SPEC.constant(props, "alpha", a_hi, a_range)
    alpha = SPEC.texture(props.get_texture("alpha", SPEC["alpha"].default), "alpha", a_hi, a_range)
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
    rs = SPEC.constant(props, "specular_reflectance")
    rd = SPEC.constant(props, "diffuse_reflectance")
    if rd is not None:
        # Sufficient condition for albedo <= 1: the specular lobe's albedo is
        # at most specular_reflectance (F <= 1, and Smith's G1 normalization,
        # Heitz 2014 [Heitz2014] eq. 8), so rho_d + rho_s <= 1.
        rs_ = rs if rs is not None else ([1.0] if "specular_reflectance" not in props else None)
        if rs_ is not None:
            n = max(len(rs_), len(rd))
            tot = max(rs_[i % len(rs_)] + rd[i % len(rd)] for i in range(n))
            if tot > 1.0 + 1e-6:
                raise SPEC.error(f"diffuse_reflectance + specular_reflectance = {tot:g} (specular_reflectance "
                                 "defaults to 1); allowed: a sum <= 1 per channel, so that no energy is created")
    out = {"specular": None, "diffuse": None}
    for field, key in (("specular", "specular_reflectance"), ("diffuse", "diffuse_reflectance")):
        if key in props:
            out[field] = SPEC.texture(props.get_texture(key, SPEC[key].default), key, slack=1e-6)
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
        distribution = SPEC.choice(props, "distribution")
        masking = SPEC.choice(props, "masking")
        fresnel = SPEC.choice(props, "fresnel")
        fields = _read_roughness(props, distribution)
        nonphysical = _phong_smith_note(distribution, masking, fields["alpha_u"])
        for name, term in FRESNELS.items():
            if name == fresnel:
                fields.update(term.read(props))
                continue
            for key in term.keys:
                if key in props:
                    raise SPEC.error(f"{key} applies only to fresnel={name} (fresnel is {fresnel})")
        fields.update(_read_reflectances(props))
        sample_visible = SPEC.boolean(props, "sample_visible") and DISTRIBUTIONS[distribution].visible_normals
        compensate = SPEC.boolean(props, "energy_compensation")
        if compensate and fields["anisotropic"]:
            raise SPEC.error("energy_compensation = true needs an isotropic roughness (alpha), "
                             "not alpha_u/alpha_v: its albedo tables are isotropic")
        return cls(distribution=distribution, masking=masking, fresnel=fresnel, sample_visible=sample_visible,
                   nonphysical=nonphysical, energy_compensation=compensate, **fields)


# ---------------------------------------------------------------------------
# The kernels (functions of the BSDF object ``bsdf`` and Mitsuba's arguments)
# ---------------------------------------------------------------------------

def _setup(bsdf, p: CookTorranceParams) -> None:
    """The members of a new BSDF from its checked parameters."""
    import mitsuba as mi

    bsdf.m_distribution, bsdf.m_masking, bsdf.m_fresnel = p.distribution, p.masking, p.fresnel
    bsdf.m_D, bsdf.m_G, bsdf.m_F = DISTRIBUTIONS[p.distribution], MASKINGS[p.masking], FRESNELS[p.fresnel]
    bsdf.m_alpha_u, bsdf.m_alpha_v, bsdf.m_anisotropic = p.alpha_u, p.alpha_v, p.anisotropic
    bsdf.m_eta_tex, bsdf.m_k_tex, bsdf.m_material = p.eta_tex, p.k_tex, p.material
    bsdf.m_int_ior, bsdf.m_ext_ior, bsdf.m_f0 = p.int_ior, p.ext_ior, p.f0
    if p.eta is not None:  # traversable in every variant (a plain float is not, in scalar ones)
        bsdf.m_eta = traversable_float(p.eta)
    bsdf.m_specular, bsdf.m_diffuse = p.specular, p.diffuse
    bsdf.m_sample_visible = p.sample_visible
    bsdf.m_type = getattr(mi.MicrofacetType, bsdf.m_D.mitsuba_type)
    if p.nonphysical:
        bsdf.nonphysical = p.nonphysical
    # Kulla & Conty's (2017) [KullaConty2017] lobe: its tables on the device (plugins/_ms_tables.py)
    bsdf.m_ms = Compensation(p.distribution, p.masking) if p.energy_compensation else None

    glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
    if bsdf.m_anisotropic:
        glossy = glossy | mi.BSDFFlags.Anisotropic
    bsdf.m_components = [glossy]
    flags = glossy
    if bsdf.m_diffuse is not None:
        diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
        bsdf.m_components.append(diffuse)
        flags = flags | diffuse
    bsdf.m_flags = flags


def _alphas(bsdf, si, active):
    import drjit as dr
    au = dr.maximum(bsdf.m_alpha_u.eval_1(si, active), ALPHA_MIN)
    av = au if not bsdf.m_anisotropic else dr.maximum(bsdf.m_alpha_v.eval_1(si, active), ALPHA_MIN)
    return au, av


def _microfacets(bsdf, au, av):
    """Mitsuba's distribution for D (Beckmann/GGX) and Smith G1; for
    the Phong distribution its Beckmann G1 (Walter 2007 [Walter2007], sec. 5.2)."""
    import mitsuba as mi
    return mi.MicrofacetDistribution(bsdf.m_type, au, av, bsdf.m_sample_visible)


def _F(bsdf, si, cos_theta, active):
    return bsdf.m_F.eval(bsdf, si, cos_theta, active)


def _ms_terms(bsdf, si, cos_i, au, active):
    """(specular_reflectance * F_ms, 1 - E(mu_i), 1 - E_avg) of Kulla & Conty's (2017)
    [KullaConty2017] multiple-scattering lobe."""
    loss_avg = bsdf.m_ms.loss_avg(au)
    f_avg = fresnel_average(lambda mu: _F(bsdf, si, mu, active))
    f_ms = multiple_scattering_fresnel(f_avg, loss_avg)
    if bsdf.m_specular is not None:
        f_ms = f_ms * bsdf.m_specular.eval(si, active)
    return f_ms, bsdf.m_ms.loss(cos_i, au), loss_avg


def _ms_value(bsdf, si, cos_i, cos_o, au, active):
    """f_ms cos(theta_o); zero where the table loses nothing (1 - E_avg = 0)."""
    import drjit as dr
    f_ms, loss_i, loss_avg = _ms_terms(bsdf, si, cos_i, au, active)
    loss_o = bsdf.m_ms.loss(cos_o, au)
    value = f_ms * (loss_o * loss_i * cos_o / (math.pi * dr.maximum(loss_avg, 1e-30)))
    return dr.select(active & (loss_avg > 0), value, 0.0)


def _lobe_probs(bsdf, si, cos_i, au, has_diff, active):
    """(P_s, P_ms, P_d): the probabilities of sampling the microfacet lobe, the
    multiple-scattering lobe and the diffuse base, each in proportion to its energy for a
    grey material (w_s = F(cos_i) E(mu_i), w_ms = F_ms (1 - E(mu_i)), w_d = rho_d, each
    times specular_reflectance where it applies; E = 1 without compensation), so that
    the mixture's weight f cos / pdf stays within about (w_s + w_ms + w_d) times the
    larger of each lobe's own weight over its energy (detached: a sampling decision,
    not part of the model). P_d = 1 - P_s - P_ms with a base, P_ms = 1 - P_s without:
    the intervals of sample1 that :func:`_sample` uses."""
    import drjit as dr
    has_ms = bsdf.m_ms is not None
    if not has_diff and not has_ms:
        return 1.0, 0.0, 0.0
    ws = _F(bsdf, si, cos_i, active)
    if bsdf.m_specular is not None:
        ws = ws * bsdf.m_specular.eval(si, active)
    wms = 0.0
    if has_ms:
        f_ms, loss_i, loss_avg = _ms_terms(bsdf, si, cos_i, au, active)
        ws = ws * (1.0 - loss_i)
        wms = dr.select(loss_avg > 0, channel_mean(f_ms) * loss_i, 0.0)
    ws = channel_mean(ws)
    wd = channel_mean(bsdf.m_diffuse.eval(si, active)) if has_diff else 0.0
    tot = ws + wms + wd
    ps = dr.detach(dr.select(tot > 0, ws / dr.maximum(tot, 1e-20), 1.0))
    if not has_diff:
        return ps, 1.0 - ps, 0.0
    if not has_ms:
        return ps, 0.0, 1.0 - ps
    pms = dr.detach(dr.select(tot > 0, wms / dr.maximum(tot, 1e-20), 0.0))
    return ps, pms, dr.maximum(1.0 - ps - pms, 0.0)


def _specular_eval_pdf(bsdf, si, wo, au, av, cos_i, active, want_value, want_pdf):
    """(f_s cos_o, the density of the microfacet sampler) of the single-scattering lobe."""
    import drjit as dr
    import mitsuba as mi
    wi = si.wi
    value = mi.UnpolarizedSpectrum(0.0)
    pdf_s = mi.Float(0.0)
    H = dr.normalize(wi + wo)
    distr = _microfacets(bsdf, au, av)
    ok = active & (dr.dot(wi, H) > 0) & (dr.dot(wo, H) > 0)
    D = bsdf.m_D.D(distr, au, H)
    if want_value:
        G = bsdf.m_G.G(distr, wi, wo, H)
        # F at the reciprocal wi . h (half_cosine), as G
        spec = _F(bsdf, si, half_cosine(wi, wo), ok) * safe_quotient(D * G, 4.0 * cos_i)
        if bsdf.m_specular is not None:
            spec = spec * bsdf.m_specular.eval(si, ok)
        value = dr.select(ok & (D != 0), spec, 0.0)
    if want_pdf:
        if bsdf.m_sample_visible:
            # Heitz & d'Eon (2014) [HeitzDEon2014]: p(m) = D G1(wi) (wi.m) / cos_i; 1/(4 wo.m).
            p = safe_quotient(D * distr.smith_g1(wi, H) * visible_scale(distr, wi, au, av, bsdf.m_sample_visible),
                              4.0 * cos_i)
        else:
            p = safe_quotient(bsdf.m_D.pdf_m(distr, au, wi, H), 4.0 * dr.dot(wo, H))
        pdf_s = dr.select(ok, p, 0.0)
    return value, pdf_s


def _eval_pdf(bsdf, ctx, si, wo, active, want_value=True, want_pdf=True):
    """(f cos_o, pdf) of the whole BSDF: the microfacet lobe, the compensation lobe and the base."""
    import drjit as dr
    import mitsuba as mi
    wi = si.wi
    cos_i = mi.Frame3f.cos_theta(wi)
    cos_o = mi.Frame3f.cos_theta(wo)
    active = active & (cos_i > 0) & (cos_o > 0)
    has_spec = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
    has_diff = bsdf.m_diffuse is not None and ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 1)

    value = mi.UnpolarizedSpectrum(0.0)
    pdf_s = mi.Float(0.0)
    if has_spec:
        au, av = _alphas(bsdf, si, active)
        value, pdf_s = _specular_eval_pdf(bsdf, si, wo, au, av, cos_i, active, want_value, want_pdf)
    has_ms = has_spec and bsdf.m_ms is not None
    if not has_diff and not has_ms:
        return value, pdf_s
    if has_ms and want_value:
        value = value + _ms_value(bsdf, si, cos_i, cos_o, au, active)
    if has_diff and want_value:
        rd = bsdf.m_diffuse.eval(si, active)
        value = value + dr.select(active, rd * (cos_o / math.pi), 0.0)
    pdf = pdf_s
    if want_pdf:
        pdf_d = dr.select(active, cos_o / math.pi, 0.0)
        if has_spec:
            ps, pms, pd = _lobe_probs(bsdf, si, cos_i, au, has_diff, active)
            pdf = ps * pdf_s
            if has_ms:
                pdf = pdf + pms * bsdf.m_ms.pdf(au, cos_o, active)
            if has_diff:
                pdf = pdf + pd * pdf_d
        else:
            pdf = pdf_d
    return value, pdf


def _sample_specular(bsdf, si, bs, distr, au, av, m, pdf_m, wo, cos_i, active):
    """The pure specular lobe's sample: the weight in closed form (D cancels), as Mitsuba's
    roughconductor."""
    import drjit as dr
    import mitsuba as mi
    wi = si.wi
    cos_o = mi.Frame3f.cos_theta(wo)
    wi_m = dr.dot(wi, m)
    ok = active & (pdf_m > 0) & (cos_o > 0) & (wi_m > 0)
    if bsdf.m_sample_visible:
        # the samples' density carries the exact G1(wi) (visible_scale); so do pdf and weight
        scale = visible_scale(distr, wi, au, av, bsdf.m_sample_visible)
        w = safe_quotient(bsdf.m_G.visible_weight(distr, wi, wo, m), scale)
        pdf_m = pdf_m * scale
    else:
        w = safe_quotient(bsdf.m_G.G(distr, wi, wo, m) * wi_m, cos_i * mi.Frame3f.cos_theta(m))
    weight = _F(bsdf, si, wi_m, ok) * w
    if bsdf.m_specular is not None:
        weight = weight * bsdf.m_specular.eval(si, ok)
    # A rejected sample gets a finite direction below the horizon
    # (blendbsdf re-evaluates its other BSDF there; _warps.rejected_direction)
    bs.wo = rejected_direction(wo, ok)
    bs.pdf = dr.select(ok, safe_quotient(pdf_m, 4.0 * dr.dot(wo, m)), 0.0)
    bs.sampled_component = mi.UInt32(0)
    bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
    return bs, dr.select(ok, mi.Spectrum(weight), 0.0)


def _sample(bsdf, ctx, si, sample1, sample2, active):
    """Mitsuba's ``sample``: (BSDFSample3f, f cos / pdf of the mixture)."""
    import drjit as dr
    import mitsuba as mi
    jit = dr.is_jit_v(mi.Float)
    wi = si.wi
    cos_i = mi.Frame3f.cos_theta(wi)
    active = active & (cos_i > 0)
    has_spec = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
    has_diff = bsdf.m_diffuse is not None and ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 1)
    bs = mi.BSDFSample3f()
    bs.eta = 1.0
    if not has_spec and not has_diff:
        bs.wo = mi.Vector3f(0.0, 0.0, -1.0)  # nothing sampled: below the horizon
        bs.pdf = mi.Float(0.0)
        return bs, mi.Spectrum(0.0)

    if has_spec:
        au, av = _alphas(bsdf, si, active)
        distr = _microfacets(bsdf, au, av)
        m, pdf_m = bsdf.m_D.sample_m(distr, au, wi, sample2)
        wo_s = mi.reflect(wi, m)

    if has_spec and not has_diff and bsdf.m_ms is None:
        return _sample_specular(bsdf, si, bs, distr, au, av, m, pdf_m, wo_s, cos_i, active)

    # One-sample mixture of the microfacet lobe, the multiple-scattering lobe and the
    # Lambertian base: sample1 in [0, P_s), [P_s, P_s + P_ms), the rest
    if has_spec:
        ps, pms, _ = _lobe_probs(bsdf, si, cos_i, au, has_diff, active)
        pick_s = sample1 < ps
        wo = wo_s
        if bsdf.m_ms is not None:
            # sample1 >= ps, not ~pick_s: scalar variants' masks are Python bools
            pick_ms = (sample1 >= ps) & (sample1 < ps + pms) if has_diff else sample1 >= ps
            u_row = (sample1 - ps) / dr.maximum(pms, 1e-30)
            wo = dr.select(pick_ms, bsdf.m_ms.sample(au, u_row, sample2), wo)
        else:
            pick_ms = mi.Bool(False) if jit else False
        if has_diff:
            wo = dr.select(pick_s | pick_ms, wo, mi.warp.square_to_cosine_hemisphere(sample2))
    else:
        pick_s = pick_ms = mi.Bool(False) if jit else False
        wo = mi.warp.square_to_cosine_hemisphere(sample2)
    value, pdf = _eval_pdf(bsdf, ctx, si, wo, active)
    ok = active & (pdf > 0) & (mi.Frame3f.cos_theta(wo) > 0)
    bs.wo = rejected_direction(wo, ok)
    bs.pdf = dr.select(ok, pdf, 0.0)
    glossy = pick_s | pick_ms  # the multiple-scattering lobe belongs to the specular layer
    bs.sampled_component = dr.select(glossy, mi.UInt32(0), mi.UInt32(1))
    bs.sampled_type = dr.select(glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
    return bs, dr.select(ok, mi.Spectrum(value / dr.maximum(pdf, 1e-30)), 0.0)


def _traverse(bsdf, cb):
    import mitsuba as mi
    dflags = mi.ParamFlags.Differentiable
    disc = mi.ParamFlags.Differentiable | mi.ParamFlags.Discontinuous
    if bsdf.m_anisotropic:
        cb.put("alpha_u", bsdf.m_alpha_u, disc)
        cb.put("alpha_v", bsdf.m_alpha_v, disc)
    else:
        cb.put("alpha", bsdf.m_alpha_u, disc)
    if bsdf.m_fresnel == "conductor":
        cb.put("eta", bsdf.m_eta_tex, disc)
        cb.put("k", bsdf.m_k_tex, disc)
    elif bsdf.m_fresnel == "dielectric":
        cb.put("eta", bsdf.m_eta, mi.ParamFlags.NonDifferentiable | mi.ParamFlags.Discontinuous)
    else:
        cb.put("f0", bsdf.m_f0, dflags)
    if bsdf.m_specular is not None:
        cb.put("specular_reflectance", bsdf.m_specular, dflags)
    if bsdf.m_diffuse is not None:
        cb.put("diffuse_reflectance", bsdf.m_diffuse, dflags)


def _to_string(bsdf) -> str:
    def ind(obj):
        return str(obj).replace("\n", "\n  ")
    lines = [f"distribution = {bsdf.m_distribution}", f"masking = {bsdf.m_masking}",
             f"fresnel = {bsdf.m_fresnel}",
             f"sample_visible = {str(bsdf.m_sample_visible).lower()}",
             f"energy_compensation = {str(bsdf.m_ms is not None).lower()}"]
    if bsdf.m_anisotropic:
        lines += [f"alpha_u = {ind(bsdf.m_alpha_u)}", f"alpha_v = {ind(bsdf.m_alpha_v)}"]
    else:
        lines.append(f"alpha = {ind(bsdf.m_alpha_u)}")
    if bsdf.m_fresnel == "conductor":
        if bsdf.m_material:
            lines.append(f"material = {bsdf.m_material}")
        lines += [f"eta = {ind(bsdf.m_eta_tex)}", f"k = {ind(bsdf.m_k_tex)}"]
    elif bsdf.m_fresnel == "dielectric":
        lines += [f"int_ior = {bsdf.m_int_ior}", f"ext_ior = {bsdf.m_ext_ior}"]
    else:
        lines.append(f"f0 = {ind(bsdf.m_f0)}")
    if bsdf.m_specular is not None:
        lines.append(f"specular_reflectance = {ind(bsdf.m_specular)}")
    if bsdf.m_diffuse is not None:
        lines.append(f"diffuse_reflectance = {ind(bsdf.m_diffuse)}")
    return "CookTorrance[\n  " + ",\n  ".join(lines) + "\n]"


# ---------------------------------------------------------------------------
# The class (built for the current variant)
# ---------------------------------------------------------------------------

def make_plugin():
    import drjit as dr
    import mitsuba as mi

    class CookTorrance(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            _setup(self, CookTorranceParams.from_props(props))

        def sample(self, ctx, si, sample1, sample2, active=True):
            return _sample(self, ctx, si, sample1, sample2, active)

        def eval(self, ctx, si, wo, active=True):
            return mi.Spectrum(_eval_pdf(self, ctx, si, wo, active, True, False)[0])

        def pdf(self, ctx, si, wo, active=True):
            return _eval_pdf(self, ctx, si, wo, active, False, True)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            value, pdf = _eval_pdf(self, ctx, si, wo, active, True, True)
            return mi.Spectrum(value), pdf

        def traverse(self, cb):
            _traverse(self, cb)

        def parameters_changed(self, keys=[]):
            # Keep the scalar parameter opaque so that a new value reuses the
            # compiled kernel instead of being baked in as a literal; textures
            # do the same for their own values.
            if dr.is_jit_v(mi.Float) and self.m_fresnel == "dielectric":
                dr.make_opaque(self.m_eta)

        def to_string(self):
            return _to_string(self)

    return CookTorrance
