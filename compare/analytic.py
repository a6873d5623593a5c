"""Analytic radiometric expectations: solid angles, irradiance, view factors, flux, interreflection.

Every function is a closed form from the literature, named after what it
computes, with its source in the docstring. Units are SI: lengths in metres,
angles in radians, solid angles in steradians (sr), intensity in W sr^-1,
radiance in W m^-2 sr^-1, irradiance in W m^-2, flux in W. Functions accept
NumPy arrays where the docstring says so and broadcast.

The test-suite checks each one against an independent numerical quadrature
(tests/test_analytic.py), so that a wrong formula is caught there rather than
blamed on the renderer.

Public API
----------
Solid angles
    :func:`solid_angle_cone`, :func:`solid_angle_cap`, :func:`solid_angle_disk`,
    :func:`solid_angle_sphere`, :func:`solid_angle_triangle`,
    :func:`solid_angle_polygon`, :func:`solid_angle_rectangle`,
    :func:`solid_angle_rectangle_corner`, :func:`solid_angle_pixel`,
    :func:`solid_angle_cube_face_pixels`, :func:`solid_angle_meter_expectation`
Projected solid angles
    :func:`projected_solid_angle_cone`, :func:`projected_solid_angle_disk`,
    :func:`projected_solid_angle_sphere`, :func:`projected_solid_angle_polygon`
Irradiance
    :func:`irradiance_point`, :func:`irradiance_warnspot`, :func:`irradiance_disk`,
    :func:`irradiance_sphere`, :func:`irradiance_polygon`, :func:`irradiance_rectangle`
View factors
    :func:`view_factor_point_rectangle_corner`, :func:`view_factor_parallel_rectangles`,
    :func:`view_factor_perpendicular_rectangles`
Flux
    :func:`flux_point`, :func:`flux_warnspot`, :func:`flux_uniform_cone`, :func:`flux_lambertian`
Interreflection
    :func:`radiance_enclosure`, :func:`irradiance_integrating_sphere`,
    :func:`radiance_integrating_sphere`, :func:`radiance_white_furnace`,
    :func:`radiance_lambertian`, :func:`radiance_lambertian_disk`
Directional albedo (white furnace of the BSDF models, by quadrature)
    :func:`albedo_phong`, :func:`albedo_blinn`, :func:`albedo_cooktorrance_beckmann`,
    :func:`blinn_normalization`, :func:`smith_g1_beckmann_walter`, :func:`ortho_window_mean`,
    :func:`ortho_pixel_means`, :func:`with_args`
Quadrature
    :func:`gauss_legendre`

References
----------
- [Howell] J. R. Howell, M. P. Menguc, K. Daun, R. Siegel, *Thermal Radiation
  Heat Transfer*, 7th ed., CRC Press 2021, appendix C and the on-line
  "Catalog of radiation heat transfer configuration factors"
  (http://www.thermalradiation.net/indexCat.html), cases B-3 (element to
  parallel rectangle through a corner), C-11 (opposed parallel rectangles),
  C-14 (perpendicular rectangles with a common edge).
- [VOS] A. van Oosterom, J. Strackee, "The solid angle of a plane triangle",
  IEEE Trans. Biomed. Eng. BME-30(2), 125-126, 1983.
- [Lambert] J. H. Lambert, *Photometria*, 1760; the contour-integral form of
  the irradiance from a uniform polygon as in J. Arvo, "Applications of
  irradiance tensors to the simulation of non-Lambertian phenomena",
  SIGGRAPH 1995, eq. (6), and Baum, Rushmeier, Winget, "Improving radiosity
  solutions through the use of analytically determined form-factors",
  SIGGRAPH 1989.
- [Warn] D. R. Warn, "Lighting controls for synthetic images", SIGGRAPH 1983.
- [Goral] C. Goral, K. Torrance, D. Greenberg, B. Battaile, "Modeling the
  interaction of light between diffuse surfaces", SIGGRAPH 1984 (radiosity
  of a closed enclosure).
- [Goebel] D. G. Goebel, "Generalized integrating-sphere theory", Applied
  Optics 6(1), 125-128, 1967.
- [Pharr] M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th
  ed., 2023, sections 4.1 (radiometry) and 4.5.1 (Lambertian reflection).
- [CIE171] CIE 171:2006, *Test cases to assess the accuracy of lighting
  computer programs* (its area-source cases use the view factors above).
"""

from __future__ import annotations

import numpy as np

from steradian import lambert
from steradian.quadrature import gauss_legendre  # one home; re-exported here for the closed-form checks

