"""warnspot: Warn's (1983) [Warn1983] spot light, checked against its closed forms.

Irradiance goes through scene.sample_emitter_direction at surface points (exact
for a delta light: about 1e-7 relative in float32, measured); sampling goes through Mitsuba's chi-square
harness; ptracer-vs-path uses the standard error of independent passes.

References (docs/references.md): [Warn1983] D. R. Warn, "Lighting controls for
synthetic images", SIGGRAPH 1983; [BT709] ITU-R BT.709-6 (luminance weights);
[IEC61966-2-1] IEC 61966-2-1, the sRGB colour space.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import steradian
from steradian.render import render_passes

EPS32 = float(np.finfo(np.float32).eps)
ORIGIN = np.array([0.3, -0.2, 2.0])
TARGET = np.array([0.8, 0.4, 0.0])


def look_at_frame(origin, target, up=(0.0, 0.0, 1.0)):
    """Orthonormal (x, y, z) of a light at ``origin`` aimed at ``target`` (z = axis)."""
    z = np.asarray(target, float) - origin
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    return x, np.cross(z, x), z


def warn_intensity(cos_t, i0, s, cutoff_deg):
    """I(theta) = I0 cos^s(theta) inside the cone, 0 outside (Warn 1983 [Warn1983]), float64."""
    cos_t = np.asarray(cos_t, float)
    inside = cos_t >= math.cos(math.radians(cutoff_deg))
    return np.where(inside, i0 * np.clip(cos_t, 0, None) ** s if s > 0 else i0, 0.0)


def warn_flux(i0, s, cutoff_deg):
    """Phi = 2 pi I0 (1 - cos^(s+1) theta_c)/(s+1) (Warn [Warn1983] lobe integrated over the cone)."""
    c = max(math.cos(math.radians(cutoff_deg)), 0.0) if s > 0 else math.cos(math.radians(cutoff_deg))
    return 2 * math.pi * i0 * (1 - c ** (s + 1)) / (s + 1)


def flat(mi, value):
    """A flat spectrum: uniform in spectral variants, grey RGB (or luminance) otherwise.

    (Mitsuba turns a uniform spectrum into the RGB of illuminant E in RGB variants,
    which is not grey.)"""
    if mi.is_spectral:
        return {"type": "spectrum", "value": value}
    return {"type": "rgb", "value": value}


def spot_dict(mi, i0=5.0, s=3.0, cutoff=30.0, origin=ORIGIN, target=TARGET, **extra):
    d = {"type": "warnspot", "intensity": flat(mi, i0), "exponent": s,
         "cutoff_angle": cutoff,
         "to_world": mi.ScalarTransform4f().look_at(origin=list(origin), target=list(target), up=[0, 0, 1])}
    d.update(extra)
    return d


def floor_scene(mi, light, integrator="direct", res=16, spp=4, sensor=None):
    sensor = sensor or {
        "type": "orthographic",
        "to_world": mi.ScalarTransform4f().look_at(origin=[0.5, 0.2, 3], target=[0.5, 0.2, 0], up=[0, 1, 0])
        @ mi.ScalarTransform4f().scale([1.5, 1.5, 1]),
        "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": spp}}
    return mi.load_dict({"type": "scene", "integrator": {"type": integrator}, "sensor": sensor,
                         "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(10),
                                   "bsdf": {"type": "diffuse", "reflectance": flat(mi, 0.5)}},
                         "light": light})


def irradiance_at(mi, scene, points):
    """E at floor points (normal +z): emitter sample weight times cos(xi); (N, channels)."""
    import drjit as dr

    def one(p):
        si = dr.zeros(mi.SurfaceInteraction3f, len(p)) if dr.is_jit_v(mi.Float) else mi.SurfaceInteraction3f()
        si.p = mi.Point3f(*(p.T.astype(np.float32) if p.ndim == 2 else p.astype(np.float32)))
        si.n = mi.Normal3f(0, 0, 1)
        si.sh_frame = mi.Frame3f(si.n)
        if mi.is_spectral:
            si.wavelengths = mi.UnpolarizedSpectrum(450, 550, 600, 650)
        ds, w = scene.sample_emitter_direction(si, mi.Point2f(0.5, 0.5), True)
        e = w * dr.maximum(ds.d.z, 0.0)
        return np.atleast_2d(np.array(e, dtype=np.float64).T) if p.ndim == 2 else np.array(e, dtype=np.float64)[None, :]

    if dr.is_jit_v(mi.Float):
        return one(points)
    return np.concatenate([one(p) for p in points])


def cone_points(axis_frame, origin, cutoff_deg, offsets_rad, n_phi=6):
    """Floor points (z = 0) seen from the light at theta = cutoff + offset, several azimuths."""
    x, y, z = axis_frame
    pts = []
    for off in offsets_rad:
        th = math.radians(cutoff_deg) + off
        for k in range(n_phi):
            ph = 2 * math.pi * (k + 0.5) / n_phi
            d = math.sin(th) * (math.cos(ph) * x + math.sin(ph) * y) + math.cos(th) * z
            if d[2] < -0.05:
                pts.append(origin + d * (-origin[2] / d[2]))
    return np.array(pts)


def analytic_e(points, origin, frame, i0, s, cutoff, att=(0.0, 0.0, 1.0)):
    """E = I(theta) cos(xi) / (a + b r + c r^2) in float64 for the float32-rounded points."""
    p = points.astype(np.float32).astype(np.float64)
    o = origin.astype(np.float32).astype(np.float64)
    v = p - o
    r = np.linalg.norm(v, axis=1)
    cos_t = (v @ frame[2]) / r
    cos_xi = (o[2] - p[:, 2]) / r
    a, b, c = att
    return warn_intensity(cos_t, i0, s, cutoff) * cos_xi / (a + b * r + c * r * r)


def rel_err(got, ref):
    return np.abs(got - ref[:, None]) / np.maximum(np.abs(ref[:, None]), 1e-30)


@pytest.mark.parametrize("att", [(0.0, 0.0, 1.0), (0.5, 0.3, 1.2)], ids=["inverse_square", "decay"])
def test_irradiance_matches_warn_formula_in_every_variant(mi_any, att):
    mi = mi_any
    i0, s, cutoff = 5.0, 3.0, 30.0
    frame = look_at_frame(ORIGIN, TARGET)
    scene = floor_scene(mi, spot_dict(mi, i0, s, cutoff, attenuation=mi.ScalarVector3f(*att)))
    inside = cone_points(frame, ORIGIN, cutoff, [-0.6, -0.3, -1e-3], n_phi=5)
    outside = cone_points(frame, ORIGIN, cutoff, [1e-3, 0.1], n_phi=5)
    axis_pt = ORIGIN + frame[2] * (-ORIGIN[2] / frame[2][2])
    pts = np.vstack([inside, axis_pt[None]])
    got = irradiance_at(mi, scene, pts)
    ref = analytic_e(pts, ORIGIN, frame, i0, s, cutoff, att)
    assert np.all(ref > 0)
    # float32: ~(s + 6) roundings (cos^s amplifies cos's error s-fold, r^2, cos xi, the
    # transform) of eps each; 4x margin for dr.power's exp2/log2 (measured: ~3 eps)
    tol = 4 * (s + 6) * EPS32
    assert rel_err(got, ref).max() < tol
    # just outside the cutoff: exactly dark
    assert np.all(irradiance_at(mi, scene, outside) == 0)
    # flux() through scene.emitters() (Mitsuba hands back the Python instance), in float64
    assert np.allclose(scene.emitters()[0].flux(), warn_flux(i0, s, cutoff), rtol=1e-12, atol=0)
    # the check can fail: Mitsuba-spot-like cos^(s-1) lobe or a missing cos would be rejected
    wrong = analytic_e(pts, ORIGIN, frame, i0, s - 1, cutoff, att)
    assert rel_err(got, wrong).max() > 100 * tol


def test_eval_direction_agrees_with_sample_direction(mi_rgb):
    import drjit as dr

    mi = mi_rgb
    scene = floor_scene(mi, spot_dict(mi, 5.0, 3.0, 30.0, attenuation=mi.ScalarVector3f(0.2, 0.1, 1.0)))
    pts = cone_points(look_at_frame(ORIGIN, TARGET), ORIGIN, 30.0, [-0.4, -0.1, 0.1], n_phi=6)
    si = dr.zeros(mi.SurfaceInteraction3f, len(pts))
    si.p = mi.Point3f(*pts.T.astype(np.float32))
    si.n = mi.Normal3f(0, 0, 1)
    ds, w = scene.sample_emitter_direction(si, mi.Point2f(0.5, 0.5), False)
    ev = scene.eval_emitter_direction(si, ds)
    w, ev = np.array(w), np.array(ev)
    assert (w > 0).any() and (w == 0).any()
    assert np.array_equal(w, ev)  # the same expression on the same inputs
    assert np.array(scene.pdf_emitter_direction(si, ds)).max() == 0  # a delta light has no density


def test_spectral_sampling_matches_mitsuba_spot():
    """In llvm_ad_spectral, sample_ray draws wavelengths from the intensity spectrum as
    Mitsuba's spot does: a flat-topped spot (beam_width = cutoff) and warnspot with s = 0
    give the same wavelengths and the same weights (spectral weight x 2 pi (1 - cos theta_c))."""
    mi = steradian.set_variant("llvm_ad_spectral")
    t = mi.ScalarTransform4f().look_at(origin=[0, 0, 1], target=[0, 0, 0], up=[0, 1, 0])
    intensity = {"type": "blackbody", "temperature": 3200.0}
    ours = mi.load_dict({"type": "warnspot", "intensity": intensity, "exponent": 0.0, "cutoff_angle": 30.0,
                         "to_world": t})
    theirs = mi.load_dict({"type": "spot", "intensity": intensity, "cutoff_angle": 30.0, "beam_width": 30.0,
                           "to_world": t})
    n = 4096
    rng = np.random.default_rng(3)
    u = rng.random((5, n)).astype(np.float32)
    args = (mi.Float(0.0), mi.Float(u[0]), mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
    (r1, w1), (r2, w2) = ours.sample_ray(*args), theirs.sample_ray(*args)
    wl1, wl2 = np.array(r1.wavelengths), np.array(r2.wavelengths)
    assert np.ptp(wl1) > 300  # really sampled over the visible range, not one fixed set
    assert np.allclose(wl1, wl2, rtol=1e-6)
    # float32: the two compute 2 pi (1 - cos theta_c) and the cone pdf in different orders
    assert np.allclose(np.array(w1), np.array(w2), rtol=64 * EPS32, atol=0)


@pytest.mark.parametrize("variant", ["llvm_ad_rgb", "llvm_ad_spectral"])
def test_sample_ray_directions_pass_chi_square(variant):
    mi = steradian.set_variant(variant)  # spectral: sample_ray also draws wavelengths
    import drjit as dr
    from mitsuba.chi2 import ChiSquareTest, SphericalDomain

    for s, cutoff, should_pass in [(8.0, 50.0, True), (0.0, 120.0, True), (2.0, 150.0, True),
                                  (8.0, 50.0, False)]:
        # aim the lobe at the equator: a lobe on the domain's pole fails for integration reasons
        target = np.array([1.0, 0.3, 0.0])
        em = mi.load_dict(spot_dict(mi, 2.0, s, cutoff, origin=np.zeros(3), target=target))
        axis = target / np.linalg.norm(target)
        s_ref = s if should_pass else s + 1  # the wrong hypothesis: cos^(s+1) normalized

        def sample(u):
            ray, _ = em.sample_ray(0.0, 0.5, mi.Point2f(u.x, u.y), mi.Point2f(0.5, 0.5))
            return ray.d

        def pdf(d):
            cos_t = d.x * axis[0] + d.y * axis[1] + d.z * axis[2]
            norm = warn_flux(1.0, s_ref, cutoff)
            lobe = dr.power(dr.maximum(cos_t, 0), s_ref) if s_ref > 0 else mi.Float(1.0)
            return dr.select(cos_t >= math.cos(math.radians(cutoff)), lobe / norm, 0.0)

        chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample, pdf_func=pdf,
                             sample_dim=2, sample_count=400_000, res=101, ires=8)
        assert chi2.run(quiet=True) == should_pass, chi2.messages  # quiet: no chi2_data.py dump


@pytest.mark.parametrize("variant", ["llvm_ad_rgb", "llvm_ad_mono"])
def test_ray_weight_equals_flux(variant):
    mi = steradian.set_variant(variant)
    import drjit as dr

    i0, s, cutoff = 3.0, 5.0, 40.0
    em = mi.load_dict(spot_dict(mi, i0, s, cutoff))
    n = 10_000
    rng = np.random.default_rng(1)
    u = rng.random((5, n)).astype(np.float32)
    ray, w = em.sample_ray(mi.Float(0.0), mi.Float(u[0]), mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
    w = np.array(w, dtype=np.float64)
    ref = warn_flux(i0, s, cutoff)
    # every ray carries Phi (exact importance sampling): float32 rounding of a few products
    assert np.abs(w.mean(axis=-1) - ref).max() < 16 * EPS32 * ref
    assert np.abs(np.asarray(em.flux()) - ref).max() < 1e-12 * ref  # flux() is float64
    # all rays leave inside the cone
    axis = np.array(look_at_frame(ORIGIN, TARGET)[2])
    cos_t = np.array(dr.dot(ray.d, mi.Vector3f(*(float(a) for a in axis))))
    assert cos_t.min() >= math.cos(math.radians(cutoff)) - 1e-6
    # the check can fail: the plugin's own weights for exponent s + 1 are rejected (before: this
    # compared two closed forms and never touched the plugin)
    wrong = mi.load_dict(spot_dict(mi, i0, s + 1, cutoff))
    w_wrong = np.array(wrong.sample_ray(mi.Float(0.0), mi.Float(u[0]), mi.Point2f(u[1], u[2]),
                                        mi.Point2f(u[3], u[4]))[1], dtype=np.float64)
    assert np.abs(w_wrong.mean(axis=-1) - ref).max() > 100 * 16 * EPS32 * ref


def test_flux_is_reachable_from_scene_emitters(mi_rgb):
    mi = mi_rgb
    scene = floor_scene(mi, spot_dict(mi, 2.0, 0.0, 180.0))
    em = scene.emitters()[0]
    assert np.allclose(em.flux(), 4 * math.pi * 2.0, rtol=1e-12)  # s = 0, 180 deg: isotropic point


@pytest.mark.parametrize("s, cutoff", [(1.0, 120.0), (2.0, 180.0), (1.5, 150.0), (1e-3, 180.0), (0.0, 120.0)])
def test_flux_is_what_is_emitted_beyond_90_degrees(mi_rgb, s, cutoff):
    """For s > 0 a cutoff beyond 90 degrees emits as 90 (front lobe only); flux() agrees
    with the light's emission through both routes the integrators use: the irradiance of
    sample_direction integrated over a sphere around the light (path, direct), and the
    sample_ray weights and directions (ptracer)."""
    import drjit as dr

    mi = mi_rgb
    i0, radius = 2.0, 1.5
    centre = np.array([0.3, -0.2, 1.0])
    # identity rotation: the spot's axis is +z, so I depends on the band of cos(theta) only
    em_dict = {"type": "warnspot", "intensity": flat(mi, i0), "exponent": s, "cutoff_angle": cutoff,
               "to_world": mi.ScalarTransform4f().translate(list(centre))}
    scene = mi.load_dict({"type": "scene", "light": em_dict})
    em = scene.emitters()[0]
    # sphere of radius R around the light, equal-area cells: n bands in cos(theta) x 4 azimuths;
    # Phi = sum over cells of E * dA, E = I cos(xi) / R^2 with the inward normal (cos(xi) = 1)
    n, n_phi = 2000, 4
    cos_t = 1 - 2 * (np.arange(n) + 0.5) / n
    phi = 2 * math.pi * (np.arange(n_phi) + 0.25) / n_phi
    ct, ph = (a.ravel() for a in np.meshgrid(cos_t, phi, indexing="ij"))
    st = np.sqrt(1 - ct * ct)
    d = np.column_stack([st * np.cos(ph), st * np.sin(ph), ct])
    si = dr.zeros(mi.SurfaceInteraction3f, len(d))
    si.p = mi.Point3f(*(centre + radius * d).T.astype(np.float32))
    si.n = mi.Normal3f(*(-d).T.astype(np.float32))
    si.sh_frame = mi.Frame3f(si.n)
    ds, w = scene.sample_emitter_direction(si, mi.Point2f(0.5, 0.5), False)
    e = np.array(w, dtype=np.float64)[0] * np.array(dr.dot(ds.d, si.n), dtype=np.float64)
    emitted = e.sum() * 4 * math.pi * radius ** 2 / len(d)
    flux = float(em.flux()[0])
    # tol derived, not a 2e-5 guess: the midpoint rule's own error, computed exactly in float64 from
    # the closed-form I(theta) on the same bands (<= 3.4e-7 here), plus float32 rounding of E (8 eps)
    band_i = warn_intensity(cos_t, i0, s, cutoff)
    quadrature = abs(band_i.sum() * 4 * math.pi / n - warn_flux(i0, s, cutoff)) / warn_flux(i0, s, cutoff)
    tol = quadrature + 8 * EPS32
    assert abs(emitted - flux) < tol * flux, (emitted, flux)
    assert abs(flux - warn_flux(i0, s, cutoff)) < 1e-12 * flux  # the closed form with c clamped at 0 for s > 0
    # light tracing: every ray carries Phi, and none leaves behind the light when s > 0
    m = 20_000
    u = np.random.default_rng(5).random((5, m)).astype(np.float32)
    ray, wr = em.sample_ray(mi.Float(0.0), mi.Float(u[0]), mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
    wr = np.array(wr, dtype=np.float64)[0]
    assert np.abs(wr - flux).max() < 16 * EPS32 * flux  # float32 rounding of a few products
    rz = np.array(ray.d.z, dtype=np.float64)
    c = math.cos(math.radians(cutoff))
    if s > 0:
        assert rz.min() >= 0
    else:  # the uniform cone reaches behind: a share (0 - c)/(1 - c) of the rays, binomial noise
        share = -c / (1 - c)
        assert abs(np.mean(rz < 0) - share) < 6 * math.sqrt(share * (1 - share) / m)
    # the check can fail: the literal formula with cos(theta_c) < 0 (where it is real) and
    # the two-lobed reading I0 |cos(theta)|^s are far outside it
    two_lobed = 2 * math.pi * i0 * (1 + abs(c) ** (s + 1)) / (s + 1)
    literal = 2 * math.pi * i0 * (1 - c ** (s + 1)) / (s + 1) if float(s).is_integer() else math.nan
    for wrong in (two_lobed, literal):
        if s > 0 and math.isfinite(wrong):
            assert abs(emitted - wrong) > 100 * tol * flux


def blocks(img, k=4):
    """Means over a k x k grid of pixel blocks of an (h, w, c) image."""
    h, w, c = img.shape
    return img.reshape(k, h // k, k, w // k, c).mean(axis=(1, 3))


def persp(mi, res):
    """A perspective view of the lit floor (ptracer needs a sensor it can sample: not orthographic)."""
    return {"type": "perspective", "fov": 50,
            "to_world": mi.ScalarTransform4f().look_at(origin=[0.5, -2.5, 2.5], target=[0.6, 0.3, 0], up=[0, 0, 1]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": 4}}


def test_ptracer_agrees_with_path(mi_rgb):
    mi = mi_rgb
    sensor = persp(mi, 32)
    results = {}
    for integ in ("path", "ptracer"):
        scene = floor_scene(mi, spot_dict(mi, 5.0, 3.0, 30.0), integrator=integ, sensor=sensor)
        # each pass returns 4 x 4 block means, so stderr is that of the block means
        results[integ] = render_passes(
            lambda seed, spp, scene=scene: blocks(np.array(mi.render(scene, seed=seed, spp=spp), dtype=np.float64)),
            spp=16 * 32, passes=16, seed=3, progress=False)
    p, t = results["path"], results["ptracer"]
    se = np.sqrt(p.stderr.astype(np.float64) ** 2 + t.stderr ** 2)
    lit = p.mean > 10 * se
    assert lit.sum() >= 12  # >= 4 lit blocks (x 3 channels)
    z = (p.mean - t.mean)[lit] / se[lit]
    # z of two 16-pass means ~ Student t with ~30 dof: P(|t| > 5.5) = 5e-6 per value, over
    # <= 16 independent blocks (the grey channels agree) a false alarm < 1e-4
    assert np.abs(z).max() < 5.5
    # the check can fail: a light tracer 10 % too bright would be rejected
    assert np.abs((p.mean - 1.1 * t.mean)[lit] / se[lit]).max() > 5.5


def test_traverse_updates_intensity_and_cutoff_without_recompiling(mi_rgb):
    import drjit as dr

    mi = mi_rgb
    i0, s, cutoff = 4.0, 2.0, 30.0
    nadir = np.array([0.5, 0.2, 2.0])
    light = spot_dict(mi, i0, s, cutoff, origin=nadir, target=np.array([0.5, 0.2, 0.0]))
    light["to_world"] = mi.ScalarTransform4f().look_at(origin=list(nadir), target=[0.5, 0.2, 0], up=[0, 1, 0])
    scene = floor_scene(mi, light, res=16, spp=4)
    img0 = np.array(mi.render(scene, seed=7), dtype=np.float64)
    params = mi.traverse(scene)
    params["light.intensity.value"] = 3 * i0
    params["light.cutoff_angle"] = 20.0
    params.update()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        img1 = np.array(mi.render(scene, seed=7), dtype=np.float64)
        hist = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    jit = [h for h in hist if h["type"] == dr.KernelType.JIT]
    assert jit and all(h["cache_hit"] for h in jit)  # opaque parameters: no new kernel
    # the floor footprint of each pixel of the orthographic view (1.5 m half-width, 16 px)
    px = (np.arange(16) + 0.5) / 16 * 3.0 - 1.5
    half = 1.5 / 16
    rho_x = np.abs(px[None, :])
    rho_y = np.abs(px[:, None])
    near = np.hypot(np.maximum(rho_x - half, 0), np.maximum(rho_y - half, 0))
    far = np.hypot(rho_x + half, rho_y + half)
    h = nadir[2]
    inside = np.degrees(np.arctan(far / h)) < 20.0 - 1e-3
    outside = np.degrees(np.arctan(near / h)) > 20.0 + 1e-3
    assert inside.sum() > 10 and outside.sum() > 10
    # same seed, same sample positions: inside the new cone the image scales by exactly 3
    # (float32 rounding of the product: a few eps); outside it is dark
    ratio = img1[inside] / img0[inside]
    assert np.abs(ratio - 3).max() < 8 * EPS32 * 3
    assert np.all(img1[outside] == 0) and img0[outside].sum() > 0  # they were lit before


def test_flat_spectrum_renders_the_rgb_luminance():
    """Per 4 x 4 block of pixels (not only the image mean), a flat spectrum in
    llvm_ad_spectral and a grey intensity in llvm_ad_mono render the luminance of the
    grey RGB render."""
    from steradian.compare.stats import z_bound

    def render(variant):
        mi = steradian.set_variant(variant)
        scene = floor_scene(mi, spot_dict(mi, 5.0, 3.0, 30.0), res=16, spp=16)

        def one(seed, spp):
            img = np.array(mi.render(scene, seed=seed, spp=spp), dtype=np.float64)
            # linear sRGB -> luminance Y (Rec. 709 / sRGB primaries, ITU-R BT.709 [BT709], IEC 61966-2-1 [IEC61966-2-1])
            if img.shape[-1] == 3:
                img = img @ np.array([0.2126, 0.7152, 0.0722])
            else:
                img = img[..., 0]
            return blocks(img[..., None])[..., 0]  # 4 x 4 block means
        return render_passes(one, spp=16 * 8, passes=16, seed=11, progress=False)

    rgb, spectral, mono = render("llvm_ad_rgb"), render("llvm_ad_spectral"), render("llvm_ad_mono")
    # stderr from 16 independent passes each; the 1e-4 relative term covers the 4-digit
    # luminance coefficients
    se = {k: np.hypot(rgb.stderr, o.stderr) + 1e-4 * rgb.mean for k, o in (("spectral", spectral), ("mono", mono))}
    lit = rgb.mean > 10 * se["spectral"]
    assert lit.sum() >= 4 and (~lit).any()  # a few lit blocks, and the cone's edge inside the view
    # two-sample z of 16-pass means: Student t with ~30 dof, Sidak bound for 2 x (lit blocks)
    # checks at a family-wise false-alarm rate of 1e-3
    bound = z_bound(2 * int(lit.sum()), alpha=1e-3, dof=30)
    for name, other in (("spectral", spectral), ("mono", mono)):
        z = (rgb.mean - other.mean)[lit] / se[name][lit]
        assert np.abs(z).max() < bound, (name, z)
        # blocks the RGB render leaves dark are dark in the others too (same cone)
        assert np.all(other.mean[rgb.mean == 0] == 0)
    # the check can fail: a 3 % brighter spectral render would be rejected
    assert np.abs((rgb.mean - 1.03 * spectral.mean)[lit] / se["spectral"][lit]).max() > bound


def test_path_direct_ptracer_render_in_every_variant(mi_any):
    """Each integrator renders the spot in each variant, and they agree on the image mean."""
    mi = mi_any
    scalar = not mi.variant().startswith("llvm")
    res, spp, passes = (8, 6, 8) if scalar else (16, 16, 8)
    means = {}
    for integ in ("path", "direct", "ptracer"):
        scene = floor_scene(mi, spot_dict(mi, 5.0, 2.0, 35.0), integrator=integ, sensor=persp(mi, res))
        r = render_passes(lambda seed, n, scene=scene: np.array([np.array(mi.render(scene, seed=seed, spp=n)).mean()]),
                          spp=spp * passes, passes=passes, seed=5, progress=False)
        assert np.isfinite(r.mean).all() and r.mean[0] > 0
        means[integ] = r
    for integ in ("direct", "ptracer"):
        # image-mean z-test from 8 independent passes each (t with ~14 dof: P(|t| > 6) = 3e-5)
        z = (means[integ].mean[0] - means["path"].mean[0]) / math.hypot(means[integ].stderr[0],
                                                                      means["path"].stderr[0])
        assert abs(z) < 6, (integ, z)


@pytest.mark.parametrize("bad, words", [
    ({"exponent": -1.0}, "exponent"),
    ({"to_world": "scaled"}, "to_world"),
    ({"cutoff_angle": 0.0}, "cutoff_angle"),
    ({"cutoff_angle": 181.0}, "cutoff_angle"),
    ({"attenuation": [0.0, 0.0, 0.0]}, "attenuation"),
    ({"attenuation": [1.0, -0.1, 1.0]}, "attenuation"),
    ({"intensity": {"type": "rgb", "value": [1.0, -2.0, 1.0]}}, "intensity"),
])
def test_bad_input_names_the_parameter(mi_rgb, bad, words):
    mi = mi_rgb
    d = {"type": "warnspot"}
    d.update({k: (mi.ScalarVector3f(*v) if k == "attenuation" else
                  mi.ScalarTransform4f().scale(2.0) if k == "to_world" else v) for k, v in bad.items()})
    with pytest.raises(RuntimeError) as e:
        mi.load_dict(d)
    last = str(e.value).strip().splitlines()[-1]
    assert "warnspot" in last and words in last and ("range" in last or ">=" in last or "rigid" in last)


def test_negative_intensity_through_traverse_is_refused(mi_rgb):
    mi = mi_rgb
    em = mi.load_dict(spot_dict(mi))
    params = mi.traverse(em)
    params["intensity.value"] = mi.Color3f(1.0, -1.0, 1.0)
    with pytest.raises(Exception, match="intensity"):
        params.update()


def test_to_string_and_bbox(mi_rgb):
    mi = mi_rgb
    em = mi.load_dict(spot_dict(mi, 1.0, 2.0, 25.0))
    text = str(em)
    assert text.startswith("WarnSpot[") and "cutoff_angle = 25" in text and "exponent = 2" in text
    ps, w = em.sample_position(0.0, mi.Point2f(0.3, 0.7))
    assert np.allclose(np.array(ps.p).ravel(), ORIGIN, atol=1e-6) and bool(np.all(ps.delta))
    axis = look_at_frame(ORIGIN, TARGET)[2]
    assert np.allclose(np.array(ps.n).ravel(), axis, atol=1e-6) and np.all(np.array(w) == 1)
    bb = em.bbox()
    assert np.allclose(np.array(bb.min), ORIGIN, atol=1e-6) and np.allclose(np.array(bb.max), ORIGIN, atol=1e-6)


def test_flux_per_wavelength_in_spectral_variant():
    mi = steradian.set_variant("llvm_ad_spectral")
    # an irregular spectrum, linear between (400 nm, 1) and (700 nm, 3) W sr^-1 nm^-1
    em = mi.load_dict({"type": "warnspot", "intensity": {"type": "spectrum", "value": [(400, 1.0), (700, 3.0)]},
                       "exponent": 2.0, "cutoff_angle": 50.0})
    got = em.flux([400.0, 550.0, 700.0])
    ref = warn_flux(1.0, 2.0, 50.0) * np.array([1.0, 2.0, 3.0])  # W nm^-1
    # the spectrum is evaluated in float32: a few eps
    assert np.allclose(got, ref, rtol=8 * EPS32, atol=0)
    assert not np.allclose(got, warn_flux(1.0, 2.0, 50.0) * 2.0, rtol=8 * EPS32)  # it does vary


# --- narrow cones and the cone's edge (docs/stability.md, "Warn spot") --------------------------

def _rays(mi, em, n, seed=3):
    u = np.random.default_rng(seed).random((4, n)).astype(np.float32)
    ray, _ = em.sample_ray(0.0, 0.5, mi.Point2f(u[0], u[1]), mi.Point2f(u[2], u[3]))
    return np.asarray(ray.d, np.float64).T, u


def _intensity_seen(mi, em, d):
    """I(theta) in W/sr as the light's own sample_direction returns it, at unit distance along d."""
    import drjit as dr

    it = dr.zeros(mi.Interaction3f, len(d))
    it.p = mi.Point3f(*[mi.Float(np.ascontiguousarray(d[:, i].astype(np.float32))) for i in range(3)])
    ds, value = em.sample_direction(it, mi.Point2f(0.5, 0.5))
    return np.asarray(value[0], np.float64) * np.asarray(ds.dist, np.float64) ** 2


