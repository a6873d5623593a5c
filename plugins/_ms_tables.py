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

The azimuths of each polar angle of m are taken over the interval where the reflection stays
above the horizon (:func:`single_scattering_albedo`), so that the rule sees no step.

Grids: N_ALPHA roughnesses uniform in :func:`alpha_coordinate` (logarithmic from the plugins'
floor 1e-4 to 0.03, linear in sqrt(alpha) to alpha_max); per row, N_MU cosines uniform in
p = log(1 + mu / k) / log(1 + 1 / k), k = MU_SCALE alpha_j (:func:`mu_nodes`): they crowd
towards grazing incidence as the surface gets smoother, where E falls from 1 within mu ~ alpha.
The plugin reads the two rows about its alpha (linear in the roughness coordinate), each at the
node coordinate of the cosine with the same alpha / mu (:func:`read_position`; linear in p,
node i at texture position (i + 0.5) / N: :func:`texel_position`): E of a smooth surface
depends on about alpha / mu alone, so the rows agree there. The tables hold the losses 1 - E
and 1 - E_avg (:func:`loss_tables`), which float32 keeps to full relative precision; 1 - E_avg
is tabulated on N_AVG roughnesses as the average of the loss exactly as read there
(:func:`_average_loss`), so that the compensation lobe's energy is what the lookup's E leaves.
:func:`lookup` reads both in float64 as the plugin does. E is clamped to [0, 1]: where the
Phong distribution with Beckmann's G1 creates energy (alpha > 0.3, grazing) nothing is added.

The compensation lobe is sampled in proportion to (1 - E(mu_o)) mu_o (:func:`sampling_tables`):
N_SAMPLE_ALPHA rows uniform in the roughness coordinate, each a piecewise-linear density over
N_SAMPLE_BINS bins uniform in the row's own incidence coordinate p (that of :func:`mu_nodes`),
whose node values are the density of the loss as read at the row's roughness, (1 - E(mu)) mu
dmu/dp. The plugin draws row j or j + 1 about its alpha with the linear interpolation weight,
so the density it draws from, the mixture of the two rows, is known exactly
(:func:`sampling_density`); its ratio to the lobe's own (1 - E(mu)) mu / (1 - E_avg) is the
factor SAMPLE_BOUND bounds.

On the device (:class:`Compensation`, Dr.Jit, the current variant): the loss tables as linear
textures, the sampling tables as flat float32 tables, and what the plugin reads from them: the
loss 1 - E(mu) at its roughness, the sampler of the compensation lobe and its density.
:func:`multiple_scattering_fresnel` is Kulla & Conty's F_ms.

References (docs/references.md): [KullaConty2017], [Walter2007].
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from steradian.quadrature import gauss_legendre

__all__ = ["N_MU", "N_ALPHA", "N_AVG", "MU_SCALE", "SIMILAR_BELOW", "ALPHA_GRID_MAX", "loss_tables",
           "single_scattering_albedo", "mu_nodes", "read_position", "row_blend", "row_alpha", "alpha_coordinate",
           "coordinate_alpha", "alpha_nodes", "avg_alphas", "texel_position", "lookup", "N_SAMPLE_ALPHA",
           "N_SAMPLE_BINS", "SAMPLE_FLOOR", "SAMPLE_BOUND", "SamplingTables", "sampling_tables",
           "sampling_density", "multiple_scattering_fresnel", "Compensation"]