__all__ = ["FUNCTIONS", "albedo_blinn", "albedo_cooktorrance_beckmann", "albedo_phong", "blinn_normalization",
           "flux_lambertian", "flux_point", "flux_uniform_cone", "flux_warnspot", "gauss_legendre",
           "irradiance_disk", "irradiance_integrating_sphere", "irradiance_point", "irradiance_point_at",
           "irradiance_polygon", "irradiance_rectangle", "irradiance_sphere", "irradiance_warnspot",
           "irradiance_warnspot_at", "ortho_pixel_means", "ortho_window_mean", "projected_solid_angle_cone",
           "projected_solid_angle_disk", "projected_solid_angle_polygon", "projected_solid_angle_sphere",
           "radiance_enclosure", "radiance_integrating_sphere", "radiance_lambertian",
           "radiance_lambertian_disk", "radiance_white_furnace", "smith_g1_beckmann_walter", "solid_angle_cap",
           "solid_angle_cone", "solid_angle_cube_face_pixels", "solid_angle_disk",
           "solid_angle_meter_expectation", "solid_angle_pixel", "solid_angle_polygon",
           "solid_angle_rectangle", "solid_angle_rectangle_corner", "solid_angle_sphere",
           "solid_angle_triangle", "view_factor_parallel_rectangles", "view_factor_perpendicular_rectangles",
           "view_factor_point_rectangle_corner"]



# --- solid angles -------------------------------------------------------------------------


def solid_angle_cone(half_angle):
    """Solid angle of a circular cone of half-angle ``half_angle`` (rad): 2 pi (1 - cos theta).

    Source: [Pharr] eq. (4.6) integrated over the cap; the area of a spherical
    cap on the unit sphere (Archimedes). Range [0, 4 pi] sr.
    """
    return 2.0 * np.pi * (1.0 - np.cos(half_angle))


def solid_angle_cap(height):
    """Solid angle of a spherical cap of height ``height`` on the unit sphere: 2 pi h.

    Source: Archimedes' hat-box theorem (cap area = 2 pi r h, here r = 1).
    ``height`` in [0, 2].
    """
    return 2.0 * np.pi * np.asarray(height, dtype=float)


def solid_angle_disk(radius, distance):
    """Disk of radius R seen from a point on its axis at distance h: 2 pi (1 - h / sqrt(h^2 + R^2)).

    Source: the disk subtends a cone of half-angle atan(R/h), so this is
    :func:`solid_angle_cone` at that angle. Works with arrays.
    """
    r, h = np.asarray(radius, float), np.asarray(distance, float)
    return 2.0 * np.pi * (1.0 - h / np.sqrt(h * h + r * r))


def solid_angle_sphere(radius, distance):
    """Sphere of radius R whose centre is at distance d > R: 2 pi (1 - sqrt(1 - (R/d)^2)).

    Source: the sphere's silhouette is a cone of half-angle asin(R/d)
    ([Pharr] section 6.2.3 on sampling spheres by their cone).
    """
    s = np.asarray(radius, float) / np.asarray(distance, float)
    return 2.0 * np.pi * (1.0 - np.sqrt(1.0 - s * s))


def _triangle_signed(r1, r2, r3):
    """Signed solid angle of triangle (r1, r2, r3) seen from the origin, [VOS] eq. (8)
    (:func:`steradian.lambert.signed_solid_angle_triangle`, in float64)."""
    return lambert.signed_solid_angle_triangle(lambert.NUMPY, r1, r2, r3)


def solid_angle_triangle(v0, v1, v2, point=(0.0, 0.0, 0.0)):
    """Solid angle of the plane triangle (v0, v1, v2) seen from ``point``.

    Source: [VOS] tan(Omega/2) = |R1 . (R2 x R3)| / (R1 R2 R3 + (R1.R2) R3 +
    (R1.R3) R2 + (R2.R3) R1), with Ri the vertices relative to the point.
    Vertices may be (..., 3) arrays.
    """
    p = np.asarray(point, float)
    r = [np.asarray(v, float) - p for v in (v0, v1, v2)]
    return np.abs(_triangle_signed(*r))


def solid_angle_polygon(vertices, point=(0.0, 0.0, 0.0)):
    """Solid angle of a planar simple polygon ((N, 3) vertices in order) seen from ``point``.

    Source: a fan of [VOS] triangles from vertex 0; signed contributions make
    it exact for any simple planar polygon, convex or not.
    """
    v = np.asarray(vertices, float) - np.asarray(point, float)
    total = 0.0
    for i in range(1, len(v) - 1):
        total = total + _triangle_signed(v[0], v[i], v[i + 1])
    return np.abs(total)


def solid_angle_rectangle(a, b, distance):
    """Rectangle a x b seen from a point on the normal through its centre at distance d.

    Omega = 4 asin(a b / sqrt((a^2 + 4 d^2)(b^2 + 4 d^2))).
    Source: the pyramid solid angle, e.g. [Howell] (derived from B-3 by
    superposing four corner rectangles); equal to four times
    :func:`solid_angle_rectangle_corner` (a/2, b/2, d).
    """
    a, b, d = (np.asarray(x, float) for x in (a, b, distance))
    return 4.0 * np.arcsin(a * b / np.sqrt((a * a + 4 * d * d) * (b * b + 4 * d * d)))


