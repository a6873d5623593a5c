r"""Blinn-Phong BSDF (``blinn``)
=============================

.. pluginparameters::

 * - diffuse_reflectance
   - spectrum or texture
   - Lambertian reflectance :math:`\rho_d` in [0, 1]. (Default: 0.5)
   - |exposed|, |differentiable|
 * - specular_reflectance
   - spectrum or texture
   - Reflectance :math:`\rho_s` of the glossy lobe in [0, 1]. (Default: 0.2)
   - |exposed|, |differentiable|
 * - exponent
   - float or texture
   - Exponent :math:`n` of the half-vector lobe, 0 <= n <= 1.8e19 (above,
     the normalization overflows float32). (Default: 30)
   - |exposed|, |differentiable|, |discontinuous|
 * - normalized
   - boolean
   - ``true``: the lobe normalized to albedo :math:`\rho_s` at normal
     incidence. ``false``: the classic, un-normalized lobe (NON-PHYSICAL,
     labelled in the output header). (Default: true)
   - -

The classic Blinn-Phong model (Blinn 1977) [Blinn1977] (:math:`I_p = k_a I_a + k_d I_d\cos\theta +
k_s I_s (\cos\phi)^{\alpha'}`, :math:`H = (L+V)/\|L+V\|`, :math:`\cos\phi =
N\cdot H`) as a BRDF:

.. math::

    f(\omega_i, \omega_o) = \frac{\rho_d}{\pi} + \rho_s\, N(n) \cos^n\theta_h,
    \qquad h = \frac{\omega_i + \omega_o}{\|\omega_i + \omega_o\|},\;
    \cos\theta_h = h_z,

in sr^-1. The model is reciprocal (h is symmetric in the two directions).

*Normalization.* :math:`N(n) = \frac{(n+2)(n+4)}{8\pi\,(2^{-n/2} + n)}`, the
exact factor that makes the lobe's directional albedo
:math:`\int f_s\cos\theta_o\,d\omega_o` equal :math:`\rho_s` at normal
incidence (F. Giesen, "Derivation of Phong and Blinn-Phong BRDF
normalization factors", 2009 [Giesen2009]; it integrates :math:`\cos^n(\theta_o/2)\cos\theta_o`).
At other incidences the albedo is lower: numerically (docs/models.md) 0.89
:math:`\rho_s` at 20 degrees, 0.53 at 45 degrees and 0.09 at 80 degrees for
:math:`n = 30`, so :math:`\rho_d + \rho_s \le 1` conserves energy; the loss at
oblique incidence is the error of this normalization (energy is not
*preserved*, only never created). The popular :math:`(n+8)/(8\pi)`
(Akenine-Moller et al., Real-Time Rendering, 3rd ed., sec. 7.6
[AkenineMoller2008]) overestimates
:math:`N(n)` by up to 7.5 % (near :math:`n = 10`) and would create energy at
normal incidence; it is not used.

*normalized=false.* The classic lobe taken literally,
:math:`f = \rho_d/\pi + \rho_s\cos^n\theta_h`; equal to the normalized model
with :math:`\rho_s' = \rho_s / N(n)`. It creates energy where :math:`1/N(n) >
1`, i.e. for small exponents (:math:`n < 18.7`, where :math:`N(n) < 1`, at normal incidence).

*Sampling.* A mixture: the half vector is drawn from
:math:`p_h = (n+1)/(2\pi)\cos^n\theta_h` (:math:`\cos\theta_h = u^{1/(n+1)}`),
:math:`\omega_o` is the reflection of :math:`\omega_i` about it, and the
density in :math:`\omega_o` is :math:`p_h / (4\,\omega_o\cdot h)` (the Jacobian
of the reflection map; Walter et al. 2007 [Walter2007], eq. 14 and 30); half vectors with
:math:`\omega_i\cdot h \le 0` or reflections below the horizon are rejected.
The diffuse part is cosine-sampled; the lobe is chosen with probability
:math:`w_s/(w_s+w_d)`, :math:`w_s = \bar\rho_s A_s`, :math:`w_d =
\bar\rho_d` (:math:`A_s` = 1, or :math:`1/N(n)` un-normalized).

References (docs/references.md):

- [Blinn1977] J. F. Blinn, "Models of light reflection for computer synthesized
  pictures", SIGGRAPH 1977.
- [Giesen2009] F. Giesen, "Derivation of Phong and Blinn-Phong BRDF
  normalization factors", 2009.
- [AkenineMoller2008] T. Akenine-Moller, E. Haines, N. Hoffman, Real-Time
  Rendering, 3rd ed., 2008.
- [Walter2007] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet models
  for refraction through rough surfaces", EGSR 2007.

.. code-block:: xml

    <bsdf type="blinn">
        <rgb name="diffuse_reflectance" value="0.1, 0.1, 0.5"/>
        <float name="specular_reflectance" value="0.3"/>
        <float name="exponent" value="120"/>
    </bsdf>
"""

