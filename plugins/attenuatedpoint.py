"""Point light with the classic decay function 1/(a + b r + c r^2) (:monosp:`attenuatedpoint`)
==============================================================================================

.. pluginparameters::

 * - intensity
   - spectrum
   - Radiant intensity I, the same in every direction, in W sr^-1 (spectral
     variants: W sr^-1 nm^-1), finite and >= 0; exposed as
     ``intensity.value``. (Default: 1)
   - |exposed|, |differentiable|
 * - attenuation
   - vector
   - Coefficients (a, b, c) of the decay function 1/(a + b r + c r^2), r in m;
     a, b, c >= 0, not all zero. (Default: (0, 0, 1), the inverse-square law;
     any other value is non-physical)
   - |exposed|
 * - position
   - point
   - Position of the light (alternative to ``to_world``), as Mitsuba's
     ``point``. (Default: origin)
   - |exposed|
 * - to_world
   - transform
   - Emitter-to-world transform (alternative to ``position``; only its
     translation matters). (Default: identity)
   - -
 * - sampling_weight
   - float
   - Relative weight of this emitter when the integrator picks one.
     (Default: 1)
   - |exposed|

Model
-----
An isotropic point source of radiant intensity I. The irradiance on a surface
at distance r whose normal makes the angle xi with the direction to the light
is

    E = I cos(xi) / (a + b r + c r^2),

the classic decay function of local illumination models (OpenGL's constant, linear and
quadratic attenuation [SegalAkeley]); with (a, b, c) = (0, 0, 1) this is the
inverse-square law E = I cos(xi) / r^2 and the light renders as Mitsuba's
``point`` (tests/test_attenuatedpoint.py checks it). The decay with constant
and linear terms is the empirical attenuation of OpenGL fixed-function
lighting (Segal & Akeley, The OpenGL Graphics System 1.x, section 2.14.1
[SegalAkeley]);
it is not radiometry, so any other value sets ``self.nonphysical`` and the
EXR header of a render says so. Total flux Phi = 4 pi I (W), the integral of
I over the sphere (``flux()``, defined for the physical case: the decay
function has no flux of its own). ``ptracer`` refuses non-default attenuation
(a particle cannot know its receiver's distance).

It is ``warnspot`` with exponent 0 and a 180-degree cutoff (same code, same
sampling: directions uniform on the sphere, every ray weighted by 4 pi I).

XML example
-----------
.. code-block:: xml

    <emitter type="attenuatedpoint">
        <point name="position" x="0" y="0" z="3"/>
        <rgb name="intensity" value="20"/>               <!-- W/sr -->
        <vector name="attenuation" value="1, 0.2, 0.5"/>  <!-- non-physical -->
    </emitter>

References (docs/references.md)
-------------------------------
- [SegalAkeley] M. Segal, K. Akeley, The OpenGL Graphics System: A
  Specification, versions 1.x, sec. 2.14.1 (Lighting).
"""

from __future__ import annotations

from ._props import PHYSICAL_ATTENUATION, Spec, param

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "SPEC", "make_plugin"]

PLUGIN_NAME = "attenuatedpoint"
PLUGIN_KIND = "emitter"

#: The parameters, declared once (plugins/_props.py); intensity and attenuation are read as
#: warnspot reads them.
SPEC = Spec(PLUGIN_NAME, (
    param("intensity", "spectrum", "exposed differentiable", default=1.0),
    param("attenuation", "vector", "exposed nonphysical", default=PHYSICAL_ATTENUATION),
    param("position", "point", "exposed", allowed="coordinates finite in float32", show=tuple),
    param("to_world", "transform"),
    param("sampling_weight", "float", "exposed", lo=0.0, default=1.0, allowed="finite in float32 and >= 0"),
))


def make_plugin():
    import mitsuba as mi

    from steradian.plugins import warnspot

    base = warnspot.make_plugin()

    class AttenuatedPoint(base):
        """Isotropic point light with decay 1/(a + b r + c r^2); see the module docstring."""

        _plugin = PLUGIN_NAME

        def __init__(self, props):
            SPEC.number(props, "sampling_weight")  # before Mitsuba's Emitter stores it as float32
            if "position" in props:
                if "to_world" in props:
                    raise SPEC.error("give either position or to_world, not both")
                p = SPEC.check_values("position", [float(v) for v in props.get("position")])
                props["to_world"] = mi.ScalarTransform4f().translate(mi.ScalarVector3f(*p))
            for name in ("exponent", "cutoff_angle"):
                if name in props:
                    raise SPEC.error(f"has no parameter {name!r} (an isotropic light; use warnspot)")
            base.__init__(self, props)
            self.m_position = self.m_to_world @ mi.Point3f(0.0, 0.0, 0.0)  # exposed, as point's

        def _read_shape_params(self, props):
            self.m_s_f64, self.m_theta_f64 = 0.0, 180.0  # isotropic: I(theta) = I
            self.m_exponent = mi.Float(0.0)
            self.m_cutoff_angle = mi.Float(180.0)

        def traverse(self, cb):
            # the names of Mitsuba's point light, plus attenuation
            mi.Emitter.traverse(self, cb)  # sampling_weight
            cb.put("position", self.m_position, mi.ParamFlags.NonDifferentiable)
            cb.put("intensity", self.m_intensity, mi.ParamFlags.Differentiable)
            cb.put("attenuation", self.m_attenuation, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys=[]):
            self.m_to_world = mi.Transform4f().translate(mi.Vector3f(self.m_position))
            base.parameters_changed(self, keys)

        def flux(self, wavelengths=None):
            """Phi = 4 pi I (W per channel; W nm^-1 at ``wavelengths`` in spectral variants)."""
            return base.flux(self, wavelengths)

        def to_string(self):
            return (f"AttenuatedPoint[\n  intensity = {self.m_intensity},\n"
                    f"  attenuation = {self.m_att_f64},\n  position = {self.m_origin},\n"
                    f"  nonphysical = {self.nonphysical}\n]")

    return AttenuatedPoint
