"""Warn spot light (:monosp:`warnspot`)
======================================

.. pluginparameters::

 * - intensity
   - spectrum
   - Radiant intensity I0 on the spot's axis, in W sr^-1 (spectral variants:
     W sr^-1 nm^-1), finite and >= 0; exposed as ``intensity.value``.
     (Default: 1, a D65 spectrum in spectral variants, as Mitsuba's ``spot``)
   - |exposed|, |differentiable|
 * - exponent
   - float
   - Warn's exponent s >= 0 of the cos^s(theta) falloff, finite in float32.
     (Default: 1)
   - |exposed|
 * - cutoff_angle
   - float
   - Half-angle theta_c of the cone from the axis, in degrees,
     0 < theta_c <= 180. (Default: 90)
   - |exposed|
 * - attenuation
   - vector
   - Coefficients (a, b, c) of the classic decay function 1/(a + b r + c r^2)
     (OpenGL's constant, linear and quadratic attenuation [SegalAkeley]),
     r in m. a, b, c >= 0, not all zero; a 3-vector. (Default: (0, 0, 1),
     exact inverse-square radiometry; any other value is non-physical)
   - |exposed|
 * - to_world
   - transform
   - Emitter-to-world transform: the spot sits at the origin of its local
     frame and points along +z; place it with ``<lookat>``. Must be rigid
     (rotation + translation). (Default: identity)
   - |exposed|
 * - sampling_weight
   - float
   - Relative weight of this emitter when the integrator picks one, as for
     every Mitsuba emitter. (Default: 1)
   - |exposed|

Model (Warn 1983)
-----------------
A point source with the radiant intensity of Warn's spot light

    I(theta) = I0 cos^s(theta)   for theta <= theta_c,   0 beyond,

theta measured from the axis (D. R. Warn, "Lighting controls for synthetic
images", SIGGRAPH 1983 [Warn1983], p. 15, eq. for the "spotlight" directional
distribution). Irradiance on a surface at distance r whose normal makes the
angle xi with the direction to the light:

    E = I(theta) cos(xi) / r^2                        (inverse-square law)
    E = I(theta) cos(xi) / (a + b r + c r^2)           (classic decay function, non-physical)

Cutoffs beyond 90 degrees. Warn's lobe is that of a specular reflector lit
by a point source, so it lives on the front hemisphere: for s > 0, I(theta)
= I0 max(cos(theta), 0)^s, and a cutoff beyond 90 degrees emits exactly as
theta_c = 90. Taking cos^s literally where cos(theta) < 0 is not a radiant
intensity: for odd integer s it is negative, for even s it is a second lobe
behind the light, and for fractional s it is not a real number. The flux
formula evaluated with c = cos(theta_c) < 0 inherits this (s = 1, theta_c =
120: 3 pi I0 / 4 instead of pi I0; s = 3, theta_c = 180: 0; s = 2,
theta_c = 180: 4 pi I0 / 3, the two-lobed light), so flux() uses
c = max(cos(theta_c), 0) when s > 0, which is what the light emits.
s = 0 is the uniform cone and takes any cutoff up to 180 degrees (theta_c =
180: an isotropic point, flux 4 pi I0). The two readings meet only at
theta_c <= 90: for theta_c > 90, s = 0 emits behind the light and any s > 0
does not (s = 0.001, theta_c = 180: Phi = 2 pi I0 / 1.001, not 4 pi I0).

Total flux, integrating I over the cone (W, or W nm^-1):

    Phi = 2 pi I0 (1 - c^(s+1)) / (s + 1),   c = cos(theta_c), or max(cos(theta_c), 0) if s > 0

Light tracing (``sample_ray``) samples the direction exactly in proportion to
I(theta): with u uniform in [0, 1),

    cos(theta) = (1 - u (1 - c^(s+1)))^(1/(s+1)),   phi = 2 pi u'   (u = 0 on the axis),

whose density is I(theta)/Phi per steradian (the inverse of the cumulative
flux above), so every ray carries the weight Phi (times the wavelength
sampling weight in spectral variants) and ``ptracer`` agrees with ``path``.

Precision: directions are float32, whose cosine cannot resolve a cone under
about 1 degree (1 - cos(0.01 deg) = 1.5e-8 is a quarter of a float32 ulp of 1).
The light therefore works with w = 1 - cos(theta) instead: ``sample_ray``
draws w = -expm1(log1p(-t) / (s+1)) (the inverse CDF above, rewritten) and
sin(theta) = sqrt(w (2 - w)), and the cone test reads w = (x^2 + y^2)/(1 + z)
of the local direction against 1 - cos(theta_c) from float64. Sampled rays stay
16 float32 ulps inside the cone's edge, so the light's own test never reads
them as outside. Measured (``steradian stability``): cones down to 0.01 degree
pass chi-square at every exponent to 1e4, and no ray leaves the cone (before:
chi-square failed at 1 degree and below, and 2 % of the rays of a 0.01-degree
cone were outside it). flux() and the cone terms are float64 (expm1/log1p).

Near the light (r -> 0): the distance is taken from the offset divided by its
largest component (a plain float32 norm squares offsets under 1e-19 m to 0),
and the inverse-square law is (1/(r sqrt(c)))^2. The value is right to
float32 precision wherever I/r^2 is finite in float32 and +inf beyond
(r < 5.4e-20 m for I = 1 W/sr), as Mitsuba's ``point``; never a silent 0. A
receiver exactly on the light has no direction: the isotropic case
(``attenuatedpoint``, s = 0 with a 180-degree cutoff) still returns I/a (+inf
for the inverse-square law), a spot returns 0 there.

The decay function is a property of the light-to-receiver distance, so a
particle tracer cannot apply it: ``sample_ray`` refuses non-default
attenuation with an error (use ``path`` or ``direct``). Rendered outputs with
non-default attenuation carry a ``steradian:nonphysical`` header note
(``self.nonphysical``).

Python API beyond Mitsuba's: ``flux(wavelengths=None)`` returns the analytic
Phi as a numpy float64 array: per channel (W) in RGB/mono variants, per
wavelength (W nm^-1, default 550 nm) in spectral variants. It is reachable
from ``scene.emitters()`` (Mitsuba hands back the Python instance).

XML example
-----------
.. code-block:: xml

    <emitter type="warnspot">
        <rgb name="intensity" value="10"/>            <!-- W/sr on the axis -->
        <float name="exponent" value="8"/>
        <float name="cutoff_angle" value="40"/>        <!-- half-angle, degrees -->
        <vector name="attenuation" value="0, 0, 1"/>   <!-- a, b, c -->
        <transform name="to_world">
            <lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>

References (docs/references.md)
-------------------------------
- [Warn1983] D. R. Warn, "Lighting controls for synthetic images", Computer
  Graphics 17(3) (SIGGRAPH 1983).
- [SegalAkeley] M. Segal, K. Akeley, The OpenGL Graphics System: A
  Specification, versions 1.x, sec. 2.14.1 (the classic decay function).
"""