def solid_angle_rectangle_corner(a, b, distance):
    """Rectangle a x b seen from a point on the normal through one corner at distance d.

    Omega = atan(a b / (d sqrt(a^2 + b^2 + d^2))). Source: [VOS] applied to the
    two triangles of the rectangle (the closed form follows by addition of
    arctangents).
    """
    a, b, d = (np.asarray(x, float) for x in (a, b, distance))
    return np.arctan(a * b / (d * np.sqrt(a * a + b * b + d * d)))


def solid_angle_pixel(x0, x1, y0, y1):
    """Solid angle of the image-plane rectangle [x0, x1] x [y0, y1] at unit distance.

    Omega = F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0) with
    F(x, y) = atan(x y / sqrt(1 + x^2 + y^2)), the antiderivative of the
    perspective Jacobian (1 + x^2 + y^2)^(-3/2). Source: the corner formula
    :func:`solid_angle_rectangle_corner` with signed sides (superposition);
    as used for cube-map texel solid angles. Arrays broadcast.
    """
    def f(x, y):
        return np.arctan2(x * y, np.sqrt(1.0 + x * x + y * y))

    return f(x1, y1) - f(x0, y1) - f(x1, y0) + f(x0, y0)


def solid_angle_cube_face_pixels(res):
    """(res, res) solid angle of each pixel of a 90-degree square perspective camera (sr), rows y, columns x.

    :func:`solid_angle_pixel` over the ``res`` x ``res`` grid of the face plane
    [-1, 1]^2 at unit distance; the six faces of a cube map tile the sphere.
    """
    e = np.linspace(-1.0, 1.0, int(res) + 1)
    return solid_angle_pixel(e[None, :-1], e[None, 1:], e[:-1, None], e[1:, None])


def _real_roots_in(a, b, c, lo, hi):
    """Real roots of a x^2 + b x + c in the open interval (lo, hi)."""
    r = np.roots([a, b, c]) if (a, b) != (0.0, 0.0) else np.array([])
    r = r[np.abs(np.imag(r)) < 1e-14].real if r.size else r
    return [float(x) for x in r if lo < x < hi]


def solid_angle_meter_expectation(radius, center, res, nodes=8):
    """Exact expectation of the cube-map solid-angle meter's estimate of a sphere (sr).

    The meter (``measure: solid_angle`` of :mod:`steradian.compare.validation`)
    sums, over six 90-degree square cameras at the origin with ``res`` x
    ``res`` box-filtered pixels, pixel value x pixel solid angle. A
    box-filtered pixel of a unit-radiance source is, in expectation, the
    fraction of its image-plane area covered by the source's projection (the
    camera samples the film uniformly), so the expectation is

        E = sum over faces and pixels of  coverage(pixel) * solid_angle_pixel(pixel),

    which differs from the solid angle (:func:`solid_angle_sphere`) by a
    footprint bias of second order in the pixel size: a pixel weighs its
    area, not its solid angle. Construction: on the plane z = 1 of a face
    (x, y in [-1, 1]), the direction v = (x, y, 1) sees the sphere of centre
    c when (v . c)^2 >= |v|^2 (|c|^2 - R^2) and v . c > 0 (inside the
    silhouette cone of half-angle asin(R/|c|), [Pharr] section 6.2.3). For
    fixed x this is a quadratic inequality in y, so the covered length of
    each pixel row is exact. In x the covered length is smooth between
    breakpoints: pixel-column edges, the roots in x where the silhouette
    crosses a row edge (a quadratic) and its vertical tangents (a quadratic),
    where it has a square-root endpoint behaviour. Each piece is integrated
    by Gauss-Legendre with ``nodes`` points after the substitution
    x = a + (b - a)(3 t^2 - 2 t^3), which makes such endpoints smooth; the
    result is exact to rounding for the purpose (tests/test_analytic.py checks
    it against brute-force supersampling and by doubling ``nodes``). The sum
    is symmetric under mirroring a face's axes, so only each face's forward
    axis matters. Requires the silhouette to be an ellipse on every face plane.
    """
    c = np.asarray(center, float)
    d2 = float(c @ c)
    k = d2 - float(radius) ** 2
    if k <= 0:
        raise ValueError(f"solid_angle_meter_expectation: the camera (origin) is inside the sphere (R = {radius}, "
                         f"|c| = {np.sqrt(d2)})")
    res = int(res)
    e = np.linspace(-1.0, 1.0, res + 1)
    h = 2.0 / res
    omega = solid_angle_cube_face_pixels(res)  # (rows y, cols x)
    t, w = gauss_legendre(nodes, 0.0, 1.0)
    s, ds = 3 * t * t - 2 * t ** 3, w * 6 * t * (1 - t)  # smoothstep substitution and its weights
    total = 0.0
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (1.0, -1.0):
            cf, cx, cy = sign * c[axis], c[u], c[v]  # the centre in the face frame (forward, x, y)
            # Q(x, y) = (cf + x cx + y cy)^2 - k (1 + x^2 + y^2) >= 0: A y^2 + B(x) y + C(x) >= 0
            A = cy * cy - k
            if A >= 0 or cx * cx - k >= 0:
                raise ValueError("solid_angle_meter_expectation: the silhouette is not an ellipse on a face plane")
            brk = list(e)
            brk += _real_roots_in(cx * cx + A, 2 * cf * cx, cf * cf + A, -1.0, 1.0)  # vertical tangents
            for y0 in e:  # the silhouette crosses the row edge y = y0
                q = cf + y0 * cy
                brk += _real_roots_in(cx * cx - k, 2 * cx * q, q * q - k * (1 + y0 * y0), -1.0, 1.0)
            brk = np.unique(brk)
            a, b = brk[:-1], brk[1:]
            col = np.minimum(((0.5 * (a + b) + 1.0) / h).astype(int), res - 1)
            xs = (a[:, None] + (b - a)[:, None] * s[None, :]).ravel()
            wx = ((b - a)[:, None] * ds[None, :]).ravel()
            p = cf + xs * cx
            B, C = 2.0 * p * cy, p * p - k * (1.0 + xs * xs)
            disc = B * B - 4.0 * A * C
            sq = np.sqrt(np.clip(disc, 0.0, None))
            ylo, yhi = (-B + sq) / (2.0 * A), (-B - sq) / (2.0 * A)  # A < 0: ylo <= yhi
            ok = (disc > 0) & (p + 0.5 * (ylo + yhi) * cy > 0)  # the v . c > 0 nappe (one sign on the chord)
            ylo, yhi = np.where(ok, ylo, 0.0), np.where(ok, yhi, 0.0)
            length = np.clip(np.minimum(yhi[None, :], e[1:, None]) - np.maximum(ylo[None, :], e[:-1, None]), 0.0,
                             None)  # (rows, x nodes): covered length of each row
            per_piece = (length * wx[None, :]).reshape(res, len(a), -1).sum(axis=2)  # (rows, pieces)
            area = np.zeros((res, res))
            np.add.at(area.T, col, per_piece.T)
            total += float(np.sum(area / (h * h) * omega))
    return total

