"""Solid-angle sampling of uniform area lights and the control-variate irradiance (steradian.area_sampling).

Tolerances:
- float32 geometry: a sampled point is computed from a few float32 operations on coordinates of size
  ~3 m, so it lies on the light to ~1e-5 m (64 ulp at 4 m is 3e-5 m); POS_TOL = 1e-4 m.
- solid angles from the samplers' internal angles (sum of angles minus pi or 2 pi, float32): absolute
  error ~ a few ulp(2 pi) = 4.8e-7 sr each; OMEGA_ATOL = 1e-5 sr.
- exact irradiance: Lambert's edge sum in float32; each term carries ~32 eps32 relative error (vertex
  differences, cross and dot products, atan2), amplified by the sum's condition number
  sum|t_i| / |sum t_i|, which the tests compute in float64 (``_condition``).
- chi-square: level 1e-4 per test (a false alarm once in 10^4 runs).
- unbiasedness: Student t over independent passes, two-sided level 1e-3.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from steradian import area_sampling, lambert, probes
from steradian.compare import analytic as an

from _unseen import UNSEEN_RTOL, unseen_error

EPS32 = float(np.finfo(np.float32).eps)
POS_TOL = 1e-4
OMEGA_ATOL = 1e-5
CHI2_LEVEL = 1e-4
T_LEVEL = 1e-3


def _lanes(mi, p, n_lanes):
    return mi.Point3f(*[mi.Float(np.full(n_lanes, c, np.float32)) for c in p])


def _u(mi, n, seed):
    rng = np.random.default_rng(seed)
    u = rng.random((2, n)).astype(np.float32)
    return mi.Point2f(mi.Float(u[0]), mi.Float(u[1]))


def _np3(v):
    return np.stack([np.array(v.x), np.array(v.y), np.array(v.z)], axis=1).astype(np.float64)


def _chi2_pvalue(counts, expected):
    return sps.chi2.sf(np.sum((counts - expected) ** 2 / expected), counts.size - 1)


def _condition(vertices, p, n):
    """sum |t_i| / |sum t_i| of Lambert's edge terms (float64): how much float32 error the sum amplifies."""
    r = [np.asarray(v, float) - p for v in vertices]
    t = [lambert.edge_term(lambert.NUMPY, r[i], r[(i + 1) % len(r)], np.asarray(n, float)) for i in range(len(r))]
    return float(np.sum(np.abs(t)) / abs(np.sum(t)))


RECT = dict(corner=np.array([1.5, 1.5, 3.0]), ex=np.array([1.0, 0.0, 0.0]), ey=np.array([0.0, 1.0, 0.0]))
RECEIVERS = [np.array(p, float) for p in ([2.0, 2.0, 0.0], [0.3, 0.4, 0.0], [0.0, 2.0, 1.5], [1.9, 2.2, 2.6])]


def _cells(corner, ex, ey, k):
    """k x k sub-rectangles of the rectangle, as corner lists."""
    out = []
    for i in range(k):
        for j in range(k):
            c = corner + ex * i / k + ey * j / k
            out.append([c, c + ex / k, c + ex / k + ey / k, c + ey / k])
    return out


@pytest.mark.parametrize("p", RECEIVERS)
def test_spherical_rectangle(mi_rgb, p):
    """Points on the rectangle, pdf = 1/Omega (VOS, float64), uniform in solid angle (chi-square on 6x6 cells)."""
    mi = mi_rgb
    N = 1 << 16
    point, omega = area_sampling.sample_spherical_rectangle(_lanes(mi, p, N), RECT["corner"], RECT["ex"], RECT["ey"],
                                                            _u(mi, N, 1))
    x = _np3(point)
    exact = an.solid_angle_polygon(_cells(RECT["corner"], RECT["ex"], RECT["ey"], 1)[0], p)
    np.testing.assert_allclose(np.array(omega), exact, atol=OMEGA_ATOL)
    # The pdf 1/Omega integrates to 1 over the solid angle: Gauss-Legendre (48 x 48, float64) of
    # pdf |n . (x - p)| / |x - p|^3 over the rectangle.
    t, wt = an.gauss_legendre(48, 0.0, 1.0)
    S, T_ = np.meshgrid(t, t, indexing="ij")
    x_q = RECT["corner"] + S[..., None] * RECT["ex"] + T_[..., None] * RECT["ey"]
    d = (x_q - p).reshape(-1, 3)
    jac = np.abs(d[:, 2]) / np.linalg.norm(d, axis=1) ** 3
    integral = float(np.sum(np.outer(wt, wt).ravel() * jac)) / float(np.array(omega)[0])
    assert integral == pytest.approx(1.0, abs=OMEGA_ATOL / exact)
    assert np.all(np.abs(x[:, 2] - 3.0) < POS_TOL)
    assert np.all((x[:, :2] > 1.5 - POS_TOL) & (x[:, :2] < 2.5 + POS_TOL))
    k = 6
    ij = np.clip(((x[:, :2] - 1.5) * k).astype(int), 0, k - 1)
    counts = np.bincount(ij[:, 0] * k + ij[:, 1], minlength=k * k)
    cell_omega = np.array([an.solid_angle_polygon(c, p) for c in _cells(RECT["corner"], RECT["ex"], RECT["ey"], k)])
    assert _chi2_pvalue(counts, N * cell_omega / cell_omega.sum()) > CHI2_LEVEL
    # Negative control: uniform-by-area counts are rejected for the nearby receivers.
    if p[2] > 2:
        assert _chi2_pvalue(counts, np.full(k * k, N / (k * k))) < CHI2_LEVEL


