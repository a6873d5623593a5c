"""The ``cooktorrance`` BSDF plugin: sampling (chi-square), agreement with
Mitsuba's built-ins, energy, reciprocity, robustness, gradients, parameters.

Tolerances:
- float32 comparisons with Mitsuba's C++ plugins: 1e-4 relative, well above the float32
  round-off of these formulas (observed about 2e-6: the same formulas, evaluated in another
  order);
- Monte Carlo: derived from the estimator's standard error, stated per test;
- finite differences: truncation estimated by Richardson (two step sizes)
  plus float32 round-off, stated in the test.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

import steradian
from steradian.plugins import _fresnel, _microfacet, _warps
from steradian.plugins import cooktorrance as ct

EPS32 = 2.0 ** -24  # float32 unit round-off


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def bsdf(mi, **kw):
    return mi.load_dict({"type": "cooktorrance", **kw})


def unit(theta_deg, phi_deg=0.0):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def hemisphere_dirs(n, seed, min_cos=0.0):
    """Uniformly distributed directions with z > min_cos (float32)."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    v[:, 2] = np.abs(v[:, 2])
    v = v[v[:, 2] > min_cos]
    return v.astype(np.float32)


def interaction(mi, wi):
    """A SurfaceInteraction3f (JIT) with local incident directions wi (n x 3)."""
    import drjit as dr
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(np.ascontiguousarray(wi.T))
    if mi.is_spectral:
        si.wavelengths = mi.Spectrum(450.0, 520.0, 610.0, 680.0)
    return si


def arr(x):
    """Mitsuba array -> numpy, channels first (1-D for a Float)."""
    return np.array(x, dtype=np.float64)


def albedo(mi, b, theta, n=1 << 18, seed=0):
    """Directional albedo by the BSDF's own importance sampling: mean and
    standard error of the sample weights, per channel."""
    wi = np.repeat(np.array([unit(theta)], np.float32), n, axis=0)
    si = interaction(mi, wi)
    rng = np.random.default_rng(seed)
    u = rng.random((3, n)).astype(np.float32)
    bs, w = b.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1:]))
    w = np.atleast_2d(arr(w))
    return w.mean(axis=1), w.std(axis=1, ddof=1) / math.sqrt(n)


# ---------------------------------------------------------------------------
# formulas, checked against independent references
# ---------------------------------------------------------------------------

def test_conductor_fresnel_equals_mitsuba_and_reduces_to_dielectric(mi_rgb):
    import drjit as dr
    mi = mi_rgb
    c = mi.Float(np.linspace(0.0, 1.0, 101, dtype=np.float32))
    for eta, k in [(0.2, 3.0), (1.5, 0.0), (2.0, 1.0)]:
        ours = arr(_fresnel.fresnel_conductor(c, mi.Float(eta), mi.Float(k)))
        ref = arr(mi.fresnel_conductor(c, dr.llvm.ad.Complex2f(eta, k)))
        np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-7)
    # k = 0: the conductor formula must give the dielectric Fresnel reflectance
    # (a different code path in Mitsuba); float32, some cancellation: 1e-5.
    ours = arr(_fresnel.fresnel_conductor(c, mi.Float(1.5), mi.Float(0.0)))
    np.testing.assert_allclose(ours, arr(mi.fresnel(c, mi.Float(1.5))[0]), rtol=1e-5, atol=1e-6)


def test_schlick_and_vcavity_closed_forms():
    # Schlick (1994) [Schlick1994]: F(1) = f0, F(0) = 1, F(0.5) = f0 + (1 - f0)/32.
    for f0 in (0.04, 0.5):
        assert _fresnel.fresnel_schlick(1.0, f0) == pytest.approx(f0)
        assert _fresnel.fresnel_schlick(0.0, f0) == pytest.approx(1.0)
        assert _fresnel.fresnel_schlick(0.5, f0) == pytest.approx(f0 + (1 - f0) / 32)
    # V-cavity at normal incidence is 1; the 1982 formula [CookTorrance1982] by hand at one point.
    assert _microfacet.vcavity_g(1.0, 1.0, 1.0, 1.0) == 1.0
    ci, co, ch, vh = 0.2, 0.9, 0.95, 0.5
    assert _microfacet.vcavity_g(ci, co, ch, vh) == pytest.approx(min(1, 2 * ch * co / vh, 2 * ch * ci / vh))


@pytest.mark.parametrize("alpha", [0.05, 0.3, 1.0])
def test_phong_distribution_is_normalized(alpha):
    # Walter et al. (2007) [Walter2007] eq. 4: integral of D(m) cos(theta_m) over the
    # hemisphere = 1. Gauss-Legendre in cos(theta) (the integrand is a
    # polynomial in cos for integer n, smooth otherwise): error < 1e-6.
    n = _microfacet.phong_exponent(alpha)
    x, w = np.polynomial.legendre.leggauss(400)
    c = 0.5 * (x + 1.0)
    d = np.array([_microfacet.phong_d(float((1 - x * x) / (x * x)), n) for x in c])  # tan^2; Python floats: float64
    integral = 2 * math.pi * 0.5 * np.sum(w * d * c)
    assert integral == pytest.approx(1.0, abs=1e-6)


# ---------------------------------------------------------------------------
# agreement with Mitsuba's built-ins
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("distribution", ["beckmann", "ggx"])
@pytest.mark.parametrize("sample_visible", [True, False])
@pytest.mark.parametrize("rough", [{"alpha": 0.3}, {"alpha": 0.05}, {"alpha_u": 0.1, "alpha_v": 0.5}])
def test_matches_roughconductor(mi_rgb, distribution, sample_visible, rough):
    mi = mi_rgb
    common = dict(distribution=distribution, sample_visible=sample_visible,
                  eta={"type": "rgb", "value": [0.2, 0.9, 1.5]}, k={"type": "rgb", "value": [3.9, 2.4, 1.6]}, **rough)
    ours = bsdf(mi, **common)
    ref = mi.load_dict({"type": "roughconductor", **common})
    # zlib.crc32, not hash(): str hashes are salted per process (PYTHONHASHSEED), so the
    # directions (and any failure) changed from run to run.
    _compare_with(mi, ours, ref, seed=zlib.crc32(f"{distribution}-{sample_visible}".encode()) % 1000,
                  pdf_scale=_visible_g1_ratio(mi, distribution, sample_visible, rough),
                  wo_atol=1e-6 if sample_visible else MITSUBA_D_COS_WO_ERROR)


#: Mitsuba's D cos sampler takes sin(theta_m) = sqrt(1 - cos^2) of a float32 cosine: off by up to
#: sqrt(eps32 / 2) = 2.4e-4 (measured 2.4e-4), which the reflection wo = 2 (wi.m) m - wi carries at
#: most four times; cooktorrance's sin = tan cos is exact to float32 (tests/test_bsdf_precision.py,
#: test_d_cos_sampling_keeps_the_sine_of_sharp_normals), so their samples differ by that much.
MITSUBA_D_COS_WO_ERROR = 4.0 * math.sqrt(2.0 ** -24)


def _visible_g1_ratio(mi, distribution, sample_visible, rough):
    """ours / Mitsuba's pdf for wi: Mitsuba's Beckmann visible normals follow the exact G1(wi)
    (Walter et al. 2007, eq. 25, in float64 here) where its pdf uses the rational approximation
    (eq. 27); cooktorrance's pdf is the samples' density (plugins/_microfacet.py, visible_scale).
    None (ratio 1) for GGX or D cos sampling."""
    if distribution != "beckmann" or not sample_visible:
        return None
    from scipy.special import erf
    au, av = rough.get("alpha_u", rough.get("alpha")), rough.get("alpha_v", rough.get("alpha"))
    distr = mi.MicrofacetDistribution(mi.MicrofacetType.Beckmann, au, av, True)

    def ratio(wi):
        a = wi[:, 2] / np.sqrt((au * wi[:, 0]) ** 2 + (av * wi[:, 1]) ** 2)
        exact = 2.0 / (1.0 + erf(a) + np.exp(-a * a) / (a * math.sqrt(math.pi)))
        approx = arr(distr.smith_g1(mi.Vector3f(np.ascontiguousarray(wi.T.astype(np.float32))),
                                    mi.Vector3f(0.0, 0.0, 1.0)))
        return exact / approx
    return ratio


