"""Direct irradiance from uniform area lights: solid-angle sampling and the
analytic control variate, the emitter-sampling branch of
:func:`steradian.estimators.irradiance_at` for such lights.

Public API
----------
- :data:`LIGHT_SAMPLING`: the estimators, ``"control_variate"`` (the
  default), ``"solid_angle"`` and ``"area"`` (Mitsuba's own emitter sampling
  with cosine MIS, what :mod:`steradian.estimators` does for every other light).
- :class:`LightGeometry`, :func:`light_geometry` ``(emitter)``: the shape of
  an area light whose radiance is uniform (rectangle, triangle mesh, sphere,
  disk), or why it is not handled here (``kind == ""``, ``reason``).
- :func:`solid_angle_lights` ``(emitters, light_sampling, scene=None)``: per
  emitter, its geometry or None (the light keeps the general estimator; all
  do in a scene with participating media, :func:`has_media`).
- :func:`direct_irradiance` ``(scene, si, sampler, active, emitter, light,
  light_sampling, samples)``: the estimate (W m^-2) from one such light.
- :func:`method_label` ``(emitters, light_sampling)``: what a measurement's
  ``method`` field says.
- Samplers (Dr.Jit, per lane): :func:`sample_spherical_rectangle`,
  :func:`sample_spherical_triangle`, :func:`sample_sphere_cone`,
  :func:`sample_disk_area`; :func:`projected_solid_angle` (the control variate).
- :func:`unseen_occluder_bound` ``(scene, positions, normals, rays, light_sampling)``: per point, the
  relative error a control-variate estimate may carry when none of its ``rays`` shadow rays per
  light was blocked (the passes then agree exactly, yet an occluder they all missed is not ruled
  out): what the measurements state as the standard error of such a point instead of 0.

Model
-----
``E = integral over the light's solid angle of L max(0, n.w) V(w) dw`` (W m^-2;
``L`` in W m^-2 sr^-1, ``V`` the visibility), for a Lambertian emitter of
uniform radiance (Mitsuba's ``area`` emitter with a texture that does not vary
over the surface).

- Solid-angle sampling: ``w`` uniform in the light's solid angle ``Omega``,
  ``E ~ L cos V Omega``. Rectangles: the area-preserving map of Urena, Fajardo
  and King, "An Area-Preserving Parametrization for Spherical Rectangles", EGSR
  2013 (sec. 3-4). Triangles: Arvo, "Stratified Sampling of Spherical
  Triangles", SIGGRAPH 1995 (a mesh picks a triangle by its solid angle first).
  Spheres: the cone of directions to the sphere, uniformly (Pharr, Jakob and
  Humphreys, *Physically Based Rendering*, 4th ed., sec. 6.2.3). Disks: by
  area (no exact solid-angle map is used for them), pdf ``d^2 / (A |cos_l|)``.
  Triangles and rectangles below :data:`_MIN_SPHERICAL_SR` also use area
  sampling: float32 spherical excess loses its relative precision there.
- Control variate: ``E = L Omega_perp - L integral of cos (1 - V) dw``, where
  ``Omega_perp`` is the projected solid angle of the unoccluded light clipped to
  the receiver's hemisphere, in closed form (Lambert's contour integral,
  :mod:`steradian.lambert`, for polygons; ``pi (R/d)^2 cos`` for a sphere
  wholly above the horizon; the contour integral around a disk's rim by the
  trapezoid rule, exponentially convergent for a periodic analytic integrand,
  Trefethen and Weideman, SIAM Review 56(3), 2014). The occluded part is
  estimated by the solid-angle sampling above, so a receiver whose shadow
  rays are never blocked gets ``L Omega_perp`` with no spread over passes
  (its stated error is then :func:`unseen_occluder_bound`'s, not 0: an
  occluder every ray missed is not ruled out), and the estimate stays
  unbiased with any occluder. Where no closed form applies (a sphere crossing
  the horizon, a disk crossing it or a receiver near its rim) that lane uses
  the plain solid-angle estimate instead: still unbiased.

Mitsuba and Dr.Jit are imported inside the functions (the LLVM check of
:mod:`steradian.backend` runs first).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import lambert

__all__ = ["LIGHT_SAMPLING", "LightGeometry", "direct_irradiance", "has_media", "light_geometry", "method_label",
           "projected_solid_angle", "sample_disk_area", "sample_sphere_cone", "sample_spherical_rectangle",
           "sample_spherical_triangle", "solid_angle_lights", "nothing_can_block", "unseen_floor",
           "unseen_occluder_bound", "unseen_share"]

#: The irradiance estimators for uniform area lights, the default first.
LIGHT_SAMPLING = ("control_variate", "solid_angle", "area")

#: Below this solid angle (sr) triangles and rectangles are sampled by area: float32 spherical
#: excess (a sum of angles minus pi or 2 pi) has an absolute error near 1e-6 sr.
_MIN_SPHERICAL_SR = 1e-2
#: Most triangles of a mesh light sampled by solid angle (every lane evaluates each triangle's solid angle).
_MAX_TRIANGLES = 32
#: Nodes of the trapezoid rule around a disk's rim; its error falls like exp(-nodes * delta / R),
#: delta the receiver's distance from the rim, hence the closed form is used only for delta >= R / 4
#: (exp(-16) ~ 1e-7, the float32 floor).
_DISK_NODES = 64
_DISK_MIN_RIM_DISTANCE = 0.25
#: Relative tolerance on orthogonality / equal lengths for a transform to be a rectangle, circle or sphere.
_SHAPE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class LightGeometry:
    """A uniform area light in world space (metres): ``kind`` is "rectangle" (``corner``, edge vectors
    ``ex``, ``ey``), "triangles" (``triangles`` (T, 3, 3)), "sphere" (``center``, ``radius``) or "disk"
    (``center``, ``ex``, ``ey`` orthogonal radii); ``normal`` the emitting side of a planar light; ``kind``
    is "" with the ``reason`` when the light keeps the general estimator."""

    kind: str
    reason: str = ""
    corner: np.ndarray | None = None
    ex: np.ndarray | None = None
    ey: np.ndarray | None = None
    normal: np.ndarray | None = None
    center: np.ndarray | None = None
    radius: float = 0.0
    triangles: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


#: Geometry per shape. No Mitsuba object is kept: an emitter kept alive past its scene would stay in
#: Dr.Jit's registry of emitter instances with a dangling shape, which the next vcall traces.
_CACHE: dict = {}
_CACHE_SIZE = 256


def _vec(x) -> np.ndarray:
    return np.array([float(np.ravel(np.array(c))[0]) for c in (x[0], x[1], x[2])])


def _uniform_reason(emitter) -> str:
    """Why ``emitter`` is no uniform Lambertian area light ("" when it is one)."""
    import mitsuba as mi

    if mi.is_polarized:
        return "polarized variant"
    if emitter.class_name() != "AreaLight" or emitter.get_shape() is None:
        return f"{emitter.class_name()} is no area emitter"
    params = mi.traverse(emitter)
    for key in params.keys():
        if key == "sampling_weight":
            continue
        node = params.properties[key][2]
        varying = getattr(node, "is_spatially_varying", None)
        if varying is None or varying():
            return f"radiance varies over the surface ({node.class_name()})"
    return ""


def _to_world(shape) -> np.ndarray:
    import mitsuba as mi

    return np.array(mi.traverse(shape)["to_world"].matrix, dtype=np.float64).reshape(4, 4)


def _shape_geometry(shape, ps) -> LightGeometry:
    import mitsuba as mi

    kind = shape.shape_type()
    normal = _vec(ps.n)
    if kind in (int(mi.ShapeType.Rectangle), int(mi.ShapeType.Disk), int(mi.ShapeType.Sphere)):
        m = _to_world(shape)
        c, ax, ay, az = m[:3, 3], m[:3, 0], m[:3, 1], m[:3, 2]
        la, lb = np.linalg.norm(ax), np.linalg.norm(ay)
        orthogonal = abs(ax @ ay) <= _SHAPE_TOLERANCE * la * lb
        if kind == int(mi.ShapeType.Rectangle):
            if orthogonal:
                return LightGeometry("rectangle", corner=c - ax - ay, ex=2 * ax, ey=2 * ay, normal=normal)
            tris = np.array([[c - ax - ay, c + ax - ay, c + ax + ay], [c - ax - ay, c + ax + ay, c - ax + ay]])
            return _triangles_geometry(tris, normal)
        if kind == int(mi.ShapeType.Disk):
            if not (orthogonal and abs(la - lb) <= _SHAPE_TOLERANCE * la):
                return LightGeometry("", reason="disk transformed into an ellipse")
            return LightGeometry("disk", center=c, ex=ax, ey=ay, radius=float(la), normal=normal)
        lz = np.linalg.norm(az)
        if not (orthogonal and max(abs(la - lb), abs(la - lz)) <= _SHAPE_TOLERANCE * la):
            return LightGeometry("", reason="sphere transformed into an ellipsoid")
        if normal @ (_vec(ps.p) - c) < 0:
            return LightGeometry("", reason="sphere emitting inwards (flipped normals)")
        return LightGeometry("sphere", center=c, radius=float(la))
    if shape.is_mesh():
        f = np.array(shape.faces_buffer(), dtype=np.int64).reshape(-1, 3)
        if f.shape[0] > _MAX_TRIANGLES:
            return LightGeometry("", reason=f"mesh of {f.shape[0]} > {_MAX_TRIANGLES} triangles")
        v = np.array(shape.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        tris = v[f]
        geo = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        geo /= np.linalg.norm(geo, axis=1, keepdims=True)
        if shape.has_flipped_normals():
            geo = -geo
        if shape.has_vertex_normals():
            vn = np.array(shape.vertex_normals_buffer(), dtype=np.float64).reshape(-1, 3)[f]
            if np.any(np.einsum("tki,ti->tk", vn, geo) < 1 - _SHAPE_TOLERANCE):
                return LightGeometry("", reason="mesh with smooth vertex normals")
        return _triangles_geometry(tris, None, geo)
    return LightGeometry("", reason=f"shape type {kind} has no solid-angle sampler")


def _triangles_geometry(tris, normal, normals=None) -> LightGeometry:
    if normals is None:
        normals = np.broadcast_to(normal, (tris.shape[0], 3)).copy()
    return LightGeometry("triangles", triangles=np.asarray(tris, float), extra={"normals": normals})


def light_geometry(emitter) -> LightGeometry:
    """The geometry of ``emitter`` as a uniform area light, cached per shape (its type, bounding box,
    area and emitting normal are part of the key, so a moved or another light is looked at again)."""
    import mitsuba as mi

    reason = _uniform_reason(emitter)
    if reason:
        return LightGeometry("", reason=reason)
    shape = emitter.get_shape()
    bbox = shape.bbox()
    ps = shape.sample_position(0.0, mi.Point2f(0.5, 0.5))
    key = (id(shape), shape.shape_type(), tuple(_vec(bbox.min)), tuple(_vec(bbox.max)),
           float(np.ravel(np.array(shape.surface_area()))[0]), tuple(_vec(ps.n)), tuple(_vec(ps.p)))
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.clear()
        _CACHE[key] = _shape_geometry(shape, ps)
    return _CACHE[key]


def has_media(scene) -> bool:
    """Whether any shape, sensor or emitter of ``scene`` has a participating medium attached."""
    if scene is None:
        return False
    shapes = any(sh.interior_medium() is not None or sh.exterior_medium() is not None for sh in scene.shapes())
    return shapes or any(x.get_medium() is not None for x in list(scene.sensors()) + list(scene.emitters()))


def solid_angle_lights(emitters, light_sampling: str, scene=None) -> list:
    """Per emitter, its :class:`LightGeometry` when ``light_sampling`` handles it here, else None.
    None throughout when ``scene`` has participating media: the shadow rays here test visibility only,
    without the media's transmittance."""
    if light_sampling not in LIGHT_SAMPLING:
        raise ValueError(f"light_sampling {light_sampling!r}: must be one of {', '.join(LIGHT_SAMPLING)}")
    if light_sampling == "area" or has_media(scene):
        return [None] * len(emitters)
    out = []
    for em in emitters:
        geo = light_geometry(em) if _is_area(em) else None
        out.append(geo if geo is not None and geo.kind else None)
    return out