N_MU = 48
N_ALPHA = 48
#: Nodes of the E_avg table (a smooth function of alpha, read linearly: its relative error,
#: about (log step)^2 / 2 = 2e-5, scales the compensation's own, at most 0.1 at grazing incidence).
N_AVG = 1024
#: The roughness coordinate (:func:`alpha_coordinate`): logarithmic from ALPHA_FLOOR to ALPHA_SPLIT
#: over the first Y_SPLIT of it (ratio 1.44 between rows), linear in sqrt(alpha) above.
ALPHA_FLOOR, ALPHA_SPLIT, Y_SPLIT = 1e-4, 0.03, 1.0 / 3.0
#: Largest tabulated roughness per distribution (larger alphas read the last column).
ALPHA_GRID_MAX = {"beckmann": 2.0, "ggx": 2.0, "blinn": 1.0}
#: k / alpha of the incidence grid p = log(1 + mu / k) / log(1 + 1 / k) (:func:`mu_nodes`): linear
#: below mu = MU_SCALE alpha, in the fall of E at grazing incidence, logarithmic above.
MU_SCALE = 2.0
#: Below about this roughness the rows are read at equal alpha / mu (:func:`read_position`).
SIMILAR_BELOW = 0.05
#: Pieces of the composite rule of :func:`_average_loss`.
_AVG_PIECES = 256
#: Quadrature nodes in u1 (the D cos warp; per piece of :func:`_u_rule`) and in phi on
#: [0, phi_max] (the lobe is symmetric in phi), and the scan that finds the pieces.
_NODES_U, _NODES_PHI, _SCAN = 32, 24, 512
#: E at mu = 0 (the first node; the plugin is black there) is taken at this cosine: its limit.
_MU_FLOOR = 1e-7
#: Rows of the sampling tables (8 per interval of the loss table: the mixture of two rows
#: follows the lobe's change with alpha to the factor SAMPLE_BOUND) and bins per row.
N_SAMPLE_ALPHA = 8 * (N_ALPHA - 1) + 1
N_SAMPLE_BINS = 64
#: Each row's node values are at least this fraction of its largest: where the loss as read is
#: at the quadrature's round-off (1e-15, Beckmann's and the V-cavity's lossless ranges) or zero,
#: the rows about alpha need not follow it, and an unfloored row would leave weights there
#: unbounded; every bin then also carries at least 1.5e-6 of the row's probability, which a
#: float32 CDF resolves.
SAMPLE_FLOOR = 1e-4
#: Bound on the ratio of the lobe's own density in mu, 2 (1 - E(mu)) mu / (1 - E_avg), to the density
#: the sampler draws from (:func:`sampling_density`), for every distribution and masking, alpha 1e-4
#: to 2 and mu in (0, 1]. Largest ratio measured (64 roughnesses per sampling row, 11000 cosines):
#: 1.82 (GGX with V-cavity at alpha 8.8e-4, mu = 1, where the loss as read, 1e-5 of the peak, falls
#: to zero within the table's last interval), 1.26 for GGX with Smith (alpha 1e-4, mu 0.99), 1.10
#: for Beckmann and Phong. Checked by tests/test_cooktorrance.py on a grid of its own.
SAMPLE_BOUND = 2.0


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


@lru_cache(maxsize=None)
def _unit_rule(n: int):
    """Gauss-Legendre nodes and weights on [0, 1] (computed once per n)."""
    return gauss_legendre(n, 0.0, 1.0)


def _phi_bounds(c: float, s: float, cos_m, sin_m):
    """The two lower bounds on cos(phi) of a normal m = (sin_m cos phi, sin_m sin phi, cos_m) for
    wi = (s, 0, c): wo = reflect(wi, m) above the horizon, wo.z = 2 (wi.m) cos_m - c > 0, and
    wi.m > 0. (+-inf where sin_m s = 0: all or no azimuths.)"""
    with np.errstate(divide="ignore", invalid="ignore"):
        d = s * sin_m
        horizon = np.where(d > 0, c * (1.0 - 2.0 * cos_m ** 2) / (2.0 * cos_m * np.where(d > 0, d, 1.0)),
                           np.where(2.0 * cos_m ** 2 > 1.0, -np.inf, np.inf))
        facing = np.where(d > 0, -c * cos_m / np.where(d > 0, d, 1.0), -np.inf)
    return horizon, facing