def _compare_with(mi, ours, ref, seed, ctx=None, pdf_ctx=None, check_sample=True, check_pdf=True, pdf_scale=None,
                  wo_atol=1e-6):
    ctx = ctx or mi.BSDFContext()
    pdf_ctx = pdf_ctx or ctx
    wi = hemisphere_dirs(4000, seed, min_cos=1e-3)
    wo = hemisphere_dirs(4000, seed + 1, min_cos=1e-3)[: len(wi)]
    wi = wi[: len(wo)]
    si = interaction(mi, wi)
    o = mi.Vector3f(np.ascontiguousarray(wo.T))
    # 1e-4 relative (the bound stated in the module docstring); values below 1e-30 of the maximum are
    # float32 underflow noise, not model differences.
    scale = pdf_scale(wi.astype(np.float64)) if pdf_scale is not None else 1.0
    pairs = [(ours.eval(ctx, si, o), ref.eval(ctx, si, o))]
    if check_pdf:
        pairs.append((ours.pdf(pdf_ctx, si, o), arr(ref.pdf(pdf_ctx, si, o)) * scale))
    for a, r in pairs:
        a, r = arr(a), arr(r)
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, r, rtol=1e-4, atol=1e-30 * np.abs(r).max())
    if check_sample:
        rng = np.random.default_rng(seed)
        u = mi.Point2f(rng.random((2, len(wi))).astype(np.float32))
        bs_a, w_a = ours.sample(ctx, si, mi.Float(0.5), u)
        bs_r, w_r = ref.sample(ctx, si, mi.Float(0.5), u)
        valid = np.atleast_2d(arr(w_r)).sum(axis=0) > 0
        assert valid.mean() > 0.5
        np.testing.assert_allclose(arr(bs_a.wo)[:, valid], arr(bs_r.wo)[:, valid], atol=wo_atol)
        if wo_atol > 1e-6:
            # the samples differ within Mitsuba's sine error, and so do their weights: the sampler is
            # judged against its own pdf by chi-square instead (test_d_cos_sampling_keeps_the_sine_...)
            return
        np.testing.assert_allclose(arr(w_a), arr(w_r) / scale, rtol=1e-4, atol=1e-7)
        np.testing.assert_allclose(arr(bs_a.pdf)[valid], (arr(bs_r.pdf) * scale)[valid], rtol=1e-4)


def test_measured_conductor_matches_roughconductor_in_every_variant(mi_any):
    mi = mi_any
    kw = dict(material="Au", alpha=0.2, distribution="ggx")
    ours, ref = bsdf(mi, **kw), mi.load_dict({"type": "roughconductor", **kw})
    if mi.variant().startswith("scalar"):
        ctx, si = mi.BSDFContext(), mi.SurfaceInteraction3f()
        for th_i, th_o, phi in [(0, 10, 0), (30, 40, 180), (60, 75, 150), (85, 80, 170)]:
            si.wi = mi.Vector3f(unit(th_i))
            wo = mi.Vector3f(unit(th_o, phi))
            np.testing.assert_allclose(arr(ours.eval(ctx, si, wo)), arr(ref.eval(ctx, si, wo)), rtol=1e-4)
            assert ours.pdf(ctx, si, wo) == pytest.approx(ref.pdf(ctx, si, wo), rel=1e-4)
        return
    _compare_with(mi, ours, ref, seed=7)
    # RGB optical constants and an RGB specular scale, upsampled to spectra in
    # spectral variants the same way as roughconductor's
    kw = dict(alpha=0.3, eta={"type": "rgb", "value": [0.2, 0.9, 1.5]}, k={"type": "rgb", "value": [3.9, 2.4, 1.6]},
              specular_reflectance={"type": "rgb", "value": [0.2, 0.9, 0.5]})
    _compare_with(mi, bsdf(mi, **kw), mi.load_dict({"type": "roughconductor", **kw}), seed=8,
                  pdf_scale=_visible_g1_ratio(mi, "beckmann", True, kw))  # the defaults: Beckmann, visible normals


def test_material_is_spectral_in_spectral_variants():
    """Au's eta and k at given wavelengths equal the measured data file
    (linear interpolation, independent of Mitsuba's roughconductor)."""
    mi = steradian.set_variant("llvm_ad_spectral")
    import drjit as dr
    import os
    b = bsdf(mi, material="Au")
    si = dr.zeros(mi.SurfaceInteraction3f, 1)
    lam = [420.0, 500.0, 580.0, 660.0]
    si.wavelengths = mi.Spectrum(*lam)
    for tex, part in [(b.m_eta_tex, "eta"), (b.m_k_tex, "k")]:
        data = np.loadtxt(os.path.join(os.path.dirname(mi.__file__), "data", "ior", f"Au.{part}.spd"), comments="#")
        expect = np.interp(lam, data[:, 0], data[:, 1])
        np.testing.assert_allclose(arr(tex.eval(si)).ravel(), expect, rtol=1e-5)
    # gold: eta falls and k rises strongly from blue to red
    eta = arr(b.m_eta_tex.eval(si)).ravel()
    assert eta[0] > 3 * eta[-1]


def test_dielectric_fresnel_matches_roughdielectric_reflection(mi_rgb):
    mi = mi_rgb
    for distribution in ("beckmann", "ggx"):
        for sv in (True, False):
            kw = dict(distribution=distribution, alpha=0.25, int_ior=1.5, ext_ior=1.0, sample_visible=sv)
            ours = bsdf(mi, fresnel="dielectric", **kw)
            ref = mi.load_dict({"type": "roughdielectric", **kw})
            # roughdielectric's pdf includes the probability F of choosing
            # reflection unless only its reflection component is enabled.
            refl_only = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, 0)
            # With sample_visible=false it samples D cos with alpha widened by
            # 1.2 - 0.2 sqrt(cos_i) (Walter 2007 [Walter2007], sec. 5.3), a
            # different pdf by design: then only eval is compared.
            _compare_with(mi, ours, ref, seed=11, pdf_ctx=refl_only, check_sample=False, check_pdf=sv,
                          pdf_scale=_visible_g1_ratio(mi, distribution, sv, {"alpha": 0.25}))


# ---------------------------------------------------------------------------
# sampling: chi-square (Mitsuba's harness)
# ---------------------------------------------------------------------------

def _rotated_domain(mi, axis):
    from mitsuba.chi2 import SphericalDomain

    class RotatedDomain(SphericalDomain):
        """SphericalDomain whose equator point (1, 0, 0) is moved to `axis`,
        so that a sharp lobe lies far from the parameterization's poles."""

        def __init__(self):
            self.frame = mi.Frame3f(mi.Vector3f(axis))

        def map_forward(self, p):
            v = SphericalDomain.map_forward(self, p)
            return self.frame.to_world(mi.Vector3f(v.y, v.z, v.x))

        def map_backward(self, v):
            q = self.frame.to_local(v)
            return SphericalDomain.map_backward(self, mi.Vector3f(q.z, q.x, q.y))

    return RotatedDomain()


def chi2(mi, theta, params, pdf_params=None, res=101, ires=None):
    """Run Mitsuba's chi-square test for wi at `theta` degrees; True if the
    sampler's histogram is consistent with the pdf at the 1 % level.

    Soft lobes (alpha >= 0.2) use the standard SphericalDomain (its cos(theta)
    rows follow the horizon where a wide lobe is cut off), ires 6. Sharp
    lobes use a domain rotated to put the mirror direction on its equator and
    ires 16: on the standard domain a lobe at the pole falls in a few cells
    that the integration cannot resolve (a harness limit, not a sampler one).
    """
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain
    wi = unit(theta)
    sample_func, pdf_func = BSDFAdapter("cooktorrance", {"type": "cooktorrance", **params}, wi=wi)
    if pdf_params is not None:
        pdf_func = BSDFAdapter("cooktorrance", {"type": "cooktorrance", **pdf_params}, wi=wi)[1]
    sharp = params.get("alpha", 1.0) < 0.2
    domain = _rotated_domain(mi, [-wi[0], -wi[1], wi[2]]) if sharp else SphericalDomain()
    test = ChiSquareTest(domain=domain, sample_func=sample_func, pdf_func=pdf_func,
                         sample_dim=3, res=res, ires=ires or (16 if sharp else 6))
    ok = test.run(0.01, quiet=True)
    return ok, test.messages


@pytest.mark.parametrize("theta", [0, 45, 80])
@pytest.mark.parametrize("alpha", [0.5, 0.05])
def test_chi2_default_sampler(mi_rgb, theta, alpha):
    ok, msg = chi2(mi_rgb, theta, {"alpha": alpha})
    assert ok, msg


CHI2_CONFIGS = {
    "ggx_visible": {"distribution": "ggx"},
    "beckmann_dcos": {"sample_visible": False},
    "ggx_dcos": {"distribution": "ggx", "sample_visible": False},
    "phong": {"distribution": "blinn"},
    "vcavity_visible": {"masking": "vcavity", "fresnel": "schlick"},
    "mixture": {"masking": "vcavity", "fresnel": "dielectric", "diffuse_reflectance": 0.4,
                "specular_reflectance": 0.6},
}