TRI = [np.array([1.0, 1.0, 3.0]), np.array([3.0, 1.5, 3.0]), np.array([1.5, 2.8, 2.5])]


def _subtriangles(v, depth):
    if depth == 0:
        return [v]
    a, b, c = v
    ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
    return [t for s in ([a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]) for t in _subtriangles(s, depth - 1)]


@pytest.mark.parametrize("p", RECEIVERS[:3])
def test_spherical_triangle(mi_rgb, p):
    """Directions hit the triangle, the solid angle matches VOS, counts follow 16 sub-triangles' solid angles."""
    mi = mi_rgb
    N = 1 << 16
    verts = [mi.Vector3f(*map(float, v)) for v in TRI]
    w, omega = area_sampling.sample_spherical_triangle(_lanes(mi, p, N), *verts, _u(mi, N, 2))
    d = _np3(w)
    exact = an.solid_angle_triangle(*TRI, point=p)
    np.testing.assert_allclose(np.array(omega), exact, atol=OMEGA_ATOL)
    # Where each direction meets the triangle's plane, and its barycentrics (all in [0, 1]).
    nrm = np.cross(TRI[1] - TRI[0], TRI[2] - TRI[0])
    x = p + d * (((TRI[0] - p) @ nrm) / (d @ nrm))[:, None]
    m = np.array([TRI[1] - TRI[0], TRI[2] - TRI[0]]).T
    bary = np.linalg.lstsq(m, (x - TRI[0]).T, rcond=None)[0].T
    assert np.all(bary > -1e-4) and np.all(bary.sum(axis=1) < 1 + 1e-4)
    subs = _subtriangles(TRI, 2)
    sub_omega = np.array([an.solid_angle_triangle(*s, point=p) for s in subs])
    # Bin by the sub-triangle that contains the point (barycentric tests against each).
    idx = np.full(N, -1)
    for k, (a, b, c) in enumerate(subs):
        mk = np.array([b - a, c - a]).T
        bk = np.linalg.lstsq(mk, (x - a).T, rcond=None)[0].T
        inside = (bk >= -1e-7).all(axis=1) & (bk.sum(axis=1) <= 1 + 1e-7) & (idx < 0)
        idx[inside] = k
    counts = np.bincount(idx[idx >= 0], minlength=len(subs))
    assert (idx >= 0).mean() > 0.999
    assert _chi2_pvalue(counts, counts.sum() * sub_omega / sub_omega.sum()) > CHI2_LEVEL
    # Negative control: counts proportional to the sub-triangles' areas (all equal) are rejected.
    assert _chi2_pvalue(counts, np.full(len(subs), counts.sum() / len(subs))) < CHI2_LEVEL