def _u_rule(distribution: str, alpha: float, c: float, s: float):
    """Nodes and weights in u1 on [0, 1], split where the azimuth interval [0, phi_max] starts,
    ends or changes which bound limits it (the integrand over u1 has kinks there): a scan of
    _SCAN points finds them, and each piece gets _NODES_U Gauss-Legendre nodes through the map
    u = a + (b - a)(3 t^2 - 2 t^3), which also smooths the square-root edges of phi_max."""
    scan = (np.arange(_SCAN) + 0.5) / _SCAN
    cos_m = 1.0 / np.sqrt(1.0 + _tan2_theta_m(distribution, alpha, scan))
    sin_m = np.sqrt(np.maximum(1.0 - cos_m * cos_m, 0.0))
    horizon, facing = (np.clip(np.nan_to_num(v), -1e300, 1e300) for v in _phi_bounds(c, s, cos_m, sin_m))
    breaks = [0.0, 1.0]
    for f in (horizon - 1.0, horizon + 1.0, facing - 1.0, facing + 1.0, horizon - facing):
        k = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0]
        breaks += [float(scan[i] + (scan[i + 1] - scan[i]) * f[i] / (f[i] - f[i + 1])) for i in k]
    breaks = np.unique(np.clip(breaks, 0.0, 1.0))
    t, w = _unit_rule(_NODES_U)
    a, b = breaks[:-1, None], breaks[1:, None]
    u = a + (b - a) * (3.0 * t * t - 2.0 * t ** 3)
    wu = (b - a) * 6.0 * t * (1.0 - t) * w
    return u.ravel(), wu.ravel()


def single_scattering_albedo(distribution: str, masking: str, alpha: float, mu) -> np.ndarray:
    """E(mu) of the F = 1 single-scattering lobe at roughness ``alpha`` (dimensionless).

    For each microfacet normal's polar angle the azimuths whose reflection stays above the
    horizon with wi . m > 0 form one interval [0, phi_max] (by symmetry; :func:`_phi_bounds`):
    the phi nodes are spread over that interval only, and the u1 rule is split where the
    interval's ends move onto or off the circle (:func:`_u_rule`), so that neither rule
    integrates a step or a kink (with them, 96 x 48 nodes were 3.6e-3 off at 89.9 deg,
    alpha 0.003, and converged slowly)."""
    mu = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    x, wx = _unit_rule(_NODES_PHI)
    out = np.empty(mu.shape)
    for k, c in enumerate(mu):
        c = max(float(c), _MU_FLOOR)
        s = math.sqrt(max(1.0 - c * c, 0.0))
        wi = np.array([s, 0.0, c])
        u, wu = _u_rule(distribution, alpha, c, s)
        cos_m = 1.0 / np.sqrt(1.0 + _tan2_theta_m(distribution, alpha, u))
        sin_m = np.sqrt(np.maximum(1.0 - cos_m * cos_m, 0.0))
        lim = np.maximum(*_phi_bounds(c, s, cos_m, sin_m))
        phi_max = np.arccos(np.clip(lim, -1.0, 1.0)) * (lim < 1.0)                   # (U,)
        phi = phi_max[:, None] * x[None, :]                                           # (U, X)
        m = np.stack([sin_m[:, None] * np.cos(phi), sin_m[:, None] * np.sin(phi),
                      np.broadcast_to(cos_m[:, None], phi.shape)], axis=-1)
        wim = m @ wi
        wo = 2.0 * wim[..., None] * m - wi
        ok = (wim > 0) & (wo[..., 2] > 0)
        g = _masking(distribution, masking, alpha, np.broadcast_to(wi, m.shape), wo, m)
        integrand = np.where(ok, g * wim / (c * cos_m[:, None]), 0.0)
        # (u1, u2) on the unit square: u2 = phi / (2 pi); phi over [0, phi_max] counted twice
        out[k] = float(wu @ (phi_max * (integrand @ wx))) / math.pi
    return out


def mu_nodes(alpha: float) -> np.ndarray:
    """The N_MU incidence cosines of the table's row for roughness ``alpha``: uniform in
    p = log(1 + mu / k) / log(1 + 1 / k), k = MU_SCALE alpha, i.e. mu = k expm1(p log1p(1/k)):
    linear in mu below mu ~ k, logarithmic above. E of a smooth surface is a function of about
    alpha / mu (Smith G1 of alpha tan(theta), Walter et al. 2007 [Walter2007], eqs. 27 and 34),
    with a loss 1 - E from O(1) at mu ~ alpha to O((alpha / mu)^2) at mu ~ 1: nodes spread
    evenly in log(mu / alpha) follow it (ratio 1.3 between nodes at alpha 1e-4), where a grid
    uniform in mu put the whole fall of E between its first two nodes (0.001 and 0.032)."""
    k = MU_SCALE * alpha
    p = np.arange(N_MU) / (N_MU - 1)
    return k * np.expm1(p * math.log1p(1.0 / k))