@pytest.mark.parametrize("config", list(CHI2_CONFIGS))
@pytest.mark.parametrize("theta", [0, 45, 80])
@pytest.mark.parametrize("alpha", [0.5, 0.05])
def test_chi2_other_samplers(mi_rgb, config, theta, alpha):
    ok, msg = chi2(mi_rgb, theta, {"alpha": alpha, **CHI2_CONFIGS[config]})
    assert ok, msg


def test_chi2_sharper_lobe_with_a_finer_grid(mi_rgb):
    # alpha = 0.01: the lobe spans ~1 cell of the 101-row grid; 301 rows
    # resolve it (ad hoc: passes to alpha 0.002 with ires 32; below that the
    # grid, not float32, is the limit).
    ok, msg = chi2(mi_rgb, 45, {"alpha": 0.01}, res=301)
    assert ok, msg


def test_chi2_anisotropic(mi_rgb):
    ok, msg = chi2(mi_rgb, 45, {"alpha_u": 0.2, "alpha_v": 0.6, "distribution": "ggx"})
    assert ok, msg


@pytest.mark.parametrize("theta, params, wrong", [
    (45, {"alpha": 0.05}, {"alpha": 0.06}),                      # roughness 20 % off
    (80, {"alpha": 0.5}, {"alpha": 0.5, "sample_visible": False}),  # D cos pdf for a VNDF sampler
])
def test_chi2_rejects_a_wrong_pdf(mi_rgb, theta, params, wrong):
    # The negative control: the same harness and resolutions reject a pdf
    # that does not belong to the sampler.
    ok, _ = chi2(mi_rgb, theta, params, pdf_params=wrong)
    assert not ok


# ---------------------------------------------------------------------------
# energy, reciprocity, consistency
# ---------------------------------------------------------------------------

ENERGY_CONFIGS = [
    # a perfect mirror (eta = 0, k = 1 gives F = 1): the tightest case
    ({"distribution": "beckmann"}, (0.05, 0.5, 1.0)), ({"distribution": "ggx"}, (0.05, 0.5, 1.0)),
    ({"distribution": "blinn"}, (0.05, 0.3)),  # Beckmann's G1 with Phong's D: see below
    ({"distribution": "blinn", "masking": "vcavity"}, (0.05, 0.5, 1.0)),
    ({"distribution": "beckmann", "masking": "vcavity"}, (0.05, 0.5, 1.0)),
    ({"distribution": "ggx", "masking": "vcavity"}, (0.05, 0.5, 1.0)),
    ({"distribution": "ggx", "sample_visible": False}, (0.05, 0.5, 1.0)),
    ({"fresnel": "dielectric", "diffuse_reflectance": 0.5, "specular_reflectance": 0.5}, (0.05, 0.5, 1.0)),
]


@pytest.mark.parametrize("config", range(len(ENERGY_CONFIGS)))
def test_albedo_never_exceeds_one(mi_rgb, config):
    mi = mi_rgb
    params, alphas = ENERGY_CONFIGS[config]
    for alpha in alphas:
        b = bsdf(mi, alpha=alpha, **params)
        assert getattr(b, "nonphysical", None) is None
        for theta in (0, 30, 60, 80, 89, 89.9):
            mean, se = albedo(mi, b, theta, n=1 << 16)
            # Monte Carlo: the estimate may exceed 1 by at most 3 standard errors.
            assert np.all(mean <= 1.0 + 3 * se), (alpha, theta, mean, se)
            assert np.all(mean >= 0)


def test_albedo_check_catches_energy_gain(mi_rgb):
    # Negative control: a diffuse base given as a texture escapes the
    # constructor's rho_d + rho_s <= 1 check; 0.9 on top of a mirror gains
    # energy and the albedo test above must say so.
    mi = mi_rgb
    b = bsdf(mi, alpha=0.3, diffuse_reflectance={"type": "uniform", "value": 0.9})
    mean, se = albedo(mi, b, 0, n=1 << 16)
    assert np.all(mean > 1.0 + 3 * se)


def test_phong_distribution_with_smith_masking_gains_energy_when_rough(mi_rgb):
    """Walter's (2007, sec. 5.2) [Walter2007] use of Beckmann's G1 for the Phong
    distribution is an approximation: for a mirror at grazing incidence and
    alpha > 0.3 it creates energy, and the material says so."""
    mi = mi_rgb
    b = bsdf(mi, distribution="blinn", alpha=1.0)
    mean, se = albedo(mi, b, 89, n=1 << 16)
    assert np.all(mean > 1.0 + 3 * se)  # measured 1.30 +- 0.005
    assert "gains energy" in b.nonphysical
    assert getattr(bsdf(mi, distribution="blinn", alpha=1.0, masking="vcavity"), "nonphysical", None) is None


@pytest.mark.parametrize("params", [{"alpha": 0.3}, {"alpha": 0.05, "distribution": "ggx"},
                                    {"alpha": 0.2, "distribution": "blinn", "masking": "vcavity"},
                                    {"alpha": 0.5, "fresnel": "dielectric", "diffuse_reflectance": 0.5,
                                     "specular_reflectance": 0.5},
                                    {"alpha_u": 0.05, "alpha_v": 0.3, "sample_visible": False}])
def test_mean_sample_weight_equals_albedo(mi_rgb, params):
    """The importance-sampled albedo (mean of f cos / pdf) equals the albedo
    from an independent estimator: eval() integrated with uniform hemisphere
    directions (soft lobes) or with the other microfacet sampler (sharp
    lobes, whose uniform estimate would be too noisy)."""
    mi = mi_rgb
    b = bsdf(mi, **params)
    n = 1 << 18
    for theta in (10, 60, 85):
        m1, s1 = albedo(mi, b, theta, n=n, seed=1)
        rng = np.random.default_rng(2)
        sharp = min(params.get("alpha", 1), params.get("alpha_u", 1), params.get("alpha_v", 1)) < 0.2
        if sharp:
            other = bsdf(mi, **{**params, "sample_visible": not params.get("sample_visible", True)})
            m2, s2 = albedo(mi, other, theta, n=n, seed=2)
        else:
            wi = np.repeat(np.array([unit(theta)], np.float32), n, axis=0)
            wo = mi.warp.square_to_uniform_hemisphere(mi.Point2f(rng.random((2, n)).astype(np.float32)))
            val = np.atleast_2d(arr(b.eval(mi.BSDFContext(), interaction(mi, wi), wo))) * (2 * math.pi)
            m2, s2 = val.mean(axis=1), val.std(axis=1, ddof=1) / math.sqrt(n)
        # two independent unbiased estimates: |difference| <= 4 combined sigma
        assert np.all(np.abs(m1 - m2) <= 4 * np.hypot(s1, s2)), (theta, m1, m2, s1, s2)


RECIPROCITY_CONFIGS = [{"distribution": d, "masking": m, "fresnel": f, "alpha": 0.3}
                       for d in _microfacet.DISTRIBUTIONS for m in _microfacet.MASKINGS for f in ct.FRESNELS] + \
                      [{"alpha_u": 0.1, "alpha_v": 0.4, "diffuse_reflectance": 0.3, "specular_reflectance": 0.7}]


def test_reciprocity(mi_rgb):
    mi = mi_rgb
    ctx = mi.BSDFContext()
    wi = hemisphere_dirs(3000, 3, min_cos=0.02)
    wo = hemisphere_dirs(3000, 4, min_cos=0.02)
    n = min(len(wi), len(wo))
    wi, wo = wi[:n], wo[:n]

    def f(b, a, c):  # BRDF value f(a -> c) = eval / cos(theta_c)
        return np.atleast_2d(arr(b.eval(ctx, interaction(mi, a), mi.Vector3f(np.ascontiguousarray(c.T))))) / c[:, 2]

    for params in RECIPROCITY_CONFIGS:
        b = bsdf(mi, **params)
        fwd, bwd = f(b, wi, wo), f(b, wo, wi)
        # float32: the two evaluations round differently (half vector,
        # 1/cos): 1e-5 relative is ~100 ulp.
        np.testing.assert_allclose(fwd, bwd, rtol=1e-5, atol=1e-6 * fwd.max(), err_msg=str(params))
    # negative control: eval itself (f cos_o) is not symmetric, and the check sees it
    b = bsdf(mi, alpha=0.3)
    e1 = np.atleast_2d(arr(b.eval(ctx, interaction(mi, wi), mi.Vector3f(np.ascontiguousarray(wo.T)))))
    e2 = np.atleast_2d(arr(b.eval(ctx, interaction(mi, wo), mi.Vector3f(np.ascontiguousarray(wi.T)))))
    assert not np.allclose(e1, e2, rtol=1e-5, atol=1e-6 * e1.max())