def test_sphere_cone(mi_rgb):
    """Points on the sphere's near side; directions uniform in the cone (equal-solid-angle rings x sectors)."""
    mi = mi_rgb
    N = 1 << 16
    c, R, p = np.array([0.5, -0.2, 2.0]), 0.6, np.array([0.0, 0.0, 0.0])
    point, omega, outside = area_sampling.sample_sphere_cone(_lanes(mi, p, N), c, R, _u(mi, N, 3))
    x = _np3(point)
    d = np.linalg.norm(c - p)
    assert np.all(np.array(outside))
    np.testing.assert_allclose(np.array(omega), an.solid_angle_sphere(R, d), rtol=16 * EPS32)
    np.testing.assert_allclose(np.linalg.norm(x - c, axis=1), R, atol=POS_TOL)
    assert np.all(np.einsum("ij,ij->i", x - c, p - x) >= -POS_TOL)  # the side facing p
    axis = (c - p) / d
    w = (x - p) / np.linalg.norm(x - p, axis=1, keepdims=True)
    cos_max = math.sqrt(1 - (R / d) ** 2)
    ring = np.clip(((1 - w @ axis) / (1 - cos_max) * 4).astype(int), 0, 3)
    e1 = np.cross(axis, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    sector = ((np.arctan2(w @ e2, w @ e1) + np.pi) / (2 * np.pi) * 6).astype(int) % 6
    counts = np.bincount(ring * 6 + sector, minlength=24)
    assert _chi2_pvalue(counts, np.full(24, N / 24)) > CHI2_LEVEL
    # Negative control: uniform in angle theta (not in cos theta) puts different counts in the rings.
    theta_max = math.acos(cos_max)
    edges = 1 - np.cos(theta_max * np.arange(5) / 4)
    wrong = np.repeat(np.diff(edges) / edges[-1], 6) / 6 * N
    assert _chi2_pvalue(counts, wrong) < CHI2_LEVEL


def test_disk_area_pdf_integrates_to_one(mi_rgb):
    """Disk (area sampling): points on the disk, equal-area bins; the solid-angle pdf d^2 / (A cos) integrates
    to 1 over the disk's solid angle (Gauss-Legendre on the disk in float64, float32 pdf)."""
    mi = mi_rgb
    N = 1 << 16
    geo = area_sampling.LightGeometry("disk", center=np.array([0.2, 0.1, 2.0]), ex=np.array([0.5, 0, 0]),
                                      ey=np.array([0, 0.5, 0]), radius=0.5, normal=np.array([0, 0, -1.0]))
    x = _np3(area_sampling.sample_disk_area(geo, _u(mi, N, 4)))
    rel = x - geo.center
    r = np.linalg.norm(rel[:, :2], axis=1)
    assert np.all(np.abs(rel[:, 2]) < POS_TOL) and np.all(r < 0.5 + POS_TOL)
    ring = np.clip((r / 0.5) ** 2 * 4, 0, 3.999).astype(int)
    sector = ((np.arctan2(rel[:, 1], rel[:, 0]) + np.pi) / (2 * np.pi) * 4).astype(int) % 4
    assert _chi2_pvalue(np.bincount(ring * 4 + sector, minlength=16), np.full(16, N / 16)) > CHI2_LEVEL
    # Quadrature: integral over the disk of pdf(x) cos_l / d^2 dA = 1.
    rr, wr = an.gauss_legendre(48, 0.0, 0.5)
    ph, wp = an.gauss_legendre(48, 0.0, 2 * np.pi)
    R_, P_ = np.meshgrid(rr, ph, indexing="ij")
    pts = geo.center + np.stack([R_ * np.cos(P_), R_ * np.sin(P_), 0 * R_], axis=-1).reshape(-1, 3)
    wts = (np.outer(wr, wp) * R_).ravel()
    p = np.array([0.9, -0.4, 0.3])
    pdf = np.array(area_sampling._area_pdf_to_solid_angle(_lanes(mi, p, len(wts)), mi.Point3f(
        *[mi.Float(pts[:, j].astype(np.float32)) for j in range(3)]), mi.Vector3f(0, 0, -1), math.pi * 0.25))
    d = pts - p
    jac = np.abs(d[:, 2]) / np.linalg.norm(d, axis=1) ** 3
    assert float(np.sum(pdf * jac * wts)) == pytest.approx(1.0, rel=64 * EPS32)


# --- exact irradiance (control variate, unoccluded) -------------------------------------------


def _scene(mi, shape: dict, extra: dict | None = None):
    return mi.load_dict({"type": "scene", "light": shape, **(extra or {})})


def _far_floor(mi):
    """A second shape that blocks nothing (10 m under every receiver): with it the scene is no longer
    the light alone (area_sampling.nothing_can_block), so a point whose rays were never blocked states
    the unseen-occluder bound."""
    return {"floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -10]).scale(100)}}


def _cv(scene, p, n, **kw):
    m = probes.irradiance_probes(scene, [p], [n], spp=16, passes=4, seed=3, **kw)
    return m


def _unseen(m, sampled_over_perp: float, rays: int | None = None) -> float:
    """What the point's stated error must be when no shadow ray was blocked (tests/_unseen.py)."""
    return unseen_error(m.value[0, 0], sampled_over_perp, m.spp if rays is None else rays)


def _polygon_ratio(corners, p, n) -> float:
    """Omega / Omega_perp of a polygon sampled uniformly in solid angle (float64, compare.analytic)."""
    return an.solid_angle_polygon(corners, p) / an.projected_solid_angle_polygon(corners, p, np.asarray(n, float))


@pytest.mark.parametrize("p,n", [([2.0, 2.0, 0.0], [0, 0, 1]), ([0.0, 0.5, 2.5], [1, 0, 0]),
                                 ([2.2, 1.8, 1.0], [0.6, 0.0, 0.8])])
def test_rectangle_exact(mi_rgb, p, n):
    mi = mi_rgb
    T = mi.ScalarTransform4f
    L = 100.0
    scene = _scene(mi, {"type": "rectangle", "to_world": T().translate([2, 2, 3]).rotate([1, 0, 0], 180).scale(0.5),
                        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}, _far_floor(mi))
    m = _cv(scene, p, n)
    corners = [[1.5, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.5, 2.5, 3]]
    n = np.array(n) / np.linalg.norm(n)
    exact = an.irradiance_polygon(L, corners, p, n)
    # No shadow ray blocked: every channel states the unseen-occluder bound, not 0 (RGB channels equal).
    assert m.stderr[0] == pytest.approx([_unseen(m, _polygon_ratio(corners, p, n))] * 3, rel=UNSEEN_RTOL)
    assert "control variate" in m.method and any("saw no blocked shadow ray in 16 per light" in t for t in m.notes)
    assert m.value[0, 0] == pytest.approx(exact, rel=64 * EPS32 * _condition(corners, np.array(p, float), n))


def test_rectangle_clipped_by_the_horizon(mi_rgb):
    """Normal (1, 0, 0.1) at (2, 2, 0): the tangent plane cuts the source at x = 1.7; exactly the part
    x in [1.7, 2.5] counts. Negative control: the unclipped contour integral is rejected."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    scene = _scene(mi, {"type": "rectangle", "to_world": T().translate([2, 2, 3]).rotate([1, 0, 0], 180).scale(0.5),
                        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 1.0}}}, _far_floor(mi))
    p, n = np.array([2.0, 2.0, 0.0]), np.array([1.0, 0.0, 0.1]) / math.hypot(1, 0.1)
    m = _cv(scene, p, n)
    part = [[1.7, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.7, 2.5, 3]]
    exact = an.irradiance_polygon(1.0, part, p, n)
    tol = 64 * EPS32 * _condition(part, p, n)
    assert m.value[0, 0] == pytest.approx(exact, rel=tol)
    corners = [[1.5, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.5, 2.5, 3]]
    # the whole rectangle is sampled, the clipped part counts: G = Omega(whole), Omega_perp(part)
    ratio = an.solid_angle_polygon(corners, p) / an.projected_solid_angle_polygon(part, p, n)
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, ratio), rel=UNSEEN_RTOL)
    whole = an.irradiance_polygon(1.0, corners, p, n)
    assert m.value[0, 0] != pytest.approx(whole, rel=tol)


def _triangle_mesh(mi, tmp_path, tris):
    """A PLY mesh of the given triangles (faces wound so that their normals face down)."""
    v = np.asarray(tris, np.float32).reshape(-1, 3)
    mesh = mi.Mesh("light", vertex_count=v.shape[0], face_count=len(tris))
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(v.ravel())
    params["faces"] = mi.UInt32(np.arange(v.shape[0], dtype=np.uint32))
    params.update()
    path = str(tmp_path / "light.ply")
    mesh.write_ply(path)
    return path


def test_triangle_mesh_exact(mi_rgb, tmp_path):
    """Two triangles (one tilted) of a PLY light: E = L sum of their Lambert integrals."""
    mi = mi_rgb
    tris = [[[1.0, 1.0, 3.0], [1.5, 2.8, 2.5], [3.0, 1.5, 3.0]], [[3.0, 1.5, 3.0], [1.5, 2.8, 2.5], [3.2, 3.0, 2.9]]]
    scene = _scene(mi, {"type": "ply", "filename": _triangle_mesh(mi, tmp_path, tris),
                        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 2.0}}})
    p, n = np.array([2.0, 2.0, 0.2]), np.array([0.0, 0.0, 1.0])
    m = _cv(scene, p, n)
    exact = sum(an.irradiance_polygon(2.0, t, p, n) for t in tris)
    cond = max(_condition(t, p, n) for t in tris)
    # both triangles sampled by solid angle (each well above 0.01 sr): G = their total solid angle
    ratio = sum(an.solid_angle_polygon(t, p) for t in tris) / sum(an.projected_solid_angle_polygon(t, p, n) for t in tris)
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, ratio), rel=UNSEEN_RTOL) and "triangles" in m.method
    assert m.value[0, 0] == pytest.approx(exact, rel=64 * EPS32 * cond)


def test_disk_and_sphere_exact(mi_rgb):
    """Coaxial disk: pi L R^2 / (R^2 + h^2); off-axis tilted disk against a float64 quadrature of
    cos cos_l / d^2 over it; sphere above the horizon: pi L (R/d)^2 cos."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    L, R, h = 3.0, 0.5, 1.2
    disk = _scene(mi, {"type": "disk", "to_world": T().translate([0, 0, h]).rotate([1, 0, 0], 180).scale(R),
                       "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}, _far_floor(mi))
    m = _cv(disk, [0, 0, 0], [0, 0, 1])
    # 64 nodes x a few ulp each: 64 * 8 eps32 (the on-axis integrand is constant, so no quadrature error).
    assert m.value[0, 0] == pytest.approx(an.irradiance_disk(L, R, h), rel=512 * EPS32)
    # a disk is sampled by area: G = A / d_min^2 = pi R^2 / h^2 here, Omega_perp = pi R^2 / (R^2 + h^2)
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, (R * R + h * h) / (h * h)), rel=UNSEEN_RTOL)
    p, n = np.array([0.7, -0.3, 0.0]), np.array([0.3, 0.1, 0.9]) / math.sqrt(0.91)
    m = _cv(disk, p, n)
    rr, wr = an.gauss_legendre(96, 0.0, R)
    ph, wp = an.gauss_legendre(96, 0.0, 2 * np.pi)
    Rg, Pg = np.meshgrid(rr, ph, indexing="ij")
    pts = np.stack([Rg * np.cos(Pg), Rg * np.sin(Pg), np.full_like(Rg, h)], axis=-1).reshape(-1, 3)
    d = pts - p
    dist = np.linalg.norm(d, axis=1)
    quad = L * np.sum((np.outer(wr, wp) * Rg).ravel() * (d @ n) / dist * (d[:, 2] / dist) / dist ** 2)
    assert m.value[0, 0] == pytest.approx(quad, rel=512 * EPS32)
    d_min2 = h * h + (math.hypot(p[0], p[1]) - R) ** 2  # the nearest rim point: the receiver is outside the rim
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, math.pi * R * R / d_min2 / (quad / L)), rel=UNSEEN_RTOL)
    sphere = _scene(mi, {"type": "sphere", "center": [0.4, 0.2, 2.0], "radius": 0.3,
                         "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}, _far_floor(mi))
    c = np.array([0.4, 0.2, 2.0])
    dist = np.linalg.norm(c)
    m = _cv(sphere, [0, 0, 0], [0, 0, 1])
    s = 0.3 / dist  # the cone of directions is sampled uniformly: G = 2 pi (1 - cos), Omega_perp = pi s^2 cos
    cone, perp = 2 * math.pi * (1 - math.sqrt(1 - s * s)), math.pi * s * s * c[2] / dist
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, cone / perp), rel=UNSEEN_RTOL)
    assert m.value[0, 0] == pytest.approx(an.irradiance_sphere(L, 0.3, dist, c[2] / dist), rel=64 * EPS32)