def read_position(mu, alpha, alpha_row):
    """Where the row of roughness ``alpha_row`` is read for (mu, alpha), as its grid coordinate p
    (type-generic; may exceed 1 near mu = 1 when alpha_row > alpha: the caller clamps). For
    smooth surfaces at the cosine mu_r of that row with alpha_row / mu_r = alpha / mu,
    p = log(1 + mu / k) / log(1 + 1 / k_row) (k = MU_SCALE alpha): E of a smooth surface depends
    on about alpha / mu alone, so the two rows about alpha agree there and their blend is close
    to E. For rough ones (where E does not scale so) at mu itself,
    p = log(1 + mu / k_row) / log(1 + 1 / k_row); blended with the weight
    1 / (1 + (alpha / SIMILAR_BELOW)^2) of the first."""
    k_row = MU_SCALE * alpha_row
    # numpy for arrays, math for the Python floats of scalar variants (a numpy scalar would leak
    # into the plugin's Mitsuba types), Dr.Jit's for JIT arrays
    log1p = np.log1p if isinstance(mu, np.ndarray) else math.log1p if isinstance(mu, float) else _warps_log1p
    inv = 1.0 / log1p(1.0 / k_row)
    own = log1p(mu / k_row) * inv
    similar = log1p(mu * (1.0 / (MU_SCALE * alpha))) * inv
    r = alpha * (1.0 / SIMILAR_BELOW)
    return own + (similar - own) / (1.0 + r * r)


def _warps_log1p(x):
    from ._warps import log1p
    return log1p(x)


def texel_position(x, n: int):
    """Texture coordinate of the fractional node index x * (n - 1), x in [0, 1] (type-generic)."""
    return (x * (n - 1) + 0.5) / n


def _ops(x):
    """(log, exp, sqrt, select) for numpy values, for Python floats (those of scalar variants: a numpy
    scalar would leak into the plugin's Mitsuba types), or for Dr.Jit arrays."""
    if isinstance(x, (np.ndarray, np.floating)):
        return np.log, np.exp, np.sqrt, np.where
    if isinstance(x, (int, float)):
        return math.log, math.exp, math.sqrt, lambda c, a, b: a if c else b
    import drjit as dr
    return dr.log, dr.exp, dr.sqrt, dr.select


def alpha_coordinate(alpha, alpha_max: float):
    """The tables' roughness coordinate y in [0, 1] (type-generic): logarithmic from the
    plugins' floor 1e-4 to ALPHA_SPLIT (the first Y_SPLIT of y), then linear in sqrt(alpha) to
    alpha_max. The losses of smooth surfaces scale about as alpha^2 (Smith G1's tail, Walter
    et al. 2007 [Walter2007], eq. 34), which a grid linear in sqrt(alpha) would read 20 times
    too coarsely between its first two rows (1e-4 and 2e-3)."""
    log, _, sqrt, select = _ops(alpha)
    lo = Y_SPLIT * log(alpha * (1.0 / ALPHA_FLOOR)) / math.log(ALPHA_SPLIT / ALPHA_FLOOR)
    s0, s1 = math.sqrt(ALPHA_SPLIT), math.sqrt(alpha_max)
    hi = Y_SPLIT + (1.0 - Y_SPLIT) * (sqrt(alpha) - s0) / (s1 - s0)
    y = select(alpha <= ALPHA_SPLIT, lo, hi)
    return select(y < 0.0, 0.0 * y, select(y > 1.0, 0.0 * y + 1.0, y))


def coordinate_alpha(y, alpha_max: float):
    """The inverse of :func:`alpha_coordinate` (type-generic)."""
    _, exp, _, select = _ops(y)
    lo = ALPHA_FLOOR * exp(y * (math.log(ALPHA_SPLIT / ALPHA_FLOOR) / Y_SPLIT))
    s0, s1 = math.sqrt(ALPHA_SPLIT), math.sqrt(alpha_max)
    r = s0 + (y - Y_SPLIT) * ((s1 - s0) / (1.0 - Y_SPLIT))
    return select(y <= Y_SPLIT, lo, r * r)


def row_alpha(j, alpha_max: float, n: int = None):
    """Roughness of row ``j`` of a table of ``n`` rows (N_ALPHA by default) (type-generic)."""
    n = N_ALPHA if n is None else n
    return coordinate_alpha(j * (1.0 / (n - 1)), alpha_max)


