"""Mitsuba 3.9.1's [Mitsuba3] own plugin tests, ported to steradian's plugins.

Sources (mitsuba-renderer/mitsuba3): src/bsdfs/tests/test_rough_conductor.py,
test_rough_plastic.py, test_blendbsdf.py, src/emitters/tests/test_spot.py,
test_point.py and the emitter parts of src/render/tests/test_scene.py. Each
test says which original it ports and what changed. The originals' variant
fixtures map to: ``variant_scalar_rgb`` -> scalar_rgb, ``variants_vec_*rgb``
-> llvm_ad_rgb, ``variant_scalar_spectral`` -> scalar_spectral,
``variants_vec_spectral`` -> llvm_ad_spectral, ``variants_all_backends_once``
-> scalar_rgb and llvm_ad_rgb (there is no GPU here).

Tolerances: ``dr.allclose``'s defaults (rtol 1e-5, atol 1e-8), as in the
originals, where both sides are float32 computations of the same formula;
where steradian computes a closed form in float64 and Mitsuba in float32,
the float32 rounding of a few operations (rtol 1e-5) is what is allowed.

References (docs/references.md): [Mitsuba3] Mitsuba 3 renderer, version 3.9.1,
and its tests; [Walter2007] B. Walter et al., "Microfacet models for refraction
through rough surfaces", EGSR 2007; [Warn1983] D. R. Warn, "Lighting controls
for synthetic images", SIGGRAPH 1983.
"""

from __future__ import annotations

import math

import drjit as dr
import numpy as np
import pytest

import steradian
from steradian.plugins import warnspot


def variant(name):
    return steradian.set_variant(name)


def chi2(mi, name, props, wi=None, **kw):
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain
    args = {} if wi is None else {"wi": wi}
    sample_func, pdf_func = BSDFAdapter(name, props, **args)
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func, sample_dim=3, **kw)
    return test.run()


def local_si(mi, wi=(0.0, 0.0, 1.0)):
    si = mi.SurfaceInteraction3f()
    si.t = 0.1
    si.p = [0, 0, 0]
    si.n = [0, 0, 1]
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = list(wi)
    return si


# --- test_rough_conductor.py -> cooktorrance (conductor Fresnel) --------------------------

WI_111 = (1.0 / math.sqrt(3.0),) * 3

ROUGH_CONDUCTOR_CHI2 = [
    # (original test, properties, ChiSquareTest arguments)
    ("test01_chi2_smooth", {"alpha": 0.05}, {"res": 140, "ires": 32}),
    ("test02_chi2_aniso_beckmann_all",
     {"alpha_u": 0.2, "alpha_v": 0.05, "distribution": "beckmann", "sample_visible": False}, {"ires": 16}),
    ("test03_chi2_aniso_beckmann_visible",
     {"alpha_u": 0.2, "alpha_v": 0.05, "distribution": "beckmann", "sample_visible": True}, {"ires": 16, "seed": 2}),
    ("test04_chi2_aniso_ggx_all",
     {"alpha_u": 0.2, "alpha_v": 0.05, "distribution": "ggx", "sample_visible": False}, {"ires": 8}),
    ("test05_chi2_aniso_ggx_visible",
     {"alpha_u": 0.2, "alpha_v": 0.05, "distribution": "ggx", "sample_visible": True}, {"ires": 8}),
]


@pytest.mark.parametrize("original, props, kw", ROUGH_CONDUCTOR_CHI2, ids=[c[0] for c in ROUGH_CONDUCTOR_CHI2])
def test_rough_conductor_chi2(original, props, kw):
    # Port of test_rough_conductor.py test01-05: same parameters, wi = (1,1,1)/sqrt(3),
    # same grid. Changed: type cooktorrance (defaults: eta 0, k 1, a perfect
    # mirror, as roughconductor's) given as a dict instead of XML snippets.
    mi = variant("llvm_ad_rgb")
    assert chi2(mi, "cooktorrance", {"type": "cooktorrance", **props}, wi=mi.ScalarVector3f(*WI_111), **kw)