@pytest.mark.parametrize("s", [0.0, 1.0, 1e4])
def test_narrow_cone_rays_stay_inside_and_follow_the_density(mi_rgb, s):
    """A 0.01-degree cone (1 - cos theta_c = 1.5e-8, a quarter of a float32 ulp of 1): every ray the
    light tracer sends is one the light's own intensity counts (2 % were not with a float32 cosine),
    and 1 - cos(theta) of the rays follows the cone's cumulative flux: for s = 0 the fraction
    w / (1 - cos theta_c) is uniform. Kolmogorov-Smirnov at 1e-3 (critical D = 1.95 / sqrt(n))."""
    from steradian.plugins._warps import sample_warn_cone

    mi = mi_rgb
    cutoff = 0.01
    em = mi.load_dict({"type": "warnspot", "exponent": s, "cutoff_angle": cutoff, "intensity": 1.0})
    n = 200_000
    d, u = _rays(mi, em, n)
    assert np.all(_intensity_seen(mi, em, d) > 0)
    w = (d[:, 0] ** 2 + d[:, 1] ** 2) / (1.0 + d[:, 2])  # 1 - cos(theta), float64 from the ray
    wc = 2.0 * math.sin(math.radians(cutoff) / 2) ** 2
    # the cone's cumulative flux, inverted: F(w) = (1 - (1 - w)^(s+1)) / (1 - (1 - wc)^(s+1))
    cdf = lambda x: -np.expm1((s + 1) * np.log1p(-x)) / -math.expm1((s + 1) * math.log1p(-wc))  # noqa: E731
    ks = np.abs(np.sort(cdf(w)) - (np.arange(n) + 0.5) / n).max()
    assert ks < 1.95 / math.sqrt(n), ks
    # the control: the float32-cosine sampler of plugins/_warps.py, same u, fails both checks
    k = -math.expm1((s + 1) * math.log1p(-wc))
    old = np.asarray(sample_warn_cone(mi.Point2f(u[0], u[1]), mi.Float(s), mi.Float(k), mi.Float(1 / (s + 1))),
                     np.float64).T
    w_old = (old[:, 0] ** 2 + old[:, 1] ** 2) / (1.0 + old[:, 2])
    assert np.abs(np.sort(cdf(np.minimum(w_old, wc))) - (np.arange(n) + 0.5) / n).max() > 1.95 / math.sqrt(n)


