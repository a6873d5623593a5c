"""Float32 precision of the BSDF plugins where the stability atlas (``steradian stability``,
docs/stability.md) found it lost, each check with a negative control that runs the old
computation and fails.

Tolerances:
- float32: a handful of ulps of the result (eps32 = 1.2e-7), stated per check, against a
  float64 evaluation of the same formula from the same float32 inputs;
- Monte Carlo: from the standard error of the mean sample weight, stated per check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from steradian.plugins import _microfacet as mf

EPS32 = float(np.finfo(np.float32).eps)  # 2^-23


def grazing_pairs(n, seed):
    """(wi, wo) float32 unit vectors both within 1e-5..1e-1 of the horizon, on random azimuths:
    the pairs whose half vector is near the normal and wi . h small (the atlas's worst case)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        z = 10.0 ** rng.uniform(-5, -1, n)
        phi = rng.uniform(0, 2 * math.pi, n)
        r = np.sqrt(1 - z * z)
        out.append(np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1).astype(np.float32))
    return out


def vcavity64(wi, wo):
    """G of Cook & Torrance (1982) [CookTorrance1982] in float64 from the float32 directions."""
    a, b = (v.astype(np.float64) / np.linalg.norm(v.astype(np.float64), axis=1, keepdims=True) for v in (wi, wo))
    s = a + b
    h = s / np.linalg.norm(s, axis=1, keepdims=True)
    vh = np.sum(a * h, axis=1)
    return np.minimum(1.0, np.minimum(2 * h[:, 2] * b[:, 2] / vh, 2 * h[:, 2] * a[:, 2] / vh))


def test_vcavity_masking_is_reciprocal_and_float32_accurate_at_grazing(mi_rgb):
    """G with wi . h = |wi + wo| / 2 (:func:`half_cosine`): exactly symmetric, and within
    4 eps32 of the float64 value; the old dot(wi, h) was off by up to 1 (wi . h rounding to
    <= 0) and asymmetric by 0.4 (measured on these pairs)."""
    import drjit as dr
    mi = mi_rgb
    wi, wo = grazing_pairs(200_000, 11)
    Wi, Wo = mi.Vector3f(np.ascontiguousarray(wi.T)), mi.Vector3f(np.ascontiguousarray(wo.T))
    hz = dr.normalize(Wi + Wo).z
    new = np.array(mf.vcavity_g(Wi.z, Wo.z, hz, mf.half_cosine(Wi, Wo)), np.float64)
    new_r = np.array(mf.vcavity_g(Wo.z, Wi.z, hz, mf.half_cosine(Wo, Wi)), np.float64)
    assert np.array_equal(new, new_r)
    assert np.max(np.abs(new - vcavity64(wi, wo))) <= 4 * EPS32
    # negative control: the old form, dot(wi, h), fails both checks on the same pairs
    H = dr.normalize(Wi + Wo)
    old = np.array(mf.vcavity_g(Wi.z, Wo.z, hz, dr.dot(Wi, H)), np.float64)
    old_r = np.array(mf.vcavity_g(Wo.z, Wi.z, hz, dr.dot(Wo, H)), np.float64)
    assert np.max(np.abs(old - old_r)) > 1e-2
    assert np.max(np.abs(old - vcavity64(wi, wo))) > 1e-2


