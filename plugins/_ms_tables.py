"""Directional-albedo tables of the single-scattering Cook-Torrance lobe, for the
multiple-scattering energy compensation of ``cooktorrance`` (Kulla & Conty 2017
[KullaConty2017]). Not a plugin itself.

E(mu, alpha) = int f_ss(wi, wo) cos(theta_o) dwo with F = 1 (dimensionless), mu = cos(theta_i),
and E_avg(alpha) = 2 int_0^1 E(mu) mu dmu (Kulla & Conty 2017, "Revisiting Physically Based
Shading at Imageworks", SIGGRAPH course, sec. "Energy compensation").

The integral is taken over the microfacet normal m drawn by the distribution's D cos sampler
(Walter et al. 2007 [Walter2007], eqs. 28, 35 and 31): with wo = reflect(wi, m) the
integrand f cos_o dwo = D G (wi.m) / cos_i dm, divided by the density D cos(theta_m), leaves
G (wi.m) / (cos_i cos(theta_m)) over the unit square of (u1, u2): D cancels, and the sharp
lobes of small alpha cost no more nodes than the wide ones. Gauss-Legendre nodes
(:func:`steradian.quadrature.gauss_legendre`) in u1 and in phi.

Grids: mu_i = i / (N_MU - 1) on [0, 1] (E at mu = 0 taken at mu = 1e-3) and
alpha_j = (j / (N_ALPHA - 1))^2 alpha_max, denser where E changes fastest with alpha (alpha 0 taken at the plugins' floor 1e-4); a bilinear
texture with clamped edges reads node i at position (i + 0.5) / N (:func:`texel_position`),
with x = mu and x = sqrt(alpha / alpha_max). E is clamped to [0, 1]: where the Phong
distribution with Beckmann's G1 creates energy (alpha > 0.3, grazing) nothing is added.

References (docs/references.md): [KullaConty2017], [Walter2007].
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from steradian.quadrature import gauss_legendre

__all__ = ["N_MU", "N_ALPHA", "ALPHA_GRID_MAX", "albedo_tables", "single_scattering_albedo", "texel_position"]

N_MU = 32
N_ALPHA = 32
#: Largest tabulated roughness per distribution (larger alphas read the last column).
ALPHA_GRID_MAX = {"beckmann": 2.0, "ggx": 2.0, "blinn": 1.0}
#: Quadrature nodes in u1 (the D cos warp) and in phi on [0, pi] (the lobe is symmetric in phi).
_NODES_U, _NODES_PHI = 96, 48


def _tan2_theta_m(distribution: str, alpha: float, u):
    """tan^2(theta_m) of the D cos warp (Walter 2007 [Walter2007]: Beckmann eq. 28, GGX eq. 35,
    Phong eq. 31 with n = 2/alpha^2 - 2)."""
    if distribution == "beckmann":
        return -alpha * alpha * np.log1p(-u)
    if distribution == "ggx":
        return alpha * alpha * u / (1.0 - u)
    # cos^2 = u^(2/(n+2)): tan^2 = 1/cos^2 - 1 = expm1(-2 log(u)/(n+2)), without 1 - cos^2 cancelling
    n = 2.0 / (alpha * alpha) - 2.0
    return np.expm1(-2.0 * np.log(np.maximum(u, 1e-300)) / (n + 2.0))


def _smith_g1(distribution: str, alpha: float, v, m):
    """Smith G1 as Mitsuba's MicrofacetDistribution::smith_g1: Walter's rational approximation
    (eq. 27) for Beckmann (and the Phong distribution, Walter sec. 5.2), exact for GGX (eq. 34)."""
    cos_v = v[..., 2]
    xy2 = alpha * alpha * (v[..., 0] ** 2 + v[..., 1] ** 2)
    t2 = xy2 / np.maximum(cos_v * cos_v, 1e-300)
    if distribution == "ggx":
        g = 2.0 / (1.0 + np.sqrt(1.0 + t2))
    else:
        a = 1.0 / np.sqrt(np.maximum(t2, 1e-300))
        g = np.where(a >= 1.6, 1.0, (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a))
    g = np.where(xy2 == 0, 1.0, g)
    return np.where(np.sum(v * m, axis=-1) * cos_v <= 0, 0.0, g)


def _masking(distribution, masking, alpha, wi, wo, m):
    if masking == "smith":
        return _smith_g1(distribution, alpha, wi, m) * _smith_g1(distribution, alpha, wo, m)
    # Cook & Torrance (1982) [CookTorrance1982] V-cavity, as plugins/cooktorrance.py vcavity_g
    wim = np.sum(wi * m, axis=-1)
    inv = np.where(wim > 0, 2.0 * m[..., 2] / np.where(wim > 0, wim, 1.0), 0.0)
    return np.minimum(1.0, np.minimum(inv * wo[..., 2], inv * wi[..., 2]))


def single_scattering_albedo(distribution: str, masking: str, alpha: float, mu) -> np.ndarray:
    """E(mu) of the F = 1 single-scattering lobe at roughness ``alpha`` (dimensionless)."""
    mu = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    u, wu = gauss_legendre(_NODES_U, 0.0, 1.0)
    phi, wphi = gauss_legendre(_NODES_PHI, 0.0, math.pi)
    cos_m = 1.0 / np.sqrt(1.0 + _tan2_theta_m(distribution, alpha, u))       # (U,)
    sin_m = np.sqrt(np.maximum(1.0 - cos_m * cos_m, 0.0))
    m = np.stack(np.broadcast_arrays(sin_m[:, None] * np.cos(phi)[None, :],
                                     sin_m[:, None] * np.sin(phi)[None, :], cos_m[:, None]), axis=-1)
    out = np.empty(mu.shape)
    for k, c in enumerate(mu):
        wi = np.array([math.sqrt(max(1.0 - c * c, 0.0)), 0.0, c])
        wim = m @ wi
        wo = 2.0 * wim[..., None] * m - wi
        ok = (wim > 0) & (wo[..., 2] > 0)
        g = _masking(distribution, masking, alpha, np.broadcast_to(wi, m.shape), wo, m)
        integrand = np.where(ok, g * wim / (c * cos_m[:, None]), 0.0)
        # (u1, u2) on the unit square: u2 = phi / (2 pi); phi over [0, pi] counted twice
        out[k] = float(wu @ integrand @ wphi) / math.pi
    return out


def texel_position(x, n: int):
    """Texture coordinate of the fractional node index x * (n - 1), x in [0, 1] (type-generic)."""
    return (x * (n - 1) + 0.5) / n


@lru_cache(maxsize=None)
def albedo_tables(distribution: str, masking: str) -> tuple[np.ndarray, np.ndarray]:
    """(E on the (alpha, mu) grid, shape (N_ALPHA, N_MU); E_avg on the alpha grid, (N_ALPHA,)),
    both clamped to [0, 1]; cached per (distribution, masking) (the alpha grid is fixed)."""
    a_max = ALPHA_GRID_MAX[distribution]
    alphas = np.maximum((np.arange(N_ALPHA) / (N_ALPHA - 1)) ** 2 * a_max, 1e-4)
    mus = np.maximum(np.arange(N_MU) / (N_MU - 1), 1e-3)
    table = np.clip(np.array([single_scattering_albedo(distribution, masking, float(a), mus) for a in alphas]),
                    0.0, 1.0)
    # E_avg = 2 int E(mu) mu dmu by the trapezoid rule on the same nodes (E is smooth in mu: O(1/N_MU^2))
    g = table * np.arange(N_MU) / (N_MU - 1)
    avg = 2.0 * (g.sum(axis=1) - 0.5 * (g[:, 0] + g[:, -1])) / (N_MU - 1)
    return table, np.clip(avg, 0.0, 1.0)
