"""Shared machinery of the ``phong`` and ``blinn`` BSDFs (not a plugin itself).

Both models are ``f = rho_d / pi + rho_s * lobe(wi, wo, n)``: a Lambertian base
plus one glossy lobe with exponent ``n``. What differs is the lobe (its value,
its sampling routine and its density), which each plugin module supplies as a
:class:`Lobe`. This module holds what they share:

- parameter parsing and validation (reflectances and exponent as textures,
  with one-line errors naming the parameter and the allowed range), through
  ``plugins/_props.py``;
- the mixture sampling: the lobe's own importance sampling mixed with cosine
  sampling of the diffuse part, the lobe chosen with probability
  ``w_s / (w_s + w_d)``, ``w_s = mean(rho_s) * A_s(n)`` (``A_s`` the lobe's albedo
  at normal incidence) and ``w_d = mean(rho_d)``, as Mitsuba 0.6's ``phong``
  [Mitsuba06];
- Mitsuba's BSDF contract (``bsdf.h`` [Mitsuba3]; mitsuba3 issue 1011
  [Mitsuba3-1011]): ``eval`` returns
  ``f * cos(theta_o)``, ``sample`` returns ``(BSDFSample3f, f cos(theta_o) / pdf)``
  with ``pdf`` the density of the *mixture* in solid angle (sr^-1), and
  ``eval_pdf`` returns both; directions are in the local frame (normal = +z);
  the BSDF is one-sided (zero when ``cos(theta_i) <= 0`` or ``cos(theta_o) <= 0``).

Units: reflectances are dimensionless, BSDF values are in sr^-1.

References (docs/references.md):

- [Mitsuba06] W. Jakob, Mitsuba renderer documentation, version 0.6, the
  ``phong`` plugin.
- [Mitsuba3] W. Jakob et al., Mitsuba 3 renderer, version 3.9.1 (its ``bsdf.h``).
- [Mitsuba3-1011] mitsuba3 issue 1011, "Weird impact of sampling methods on
  custom BSDF plugin rendering in Python", 2023.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ._props import Spec, channel_mean, fmt_g, param
from ._warps import rejected_direction
__all__ = ["Lobe", "glossy_spec", "parse", "make_class"]

INV_PI = 1.0 / math.pi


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
    - ``pdf(wi, wo, n)``: that density in sr^-1 (for ``wo`` above the horizon);
    - ``exponent_max``: the largest exponent accepted (measured:
      ``tests/_glossy_checks.py::test_largest_exponent_stays_finite``).
    """

    name: str
    value: Callable
    albedo0: Callable
    sample: Callable
    pdf: Callable
    nonphysical: str
    #: Largest exponent whose value, density and sample weight stay finite in float32.
    exponent_max: float


# --- the parameters (declared once: plugins/_props.py) and their reading -------------------

def glossy_spec(plugin: str, exponent_max: float) -> Spec:
    """The parameters of a glossy model (phong, blinn), with its largest exponent."""
    unit = dict(lo=0.0, hi=1.0, allowed="[0, 1]")
    return Spec(plugin, (
        param("diffuse_reflectance", "spectrum or texture", "exposed differentiable", default=0.5, **unit),
        param("specular_reflectance", "spectrum or texture", "exposed differentiable", default=0.2, **unit),
        param("exponent", "float or texture", "exposed differentiable discontinuous", lo=0.0, hi=exponent_max,
              default=30.0, allowed=f"[0, {exponent_max:g}] (float32: larger exponents overflow)",
              show=lambda v: f"{v[0]:g}"),
        param("normalized", "boolean", "nonphysical", default=True),
    ), out_of_range="{plugin}: {name} = {value} is outside the allowed range {allowed}",
        texture_out_of_range="{plugin}: {name} texture reaches {bad:g}, outside the allowed range {allowed}",
        show=fmt_g)


def parse(props, spec: Spec):
    """Read and validate the shared parameters; return a dict of them.

    Raises ValueError with one line naming the parameter and its allowed range.
    """
    out = {}
    consts = {}
    for name in ("diffuse_reflectance", "specular_reflectance"):
        default = spec[name].default
        vals = spec.constant(props, name)
        if vals is None and not (name in props):
            vals = [default]
        if vals is not None:
            consts[name] = vals
        tex = props.get_texture(name, default)
        if vals is None:
            spec.texture(tex, name, slack=1e-6)
        out[name] = tex

    n_vals = spec.constant(props, "exponent")
    exp_tex = props.get_texture("exponent", spec["exponent"].default)
    if n_vals is None and ("exponent" in props):
        spec.texture(exp_tex, "exponent")
    out["exponent"] = exp_tex

    out["normalized"] = normalized = spec.boolean(props, "normalized")

    if normalized and "diffuse_reflectance" in consts and "specular_reflectance" in consts:
        d, s = consts["diffuse_reflectance"], consts["specular_reflectance"]
        if len(d) != len(s):
            d, s = d * (3 // len(d)), s * (3 // len(s))
        total = max(a + b for a, b in zip(d, s))
        if total > 1.0 + 1e-6:
            raise spec.error(f"diffuse_reflectance + specular_reflectance = {total:g} exceeds 1 "
                             "(allowed range [0, 1] with normalized=true; normalized=false lifts this)")
    return out


# --- the class -----------------------------------------------------------------------------

def make_class(lobe: Lobe, spec: Spec, class_name: str):
    """Build the BSDF class for the current Mitsuba variant."""
    import drjit as dr
    import mitsuba as mi

    class GlossyBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            p = parse(props, spec)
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

            bs.eta = 1.0
            bs.sampled_component = dr.select(choose_glossy, mi.UInt32(1), mi.UInt32(0))
            bs.sampled_type = dr.select(choose_glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                        mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
            bs.pdf = self._pdf(si, wo, p_s, n, has_diffuse, has_glossy)
            active = active & (bs.pdf > 0)
            value = self._value(si, wo, rho_d, rho_s, n, has_diffuse, has_glossy) * mi.Frame3f.cos_theta(wo)
            bs.pdf = dr.select(active, bs.pdf, 0.0)
            # A rejected sample points below the horizon, as the built-ins' do:
            # blendbsdf evaluates its other BSDF at bs.wo, which must be zero there.
            bs.wo = rejected_direction(wo, active)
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