@pytest.mark.parametrize("distribution", ["beckmann", "ggx", "blinn"])
@pytest.mark.parametrize("alpha", [1e-3, 0.1, 1.0])
def test_vcavity_brdf_is_reciprocal_at_grazing_incidence(mi_rgb, distribution, alpha):
    """The atlas's reciprocity figure, max |f(wi, wo) - f(wo, wi)| / max f, at 89.9 deg with wo
    spread over the hemisphere (the far-side grazing wo included): below 1e-6 (about 8 ulps of
    the largest value; measured <= 1.1e-7); it was 0.005 to 0.031 with dot(wi, h)."""
    mi = mi_rgb
    b = mi.load_dict({"type": "cooktorrance", "distribution": distribution, "masking": "vcavity",
                      "fresnel": "schlick", "f0": 0.1, "alpha": alpha})
    t = math.radians(89.9)
    wi0 = np.array([math.sin(t), 0.0, math.cos(t)], np.float32)
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, 2 * math.pi, 20_000)
    z = np.concatenate([10.0 ** rng.uniform(-4, 0, 10_000), rng.uniform(1e-4, 1, 10_000)])
    r = np.sqrt(1 - z * z)
    wo = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1).astype(np.float32)
    wo[:2000, 1] *= 1e-3  # wo near the plane of incidence, on the far side: the worst pairs
    wo[:2000, 0] = -np.abs(wo[:2000, 0])
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    wi = np.repeat(wi0[None], len(wo), axis=0)
    fwd = _brdf(mi, b, wi, wo)
    bwd = _brdf(mi, b, wo, wi)
    top = max(fwd.max(), bwd.max())
    assert top > 0
    assert np.max(np.abs(fwd - bwd)) / top <= 1e-6


def _brdf(mi, b, wi, wo):
    import drjit as dr
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(np.ascontiguousarray(wi.T))
    v = np.array(b.eval(mi.BSDFContext(), si, mi.Vector3f(np.ascontiguousarray(wo.T))), np.float64)
    return np.atleast_2d(v).mean(axis=0) / wo[:, 2].astype(np.float64)


# --- Phong-family lobes: cos^n near the peak --------------------------------------------------

