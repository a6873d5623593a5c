"""Gouraud shading integrator (``gouraud``)
==========================================

.. pluginparameters::

 * - hide_emitters
   - boolean
   - Hide emitters seen directly by the camera. (Default: false)
   - -
 * - shadows
   - boolean
   - Trace a shadow ray for every light sample. With false, lights are
     never occluded (non-physical; recorded in ``nonphysical``).
     (Default: true)
   - -
 * - cache
   - boolean
   - Evaluate the lighting once per mesh vertex per render and interpolate
     from that buffer, as a rasterizer does. With false, every camera ray
     re-evaluates its triangle's three vertices (three times the per-pixel
     work). Same expected image; see below. (Default: true)
   - -
 * - interpolation
   - string
   - ``linear``: Gouraud shading, lighting at the three vertices
     interpolated with the barycentrics. ``constant``: the classic (rasterizer's) flat
     shading, lighting evaluated once per face at its centroid with the
     face normal and the centroid's direction to the camera, and that one
     value copied to the whole face (needs no vertex normals).
     (Default: linear)
   - -

Gouraud shading (Gouraud 1971, "Continuous shading of curved surfaces",
IEEE Trans. Computers C-20(6) [Gouraud1971]) computes the lighting at the vertices of a
triangle and interpolates the *intensities* linearly across it. This
integrator does exactly that for a camera ray's first hit on a triangle mesh:

1. It finds the hit triangle's vertices ``v0, v1, v2`` (``si.prim_index`` ->
   ``mesh.face_indices``), their world-space positions and vertex normals.
2. At each vertex ``k`` it builds a surface interaction with position ``v_k``,
   shading normal ``n_k`` and the vertex's own direction to the camera
   ``normalize(eye - v_k)``, and evaluates the direct lighting there:
   ``L_k = sum over emitters e of f(v_k, w_i, w_o) cos(theta_o) L_e / pdf``
   (one light sample per emitter, every emitter of the scene: delta lights
   exactly, area and environment lights by one sample each; a shadow ray for
   each), with the hit surface's own BSDF through ``bsdf.eval``.
3. It returns ``b0 L_0 + b1 L_1 + b2 L_2``, ``(b0, b1, b2)`` the barycentric
   coordinates of the hit point in that triangle (computed from the
   positions, Ericson 2005, "Real-Time Collision Detection" [Ericson2005],
   sec. 3.4, so they are right whether or not the mesh has texture
   coordinates: Mitsuba's ``si.uv`` is the barycentric pair only for meshes
   without them).

*cache* (llvm/cuda RGB and mono variants): before the camera pass the
integrator evaluates ``L_k`` for every vertex of every mesh with the
vertex's own BSDF (``mesh.bsdf()``), averaging ``spp`` light samples per
vertex (exact, and the same value, for delta lights), and the camera pass
only gathers and interpolates them. Its cost is O(vertices x spp) light
evaluations plus O(pixels x spp) gathers, the cost model of Gouraud shading;
without the cache it is 3 x O(pixels x spp) light evaluations. With area
lights the cached vertex values carry their Monte Carlo noise into every
pixel of the triangle (correlated noise, still unbiased). Spectral and
scalar variants, and ``sample()`` called outside ``render()``, use the
per-ray path.

*interpolation = constant* is the rasterizer's flat shading (one value per
face; e.g. OpenGL's ``flat`` qualifier, which takes one vertex's value
instead of the centroid's): the lighting of face ``f`` is ``L_f``, the same
sum at ``c_f = (v0 + v1 + v2) / 3`` with the geometric face normal
``normalize((v1 - v0) x (v2 - v0))`` and ``normalize(eye - c_f)``. Unlike
Mitsuba's ``face_normals=true`` (one normal per face, but position and view
direction per pixel), it loses a highlight inside a face as Gouraud does.

Emission seen directly (area lights, the environment) is added per pixel,
as in Mitsuba's ``direct`` integrator. There is no indirect light. Delta
BSDFs (smooth conductors, glass) reflect no light sample, as with any pure
light-sampling estimator: the integrator warns once per such shape
(Mitsuba's ``direct`` would still show area lights and the environment in a
mirror through its BSDF samples).

Shapes that are not triangle meshes (``sphere``, ``disk``, ...) have no
vertices: they fall back to per-pixel direct lighting at the hit, and the
integrator warns once. A mesh without vertex normals (``face_normals=true``)
cannot be Gouraud-shaded: rendering raises :class:`GouraudError` naming the
mesh. :func:`check_scene` runs the same check up front.

The eye: for perspective and thin-lens sensors the world-space position of
the sensor (the translation of its ``to_world``); for other sensors
(orthographic) the direction to the camera is ``-ray.d``.

.. code-block:: xml

    <integrator type="gouraud"/>
    <shape type="ply">
        <string name="filename" value="meshes/uvsphere_16x8.ply"/>
        <bsdf type="roughplastic"/>
    </shape>

References (docs/references.md):

- [Gouraud1971] H. Gouraud, "Continuous shading of curved surfaces", IEEE
  Transactions on Computers C-20(6), 1971.
- [Ericson2005] C. Ericson, Real-Time Collision Detection, Morgan Kaufmann,
  2005, sec. 3.4.
"""

