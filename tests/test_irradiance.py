"""The ``irradiance`` integrator: irradiance maps (W m^-2), the ``flux`` AOV
(W per pixel) under an orthographic camera, and ``render --quantity``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from steradian import commands as cli, exr

H_LIGHT = 1.0   # light height above the plane z = 0, m
RES = 8         # pixels per side
HALF = 1.0      # the orthographic view covers [-HALF, HALF]^2 of the plane
PASSES = 16
# Per-pixel z-scores use the standard error from 16 passes (t with 15 dof):
# P(|t| > 5.5) ~ 6e-5 per pixel, so under 0.5 % for 64 pixels.
Z_MAX = 5.5


def _scene(mi, emitter, integrator=None):
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "integrator": integrator or {"type": "irradiance"},
        "sensor": {"type": "orthographic",
                   "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]) @ T().scale([HALF, HALF, 1]),
                   "film": {"type": "hdrfilm", "width": RES, "height": RES, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": 16}},
        "floor": {"type": "rectangle", "to_world": T().scale(3.0), "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}},
        "light": emitter,
    })


def _pixel_average(f, n=8):
    """Average of f(x, y) over each pixel of the map: n x n Gauss-Legendre
    nodes per pixel (f is smooth inside a pixel, the rule is exact to
    ~1e-9 here). Image row 0 is +y (top), column 0 is -x... as Mitsuba's
    orthographic look_at with up = +y, looking down -z: x grows to the left."""
    g, w = np.polynomial.legendre.leggauss(n)
    edges = np.linspace(-HALF, HALF, RES + 1)
    out = np.zeros((RES, RES))
    for i in range(RES):          # rows: y from +HALF down
        y0, y1 = -edges[i + 1], -edges[i]
        ys = 0.5 * (y0 + y1) + 0.5 * (y1 - y0) * g
        for j in range(RES):      # columns: x from +HALF down (camera looks down -z)
            x0, x1 = -edges[j + 1], -edges[j]
            xs = 0.5 * (x0 + x1) + 0.5 * (x1 - x0) * g
            X, Y = np.meshgrid(xs, ys)
            out[i, j] = (np.outer(w, w) * f(X, Y)).sum() / 4.0
    return out


def _render(mi, scene, spp=256, passes=PASSES):
    from steradian.render import render_passes

    def one(seed, n):
        return np.array(mi.render(scene, seed=seed, spp=n), dtype=np.float32)

    return render_passes(one, spp, passes, seed=3, progress=False)


def _zmax(mean, stderr, expected):
    return float(np.max(np.abs(mean - expected) / np.maximum(stderr, 1e-12)))


def test_point_light_map_matches_inverse_square_cosine_law(mi_rgb):
    """E = I h / d^3 (inverse-square cosine law), averaged over each pixel."""
    mi = mi_rgb
    I = 2.0
    scene = _scene(mi, {"type": "point", "position": [0, 0, H_LIGHT], "intensity": {"type": "rgb", "value": I}})
    r = _render(mi, scene)
    E, se = r.mean[..., 0], r.stderr[..., 0]
    expected = _pixel_average(lambda x, y: I * H_LIGHT / (x * x + y * y + H_LIGHT ** 2) ** 1.5)
    assert _zmax(E, se, expected) < Z_MAX
    # The same check rejects a wrong law (no cosine: I / d^2).
    wrong = _pixel_average(lambda x, y: I / (x * x + y * y + H_LIGHT ** 2))
    assert _zmax(E, se, wrong) > 3 * Z_MAX


def test_warnspot_map_matches_warn_form(mi_rgb):
    """Warn spot aimed at nadir: E = I0 h^(s+1) / d^(s+3) inside the cone, 0 outside."""
    mi = mi_rgb
    I0, s, cutoff = 3.0, 4.0, 45.0
    T = mi.ScalarTransform4f
    scene = _scene(mi, {"type": "warnspot", "intensity": {"type": "rgb", "value": I0}, "exponent": s,
                        "cutoff_angle": cutoff,
                        "to_world": T().look_at(origin=[0, 0, H_LIGHT], target=[0, 0, 0], up=[0, 1, 0])})
    r = _render(mi, scene)
    E, se = r.mean[..., 0], r.stderr[..., 0]
    rc = H_LIGHT * math.tan(math.radians(cutoff))

    def warn(x, y):
        d = np.sqrt(x * x + y * y + H_LIGHT ** 2)
        return np.where(np.hypot(x, y) <= rc, I0 * H_LIGHT ** (s + 1) / d ** (s + 3), 0.0)

    expected = _pixel_average(warn)
    # Pixels the cone edge crosses are discontinuous: the quadrature is not exact there.
    inside = _pixel_average(lambda x, y: (np.hypot(x, y) <= rc).astype(float))
    clean = (inside == 0) | (inside == 1)
    assert clean.sum() > RES * RES // 2 and (inside == 0).sum() >= 4
    assert np.all(E[inside == 0] == 0)
    assert _zmax(E[clean], se[clean], expected[clean]) < Z_MAX
    wrong = _pixel_average(lambda x, y: np.where(np.hypot(x, y) <= rc, I0 * H_LIGHT ** s / (x * x + y * y + H_LIGHT ** 2) ** ((s + 2) / 2), 0.0))
    assert _zmax(E[clean], se[clean], wrong[clean]) > 3 * Z_MAX


def test_flux_aov_sums_to_intensity_times_solid_angle(mi_rgb):
    """Sum of the flux AOV over the view = flux through the viewed square
    [-1, 1]^2 = I * Omega, Omega = 4 arcsin(a b / sqrt((a^2 + 4h^2)(b^2 + 4h^2)))
    for an a x b rectangle centred under the point (rectangle solid angle,
    e.g. Mathar 2014, eq. for the centred rectangle)."""
    mi = mi_rgb
    I = 2.0
    scene = _scene(mi, {"type": "point", "position": [0, 0, H_LIGHT], "intensity": {"type": "rgb", "value": I}})
    r = _render(mi, scene, spp=16, passes=8)
    flux = r.mean[..., 3]
    total = flux.sum()
    se = math.sqrt((r.stderr[..., 3] ** 2).sum())  # pixels are independent
    a = 2 * HALF
    omega = 4 * math.asin(a * a / math.sqrt((a * a + 4 * H_LIGHT ** 2) ** 2))
    # 4 sigma: false alarm ~1e-4 (8 passes; the sum over 64 pixels is near normal).
    assert abs(total - I * omega) < 4 * se
    assert se < 0.02 * I * omega
    # And each pixel's flux is E times its area (0.25^2 m^2 here, the view is face-on).
    np.testing.assert_allclose(flux, r.mean[..., 0] * (a / RES) ** 2, rtol=1e-5)


def test_bad_parameter_message_names_it(mi_rgb):
    mi = mi_rgb
    with pytest.raises(Exception, match="interreflections.*0\\.\\.64"):
        mi.load_dict({"type": "irradiance", "interreflections": -1})


SCENE_XML = """<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="2"/></integrator>
  <sensor type="{sensor}">
    <transform name="to_world"><scale x="1" y="1"/><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
  </sensor>
  <emitter type="point" id="lamp"><point name="position" x="0" y="0" z="1"/><rgb name="intensity" value="2"/></emitter>
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
</scene>
"""


def test_render_quantities_in_one_exr(mi_rgb, tmp_path):
    """radiance and irradiance layers of the same camera obey L = rho E / pi
    (Lambertian surface) pixel by pixel, within their standard errors."""
    scene = tmp_path / "plane.xml"
    scene.write_text(SCENE_XML.format(sensor="orthographic"))
    out = tmp_path / "q.exr"
    rc = cli.main(["render", str(scene), "--quantity", "radiance,irradiance,flux", "--spp", "32", "--passes", "8",
                   "-o", str(out), "--no-preview", "--no-progress"])
    assert rc == 0
    f = exr.read(out)
    assert set(f.layers) == {"radiance", "irradiance", "flux", "radiance_stderr", "irradiance_stderr", "flux_stderr",
                             "radiance_stderr_reliable"}  # the heavy-tail flags (steradian.reliability)
    assert f["irradiance"].units == "W m^-2" and f["flux"].units == "W" and f["radiance"].units == "W m^-2 sr^-1"
    assert f.header["quantities"] == ["radiance", "irradiance", "flux"]
    L, E = f["radiance"].data[..., 0], f["irradiance"].data[..., 0]
    se = np.hypot(f["radiance_stderr"].data[..., 0], 0.5 / math.pi * f["irradiance_stderr"].data[..., 0])
    # The two layers are independent estimates (t, 7 dof): |z| < 8 has P < 1e-4 per pixel.
    assert np.max(np.abs(L - 0.5 / math.pi * E) / se) < 8
    assert not np.allclose(L, E / math.pi, atol=4 * se.max())  # a wrong albedo is caught


def test_render_flux_needs_orthographic(mi_rgb, tmp_path, capsys):
    scene = tmp_path / "persp.xml"
    scene.write_text(SCENE_XML.format(sensor="perspective"))
    out = tmp_path / "p.exr"
    rc = cli.main(["render", str(scene), "--quantity", "irradiance,flux", "-o", str(out), "--no-preview"])
    assert rc == 2 and not out.exists()
    assert "orthographic" in capsys.readouterr().err


SPHERE_XML = """<scene version="3.0.0">
  <integrator type="irradiance"><integer name="interreflections" value="1"/></integrator>
  <sensor type="perspective"><float name="fov" value="60"/>
    <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
    <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere"><float name="radius" value="2"/><boolean name="flip_normals" value="true"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