def _is_area(emitter) -> bool:
    import mitsuba as mi

    return mi.has_flag(emitter.flags(), mi.EmitterFlags.Surface)


def method_label(emitters, light_sampling: str, scene=None) -> str:
    """What the irradiance estimator does with ``emitters`` (a measurement's ``method``)."""
    lights = solid_angle_lights(emitters, light_sampling, scene)
    parts = []
    done = [g for g in lights if g is not None]
    if done:
        kinds = ", ".join(sorted({g.kind for g in done}))
        what = ("control variate: Lambert's closed-form unoccluded irradiance minus the occluded part "
                "estimated by solid-angle sampling with shadow rays" if light_sampling == "control_variate"
                else "solid-angle sampling with shadow rays")
        parts.append(f"{what} ({len(done)} uniform area light(s): {kinds}; disks sampled by area)"
                     if "disk" in kinds else f"{what} ({len(done)} uniform area light(s): {kinds})")
    rest = [(em, g) for em, g in zip(emitters, lights) if g is None and _is_area(em)]
    if rest:
        media = has_media(scene) and light_sampling != "area"
        why = "participating media" if media else "; ".join(
            sorted({light_geometry(em).reason or "area sampling requested" for em, _ in rest}))
        parts.append(f"area sampling with cosine MIS for {len(rest)} area light(s) ({why})")
    return "; ".join(parts)