@pytest.mark.parametrize("plugin", ["cooktorrance", "roughconductor"])
def test_rough_conductor_eval_pdf(plugin):
    # Port of test_rough_conductor.py test06_eval_pdf (scalar_rgb): eval_pdf agrees
    # with eval and pdf at 20 angles. Unchanged but for the plugin; roughconductor
    # kept as the control the port is compared with below.
    mi = variant("scalar_rgb")
    bsdf = mi.load_dict({"type": plugin})
    si, ctx = local_si(mi), mi.BSDFContext()
    for i in range(20):
        theta = i / 19.0 * (dr.pi / 2)
        wo = [dr.sin(theta), 0, dr.cos(theta)]
        v_eval_pdf = bsdf.eval_pdf(ctx, si, wo=wo)
        assert dr.allclose(bsdf.eval(ctx, si, wo=wo)[0], v_eval_pdf[0][0])
        assert dr.allclose(bsdf.pdf(ctx, si, wo=wo), v_eval_pdf[1])


def test_rough_conductor_values_equal_the_builtin():
    # Added to the port: with the same defaults (Beckmann, alpha 0.1, eta 0, k 1,
    # visible-normal sampling) cooktorrance is roughconductor, value and pdf
    # (Walter's [Walter2007] rational Smith G1 as Mitsuba uses; measured here: about 1e-5).
    mi = variant("scalar_rgb")
    ours, theirs = mi.load_dict({"type": "cooktorrance"}), mi.load_dict({"type": "roughconductor"})
    ctx = mi.BSDFContext()
    for theta_i in (0.0, 30.0, 70.0):
        si = local_si(mi, (math.sin(math.radians(theta_i)), 0.0, math.cos(math.radians(theta_i))))
        for i in range(20):
            theta = i / 19.0 * (dr.pi / 2) * 0.98
            wo = [-dr.sin(theta), 0, dr.cos(theta)]
            a, b = ours.eval_pdf(ctx, si, wo), theirs.eval_pdf(ctx, si, wo)
            assert dr.allclose(a[0], b[0], rtol=1e-4, atol=1e-7), (theta_i, i, a, b)
            assert dr.allclose(a[1], b[1], rtol=1e-4, atol=1e-7), (theta_i, i, a, b)


# --- test_rough_plastic.py -> cooktorrance with a Lambertian base -------------------------

@pytest.mark.parametrize("alpha", [0.05, 0.25], ids=["test01_chi2_smooth", "test02_chi2_rough"])
def test_rough_plastic_chi2(alpha):
    # Port of test_rough_plastic.py test01/02: specular 0.7 over diffuse 0.1.
    # Changed: roughplastic's internal-scattering base becomes cooktorrance's
    # Lambertian base with a dielectric Fresnel lobe (the nearest steradian
    # model); test01's res=201, ires=16 kept, test02 the harness defaults.
    mi = variant("llvm_ad_rgb")
    props = {"type": "cooktorrance", "alpha": alpha, "fresnel": "dielectric",
             "specular_reflectance": {"type": "rgb", "value": 0.7},
             "diffuse_reflectance": {"type": "rgb", "value": 0.1}}
    kw = {"ires": 16, "res": 201} if alpha == 0.05 else {}
    assert chi2(mi, "cooktorrance", props, **kw)


def test_rough_plastic_eval_pdf():
    # Port of test_rough_plastic.py test03_eval_pdf (scalar_rgb). Changed: the
    # plugin, with a diffuse base so that both lobes are evaluated.
    # (test04_eval_attribute is not ported: steradian's BSDFs do not implement
    # Mitsuba's eval_attribute.)
    mi = variant("scalar_rgb")
    bsdf = mi.load_dict({"type": "cooktorrance", "fresnel": "dielectric", "diffuse_reflectance": 0.5,
                         "specular_reflectance": 0.5})
    si, ctx = local_si(mi), mi.BSDFContext()
    for i in range(20):
        theta = i / 19.0 * (dr.pi / 2)
        wo = [dr.sin(theta), 0, dr.cos(theta)]
        v_eval_pdf = bsdf.eval_pdf(ctx, si, wo=wo)
        assert dr.allclose(bsdf.eval(ctx, si, wo=wo), v_eval_pdf[0])
        assert dr.allclose(bsdf.pdf(ctx, si, wo=wo), v_eval_pdf[1])


# --- test_blendbsdf.py with steradian BSDFs nested ----------------------------------------