def near_peak(axis, n, count, seed):
    """float32 unit vectors within about 3/sqrt(n) of ``axis`` (where cos^n > 1e-2)."""
    rng = np.random.default_rng(seed)
    ang = np.abs(rng.normal(size=count)) * 1.5 / math.sqrt(n)
    phi = rng.uniform(0, 2 * math.pi, count)
    z = np.asarray(axis, float)
    u = np.cross(z, [0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(z, u)
    w = (np.sin(ang) * np.cos(phi))[:, None] * u + (np.sin(ang) * np.sin(phi))[:, None] * v \
        + np.cos(ang)[:, None] * z
    return w.astype(np.float32)


def unit64(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def lobe_of(mi, model, n, wi, wo):
    b = mi.load_dict({"type": model, "exponent": n, "diffuse_reflectance": 0.0, "specular_reflectance": 1.0,
                      "normalized": False})
    return _brdf(mi, b, wi, wo)


@pytest.mark.parametrize("theta", [0.0, 45.0, 80.0])
@pytest.mark.parametrize("n", [1e4, 1e6])
def test_phong_lobe_keeps_float32_precision_at_large_exponents(mi_rgb, theta, n):
    """cos^n(alpha) from 1 - cos = |R - wo|^2 / 2 (plugins/_warps.py, pow_cos_from_gap): within
    32 eps32 of the float64 value of the same float32 directions, at any n (measured <= 16 eps32
    at n = 1e3 to 1e6); cos^n of the float32 dot product carries n eps32 (0.12 at n = 1e6)."""
    mi = mi_rgb
    t = math.radians(theta)
    wi = np.array([math.sin(t), 0.0, math.cos(t)], np.float32)
    wo = near_peak([-wi[0], 0.0, wi[2]], n, 20_000, 5)
    wo = wo[wo[:, 2] > 0]
    wi_all = np.repeat(wi[None], len(wo), axis=0)
    a, b = unit64(wi_all), unit64(wo)
    ref = np.sum(b * a * [-1.0, -1.0, 1.0], axis=1) ** n
    got = lobe_of(mi, "phong", n, wi_all, wo)
    assert np.max(np.abs(got - ref) / ref) <= 32 * EPS32
    # negative control: the old form, the float32 dot product raised to n
    old = np.float32(np.sum(wo * wi_all * np.float32([-1, -1, 1]), axis=1, dtype=np.float32)).astype(np.float64) ** n
    assert np.max(np.abs(old - ref) / ref) > 32 * EPS32


@pytest.mark.parametrize("theta", [0.0, 45.0, 80.0])
@pytest.mark.parametrize("n", [1e4, 1e6])
def test_blinn_lobe_keeps_float32_precision_at_large_exponents(mi_rgb, theta, n):
    """cos^n(theta_h) = exp(-(n/2) log1p(tan^2 theta_h)), tan^2 from the components of wi + wo
    (pow_cos_from_tan2). Error bound: 32 eps32, plus the value's sensitivity to the float32
    rounding of the directions themselves (eps32 in each component): n tan(theta_h) 2 eps32 / |wi + wo|
    (the derivative of cos^n with respect to theta_h, n tan(theta_h) cos^n, times the angle
    2 eps32 / |wi + wo| that such a rounding turns h by). Measured: 12 eps32 at normal incidence,
    within a third of the bound at 80 deg. h.z^n in float32 was off by up to n eps32."""
    mi = mi_rgb
    t = math.radians(theta)
    wi = np.array([math.sin(t), 0.0, math.cos(t)], np.float32)
    # wo about the mirror direction; the half vector then lies within ~1/sqrt(n) of the normal
    wo = near_peak([-wi[0], 0.0, wi[2]], n / 4.0, 20_000, 6)
    wo = wo[wo[:, 2] > 0]
    wi_all = np.repeat(wi[None], len(wo), axis=0)
    a, b = unit64(wi_all), unit64(wo)
    s = a + b
    h = s / np.linalg.norm(s, axis=1, keepdims=True)
    ref = h[:, 2] ** n
    keep = ref > 1e-2
    tan_h = np.sqrt(np.maximum(1.0 - h[:, 2] ** 2, 0.0)) / h[:, 2]
    bound = 32 * EPS32 + n * tan_h * 2 * EPS32 / np.linalg.norm(s, axis=1)
    got = lobe_of(mi, "blinn", n, wi_all, wo)
    err = np.abs(got - ref) / ref
    assert keep.sum() > 1000 and np.all(err[keep] <= bound[keep])
    # negative control: the old form, float32 h.z raised to n, exceeds the bound near the peak
    s32 = (wi_all + wo).astype(np.float32)
    hz = (s32[:, 2] / np.linalg.norm(s32, axis=1)).astype(np.float32).astype(np.float64)
    old_err = np.abs(hz ** n - ref) / ref
    assert np.any(old_err[keep] > bound[keep])


CELL_LOBE = (("diffuse_reflectance", 0.0), ("specular_reflectance", 1.0))


@pytest.mark.parametrize("method, plugin, params, x_name, x, theta", [
    ("phong", "phong", CELL_LOBE, "exponent", 1e6, 45.0),
    ("phong", "phong", CELL_LOBE, "exponent", 1e5, 80.0),
    ("blinn", "blinn", CELL_LOBE, "exponent", 1e6, 0.0),
    ("cooktorrance blinn/smith/conductor", "cooktorrance", (("distribution", "blinn"),), "alpha", 1e-4, 60.0),
])
def test_sharp_phong_family_lobes_pass_the_atlas_cell(mi_rgb, method, plugin, params, x_name, x, theta):
    """The stability atlas's own cell (steradian.compare.stability.run_cell, quick sample counts,
    a fixed seed): chi-square p >= 0.01, the pdf integral within 1 % of 1 (the atlas's bound,
    PDF_INTEGRAL_MAX) and the mean sample weight within 4.39 standard errors of the quadrature
    of eval (the quick sweep's Sidak bound; errors as the atlas combines them). Before the
    log1p forms these cells failed: p = 0.0096, quadrature 0.6971 against 0.7071 (phong 1e6, 45
    deg); quadrature 9 sigma off (phong 1e5, 80 deg); p = 0 and pdf integral 1.046 (blinn 1e6);
    p = 0 and pdf integral 8.9 (cooktorrance blinn, alpha 1e-4, 60 deg)."""
    from steradian.compare import stability as st
    cell = st.BsdfCell(method, plugin, params, x_name, x, theta, seed=12345, **st.SAMPLES["quick"])
    r = st.run_cell(cell)
    st.judge([r])
    assert r["chi2_p"] >= st.CHI2_LEVEL and not r["chi2_harness_fail"], r
    assert abs(r["pdf_integral"] - 1.0) <= st.PDF_INTEGRAL_MAX - 1.0, r
    assert abs(r["consistency_z"]) <= 4.39, r


# --- energy compensation at grazing incidence (Kulla & Conty 2017 [KullaConty2017]) ----------------

FURNACE_ALPHAS = (1e-4, 1e-3, 3e-3, 0.01, 0.03, 0.1, 0.3, 1.0)
FURNACE_THETAS = (0.0, 45.0, 80.0, 85.0, 89.0, 89.9)
#: Accuracy of the compensated furnace: the tables' E against a 4x finer quadrature, measured
#: <= 1.1e-3 (GGX/Smith), <= 3.6e-3 (Beckmann/Smith at 89.99 deg, 1.9e-3 at 89.9) at these alphas.
FURNACE_TOL = 2e-3


def furnace(mi, b, theta, n=1 << 17, seed=0):
    """Mean sample weight (channel mean) at incidence ``theta`` and its standard error."""
    import drjit as dr
    t = math.radians(theta)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(math.sin(t), 0.0, math.cos(t))
    rng = np.random.default_rng(seed)
    u = rng.random((3, n)).astype(np.float32)
    _, w = b.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1:]))
    w = np.atleast_2d(np.array(w, np.float64)).mean(axis=0)
    return w.mean(), w.std(ddof=1) / math.sqrt(n)