# --- samplers (Dr.Jit, one lane per receiver) ------------------------------------------------


def _angle_between(a, b):
    """Angle between unit vectors from the chord |a -/+ b| = 2 sin(angle/2) (or of its supplement), which
    keeps float32 precision near 0 and pi where acos(a . b) loses it."""
    import drjit as dr

    return dr.select(dr.dot(a, b) < 0, math.pi - 2 * dr.safe_asin(0.5 * dr.norm(a + b)),
                     2 * dr.safe_asin(0.5 * dr.norm(b - a)))


def _const(mi, v):
    return mi.Vector3f(float(v[0]), float(v[1]), float(v[2]))


def sample_spherical_rectangle(p, corner, ex, ey, u):
    """A point on the rectangle ``corner + s ex + t ey`` (s, t in [0, 1], ``ex`` orthogonal to ``ey``;
    NumPy constants) uniform in the solid angle it subtends at ``p``; returns ``(point, solid_angle)``.

    Urena, Fajardo and King 2013, sec. 3 (solid angle from the four internal angles) and sec. 4 (the
    two-step inversion: an x coordinate from the area of a sub-rectangle, then y along the chord).
    """
    import drjit as dr
    import mitsuba as mi

    exl, eyl = float(np.linalg.norm(ex)), float(np.linalg.norm(ey))
    xh, yh = np.asarray(ex, float) / exl, np.asarray(ey, float) / eyl
    X, Y, Z = _const(mi, xh), _const(mi, yh), _const(mi, np.cross(xh, yh))
    d = _const(mi, corner) - p
    x0, y0, z_world = dr.dot(d, X), dr.dot(d, Y), dr.dot(d, Z)
    z0 = -dr.abs(z_world)  # local z points away from the rectangle
    x1, y1 = x0 + exl, y0 + eyl
    v00, v01, v10, v11 = (mi.Vector3f(a, b, z0) for a, b in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)))
    n0 = dr.normalize(dr.cross(v00, v10))
    n1 = dr.normalize(dr.cross(v10, v11))
    n2 = dr.normalize(dr.cross(v11, v01))
    n3 = dr.normalize(dr.cross(v01, v00))
    g0, g1, g2, g3 = (_angle_between(-a, b) for a, b in ((n0, n1), (n1, n2), (n2, n3), (n3, n0)))
    solid_angle = g0 + g1 + g2 + g3 - 2 * math.pi
    b0, b1 = n0.z, n2.z
    au = u.x * solid_angle - g2 - g3
    fu = (dr.cos(au) * b0 - b1) / dr.sin(au)
    cu = dr.mulsign(dr.rsqrt(fu * fu + b0 * b0), fu)
    cu = dr.clip(cu, -1 + 1e-7, 1 - 1e-7)
    xu = dr.clip(-(cu * z0) / dr.safe_sqrt(1 - cu * cu), x0, x1)
    dd = dr.sqrt(xu * xu + z0 * z0)
    h0 = y0 / dr.sqrt(dd * dd + y0 * y0)
    h1 = y1 / dr.sqrt(dd * dd + y1 * y1)
    hv = h0 + u.y * (h1 - h0)
    yv = dr.select(hv * hv < 1 - 1e-6, hv * dd / dr.safe_sqrt(1 - hv * hv), y1)
    point = p + X * xu + Y * yv + Z * z_world
    return mi.Point3f(point), solid_angle


