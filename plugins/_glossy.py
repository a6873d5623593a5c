"""Shared machinery of the ``phong`` and ``blinn`` BSDFs (not a plugin itself).

Both models are ``f = rho_d / pi + rho_s * lobe(wi, wo, n)``: a Lambertian base
plus one glossy lobe with exponent ``n``. What differs is the lobe (its value,
its sampling routine and its density), which each plugin module supplies as a
:class:`Lobe`. This module holds what they share:

- parameter parsing and validation (reflectances and exponent as textures,
  with one-line errors naming the parameter and the allowed range);
- the mixture sampling: the lobe's own importance sampling mixed with cosine
  sampling of the diffuse part, the lobe chosen with probability
  ``w_s / (w_s + w_d)``, ``w_s = mean(rho_s) * A_s(n)`` (``A_s`` the lobe's albedo
  at normal incidence) and ``w_d = mean(rho_d)``, as Mitsuba 0.6's ``phong``;
- Mitsuba's BSDF contract (``bsdf.h``; mitsuba3 issue 1011): ``eval`` returns
  ``f * cos(theta_o)``, ``sample`` returns ``(BSDFSample3f, f cos(theta_o) / pdf)``
  with ``pdf`` the density of the *mixture* in solid angle (sr^-1), and
  ``eval_pdf`` returns both; directions are in the local frame (normal = +z);
  the BSDF is one-sided (zero when ``cos(theta_i) <= 0`` or ``cos(theta_o) <= 0``).

Units: reflectances are dimensionless, BSDF values are in sr^-1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

INV_PI = 1.0 / math.pi
INV_TWO_PI = 0.5 / math.pi


@dataclass(frozen=True)
class Lobe:
    """What a glossy model supplies to :func:`make_class`.

    All callables receive Dr.Jit values of the current variant; ``n`` is the
    exponent (a Float), ``normalized`` a Python bool.

    - ``value(wi, wo, n, normalized)``: the lobe ``f_s / rho_s`` in sr^-1
      (zero outside the lobe's support);
    - ``albedo0(n, normalized)``: the lobe's directional albedo at normal
      incidence, ``int lobe cos(theta_o) dw_o`` (used for the sampling weight);
    - ``sample(wi, u, n)``: a direction ``wo`` drawn from the lobe's sampling
      density and a validity mask;
    - ``pdf(wi, wo, n)``: that density in sr^-1 (for ``wo`` above the horizon).
    """

    name: str
    value: Callable
    albedo0: Callable
    sample: Callable
    pdf: Callable
    nonphysical: str


# --- small numerics shared by both lobes -------------------------------------------------

def pow_cos(c, n):
    """``c^n`` for ``c`` in [0, 1], 0 where ``c <= 0``.

    ``dr.power(0, 0)`` is NaN and the derivative of ``log`` at 0 is infinite, so
    the base is replaced by 1 where it is not positive before taking the power
    (keeping AD gradients finite) and the result is masked afterwards.
    """
    import drjit as dr

    ok = c > 0
    return dr.select(ok, dr.power(dr.select(ok, c, 1.0), n), 0.0)


def sample_power_cosine(u, n):
    """Local direction with density ``(n+1)/(2 pi) cos^n(theta)`` about +z.

    Inversion of the CDF: ``cos(theta) = u.x^(1/(n+1))``, ``phi = 2 pi u.y``
    (Lafortune & Willems 1994, sec. 3; Walter et al. 2007, eq. 30 for the same
    warp of a Phong microfacet distribution). ``1 - cos(theta)`` is computed as
    ``-expm1(log(u.x)/(n+1))`` (a 3-term series where the argument is small), so
    that ``sin(theta)`` keeps float32 precision for sharp lobes; without it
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


def power_cosine_pdf(cos_t, n):
    """Density of :func:`sample_power_cosine` in sr^-1 given ``cos(theta)``."""
    return (n + 1.0) * INV_TWO_PI * pow_cos(cos_t, n)


def channel_mean(s):
    """Mean over the channels of a Spectrum (1 in mono, 3 in RGB, 4 wavelengths)."""
    total = s[0]
    for i in range(1, len(s)):
        total = total + s[i]
    return total * (1.0 / len(s))


# --- parameter parsing and validation -----------------------------------------------------

def _constant(props, name):
    """The constant value(s) of a float/RGB property, or None for a texture."""
    import mitsuba as mi

    if not (name in props):
        return None
    t = props.type(name)
    if t == mi.Properties.Type.Float:
        return [float(props.get(name))]
    if t == mi.Properties.Type.Integer:
        return [float(props.get(name))]
    if t == mi.Properties.Type.Color:
        c = props.get(name)
        return [float(c[i]) for i in range(3)]
    return None


def texture_range(tex):
    """``(min, max)`` of the values a texture stores; either is None where that
    cannot be known. Also used by ``cooktorrance`` (one home for this check).

    ``Texture::max()`` is not implemented by every texture (not by ``bitmap`` in
    Mitsuba 3.9: it raises), so the texture's own parameters are read through
    ``mi.traverse`` instead: a bitmap's ``data``, a checkerboard's colours. In
    spectral variants those hold spectral upsampling coefficients, not
    reflectances, so only ``max()`` is tried there and the minimum is unknown.
    """
    import mitsuba as mi
    import numpy as np

    hi = lo = None
    try:
        hi = float(tex.max())
    except Exception:
        pass
    if mi.is_spectral:
        return None, hi
    try:
        values = [np.ravel(np.array(v, dtype=np.float64)) for k, v in mi.traverse(tex).items()
                  if k == "data" or k == "value" or k.endswith(".value") or k.endswith(".data")]
    except Exception:
        return None, hi
    values = [v for v in values if v.size]
    if not values:
        return None, hi
    v = np.concatenate(values)
    lo = float(np.min(v))  # NaN if any value is NaN
    if hi is None:
        hi = float(np.max(v))
    return lo, hi


def texture_out_of_range(tex, lo_ok, hi_ok):
    """The first stored value of ``tex`` outside ``[lo_ok, hi_ok]`` (NaN and
    infinities count as outside), or None if none is known to be."""
    lo, hi = texture_range(tex)
    if hi is not None and not (math.isfinite(hi) and hi <= hi_ok):
        return hi
    if lo is not None and not (math.isfinite(lo) and lo >= lo_ok):
        return lo
    return None


def parse(props, plugin: str):
    """Read and validate the shared parameters; return a dict of them.

    Raises ValueError with one line naming the parameter and its allowed range.
    """
    out = {}
    consts = {}
    for name, default in (("diffuse_reflectance", 0.5), ("specular_reflectance", 0.2)):
        vals = _constant(props, name)
        if vals is None and not (name in props):
            vals = [default]
        if vals is not None:
            bad = [v for v in vals if not (math.isfinite(v) and 0.0 <= v <= 1.0)]
            if bad:
                raise ValueError(f"{plugin}: {name} = {_fmt(vals)} is outside the allowed range [0, 1]")
            consts[name] = vals
        tex = props.get_texture(name, default)
        if vals is None:
            bad = texture_out_of_range(tex, 0.0, 1.0 + 1e-6)
            if bad is not None:
                raise ValueError(f"{plugin}: {name} texture reaches {bad:g}, outside the allowed range [0, 1]")
        out[name] = tex

    n_vals = _constant(props, "exponent")
    if n_vals is not None:
        n = n_vals[0]
        if not (math.isfinite(n) and n >= 0.0):
            raise ValueError(f"{plugin}: exponent = {n:g} is outside the allowed range [0, inf) (finite)")
    exp_tex = props.get_texture("exponent", 30.0)
    if n_vals is None and ("exponent" in props):
        bad = texture_out_of_range(exp_tex, 0.0, math.inf)
        if bad is not None:
            raise ValueError(f"{plugin}: exponent texture reaches {bad:g}, outside the allowed range [0, inf) (finite)")
    out["exponent"] = exp_tex

    normalized = props.get("normalized", True)
    if not isinstance(normalized, bool):
        raise ValueError(f"{plugin}: normalized must be a boolean (true or false), got {normalized!r}")
    out["normalized"] = normalized

    if normalized and "diffuse_reflectance" in consts and "specular_reflectance" in consts:
        d, s = consts["diffuse_reflectance"], consts["specular_reflectance"]
        if len(d) != len(s):
            d, s = d * (3 // len(d)), s * (3 // len(s))
        total = max(a + b for a, b in zip(d, s))
        if total > 1.0 + 1e-6:
            raise ValueError(f"{plugin}: diffuse_reflectance + specular_reflectance = {total:g} exceeds 1 "
                             "(allowed range [0, 1] with normalized=true; normalized=false lifts this)")
    return out


def _fmt(vals):
    return f"{vals[0]:g}" if len(vals) == 1 else "(" + ", ".join(f"{v:g}" for v in vals) + ")"


# --- the class -----------------------------------------------------------------------------

def make_class(lobe: Lobe, class_name: str):
    """Build the BSDF class for the current Mitsuba variant."""
    import drjit as dr
    import mitsuba as mi

    class GlossyBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            p = parse(props, lobe.name)
            self.m_diffuse = p["diffuse_reflectance"]
            self.m_specular = p["specular_reflectance"]
            self.m_exponent = p["exponent"]
            self.m_normalized = p["normalized"]
            if not self.m_normalized:
                self.nonphysical = lobe.nonphysical
            diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            if self.m_exponent.is_spatially_varying() or self.m_diffuse.is_spatially_varying() \
                    or self.m_specular.is_spatially_varying():
                diffuse = diffuse | mi.BSDFFlags.SpatiallyVarying
                glossy = glossy | mi.BSDFFlags.SpatiallyVarying
            self.m_components = [diffuse, glossy]
            self.m_flags = diffuse | glossy

        # Shared pieces -------------------------------------------------------------
        def _lobes(self, ctx):
            has_diffuse = ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0)
            has_glossy = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)
            return has_diffuse, has_glossy

        def _params(self, si, active):
            rho_d = self.m_diffuse.eval(si, active)
            rho_s = self.m_specular.eval(si, active)
            n = self.m_exponent.eval_1(si, active)
            return rho_d, rho_s, n

        def _setup(self, ctx, si, wo, active):
            """What eval, pdf and eval_pdf start from: the enabled lobes, cos(theta_o),
            the mask of the one-sided support and the parameters at ``si``."""
            has_diffuse, has_glossy = self._lobes(ctx)
            cos_i = mi.Frame3f.cos_theta(si.wi)
            cos_o = mi.Frame3f.cos_theta(wo)
            active = active & (cos_i > 0) & (cos_o > 0)
            rho_d, rho_s, n = self._params(si, active)
            return has_diffuse, has_glossy, cos_o, active, rho_d, rho_s, n

        def _prob_glossy(self, rho_d, rho_s, n, has_diffuse, has_glossy):
            if not has_glossy:
                return mi.Float(0.0)
            if not has_diffuse:
                return mi.Float(1.0)
            # Detached: the choice of lobe is a sampling decision, not part of
            # the model. Attached, d(f cos / pdf) would carry -f cos dpdf / pdf^2,
            # whose mean is not d(albedo) (a sample-weight derivative biased by
            # 13 % at 60 degrees; tests/_glossy_checks.py::test_sample_weight_gradient_is_unbiased).
            w_s = dr.detach(channel_mean(rho_s) * lobe.albedo0(n, self.m_normalized))
            w_d = dr.detach(channel_mean(rho_d))
            total = w_s + w_d
            return dr.select(total > 0, w_s / dr.select(total > 0, total, 1.0), 0.5)

        def _value(self, si, wo, rho_d, rho_s, n, has_diffuse, has_glossy):
            """f in sr^-1 (without the cosine)."""
            value = dr.zeros(mi.Spectrum) if dr.is_jit_v(mi.Float) else mi.Spectrum(0.0)
            if has_diffuse:
                value = value + rho_d * INV_PI
            if has_glossy:
                value = value + rho_s * lobe.value(si.wi, wo, n, self.m_normalized)
            return value

        def _pdf(self, si, wo, p_s, n, has_diffuse, has_glossy):
            pdf = mi.Float(0.0)
            if has_diffuse:
                pdf = pdf + (1.0 - p_s) * mi.warp.square_to_cosine_hemisphere_pdf(wo)
            if has_glossy:
                pdf = pdf + p_s * lobe.pdf(si.wi, wo, n)
            return pdf

        # Mitsuba's BSDF interface --------------------------------------------------
        def sample(self, ctx, si, sample1, sample2, active=True):
            has_diffuse, has_glossy = self._lobes(ctx)
            bs = dr.zeros(mi.BSDFSample3f) if dr.is_jit_v(mi.Float) else mi.BSDFSample3f()
            cos_i = mi.Frame3f.cos_theta(si.wi)
            active = active & (cos_i > 0)
            if not (has_diffuse or has_glossy):
                return bs, mi.Spectrum(0.0)
            rho_d, rho_s, n = self._params(si, active)
            p_s = self._prob_glossy(rho_d, rho_s, n, has_diffuse, has_glossy)
            choose_glossy = sample1 < p_s

            wo_d = mi.warp.square_to_cosine_hemisphere(sample2)
            wo_s, valid_s = lobe.sample(si.wi, sample2, n)
            wo = dr.select(choose_glossy, wo_s, wo_d)
            # (no ~ here: in scalar variants the masks are Python bools, where ~True == -2)
            active = active & dr.select(choose_glossy, valid_s, True) & (mi.Frame3f.cos_theta(wo) > 0)

            bs.wo = wo
            bs.eta = 1.0
            bs.sampled_component = dr.select(choose_glossy, mi.UInt32(1), mi.UInt32(0))
            bs.sampled_type = dr.select(choose_glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                        mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
            bs.pdf = self._pdf(si, wo, p_s, n, has_diffuse, has_glossy)
            active = active & (bs.pdf > 0)
            value = self._value(si, wo, rho_d, rho_s, n, has_diffuse, has_glossy) * mi.Frame3f.cos_theta(wo)
            bs.pdf = dr.select(active, bs.pdf, 0.0)
            weight = dr.select(active, value / dr.select(active, bs.pdf, 1.0), 0.0)
            return bs, weight

        def eval(self, ctx, si, wo, active=True):
            has_diffuse, has_glossy, cos_o, active, rho_d, rho_s, n = self._setup(ctx, si, wo, active)
            value = self._value(si, wo, rho_d, rho_s, n, has_diffuse, has_glossy) * cos_o
            return dr.select(active, value, 0.0)

        def pdf(self, ctx, si, wo, active=True):
            has_diffuse, has_glossy, _, active, rho_d, rho_s, n = self._setup(ctx, si, wo, active)
            p_s = self._prob_glossy(rho_d, rho_s, n, has_diffuse, has_glossy)
            pdf = self._pdf(si, wo, p_s, n, has_diffuse, has_glossy)
            return dr.select(active, pdf, 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            has_diffuse, has_glossy, cos_o, active, rho_d, rho_s, n = self._setup(ctx, si, wo, active)
            value = self._value(si, wo, rho_d, rho_s, n, has_diffuse, has_glossy) * cos_o
            p_s = self._prob_glossy(rho_d, rho_s, n, has_diffuse, has_glossy)
            pdf = self._pdf(si, wo, p_s, n, has_diffuse, has_glossy)
            return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

        def eval_diffuse_reflectance(self, si, active=True):
            return self.m_diffuse.eval(si, active)

        def traverse(self, callback):
            callback.put("diffuse_reflectance", self.m_diffuse, mi.ParamFlags.Differentiable)
            callback.put("specular_reflectance", self.m_specular, mi.ParamFlags.Differentiable)
            callback.put("exponent", self.m_exponent,
                         mi.ParamFlags.Differentiable | mi.ParamFlags.Discontinuous)

        def parameters_changed(self, keys=[]):
            # Every parameter lives in a child texture, and nothing is derived from
            # them here (the lobe weights are computed per evaluation), so there is
            # no cached value to refresh. mi.SceneParameters.update() calls the
            # textures' own parameters_changed, which makes their new values opaque
            # (dr.make_opaque): changing a value through mi.traverse reuses the
            # compiled kernel (tests/test_phong.py::test_parameter_change_does_not_recompile).
            pass

        def to_string(self):
            return (f"{class_name}[\n"
                    f"  diffuse_reflectance = {_indent(self.m_diffuse)},\n"
                    f"  specular_reflectance = {_indent(self.m_specular)},\n"
                    f"  exponent = {_indent(self.m_exponent)},\n"
                    f"  normalized = {str(self.m_normalized).lower()}\n"
                    f"]")

    GlossyBSDF.__name__ = GlossyBSDF.__qualname__ = class_name
    return GlossyBSDF


def _indent(obj):
    return str(obj).replace("\n", "\n  ")