@pytest.mark.parametrize("shape", ["rectangle", "disk", "sphere"])
def test_a_light_alone_in_its_scene_is_exact_and_a_second_shape_brings_the_bound_back(mi_rgb, shape):
    """A rectangle, disk or sphere light that is the scene's one shape cannot shade itself, so every
    shadow ray is unblocked by construction: the closed form is exact to float32, the zero spread
    stands and the notes say why. Control: the same light with a far floor that blocks nothing is no
    longer proven, and states the unseen-occluder bound (> 0)."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    light = {"type": shape, "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 5.0}},
             **({"center": [0.0, 0.0, 2.0], "radius": 0.3} if shape == "sphere"
                else {"to_world": T().translate([0, 0, 2]).rotate([1, 0, 0], 180).scale(0.5)})}
    alone = _cv(_scene(mi, light), [0.2, 0.1, 0.0], [0, 0, 1])
    assert alone.stderr[0, 0] == 0 and alone.value[0, 0] > 0
    assert any("nothing in the scene can block the light" in t for t in alone.notes)
    floored = _cv(_scene(mi, light, _far_floor(mi)), [0.2, 0.1, 0.0], [0, 0, 1])
    assert floored.value[0, 0] == alone.value[0, 0] and floored.stderr[0, 0] > 0
    assert any("saw no blocked shadow ray" in t for t in floored.notes)


def test_an_occluder_every_ray_missed_is_within_the_stated_error_and_a_zero_error_would_fail(mi_rgb):
    """A 4 cm disk 1.5 m under a 1 m square light (0.5 % of its solid angle) that the 16 shadow rays
    of this seed all miss: the passes agree exactly, the value is the unoccluded closed form, and the
    truth (closed form minus L times the occluder's projected solid angle, coaxial: pi r^2 / (r^2 + h^2))
    lies within the stated error, which is the unseen-occluder bound. The old statement, 0, fails
    the same check: the value is off by what the occluder removes."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    L, r, h = 100.0, 0.02, 1.5
    scene = _scene(mi, {"type": "rectangle", "to_world": T().translate([2, 2, 3]).rotate([1, 0, 0], 180).scale(0.5),
                        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}},
                   {"blocker": {"type": "disk", "to_world": T().translate([2, 2, h]).scale(r)}})
    p, n = np.array([2.0, 2.0, 0.0]), np.array([0.0, 0.0, 1.0])
    m = _cv(scene, p, n)
    corners = [[1.5, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.5, 2.5, 3]]
    unoccluded = an.irradiance_polygon(L, corners, p, n)
    truth = unoccluded - L * math.pi * r * r / (r * r + h * h)
    assert m.value[0, 0] == pytest.approx(unoccluded, rel=64 * EPS32 * _condition(corners, p, n))  # all missed
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, _polygon_ratio(corners, p, n)), rel=UNSEEN_RTOL)
    assert abs(m.value[0, 0] - truth) <= m.stderr[0, 0]
    assert abs(m.value[0, 0] - truth) > 1000 * EPS32 * truth  # control: a stated error of 0 is wrong here
    # With enough rays the occluder is seen: the passes differ and the estimate finds the truth.
    many = probes.irradiance_probes(scene, [p], [n], spp=1 << 14, passes=8, seed=3)
    bound = sps.t.ppf(1 - T_LEVEL / 2, many.passes - 1)
    assert not any("no blocked shadow ray" in t for t in many.notes)
    assert abs(many.value[0, 0] - truth) < bound * many.stderr[0, 0]