def sample_spherical_triangle(p, v0, v1, v2, u):
    """A direction from ``p`` uniform in the solid angle of triangle (v0, v1, v2) (Dr.Jit vectors);
    returns ``(direction, solid_angle)``, the solid angle from the triangle's internal angles.

    Arvo 1995, sec. 2-3: the first sample fixes the area A' of a sub-triangle (a, b, c'), c' on the arc
    from a to c, by solving for cos of its angle at b; the second picks the point on the arc from b to c'
    with cos theta linear in the sample.
    """
    import drjit as dr

    a, b, c = dr.normalize(v0 - p), dr.normalize(v1 - p), dr.normalize(v2 - p)
    n_ab, n_bc, n_ca = dr.normalize(dr.cross(a, b)), dr.normalize(dr.cross(b, c)), dr.normalize(dr.cross(c, a))
    alpha, beta, gamma = _angle_between(n_ab, -n_ca), _angle_between(n_bc, -n_ab), _angle_between(n_ca, -n_bc)
    area_pi = alpha + beta + gamma
    ap_pi = math.pi + u.x * (area_pi - math.pi)
    cos_a, sin_a = dr.cos(alpha), dr.sin(alpha)
    sin_phi = -dr.sin(ap_pi) * cos_a + dr.cos(ap_pi) * sin_a
    cos_phi = -dr.cos(ap_pi) * cos_a - dr.sin(ap_pi) * sin_a
    k1 = cos_phi - cos_a
    k2 = sin_phi + sin_a * dr.dot(a, b)
    denom = (k2 * sin_phi + k1 * cos_phi) * sin_a
    cos_bp = dr.clip(((k2 * cos_phi - k1 * sin_phi) * cos_a - k2) / dr.select(denom == 0, 1e-30, denom), -1, 1)
    sin_bp = dr.safe_sqrt(1 - cos_bp * cos_bp)
    cp = cos_bp * a + sin_bp * dr.normalize(c - dr.dot(c, a) * a)
    cos_t = 1 - u.y * (1 - dr.dot(cp, b))
    sin_t = dr.safe_sqrt(1 - cos_t * cos_t)
    w = cos_t * b + sin_t * dr.normalize(cp - dr.dot(cp, b) * b)
    return w, area_pi - math.pi


def sample_sphere_cone(p, center, radius, u):
    """A point on the near side of the sphere, its direction from ``p`` uniform in the cone of the
    sphere (Pharr et al., 4th ed., sec. 6.2.3); returns ``(point, solid_angle, outside)``."""
    import drjit as dr
    import mitsuba as mi

    dc = _const(mi, center) - p
    d2 = dr.squared_norm(dc)
    r2 = float(radius) ** 2
    outside = d2 > r2
    sin2 = dr.minimum(r2 / d2, 1.0)
    one_minus = sin2 / (1 + dr.safe_sqrt(1 - sin2))  # 1 - cos(theta_max) without cancellation
    t = u.x * one_minus
    cos_t = 1 - t
    sin_t = dr.safe_sqrt(t * (2 - t))
    phi = 2 * math.pi * u.y
    w = mi.Frame3f(dr.normalize(dc)).to_world(mi.Vector3f(sin_t * dr.cos(phi), sin_t * dr.sin(phi), cos_t))
    along = dr.dot(w, dc)
    off = dr.squared_norm(dc - along * w)
    dist = along - dr.safe_sqrt(r2 - off)
    return mi.Point3f(p + w * dist), 2 * math.pi * one_minus, outside


def sample_disk_area(geometry: LightGeometry, u):
    """A point uniform by area on the disk (Shirley and Chiu's concentric map, ``mi.warp``)."""
    import mitsuba as mi

    q = mi.warp.square_to_uniform_disk_concentric(u)
    return mi.Point3f(_const(mi, geometry.center) + _const(mi, geometry.ex) * q.x + _const(mi, geometry.ey) * q.y)