def furnace_quadrature(mi, b, theta, alpha):
    """int f cos dwo (the albedo; F = 1) by the stability atlas's composite Gauss-Legendre rule
    about the mirror direction (steradian.compare.stability.warp), with the rule of half the panels'
    difference as its error: deterministic, and resolving the tables' error (2e-3) where the mean
    weight's standard error is 5e-4 at 2^18 samples."""
    import drjit as dr
    from steradian.compare.stability import warp as sc
    t = math.radians(theta)
    wi = np.array([math.sin(t), 0.0, math.cos(t)])
    grid = sc.bsdf_grid(theta, 2.0 / alpha ** 2)  # half-width 1/sqrt(n), n = 2/alpha^2 (the atlas's)
    out = []
    for panels in (24, 12):
        dirs, weights = sc.quadrature_nodes(grid, panels, 6, upper_only=True)
        si = dr.zeros(mi.SurfaceInteraction3f, len(dirs))
        si.wi = mi.Vector3f(float(wi[0]), float(wi[1]), float(wi[2]))
        f = np.atleast_2d(np.array(b.eval(mi.BSDFContext(), si, mi.Vector3f(np.ascontiguousarray(
            dirs.T.astype(np.float32)))), np.float64)).mean(axis=0)
        out.append(float(np.sum(f * weights)))
    return out[0], abs(out[0] - out[1])


def furnace_errors(mi, distribution, masking):
    out = []
    for alpha in FURNACE_ALPHAS:
        b = mi.load_dict({"type": "cooktorrance", "distribution": distribution, "masking": masking,
                          "alpha": alpha, "energy_compensation": True})
        for theta in FURNACE_THETAS:
            q, err = furnace_quadrature(mi, b, theta, alpha)
            out.append((abs(q - 1.0) - err, alpha, theta, q, err))
    return out


@pytest.mark.parametrize("distribution, masking", [("ggx", "smith"), ("beckmann", "smith"), ("ggx", "vcavity")])
def test_energy_compensation_furnace_reads_one_at_grazing_incidence(mi_rgb, distribution, masking):
    """A perfect mirror with energy_compensation=true reflects 1 within FURNACE_TOL (the tables'
    measured accuracy) plus the quadrature's own error at alpha 1e-4 to 1 and 0 to 89.9 deg. The
    tables crowd their incidence nodes towards grazing for smooth surfaces, store the losses
    1 - E, and normalize the compensation lobe by the average of the loss as read
    (plugins/_ms_tables.py); before, GGX read 1.0565 at alpha 0.003, 89 deg and 1.103 at
    alpha 1e-3 (this quadrature), 0.903 at alpha 1e-3, 89.9 deg with the loss 1 - E_avg
    cancelling in float32."""
    devs = furnace_errors(mi_rgb, distribution, masking)
    worst = max(devs)
    assert worst[0] <= FURNACE_TOL, worst