from __future__ import annotations

import math

from ._glossy import Lobe, glossy_spec, make_class
from ._warps import pow_cos_from_tan2, power_cosine_density, sample_power_cosine, tan2_theta

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "EXPONENT_MAX", "LOBE", "SPEC", "normalization", "make_plugin"]

PLUGIN_NAME = "blinn"
PLUGIN_KIND = "bsdf"

#: Largest exponent: above about 1.84e19 (2^64) the product (n+2)(n+4) in
#: :func:`normalization` overflows float32 (3.4e38) and the lobe turns NaN.
EXPONENT_MAX = 1.8e19


def normalization(n):
    """Giesen's (2009) [Giesen2009] exact normal-incidence factor N(n) in sr^-1 (Dr.Jit values and floats)."""
    import drjit as dr
    return (n + 2.0) * (n + 4.0) / (8.0 * math.pi * (dr.exp2(-0.5 * n) + n))


def _half(wi, wo):
    import drjit as dr
    s = wi + wo
    length = dr.norm(s)
    ok = length > 1e-12
    return s / dr.select(ok, length, 1.0), ok


def _lobe(wi, wo, n):
    """cos^n(theta_h) = exp(-(n/2) log1p(tan^2 theta_h)), tan^2 theta_h from the components of
    wi + wo (plugins/_warps.py, pow_cos_from_tan2): full relative precision near the peak, where
    h.z rounds to 1 and h.z^n loses n float32 ulps (6 % at n = 1e6)."""
    return pow_cos_from_tan2(tan2_theta(wi + wo), n)


def _value(wi, wo, n, normalized):
    lobe = _lobe(wi, wo, n)
    return lobe * normalization(n) if normalized else lobe


def _albedo0(n, normalized):
    return 1.0 if normalized else 1.0 / normalization(n)


def _sample(wi, u, n):
    import drjit as dr
    import mitsuba as mi
    h = sample_power_cosine(u, n)
    wi_h = dr.dot(wi, h)
    wo = 2.0 * wi_h * h - wi  # reflection of wi about h
    return wo, (wi_h > 0) & (mi.Frame3f.cos_theta(wo) > 0)


def _pdf(wi, wo, n):
    import drjit as dr
    h, ok = _half(wi, wo)
    wo_h = dr.dot(wo, h)
    ok = ok & (wo_h > 0)
    return dr.select(ok, power_cosine_density(_lobe(wi, wo, n), n) / (4.0 * dr.select(ok, wo_h, 1.0)), 0.0)


LOBE = Lobe(name=PLUGIN_NAME, value=_value, albedo0=_albedo0, sample=_sample, pdf=_pdf,
            nonphysical="blinn normalized=false: classic un-normalized lobe rho_s cos^n(theta_h), "
                        "not energy-conserving",
            exponent_max=EXPONENT_MAX)


#: The parameters (plugins/_glossy.py, glossy_spec): the docstring's table is checked against them.
SPEC = glossy_spec(PLUGIN_NAME, LOBE.exponent_max)


def make_plugin():
    return make_class(LOBE, SPEC, "Blinn")