def test_eval_pdf_equals_eval_and_pdf(mi_rgb):
    mi = mi_rgb
    ctx = mi.BSDFContext()
    wi, wo = hemisphere_dirs(2000, 5), hemisphere_dirs(2000, 6)
    n = min(len(wi), len(wo))
    si, o = interaction(mi, wi[:n]), mi.Vector3f(np.ascontiguousarray(wo[:n].T))
    for params in RECIPROCITY_CONFIGS[::3] + [{"diffuse_reflectance": 0.2, "specular_reflectance": 0.5}]:
        b = bsdf(mi, **params)
        v, p = b.eval_pdf(ctx, si, o)
        # the same float32 expressions, possibly fused differently: 1e-6 rel.
        np.testing.assert_allclose(arr(v), arr(b.eval(ctx, si, o)), rtol=1e-6, atol=1e-30)
        np.testing.assert_allclose(arr(p), arr(b.pdf(ctx, si, o)), rtol=1e-6, atol=1e-30)
        # the sample's pdf is the pdf of its direction
        rng = np.random.default_rng(0)
        u = rng.random((3, n)).astype(np.float32)
        bs, w = b.sample(ctx, si, mi.Float(u[0]), mi.Point2f(u[1:]))
        ok = arr(bs.pdf) > 0
        # float32: pdf(wo) recomputes h = normalize(wi + wo) from wo =
        # reflect(wi, m); their few-ulp rounding is amplified by 1/(wi.h) near
        # grazing: 1e-4 relative for 99.9 % of samples, 1e-3 for all.
        for a, r in [(arr(bs.pdf)[ok], arr(b.pdf(ctx, si, bs.wo))[ok]),
                     # the weight is eval / pdf
                     (np.atleast_2d(arr(w))[:, ok], np.atleast_2d(arr(b.eval(ctx, si, bs.wo)))[:, ok] / arr(bs.pdf)[ok])]:
            rel = np.abs(a - r) / np.maximum(np.abs(r), 1e-6)
            assert np.quantile(rel, 0.999) <= 1e-4 and rel.max() <= 1e-3, (params, rel.max())


EXTREME = [{"alpha": 1e-4}, {"alpha": 0.0}, {"alpha": 1.0}, {"alpha": 3.0}, {"alpha": 3.0, "distribution": "ggx"},
           {"alpha": 1e-4, "distribution": "ggx"}, {"alpha": 1e-4, "distribution": "blinn"},
           {"alpha": 1.0, "distribution": "blinn"}, {"alpha": 1e-4, "masking": "vcavity"},
           {"alpha_u": 1e-4, "alpha_v": 2.0}, {"alpha": 1e-3, "sample_visible": False},
           {"alpha": 0.01, "eta": 1e3, "k": 1e3}, {"alpha": 0.3, "fresnel": "dielectric", "int_ior": 1.0001},
           {"alpha": 0.3, "fresnel": "schlick", "f0": 1.0, "diffuse_reflectance": 0.0, "specular_reflectance": 1.0},
           {"alpha": 1e-4, "diffuse_reflectance": 0.5, "specular_reflectance": 0.5, "masking": "vcavity"}]


@pytest.mark.parametrize("params", EXTREME, ids=[str(i) for i in range(len(EXTREME))])
def test_no_nan_inf_or_negative(mi_rgb, params):
    mi = mi_rgb
    ctx = mi.BSDFContext()
    dirs = hemisphere_dirs(4000, 8)
    grazing = np.array([unit(89.9, p) for p in range(0, 360, 15)] + [unit(0)], np.float32)
    wi = np.concatenate([dirs[:1500], grazing, grazing, dirs[1500:1550]])
    wo = np.concatenate([dirs[2000:3500], grazing, grazing[::-1], dirs[3500:3550]])
    wi, wo = wi[: len(wo)], wo[: len(wi)]
    wi[:16] = unit(0)  # normal incidence with the sample square's edges below
    si, o = interaction(mi, wi), mi.Vector3f(np.ascontiguousarray(wo.T))
    b = bsdf(mi, **params)
    rng = np.random.default_rng(1)
    u = rng.random((3, len(wi))).astype(np.float32)
    edges = np.array([0.0, 0.5, 1.0 - 2 ** -24, 2 ** -24], np.float32)
    u[1, :16], u[2, :16] = np.repeat(edges, 4), np.tile(edges, 4)
    bs, w = b.sample(ctx, si, mi.Float(u[0]), mi.Point2f(u[1:]))
    v, p = b.eval_pdf(ctx, si, o)
    for x in (b.eval(ctx, si, o), b.pdf(ctx, si, o), v, p, w, bs.pdf):
        x = arr(x)
        assert np.all(np.isfinite(x)) and np.all(x >= 0), params
    assert np.all(np.isfinite(arr(bs.wo)))
    # from below the surface: black (one-sided, like roughconductor)
    below = wi * np.array([1, 1, -1], np.float32)
    assert np.all(arr(b.eval(ctx, interaction(mi, below), o)) == 0)


# ---------------------------------------------------------------------------
# variants, gradients, traversal
# ---------------------------------------------------------------------------

def test_every_variant_samples_and_evaluates(mi_any):
    mi = mi_any
    b = bsdf(mi, distribution="ggx", alpha=0.3, masking="vcavity", fresnel="dielectric",
             diffuse_reflectance=0.3, specular_reflectance={"type": "rgb", "value": [0.2, 0.5, 0.7]})
    ctx = mi.BSDFContext()
    if mi.variant().startswith("scalar"):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(unit(40))
        for u in [(0.1, 0.2, 0.3), (0.7, 0.5, 0.9), (0.5, 0.99, 0.01)]:
            bs, w = b.sample(ctx, si, u[0], mi.Point2f(u[1], u[2]))
            v, p = b.eval_pdf(ctx, si, bs.wo)
            assert bs.pdf == pytest.approx(p, rel=1e-4)
            np.testing.assert_allclose(arr(w), arr(v) / p, rtol=1e-4)
        return
    mean, se = albedo(mi, b, 40, n=1 << 14)
    assert np.all(np.isfinite(mean)) and np.all(mean > 0) and np.all(mean <= 1 + 3 * se)


def test_scalar_and_llvm_agree():
    vals = {}
    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        mi = steradian.set_variant(variant)
        b = bsdf(mi, distribution="blinn", alpha=0.2, fresnel="schlick", f0=0.3, diffuse_reflectance=0.2,
                 specular_reflectance=0.8)
        out = []
        for th_i, th_o, phi in [(10, 20, 180), (50, 45, 170), (80, 70, 90)]:
            if variant.startswith("scalar"):
                si = mi.SurfaceInteraction3f()
                si.wi = mi.Vector3f(unit(th_i))
            else:
                si = interaction(mi, np.array([unit(th_i)], np.float32))
            wo = mi.Vector3f(unit(th_o, phi))
            out.append(np.concatenate([arr(b.eval(mi.BSDFContext(), si, wo)).ravel(),
                                       [float(np.ravel(arr(b.pdf(mi.BSDFContext(), si, wo)))[0])]]))
        vals[variant] = np.array(out)
    np.testing.assert_allclose(vals["scalar_rgb"], vals["llvm_ad_rgb"], rtol=1e-5)


def test_sample_weight_gradient_is_unbiased(mi_rgb):
    # d(albedo)/d(rho_d) = int cos/pi dw = 1 exactly: the mean AD derivative of the
    # sample weight must be 1 (the lobe choice is detached; attached, it would be biased).
    import drjit as dr
    mi = mi_rgb
    b = bsdf(mi, alpha=0.3, fresnel="dielectric", diffuse_reflectance=0.4, specular_reflectance=0.5)
    params = mi.traverse(b)
    dr.enable_grad(params["diffuse_reflectance.value"])
    params.update()
    n = 1 << 18
    for theta in (0, 60):
        si = interaction(mi, np.repeat(np.array([unit(theta)], np.float32), n, axis=0))
        u = np.random.default_rng(5).random((3, n)).astype(np.float32)
        _, w = b.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1:]))
        dr.forward(params["diffuse_reflectance.value"], dr.ADFlag.ClearInterior)
        g = arr(dr.grad(w[0]))
        se = g.std(ddof=1) / math.sqrt(n)
        # 4 standard errors of the mean derivative.
        assert abs(g.mean() - 1.0) <= 4 * se, (theta, g.mean(), se)