def test_furnace_check_catches_a_misnormalized_compensation(mi_rgb, monkeypatch):
    """Negative control: the same check on a compensation lobe whose average loss is read half
    as large as the loss it carries (a table inconsistent with its own read, as the former one
    was at grazing incidence) fails."""
    from steradian.plugins import _ms_tables
    real = _ms_tables.loss_tables

    def halved(distribution, masking):
        loss, avg = real(distribution, masking)
        return loss, 0.5 * avg

    _ms_tables.sampling_tables("ggx", "smith")  # cached first: only the lobe's loss tables are halved, not its sampler
    monkeypatch.setattr(_ms_tables, "loss_tables", halved)
    assert max(furnace_errors(mi_rgb, "ggx", "smith"))[0] > FURNACE_TOL


def beckmann_g1_ratio(mi, alpha, theta):
    """G1(wi) exact over Mitsuba's smith_g1(wi) for Beckmann at incidence ``theta``: Walter et al.
    (2007) [Walter2007] eq. 25 in float64 (scipy's erf) over the rational approximation, eq. 27."""
    from scipy.special import erf
    t = math.radians(theta)
    a = 1.0 / (alpha * math.tan(t))
    exact = 2.0 / (1.0 + erf(a) + math.exp(-a * a) / (a * math.sqrt(math.pi)))
    distr = mi.MicrofacetDistribution(mi.MicrofacetType.Beckmann, alpha, True)
    approx = float(np.array(distr.smith_g1(mi.Vector3f(math.sin(t), 0.0, math.cos(t)), mi.Vector3f(0.0, 0.0, 1.0)),
                            np.float64).ravel()[0])
    return exact / approx


def beckmann_weight_bias(mi, plugin, alpha, theta, visible=True, n=1 << 20):
    """(mean weight / quadrature of eval - 1, its standard error) of a Beckmann mirror (F = 1)."""
    extra = {"material": "none"} if plugin == "roughconductor" else {}
    b = mi.load_dict({"type": plugin, "distribution": "beckmann", "alpha": alpha, "sample_visible": visible, **extra})
    q, q_err = furnace_quadrature(mi, b, theta, alpha)
    mean, se = furnace(mi, b, theta, n=n, seed=4)
    return mean / q - 1.0, math.hypot(se, q_err) / q


#: (alpha, theta): below grazing (alpha tan theta = 0.69) and grazing; Mitsuba's sampler is off by
#: -0.29 % and +0.22 % there (predicted), 11 and 22 standard errors of 2^20 samples (measured).
BECKMANN_CELLS = ((0.4, 60.0), (0.3, 89.9))


@pytest.mark.parametrize("alpha, theta", BECKMANN_CELLS)
def test_beckmann_visible_normal_weights_follow_the_exact_smith_g1(mi_rgb, alpha, theta):
    """Mitsuba's Beckmann visible-normal sampler draws normals from Heitz & d'Eon's density with the
    exact G1(wi) (Walter eq. 25), while its pdf and the weight G / G1(wi) use the rational
    approximation (eq. 27, < 0.35 %): the mean weight of Mitsuba's roughconductor differs from the
    quadrature of eval by G1 / G1_approx - 1 (up to 0.31 %, beyond 1e-4 where alpha tan(theta_i) >
    0.46), at any incidence. That bias is predicted here within 4 standard errors (2^20
    samples) and is itself beyond 8 (the check can fail: a sampler with another bias, or none).
    cooktorrance, whose pdf carries the exact G1(wi) (plugins/_microfacet.py, visible_scale), and D cos sampling
    (sample_visible=false) agree with the quadrature within 4 standard errors (false alarm 6e-5
    each)."""
    mi = mi_rgb
    predicted = beckmann_g1_ratio(mi, alpha, theta) - 1.0
    bias, err = beckmann_weight_bias(mi, "roughconductor", alpha, theta)
    assert abs(predicted) > 8.0 * err, (predicted, err)
    assert abs(bias - predicted) <= 4.0 * err, (bias, predicted, err)
    for visible in (True, False):
        bias, err = beckmann_weight_bias(mi, "cooktorrance", alpha, theta, visible)
        assert abs(bias) <= 4.0 * err, (visible, bias, err)


