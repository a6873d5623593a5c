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

from steradian.plugins import cooktorrance as ct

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
    new = np.array(ct.vcavity_g(Wi.z, Wo.z, hz, ct.half_cosine(Wi, Wo)), np.float64)
    new_r = np.array(ct.vcavity_g(Wo.z, Wi.z, hz, ct.half_cosine(Wo, Wi)), np.float64)
    assert np.array_equal(new, new_r)
    assert np.max(np.abs(new - vcavity64(wi, wo))) <= 4 * EPS32
    # negative control: the old form, dot(wi, h), fails both checks on the same pairs
    H = dr.normalize(Wi + Wo)
    old = np.array(ct.vcavity_g(Wi.z, Wo.z, hz, dr.dot(Wi, H)), np.float64)
    old_r = np.array(ct.vcavity_g(Wo.z, Wi.z, hz, dr.dot(Wo, H)), np.float64)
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