from __future__ import annotations

import warnings

from steradian.errors import SteradianError
from steradian.meshes import mesh_problems, shape_name

from ._props import Spec, param

__all__ = ["PLUGIN_KIND", "PLUGIN_NAME", "SPEC", "GouraudError", "barycentrics", "check_scene", "make_plugin", "non_meshes"]

PLUGIN_NAME = "gouraud"
PLUGIN_KIND = "integrator"

#: The parameters, declared once (plugins/_props.py).
SPEC = Spec(PLUGIN_NAME, (
    param("hide_emitters", "boolean", default=False),
    param("shadows", "boolean", "nonphysical", default=True),
    param("cache", "boolean", default=True),
    param("interpolation", "string", default="linear", choices=("linear", "constant")),
))


class GouraudError(SteradianError):
    """A scene cannot be Gouraud-shaded as given (a mesh lacks vertex normals)."""


def check_scene(scene) -> None:
    """Raise :class:`GouraudError` if a mesh of ``scene`` cannot be Gouraud-shaded."""
    problems = mesh_problems(scene)
    if problems:
        raise GouraudError("gouraud: " + "; ".join(problems))


def non_meshes(scene) -> list[str]:
    """Names of the shapes of ``scene`` that are not triangle meshes (per-pixel fallback)."""
    return [shape_name(s) for s in scene.shapes() if not s.is_mesh()]


def barycentrics(p, p0, p1, p2):
    """Barycentric coordinates (b0, b1, b2) of ``p`` in triangle (p0, p1, p2).

    Ericson 2005, Real-Time Collision Detection, sec. 3.4 [Ericson2005] (Cramer's rule on
    the normal equations; valid for points in the triangle's plane).
    """
    import drjit as dr

    e0, e1, e2 = p1 - p0, p2 - p0, p - p0
    d00, d01, d11 = dr.dot(e0, e0), dr.dot(e0, e1), dr.dot(e1, e1)
    d20, d21 = dr.dot(e2, e0), dr.dot(e2, e1)
    inv = dr.rcp(d00 * d11 - d01 * d01)
    b1 = (d11 * d20 - d01 * d21) * inv
    b2 = (d00 * d21 - d01 * d20) * inv
    return 1.0 - b1 - b2, b1, b2


def _centroid(shape, p, face):
    """(centroid, unit geometric normal, mean texcoord or None) of the triangle with corners ``p``.

    The normal is (p1 - p0) x (p2 - p0), normalized: Mitsuba's face normal
    (the winding order's right-hand rule), the one ``face_normals=true`` uses.
    """
    import drjit as dr

    c = (p[0] + p[1] + p[2]) / 3.0
    nf = dr.normalize(dr.cross(p[1] - p[0], p[2] - p[0]))
    uv = None
    if face is not None:
        uv = (shape.vertex_texcoord(face[0]) + shape.vertex_texcoord(face[1]) + shape.vertex_texcoord(face[2])) / 3.0
    return c, nf, uv