def _gradient_scene(mi):
    # A sphere filling the 8x8 view (no silhouette pixels) lit by a point
    # light: with the `direct` integrator each pixel is a smooth,
    # deterministic function of the BSDF parameters for a fixed seed.
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "direct"},
        "sensor": {"type": "perspective", "fov": 20,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 8, "height": 8, "rfilter": {"type": "box"}}},
        "sphere": {"type": "sphere", "bsdf": {"type": "cooktorrance", "alpha": 0.3, "fresnel": "dielectric",
                                              "diffuse_reflectance": 0.3, "specular_reflectance": 0.5}},
        "light": {"type": "point", "position": [1.0, 1.0, 3.0], "intensity": 10.0}})


@pytest.mark.parametrize("key", ["diffuse_reflectance", "specular_reflectance", "alpha"])
def test_gradient_of_a_pixel_matches_finite_difference(mi_rgb, key):
    import drjit as dr
    mi = mi_rgb
    scene = _gradient_scene(mi)
    params = mi.traverse(scene)
    name = f"sphere.bsdf.{key}.value"
    x0 = float(params[name][0])
    pixel = 3 * (8 * 2 + 5) + 1  # green channel of pixel (5, 2), on the highlight's flank

    def render(x, grad=False):
        xv = mi.Float(x)
        if grad:
            dr.enable_grad(xv)
        params[name] = xv
        params.update()
        img = scene.integrator().render(scene, scene.sensors()[0], seed=3, spp=4)
        value = dr.gather(mi.Float, img.array, pixel)
        if grad:
            dr.backward(value)
            return float(dr.grad(xv)[0])
        return float(value[0])

    ad = render(x0, grad=True)
    h = 0.02 * x0
    d1 = (render(x0 + h) - render(x0 - h)) / (2 * h)
    d2 = (render(x0 + 2 * h) - render(x0 - 2 * h)) / (4 * h)
    value = render(x0)
    # central differences are O(h^2): d1's truncation error ~ |d1 - d2| / 3;
    # float32 round-off of the renders adds ~ 4 ulp * value / h; AD itself ~1e-5 rel.
    tol = abs(d1 - d2) / 3 + 4 * EPS32 * abs(value) / h + 1e-5 * abs(d1)
    assert abs(ad) > 10 * tol  # a real dependence, not noise
    assert abs(ad - d1) <= 3 * tol, (ad, d1, d2, tol)


def _render_and_count_compiles(mi, scene):
    import drjit as dr
    dr.kernel_history()  # clear
    img = mi.render(scene, spp=2, seed=0)
    dr.eval(img)
    dr.sync_thread()
    compiled = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT and not k.get("cache_hit")]
    return np.array(img), len(compiled)


def test_changing_parameters_does_not_recompile(mi_rgb):
    import drjit as dr
    mi = mi_rgb
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "path", "max_depth": 3},
        "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 16, "height": 16},
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0])},
        "sphere": {"type": "sphere", "bsdf": {"type": "cooktorrance", "alpha": 0.3, "fresnel": "dielectric",
                                              "diffuse_reflectance": 0.3, "specular_reflectance": 0.5}},
        "light": {"type": "constant"}})
    params = mi.traverse(scene)
    for key in ("alpha.value", "diffuse_reflectance.value", "specular_reflectance.value", "eta"):
        assert f"sphere.bsdf.{key}" in params
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        img, _ = _render_and_count_compiles(mi, scene)
        # fresh random values: a kernel that baked them in as literals cannot
        # be in the disk cache from an earlier run, so a hit means reuse
        r = np.random.default_rng().random(5)
        for key, value in [("alpha.value", 0.4 + 0.2 * r[0]), ("diffuse_reflectance.value", 0.1 + 0.1 * r[1]),
                           ("specular_reflectance.value", 0.3 + 0.2 * r[2]), ("eta", 1.2 + 0.2 * r[3]),
                           ("eta", 1.6 + 0.2 * r[4])]:
            params[f"sphere.bsdf.{key}"] = value
            params.update()
            new, compiles = _render_and_count_compiles(mi, scene)
            assert compiles == 0, key
            assert not np.allclose(new, img), key  # the change took effect
            img = new
        # negative control: a parameter baked in as a literal does recompile
        # (a fresh random value, so that no earlier run left it in the disk cache)
        shape = [s for s in scene.shapes()][0]
        shape.bsdf().m_eta = mi.Float(1.3 + 0.4 * np.random.default_rng().random())
        _, compiles = _render_and_count_compiles(mi, scene)
        assert compiles > 0
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


# ---------------------------------------------------------------------------
# loading, printing, errors
# ---------------------------------------------------------------------------

def test_loads_from_xml_with_textures(mi_rgb):
    mi = mi_rgb
    scene = mi.load_string("""
    <scene version="3.0.0">
        <sensor type="perspective">
            <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
            <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
        </sensor>
        <integrator type="path"/>
        <emitter type="constant"/>
        <shape type="sphere">
            <bsdf type="cooktorrance">
                <string name="distribution" value="ggx"/>
                <texture type="checkerboard" name="alpha_u">
                    <float name="color0" value="0.05"/><float name="color1" value="0.4"/>
                </texture>
                <float name="alpha_v" value="0.2"/>
                <string name="material" value="Au"/>
                <texture type="checkerboard" name="specular_reflectance"/>
            </bsdf>
        </shape>
    </scene>""")
    b = scene.shapes()[0].bsdf()
    text = str(b)
    assert text.startswith("CookTorrance[") and "distribution = ggx" in text and "material = Au" in text
    assert mi.has_flag(b.flags(), mi.BSDFFlags.Anisotropic)
    img = np.array(mi.render(scene, spp=4))
    assert np.all(np.isfinite(img)) and img.max() > 0


BAD = [
    ({"alpha": -0.1}, "alpha = -0.1 is out of range"),
    ({"alpha": float("inf")}, "alpha = inf is out of range"),
    ({"alpha": float("nan")}, "alpha = nan is out of range"),
    ({"distribution": "blinn", "alpha": 1.5}, r"alpha = 1.5 is out of range; allowed: a finite number in \[0, 1\]"),
    ({"alpha_u": 0.1}, "give both alpha_u and alpha_v"),
    ({"alpha": 0.1, "alpha_u": 0.1, "alpha_v": 0.2}, "either alpha or alpha_u/alpha_v"),
    ({"distribution": "blinn", "alpha_u": 0.1, "alpha_v": 0.2}, "blinn is isotropic"),
    ({"alpha_u": 0.1, "alpha_v": -2.0}, "alpha_v = -2.0 is out of range"),
    ({"distribution": "phong"}, "unknown distribution 'phong'; allowed: beckmann, ggx, blinn"),
    ({"masking": "walter"}, "unknown masking 'walter'; allowed: smith, vcavity"),
    ({"fresnel": "metal"}, "unknown fresnel 'metal'; allowed: conductor, dielectric, schlick"),
    ({"material": "Unobtainium"}, "unknown material 'Unobtainium'; allowed: .*Au"),
    ({"material": "Au", "eta": 0.2}, "either material or eta/k"),
    ({"eta": -1.0}, r"eta = -1.0 is out of range; allowed: \[0, 1e9\]"),
    ({"k": float("nan")}, "k = nan is out of range"),
    ({"specular_reflectance": 1.5}, r"specular_reflectance = 1.5 is out of range; allowed: \[0, 1\]"),
    ({"diffuse_reflectance": {"type": "rgb", "value": [0.1, -0.2, 0.3]}}, "diffuse_reflectance = .* is out of range"),
    ({"diffuse_reflectance": 0.5}, r"diffuse_reflectance \+ specular_reflectance = 1.5"),
    ({"diffuse_reflectance": 0.5, "specular_reflectance": 0.6}, r"= 1.1 .*sum <= 1"),
    ({"fresnel": "schlick", "f0": 2.0}, r"f0 = 2.0 is out of range; allowed: \[0, 1\]"),
    ({"fresnel": "dielectric", "int_ior": -1.5}, "int_ior = -1.5 is out of range; allowed: a finite number > 0"),
    ({"fresnel": "dielectric", "int_ior": "unobtainium"}, "int_ior: .*unobtainium"),
    ({"fresnel": "dielectric", "eta": 1.5}, "eta applies only to fresnel=conductor"),
    ({"fresnel": "schlick", "int_ior": 1.5}, "int_ior applies only to fresnel=dielectric"),
    ({"f0": 0.5}, "f0 applies only to fresnel=schlick"),
]