def test_beckmann_weight_check_catches_the_approximate_g1(mi_rgb, monkeypatch):
    """Negative control: cooktorrance with Mitsuba's approximate G1 in place of the exact one (its pdf
    and weights then are Mitsuba's) shows the bias the check above predicts for roughconductor."""
    mi = mi_rgb
    alpha, theta = BECKMANN_CELLS[0]
    approx = mi.MicrofacetDistribution

    def approximate_g1(v, au, av):
        return approx(mi.MicrofacetType.Beckmann, au, av, True).smith_g1(v, mi.Vector3f(0.0, 0.0, 1.0))

    monkeypatch.setattr(mf, "beckmann_smith_g1", approximate_g1)
    bias, err = beckmann_weight_bias(mi, "cooktorrance", alpha, theta)
    assert abs(bias - (beckmann_g1_ratio(mi, alpha, theta) - 1.0)) <= 4.0 * err and abs(bias) > 8.0 * err, (bias, err)


#: (alpha, theta) where the quadrature of eval resolves the compensated furnace to within 1e-4
#: (measured: its error estimate 8e-5 at alpha 1e-3 and 89 deg, below 2e-5 elsewhere): the mean
#: weight is judged against it. At 89.9 deg for alpha 1e-3 the rule itself reads 1.7e-3 high
#: (without compensation too: 0.9032 against a mean weight 0.9015 +- 0.0004).
FURNACE_MC_CELLS = ((1e-3, 89.0), (0.01, 85.0), (0.03, 45.0), (0.3, 0.0), (0.3, 89.9), (1.0, 89.9))


def test_compensated_furnace_mean_weight_equals_the_quadrature(mi_rgb):
    """With the compensation lobe sampled in proportion to (1 - E(mu_o)) mu_o the weights are
    bounded (tests/test_cooktorrance.py) and the sample standard error is valid: the mean weight
    of 2^18 samples equals the quadrature of eval within 4 combined standard errors (z = 4: a false
    alarm with probability 6e-5 per cell), GGX, Smith, F = 1."""
    mi = mi_rgb
    for alpha, theta in FURNACE_MC_CELLS:
        b = mi.load_dict({"type": "cooktorrance", "distribution": "ggx", "alpha": alpha, "energy_compensation": True})
        q, q_err = furnace_quadrature(mi, b, theta, alpha)
        mean, se = furnace(mi, b, theta, n=1 << 18, seed=11)
        assert abs(mean - q) <= 4.0 * math.hypot(se, q_err), (alpha, theta, mean, se, q, q_err)


def _ms_energy(distribution, masking, alpha, theta):
    """int f_ms cos dwo of a white mirror (float64, from the tables as the plugin reads them):
    (1 - E(mu_i)) 2 int (1 - E(mu)) mu dmu / (1 - E_avg) (Kulla & Conty 2017 [KullaConty2017]), by
    the trapezoid rule on 2e6 cosines (error below 1e-7)."""
    from steradian.plugins import _ms_tables as T
    loss, avg = T.loss_tables(distribution, masking)
    mu = np.linspace(0.0, 1.0, 2000001)
    e, e_avg = T.lookup(loss, avg, distribution, mu, alpha)
    e_i = T.lookup(loss, avg, distribution, [math.cos(math.radians(theta))], alpha)[0][0]
    return (1.0 - e_i) * 2.0 * np.trapezoid((1.0 - e) * mu, mu) / (1.0 - e_avg)