# --- unbiased under an occluder --------------------------------------------------------------


def _occluded_room(mi, mesh_path=None):
    """A 1 x 1 m source at z = 3 (facing down; a rectangle, or a PLY of two triangles) and a black
    0.4 x 0.4 m plate at z = 2 under it."""
    T = mi.ScalarTransform4f
    emitter = {"type": "area", "radiance": {"type": "rgb", "value": 100.0}}
    light = ({"type": "rectangle", "to_world": T().translate([2, 2, 3]).rotate([1, 0, 0], 180).scale(0.5),
              "emitter": emitter} if mesh_path is None else {"type": "ply", "filename": mesh_path, "emitter": emitter})
    return mi.load_dict({"type": "scene", "light": light,
                         "plate": {"type": "rectangle", "to_world": T().translate([2.1, 2.0, 2.0]).scale(0.2),
                                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}}}})


def _shadowed_exact(p):
    """Closed form with the plate: the plate's shadow on the source plane, seen from p, is the plate scaled
    about p by (3 - p_z) / (2 - p_z) (a central projection between parallel planes); where it lies inside
    the source, E = L (Omega_perp(source) - Omega_perp(shadow)) (Lambert)."""
    k = (3 - p[2]) / (2 - p[2])
    plate = np.array([[1.9, 1.8, 2], [2.3, 1.8, 2], [2.3, 2.2, 2], [1.9, 2.2, 2]], float)
    shadow = p + (plate - p) * k
    assert np.all((shadow[:, :2] > 1.5) & (shadow[:, :2] < 2.5))
    source = [[1.5, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.5, 2.5, 3]]
    n = np.array([0.0, 0.0, 1.0])
    return an.irradiance_polygon(100.0, source, p, n) - an.irradiance_polygon(100.0, shadow, p, n)