def test_blendbsdf_create():
    # Port of test_blendbsdf.py test01_create (scalar_rgb). Changed: roughconductor
    # -> cooktorrance, and a second case with phong, whose two components
    # (diffuse, glossy) come first in the blend.
    mi = variant("scalar_rgb")
    bsdf = mi.load_dict({"type": "blendbsdf", "nested1": {"type": "cooktorrance"},
                         "nested2": {"type": "diffuse"}, "weight": 0.2})
    assert bsdf.component_count() == 2
    assert bsdf.flags(0) == mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
    assert bsdf.flags(1) == mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
    assert bsdf.flags() == bsdf.flags(0) | bsdf.flags(1)
    bsdf = mi.load_dict({"type": "blendbsdf", "nested1": {"type": "phong"},
                         "nested2": {"type": "diffuse"}, "weight": 0.2})
    assert bsdf.component_count() == 3
    assert bsdf.flags(0) == mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
    assert bsdf.flags(1) == mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide


def _blend_parts(mi, weight=0.2):
    # Changed from the originals' conductor (a delta BSDF) to cooktorrance, which is
    # not zero at wo = wi = +z.
    bsdf_0 = mi.load_dict({"type": "cooktorrance", "alpha": 0.3})
    bsdf_1 = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}})
    blend = mi.load_dict({"type": "blendbsdf", "nested1": bsdf_0, "nested2": bsdf_1, "weight": weight})
    return bsdf_0, bsdf_1, blend


def test_blendbsdf_eval_all_and_components():
    # Port of test_blendbsdf.py test02_eval_all and test03_eval_components (scalar_rgb).
    mi = variant("scalar_rgb")
    weight = 0.2
    bsdf_0, bsdf_1, bsdf = _blend_parts(mi, weight)
    si, ctx, wo = local_si(mi), mi.BSDFContext(), [0, 0, 1]
    expected = (1 - weight) * bsdf_0.eval(ctx, si, wo) + weight * bsdf_1.eval(ctx, si, wo)
    assert dr.allclose(bsdf.eval(ctx, si, wo), expected)
    blend_ctx = mi.BSDFContext()
    blend_ctx.component = 0
    assert dr.allclose(bsdf.eval(blend_ctx, si, wo), (1.0 - weight) * bsdf_0.eval(ctx, si, wo))
    blend_ctx.component = 1
    assert dr.allclose(bsdf.eval(blend_ctx, si, wo), weight * bsdf_1.eval(ctx, si, wo))


@pytest.mark.parametrize("nested", ["phong", "blinn", "cooktorrance"])
def test_blendbsdf_sample_all(nested):
    # Port of test_blendbsdf.py test04_sample_all (scalar_rgb): the blend's sample
    # weight equals eval / pdf at the sampled direction. Changed: plastic -> each
    # steradian BSDF; the wi of the original (+z) and an oblique one.
    mi = variant("scalar_rgb")
    bsdf = mi.load_dict({"type": "blendbsdf", "nested1": {"type": nested},
                         "nested2": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}},
                         "weight": 0.2})
    ctx = mi.BSDFContext()
    for si in (local_si(mi), local_si(mi, (0.6, 0.0, 0.8))):
        for s1, s2 in ((0.1, [0.2, 0.9]), (0.3, [0.4, 0.6]), (0.9, [0.7, 0.3])):
            bs, w = bsdf.sample(ctx, si, s1, s2)
            value, pdf = bsdf.eval_pdf(ctx, si, wo=bs.wo)
            assert dr.allclose(w, value / pdf), (nested, s1, s2)


def test_blendbsdf_sample_components():
    # Port of test_blendbsdf.py test05_sample_components (scalar_rgb). Changed:
    # conductor -> cooktorrance (see _blend_parts).
    mi = variant("scalar_rgb")
    weight = 0.2
    bsdf_0, bsdf_1, bsdf = _blend_parts(mi, weight)
    si, ctx = local_si(mi), mi.BSDFContext()
    for component, nested, scale in ((0, bsdf_0, 1.0 - weight), (1, bsdf_1, weight)):
        blend_ctx = mi.BSDFContext()
        blend_ctx.component = component
        for s1, s2 in ((0.1, [0.5, 0.5]), (0.3, [0.2, 0.7])):
            expected_bs, expected = nested.sample(ctx, si, s1, s2)
            bs, w = bsdf.sample(blend_ctx, si, s1, s2)
            assert dr.allclose(w, scale * expected)
            assert dr.allclose(bs.wo, expected_bs.wo)
            assert dr.allclose(bs.pdf, expected_bs.pdf)