from __future__ import annotations

import math

import numpy as np

from steradian.estimators import dr_scalar

from ._props import (PHYSICAL_ATTENUATION, Spec, check_attenuation, check_attenuation_peak, check_rigid, fmt_g,
                     intensity_texture, number, param, spectrum_at, traversable_float)
from ._warps import expm1, log1p

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "SPEC", "PHYSICAL_ATTENUATION", "check_attenuation", "attenuation_note",
           "intensity_texture", "check_rigid", "cone_terms", "flux_factor", "one_minus_cos_cutoff", "make_plugin"]

PLUGIN_NAME = "warnspot"
PLUGIN_KIND = "emitter"

#: The parameters, declared once (plugins/_props.py); intensity, attenuation and to_world are
#: checked by their own readers there (shared with attenuatedpoint).
SPEC = Spec(PLUGIN_NAME, (
    param("intensity", "spectrum", "exposed differentiable", default=1.0),
    param("exponent", "float", "exposed", lo=0.0, default=1.0,
          allowed="Warn's exponent s must be >= 0 and finite in float32"),
    param("cutoff_angle", "float", "exposed", lo=0.0, lo_open=True, hi=180.0, default=90.0,
          allowed="the half-angle from the axis must satisfy 0 < cutoff_angle <= 180 (degrees)"),
    param("attenuation", "vector", "exposed nonphysical", default=PHYSICAL_ATTENUATION),
    param("to_world", "transform", "exposed"),
    param("sampling_weight", "float", "exposed", lo=0.0, default=1.0, allowed="finite in float32 and >= 0"),
), out_of_range="{plugin}: {name} = {value} is out of range; {allowed}", show=fmt_g)


