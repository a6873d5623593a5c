"""Irradiance integrator (``irradiance``)
=======================================

Each camera ray's first hit gets the irradiance ``E`` (W m^-2) arriving on the
hemisphere of its surface normal, from every emitter of the scene, with
shadows. Built for measuring, not for pictures: the image is a map of ``E``.

.. pluginparameters::

 * - interreflections
   - integer
   - Reflections of light before it reaches the receiver that are counted:
     0 = direct light only; k >= 1 adds light reflected up to k times (a
     ``path`` estimate along a cosine-sampled ray). Range 0..64.
     (Default: 0)
   - -
 * - emitter_samples
   - integer
   - Emitter samples per non-delta emitter per camera sample, range
     1..1024. Delta emitters always take one exact sample. (Default: 1)
   - -
 * - cosine_samples
   - integer
   - Cosine-weighted hemisphere samples per camera sample for area and
     environment emitters, range 0..1024; 0 = emitter sampling only, still
     unbiased for lights that emitter sampling covers. (Default: 1)
   - -

Outputs
-------
- The main channels: ``E`` (W m^-2). ``steradian render --quantity irradiance``
  writes them as the layer ``irradiance.*``.
- With an ``orthographic`` sensor, the AOVs ``flux.*``: ``E`` times the surface
  area that the pixel covers, ``A_px / |cos|`` (W per pixel), where ``A_px`` is
  the pixel's cross-section in world units and ``cos`` the cosine between the
  camera ray and the surface normal. The sum of a ``flux`` image over the
  pixels of a surface is the flux that surface receives.

The normal used is the geometric normal, turned toward the camera: the map
shows the irradiance on the side of the surface the camera sees.

Model
-----
``E(p, n) = integral over the hemisphere of L_i(p, w) max(0, n.w) dw``
(the definition of irradiance; Pharr, Jakob & Humphreys, *Physically Based
Rendering*, 4th ed., sec. 4.1.1).

- Delta emitters (``point``, ``spot``, steradian's ``warnspot`` ...):
  ``Emitter.sample_direction`` at ``p`` returns ``I(w) / r^2`` for the single
  direction ``w`` toward the light; ``E = I cos / r^2`` (the inverse-square
  cosine law), times the visibility of a shadow ray. One sample is exact.
  (Mitsuba's ``irradiancemeter`` reads 0 here: its rays never hit a delta
  light, mitsuba3 issue 365.)
- Area lights of uniform radiance (rectangles, triangle meshes, spheres, disks):
  Lambert's closed-form unoccluded irradiance minus the occluded part, which
  solid-angle samples with shadow rays estimate (:mod:`steradian.area_sampling`);
  exact where nothing blocks the light.
- Other area and environment emitters: for each emitter, one-sample MIS of emitter
  sampling (``pdf_e``) and cosine-weighted hemisphere sampling
  (``pdf_c = cos / pi``), power heuristic ``w_i = pdf_i^2 / (pdf_e^2 + pdf_c^2)``
  (Veach 1997, ch. 9, eq. 9.13). A cosine sample that hits emitter ``k`` is
  weighted against ``k``'s own direction pdf.
- Participating media: one homogeneous absorbing medium filling the scene
  scales each light path by its Beer-Lambert transmittance
  ``exp(-sigma_t d)`` (exact); bounded, heterogeneous or scattering media
  are refused (``steradian.selection.measurement_medium``).
- Interreflections: ``pi * L_r`` along the same cosine-sampled ray, ``L_r`` the
  radiance that Mitsuba's ``path`` integrator estimates with
  ``max_depth = k + 1``, minus the emission of the first hit (already counted
  above; Mitsuba 3.9's ``hide_emitters`` returned 0 for such rays here).

The estimator itself is :func:`steradian.estimators.irradiance_at`, which the
measurements (:mod:`steradian.probes`) also use.

.. code-block:: xml

    <integrator type="irradiance">
        <integer name="interreflections" value="0"/>
    </integrator>
"""

from __future__ import annotations

from steradian.estimators import MAX_INTERREFLECTIONS, irradiance_at, make_path, ortho_pixel_area, receiver_interaction
from steradian.selection import measurement_medium
from steradian.spectral import color_channels, to_output_color

from ._props import Spec, param

__all__ = ["PLUGIN_KIND", "PLUGIN_NAME", "SPEC", "make_plugin"]

PLUGIN_NAME = "irradiance"
PLUGIN_KIND = "integrator"

_MAX_SAMPLES = 1024

#: The parameters, declared once (plugins/_props.py).
SPEC = Spec(PLUGIN_NAME, (
    param("interreflections", "integer", lo=0, hi=MAX_INTERREFLECTIONS, default=0),
    param("emitter_samples", "integer", lo=1, hi=_MAX_SAMPLES, default=1),
    param("cosine_samples", "integer", lo=0, hi=_MAX_SAMPLES, default=1),
))


def make_plugin():
    import drjit as dr
    import mitsuba as mi

    class IrradianceIntegrator(mi.SamplingIntegrator):
        #: What the film's main channels are (read by ``steradian.render.render_layers``).
        film_quantity = "irradiance"

        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.m_interreflections = SPEC.integer(props, "interreflections")
            self.m_emitter_samples = SPEC.integer(props, "emitter_samples")
            self.m_cosine_samples = SPEC.integer(props, "cosine_samples")
            self.m_path = make_path(self.m_interreflections) if self.m_interreflections else None
            self.m_pixel_area = {}
            self.m_medium = {}

        def _area_for(self, scene):
            key = id(scene)
            if key not in self.m_pixel_area:
                sensors = scene.sensors()
                self.m_pixel_area[key] = ortho_pixel_area(sensors[0]) if sensors else None
            return self.m_pixel_area[key]

        def _medium_for(self, scene):
            # The homogeneous absorbing medium filling the scene (None: vacuum); other media are refused
            # (steradian.render checks this before rendering, so the refusal is one line there).
            key = id(scene)
            if key not in self.m_medium:
                self.m_medium[key] = measurement_medium(scene, self.m_interreflections)
            return self.m_medium[key]

        def aov_names(self):
            # Always declared: the film layout must not depend on the scene.
            return [f"flux.{c}" for c in color_channels()]

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(mi.Ray3f(ray), active)
            valid = active & si.is_valid()
            # Geometric normal, turned toward the camera.
            n = dr.select(dr.dot(si.n, ray.d) < 0, si.n, -si.n)
            rx = receiver_interaction(si.p, n, si.wavelengths)
            E = irradiance_at(scene, rx, sampler, valid, self.m_interreflections, self.m_emitter_samples,
                              self.m_cosine_samples, self.m_path, medium=self._medium_for(scene))
            E = dr.select(valid, E, 0.0)
            area = self._area_for(scene)
            if area is None:
                flux = [mi.Float(0.0)] * len(color_channels())
            else:
                f = E * (area / dr.maximum(dr.abs(dr.dot(ray.d, n)), 1e-8))
                c = to_output_color(f, ray.wavelengths, valid)
                flux = [dr.select(valid, c[i], 0.0) for i in range(len(color_channels()))]
            return E, valid, flux

        def class_name(self):
            # Mitsuba reports a Python plugin as its base class; headers name the integrator by this.
            return "IrradianceIntegrator"

        def to_string(self):
            return (f"IrradianceIntegrator[interreflections = {self.m_interreflections}, "
                    f"emitter_samples = {self.m_emitter_samples}, cosine_samples = {self.m_cosine_samples}]")

    return IrradianceIntegrator