@pytest.mark.parametrize("nested1, nested2", [
    ({"type": "phong"}, {"type": "diffuse"}),
    ({"type": "diffuse"}, {"type": "cooktorrance", "alpha": 0.5}),
    ({"type": "cooktorrance", "alpha": 0.5}, {"type": "roughdielectric", "alpha": 0.5}),
], ids=["test06_like_phong_diffuse", "test07_like_diffuse_cooktorrance", "test08_like_cooktorrance_roughdielectric"])
def test_blendbsdf_chi2(nested1, nested2):
    # Port of test_blendbsdf.py test06-08 (llvm_ad_rgb). Changed: diffuse ->
    # phong in test06, roughdielectric -> cooktorrance in test07,
    # roughconductor -> cooktorrance in test08.
    mi = variant("llvm_ad_rgb")
    assert chi2(mi, "blendbsdf", {"type": "blendbsdf", "nested1": nested1, "nested2": nested2, "weight": 0.2})


# --- test_spot.py -> warnspot ---------------------------------------------------------------

SPECTRA = {
    "d65": {"type": "d65"},
    "regular": {"type": "regular", "wavelength_min": 500.0, "wavelength_max": 600.0, "values": "1, 2"},
}
LOOKATS = [
    [[0, 1, 0, 0], [0, 0, -1, 1], [-1, 0, 0, 0], [0, 0, 0, 1]],  # look_at([0, 1, 0], [0, 0, 0], [1, 0, 0])
    [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1], [0, 0, 0, 1]],  # look_at([0, 0, 1], [0, 0, 0], [0, -1, 0])
]
EXPONENT = 3.0  # Warn's s; Mitsuba's spot has a linear falloff instead (beam_width)


def spot_and_spectrum(mi, lookat, cutoff_angle, s_key):
    spectrum = mi.load_dict(SPECTRA[s_key])
    expanded = spectrum.expand()
    if len(expanded) == 1:
        spectrum = expanded[0]
    emitter = mi.load_dict({"type": "warnspot", "cutoff_angle": cutoff_angle, "exponent": EXPONENT,
                            "to_world": lookat, "intensity": spectrum})
    return emitter, spectrum


def warn_falloff(cos_t, cutoff_deg):
    """I(theta)/I0 = cos^s(theta) inside the cone (Warn 1983 [Warn1983]), in the emitter's frame."""
    return dr.select(cos_t >= math.cos(math.radians(cutoff_deg)), dr.power(dr.maximum(cos_t, 0.0), EXPONENT), 0.0)


@pytest.mark.parametrize("s_key", SPECTRA)
@pytest.mark.parametrize("it_pos", [[2.0, 0.5, 0.0], [1.0, 0.5, -5.0]])
@pytest.mark.parametrize("cutoff_angle", [20, 80])
@pytest.mark.parametrize("lookat", range(len(LOOKATS)))
def test_spot_sample_and_eval_direction(s_key, it_pos, cutoff_angle, lookat):
    # Port of test_spot.py test_sample_direction and test_eval_direction
    # (scalar_spectral), wavelength sample 0.7. Changed: the expected value is
    # Warn's I0 cos^s(theta) / r^2 instead of spot's linear beam_width falloff; the
    # original rounds angles within 1e-3 of the beam edges, which Warn's cos^s
    # does not need (continuous inside the cone); one position of the second
    # lookat lies outside the cone, where both expect 0.
    mi = variant("scalar_spectral")
    lookat_t = mi.ScalarTransform4f(LOOKATS[lookat])
    emitter, spectrum = spot_and_spectrum(mi, lookat_t, cutoff_angle, s_key)
    trafo = mi.Transform4f(emitter.world_transform())
    it = mi.SurfaceInteraction3f()
    it.wavelengths = [0, 0, 0, 0]
    it.p = it_pos
    it.time = 0.3
    it.wavelengths = spectrum.sample_spectrum(it, mi.sample_shifted(0.7))[0]
    d = mi.Vector3f(-it.p + lookat_t.translation())
    dist = dr.norm(d)
    d /= dist
    cos_t = (trafo.inverse() @ (-d))[2]

    ds, res = emitter.sample_direction(it, [0, 0])
    expected = spectrum.eval(it) * warn_falloff(cos_t, cutoff_angle) / (dist ** 2)
    assert ds.time == it.time
    assert ds.pdf == 1.0
    assert ds.delta
    assert dr.allclose(ds.d, d)
    assert dr.allclose(res, expected)
    assert dr.allclose(emitter.eval_direction(it, ds), res)