# --- parameter checks (plugins/_props.py, shared with attenuatedpoint) --------------------

def attenuation_note(att) -> str | None:
    """The non-physical note for a decay other than the inverse-square law."""
    if tuple(att) == PHYSICAL_ATTENUATION:
        return None
    a, b, c = att
    return f"decay 1/({a:g} + {b:g} r + {c:g} r^2) instead of 1/r^2"


def cone_terms(exponent: float, cutoff_deg: float) -> tuple[float, float]:
    """(c_eff, 1 - c_eff^(s+1)) in float64, c_eff the cosine where emission stops.

    1 - c^(s+1) = -expm1((s+1) log c) with 1 - c = 2 sin^2(theta_c/2) keeps the
    relative precision for narrow cones (plain 1 - c^(s+1) cancels).
    """
    theta = math.radians(cutoff_deg)
    if exponent > 0 and theta > math.pi / 2:
        theta = math.pi / 2  # cos^s is 0 beyond 90 degrees: the front hemisphere only
    c = math.cos(theta)
    if c > 0:
        one_minus_c = 2.0 * math.sin(theta / 2) ** 2
        k = -math.expm1((exponent + 1.0) * math.log1p(-one_minus_c))
    else:  # s == 0 here unless theta == 90 deg (c == 0 -> c^(s+1) == 0)
        k = 1.0 - (c ** (exponent + 1.0) if c != 0 else 0.0)
    return c, k


def one_minus_cos_cutoff(exponent: float, cutoff_deg: float) -> float:
    """1 - c_eff in float64, c_eff the cosine where emission stops (cos^s is 0 beyond 90 degrees for
    s > 0); 4 for the whole sphere (theta_c = 180 with s = 0: an isotropic point)."""
    theta = math.radians(cutoff_deg)
    if exponent > 0 and theta > math.pi / 2:
        theta = math.pi / 2
    if exponent == 0 and cutoff_deg >= 180.0:
        return 4.0
    return 2.0 * math.sin(theta / 2) ** 2


def flux_factor(exponent: float, cutoff_deg: float) -> float:
    """Phi / I0 = 2 pi (1 - c^(s+1)) / (s+1) in sr (Warn 1983 [Warn1983] lobe integrated over the cone)."""
    _, k = cone_terms(exponent, cutoff_deg)
    return 2.0 * math.pi * k / (exponent + 1.0)