def _area_pdf_to_solid_angle(p, point, normal, area):
    import drjit as dr

    d = point - p
    dist2 = dr.squared_norm(d)
    cos_l = dr.abs(dr.dot(d, normal)) * dr.rsqrt(dist2)
    return dist2 / dr.maximum(area * cos_l, 1e-30)


def _sample_light(geometry: LightGeometry, p, u):
    """``(point, pdf (sr^-1), emitting normal at the point, valid)`` for one sample of the light."""
    import drjit as dr
    import mitsuba as mi

    kind = geometry.kind
    if kind == "rectangle":
        normal = _const(mi, geometry.normal)
        area = float(np.linalg.norm(np.cross(geometry.ex, geometry.ey)))
        point_s, omega = sample_spherical_rectangle(p, geometry.corner, geometry.ex, geometry.ey, u)
        point_a = mi.Point3f(_const(mi, geometry.corner) + _const(mi, geometry.ex) * u.x
                             + _const(mi, geometry.ey) * u.y)
        spherical = omega >= _MIN_SPHERICAL_SR
        point = dr.select(spherical, point_s, point_a)
        pdf = dr.select(spherical, 1 / omega, _area_pdf_to_solid_angle(p, point_a, normal, area))
        return point, pdf, normal, mi.Bool(True) if dr.is_jit_v(mi.Float) else True
    if kind == "disk":
        normal = _const(mi, geometry.normal)
        point = sample_disk_area(geometry, u)
        return point, _area_pdf_to_solid_angle(p, point, normal, math.pi * geometry.radius ** 2), normal, \
            mi.Bool(True) if dr.is_jit_v(mi.Float) else True
    if kind == "sphere":
        point, omega, outside = sample_sphere_cone(p, geometry.center, geometry.radius, u)
        normal = dr.normalize(point - _const(mi, geometry.center))
        return point, 1 / omega, normal, outside
    return _sample_triangles(geometry, p, u)


def _sample_triangles(geometry: LightGeometry, p, u):
    """Pick a front-facing triangle by its solid angle, then sample it (Arvo 1995, or by area when small)."""
    import drjit as dr
    import mitsuba as mi

    ops = lambert.drjit_ops()
    tris, normals = geometry.triangles, geometry.extra["normals"]
    verts = [[_const(mi, v) for v in t] for t in tris]
    nrm = [_const(mi, n) for n in normals]
    omegas = []
    for (v0, v1, v2), n in zip(verts, nrm):
        front = dr.dot(p - v0, n) > 0
        omegas.append(dr.select(front, dr.abs(lambert.signed_solid_angle_triangle(ops, v0 - p, v1 - p, v2 - p)), 0.0))
    total = omegas[0]
    for om in omegas[1:]:
        total = total + om
    target = u.x * total
    # The chosen triangle: the first whose cumulative solid angle exceeds the target.
    cum = 0.0 * total
    v0, v1, v2, n, om, below = verts[0][0], verts[0][1], verts[0][2], nrm[0], omegas[0], 0.0 * total
    found = target < 0  # all False
    for (a, b, c), nn, o in zip(verts, nrm, omegas):
        take = ops.lnot(found) & (target < cum + o) & (o > 0)
        v0, v1, v2, n = dr.select(take, a, v0), dr.select(take, b, v1), dr.select(take, c, v2), dr.select(take, nn, n)
        om, below = dr.select(take, o, om), dr.select(take, cum, below)
        found |= take
        cum = cum + o
    ux = dr.clip((target - below) / dr.select(om > 0, om, 1.0), 0.0, 1.0 - 1e-7)
    w, _ = sample_spherical_triangle(p, v0, v1, v2, mi.Point2f(ux, u.y))
    t = dr.dot(v0 - p, n) / dr.dot(w, n)
    point_s = mi.Point3f(p + w * t)
    # Area sampling of the same triangle: (1 - sqrt(u0), sqrt(u0) (1 - u1), sqrt(u0) u1) is uniform
    # (Osada, Funkhouser, Chazelle, Dobkin, "Shape distributions", ACM TOG 21(4), 2002, eq. 1).
    su = dr.sqrt(ux)
    point_a = mi.Point3f(v0 * (1 - su) + v1 * (su * (1 - u.y)) + v2 * (su * u.y))
    area = 0.5 * dr.norm(dr.cross(v1 - v0, v2 - v0))
    spherical = om >= _MIN_SPHERICAL_SR
    point = dr.select(spherical, point_s, point_a)
    pick = om / dr.select(total > 0, total, 1.0)
    pdf = dr.select(spherical, 1 / dr.select(total > 0, total, 1.0),
                    pick * _area_pdf_to_solid_angle(p, point_a, n, area))
    return point, pdf, n, found & (total > 0)


# --- the control variate ---------------------------------------------------------------------