def alpha_nodes(distribution: str) -> np.ndarray:
    """The table's roughness rows (:func:`row_alpha`)."""
    return row_alpha(np.arange(N_ALPHA, dtype=np.float64), ALPHA_GRID_MAX[distribution])


def avg_alphas(distribution: str) -> np.ndarray:
    """The roughnesses of the E_avg table, N_AVG nodes uniform in :func:`alpha_coordinate`,
    read linearly as the plugin's 1-D texture does."""
    return row_alpha(np.arange(N_AVG, dtype=np.float64), ALPHA_GRID_MAX[distribution], N_AVG)


def row_blend(distribution: str, alpha: float):
    """(j, t): the plugin reads rows j and j + 1 of the table with weights 1 - t and t
    (linear in :func:`alpha_coordinate`, as the texture's node spacing)."""
    y = float(alpha_coordinate(float(alpha), ALPHA_GRID_MAX[distribution])) * (N_ALPHA - 1)
    j = min(int(math.floor(y)), N_ALPHA - 2)
    return j, y - j


def _read(loss: np.ndarray, distribution: str, mu, alpha: float):
    """1 - E as the plugin reads it (float64): rows j and j + 1 about alpha, each at
    :func:`read_position`, blended by :func:`row_blend`."""
    j, t = row_blend(distribution, alpha)
    alphas = alpha_nodes(distribution)
    grid = np.arange(N_MU) / (N_MU - 1)
    e = [np.interp(np.minimum(read_position(mu, alpha, float(alphas[r])), 1.0), grid, loss[r]) for r in (j, j + 1)]
    return (1.0 - t) * e[0] + t * e[1]


def _average_loss(loss: np.ndarray, distribution: str, alpha: float) -> float:
    """1 - E_avg = 2 int_0^1 (1 - E(mu)) mu dmu of E exactly as the plugin reads it at roughness
    ``alpha`` (:func:`_read`): then
    int (1 - E(mu_o)) cos_o dwo / (pi (1 - E_avg)) = 1, the normalization of Kulla & Conty's
    lobe, for the table itself. Gauss-Legendre, 8 nodes on each piece, where the loss is
    piecewise linear in p and mu(q) rational and smooth. Taken as the loss,
    not as 1 - E_avg: for alpha 1e-3 it is about 1e-6, a few float32 ulps of E_avg."""
    k = MU_SCALE * alpha
    x, w = _unit_rule(8)
    # over v = log(1 + mu / k) in [0, log(1 + 1/k)] (the table's own coordinate, scaled), in
    # _AVG_PIECES pieces: the read is linear in p between the rows' nodes; its kinks cost below
    # 1e-6 relative
    edges = np.linspace(0.0, math.log1p(1.0 / k), _AVG_PIECES + 1)
    a, b = edges[:-1, None], edges[1:, None]
    v = (a + (b - a) * x).ravel()
    wv = ((b - a) * w).ravel()
    mu = k * np.expm1(v)
    dmu_dv = k * np.exp(v)
    return 2.0 * float(np.sum(wv * _read(loss, distribution, mu, alpha) * mu * dmu_dv))


@lru_cache(maxsize=None)
def loss_tables(distribution: str, masking: str) -> tuple[np.ndarray, np.ndarray]:
    """(1 - E on the (alpha, p) grid, shape (N_ALPHA, N_MU); 1 - E_avg on the finer alpha grid
    of :func:`avg_alphas`, (N_AVG,)), both in [0, 1]; cached per (distribution, masking). The
    losses, not the albedos, so that float32 keeps their relative precision for smooth surfaces."""
    albedo = np.array([single_scattering_albedo(distribution, masking, float(a), mu_nodes(float(a)))
                       for a in alpha_nodes(distribution)])
    loss = np.clip(1.0 - albedo, 0.0, 1.0)
    avg = np.array([_average_loss(loss, distribution, float(a)) for a in avg_alphas(distribution)])
    return loss, np.clip(avg, 0.0, 1.0)