@pytest.mark.parametrize("params, message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_parameters_are_refused_with_the_range(mi_rgb, params, message):
    with pytest.raises(RuntimeError, match="cooktorrance: (.*)" + message):
        bsdf(mi_rgb, **params)


def test_good_edge_values_are_accepted(mi_rgb):
    # the ends of each range are allowed
    for params in [{"alpha": 0.0}, {"distribution": "blinn", "alpha": 1.0}, {"specular_reflectance": 0.0},
                   {"diffuse_reflectance": 0.4, "specular_reflectance": 0.6}, {"fresnel": "schlick", "f0": 1.0},
                   {"fresnel": "dielectric", "int_ior": "diamond", "ext_ior": "water"}]:
        bsdf(mi_rgb, **params)


@pytest.mark.parametrize("params, value, message", [
    ({"alpha": None}, -1.0, "alpha texture reaches -1, out of range; allowed: a finite number >= 0"),
    ({"distribution": "blinn", "alpha": None}, 1.5, r"alpha texture reaches 1.5, .*in \[0, 1\]"),
    ({"alpha_u": None, "alpha_v": 0.2}, float("nan"), "alpha_u texture reaches nan"),
    ({"specular_reflectance": None}, 2.0, r"specular_reflectance texture reaches 2, .*\[0, 1\]"),
    ({"fresnel": "schlick", "f0": None}, -0.5, r"f0 texture reaches -0.5, .*\[0, 1\]"),
    ({"k": None}, float("inf"), r"k texture reaches inf, .*allowed: \[0, 1e9\]"),
])
def test_bad_bitmap_textures_are_refused(mi_rgb, params, value, message):
    # A bitmap's Texture::max() raises in Mitsuba 3.9; its data is read instead.
    key = next(k for k, v in params.items() if v is None)
    tex = {"type": "bitmap", "raw": True, "data": mi_rgb.TensorXf(np.full((2, 2, 1), value, np.float32))}
    with pytest.raises(RuntimeError, match="cooktorrance: (.*)" + message):
        bsdf(mi_rgb, **{**params, key: tex})


def test_bitmap_roughness_of_the_phong_distribution_loads_and_is_labelled(mi_rgb):
    # Regression: the alpha > 0.3 label used Texture::max(), which a bitmap lacks.
    def tex(a):
        return {"type": "bitmap", "raw": True, "data": mi_rgb.TensorXf(np.full((2, 2, 1), a, np.float32))}
    assert getattr(bsdf(mi_rgb, distribution="blinn", alpha=tex(0.2)), "nonphysical", None) is None
    assert "gains energy" in bsdf(mi_rgb, distribution="blinn", alpha=tex(0.6)).nonphysical


# ---------------------------------------------------------------------------
# multiple-scattering energy compensation (Kulla & Conty 2017 [KullaConty2017])
# ---------------------------------------------------------------------------

FURNACE = [("beckmann", "smith"), ("ggx", "smith"), ("ggx", "vcavity")]


@pytest.mark.parametrize("distribution, masking", FURNACE)
def test_energy_compensation_white_furnace_reads_one(mi_rgb, distribution, masking):
    """A perfect mirror (default eta = 0, k = 1: F = 1) with compensation reflects 1 within 1 %
    at every roughness and incidence up to 80 deg; the tolerance is the 1 % the model promises
    plus 3 Monte Carlo standard errors of the 2^17-sample estimate."""
    mi = mi_rgb
    for alpha in (0.1, 0.5, 1.0):
        b = bsdf(mi, distribution=distribution, masking=masking, alpha=alpha, energy_compensation=True)
        for theta in (0, 30, 60, 80):
            mean, se = albedo(mi, b, theta, n=1 << 17)
            assert np.all(np.abs(mean - 1.0) <= 0.01 + 3 * se), (alpha, theta, mean, se)


def test_without_energy_compensation_the_furnace_loses_energy(mi_rgb):
    # Negative control: the classic single-scattering GGX lobe (the default, compensation off)
    # reads well under 1 at alpha 1 (measured 0.31 at 0 deg, 0.52 at 80 deg), so the furnace
    # check above would fail without the compensation.
    mi = mi_rgb
    b = bsdf(mi, distribution="ggx", alpha=1.0)
    for theta in (0, 30, 60, 80):
        mean, se = albedo(mi, b, theta, n=1 << 16)
        assert np.all(mean + 3 * se < 0.9), (theta, mean)


def test_energy_compensation_tables_match_the_plugins_own_albedo(mi_rgb):
    """The tabulated E(mu) (Gauss-Legendre over the D cos warp) equals the importance-sampled
    albedo of the uncompensated plugin within 4 standard errors plus 2e-3 (the quadrature's
    error, measured against 2^18-sample estimates at alpha 0.1 to 1)."""
    from steradian.plugins import _ms_tables
    mi = mi_rgb
    for alpha, theta in ((0.3, 20), (1.0, 70)):
        b = bsdf(mi, distribution="ggx", alpha=alpha)
        mean, se = albedo(mi, b, theta, n=1 << 17)
        e = _ms_tables.single_scattering_albedo("ggx", "smith", alpha, [math.cos(math.radians(theta))])[0]
        assert abs(mean[0] - e) <= 4 * se[0] + 2e-3, (alpha, theta, mean, e)


@pytest.mark.parametrize("params", [{"alpha": 0.6, "distribution": "ggx"},
                                    {"alpha": 0.3, "material": "Au"},
                                    {"alpha": 0.8, "fresnel": "dielectric", "diffuse_reflectance": 0.3,
                                     "specular_reflectance": 0.7}])
@pytest.mark.parametrize("theta", [0, 60])
def test_chi2_with_energy_compensation(mi_rgb, params, theta):
    ok, msg = chi2(mi_rgb, theta, {**params, "energy_compensation": True})
    assert ok, msg


def test_chi2_with_energy_compensation_rejects_the_uncompensated_pdf(mi_rgb):
    # negative control: the compensated sampler judged against the classic model's pdf
    ok, _ = chi2(mi_rgb, 0, {"alpha": 0.8, "distribution": "ggx", "energy_compensation": True},
                 pdf_params={"alpha": 0.8, "distribution": "ggx"})
    assert not ok


def test_energy_compensation_reciprocity_and_eval_pdf(mi_rgb):
    mi = mi_rgb
    ctx = mi.BSDFContext()
    wi = hemisphere_dirs(3000, 7, min_cos=0.02)
    wo = hemisphere_dirs(3000, 8, min_cos=0.02)
    n = min(len(wi), len(wo))
    wi, wo = wi[:n], wo[:n]

    def f(b, a, c):
        return np.atleast_2d(arr(b.eval(ctx, interaction(mi, a), mi.Vector3f(np.ascontiguousarray(c.T))))) / c[:, 2]

    for params in ({"alpha": 0.7, "distribution": "ggx"}, {"alpha": 0.4, "material": "Cu", "masking": "vcavity"},
                   {"alpha": 1.0, "fresnel": "schlick", "f0": 0.5, "diffuse_reflectance": 0.2,
                    "specular_reflectance": 0.5}):
        b = bsdf(mi, energy_compensation=True, **params)
        fwd, bwd = f(b, wi, wo), f(b, wo, wi)
        # float32 (as test_reciprocity): 1e-5 relative
        np.testing.assert_allclose(fwd, bwd, rtol=1e-5, atol=1e-6 * fwd.max(), err_msg=str(params))
        si, o = interaction(mi, wi), mi.Vector3f(np.ascontiguousarray(wo.T))
        v, p = b.eval_pdf(ctx, si, o)
        np.testing.assert_allclose(arr(v), arr(b.eval(ctx, si, o)), rtol=1e-6, atol=1e-30)
        np.testing.assert_allclose(arr(p), arr(b.pdf(ctx, si, o)), rtol=1e-6, atol=1e-30)
        # the compensated lobe adds energy: larger than the classic value everywhere it is not zero
        classic = f(bsdf(mi, **params), wi, wo)
        assert np.all(fwd >= classic * (1 - 1e-6))


def test_energy_compensation_refuses_anisotropic_and_non_booleans(mi_rgb):
    with pytest.raises(Exception, match="energy_compensation = true needs an isotropic"):
        bsdf(mi_rgb, alpha_u=0.1, alpha_v=0.3, energy_compensation=True)
    with pytest.raises(Exception, match="energy_compensation must be a boolean"):
        bsdf(mi_rgb, energy_compensation="true")


def test_energy_compensation_scalar_variant_agrees(mi_scalar):
    mi = mi_scalar
    b = bsdf(mi, distribution="ggx", alpha=0.7, energy_compensation=True)
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(unit(40))
    v = b.eval(mi.BSDFContext(), si, mi.Vector3f(unit(20, 180)))
    steradian.set_variant("llvm_ad_rgb")
    import mitsuba as mj
    bj = mj.load_dict({"type": "cooktorrance", "distribution": "ggx", "alpha": 0.7, "energy_compensation": True})
    vj = bj.eval(mj.BSDFContext(), interaction(mj, np.array([unit(40)], np.float32)),
                 mj.Vector3f(np.array([unit(20, 180)], np.float32).T))
    np.testing.assert_allclose(np.array(v, float), arr(vj).ravel(), rtol=1e-5)


# sampling the compensation lobe in proportion to (1 - E(mu_o)) mu_o
# ---------------------------------------------------------------------------

class LossDomain:
    """A domain of Mitsuba's chi-square harness over the upper hemisphere whose rows are uniform in
    p = log(1 + mu/k) / log(1 + 1/k), k = 2 alpha (the incidence coordinate of the compensation
    tables, plugins/_ms_tables.py): a smooth surface's compensation lobe lies within mu ~ alpha of
    the horizon, inside the first row of the standard (phi, cos theta) domain. The harness takes the
    density per unit of its parameters: :meth:`density` multiplies by dmu/dy = (mu + k) log(1 + 1/k) / 2."""

    def __init__(self, mi, alpha):
        self.mi, self.k = mi, 2.0 * alpha
        self.scale = math.log1p(1.0 / self.k)

    def bounds(self):
        return self.mi.ScalarBoundingBox2f([-math.pi, -1.0], [math.pi, 1.0])

    def aspect(self):
        return 2

    def map_forward(self, p):
        import drjit as dr
        mu = dr.minimum(self.k * _warps.expm1(0.5 * (p.y + 1.0) * self.scale), 1.0)
        sin_t = dr.safe_sqrt((1.0 - mu) * (1.0 + mu))
        s, c = dr.sincos(p.x)
        return self.mi.Vector3f(c * sin_t, s * sin_t, mu)

    def map_backward(self, v):
        import drjit as dr
        from steradian.plugins._warps import log1p
        return self.mi.Vector2f(dr.atan2(v.y, v.x), 2.0 * log1p(dr.maximum(v.z, 0.0) / self.k) / self.scale - 1.0)

    def density(self, pdf_sr, wo):
        return pdf_sr * (wo.z + self.k) * (0.5 * self.scale)


def cosine_ms(b):
    """Negative control: make ``b`` sample and weigh its compensation lobe by cosine-weighted
    directions, as the plugin did before it sampled (1 - E(mu_o)) mu_o."""
    import drjit as dr
    import mitsuba as mi
    b.m_ms.sample = lambda au, u_row, u2: mi.warp.square_to_cosine_hemisphere(u2)
    b.m_ms.pdf = lambda au, cos_o, active: dr.select(active, cos_o / math.pi, 0.0)
    return b


def ms_lobe_chi2(mi, alpha, params=None, pdf_patch=None):
    """Mitsuba's chi-square test of the compensation lobe's own sampler and pdf (one-sample
    mixture of two table rows; the lobe does not depend on wi) on :class:`LossDomain`."""
    import drjit as dr
    from mitsuba.chi2 import ChiSquareTest
    b = bsdf(mi, alpha=alpha, energy_compensation=True, **(params or {}))
    pdf_b = bsdf(mi, alpha=alpha, energy_compensation=True, **(params or {}))
    if pdf_patch is not None:
        pdf_patch(pdf_b)
    domain = LossDomain(mi, alpha)

    def sample(u):
        return b.m_ms.sample(mi.Float(alpha), u[0], mi.Point2f(u[1], u[2]))

    def pdf(wo):
        return domain.density(pdf_b.m_ms.pdf(mi.Float(alpha), wo.z, wo.z > 0), wo)

    test = ChiSquareTest(domain=domain, sample_func=sample, pdf_func=pdf, sample_dim=3, res=101, ires=6)
    return test.run(0.01, quiet=True), test.messages


def bsdf_chi2_loss_domain(mi, alpha, theta, params=None, patch=None):
    """Chi-square of the whole compensated BSDF's sample() against its pdf() on :class:`LossDomain`
    (rejected samples, weight 0, moved into the domain: the harness counts only weighted ones)."""
    import drjit as dr
    from mitsuba.chi2 import ChiSquareTest
    b = bsdf(mi, alpha=alpha, energy_compensation=True, **(params or {}))
    pdf_b = bsdf(mi, alpha=alpha, energy_compensation=True, **(params or {}))
    if patch is not None:
        patch(pdf_b)
    domain = LossDomain(mi, alpha)
    wi = unit(theta)

    def context(n):
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(wi)
        return si

    def sample(u):
        bs, w = b.sample(mi.BSDFContext(), context(dr.width(u)), u[0], mi.Point2f(u[1], u[2]))
        ok = dr.any(w != 0)
        return dr.select(ok, bs.wo, mi.Vector3f(0, 0, 1)), dr.select(ok, mi.Float(1.0), 0.0)

    def pdf(wo):
        return domain.density(pdf_b.pdf(mi.BSDFContext(), context(dr.width(wo)), wo), wo)

    test = ChiSquareTest(domain=domain, sample_func=sample, pdf_func=pdf, sample_dim=3, res=101, ires=6)
    return test.run(0.01, quiet=True), test.messages


@pytest.mark.parametrize("alpha", [1e-4, 1e-3, 0.03, 1.0])
def test_compensation_lobe_sampler_matches_its_pdf(mi_rgb, alpha):
    """The compensation lobe's sampler draws from the density its pdf returns (chi-square, 1 %
    level), from the smoothest roughness, where the lobe hugs the horizon within mu ~ 2e-4, to
    alpha 1; the lobe's density does not depend on the incidence. Also with V-cavity masking at
    alpha 1e-3 (its loss falls to zero towards normal incidence)."""
    ok, msg = ms_lobe_chi2(mi_rgb, alpha)
    assert ok, msg
    if alpha == 1e-3:
        ok, msg = ms_lobe_chi2(mi_rgb, alpha, {"masking": "vcavity"})
        assert ok, msg


@pytest.mark.parametrize("alpha", [1e-3, 1.0])
def test_compensation_lobe_chi2_rejects_the_cosine_density(mi_rgb, alpha):
    """Negative control: the same test judging the sampler against the former cosine-weighted
    density fails."""
    ok, _ = ms_lobe_chi2(mi_rgb, alpha, pdf_patch=cosine_ms)
    assert not ok


@pytest.mark.parametrize("alpha, theta", [(1.0, 0.0), (1.0, 89.9), (0.3, 60.0)])
def test_chi2_with_energy_compensation_on_the_loss_domain(mi_rgb, alpha, theta):
    """The whole compensated BSDF (microfacet lobe, compensation lobe, their mixture) passes
    chi-square on the rows of the compensation tables, including 89.9 deg at alpha 1, and fails
    with the compensation lobe's pdf replaced by the former cosine density (negative control).
    Sharper lobes at grazing incidence (alpha 0.3 at 89 deg and below) fail this harness without
    compensation too: there the lobe's sampler is judged alone
    (test_compensation_lobe_sampler_matches_its_pdf) and the mixture by its mean weight
    (tests/test_bsdf_precision.py)."""
    ok, msg = bsdf_chi2_loss_domain(mi_rgb, alpha, theta, {"distribution": "ggx"})
    assert ok, msg
    ok, _ = bsdf_chi2_loss_domain(mi_rgb, alpha, theta, {"distribution": "ggx"}, patch=cosine_ms)
    assert not ok


def _largest_weight(mi, b, theta, n=1 << 20, seed=5):
    wi = np.repeat(np.array([unit(theta)], np.float32), n, axis=0)
    rng = np.random.default_rng(seed)
    u = rng.random((3, n)).astype(np.float32)
    bs, w = b.sample(mi.BSDFContext(), interaction(mi, wi), mi.Float(u[0]), mi.Point2f(u[1:]))
    return float(np.max(arr(w)))


@pytest.mark.parametrize("distribution", ["ggx", "beckmann"])
def test_compensated_weights_are_bounded(mi_rgb, distribution):
    """A white mirror's sample weights with energy compensation (Smith masking, visible normals)
    stay below max(1 / E(mu_i), SAMPLE_BOUND) (plugins/cooktorrance.py: the microfacet lobe's
    weight G1(wo) <= 1 over its probability E(mu_i), the compensation lobe's its table ratio),
    plus float32 round-off (1e-4), over 2^20 samples at alpha 1e-4 to 1 and 0 to 89.9 deg
    (measured: 1.11 at alpha 1e-3, 89.9 deg). V-cavity masking is left out: its visible-normal
    weight G / G1(wi) is not bounded by 1 (9.1 at alpha 0.03 and 89.9 deg, without compensation
    too). Negative control: the former cosine-weighted sampling of the lobe drew 7.9e3 at alpha
    1e-3 and 89.9 deg; here it must exceed the bound by a factor 100."""
    masking = "smith"
    from steradian.plugins import _ms_tables
    mi = mi_rgb
    loss, avg = _ms_tables.loss_tables(distribution, masking)
    for alpha in (1e-4, 1e-3, 0.03, 0.3, 1.0):
        b = bsdf(mi, distribution=distribution, masking=masking, alpha=alpha, energy_compensation=True)
        for theta in (0.0, 60.0, 89.0, 89.9):
            e_i = _ms_tables.lookup(loss, avg, distribution, [math.cos(math.radians(theta))], alpha)[0][0]
            bound = max(1.0 / e_i, _ms_tables.SAMPLE_BOUND) * (1 + 1e-4)
            top = _largest_weight(mi, b, theta)
            assert top <= bound, (alpha, theta, top, bound)
    old = cosine_ms(bsdf(mi, distribution="ggx", alpha=1e-3, energy_compensation=True))
    assert _largest_weight(mi, old, 89.9) > 100 * _ms_tables.SAMPLE_BOUND


@pytest.mark.parametrize("distribution", ["ggx", "beckmann", "blinn"])
def test_compensation_sampling_tables_follow_the_lobe(distribution):
    """The density the sampler draws mu from (float64, _ms_tables.sampling_density) against the
    lobe's own 2 (1 - E(mu)) mu / (1 - E_avg) as the plugin reads it: the ratio stays within
    SAMPLE_BOUND on a grid of roughnesses and cosines unrelated to the tables' (7 roughnesses per
    sampling row from 1e-4 to 0.01 where the ratio is largest, 400 above; 6000 cosines), and the
    density integrates to 1 (trapezoid on 2e5 cosines, 1e-4: its own error). Negative control: the
    former cosine density 2 mu gives a ratio above 100 SAMPLE_BOUND at alpha 1e-3."""
    from steradian.plugins import _ms_tables as T
    amax = T.ALPHA_GRID_MAX[distribution]
    mu = np.concatenate([np.geomspace(1e-7, 1.0, 3000), np.linspace(0.0, 1.0, 3001)[1:]])
    fine = np.linspace(0.0, 1.0, 200001)
    rows = T.N_SAMPLE_ALPHA - 1
    ys = np.concatenate([(np.arange(7 * 90) + 0.31) / (7 * rows), 90.0 / rows + (np.arange(400) + 0.5) / 400
                         * (1.0 - 90.0 / rows)])
    for masking in ("smith", "vcavity"):
        loss, avg = T.loss_tables(distribution, masking)
        tables = T.sampling_tables(distribution, masking)
        worst = (0.0,)
        for y in ys:
            alpha = float(T.coordinate_alpha(y, amax))
            e, e_avg = T.lookup(loss, avg, distribution, mu, alpha)
            ratio = 2.0 * (1.0 - e) * mu / (1.0 - e_avg) / T.sampling_density(tables, distribution, mu, alpha)
            worst = max(worst, (float(ratio.max()), alpha))
        assert worst[0] <= T.SAMPLE_BOUND, (masking, worst)
        for alpha in (1e-3, 0.3):
            total = np.trapezoid(T.sampling_density(tables, distribution, fine, alpha), fine)
            assert abs(total - 1.0) < 1e-4, (masking, alpha, total)
    # negative control: the same ratio against the former cosine-weighted density 2 mu
    e, e_avg = T.lookup(loss, avg, distribution, mu, 1e-3)
    assert np.max((1.0 - e) / (1.0 - e_avg)) > 100 * T.SAMPLE_BOUND


def test_compensated_sampling_scalar_variant_agrees(mi_scalar):
    """sample() of the compensation lobe (u1 = 0.999 above the microfacet lobe's probability at
    86 deg) and its pdf() in scalar_rgb equal llvm_ad_rgb's (float32: 1e-5 relative)."""
    mi = mi_scalar
    params = {"type": "cooktorrance", "distribution": "ggx", "alpha": 0.05, "energy_compensation": True}
    b = mi.load_dict(params)
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(unit(86))
    bs, w = b.sample(mi.BSDFContext(), si, 0.999, mi.Point2f(0.3, 0.7))
    p = b.pdf(mi.BSDFContext(), si, bs.wo)
    steradian.set_variant("llvm_ad_rgb")
    import mitsuba as mj
    bj = mj.load_dict(params)
    sj = interaction(mj, np.array([unit(86)], np.float32))
    bsj, wj = bj.sample(mj.BSDFContext(), sj, mj.Float(0.999), mj.Point2f(0.3, 0.7))
    np.testing.assert_allclose(np.array(bs.wo, float), arr(bsj.wo).ravel(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.array(w, float), arr(wj).ravel(), rtol=1e-5)
    np.testing.assert_allclose([bs.pdf, p], [arr(bsj.pdf)[0]] * 2, rtol=1e-5)


# scalar variants below the horizon: no Python exception, the llvm variant's values
# ---------------------------------------------------------------------------

_HORIZON_CONFIGS = [dict(distribution="ggx", alpha=0.7, energy_compensation=True),
                    dict(distribution="beckmann", alpha=0.2, energy_compensation=True),
                    dict(distribution="ggx", alpha=0.05, energy_compensation=True, fresnel="conductor"),
                    dict(masking="vcavity", alpha=0.3), dict(masking="vcavity", alpha=0.3, distribution="ggx"),
                    dict(distribution="blinn", alpha=0.3)]
# 91-180 degrees: below the horizon, where a JIT lane's 1/0 is selected away but a scalar variant's
# Python float raised (ZeroDivisionError in the V-cavity sample, math domain error in the
# compensation table's log1p); the angles keep clear of 90 (float32 and Python floats differ there).
_HORIZON_ANGLES = [0, 45, 89, 91, 135, 180]
_HORIZON_U = [(u1, u2, u3) for u1 in (0.01, 0.5, 0.99) for u2 in (0.05, 0.4, 0.95) for u3 in (0.1, 0.6)]


def _horizon_values(variant, params):
    """eval, pdf, eval_pdf at every pair of angles and sample (pdf, weight) at every u, as rows."""
    import itertools

    import drjit as dr
    mi = steradian.set_variant(variant)
    b = bsdf(mi, **params)
    ctx = mi.BSDFContext()
    pairs = list(itertools.product(_HORIZON_ANGLES, repeat=2))
    wis = [unit(a) for a, _ in pairs] + [unit(a) for a in _HORIZON_ANGLES for _ in _HORIZON_U]
    wos = [unit(o, 180) for _, o in pairs]
    us = [u for _ in _HORIZON_ANGLES for u in _HORIZON_U]
    if variant.startswith("scalar"):
        rows = []
        for wi, wo in zip(wis, wos):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(wi)
            v, p = b.eval_pdf(ctx, si, mi.Vector3f(wo))
            rows.append([*arr(v).ravel(), float(p), float(b.pdf(ctx, si, mi.Vector3f(wo))),
                         *arr(b.eval(ctx, si, mi.Vector3f(wo))).ravel()])
        for wi, u in zip(wis[len(pairs):], us):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(wi)
            bs, w = b.sample(ctx, si, u[0], mi.Point2f(u[1], u[2]))
            rows.append([float(bs.pdf), *arr(w).ravel(), 0.0, 0.0, 0.0, 0.0])
        return np.array(rows)
    si = interaction(mi, np.array(wis[:len(pairs)], np.float32))
    wo = mi.Vector3f(np.array(wos, np.float32).T)
    v, p = b.eval_pdf(ctx, si, wo)
    ev = np.concatenate([arr(v), arr(p)[None], arr(b.pdf(ctx, si, wo))[None], arr(b.eval(ctx, si, wo))]).T
    si = interaction(mi, np.array(wis[len(pairs):], np.float32))
    u = np.array(us, np.float32).T
    bs, w = b.sample(ctx, si, mi.Float(u[0]), mi.Point2f(u[1:]))
    sm = np.concatenate([arr(bs.pdf)[None], arr(w), np.zeros((4, len(us)))]).T
    return np.concatenate([ev, sm])


@pytest.mark.parametrize("params", _HORIZON_CONFIGS, ids=lambda p: "-".join(f"{k}={v}" for k, v in p.items()))
def test_scalar_variant_below_the_horizon_agrees_with_llvm(params):
    scalar = _horizon_values("scalar_rgb", params)
    llvm = _horizon_values("llvm_ad_rgb", params)
    assert np.all(np.isfinite(scalar)) and np.all(np.isfinite(llvm))
    # float32 in both; scalar plugin arithmetic runs in Python doubles: agreement to 1e-4 relative
    np.testing.assert_allclose(scalar, llvm, rtol=1e-4, atol=1e-6)
    below = np.array([a > 90 or o > 90 for a in _HORIZON_ANGLES for o in _HORIZON_ANGLES])
    assert np.all(scalar[:below.size][below] == 0), "a direction below the horizon has a value or density"
    # negative control: the rows above the horizon are not all zero (the comparison compares something)
    assert np.any(scalar[:below.size][~below] > 0)