# --- projected solid angles ---------------------------------------------------------------


def projected_solid_angle_cone(half_angle):
    """Projected solid angle of a cone about the surface normal: pi sin^2(theta).

    Source: integral of cos(theta) over the cap, [Pharr] eq. (4.8).
    """
    return np.pi * np.sin(half_angle) ** 2


def projected_solid_angle_disk(radius, distance):
    """Coaxial parallel disk: pi R^2 / (R^2 + h^2).

    Source: pi times the view factor from a differential area to a parallel
    coaxial disk, [Howell] catalogue (planar element to coaxial disk).
    """
    r, h = np.asarray(radius, float), np.asarray(distance, float)
    return np.pi * r * r / (r * r + h * h)


def projected_solid_angle_sphere(radius, distance, cos_theta=1.0):
    """Sphere wholly above the horizon: pi (R/d)^2 cos(theta), theta from the normal to the centre.

    Source: [Howell] catalogue (differential planar element to a sphere), valid while the
    sphere does not cross the receiver's tangent plane (cos theta >= R/d).
    """
    s = np.asarray(radius, float) / np.asarray(distance, float)
    return np.pi * s * s * np.asarray(cos_theta, float)


def projected_solid_angle_polygon(vertices, point, normal):
    """Projected solid angle of a polygon above a receiver (Lambert's contour integral).

    Omega_perp = (1/2) |sum_i beta_i (n . g_i)|, beta_i the angle between the
    unit directions to vertices i and i+1, g_i the unit normal of the plane
    through the point and edge i. Source: [Lambert]; Arvo 1995 eq. (6);
    Baum et al. 1989 eq. (2). The polygon must lie wholly above the
    receiver's tangent plane (no clipping is done). The formula's one home is
    :func:`steradian.lambert.projected_solid_angle_polygon` (also run per lane
    in Dr.Jit by the irradiance estimator's control variate), here in float64.
    """
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    v = [np.asarray(x, float) for x in vertices]
    return float(lambert.projected_solid_angle_polygon(lambert.NUMPY, v, np.asarray(point, float), n, clip=False))


# --- irradiance -------------------------------------------------------------------------


def irradiance_point(intensity, height, offset=0.0):
    """Isotropic point source of intensity I onto a plane: E = I h / d^3, d = sqrt(h^2 + x^2).

    Source: the inverse-square and cosine laws, [Pharr] eq. (4.12) with
    cos(theta) = h/d. ``offset`` is the horizontal distance x of the receiving
    point from the foot of the source. W m^-2 for I in W sr^-1.
    """
    h, x = np.asarray(height, float), np.asarray(offset, float)
    d = np.sqrt(h * h + x * x)
    return np.asarray(intensity, float) * h / d ** 3


