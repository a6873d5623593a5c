"""Fresnel terms (not a plugin itself), as Mitsuba 3 keeps them in ``render/fresnel.h``.

- :func:`fresnel_conductor`: the exact unpolarized reflectance of a conductor (Moeller 1988
  [Moeller1988]), broadcasting over RGB and spectral arrays;
- :func:`fresnel_dielectric`: the exact unpolarized dielectric reflectance (Mitsuba's ``fresnel``);
- :func:`fresnel_schlick`: Schlick's (1994) [Schlick1994] approximation;
- :func:`fresnel_average`: F_avg = 2 int_0^1 F(mu) mu dmu by 8-point Gauss-Legendre (the average
  Kulla & Conty's (2017) [KullaConty2017] energy compensation needs).

References (docs/references.md):

- [Moeller1988] K. D. Moeller, Optics, University Science Books, 1988.
- [Schlick1994] C. Schlick, "An Inexpensive BRDF Model for Physically-based Rendering", Computer
  Graphics Forum 13(3), 1994.
- [KullaConty2017] C. Kulla and A. Conty, "Revisiting Physically Based Shading at Imageworks",
  SIGGRAPH 2017 course: Physically Based Shading in Theory and Practice.
"""

from __future__ import annotations

from steradian.quadrature import gauss_legendre

__all__ = ["fresnel_conductor", "fresnel_dielectric", "fresnel_schlick", "fresnel_average"]

#: 8-point Gauss-Legendre nodes and weights on [0, 1] for F_avg (Python floats, baked into kernels).
_FAVG_NODES = tuple(zip(*(v.tolist() for v in gauss_legendre(8, 0.0, 1.0))))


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


def fresnel_dielectric(cos_theta_i, eta):
    """Unpolarized reflectance of a dielectric interface with relative index ``eta``
    (Mitsuba's ``fresnel``, render/fresnel.h)."""
    import mitsuba as mi
    return mi.fresnel(cos_theta_i, eta)[0]


def fresnel_average(fresnel):
    """F_avg = 2 int_0^1 F(mu) mu dmu (Kulla & Conty 2017 [KullaConty2017]) of ``fresnel(mu)``
    (mu a ``mi.Float``) by 8-point Gauss-Legendre on [0, 1]."""
    import mitsuba as mi
    f_avg = 0.0
    for mu, w in _FAVG_NODES:
        f_avg = f_avg + (2.0 * w * mu) * fresnel(mi.Float(mu))
    return f_avg