@pytest.mark.parametrize("s_key", SPECTRA)
@pytest.mark.parametrize("pos_sample", [[0.4, 0.5], [0.1, 0.4]])
@pytest.mark.parametrize("cutoff_angle", [20, 80])
@pytest.mark.parametrize("lookat", range(len(LOOKATS)))
def test_spot_sample_ray(s_key, pos_sample, cutoff_angle, lookat):
    # Port of test_spot.py test_sample_ray (llvm_ad_spectral). Changed: the local
    # direction is Warn's exact cone sampling, cos = (1 - u (1 - c^(s+1)))^(1/(s+1))
    # with u = pos_sample[0] (u = 0 the axis; spot: uniform in the cone), so the weight is the flux
    # factor Phi / I0 (times the wavelength weight) for every ray instead of
    # spec / uniform-cone pdf.
    mi = variant("llvm_ad_spectral")
    lookat_t = mi.ScalarTransform4f(LOOKATS[lookat])
    emitter, spectrum = spot_and_spectrum(mi, lookat_t, cutoff_angle, s_key)
    trafo = mi.Transform4f(emitter.world_transform())
    ray, res = emitter.sample_ray(0.3, 0.7, pos_sample, pos_sample)

    it = dr.zeros(mi.SurfaceInteraction3f)
    wav, spec = spectrum.sample_spectrum(it, mi.sample_shifted(0.7))
    c = math.cos(math.radians(cutoff_angle))
    cos_t = (1 - pos_sample[0] * (1 - c ** (EXPONENT + 1))) ** (1 / (EXPONENT + 1))
    sin_t = math.sqrt(1 - cos_t ** 2)
    phi = 2 * math.pi * pos_sample[1]
    local_dir = mi.Vector3f(math.cos(phi) * sin_t, math.sin(phi) * sin_t, cos_t)
    assert dr.allclose(mi.unpolarized_spectrum(res), spec * warnspot.flux_factor(EXPONENT, cutoff_angle))
    assert dr.allclose(ray.time, 0.3)
    assert dr.all((trafo.inverse() @ ray.d).z >= c - 1e-6)
    assert dr.allclose(ray.wavelengths, wav)
    assert dr.allclose(ray.d, trafo @ local_dir, atol=1e-6)
    assert dr.allclose(ray.o, lookat_t.translation())


@pytest.mark.parametrize("s_key", SPECTRA)
def test_spot_eval_is_zero(s_key):
    # Port of test_spot.py test_eval (llvm_ad_spectral): a delta light cannot be hit.
    mi = variant("llvm_ad_spectral")
    emitter, _ = spot_and_spectrum(mi, mi.ScalarTransform4f(LOOKATS[0]), 20, s_key)
    it = dr.zeros(mi.SurfaceInteraction3f, 3)
    it.wi = [0, 1, 0]
    assert dr.allclose(emitter.eval(it), 0.0)


def test_spot_update_falloff():
    # Port of test_spot.py test_update_falloff (scalar_spectral). Changed: no
    # beam_width (Warn's falloff is cos^s; the exponent is updated instead).
    mi = variant("scalar_spectral")
    emitter, spectrum = spot_and_spectrum(mi, mi.ScalarTransform4f(), 20.0, "d65")
    params = mi.traverse(emitter)
    assert "cutoff_angle" in params and "exponent" in params
    assert dr.allclose(params["cutoff_angle"], 20.0)
    angle = math.radians(25.0)
    it = dr.zeros(mi.SurfaceInteraction3f)
    it.p = [2.0 * math.sin(angle), 0.0, 2.0 * math.cos(angle)]
    it.time = 0.3
    it.wavelengths = spectrum.sample_spectrum(it, mi.sample_shifted(0.7))[0]
    _, res = emitter.sample_direction(it, [0, 0])
    assert dr.allclose(res, 0.0)
    params["cutoff_angle"] = 30.0
    params["exponent"] = 1.0
    params.update()
    assert dr.allclose(params["cutoff_angle"], 30.0)
    _, res = emitter.sample_direction(it, [0, 0])
    assert not dr.allclose(res, 0.0)
    assert dr.allclose(res, spectrum.eval(it) * math.cos(angle) / 4.0)