def irradiance_point_at(intensity, source, point, normal):
    """Point source at ``source`` onto a receiver (point, normal): E = I max(0, cos) / d^2."""
    v = np.asarray(source, float) - np.asarray(point, float)
    d = np.linalg.norm(v)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return intensity * max(0.0, float(np.dot(n, v)) / d) / d ** 2


def irradiance_warnspot(intensity, exponent, cutoff_angle, height, offset=0.0):
    """Warn spot aimed at nadir onto a plane: E = I0 h^(s+1) / d^(s+3) inside the cone, else 0.

    Source: [Warn] I(theta) = I0 cos^s(theta) for theta <= theta_c; with the
    cosine law at the receiver (cos theta = h/d) E = I0 cos^s(theta) h / d^3.
    ``cutoff_angle`` is the half-angle theta_c from the axis (rad).
    """
    h, x = np.asarray(height, float), np.asarray(offset, float)
    d = np.sqrt(h * h + x * x)
    inside = np.arctan2(x, h) <= cutoff_angle
    return np.where(inside, intensity * h ** (exponent + 1) / d ** (exponent + 3), 0.0)


def irradiance_warnspot_at(intensity, exponent, cutoff_angle, source, axis, point, normal):
    """Warn spot at ``source`` with unit ``axis`` onto a receiver (point, normal).

    E = I0 cos^s(theta) max(0, cos theta_r) / d^2 for theta <= theta_c ([Warn]).
    """
    v = np.asarray(point, float) - np.asarray(source, float)
    d = np.linalg.norm(v)
    w = v / d
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    cos_t = float(np.dot(w, a))
    if cos_t < np.cos(cutoff_angle):
        return 0.0
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return intensity * cos_t ** exponent * max(0.0, -float(np.dot(n, w))) / d ** 2


def irradiance_disk(radiance, radius, height):
    """Lambertian disk (radiance L, radius R) onto a coaxial parallel point at height h.

    E = pi L R^2 / (R^2 + h^2). Source: [Howell] catalogue, view factor
    from a differential area to a parallel coaxial disk, times pi L.
    """
    return np.asarray(radiance, float) * projected_solid_angle_disk(radius, height)


def irradiance_sphere(radiance, radius, distance, cos_theta=1.0):
    """Lambertian sphere onto a point: E = pi L (R/d)^2 cos(theta), sphere above the horizon.

    Source: [Howell] catalogue (planar element to sphere); [Pharr] section 4.1 (a uniform sphere looks like
    a point source of intensity pi R^2 L).
    """
    return np.asarray(radiance, float) * projected_solid_angle_sphere(radius, distance, cos_theta)


def irradiance_polygon(radiance, vertices, point, normal):
    """Lambertian polygon (radiance L) onto a receiver: E = L Omega_perp, Lambert's contour integral.

    E = (L/2) |sum_i beta_i (n . g_i)|; see :func:`projected_solid_angle_polygon`.
    Source: [Lambert]; used for CIE 171:2006 test case 5.5 (area source).
    """
    return radiance * projected_solid_angle_polygon(vertices, point, normal)


def irradiance_rectangle(radiance, center, u, v, point, normal):
    """Lambertian rectangle centre ``center``, half-edge vectors ``u`` and ``v``, onto a receiver.

    A convenience over :func:`irradiance_polygon` for the four corners
    c -u -v, c +u -v, c +u +v, c -u +v.
    """
    c, u, v = (np.asarray(x, float) for x in (center, u, v))
    corners = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
    return irradiance_polygon(radiance, corners, point, normal)


# --- view factors ---------------------------------------------------------------------------


def view_factor_point_rectangle_corner(a, b, c):
    """Differential area to a parallel rectangle a x b, its normal through a corner at distance c.

    F = 1/(2 pi) [A/sqrt(1+A^2) atan(B/sqrt(1+A^2)) + B/sqrt(1+B^2) atan(A/sqrt(1+B^2))],
    A = a/c, B = b/c. Source: [Howell] catalogue case B-3; the form CIE 171:2006 uses for its area-source cases.
    """
    A, B = np.asarray(a, float) / c, np.asarray(b, float) / c
    sa, sb = np.sqrt(1 + A * A), np.sqrt(1 + B * B)
    return (A / sa * np.arctan(B / sa) + B / sb * np.arctan(A / sb)) / (2 * np.pi)


def view_factor_parallel_rectangles(a, b, c):
    """Between two directly opposed parallel rectangles a x b at distance c.

    X = a/c, Y = b/c; F = 2/(pi X Y) { ln sqrt((1+X^2)(1+Y^2)/(1+X^2+Y^2))
    + X sqrt(1+Y^2) atan(X/sqrt(1+Y^2)) + Y sqrt(1+X^2) atan(Y/sqrt(1+X^2))
    - X atan X - Y atan Y }. Source: [Howell] catalogue case C-11.
    """
    X, Y = a / c, b / c
    sx, sy = np.sqrt(1 + X * X), np.sqrt(1 + Y * Y)
    return 2.0 / (np.pi * X * Y) * (
        np.log(np.sqrt((1 + X * X) * (1 + Y * Y) / (1 + X * X + Y * Y)))
        + X * sy * np.arctan(X / sy) + Y * sx * np.arctan(Y / sx) - X * np.arctan(X) - Y * np.arctan(Y))