@pytest.mark.parametrize("light_sampling,mesh,sampler", [("control_variate", False, "auto"),
                                                         ("solid_angle", False, "independent"),
                                                         ("control_variate", True, "auto"),
                                                         ("control_variate", False, "ldsampler")])
def test_unbiased_under_an_occluder(mi_rgb, tmp_path, light_sampling, mesh, sampler):
    """Student t over 16 independent passes against the closed form of the plate's shadow; the same check
    rejects the answer 1 % off (negative control) and, for the control variate, the unoccluded value.
    ``mesh``: the source as two triangles (spherical-triangle sampling) instead of a rectangle. ``sampler``:
    the per-pass sampler ("auto" is multijitter here: 2^14 = 128^2 samples per pass)."""
    mi = mi_rgb
    tris = [[[1.5, 1.5, 3], [1.5, 2.5, 3], [2.5, 2.5, 3]], [[1.5, 1.5, 3], [2.5, 2.5, 3], [2.5, 1.5, 3]]]
    scene = _occluded_room(mi, _triangle_mesh(mi, tmp_path, tris) if mesh else None)
    P = np.array([[2.0, 2.0, 0.0], [2.1, 1.9, 0.5]])
    exact = np.array([_shadowed_exact(p) for p in P])
    m = probes.irradiance_probes(scene, P, [[0, 0, 1]] * 2, spp=1 << 18, passes=16, seed=7,
                                 light_sampling=light_sampling, sampler_type=sampler)
    assert f"sampler: {'multijitter' if sampler == 'auto' else sampler} per pass" in m.method
    bound = sps.t.ppf(1 - T_LEVEL / 2, m.passes - 1)
    v, se = m.value[:, 0], m.stderr[:, 0]
    assert np.all(se > 0) and np.all(np.abs(v - exact) < bound * se)
    assert np.all(np.abs(v - 1.01 * exact) > bound * se)
    if light_sampling == "control_variate":
        unoccluded = [an.irradiance_polygon(100.0, [[1.5, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.5, 2.5, 3]],
                                            p, [0, 0, 1]) for p in P]
        assert np.all(np.abs(v - unoccluded) > bound * se)