# --- test_point.py -> attenuatedpoint ------------------------------------------------------

def point_and_spectrum(mi, pos, s_key="d65"):
    emitter = mi.load_dict({"type": "attenuatedpoint", "position": mi.ScalarPoint3f(pos),
                            "intensity": SPECTRA[s_key]})
    spectrum = mi.load_dict(SPECTRA[s_key])
    expanded = spectrum.expand()
    return emitter, (expanded[0] if len(expanded) == 1 else spectrum)


@pytest.mark.parametrize("s_key", SPECTRA)
def test_point_sample_ray(s_key):
    # Port of test_point.py test01_point_sample_ray (llvm_ad_spectral), with the
    # original's Python lists. Changed: the direction is Warn's cone warp at s = 0
    # over the whole sphere, cos(theta) = 1 - 2 u.x, phi = 2 pi u.y (Mitsuba's
    # square_to_uniform_sphere takes z = 1 - 2 u.y, phi = 2 pi u.x): the same
    # uniform distribution, another parametrization, so it is checked against
    # its own formula.
    mi = variant("llvm_ad_spectral")
    pos = [10, -1, 2]
    emitter, spectrum = point_and_spectrum(mi, pos, s_key)
    wavelength_sample = [0.5, 0.33, 0.1]
    dir_sample = [[0.4, 0.5, 0.3], [0.1, 0.4, 0.9]]
    ray, res = emitter.sample_ray(0.5, wavelength_sample, dir_sample, dir_sample)
    it = dr.zeros(mi.SurfaceInteraction3f, 3)
    wav, spec = spectrum.sample_spectrum(it, mi.sample_shifted(wavelength_sample))
    u = np.array(dir_sample)
    z = 1.0 - 2.0 * u[0]
    r = np.sqrt(1.0 - z * z)
    expected_d = mi.Vector3f(r * np.cos(2 * np.pi * u[1]), r * np.sin(2 * np.pi * u[1]), z)
    assert dr.allclose(mi.unpolarized_spectrum(res), spec * 4 * dr.pi)
    assert dr.allclose(ray.time, 0.5)
    assert dr.allclose(ray.wavelengths, wav)
    assert dr.allclose(ray.d, expected_d, atol=1e-6)
    assert dr.allclose(ray.o, mi.Vector3f(pos))


@pytest.mark.parametrize("s_key", SPECTRA)
def test_point_sample_direction(s_key):
    # Port of test_point.py test02_point_sample_direction (scalar_spectral). Unchanged
    # but for the plugin.
    mi = variant("scalar_spectral")
    pos = [10, -1, 2]
    emitter, spectrum = point_and_spectrum(mi, pos, s_key)
    it = mi.SurfaceInteraction3f()
    it.wavelengths = [0, 0, 0, 0]
    it.p = [0.0, -2.0, 4.5]
    it.time = 0.3
    d = -it.p + pos
    dist = dr.norm(d)
    d /= dist
    ds, res = emitter.sample_direction(it, [0.1, 0.5])
    assert ds.time == it.time
    assert ds.pdf == 1.0
    assert ds.delta
    assert dr.allclose(ds.d, d)
    assert dr.allclose(res, spectrum.eval(it) / (dist ** 2))


