"""The bundled scenes of scenes/lights/: each renders, and the absorbing-medium scene
matches Beer-Lambert attenuation E = I(theta) cos(xi) exp(-sigma_t r) / r^2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from steradian import paths
from steradian.render import load_scene, render_passes

SCENES = ["directional", "area", "point", "ambient", "warnspot", "decay", "absorbing_medium"]


@pytest.mark.parametrize("name", SCENES)
def test_scene_renders(mi_rgb, name):
    mi = mi_rgb
    scene = load_scene(paths.scene(f"lights/{name}.xml"), {"res": "16", "spp": "4"})
    img = np.array(mi.render(scene, seed=1))
    assert img.shape[:2] == (16, 16)
    assert np.isfinite(img).all() and img.min() >= 0 and img.mean() > 0


def visibility_fractions(mi, scene, n_pts=40, n_samples=64):
    """Per floor point, the share of the light's emission that is unoccluded.

    Ratio of the emitter-sample weights with and without the shadow test, summed over
    n_samples light samples at each point of an n_pts x n_pts grid on the floor."""
    import drjit as dr

    g = (np.arange(n_pts) + 0.5) / n_pts * 6 - 3
    x, y = np.meshgrid(g, g)
    x = np.repeat(x.ravel(), n_samples)
    y = np.repeat(y.ravel(), n_samples)
    si = dr.zeros(mi.SurfaceInteraction3f, len(x))
    si.p = mi.Point3f(x.astype(np.float32), y.astype(np.float32), 0.0)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    rng = np.random.default_rng(0)
    u = mi.Point2f(*rng.random((2, len(x))).astype(np.float32))
    w = {}
    for vis in (True, False):
        _, weight = scene.sample_emitter_direction(si, u, vis)
        w[vis] = np.array(weight, dtype=np.float64)[1].reshape(-1, n_samples).sum(axis=1)
    return w[True][w[False] > 0] / w[False][w[False] > 0]


def test_area_light_has_penumbra_point_light_does_not(mi_rgb):
    """Soft against hard shadows: a point light is either visible or not from a floor
    point; an area light is partly visible from the points of the penumbra."""
    mi = mi_rgb
    frac = {name: visibility_fractions(mi, load_scene(paths.scene(f"lights/{name}.xml"), {"res": "8", "spp": "1"}))
            for name in ("area", "point")}
    partial = {k: np.mean((v > 0.02) & (v < 0.98)) for k, v in frac.items()}
    assert partial["point"] == 0  # hard: a delta light is all or nothing
    assert np.mean(frac["point"] == 0) > 0.02  # ... and it does cast a shadow
    assert partial["area"] > 0.02, partial  # soft: a band of partial visibility


# --- Beer-Lambert --------------------------------------------------------------------------

I0, S, CUTOFF, RHO, SIGMA = 20.0, 2.0, 35.0, 0.5, 0.4  # as in scenes/lights/absorbing_medium.xml
LIGHT = np.array([0.0, 0.0, 2.5])
AIM = np.array([1.0, 0.0, 0.0])


def beer_lambert_radiance(points, cam_len, sigma, sigma_cam=None):
    """L = (rho/pi) E exp(-sigma cam_len), E = I(theta) cos(xi) exp(-sigma r)/r^2 (Beer-Lambert).

    Lambertian floor L = rho E / pi; sigma_cam (default sigma) is the camera segment's."""
    axis = (AIM - LIGHT) / np.linalg.norm(AIM - LIGHT)
    v = points - LIGHT
    r = np.linalg.norm(v, axis=-1)
    cos_t = (v @ axis) / r
    cos_xi = LIGHT[2] / r  # floor normal +z
    intensity = np.where(cos_t >= math.cos(math.radians(CUTOFF)), I0 * np.clip(cos_t, 0, None) ** S, 0.0)
    e = intensity * cos_xi * np.exp(-sigma * r) / r ** 2
    sigma_cam = sigma if sigma_cam is None else sigma_cam
    return RHO / math.pi * e * np.exp(-sigma_cam * cam_len), cos_t


def test_absorbing_medium_follows_beer_lambert(mi_rgb):
    import drjit as dr

    mi = mi_rgb
    res, nb = 32, 8  # 8 x 8 blocks of 4 x 4 pixels
    scene = load_scene(paths.scene("lights/absorbing_medium.xml"), {"res": str(res), "spp": "64"})

    def blocks(img):
        return img.reshape(nb, res // nb, nb, res // nb, -1).mean(axis=(1, 3))[..., 1]

    result = render_passes(lambda seed, spp: blocks(np.array(mi.render(scene, seed=seed, spp=spp), dtype=np.float64)),
                           spp=16 * 64, passes=16, seed=4, progress=False)
    # The expected block mean: the box filter averages radiance over each pixel, so integrate
    # the closed form over the film with 16 x 16 midpoint samples per pixel. The camera's own
    # ray generation (not the emitter under test) maps film positions to floor points and
    # gives the camera segment length (near_clip included).
    n = res * 16
    g = (np.arange(n) + 0.5) / n
    fx, fy = np.meshgrid(g, g)
    sensor = scene.sensors()[0]
    ray, _ = sensor.sample_ray(mi.Float(0.0), mi.Float(0.5), mi.Point2f(fx.ravel(), fy.ravel()), mi.Point2f(0.5, 0.5))
    dr.eval(ray)
    o = np.array(ray.o, dtype=np.float64).T
    d = np.array(ray.d, dtype=np.float64).T
    t = -o[:, 2] / d[:, 2]
    pts = o + t[:, None] * d

    def expected(sigma, sigma_cam=None):
        lum, cos_t = beer_lambert_radiance(pts, t, sigma, sigma_cam)
        sub = lambda x: x.reshape(nb, n // nb, nb, n // nb).mean(axis=(1, 3))  # noqa: E731
        inside = cos_t >= math.cos(math.radians(CUTOFF))
        return sub(lum), sub(inside.astype(float))

    ref, frac_inside = expected(SIGMA)
    full = frac_inside == 1.0  # blocks wholly inside the cone (no cut-off edge)
    dark = frac_inside == 0.0
    assert full.sum() >= 8 and dark.sum() >= 8
    assert np.all(result.mean[dark] == 0)
    se = result.stderr[full].astype(np.float64)
    z = (result.mean[full] - ref[full]) / se
    # z-test per block, stderr from 16 independent passes: Student t with 15 dof,
    # P(|t| > 6) = 2.4e-5 per block, over <= 64 blocks a false alarm < 2e-3
    assert np.abs(z).max() < 6, z
    # the check can fail: sigma_t 10 % off, or no absorption on the light's path
    for wrong in (expected(1.1 * SIGMA)[0], expected(0.0, SIGMA)[0]):
        assert np.abs((result.mean[full] - wrong[full]) / se).max() > 6