def projected_solid_angle(geometry: LightGeometry, p, n):
    """``(Omega_perp, known)``: the light's unoccluded projected solid angle at (p, n) clipped to the
    receiver's hemisphere (sr), and the lanes where the closed form applies (module docstring)."""
    import drjit as dr
    import mitsuba as mi

    ops = lambert.drjit_ops()
    yes = mi.Bool(True) if dr.is_jit_v(mi.Float) else True
    kind = geometry.kind
    if kind == "rectangle":
        c, ex, ey = geometry.corner, geometry.ex, geometry.ey
        corners = [_const(mi, v) for v in (c, c + ex, c + ex + ey, c + ey)]
        front = dr.dot(p - corners[0], _const(mi, geometry.normal)) > 0
        return dr.select(front, lambert.projected_solid_angle_polygon(ops, corners, p, n), 0.0), yes
    if kind == "triangles":
        total = 0.0
        for t, nt in zip(geometry.triangles, geometry.extra["normals"]):
            vs = [_const(mi, v) for v in t]
            front = dr.dot(p - vs[0], _const(mi, nt)) > 0
            total = total + dr.select(front, lambert.projected_solid_angle_polygon(ops, vs, p, n), 0.0)
        return total, yes
    if kind == "sphere":
        dc = _const(mi, geometry.center) - p
        d2 = dr.squared_norm(dc)
        d = dr.sqrt(d2)
        cos_c = dr.dot(dc, n) / d
        s = geometry.radius / d
        # Howell's catalogue, planar element to a sphere: pi (R/d)^2 cos while cos >= R/d; 0 below -R/d.
        value = dr.select(cos_c >= s, math.pi * s * s * cos_c, 0.0)
        known = (cos_c >= s) | (cos_c <= -s) | (d <= geometry.radius)
        return dr.select(d > geometry.radius, value, 0.0), known
    return _disk_projected_solid_angle(geometry, p, n)


def _disk_projected_solid_angle(geometry: LightGeometry, p, n):
    """Omega_perp = (1/2) |contour integral of n . (r x dr) / |r|^2| around the rim (Stokes' form of
    Lambert's integral), by the trapezoid rule; known where the rim lies wholly above the horizon and the
    receiver is at least R / 4 from it, or the receiver sees the disk's back or nothing of it."""
    import drjit as dr
    import mitsuba as mi

    c, ex, ey, R = (_const(mi, geometry.center), _const(mi, geometry.ex), _const(mi, geometry.ey),
                    geometry.radius)
    axis = _const(mi, geometry.normal)
    rc = c - p
    total = 0.0
    for k in range(_DISK_NODES):
        phi = 2 * math.pi * k / _DISK_NODES
        r = rc + ex * math.cos(phi) + ey * math.sin(phi)
        dr_dphi = ey * math.cos(phi) - ex * math.sin(phi)
        total = total + dr.dot(n, dr.cross(r, dr_dphi)) / dr.squared_norm(r)
    value = 0.5 * dr.abs(total) * (2 * math.pi / _DISK_NODES)
    height = dr.dot(-rc, axis)  # receiver above the emitting side
    lowest = dr.dot(rc, n) - R * dr.norm(n - dr.dot(n, axis) * axis)  # lowest rim point above the horizon
    highest = dr.dot(rc, n) + R * dr.norm(n - dr.dot(n, axis) * axis)
    radial = dr.norm(-rc - height * axis)
    rim = dr.sqrt(height * height + (radial - R) ** 2)
    front = height > 0
    known = lambert.drjit_ops().lnot(front) | (highest <= 0) | ((lowest > 0) & (rim >= _DISK_MIN_RIM_DISTANCE * R))
    return dr.select(front & (lowest > 0), value, 0.0), known


def _uniform_radiance(emitter, si, active):
    """The emitter's radiance (uniform, so evaluated once) at the receiver's wavelengths."""
    import mitsuba as mi

    se = mi.SurfaceInteraction3f()
    se.wi = mi.Vector3f(0.0, 0.0, 1.0)
    se.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    se.n = mi.Normal3f(0.0, 0.0, 1.0)
    se.uv = mi.Point2f(0.5, 0.5)
    se.p = si.p
    se.wavelengths = si.wavelengths
    return emitter.eval(se, active)


def direct_irradiance(scene, si, sampler, active, emitter, light: LightGeometry, light_sampling: str,
                      samples: int):
    """Estimate (W m^-2, ``mi.Spectrum``) of the irradiance at ``si`` from one uniform area light with
    ``samples`` solid-angle samples; the control variate with ``light_sampling == "control_variate"``."""
    import drjit as dr

    n = si.n
    cv = light_sampling == "control_variate"
    if cv:
        omega_perp, known = projected_solid_angle(light, si.p, n)
    acc = 0.0
    for _ in range(samples):
        point, pdf, normal, valid = _sample_light(light, si.p, sampler.next_2d(active))
        d = point - si.p
        w = dr.normalize(d)
        cos = dr.dot(w, n)
        ok = active & valid & (pdf > 0) & (cos > 0) & (dr.dot(w, normal) < 0)
        blocked = scene.ray_test(si.spawn_ray_to(point), ok)
        f = dr.select(ok, cos / dr.select(pdf > 0, pdf, 1.0), 0.0)
        seen = dr.select(blocked, 0.0, f)
        # Control variate: subtract what the occluders remove; plain estimate where no closed form applies.
        acc = acc + (dr.select(known, dr.select(blocked, -f, 0.0), seen) if cv else seen)
    total = acc / samples
    if cv:
        total = total + dr.select(known, omega_perp, 0.0)
    return _uniform_radiance(emitter, si, active) * dr.select(active, total, 0.0)


