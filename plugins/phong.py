r"""Modified Phong BSDF (``phong``)
================================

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
   - Phong exponent :math:`n`, 0 <= n <= 3.40282e+38 (float32's largest
     number). (Default: 30)
   - |exposed|, |differentiable|, |discontinuous|
 * - normalized
   - boolean
   - ``true``: the energy-normalized lobe. ``false``: the classic,
     un-normalized lobe of the classic Phong formula [Phong1975] (NON-PHYSICAL, labelled in
     the output header). (Default: true)
   - -

The classic Phong model (Phong 1975) [Phong1975] (:math:`I_p = k_a I_a + k_d I_d \cos\theta +
k_s I_s (\cos\beta)^\alpha`, :math:`R = 2N(N\cdot L) - L`,
:math:`\cos\beta = R\cdot V`) as a BRDF, in the *modified* form of Lafortune &
Willems (1994) [LafortuneWillems1994] that Mitsuba 0.6's ``phong`` [Mitsuba06]
also implements:

.. math::

    f(\omega_i, \omega_o) = \frac{\rho_d}{\pi}
        + \rho_s \frac{n+2}{2\pi} \cos^n\alpha,
    \qquad \cos\alpha = \max(0, \omega_o \cdot R(\omega_i)),

with :math:`R(\omega_i) = 2 (N\cdot\omega_i) N - \omega_i` the mirror direction
of the incident direction (the classic model's R with L = :math:`\omega_i`, V =
:math:`\omega_o`). Units: sr^-1. The ambient term :math:`k_a I_a` has no BSDF
counterpart (interreflection is what the path tracer computes).

*Normalization.* :math:`(n+2)/(2\pi)` makes the lobe's directional albedo
:math:`\int f_s \cos\theta_o\, d\omega_o` exactly :math:`\rho_s` at normal
incidence and smaller at every other incidence (the lobe is cut by the horizon
and tilted against the cosine), so :math:`\rho_d + \rho_s \le 1` conserves
energy (Lafortune & Willems 1994 [LafortuneWillems1994], eq. 6). The model is reciprocal.

*normalized=false.* The classic lobe :math:`k_s \cos^n\beta` taken literally
as a BRDF term, :math:`f = \rho_d/\pi + \rho_s \cos^n\alpha`, i.e. the formula
above without :math:`(n+2)/(2\pi)`. It equals the normalized model with
:math:`\rho_s' = \rho_s \cdot 2\pi/(n+2)`; for :math:`n < 2\pi - 2 \approx 4.28`
the lobe alone returns more energy than it receives at normal incidence
(albedo :math:`\rho_s\, 2\pi/(n+2)`), for larger :math:`n` it darkens as
:math:`n` grows. The original Phong (1975) [Phong1975] factor :math:`1/\cos\theta_i`, which
the classic "intensity" form implies, is *not* used: it is not reciprocal and
diverges at grazing incidence (Lafortune & Willems 1994
[LafortuneWillems1994], sec. 2).

*Sampling.* A mixture: the lobe is importance-sampled exactly about
:math:`R(\omega_i)` with :math:`\cos\alpha = u^{1/(n+1)}`, pdf
:math:`(n+1)/(2\pi)\cos^n\alpha` (directions below the horizon are rejected),
and the diffuse part by cosine-weighted hemisphere sampling; the lobe is chosen
with probability :math:`w_s/(w_s+w_d)`, :math:`w_s = \bar\rho_s A_s`,
:math:`w_d = \bar\rho_d` (channel means; :math:`A_s` the lobe's albedo at normal
incidence: 1, or :math:`2\pi/(n+2)` un-normalized). The sample weight is
:math:`f\cos\theta_o/p` with :math:`p` the mixture density.

References (docs/references.md):

- [Phong1975] B. T. Phong, "Illumination for computer generated pictures", CACM
  18(6), 1975.
- [LafortuneWillems1994] E. P. Lafortune and Y. D. Willems, "Using the modified
  Phong reflectance model for physically based rendering", Tech. Rep. CW197,
  KU Leuven, 1994.
- [Mitsuba06] W. Jakob, Mitsuba 0.6 documentation, ``phong`` plugin.

.. code-block:: xml

    <bsdf type="phong">
        <rgb name="diffuse_reflectance" value="0.5, 0.1, 0.1"/>
        <float name="specular_reflectance" value="0.3"/>
        <float name="exponent" value="80"/>
    </bsdf>
"""

from __future__ import annotations

from ._glossy import Lobe, glossy_spec, make_class
from ._props import FLOAT32_MAX
from ._warps import pow_cos_from_gap, power_cosine_density, sample_power_cosine

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "LOBE", "SPEC", "make_plugin"]

PLUGIN_NAME = "phong"
PLUGIN_KIND = "bsdf"

TWO_PI = 6.283185307179586


def _mirror(w):
    import mitsuba as mi
    return mi.reflect(w)  # local frame: (-x, -y, z)


def _lobe(wi, wo, n):
    """cos^n(alpha), alpha the angle between wo and the mirror direction R, from
    1 - cos(alpha) = |R - wo|^2 / 2 (unit vectors): full relative precision near the peak, where
    1 - dot(wo, R) keeps only float32's absolute eps (plugins/_warps.py, pow_cos_from_gap)."""
    import drjit as dr
    return pow_cos_from_gap(0.5 * dr.squared_norm(_mirror(wi) - wo), n)


def _value(wi, wo, n, normalized):
    lobe = _lobe(wi, wo, n)
    return lobe * ((n + 2.0) * (1.0 / TWO_PI)) if normalized else lobe


def _albedo0(n, normalized):
    # int cos^n(theta) cos(theta) dw over the hemisphere = 2 pi / (n + 2).
    return 1.0 if normalized else TWO_PI / (n + 2.0)


def _sample(wi, u, n):
    import mitsuba as mi
    frame = mi.Frame3f(_mirror(wi))
    wo = frame.to_world(sample_power_cosine(u, n))
    return wo, mi.Frame3f.cos_theta(wo) > 0


def _pdf(wi, wo, n):
    return power_cosine_density(_lobe(wi, wo, n), n)


LOBE = Lobe(name=PLUGIN_NAME, value=_value, albedo0=_albedo0, sample=_sample, pdf=_pdf,
            nonphysical="phong normalized=false: classic un-normalized lobe rho_s cos^n(alpha), "
                        "not energy-conserving",
            exponent_max=FLOAT32_MAX)  # exp(n log1p(-x)) is in [0, 1]: finite up to float32's largest number


#: The parameters (plugins/_glossy.py, glossy_spec): the docstring's table is checked against them.
SPEC = glossy_spec(PLUGIN_NAME, LOBE.exponent_max)


def make_plugin():
    return make_class(LOBE, SPEC, "Phong")