@pytest.mark.parametrize("s, cutoff", [(10.0, 120.0), (10.0, 180.0), (1.0, 90.0), (1e3, 89.0), (1e4, 90.0)])
def test_rays_at_the_ends_of_u_are_lit(mi_rgb, s, cutoff):
    """Every ray, at u = 0, 2^-24, 0.5 and the largest float32 u < 1, is one the light's own intensity
    sees (I > 0). u = 0 is the axis: with the edge at u = 0 (1 - (1 - u) k, the sense of the plain
    inverse CDF) a sampler's u = 0 sent its ray to the cone's edge, where cos^s is 0 for a sharp lobe,
    and the chi-square harness found it in a cell of expected frequency 0 (s = 1e3 and 1e4, cutoff 89
    to 180 degrees). The largest u stays where cos^s is still a float32 number (77 degrees at s = 10,
    cutoff 120: the lobe's mass beyond is 6e-8, u's last step). Control: the plain sampler's ray at
    u = 0 is on the edge, and for s = 1e3, cutoff 89 degrees, the light reads I = 0 there."""
    from steradian.plugins._warps import sample_warn_cone

    mi = mi_rgb
    em = mi.load_dict({"type": "warnspot", "exponent": s, "cutoff_angle": cutoff, "intensity": 1.0})
    u = np.array([0.0, 2.0 ** -24, 0.5, 1 - 2.0 ** -24], np.float32)
    ray, _ = em.sample_ray(0.0, 0.5, mi.Point2f(u, u), mi.Point2f(0.5, 0.5))
    d = np.asarray(ray.d, np.float64).T
    assert np.all(_intensity_seen(mi, em, d) > 0), (d, _intensity_seen(mi, em, d))
    assert d[0, 2] == 1.0  # u = 0: the axis
    if (s, cutoff) == (1e3, 89.0):
        c = math.cos(math.radians(cutoff))
        k = -math.expm1((s + 1) * math.log1p(c - 1))
        old = np.asarray(sample_warn_cone(mi.Point2f(u, u), mi.Float(s), mi.Float(k), mi.Float(1 / (s + 1))),
                         np.float64).T
        assert old[0, 2] <= c + 1e-6 and _intensity_seen(mi, em, old[:1])[0] == 0.0, old[0]


@pytest.mark.parametrize("variant", ["scalar_rgb", "llvm_ad_rgb"])
def test_bbox_is_the_light_position_in_scalar_and_jit_variants(variant):
    """bbox() once named mi.ScalarBoundingBox3f, which scalar variants lack (AttributeError there)."""
    from steradian import backend

    mi = backend.set_variant(variant)
    e = mi.load_dict({"type": "warnspot", "to_world": mi.ScalarTransform4f().translate([1.0, 2.0, 3.0])})
    box = e.bbox()
    assert [float(box.min[i]) for i in range(3)] == [float(box.max[i]) for i in range(3)] == [1.0, 2.0, 3.0]