</scene>
"""


def test_scene_irradiance_integrator_keeps_its_parameters(mi_rgb, tmp_path, capsys):
    """A scene whose integrator is ``irradiance`` renders with its own
    parameters: inside a closed emitting sphere (Le = 1, rho = 0.5) one
    interreflection gives E = pi Le (1 + rho) (the series of L = Le / (1 - rho),
    Modest, Radiative Heat Transfer, ch. 5). Without --quantity the scene's
    integrator says what it measures (irradiance; no flux with a perspective
    camera); --quantity radiance is refused."""
    scene = tmp_path / "sphere.xml"
    scene.write_text(SPHERE_XML)
    out = tmp_path / "e.exr"
    rc = cli.main(["render", str(scene), "--quantity", "radiance", "-o", str(out), "--no-preview", "--no-progress"])
    assert rc == 2 and not out.exists() and "--quantity irradiance" in capsys.readouterr().err
    rc = cli.main(["render", str(scene), "--spp", "64", "--passes", "8", "-o", str(out), "--no-preview",
                   "--no-progress"])
    assert rc == 0
    f = exr.read(out)
    assert f.header["quantities"] == ["irradiance"] and "radiance" not in f.layers
    E, se = f["irradiance"].data[..., 0], f["irradiance_stderr"].data[..., 0]
    assert f.header["integrator"] == "IrradianceIntegrator"
    # 16 pixels, t with 7 dof: |t| < 8 has P < 1e-4 per pixel.
    assert _zmax(E, se, math.pi * 1.5) < 8
    assert _zmax(E, se, math.pi * 1.0) > 8  # the default (direct only) is caught


def _sensor(mi, kind, **extra):
    T = mi.ScalarTransform4f
    film = {"type": "hdrfilm", "width": RES, "height": RES // 2, "rfilter": {"type": "box"}}
    return mi.load_dict({"type": kind, "film": film,
                         "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0])
                         @ T().scale([HALF, HALF, 1]), **extra})


def test_ortho_pixel_area_only_for_orthographic_sensors(mi_any):
    """An orthographic view whose RES pixel wide film spans [-HALF, HALF] (a RES x RES/2 film: square pixels)
    has pixels of (2 HALF / RES)^2 m^2, to float32 precision; perspective and thin-lens cameras (rays not
    parallel) and a radiance meter (no projective camera) have none."""
    from steradian.estimators import ortho_pixel_area

    mi = mi_any
    area = ortho_pixel_area(_sensor(mi, "orthographic"))
    assert area == pytest.approx((2 * HALF / RES) ** 2, rel=1e-5)
    assert area != pytest.approx((2 * HALF / RES) ** 2 / 2, rel=1e-5)  # a wrong footprint is caught
    assert ortho_pixel_area(_sensor(mi, "perspective", fov=1.0)) is None
    assert ortho_pixel_area(_sensor(mi, "thinlens", aperture_radius=0.1, fov=10.0)) is None
    meter = mi.load_dict({"type": "radiancemeter", "origin": [0, 0, 5], "direction": [0, 0, -1],
                          "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"}}})
    assert ortho_pixel_area(meter) is None


def test_render_irradiance_scene_writes_flux_with_orthographic_camera(mi_rgb, tmp_path):
    """A scene whose integrator is steradian's irradiance, seen by an orthographic camera: without
    --quantity it writes irradiance and flux (the scene says what it measures); the flux of the
    pixels sums to what they receive: a point light of I = 2 W/sr 1 m above a floor that the camera
    sees 2 x 2 m of: Phi = integral of I h / d^3 dA over the square (exact per sample: delta light),
    compared with the same sum from a radiance scene rendered with --quantity (control)."""
    scene = tmp_path / "irr.xml"
    scene.write_text(SCENE_XML.format(sensor="orthographic").replace(
        '<integrator type="path"><integer name="max_depth" value="2"/></integrator>',
        '<integrator type="irradiance"/>'))
    out = tmp_path / "irr.exr"
    rc = cli.main(["render", str(scene), "--spp", "4", "-o", str(out), "--no-preview", "--no-progress"])
    assert rc == 0
    f = exr.read(out)
    assert f.header["quantities"] == ["irradiance", "flux"] and "radiance" not in f.layers
    plain = tmp_path / "plain.xml"
    plain.write_text(SCENE_XML.format(sensor="orthographic"))
    ref = tmp_path / "ref.exr"
    assert cli.main(["render", str(plain), "--quantity", "irradiance,flux", "--spp", "4", "-o", str(ref),
                     "--no-preview", "--no-progress"]) == 0
    g = exr.read(ref)
    # The same estimator on the same camera and seed: identical to float32 rounding.
    np.testing.assert_allclose(f["flux"].data, g["flux"].data, rtol=1e-6, atol=1e-9)
    assert f["flux"].data.sum() > 0
    # Negative control: the radiance scene renders radiance by default.
    rad = tmp_path / "rad.exr"
    assert cli.main(["render", str(plain), "--spp", "4", "-o", str(rad), "--no-preview", "--no-progress"]) == 0
    assert exr.read(rad).header["quantities"] == ["radiance"]