def test_sphere_across_the_horizon_falls_back_unbiased(mi_rgb):
    """A sphere cut by the receiver's tangent plane has no closed form here: those lanes take the plain
    solid-angle estimate. Reference: float64 quadrature of L max(0, cos) over the sphere's cone (the kink
    at the horizon limits it to ~1e-5 relative with 512 x 512 nodes, far below the Monte Carlo error)."""
    mi = mi_rgb
    p, n = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    c, R, L = np.array([0.8, 0.0, 0.2]), 0.5, 1.0  # centre relative to p, 14 degrees up; cone half-angle 37
    scene = _scene(mi, {"type": "sphere", "center": [float(x) for x in p + c], "radius": R,
                        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}})
    m = probes.irradiance_probes(scene, [p], [n], spp=1 << 16, passes=16, seed=5)
    axis = c / np.linalg.norm(c)
    theta_max = math.asin(R / np.linalg.norm(c))
    t, wt = an.gauss_legendre(512, 0.0, theta_max)
    f, wf = an.gauss_legendre(512, 0.0, 2 * np.pi)
    T_, F_ = np.meshgrid(t, f, indexing="ij")
    e1 = np.array([0.0, 1.0, 0.0])
    e2 = np.cross(axis, e1)
    w = (np.cos(T_)[..., None] * axis + np.sin(T_)[..., None] * (np.cos(F_)[..., None] * e1
                                                               + np.sin(F_)[..., None] * e2))
    quad = L * np.sum(np.outer(wt, wf) * np.sin(T_) * np.maximum(w @ n, 0.0))
    bound = sps.t.ppf(1 - T_LEVEL / 2, m.passes - 1)
    assert m.stderr[0, 0] > 0 and abs(m.value[0, 0] - quad) < bound * m.stderr[0, 0]
    # Negative control: the above-the-horizon closed form pi L (R/d)^2 cos is rejected.
    d = np.linalg.norm(c)
    assert abs(m.value[0, 0] - an.irradiance_sphere(L, R, d, c[2] / d)) > bound * m.stderr[0, 0]


def test_textured_light_falls_back_and_says_so(mi_rgb):
    mi = mi_rgb
    T = mi.ScalarTransform4f
    scene = _scene(mi, {"type": "rectangle", "to_world": T().translate([0, 0, 1]).rotate([1, 0, 0], 180),
                        "emitter": {"type": "area", "radiance": {"type": "checkerboard"}}})
    m = probes.irradiance_probes(scene, [[0, 0, 0]], [[0, 0, 1]], spp=64, passes=2)
    assert "area sampling" in m.method and "varies over the surface" in m.method
    assert "control variate" not in m.method and m.stderr[0, 0] > 0
    with pytest.raises(probes.MeasureError, match="light_sampling"):
        probes.irradiance_probes(scene, [[0, 0, 0]], [[0, 0, 1]], light_sampling="analytic")