# --- what a run that saw no blocked shadow ray can say ---------------------------------------

#: One-sided confidence of the zero-event bound used as a standard error: 84.13 %, the level of a
#: Gaussian's mean + 1 sigma [Gehrels1986] (for n = 0 events his upper limit is 1.841 events).
UNSEEN_CONFIDENCE = 0.8413447460685429


def unseen_share(rays: int, confidence: float = UNSEEN_CONFIDENCE) -> float:
    """The largest fraction q of a light's sampling measure that an occluder may cover while ``rays``
    independent shadow rays all miss it, at one-sided ``confidence``: ``(1 - q)^rays = 1 - confidence``,
    q = 1 - (1 - confidence)^(1 / rays), about 1.841 / rays (the binomial form of the rule of three of
    Hanley and Lippman-Hand [HanleyLippmanHand1983], at 84.13 % instead of 95 %)."""
    if rays < 1:
        raise ValueError(f"unseen_share: rays {rays}: must be at least 1")
    return -math.expm1(math.log1p(-confidence) / rays)


def nothing_can_block(scene, lights) -> bool:
    """True where the scene's one shape is its one control-variate light and that shape cannot block a
    ray to itself: a rectangle or a disk (a ray from the receiver meets their plane once) or a sphere
    (the sampled directions end on its near cap). Visibility is then 1 for every shadow ray, so the
    closed form is the irradiance, exact to its float32 rounding: the goniophotometer's lone emitter,
    a bare light in a test scene."""
    done = [g for g in lights if g is not None]
    return (len(done) == 1 and done[0].kind in ("rectangle", "disk", "sphere")
            and sum(1 for _ in scene.shapes()) == 1)