class SamplingTables(NamedTuple):
    """The sampling tables of :func:`sampling_tables` (float32 values, as float64 arrays)."""

    k: np.ndarray        # (N_SAMPLE_ALPHA,): the rows' k = MU_SCALE alpha_r of p = log(1 + mu/k) / log(1 + 1/k)
    log_scale: np.ndarray  # (N_SAMPLE_ALPHA,): log(1 + 1/k)
    density: np.ndarray  # (N_SAMPLE_ALPHA, N_SAMPLE_BINS + 1): node values of the density in p (shape within a bin)
    cdf: np.ndarray      # (N_SAMPLE_ALPHA, N_SAMPLE_BINS + 1): 0 ... 1, the probability of each bin


def _f32(x):
    return np.asarray(x, dtype=np.float32).astype(np.float64)


@lru_cache(maxsize=None)
def sampling_tables(distribution: str, masking: str) -> SamplingTables:
    """Tables that sample mu in proportion to (1 - E(mu)) mu, the loss as the plugin reads it
    (Kulla & Conty 2017 [KullaConty2017]: the compensation lobe's dependence on the outgoing
    direction). Row r, at roughness alpha_r = row_alpha(r, alpha_max, N_SAMPLE_ALPHA), is a
    piecewise-linear density in p = log(1 + mu/k) / log(1 + 1/k), k = MU_SCALE alpha_r, with
    node values (1 - E(mu)) mu dmu/dp = (1 - E(mu)) mu (mu + k) log(1 + 1/k) at
    p = 0, 1/N_SAMPLE_BINS, ..., 1, floored at SAMPLE_FLOOR of the row's largest. The bins'
    probabilities are the CDF's float32 steps; within a bin the density is linear in p between
    its two node values (its shape, exactly what the sampler inverts: :func:`sampling_density`).
    Cached per (distribution, masking)."""
    loss, _ = loss_tables(distribution, masking)
    rows = row_alpha(np.arange(N_SAMPLE_ALPHA, dtype=np.float64), ALPHA_GRID_MAX[distribution], N_SAMPLE_ALPHA)
    k = _f32(MU_SCALE * rows)
    log_scale = _f32(np.log1p(1.0 / k))
    p = np.arange(N_SAMPLE_BINS + 1) / N_SAMPLE_BINS
    density = np.empty((N_SAMPLE_ALPHA, N_SAMPLE_BINS + 1))
    cdf = np.empty_like(density)
    for r, alpha in enumerate(rows):
        mu = np.minimum(k[r] * np.expm1(p * log_scale[r]), 1.0)
        h = _read(loss, distribution, mu, float(alpha)) * mu * (mu + k[r]) * log_scale[r]
        h = np.maximum(h, SAMPLE_FLOOR * h.max())
        mass = np.cumsum(0.5 * (h[1:] + h[:-1]))
        density[r] = _f32(h / mass[-1] * N_SAMPLE_BINS)
        cdf[r] = np.concatenate([[0.0], _f32(mass / mass[-1])])
        cdf[r, -1] = 1.0
    return SamplingTables(k, log_scale, density, cdf)


def sampling_density(tables: SamplingTables, distribution: str, mu, alpha: float) -> np.ndarray:
    """The density per unit mu (float64) that the plugin draws mu from at roughness ``alpha``
    (at least 1e-4): the mixture of rows j and j + 1 about alpha with the weights 1 - t and t of
    the linear read in :func:`alpha_coordinate`. Per steradian it is this over 2 pi."""
    mu = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    y = float(alpha_coordinate(max(float(alpha), ALPHA_FLOOR), ALPHA_GRID_MAX[distribution])) * (N_SAMPLE_ALPHA - 1)
    j = min(int(math.floor(y)), N_SAMPLE_ALPHA - 2)
    t = y - j
    out = np.zeros(mu.shape)
    for r, weight in ((j, 1.0 - t), (j + 1, t)):
        x = np.clip(np.log1p(mu / tables.k[r]) / tables.log_scale[r], 0.0, 1.0) * N_SAMPLE_BINS
        b = np.minimum(np.floor(x), N_SAMPLE_BINS - 1).astype(int)
        s = x - b
        h0, h1 = tables.density[r, b], tables.density[r, b + 1]
        step = tables.cdf[r, b + 1] - tables.cdf[r, b]
        in_p = step * N_SAMPLE_BINS * (h0 + s * (h1 - h0)) / (0.5 * (h0 + h1))
        out += weight * in_p / ((mu + tables.k[r]) * tables.log_scale[r])
    return out