def test_participating_media_fall_back(mi_rgb):
    """In an absorbing medium the shadow rays here would skip its transmittance: every light keeps the
    general estimator (which applies it) and the method says so. Check: E = L Omega_perp exp(-sigma_t d)
    on the axis is not reproduced exactly, but within the t bound of the transmittance-weighted estimate
    that lies below the vacuum value (control: the same light without the medium is exact)."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    emitter = {"type": "area", "radiance": {"type": "rgb", "value": 1.0}}
    light = {"type": "rectangle", "to_world": T().translate([0, 0, 2]).rotate([1, 0, 0], 180).scale(0.1)}
    fog = {"type": "homogeneous", "albedo": {"type": "rgb", "value": 0.0}, "sigma_t": {"type": "rgb", "value": 0.4},
           "scale": 1.0}
    in_fog = mi.load_dict({"type": "scene", "fog": fog,
                           "light": {**light, "emitter": {**emitter, "medium": {"type": "ref", "id": "fog"}}}})
    m = probes.irradiance_probes(in_fog, [[0, 0, 0]], [[0, 0, 1]], spp=1 << 14, passes=16)
    assert "participating media" in m.method and m.stderr[0, 0] > 0
    vacuum = probes.irradiance_probes(_scene(mi, {**light, "emitter": emitter}), [[0, 0, 0]], [[0, 0, 1]],
                                      spp=64, passes=4)
    assert "control variate" in vacuum.method and vacuum.stderr[0, 0] == 0  # the light alone: nothing can block
    assert any("nothing in the scene can block the light" in t for t in vacuum.notes)
    # A 0.2 m source 2 m away: every path is within 0.5 % of 2 m long, so E ~ E_vacuum exp(-0.8) to 0.2 %.
    bound = sps.t.ppf(1 - T_LEVEL / 2, m.passes - 1)
    assert abs(m.value[0, 0] - vacuum.value[0, 0] * math.exp(-0.8)) < bound * m.stderr[0, 0] + 2e-3 * m.value[0, 0]
    assert m.value[0, 0] < 0.5 * vacuum.value[0, 0]


def test_sampler_resolution(mi_rgb):
    """auto: multijitter where the count fills its grid (4096 = 64^2, 110 = 10 x 11), else independent (512);
    explicit samplers whose count Mitsuba would round are refused with a one-line error."""
    assert probes.resolve_sampler("auto", [4096, 110]) == "multijitter"
    assert probes.resolve_sampler("auto", [512]) == "independent"
    assert probes.resolve_sampler("ldsampler", [4096]) == "ldsampler"
    for name, counts, what in (("ldsampler", [512], "it would run 1024 for 512"),
                               ("stratified", [110], "it would run 121 for 110"),
                               ("multijitter", [512], "it would run 528 for 512"), ("sobol", [16], "must be one of")):
        with pytest.raises(probes.MeasureError, match=what):
            probes.resolve_sampler(name, counts)
    # A measurement's pass sampler does not depend on the spp (a --target-error pilot and its final run):
    # auto is multijitter in RGB, a pass of any count split into launches it keeps; independent where a
    # sample is several lanes (spectral groups) or the result is exact.
    for spp in (2, 37, 512):
        kind, chunk = probes.pass_sampler("auto", False, 1)
        assert kind == "multijitter" and sum(chunk(spp, None)) == spp
        assert probes.resolve_sampler(kind, chunk(spp, None)) == "multijitter"
    assert probes.pass_sampler("auto", False, 118) == ("independent", None)
    assert probes.pass_sampler("auto", True, 1) == ("independent", None)


def test_scalar_variant_matches(mi_scalar):
    """The same estimator in the scalar variant (Python per sample): exact for the unoccluded rectangle."""
    mi = mi_scalar
    T = mi.ScalarTransform4f
    scene = _scene(mi, {"type": "rectangle", "to_world": T().translate([2, 2, 3]).rotate([1, 0, 0], 180).scale(0.5),
                        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 100.0}}}, _far_floor(mi))
    p, n = [0.0, 0.5, 2.5], [1, 0, 0]
    m = probes.irradiance_probes(scene, [p], [n], spp=4, passes=2)
    corners = [[1.5, 1.5, 3], [2.5, 1.5, 3], [2.5, 2.5, 3], [1.5, 2.5, 3]]
    exact = an.irradiance_polygon(100.0, corners, p, n)
    assert m.stderr[0, 0] == pytest.approx(_unseen(m, _polygon_ratio(corners, p, n)), rel=UNSEEN_RTOL)
    assert m.value[0, 0] == pytest.approx(exact, rel=64 * EPS32 * _condition(corners, np.array(p, float), n))