def unseen_occluder_bound(scene, positions, normals, rays: int, light_sampling: str, emitters=None) -> np.ndarray:
    """Per point (N,), the relative error bound r in [0, 1] of a control-variate irradiance whose
    shadow rays were never blocked: an occluder the ``rays`` rays per light all missed covers at
    most q = :func:`unseen_share` of a light's sampling measure, so it removes at most
    ``L Omega(S)`` with ``Omega(S) <= q G`` (``G``: the light's solid angle where it is sampled
    uniformly in solid angle; ``A / d_min^2``, an upper bound of the solid angle per unit of area
    measure, where it is sampled by area), out of the light's ``E = L Omega_perp``:
    r = max over the lights of ``min(1, q G / Omega_perp)`` (0 for a light the point cannot see,
    Omega_perp = 0; 1 where no closed form applies). Float64, from the lights' geometry; every
    light other than a control-variate one contributes no bound (a delta light is exact, a
    sampled light has a spread of its own). 0 everywhere where :func:`nothing_can_block`.
    ``positions``, ``normals``: (N, 3), normals unit; ``emitters``: the lights counted (default all)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    if light_sampling != "control_variate":
        return np.zeros(p.shape[0])
    lights = _counted_lights(scene, emitters, light_sampling)
    if nothing_can_block(scene, lights):
        return np.zeros(p.shape[0])
    return _bound(lights, p, normals, rays)


def _counted_lights(scene, emitters, light_sampling: str) -> list:
    """:func:`solid_angle_lights` of ``emitters`` (default: every emitter of ``scene``)."""
    return solid_angle_lights(list(scene.emitters()) if emitters is None else list(emitters), light_sampling, scene)


def _bound(lights: list, positions, normals, rays: int) -> np.ndarray:
    """:func:`unseen_occluder_bound` of the control-variate ``lights`` (None: not one)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    out = np.zeros(p.shape[0])
    q = unseen_share(rays)
    for geo in lights:
        if geo is None:
            continue
        g, perp = _sampling_bound(geo, p, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(perp > 0, np.minimum(1.0, q * g / perp), 0.0)
        out = np.maximum(out, np.where(np.isfinite(r), r, 1.0))
    return out


def unseen_floor(scene, positions, normals, value: np.ndarray, stderr: np.ndarray, rays: int,
                 light_sampling: str, emitters=None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(stderr, bound, notes)``: ``stderr`` (N, C) with every exact 0 (passes that agreed exactly, no
    shadow ray blocked) replaced by ``|value| r`` (r of :func:`unseen_occluder_bound`, returned as
    ``bound`` (N,), zeros where nothing was replaced), so that no sampled figure states an error of
    0; entries with a spread of their own, and NaN, are kept. ``notes``: what the measurement says of
    it (how many points, the largest bound; or that :func:`nothing_can_block`, so the zeros stand)."""
    value, stderr = np.asarray(value, np.float64), np.asarray(stderr, np.float64)
    zero = stderr == 0
    if light_sampling != "control_variate" or not zero.any():
        return stderr, np.zeros(value.shape[0]), []
    lights = _counted_lights(scene, emitters, light_sampling)
    if nothing_can_block(scene, lights):
        return stderr, np.zeros(value.shape[0]), [
            "nothing in the scene can block the light (its one shape is the light, which cannot shade "
            "itself): the closed form is the irradiance, exact to float32 rounding, and its passes agree"]
    r = np.where(zero.any(axis=-1), _bound(lights, positions, normals, rays), 0.0)
    k = int(np.count_nonzero(r > 0))
    notes = [] if not k else [
        f"{k} point(s) saw no blocked shadow ray in {rays} per light: their passes agree exactly, and the "
        f"standard error stated there is the bound on what an occluder all the rays missed could remove "
        f"(at most {unseen_share(rays):.3g} of a light's sampling measure at {UNSEEN_CONFIDENCE:.2%} "
        f"confidence, Gehrels 1986), up to {r.max():.3g} of the value; more spp lowers it"]
    return np.where(zero, np.abs(value) * r[:, None], stderr), r, notes


def _sampling_bound(geo: LightGeometry, p: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(G, Omega_perp)`` per point for :func:`unseen_occluder_bound`, float64; ``Omega_perp`` is
    +inf where the estimator has no closed form for the point (so the bound there is 1)."""
    ops = lambert.NUMPY
    if geo.kind in ("rectangle", "triangles"):
        if geo.kind == "rectangle":
            c = geo.corner
            polys = [np.array([c, c + geo.ex, c + geo.ex + geo.ey, c + geo.ey])]
            normals = [geo.normal]
        else:
            polys, normals = list(geo.triangles), list(geo.extra["normals"])
        # A polygon is picked by its solid angle, then sampled uniformly in solid angle, or by area below
        # _MIN_SPHERICAL_SR (_sample_light, _sample_triangles). An occluder on polygon t alone, covering q
        # of the whole measure, covers q Omega / Omega_t of t's: Omega(S) <= q Omega g_t, with g_t = 1
        # (solid angle) or A_t / (h_t^2 Omega_t) (area; h_t, the distance to t's plane, is at most the
        # distance to t, so A_t / h_t^2 bounds the solid angle per unit of area measure): G = Omega max_t g_t.
        omega_all = np.zeros(p.shape[0])
        worst = np.zeros(p.shape[0])
        perp = np.zeros(p.shape[0])
        for poly, nt in zip(polys, normals):
            front = (p - poly[0]) @ nt > 0
            omega = sum(np.abs(lambert.signed_solid_angle_triangle(ops, poly[0] - p, poly[k] - p, poly[k + 1] - p))
                        for k in range(1, len(poly) - 1))
            area = sum(0.5 * np.linalg.norm(np.cross(poly[k] - poly[0], poly[k + 1] - poly[0]))
                       for k in range(1, len(poly) - 1))
            height = np.abs((p - poly[0]) @ nt)
            with np.errstate(divide="ignore", invalid="ignore"):
                by_area = np.where((height > 0) & (omega > 0), area / (height ** 2 * omega), np.inf)
            g_t = np.where(omega >= _MIN_SPHERICAL_SR, 1.0, by_area)
            omega_all = omega_all + np.where(front, omega, 0.0)
            worst = np.where(front & (omega > 0), np.maximum(worst, g_t), worst)
            perp = perp + np.where(front, lambert.projected_solid_angle_polygon(ops, list(poly), p, n), 0.0)
        with np.errstate(invalid="ignore"):
            g = np.where(omega_all > 0, omega_all * worst, 0.0)
        return g, perp
    if geo.kind == "sphere":
        dc = geo.center - p
        d = np.linalg.norm(dc, axis=-1)
        s = np.minimum(1.0, geo.radius / d)
        cos_c = np.sum(dc * n, axis=-1) / d
        cone = 2 * math.pi * (1 - np.sqrt(1 - s * s))
        perp = np.where(cos_c >= s, math.pi * s * s * cos_c, np.where(cos_c <= -s, 0.0, np.inf))
        return cone, np.where(d > geo.radius, perp, np.inf)
    # disk: sampled by area, pdf d^2 / (A cos_l); Omega_perp by the rim's contour integral
    axis = geo.normal
    rc = geo.center - p
    height = -rc @ axis
    radial = np.linalg.norm(-rc - height[:, None] * axis, axis=-1)
    area = math.pi * geo.radius ** 2
    d_min2 = height ** 2 + np.maximum(0.0, radial - geo.radius) ** 2
    with np.errstate(divide="ignore"):
        g = np.where(d_min2 > 0, area / d_min2, np.inf)
    total = np.zeros(p.shape[0])
    for k in range(_DISK_NODES):
        phi = 2 * math.pi * k / _DISK_NODES
        r = rc + geo.ex * math.cos(phi) + geo.ey * math.sin(phi)
        dr_dphi = geo.ey * math.cos(phi) - geo.ex * math.sin(phi)
        total = total + np.sum(n * np.cross(r, dr_dphi), axis=-1) / np.sum(r * r, axis=-1)
    value = 0.5 * np.abs(total) * (2 * math.pi / _DISK_NODES)
    tilt = geo.radius * np.linalg.norm(n - (n @ axis)[:, None] * axis, axis=-1)
    lowest, highest = np.sum(rc * n, axis=-1) - tilt, np.sum(rc * n, axis=-1) + tilt
    rim = np.sqrt(height ** 2 + (radial - geo.radius) ** 2)
    front = height > 0
    known = ~front | (highest <= 0) | ((lowest > 0) & (rim >= _DISK_MIN_RIM_DISTANCE * geo.radius))
    perp = np.where(front & (lowest > 0), value, 0.0)
    return np.where(front, g, 0.0), np.where(known, perp, np.inf)