def make_plugin():
    import drjit as dr
    import mitsuba as mi

    jit = dr.is_jit_v(mi.Float)
    spectral = mi.is_spectral

    class WarnSpot(mi.Emitter):
        """Warn (1983) [Warn1983] spot light; see the module docstring."""

        _plugin = PLUGIN_NAME

        def __init__(self, props):
            SPEC.number(props, "sampling_weight")  # before Mitsuba's Emitter stores it as float32
            mi.Emitter.__init__(self, props)
            self.m_flags = mi.EmitterFlags.DeltaPosition
            self.m_to_world = self.world_transform()  # exposed through traverse, as spot's
            check_rigid(self.m_to_world, self._plugin)
            self.m_intensity = intensity_texture(props, self._plugin)
            self._read_shape_params(props)
            att = props.get("attenuation", mi.ScalarVector3f(*PHYSICAL_ATTENUATION))
            self.m_att_f64 = check_attenuation(att, self._plugin)
            check_attenuation_peak(self.m_att_f64, self._intensity_peak(), self._plugin)
            self.nonphysical = attenuation_note(self.m_att_f64)
            self.m_attenuation = mi.Vector3f(*self.m_att_f64)
            self._update()

        # -- parameters ---------------------------------------------------------------------

        def _read_shape_params(self, props):
            s = number(props, self._plugin, "exponent", SPEC["exponent"].default)
            theta = number(props, self._plugin, "cutoff_angle", SPEC["cutoff_angle"].default)
            self._check_shape(s, theta)
            self.m_s_f64, self.m_theta_f64 = s, theta
            # Dr.Jit types, so that mi.traverse can set them in scalar variants too
            self.m_exponent = traversable_float(s)
            self.m_cutoff_angle = traversable_float(theta)

        def _check_shape(self, s, theta):
            SPEC.value("exponent", s)
            SPEC.value("cutoff_angle", theta)

        def _update(self):
            """Recompute derived values from the Python-side parameters (float64)."""
            c, k = cone_terms(self.m_s_f64, self.m_theta_f64)
            # theta_c = 180 deg: emit everywhere, also where rounding puts cos(theta) a hair below -1
            self.m_cos_cutoff = mi.Float(c if self.m_theta_f64 < 180 else -2.0)
            # 1 - cos(theta_c) in float64 (2 sin^2(theta_c / 2) keeps it for narrow cones); 4 where the
            # cone is the whole sphere (every direction inside, rounding included)
            self.m_one_minus_cutoff = mi.Float(one_minus_cos_cutoff(self.m_s_f64, self.m_theta_f64))
            # sampled directions stay 16 float32 ulps inside the cone, so that the light's own cone
            # test on the (rounded) ray direction never reads them as outside; the density moved is
            # under 2e-6 of the rays, far below the light tracer's float32 weight tolerance
            self.m_w_max = mi.Float(min(one_minus_cos_cutoff(self.m_s_f64, self.m_theta_f64), 2.0) * (1.0 - 16 * 2.0 ** -24))
            self.m_k = mi.Float(k)  # 1 - c^(s+1), for sampling
            self.m_inv_s1 = mi.Float(1.0 / (self.m_s_f64 + 1.0))
            self.m_flux_factor = mi.Float(flux_factor(self.m_s_f64, self.m_theta_f64))
            self.m_s = mi.Float(self.m_s_f64)
            to_world = self.m_to_world
            self.m_to_local = to_world.inverse()
            self.m_origin = to_world @ mi.Point3f(0, 0, 0)
            self.m_axis = dr.normalize(to_world @ mi.Vector3f(0, 0, 1))
            if jit:  # keep them out of the kernels' source: a change costs no recompile
                dr.make_opaque(self.m_cos_cutoff, self.m_one_minus_cutoff, self.m_w_max, self.m_k, self.m_inv_s1, self.m_flux_factor, self.m_s,
                               self.m_attenuation, self.m_origin, self.m_axis, self.m_to_local, self.m_to_world)

        def traverse(self, cb):
            mi.Emitter.traverse(self, cb)  # sampling_weight, as the built-in emitters
            cb.put("intensity", self.m_intensity, mi.ParamFlags.Differentiable)
            cb.put("exponent", self.m_exponent, mi.ParamFlags.NonDifferentiable)
            cb.put("cutoff_angle", self.m_cutoff_angle, mi.ParamFlags.NonDifferentiable)
            cb.put("attenuation", self.m_attenuation, mi.ParamFlags.NonDifferentiable)
            cb.put("to_world", self.m_to_world, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys=[]):
            s, theta = dr_scalar(self.m_exponent), dr_scalar(self.m_cutoff_angle)
            self._check_shape(s, theta)
            att = check_attenuation(np.asarray(self.m_attenuation, dtype=np.float64).ravel()[:3]
                                    if jit else [self.m_attenuation[i] for i in range(3)], self._plugin)
            if "intensity" in keys or any(str(k).startswith("intensity") for k in keys):
                probe = self._intensity_values(np.arange(360.0, 831.0, 10.0) if spectral else None)
                if not (np.all(np.isfinite(probe)) and probe.min() >= 0):
                    raise ValueError(f"{self._plugin}: intensity = {probe.min():g} (its minimum) is out of range; "
                                     "radiant intensity must be finite and >= 0 (W sr^-1; per nm in spectral variants)")
            check_attenuation_peak(att, self._intensity_peak(), self._plugin)
            check_rigid(self.m_to_world, self._plugin)
            self.m_s_f64, self.m_theta_f64, self.m_att_f64 = s, theta, att
            self.nonphysical = attenuation_note(att)
            self._update()
            self._mark_dirty(keys)

        def _mark_dirty(self, keys):
            """Run Mitsuba's Emitter::parameters_changed, which sets the emitter's
            dirty flag: the scene then rebuilds its emitter distribution from
            ``sampling_weight`` (mitsuba3 render/scene.cpp). Python cannot set the
            flag otherwise (``set_dirty`` is not bound). The binding dispatches
            the call to this override once more before nanobind runs the C++
            base; the checks and ``_update`` are idempotent, so that is harmless."""
            mi.Emitter.parameters_changed(self, keys)

        # -- the model ----------------------------------------------------------------------

        def _falloff(self, local_d):
            """cos^s(theta) inside the cone, 0 outside (Warn 1983 [Warn1983]); local_d normalized.

            The cone test compares 1 - cos(theta) = (x^2 + y^2) / (1 + z), which keeps its
            relative precision near the axis, with 1 - cos(theta_c) from float64: a plain
            float32 ``cos(theta) >= cos(theta_c)`` cannot tell directions apart within about
            3e-4 rad of the axis (cones under 1 degree). The whole-sphere cone (theta_c = 180,
            s = 0) emits in every direction, also the undefined one of a receiver on the light.
            """
            cos_t = local_d.z
            lobe = dr.select(self.m_s > 0, dr.power(dr.maximum(cos_t, 0.0), self.m_s), 1.0)
            front = cos_t > 0  # the denominator guarded: scalar variants evaluate both branches
            one_minus = dr.select(front, (local_d.x * local_d.x + local_d.y * local_d.y)
                                  / dr.select(front, 1.0 + cos_t, 1.0), 1.0 - cos_t)
            inside = (one_minus <= self.m_one_minus_cutoff) | ((self.m_one_minus_cutoff > 2.0) & (self.m_s == 0))
            return dr.select(inside, lobe, 0.0)

        def _inverse_decay(self, dist):
            """1 / (a + b r + c r^2) in m^-2 (the classic decay function; c r^2 alone is the inverse-square
            law). For a = b = 0 it is (1 / (r sqrt(c)))^2: r^2 underflows float32 below r = 1e-19 m while
            1/r^2 is still finite there; this form is exact to float32 until 1/r^2 itself overflows
            (r < 5.4e-20 m for c = 1), and then +inf, as Mitsuba's point light."""
            a, b, c = self.m_attenuation.x, self.m_attenuation.y, self.m_attenuation.z
            inv_sq = dr.square(dr.rcp(dist) * dr.rsqrt(c))
            return dr.select((a == 0) & (b == 0), inv_sq, dr.rcp(dr.fma(dr.fma(c, dist, b), dist, a)))

        def _to_light(self, p):
            """(unit direction from ``p`` to the light, distance in m), free of float32 underflow: the
            offset is divided by its largest component before it is squared (a plain norm squares
            offsets under 1e-19 m to 0 and loses both). A receiver on the light: distance 0,
            direction 0."""
            d = mi.Vector3f(self.m_origin - p)  # mi.Vector3f: Point3f - Point3f stays a Point3f in Python
            m = dr.maximum(dr.maximum(dr.abs(d.x), dr.abs(d.y)), dr.abs(d.z))
            on = m > 0
            m_safe = dr.select(on, m, 1.0)
            # divisions, not d * rcp(m): 1/m overflows for subnormal offsets (under 3e-39 m)
            unit = mi.Vector3f(d.x / m_safe, d.y / m_safe, d.z / m_safe)
            length = dr.norm(unit)
            return dr.select(on, unit / dr.select(on, length, 1.0), mi.Vector3f(0.0)), dr.select(on, m * length, 0.0)

        def _eval_intensity(self, wavelengths, time, active):
            si = dr.zeros(mi.SurfaceInteraction3f) if jit else mi.SurfaceInteraction3f()
            si.wavelengths = wavelengths
            si.time = time
            si.p = self.m_origin
            return self.m_intensity.eval(si, active)

        def _radiant(self, it, d_to_light, dist, active):
            """I(theta) / decay(r) for the receiver ``it``; d_to_light unit, receiver -> light."""
            # mi.Vector3f: Point3f - Point3f stays a Point3f in Python and would be translated
            local = dr.normalize(self.m_to_local @ mi.Vector3f(-d_to_light))
            f = self._falloff(local)
            active = active & (f > 0)
            val = self._eval_intensity(it.wavelengths, it.time, active)
            return dr.select(active, val * (f * self._inverse_decay(dist)), 0.0)

        # -- Mitsuba's emitter interface ----------------------------------------------------

        def sample_direction(self, it, sample, active=True):
            sample = mi.Point2f(sample)  # a list, as the C++ bindings accept
            ds = mi.DirectionSample3f()
            p = mi.Point3f(self.m_origin)
            d, dist = self._to_light(it.p)
            ds.p = p
            ds.n = mi.Normal3f(0.0)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = mi.EmitterPtr(self) if jit else self
            ds.d = d
            ds.dist = dist
            return ds, self._radiant(it, d, dist, active)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)  # a delta position: no density w.r.t. solid angle

        def eval_direction(self, it, ds, active=True):
            return self._radiant(it, ds.d, ds.dist, active)

        def eval(self, si, active=True):
            return mi.Spectrum(0.0)  # a point cannot be hit by a ray

        def sample_wavelengths(self, si, sample, active=True):
            sample = mi.Float(sample)
            if spectral:  # importance-sample the intensity spectrum, as spot.cpp does
                return self.m_intensity.sample_spectrum(si, mi.sample_shifted(sample), active)
            return si.wavelengths, self.m_intensity.eval(si, active)

        def sample_position(self, time, sample, active=True):
            time = mi.Float(time)
            ps = mi.PositionSample3f()
            ps.p = mi.Point3f(self.m_origin)
            ps.n = mi.Normal3f(self.m_axis)
            ps.uv = mi.Point2f(0.5)
            ps.time = time
            ps.pdf = mi.Float(1.0)
            ps.delta = mi.Bool(True)
            return ps, mi.Float(1.0)

        def _sample_local_direction(self, u):
            """Direction with density I(theta)/Phi (inverse CDF of the cone's flux, Warn 1983 [Warn1983]).

            The inverse CDF of plugins/_warps.py (``sample_warn_cone``) written for 1 - cos(theta):
            w = 1 - (1 - t)^(1/(s+1)) = -expm1(log1p(-t) / (s+1)), t = u (1 - c^(s+1)), and
            sin(theta) = sqrt(w (2 - w)). The float32 cosine of the plain form rounds to 1 or to
            1 - 6e-8 in cones under 1 degree (2 % of the rays of a 0.01-degree cone fell outside
            it); w keeps its relative precision. ``sample_warn_cone`` is the same density, but for
            directions held 16 ulps inside the cone's edge (``_w_max``) and for the sense of u:
            u = 0 is the axis here, so that a sampler's u = 0 (probability 2^-23 in float32) is not
            sent to the edge, where cos^s of a sharp lobe is 0 (the chi-square harness found such
            rays in cells of expected frequency 0 at s = 1e3 and 1e4); the tail beyond the largest
            float32 u < 1 holds the mass that u's last step gives it, as in any float32 inverse CDF."""
            t = u.x * self.m_k
            w = dr.minimum(dr.select(self.m_s > 0, -expm1(log1p(-t) * self.m_inv_s1), t), self.m_w_max)
            sin_t = dr.safe_sqrt(w * (2.0 - w))
            s_phi, c_phi = dr.sincos(2.0 * dr.pi * u.y)
            return mi.Vector3f(c_phi * sin_t, s_phi * sin_t, 1.0 - w)

        def sample_ray(self, time, wavelength_sample, spatial_sample, direction_sample, active=True):
            if self.nonphysical:
                raise RuntimeError(f"{self._plugin}: attenuation {self.m_att_f64} cannot be light-traced "
                                   "by ptracer (the decay depends on the receiver's distance); use path or direct, or (0, 0, 1)")
            # Python lists and numbers, as the C++ bindings convert them
            time, wavelength_sample = mi.Float(time), mi.Float(wavelength_sample)
            spatial_sample, direction_sample = mi.Point2f(spatial_sample), mi.Point2f(direction_sample)
            local = self._sample_local_direction(spatial_sample)
            si = dr.zeros(mi.SurfaceInteraction3f) if jit else mi.SurfaceInteraction3f()
            si.time = time
            si.p = mi.Point3f(self.m_origin)
            wavelengths, spec_weight = self.sample_wavelengths(si, wavelength_sample, active)
            d = dr.normalize(self.m_to_world @ local)
            ray = mi.Ray3f(si.p, d, time, wavelengths)
            # I(theta) / pdf(theta) = Phi / I0 for every direction inside the cone
            return ray, dr.select(active, spec_weight * self.m_flux_factor, 0.0)

        def bbox(self):
            t = np.asarray(self.m_origin, dtype=np.float64).ravel()
            p = mi.ScalarPoint3f(*(float(v) for v in t[:3]))
            # scalar variants have no Scalar* alias: BoundingBox3f is already scalar there
            return getattr(mi, "ScalarBoundingBox3f", mi.BoundingBox3f)(p, p)

        # -- Python API ---------------------------------------------------------------------

        def flux(self, wavelengths=None):
            """Analytic total flux Phi = 2 pi I0 (1 - c^(s+1))/(s+1) (Warn 1983 [Warn1983] integrated).

            RGB/mono variants: W per channel. Spectral variants: W nm^-1 at
            ``wavelengths`` (nm; default 550). float64 numpy array.
            """
            return flux_factor(self.m_s_f64, self.m_theta_f64) * self._intensity_values(wavelengths)

        def _intensity_peak(self) -> float:
            """The largest radiant intensity (W sr^-1; per nm in spectral variants, over 360-830 nm)."""
            probe = self._intensity_values(np.arange(360.0, 831.0, 10.0) if spectral else None)
            return float(np.max(probe)) if np.all(np.isfinite(probe)) else math.inf

        def _intensity_values(self, wavelengths=None):
            if spectral:
                return spectrum_at(self.m_intensity, 550.0 if wavelengths is None else wavelengths)
            si = dr.zeros(mi.SurfaceInteraction3f) if jit else mi.SurfaceInteraction3f()
            return np.asarray(self.m_intensity.eval(si), dtype=np.float64).ravel()

        def to_string(self):
            return (f"{type(self).__name__}[\n"
                    f"  intensity = {self.m_intensity},\n"
                    f"  exponent = {self.m_s_f64:g},\n"
                    f"  cutoff_angle = {self.m_theta_f64:g} (degrees),\n"
                    f"  attenuation = {self.m_att_f64},\n"
                    f"  to_world = {self.m_to_world},\n"
                    f"  nonphysical = {self.nonphysical}\n]")

    return WarnSpot