def make_plugin():
    import drjit as dr
    import mitsuba as mi

    jit = dr.is_jit_v(mi.Float)
    # In scalar variants masks are Python bools, where ~True is -2.
    _not = (lambda m: ~m) if jit else (lambda m: not m)

    class Gouraud(mi.SamplingIntegrator):
        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.m_hide_emitters = SPEC.boolean(props, "hide_emitters")
            self.m_shadows = SPEC.boolean(props, "shadows")
            self.m_cache = SPEC.boolean(props, "cache")
            self.m_interpolation = SPEC.choice(props, "interpolation", message=lambda v: (f"interpolation = {str(v)!r}: must be 'linear' "
                                                           "(Gouraud shading) or 'constant' (one value per face)"),
                                        fold_case=False)
            self.m_constant = self.m_interpolation == "constant"
            self.m_buffers = None
            if not self.m_shadows:
                self.nonphysical = "gouraud: shadows=false (lights never occluded)"
            self.m_eye = None
            self.m_warned = set()

        # -- set-up per render: the eye and the scene checks, in plain Python ------------
        def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
            # The base render() dispatches back to this override once (nanobind's
            # trampoline); the inner call only renders.
            if getattr(self, "_rendering", False):
                return mi.SamplingIntegrator.render(self, scene, sensor, seed, spp, develop, evaluate)
            self.m_rendering = True
            try:
                return self._render(scene, sensor, seed, spp, develop, evaluate)
            finally:
                self.m_rendering = False

        def _render(self, scene, sensor, seed, spp, develop, evaluate):
            self._prepare(scene, sensor)
            self.m_buffers = None
            if self.m_cache and jit and not mi.is_spectral:
                if isinstance(sensor, int):
                    sensor_obj = scene.sensors()[sensor]
                else:
                    sensor_obj = sensor
                n = spp if spp > 0 else sensor_obj.sampler().sample_count()
                self.m_buffers = self._vertex_buffers(scene, n, seed)
            try:
                return mi.SamplingIntegrator.render(self, scene, sensor, seed, spp, develop, evaluate)
            finally:
                self.m_buffers = None

        def _vertex_buffers(self, scene, spp, seed):
            """Per mesh: the direct light at each vertex, averaged over ``spp`` light samples."""
            buffers = {}
            emitters = scene.emitters()
            for shape in scene.shapes():
                if not shape.is_mesh():
                    continue
                if self.m_eye is None:  # no eye point (orthographic): -ray.d is per pixel
                    return None
                nv = shape.face_count() if self.m_constant else shape.vertex_count()
                idx = dr.arange(mi.UInt32, nv * spp) // spp  # spp lanes per vertex (per face if constant)
                it = dr.zeros(mi.SurfaceInteraction3f, nv * spp)
                if self.m_constant:
                    face = shape.face_indices(idx)
                    p, nk, uv = _centroid(shape, [shape.vertex_position(face[k]) for k in range(3)],
                                          face if shape.has_vertex_texcoords() else None)
                else:
                    p = shape.vertex_position(idx)
                    nk = dr.normalize(shape.vertex_normal(idx))
                    uv = shape.vertex_texcoord(idx) if shape.has_vertex_texcoords() else None
                to_eye = dr.normalize(mi.Point3f(*self.m_eye) - p)
                it.p, it.n, it.sh_frame, it.t = p, nk, mi.Frame3f(nk), mi.Float(1.0)
                it.wi = it.to_local(to_eye)
                if uv is not None:
                    it.uv = uv
                sampler = mi.load_dict({"type": "independent"})
                sampler.seed(seed ^ 0x5EED, nv * spp)
                samples = [sampler.next_2d() for _ in emitters]
                value = self._direct(scene, sampler, it, shape.bsdf(), samples, mi.Bool(True))
                value = dr.block_sum(value, spp) / spp if spp > 1 else value
                dr.eval(value)
                buffers[shape.ptr] = value
            return buffers

        def _prepare(self, scene, sensor=0):
            if not self.m_constant:  # one value per face needs no vertex normals
                check_scene(scene)
            for shape in scene.shapes():
                bsdf = shape.bsdf()
                flags = bsdf.flags() if bsdf is not None else 0
                name = shape_name(shape)
                if (mi.has_flag(flags, mi.BSDFFlags.Delta) and not mi.has_flag(flags, mi.BSDFFlags.Smooth)
                        and ("delta", name) not in self.m_warned):
                    self.m_warned.add(("delta", name))
                    warnings.warn(f"gouraud: {name} has a purely specular (delta) BSDF: no light sample "
                                  "reaches it, so it is black except for emission seen directly", stacklevel=3)
            others = non_meshes(scene)
            key = tuple(others)
            if others and key not in self.m_warned:
                self.m_warned.add(key)
                what = "is not a triangle mesh" if len(others) == 1 else "are not triangle meshes"
                warnings.warn(f"gouraud: {', '.join(others)} {what}: per-pixel direct lighting there "
                              "(no vertices to interpolate)", stacklevel=3)
            if isinstance(sensor, int):
                sensors = scene.sensors()
                sensor = sensors[sensor] if sensor < len(sensors) else None
            self.m_eye = None
            if sensor is not None and sensor.class_name() in ("PerspectiveCamera", "ThinLensCamera"):
                t = sensor.world_transform().translation()
                self.m_eye = [float(t[0][0] if jit else t[0]), float(t[1][0] if jit else t[1]),
                             float(t[2][0] if jit else t[2])]

        def _direct(self, scene, sampler, it, bsdf, samples, active):
            """Direct light at interaction ``it``: every emitter, one sample each."""
            ctx = mi.BSDFContext()
            result = mi.Spectrum(0.0)
            for emitter, sample in zip(scene.emitters(), samples):
                ds, weight = emitter.sample_direction(it, sample, active)
                ok = active & (ds.pdf != 0.0)
                if self.m_shadows:
                    ok &= _not(scene.ray_test(it.spawn_ray_to(ds.p), ok))
                f = bsdf.eval(ctx, it, it.to_local(ds.d), ok)
                result += dr.select(ok, f * weight, 0.0)
            return result

        def sample(self, scene, sampler, ray, medium=None, active=True):
            if not getattr(self, "_rendering", False):  # sample() called directly, not via render()
                self._prepare(scene)
            ray = mi.Ray3f(ray)
            si = scene.ray_intersect(ray, active)
            valid = si.is_valid()

            # Emission seen directly (and the environment on a miss), per pixel.
            result = mi.Spectrum(0.0)
            if not self.m_hide_emitters:
                emitter = si.emitter(scene, active)
                if jit or emitter is not None:  # scalar variants: None where nothing emits
                    result += emitter.eval(si, active)
            hit = active & valid
            if not jit and not hit:
                return result, valid, []

            # The hit triangle's vertices, per mesh (a masked gather from each).
            zero3 = mi.Vector3f(0.0)
            p = [mi.Point3f(si.p), mi.Point3f(si.p), mi.Point3f(si.p)]
            n = [mi.Vector3f(si.sh_frame.n), mi.Vector3f(zero3), mi.Vector3f(zero3)]
            uv = [mi.Point2f(si.uv), mi.Point2f(si.uv), mi.Point2f(si.uv)]
            on_mesh = mi.Bool(False)
            for shape in scene.shapes():
                if not shape.is_mesh():
                    continue
                mine = hit & (si.shape == mi.ShapePtr(shape)) if jit else hit & (si.shape == shape)
                face = shape.face_indices(si.prim_index, mine)
                for k in range(3):
                    p[k] = dr.select(mine, shape.vertex_position(face[k], mine), p[k])
                    if shape.has_vertex_normals():  # none stored: constant mode uses the face normal
                        n[k] = dr.select(mine, shape.vertex_normal(face[k], mine), n[k])
                    if shape.has_vertex_texcoords():
                        uv[k] = dr.select(mine, shape.vertex_texcoord(face[k], mine), uv[k])
                on_mesh |= mine

            b = barycentrics(si.p, p[0], p[1], p[2])
            b = [dr.select(on_mesh, b[0], 1.0), dr.select(on_mesh, b[1], 0.0), dr.select(on_mesh, b[2], 0.0)]
            if self.m_buffers is not None:  # cached vertex values: gather and interpolate
                lit = mi.Spectrum(0.0)
                for shape in scene.shapes():
                    if not shape.is_mesh():
                        continue
                    mine = hit & (si.shape == mi.ShapePtr(shape))
                    face = shape.face_indices(si.prim_index, mine)
                    buf = self.m_buffers[shape.ptr]
                    if self.m_constant:
                        lit += dr.select(mine, dr.gather(mi.Spectrum, buf, si.prim_index, mine), 0.0)
                        continue
                    for k in range(3):
                        lit += dr.select(mine, b[k] * dr.gather(mi.Spectrum, buf, face[k], mine), 0.0)
                off_mesh = hit & ~on_mesh
                if any(not s.is_mesh() for s in scene.shapes()):
                    samples = [sampler.next_2d(off_mesh) for _ in scene.emitters()]
                    lit += self._direct(scene, sampler, si, si.bsdf(ray), samples, off_mesh)
                result += dr.select(hit, lit, 0.0)
                return result, valid, []
            bsdf = si.bsdf(ray)
            # One sample per emitter, shared by the three vertices.
            samples = [sampler.next_2d(hit) for _ in scene.emitters()]
            eye = mi.Point3f(*self.m_eye) if self.m_eye is not None else None
            lit = mi.Spectrum(0.0)
            points = 3
            if self.m_constant:  # one point per face: the centroid, face normal, weight 1
                c, nf, _ = _centroid(None, p, None)
                cuv = (uv[0] + uv[1] + uv[2]) / 3.0
                p = [dr.select(on_mesh, c, si.p)] + p[1:]
                n[0] = dr.select(on_mesh, nf, si.sh_frame.n)
                uv[0] = dr.select(on_mesh, cuv, si.uv)
                b = [mi.Float(1.0), mi.Float(0.0), mi.Float(0.0)]
                points = 1
            for k in range(points):
                it = mi.SurfaceInteraction3f(si)
                act = hit if k == 0 else hit & on_mesh
                nk = dr.normalize(n[k])
                to_eye = dr.normalize(eye - p[k]) if eye is not None else -ray.d
                it.p = p[k]
                it.n = dr.select(on_mesh, nk, si.n)
                it.sh_frame = mi.Frame3f(dr.select(on_mesh, nk, si.sh_frame.n))
                if not jit:  # Frame3f(n) may pick other tangents than the hit's own frame
                    it.sh_frame = it.sh_frame if on_mesh else si.sh_frame
                else:
                    it.sh_frame.s = dr.select(on_mesh, it.sh_frame.s, si.sh_frame.s)
                    it.sh_frame.t = dr.select(on_mesh, it.sh_frame.t, si.sh_frame.t)
                it.uv = uv[k]
                it.wi = dr.select(on_mesh, it.to_local(to_eye), si.wi)
                lit += b[k] * self._direct(scene, sampler, it, bsdf, samples, act)
            result += dr.select(hit, lit, 0.0)
            return result, valid, []

        def aov_names(self):
            return []

        def to_string(self):
            return (f"Gouraud[\n  hide_emitters = {self.m_hide_emitters},\n  shadows = {self.m_shadows},\n"
                    f"  cache = {self.m_cache},\n  interpolation = {self.m_interpolation}\n]")

    return Gouraud