def view_factor_perpendicular_rectangles(length, width, height):
    """From rectangle 1 (length x width) to rectangle 2 (length x height), perpendicular, sharing the edge ``length``.

    H = h/l, W = w/l; F12 = 1/(pi W) { W atan(1/W) + H atan(1/H)
    - sqrt(H^2+W^2) atan(1/sqrt(H^2+W^2)) + 1/4 ln[ (1+W^2)(1+H^2)/(1+W^2+H^2)
    * (W^2 (1+W^2+H^2) / ((1+W^2)(W^2+H^2)))^(W^2)
    * (H^2 (1+H^2+W^2) / ((1+H^2)(H^2+W^2)))^(H^2) ] }.
    Source: [Howell] catalogue case C-14.
    """
    H, W = height / length, width / length
    hw = H * H + W * W
    log_term = (np.log((1 + W * W) * (1 + H * H) / (1 + hw))
                + W * W * np.log(W * W * (1 + hw) / ((1 + W * W) * hw))
                + H * H * np.log(H * H * (1 + hw) / ((1 + H * H) * hw)))
    return (W * np.arctan(1 / W) + H * np.arctan(1 / H) - np.sqrt(hw) * np.arctan(1 / np.sqrt(hw))
            + 0.25 * log_term) / (np.pi * W)


# --- flux -----------------------------------------------------------------------------------


def flux_point(intensity):
    """Isotropic point source: Phi = 4 pi I (W for I in W sr^-1). Source: [Pharr] section 12.1."""
    return 4.0 * np.pi * np.asarray(intensity, float)


def flux_warnspot(intensity, exponent, cutoff_angle):
    """Warn spot: Phi = 2 pi I0 (1 - cos^(s+1) theta_c) / (s + 1).

    Source: [Warn]; integral of I0 cos^s(theta) over the cone, d omega =
    2 pi sin(theta) d theta.
    """
    s = np.asarray(exponent, float)
    return 2.0 * np.pi * intensity * (1.0 - np.cos(cutoff_angle) ** (s + 1)) / (s + 1)


def flux_uniform_cone(intensity, cutoff_angle):
    """A cone of uniform intensity I: Phi = I 2 pi (1 - cos theta_c) (= I times the cone's solid angle)."""
    return np.asarray(intensity, float) * solid_angle_cone(cutoff_angle)


def flux_lambertian(radiance, area):
    """One-sided Lambertian area source: Phi = pi L A. Source: [Pharr] eq. (4.10) integrated over the hemisphere."""
    return np.pi * np.asarray(radiance, float) * np.asarray(area, float)


# --- interreflection ---------------------------------------------------------------------


def radiance_enclosure(emitted_radiance, reflectance):
    """Closed enclosure, uniform emission Le and diffuse reflectance rho: L = Le / (1 - rho).

    Source: [Goral] - in a closed enclosure every view factor row sums to 1,
    so the radiosity B = E + rho B is uniform; B = E / (1 - rho).
    """
    return np.asarray(emitted_radiance, float) / (1.0 - np.asarray(reflectance, float))


def irradiance_integrating_sphere(flux, area, reflectance):
    """Integrating sphere: total wall irradiance E = Phi / (A (1 - rho)) with a source at the centre.

    Source: [Goebel] eq. (4) without ports; valid for any source position
    for the multiply reflected part and exactly, including the direct
    part, for a source at the centre (E_direct = Phi / A uniform).
    """
    return np.asarray(flux, float) / (np.asarray(area, float) * (1.0 - np.asarray(reflectance, float)))


def radiance_integrating_sphere(flux, radius, reflectance):
    """Wall radiance of an integrating sphere (source at the centre): L = rho Phi / (pi A (1 - rho)), A = 4 pi R^2."""
    e = irradiance_integrating_sphere(flux, 4.0 * np.pi * radius ** 2, reflectance)
    return radiance_lambertian(reflectance, e)


def radiance_white_furnace(environment_radiance, albedo=1.0):
    """White furnace: a convex Lambertian object of albedo rho under uniform radiance L returns rho L.

    Source: a convex object sees only the environment, so L_o = rho/pi *
    integral of L cos = rho L ([Pharr] 4.5.1); with albedo 1 it vanishes.
    """
    return np.asarray(albedo, float) * np.asarray(environment_radiance, float)


def radiance_lambertian(reflectance, irradiance):
    """Lambertian reflection: L = rho E / pi. Source: [Pharr] section 4.5.1 (f = rho / pi)."""
    return np.asarray(reflectance, float) * np.asarray(irradiance, float) / np.pi