@pytest.mark.parametrize("s_key", SPECTRA)
def test_point_sample_direction_vec(s_key):
    # Port of test_point.py test03_point_sample_direction_vec (llvm_ad_spectral).
    # Unchanged but for the plugin. (test04_medium_shape_accessors: a Python
    # emitter's get_shape() is None as well; checked here too.)
    mi = variant("llvm_ad_spectral")
    pos = [50, -1, 2]
    emitter, spectrum = point_and_spectrum(mi, pos, s_key)
    it = dr.zeros(mi.SurfaceInteraction3f, 3)
    it.p = [[0.0, 0.0, 0.0], [-2.0, 0.0, -2.0], [4.5, 4.5, 0.0]]
    it.time = [0.3, 0.3, 0.3]
    d = -it.p + pos
    dist = dr.norm(d)
    d /= dist
    ds, res = emitter.sample_direction(it, [0.1, 0.5])
    assert dr.all(ds.time == it.time)
    assert dr.all(ds.pdf == 1.0)
    assert dr.all(ds.delta)
    assert dr.allclose(ds.d, d, atol=1e-3)
    assert dr.all(emitter.pdf_direction(it, ds) == 0)
    spec = spectrum.eval(it) / (dist ** 2)
    assert dr.allclose(res, spec)
    assert dr.allclose(emitter.eval_direction(it, ds), spec)
    assert emitter.get_shape() is None


# --- test_scene.py: emitter sampling weights ---------------------------------------------

def weighted_scene(mi, weights):
    return mi.load_dict({
        "type": "scene",
        "shape": {"type": "sphere", "emitter": {"type": "area", "sampling_weight": weights[0]}},
        "emitter_0": {"type": "attenuatedpoint", "sampling_weight": weights[1]},
        "emitter_1": {"type": "warnspot", "sampling_weight": weights[2]},
    })


@pytest.mark.parametrize("name", ["scalar_rgb", "llvm_ad_rgb"])
@pytest.mark.parametrize("weights", [[1.0, 1.0, 1.0], [1.3, 3.8, 0.0]])
def test_scene_emitter_pdf_and_sampling(name, weights):
    # Port of test_scene.py test05_emitter_pdf and test06_emitter_sampling
    # (variants_all_backends_once). Changed: point -> attenuatedpoint, constant
    # -> warnspot; the weights are also compared with the ones given.
    mi = variant(name)
    scene = weighted_scene(mi, weights)
    got = [emitter.sampling_weight() for emitter in scene.emitters()]
    assert sorted(got) == pytest.approx(sorted(weights), rel=1e-7)  # stored as float32
    pdf = np.array(got) / np.sum(got)
    for i in range(3):
        dr.assert_allclose(scene.pdf_emitter(i), pdf[i])
    index, weight, reused = scene.sample_emitter(0.75)
    ref_index, ref_reused, ref_pmf = mi.DiscreteDistribution(got).sample_reuse_pmf(0.75)
    dr.assert_allclose(index, ref_index)
    dr.assert_allclose(weight, 1.0 / ref_pmf)
    dr.assert_allclose(reused, ref_reused)


@pytest.mark.parametrize("name", ["scalar_rgb", "llvm_ad_rgb"])
def test_scene_emitter_weight_update(name):
    # Port of test_scene.py test07_emitter_weight_update. Changed: point ->
    # attenuatedpoint, constant -> warnspot (directional kept as a built-in).
    mi = variant(name)
    scene = mi.load_dict({
        "type": "scene",
        "emitter_0": {"type": "attenuatedpoint", "sampling_weight": 2.0},
        "emitter_1": {"type": "warnspot", "sampling_weight": 1.0},
        "emitter_2": {"type": "directional", "sampling_weight": 0.5},
    })
    params = mi.traverse(scene)
    params["emitter_0.sampling_weight"] = 0.8
    params["emitter_1.sampling_weight"] = 0.05
    params["emitter_2.sampling_weight"] = 1.2
    params.update()
    weights = [emitter.sampling_weight() for emitter in scene.emitters()]
    assert sorted(weights) == pytest.approx(sorted([0.8, 0.05, 1.2]))
    index, weight, reused = scene.sample_emitter(0.75)
    ref_index, ref_reused, ref_pmf = mi.DiscreteDistribution(weights).sample_reuse_pmf(0.75)
    dr.assert_allclose(index, ref_index)
    dr.assert_allclose(weight, 1.0 / ref_pmf)
    dr.assert_allclose(reused, ref_reused)
    pdf = np.array(weights) / np.sum(weights)
    for i in range(3):
        dr.assert_allclose(scene.pdf_emitter(i), pdf[i])