def lookup(loss: np.ndarray, avg_loss: np.ndarray, distribution: str, mu, alpha: float):
    """(E(mu), E_avg) at roughness ``alpha`` as the plugin reads them (float64, for checks)."""
    alpha = max(alpha, 1e-4)
    e = 1.0 - _read(loss, distribution, np.asarray(mu, np.float64), alpha)
    y = float(alpha_coordinate(float(alpha), ALPHA_GRID_MAX[distribution])) * (N_AVG - 1)
    return e, 1.0 - float(np.interp(y, np.arange(N_AVG), avg_loss))


# --- on the device: what the plugin reads (Dr.Jit, the current variant) ------------------------

def multiple_scattering_fresnel(f_avg, loss_avg):
    """Kulla & Conty's (2017) [KullaConty2017] F_ms = F_avg^2 E_avg / (1 - F_avg (1 - E_avg)), the
    energy of the second and later bounces over the lobe's own energy 1 - E_avg (1 for F = 1)."""
    return f_avg * f_avg * (1.0 - loss_avg) / (1.0 - f_avg * loss_avg)


class Compensation:
    """The tables of one (distribution, masking) on the device and the kernels that read them:
    :meth:`loss` (1 - E(mu) at roughness au), :meth:`loss_avg` (1 - E_avg), :meth:`sample` (a
    direction drawn in proportion to (1 - E(mu_o)) mu_o) and :meth:`pdf` (its density)."""

    def __init__(self, distribution: str, masking: str):
        import drjit as dr
        import mitsuba as mi

        from ._props import float_table

        # the losses 1 - E and 1 - E_avg: float32 keeps their precision
        table, avg = loss_tables(distribution, masking)
        linear = dict(filter_mode=dr.FilterMode.Linear, wrap_mode=dr.WrapMode.Clamp)
        self.m_E = mi.Texture2f(mi.TensorXf(table.astype("float32")[..., None]), **linear)
        self.m_Eavg = mi.Texture1f(mi.TensorXf(avg.astype("float32")[:, None]), **linear)
        self.m_alpha_max = ALPHA_GRID_MAX[distribution]
        # the sampler of the compensation lobe, in proportion to (1 - E(mu_o)) mu_o
        tables = sampling_tables(distribution, masking)
        self.m_k, self.m_log_scale = float_table(tables.k), float_table(tables.log_scale)
        self.m_density, self.m_cdf = float_table(tables.density), float_table(tables.cdf)

    def loss_avg(self, au):
        """1 - E_avg at roughness au (its N_AVG-node table, read linearly)."""
        import mitsuba as mi
        # the tables' alpha nodes are uniform in alpha_coordinate
        pos = texel_position(alpha_coordinate(au, self.m_alpha_max), N_AVG)
        return self.m_Eavg.eval(mi.Point1f(pos))[0]

    def loss(self, mu, au):
        """1 - E(mu) of the F = 1 single-scattering lobe at roughness au, from the table: its
        rows j and j + 1 about au (linear in its roughness coordinate), each read where its cosine has the
        same alpha / mu for smooth surfaces (:func:`read_position`; :func:`_read` is the same in float64)."""
        import drjit as dr
        import mitsuba as mi
        # a cosine below the horizon (a lane the caller selects away) is read at 0: in a scalar
        # variant log1p(mu / k) of mu < -k would raise instead
        mu = dr.clip(mu, 0.0, 1.0)
        y = alpha_coordinate(au, self.m_alpha_max) * (N_ALPHA - 1)
        j = dr.minimum(dr.floor(y), N_ALPHA - 2)
        t = y - j
        out = 0.0
        for offset, weight in ((0.0, 1.0 - t), (1.0, t)):
            row = j + offset
            x = dr.minimum(read_position(mu, au, row_alpha(row, self.m_alpha_max)), 1.0)
            # (row + 0.5) / N_ALPHA is a row's centre: the bilinear read takes that row alone
            pos = mi.Point2f(texel_position(x, N_MU), (row + 0.5) / N_ALPHA)
            out = out + weight * self.m_E.eval(pos)[0]
        return out

    def rows(self, au):
        """(j, t): the sampler draws from row j or j + 1 of its tables with probabilities 1 - t
        and t (linear in the roughness coordinate)."""
        import drjit as dr
        import mitsuba as mi
        y = alpha_coordinate(au, self.m_alpha_max) * (N_SAMPLE_ALPHA - 1)
        j = dr.minimum(dr.floor(y), N_SAMPLE_ALPHA - 2)
        return mi.UInt32(j), y - j

    def row_pdf(self, row, mu):
        """Density per unit mu of one row of the sampler: the piecewise-linear density in the
        row's p = log(1 + mu/k) / log(1 + 1/k), each bin with the probability of its CDF step
        (exactly what :meth:`sample_mu` draws), times dp/dmu."""
        import drjit as dr
        import mitsuba as mi

        from ._props import gather_table
        k = gather_table(self.m_k, row)
        scale = gather_table(self.m_log_scale, row)
        x = dr.clip(_warps_log1p(mu / k) / scale, 0.0, 1.0) * N_SAMPLE_BINS
        b = dr.minimum(dr.floor(x), N_SAMPLE_BINS - 1)
        s = x - b
        at = row * (N_SAMPLE_BINS + 1) + mi.UInt32(b)
        h0, h1 = gather_table(self.m_density, at), gather_table(self.m_density, at + 1)
        step = gather_table(self.m_cdf, at + 1) - gather_table(self.m_cdf, at)
        in_p = step * N_SAMPLE_BINS * (h0 + s * (h1 - h0)) / (0.5 * (h0 + h1))
        return in_p / ((mu + k) * scale)

    def pdf(self, au, cos_o, active):
        """Solid-angle density of the sampler (the mixture of its two rows about au, uniform in
        azimuth): the density in mu over 2 pi."""
        import drjit as dr

        from ._warps import INV_TWO_PI
        j, t = self.rows(au)
        mu = dr.clip(cos_o, 0.0, 1.0)  # guarded: scalar variants evaluate inactive lanes too
        p = (1.0 - t) * self.row_pdf(j, mu) + t * self.row_pdf(j + 1, mu)
        return dr.select(active, p * INV_TWO_PI, 0.0)

    def sample_mu(self, au, u_row, u_mu):
        """mu drawn from the sampler's density (Kulla & Conty 2017 [KullaConty2017]: in
        proportion to (1 - E(mu)) mu): row j + 1 where u_row < t, else row j; the bin by the row's
        CDF; within the bin p by inverting the linear density's quadratic CDF; mu = k expm1(p log(1 + 1/k))."""
        import drjit as dr
        import mitsuba as mi

        from ._props import gather_table
        from ._warps import expm1
        j, t = self.rows(au)
        row = dr.select(u_row < t, j + 1, j)
        base = row * (N_SAMPLE_BINS + 1)
        b = dr.binary_search(0, N_SAMPLE_BINS - 1,
                             lambda i: gather_table(self.m_cdf, base + i + 1) <= u_mu)
        at = base + b
        c0, c1 = gather_table(self.m_cdf, at), gather_table(self.m_cdf, at + 1)
        h0, h1 = gather_table(self.m_density, at), gather_table(self.m_density, at + 1)
        r = dr.clip((u_mu - c0) / (c1 - c0), 0.0, 1.0)
        # the root s in [0, 1] of h0 s + (h1 - h0) s^2 / 2 = r (h0 + h1) / 2, in the form
        # without cancellation (h0 = h1 gives s = r; h0 = 0 gives sqrt(r))
        s = r * (h0 + h1) / (h0 + dr.sqrt(dr.maximum(h0 * h0 + r * (h1 * h1 - h0 * h0), 0.0)))
        p = (mi.Float(b) + dr.minimum(s, 1.0)) * (1.0 / N_SAMPLE_BINS)
        k = gather_table(self.m_k, row)
        return dr.minimum(k * expm1(p * gather_table(self.m_log_scale, row)), 1.0)

    def sample(self, au, u_row, sample2):
        """A direction drawn from the sampler: mu by :meth:`sample_mu`, the azimuth uniform."""
        import drjit as dr
        import mitsuba as mi
        mu = self.sample_mu(au, u_row, sample2.x)
        sin_o = dr.safe_sqrt((1.0 - mu) * (1.0 + mu))
        s_phi, c_phi = dr.sincos(2.0 * math.pi * sample2.y)
        return mi.Vector3f(sin_o * c_phi, sin_o * s_phi, mu)