def radiance_lambertian_disk(reflectance, radiance, radius, height):
    """A Lambertian plane under a coaxial disk source: L = rho/pi * pi L_s R^2 / (R^2 + h^2)."""
    return radiance_lambertian(reflectance, irradiance_disk(radiance, radius, height))



# --- directional albedo of the BSDF models (white furnace expectations) --------------------
#
# Under uniform environment radiance L a convex object returns L times the
# directional albedo a(theta_i) = integral of f(wi, wo) cos(theta_o) d wo.
# The BRDFs below are written from their papers (not from steradian's
# plugins) and integrated with Gauss-Legendre in (theta_o, phi_o).


def _hemisphere_albedo(brdf, cos_theta_i, n_theta=160, n_phi=160):
    """a = sum f(wi, wo) cos(theta_o) sin(theta_o) dtheta dphi; ``brdf(wi, wo)`` on (..., 3) unit vectors, +z normal."""
    t, wt = gauss_legendre(n_theta, 0.0, 0.5 * np.pi)
    p, wp = gauss_legendre(n_phi, 0.0, 2.0 * np.pi)
    T, P = np.meshgrid(t, p, indexing="ij")
    wo = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
    ci = float(cos_theta_i)
    wi = np.array([np.sqrt(max(0.0, 1 - ci * ci)), 0.0, ci])
    f = brdf(wi, wo)
    return float(np.sum(np.outer(wt, wp) * f * np.cos(T) * np.sin(T)))


def albedo_phong(cos_theta_i, specular_reflectance=1.0, exponent=30.0, diffuse_reflectance=0.0):
    """Directional albedo of the energy-normalized (modified) Phong BRDF, by quadrature.

    f = rho_d/pi + rho_s (n+2)/(2 pi) max(0, wo . R(wi))^n (Lafortune & Willems,
    "Using the modified Phong reflectance model for physically based
    rendering", tech. rep. CW197, KU Leuven 1994, eq. 6). Closed form for
    comparison: rho_d + rho_s cos(theta_i) while the lobe stays above the horizon.
    """
    def brdf(wi, wo):
        r = np.array([-wi[0], -wi[1], wi[2]])
        c = np.clip(wo @ r, 0.0, None)
        return diffuse_reflectance / np.pi + specular_reflectance * (exponent + 2) / (2 * np.pi) * c ** exponent

    return _hemisphere_albedo(brdf, cos_theta_i)


def blinn_normalization(exponent):
    """N(n) = (n+2)(n+4) / (8 pi (2^(-n/2) + n)): albedo rho_s at normal incidence.

    Source: F. Giesen, "Derivation of the normalization factor for
    Blinn-Phong shading", 2009.
    """
    n = np.asarray(exponent, float)
    return (n + 2) * (n + 4) / (8 * np.pi * (2.0 ** (-n / 2) + n))


def albedo_blinn(cos_theta_i, specular_reflectance=1.0, exponent=30.0, diffuse_reflectance=0.0):
    """Directional albedo of the normalized Blinn-Phong BRDF, by quadrature.

    f = rho_d/pi + rho_s N(n) (n . h)^n, h = (wi + wo)/|wi + wo| (Blinn,
    "Models of light reflection for computer synthesized pictures",
    SIGGRAPH 1977; N(n) from :func:`blinn_normalization`).
    """
    nn = blinn_normalization(exponent)

    def brdf(wi, wo):
        h = wo + wi
        h = h / np.linalg.norm(h, axis=-1, keepdims=True)
        return diffuse_reflectance / np.pi + specular_reflectance * nn * np.clip(h[..., 2], 0.0, None) ** exponent

    return _hemisphere_albedo(brdf, cos_theta_i)


def smith_g1_beckmann_walter(cos_theta, alpha):
    """Walter et al.'s rational approximation of Beckmann's Smith G1 (EGSR 2007, eq. 27).

    a = 1/(alpha tan theta); G1 = (3.535 a + 2.181 a^2)/(1 + 2.276 a + 2.577 a^2)
    for a < 1.6, else 1 (error below 0.35 % against the exact erf form).
    """
    c = np.clip(np.asarray(cos_theta, float), 1e-12, 1.0)
    tan = np.sqrt(np.clip(1 - c * c, 0.0, None)) / c
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(tan > 0, 1.0 / (alpha * tan), np.inf)
        rational = (3.535 * a + 2.181 * a * a) / (1 + 2.276 * a + 2.577 * a * a)
    return np.where(a < 1.6, rational, 1.0)