@pytest.mark.parametrize("alpha", [1e-4, 1e-3, 3e-3])
def test_compensated_mean_weight_is_unbiased_at_grazing_incidence(mi_rgb, alpha):
    """At 89.9 deg, where the quadrature of eval does not resolve the sharp lobe, the compensated
    mean weight equals an independent estimate: the single-scattering lobe's mean weight (the
    uncompensated plugin, Mitsuba's visible-normal sampler) plus the compensation lobe's energy
    from the tables, within 4 combined standard errors of 2^20 samples each (measured at alpha
    3e-3: 0.998890 +- 1e-4 against 0.889839 + 0.109045). Negative control: the compensation lobe
    weighed with a pdf 10 % too small (its sampler unchanged) reads 10 % of its energy high,
    beyond the same bound."""
    mi = mi_rgb
    theta, n = 89.9, 1 << 20
    params = {"type": "cooktorrance", "distribution": "ggx", "alpha": alpha}
    single, se_s = furnace(mi, mi.load_dict(params), theta, n=n, seed=21)
    expected = single + _ms_energy("ggx", "smith", alpha, theta)
    b = mi.load_dict({**params, "energy_compensation": True})
    mean, se = furnace(mi, b, theta, n=n, seed=22)
    assert abs(mean - expected) <= 4.0 * math.hypot(se, se_s), (mean, se, expected, se_s)
    if alpha == 3e-3:
        real = b.m_ms.pdf
        b.m_ms.pdf = lambda au, cos_o, active: 0.9 * real(au, cos_o, active)
        wrong, se_w = furnace(mi, b, theta, n=n, seed=22)
        assert abs(wrong - expected) > 4.0 * math.hypot(se_w, se_s), (wrong, expected)


def test_compensated_mean_weight_spread_equals_its_standard_error(mi_rgb):
    """The sample standard error is the spread of the mean: over 16 fresh seeds of 2^18 samples
    the standard deviation of the mean weight is at most 1.7 times the median standard error at
    alpha 1e-4 and 1e-3, 89 and 89.9 deg (GGX, Smith, F = 1; for a valid standard error the ratio
    is sqrt(chi^2_15 / 15), above 1.7 with probability 1e-4; measured 0.6 to 1.1 over 24 seeds).
    With the former cosine-weighted compensation lobe it was 2 at alpha 1e-4, 89.9 deg."""
    mi = mi_rgb
    for alpha in (1e-4, 1e-3):
        b = mi.load_dict({"type": "cooktorrance", "distribution": "ggx", "alpha": alpha, "energy_compensation": True})
        for theta in (89.0, 89.9):
            runs = [furnace(mi, b, theta, n=1 << 18, seed=100 + s) for s in range(16)]
            means = np.array([m for m, _ in runs])
            ratio = means.std(ddof=1) / np.median([se for _, se in runs])
            assert ratio <= 1.7, (alpha, theta, ratio)


# --- D cos sampling (sample_visible=false) of sharp lobes ---------------------------------------------

@pytest.mark.parametrize("distribution", ["beckmann", "ggx"])
def test_d_cos_sampling_keeps_the_sine_of_sharp_normals(mi_rgb, distribution, monkeypatch):
    """With sample_visible=false the microfacet normal is drawn from D cos (Walter et al. 2007 eqs. 28
    and 35) with sin = tan cos: at alpha 1e-3 and 45 deg the atlas's cell passes chi-square (p >= 0.01)
    and its mean weight agrees with the quadrature of eval within 4.39 standard errors (the quick
    sweep's Sidak bound). The control is Mitsuba's own D cos sampler, sin = sqrt(1 - cos^2) of a
    float32 cosine (sin in steps of 3.5e-4, a third of the lobe's width): the same cell fails
    chi-square with it (measured p = 0)."""
    from steradian.compare import stability as st
    cell = st.BsdfCell(f"cooktorrance {distribution} D cos", "cooktorrance",
                       (("distribution", distribution), ("sample_visible", False)), "alpha", 1e-3, 45.0,
                       seed=4242, **st.SAMPLES["quick"])
    r = st.run_cell(cell)
    st.judge([r])
    assert r["chi2_p"] >= st.CHI2_LEVEL and not r["chi2_harness_fail"], r
    assert abs(r["consistency_z"]) <= 4.39, r
    monkeypatch.setattr(mf, "d_cos_sample", lambda distr, u: distr.sample(mi_rgb.Vector3f(0.0, 0.0, 1.0), u))
    old = st.run_cell(cell)
    assert old["chi2_p"] < st.CHI2_LEVEL, old