def albedo_cooktorrance_beckmann(cos_theta_i, alpha=0.1, fresnel=1.0):
    """Directional albedo of a Beckmann/Smith microfacet BRDF with constant Fresnel F, by quadrature.

    f = D(h) G1(wi) G1(wo) F / (4 cos_i cos_o), D = exp(-tan^2 theta_h / alpha^2) /
    (pi alpha^2 cos^4 theta_h) (Cook & Torrance 1982; Walter et al. 2007, eqs.
    20, 25, 27). Below 1 by the masking loss only (shadowed light is not
    re-reflected in a single-scattering model).
    """
    def brdf(wi, wo):
        h = wo + wi
        h = h / np.linalg.norm(h, axis=-1, keepdims=True)
        ch = np.clip(h[..., 2], 1e-12, 1.0)
        t2 = (1 - ch * ch) / (ch * ch)
        d = np.exp(-t2 / alpha ** 2) / (np.pi * alpha ** 2 * ch ** 4)
        g = smith_g1_beckmann_walter(wi[2], alpha) * smith_g1_beckmann_walter(wo[..., 2], alpha)
        co = np.clip(wo[..., 2], 1e-12, None)
        return d * g * fresnel / (4 * wi[2] * co)

    return _hemisphere_albedo(brdf, cos_theta_i, 192, 128)


def ortho_window_mean(func, window, res, half_extent, radius=1.0, nodes=6):
    """Mean of ``func(cos theta_i)`` over a pixel window of an orthographic view of a sphere.

    The camera looks at a sphere of ``radius`` centred on its axis; its
    square film of ``res`` pixels spans [-half_extent, half_extent]^2 m;
    ``window`` = [x0, y0, x1, y1] in pixels (end exclusive), wholly inside
    the silhouette. A pixel at (x, y) sees the sphere at cos theta_i =
    sqrt(1 - (x^2 + y^2)/R^2) (orthographic projection). Gauss-Legendre
    with ``nodes`` per axis.
    """
    x0, y0, x1, y1 = window
    to_world = lambda p: (2.0 * p / res - 1.0) * half_extent  # noqa: E731
    ax, bx, ay, by = to_world(x0), to_world(x1), to_world(y0), to_world(y1)
    xs, wxs = gauss_legendre(nodes, ax, bx)
    ys, wys = gauss_legendre(nodes, ay, by)
    total = 0.0
    seen: dict = {}  # a symmetric window repeats radii: evaluate each once
    for x, w1 in zip(xs, wxs):
        for y, w2 in zip(ys, wys):
            key = round(float(x * x + y * y), 14)
            if key not in seen:
                seen[key] = func(np.sqrt(1.0 - key / radius ** 2))
            total += w1 * w2 * seen[key]
    return total / ((bx - ax) * (by - ay))


def ortho_pixel_means(func, window, res, half_extent, radius=1.0, nodes=3, degree=15):
    """Per-pixel means of ``func(cos theta_i)`` over ``window``: the pixel-resolved :func:`ortho_window_mean`.

    Same camera and sphere as :func:`ortho_window_mean`; returns an array of
    shape (y1 - y0, x1 - x0). Each pixel is integrated with ``nodes`` x
    ``nodes`` Gauss-Legendre points; ``func`` (a quadrature itself, costly)
    is evaluated at ``degree + 1`` Chebyshev points over the window's range
    of cos theta_i and interpolated there (spectral accuracy for the smooth
    albedo curves; tests/test_analytic.py checks it against direct evaluation).
    """
    x0, y0, x1, y1 = window
    u, wg = gauss_legendre(nodes, 0.0, 1.0)  # weights sum to 1 per pixel
    step = 2.0 * half_extent / res

    def axis(lo, hi):  # (pixels, nodes) world coordinates
        left = (2.0 * np.arange(lo, hi) / res - 1.0) * half_extent
        return left[:, None] + step * u[None, :], wg

    xs, w = axis(x0, x1)
    ys, _ = axis(y0, y1)
    r2 = ys[:, None, :, None] ** 2 + xs[None, :, None, :] ** 2  # (py, px, ny, nx)
    c = np.sqrt(1.0 - r2 / radius ** 2)
    lo, hi = float(c.min()), float(c.max())
    if hi - lo < 1e-12:
        vals = np.full(c.shape, float(func(0.5 * (lo + hi))))
    else:
        interp = np.polynomial.Chebyshev.interpolate(lambda t: np.array([func(x) for x in t], float), degree,
                                                     domain=[lo, hi])
        vals = interp(c)
    return np.einsum("abij,i,j->ab", vals, w, w)


def with_args(func, *args):
    """The curve ``c -> func(c, *args)`` of cos theta_i alone, e.g. ``with_args(albedo_phong, 1.0, n)``.

    Case files have no lambda (their expressions are parsed by
    :mod:`steradian.compare.validation.expression`): this is how they hand
    :func:`ortho_window_mean` an albedo at fixed BSDF parameters.
    """
    return lambda c: func(c, *args)


#: Functions a case file's ``analytic``/``expected`` expression may call (:mod:`steradian.compare.validation.expression`).
FUNCTIONS = {name: obj for name, obj in globals().items()
             if callable(obj) and not name.startswith("_") and obj.__module__ == __name__}

__all__ = ["FUNCTIONS", *FUNCTIONS]
