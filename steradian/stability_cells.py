"""The measurements behind :mod:`steradian.compare.stability` (needs a Mitsuba variant set; the core renders, compare judges).

One function per kind of cell; each takes the cell (a frozen dataclass) and returns
a dict of plain floats, ints and strings. The figures and their tolerances are
described in the docstring of :mod:`steradian.compare.stability`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .quadrature import gauss_legendre

__all__ = ["init_worker", "measure_bsdf", "measure_warnspot", "measure_point", "measure_area", "measure_lobe",
           "LOBE_STRATEGIES", "LOBE_VIEW_DEG", "Grid", "GridDomain",
           "quadrature_nodes", "bsdf_grid", "float32_node_shift", "quadrature_rotations", "QUAD_ROTATIONS"]

F32_EPS = float(np.finfo(np.float32).eps)  # 2^-23
F32_MAX = float(np.finfo(np.float32).max)  # 3.4e38
F32_TINY = float(np.finfo(np.float32).tiny)  # 1.2e-38, the smallest normal float32
#: Rows of the chi-square grid (Mitsuba's harness makes it ``rows / 2`` azimuth columns); even,
#: so that :attr:`Grid.y_split` = 0.9 is a row boundary.
CHI2_ROWS = 100
CHI2_IRES = 10  # trapezoid points per cell side (the density's steps lie on cell boundaries)
#: Trapezoid points per cell side of the re-test's integrations (8 and 16 x CHI2_IRES): a step or an
#: infinite slope of the pdf inside a cell (Phong's max(cos, 0)^n about the mirror direction at n <= 0.1,
#: cut on a great circle no row follows) costs the rule O(1/ires) of the cell's mass. Both must pass:
#: the integral has converged where the failure was the rule's (Phong at exponent 0 and 89.9 deg: p 0.89
#: and 0.91), not where it is the pdf's (Mitsuba's roughplastic at alpha 0.1 and 89.9 deg, whose pdf
#: puts mass just below the horizon: p 0.37 and 0.003, since a node row of the finer rule reads 0 there).
CHI2_IRES_FINE = (80, 160)
#: Composite Gauss-Legendre rule of the albedo and pdf quadratures: panels in y over the warped rows
#: (twice as many in x, an eighth below the horizon), nodes per panel: 144 x 288 nodes above the
#: horizon. Its error estimate is the rule with half the panels.
QUAD_PANELS, QUAD_NODES = 24, 6
#: Rotated copies of the albedo quadrature where the float32 rounding of its node directions
#: matters (:func:`quadrature_rotations`); their spread is that rounding's error.
QUAD_ROTATIONS = 16
#: A single rule's float32 error, measured against the same rule in float64: at most 1/30 of
#: :func:`float32_node_shift` (alpha 1e-4: 1/39 at 85 deg, 1/70 at 89 deg; alpha 3e-4, 80 deg:
#: 1/30; the spread over rotated copies about 1/100). Rotated copies are taken where that
#: bound, shift / 30, exceeds the relative error the atlas credits every rule with, 1e-5
#: (QUAD_FLOOR, compare/stability.py).
QUAD_ROTATE_SHIFT = 30 * 1e-5
#: Independent runs of the exact control per grid in the chi-square re-test (:func:`_exact_controls`),
#: judged together at the Sidak level 1 - 0.99^(1/3) = 0.0033 on their smallest p (family-wise 1 %).
CONTROL_RUNS = 3


def reciprocity_tol(n_eff: float) -> float:
    """float32 tolerance of |f(wi, wo) - f(wo, wi)| / max f: c^n carries about n ulps of its base's
    error (4 n eps, as the plugin tests use), 1e-5 for the rest; capped at 1e-2 (beyond, float32
    cannot resolve the lobe and any larger asymmetry is reported as a failure)."""
    return min(4.0 * n_eff * F32_EPS + 1e-5, 1e-2)


def _mi():
    import drjit as dr
    import mitsuba as mi
    return mi, dr


def _direction(theta_deg: float) -> list[float]:
    t = math.radians(theta_deg)
    return [math.sin(t), 0.0, math.cos(t)]


def _bad(*arrays) -> tuple[int, int, int]:
    """(NaN, Inf, negative) counts over numpy arrays."""
    nan = inf = neg = 0
    for a in arrays:
        a = np.asarray(a, float)
        nan += int(np.isnan(a).sum())
        inf += int(np.isinf(a).sum())
        neg += int((a < 0).sum())
    return nan, inf, neg


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


# --- the warped spherical grid ---------------------------------------------------------------------

def _backend(xp: str):
    """The handful of functions the grid needs, from numpy (float64 quadrature) or Dr.Jit (the harness)."""
    if xp == "np":
        return SimpleNamespace(sinh=np.sinh, asinh=np.arcsinh, cosh=np.cosh, atan2=np.arctan2, select=np.where,
                               sqrt=lambda x: np.sqrt(np.maximum(x, 0.0)), sin=np.sin, cos=np.cos)
    import drjit as dr
    return SimpleNamespace(sinh=dr.sinh, asinh=dr.asinh, cosh=dr.cosh, atan2=dr.atan2, select=dr.select,
                           sqrt=dr.safe_sqrt, sin=dr.sin, cos=dr.cos)


@dataclass(frozen=True)
class Grid:
    """A separable warp of Mitsuba's spherical chi-square domain p = (x, y) in [-pi, pi] x [-1, 1].

    Rows: u = 1 - cos(theta) about the frame's ``n``. y in [-1, y_split] covers u in
    [0, u_split] with u(t) = u0 + w_u sinh(k_u (t - t0)), t = (y + 1)/(y_split + 1) (rows
    crowd about the lobe's centre u0, width w_u); y in [y_split, 1] covers u in [u_split, 2]
    linearly. u_split is a row boundary: put the step of the density there (the horizon
    of a BSDF, the cutoff of a spot), which the harness's trapezoid rule integrates
    exactly only on a cell boundary. Columns: phi = w_phi sinh(k_phi x / pi) about
    azimuth 0 (linear where w_phi >= pi).
    Not area-preserving: d omega = (du/dy)(dphi/dx) dx dy (:meth:`jacobian`).
    Frame: (s, t, n) as tuples; phi is measured from s.
    """

    s: tuple
    t: tuple
    n: tuple
    u0: float
    w_u: float
    w_phi: float
    u_split: float = 1.0
    y_split: float = 0.9  # 95 of 100 rows for [0, u_split]

    @staticmethod
    def about(frame, u0, delta, u_split=1.0, squeeze=1.0):
        """A grid for a lobe of angular half-width ``delta`` (rad) centred at u0 (on azimuth 0),
        ``squeeze`` times narrower across the plane of incidence (a half-vector lobe at
        incidence theta_i: wo = 2 (wi.h) h - wi moves sideways by 2 cos(theta_i) per radian of h)."""
        sin_a = math.sqrt(max(u0 * (2.0 - u0), 0.0))
        w_u = min(sin_a * delta + 0.5 * delta * delta, u_split)
        w_phi = min(math.pi, delta * squeeze / max(sin_a, delta))
        y_split = 1.0 if u_split >= 2.0 else 0.9
        return Grid(*frame, u0=min(u0, u_split), w_u=max(w_u, 1e-12), w_phi=w_phi, u_split=min(u_split, 2.0),
                    y_split=y_split)

    @property
    def k_u(self):
        return math.asinh(self.u0 / self.w_u) + math.asinh((self.u_split - self.u0) / self.w_u)

    @property
    def t0(self):
        return math.asinh(self.u0 / self.w_u) / self.k_u

    @property
    def k_phi(self):
        return math.asinh(math.pi / self.w_phi)

    def u_phi(self, x, y, xp):
        """(u, phi, du/dy * dphi/dx) at parameters (x, y)."""
        b = _backend(xp)
        t = (y + 1.0) * (1.0 / (self.y_split + 1.0))
        arg = self.k_u * (t - self.t0)
        u = self.u0 + self.w_u * b.sinh(arg)
        du = self.w_u * self.k_u * b.cosh(arg) / (self.y_split + 1.0)
        if self.y_split < 1.0:
            scale = (2.0 - self.u_split) / (1.0 - self.y_split)
            lower = y > self.y_split
            u = b.select(lower, self.u_split + (y - self.y_split) * scale, u)
            du = b.select(lower, scale, du)
        if self.w_phi >= math.pi:
            return u, x, du
        phi = self.w_phi * b.sinh(self.k_phi * x / math.pi)
        return u, phi, du * self.w_phi * self.k_phi * b.cosh(self.k_phi * x / math.pi) / math.pi

    def xy(self, u, phi, xp):
        """The inverse map: parameters (x, y) of (u, phi)."""
        b = _backend(xp)
        x = phi if self.w_phi >= math.pi else math.pi * b.asinh(phi / self.w_phi) / self.k_phi
        y = (self.t0 + b.asinh((u - self.u0) / self.w_u) / self.k_u) * (self.y_split + 1.0) - 1.0
        if self.y_split < 1.0:
            y = b.select(u > self.u_split, self.y_split + (u - self.u_split) * (1.0 - self.y_split)
                         / (2.0 - self.u_split), y)
        return x, y

    def directions(self, x, y, xp="np"):
        """Unit vectors (3 arrays) and the Jacobian at parameters (x, y)."""
        b = _backend(xp)
        u, phi, jac = self.u_phi(x, y, xp)
        sin_t = b.sqrt(u * (2.0 - u))
        lx, ly, lz = b.cos(phi) * sin_t, b.sin(phi) * sin_t, 1.0 - u
        return [lx * self.s[i] + ly * self.t[i] + lz * self.n[i] for i in range(3)], jac


class GridDomain:
    """:class:`Grid` as a ``mitsuba.chi2`` domain (bounds, aspect, map_forward, map_backward)."""

    def __init__(self, grid: Grid):
        self.grid = grid
        self.mi, self.dr = _mi()

    def bounds(self):
        return self.mi.ScalarBoundingBox2f([-math.pi, -1.0], [math.pi, 1.0])

    def aspect(self):
        return 2

    def map_forward(self, p):
        (wx, wy, wz), _ = self.grid.directions(p.x, p.y, "dr")
        return self.mi.Vector3f(wx, wy, wz)

    def _xy(self, w):
        dr, g = self.dr, self.grid
        lx = w.x * g.s[0] + w.y * g.s[1] + w.z * g.s[2]
        ly = w.x * g.t[0] + w.y * g.t[1] + w.z * g.t[2]
        lz = w.x * g.n[0] + w.y * g.n[1] + w.z * g.n[2]
        # 1 - cos = sin^2 / (1 + cos) keeps its relative precision near the pole
        u = dr.select(lz > 0, (lx * lx + ly * ly) / (1.0 + lz), 1.0 - lz)
        x, y = g.xy(u, dr.atan2(ly, lx), "dr")
        if g.u_split == 1.0 and g.y_split < 1.0:
            # the horizon is a row boundary: a direction above it (lz > 0, a sign float32 keeps) stays in
            # the rows above it. Its float32 u rounds to 1 for lz < 3e-8 (and |w| != 1 can push it past
            # 1), which put samples of a grazing lobe in the first row below the horizon, where the pdf
            # integrates to 0, and the harness rejected them as "samples in a cell with expected frequency 0"
            y = dr.select(lz > 0, dr.minimum(y, g.y_split - 1e-6), y)
        return dr.clip(x, -math.pi, math.pi), dr.clip(y, -1.0, 1.0)

    def map_backward(self, w):
        x, y = self._xy(w)
        return self.mi.Vector2f(x, y)

    def jacobian(self, w):
        x, y = self._xy(w)
        return self.grid.u_phi(x, y, "dr")[2]

    def wrap_pdf(self, pdf_func):
        """The density per unit parameter area, as the harness integrates it."""
        return lambda w: pdf_func(w) * self.jacobian(w)


def quadrature_nodes(grid: Grid, panels: int, nodes: int, upper_only: bool):
    """Directions (N, 3) and solid-angle weights (N,) of a composite Gauss-Legendre rule on ``grid``
    (float64): ``panels`` panels in y (over the warped rows only if ``upper_only``) and
    2 ``panels`` in x, ``nodes`` points each."""
    def composite(a, b, k):
        edges = np.linspace(a, b, k + 1)
        parts = [gauss_legendre(nodes, lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    ys, wy = composite(-1.0, grid.y_split if upper_only else 1.0, panels)
    if not upper_only and grid.y_split < 1.0:  # a panel edge on the step at y_split
        y1, w1 = composite(-1.0, grid.y_split, panels)
        y2, w2 = composite(grid.y_split, 1.0, max(1, panels // 8))
        ys, wy = np.concatenate([y1, y2]), np.concatenate([w1, w2])
    xs, wx = composite(-math.pi, math.pi, 2 * panels)
    X, Y = np.meshgrid(xs, ys)
    d, jac = grid.directions(X.ravel(), Y.ravel(), "np")
    return np.stack(d, -1), (np.outer(wy, wx).ravel() * jac)


# --- BSDF cells -------------------------------------------------------------------------------------

def _si(mi, dr, wi, n):
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(wi) if not isinstance(wi, np.ndarray) else _vec(mi, wi)
    si.uv = mi.Point2f(0.5, 0.5)
    if mi.is_spectral:
        si.wavelengths = mi.Spectrum(450.0, 520.0, 610.0, 680.0)
    return si


def _vec(mi, a):
    a = np.ascontiguousarray(np.asarray(a, np.float32).T)
    return mi.Vector3f(a[0], a[1], a[2])


def _channel_mean(x) -> np.ndarray:
    a = np.asarray(x, np.float64)
    return a.mean(axis=0) if a.ndim == 2 else a


def bsdf_grid(theta_deg: float, n_eff: float) -> Grid:
    """The grid for a BSDF lit from azimuth 0 at ``theta_deg``: centred on the mirror direction
    (every lobe here peaks near it), the horizon on a row boundary, half-width 1/sqrt(n_eff)
    (cos^n falls to exp(-1/2) there)."""
    t = math.radians(theta_deg)
    frame = ((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))  # azimuth 0 = the mirror side
    delta = 1.0 / math.sqrt(n_eff)
    return Grid.about(frame, 2.0 * math.sin(0.5 * t) ** 2, delta, u_split=1.0, squeeze=max(math.cos(t), delta))


def _run_chi2(grid, sample_func, pdf_func, count, seed, rows=CHI2_ROWS, ires=CHI2_IRES) -> dict:
    from mitsuba.chi2 import ChiSquareTest

    domain = GridDomain(grid)
    test = ChiSquareTest(domain, sample_func, domain.wrap_pdf(pdf_func), sample_dim=3, res=rows,
                         ires=ires, sample_count=count, seed=seed)
    ok = test.run(0.01, quiet=True)
    notes = [line for line in test.messages.splitlines() if "Failure" in line or "outside" in line
             or "negative" in line or "greater" in line]
    return {"chi2_p": _finite_or_none(test.p_value), "chi2_ok": bool(ok), "chi2_harness_fail": bool(test.fail),
            "chi2_note": "; ".join(notes), "chi2_pdf_sum": _finite_or_none(test.pdf_sum[0]),
            "chi2_pdf_below": _pdf_below_split(test, grid, rows, count)}


def _pdf_below_split(test, grid, rows, count) -> float:
    """The harness's integral of the pdf over the rows past the grid's step (a BSDF's horizon), where
    a one-sided BSDF's samples never go: mass there is a mismatch no integration rule explains."""
    if grid.y_split >= 1.0:
        return 0.0
    first = int(round((grid.y_split + 1.0) * 0.5 * rows))  # the row that starts at y_split
    table = np.asarray(test.pdf, np.float64).reshape(rows, -1)
    return float(table[first:].sum() / count)


def _chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, rows=CHI2_ROWS, scale=1, ires=CHI2_IRES) -> dict:
    """Chi-square of the BSDF's sampling against ``pdf_bsdf`` on ``grid`` (``rows`` rows, ``scale``
    times the cell's samples, ``ires`` trapezoid nodes per cell side for the pdf's integral)."""
    ctx = mi.BSDFContext()

    def sample_func(s):
        si = _si(mi, dr, wi, dr.width(s))
        bs, w = bsdf.sample(ctx, si, s[0], mi.Point2f(s[1], s[2]))
        valid = dr.any(w != 0.0)
        # a rejected sample carries weight 0; its direction is arbitrary (keep it in the domain)
        return dr.select(valid, bs.wo, mi.Vector3f(0.0, 0.0, 1.0)), dr.select(valid, 1.0, 0.0)

    def pdf_func(wo):
        return pdf_bsdf.pdf(ctx, _si(mi, dr, wi, dr.width(wo)), wo)

    return _run_chi2(grid, sample_func, pdf_func, scale * cell.chi2_samples, cell.seed + scale - 1, rows, ires)


def _vmf_local(mi, dr, s, kappa):
    """A direction about +z with the von Mises-Fisher density (Fisher 1953) of concentration
    ``kappa``, and its ``1 - cos(theta)``. The inversion 1 - cos = -log(u + (1 - u) e^(-2 kappa)) / kappa
    (W. Jakob, "Numerically stable sampling of the von Mises Fisher distribution on S^2", 2012)
    forms 1 - cos itself: Mitsuba's ``warp.square_to_von_mises_fisher`` forms cos = 1 + log(...)/kappa,
    a float32 cosine whose 1 - cos keeps only float32's absolute eps (6e-8), and fails the harness
    from kappa 1e4 at 89.9 deg and 1e5 at 45 deg (p = 0, where this form passes to kappa 1e8)."""
    u = s[2]
    gap = dr.minimum(-dr.log(dr.maximum(dr.fma(1.0 - u, math.exp(-2.0 * kappa), u), 1e-37)) * (1.0 / kappa), 2.0)
    sin_t = dr.safe_sqrt(gap * (2.0 - gap))
    sin_p, cos_p = dr.sincos(2.0 * math.pi * s[1])
    return mi.Vector3f(cos_p * sin_t, sin_p * sin_t, 1.0 - gap), gap


def _exact_control(mi, dr, theta_deg, kappa, grid, count, seed, rows=CHI2_ROWS, half_vector=False) -> dict:
    """The harness on a sampler whose pdf is exact, of the BSDF's shape, on the cell's own grid: a
    von Mises-Fisher lobe (Fisher 1953) of concentration ``kappa`` (exp(kappa (cos - 1)) ~ cos^n for
    kappa = n) about the mirror direction (Phong's shape), or with ``half_vector`` of half vectors
    about the normal, reflected (wo = 2 (wi.h) h - wi, density p(h) / (4 wo.h): Walter et al. 2007,
    eq. 14), the shape of Blinn's and every microfacet lobe, narrower across the plane of incidence
    at grazing by 2 cos(theta_i). Cut at the horizon (samples below carry weight 0, as a BSDF's
    rejected ones). The densities take 1 - cos from |a - w|^2 / 2 or (x^2 + y^2) / (1 + z), which
    keep float32's relative precision near the peak. If this fails where a BSDF fails, the failure
    is the harness's (its grid, or float32 directions that cannot carry a lobe that narrow)."""
    kappa = float(min(kappa, 1e9))  # the cells' own cap of n_eff
    norm = kappa / (2.0 * math.pi * -math.expm1(-2.0 * kappa))  # sr^-1, the vMF's peak
    wi = mi.Vector3f(_direction(theta_deg))
    axis = mi.Vector3f(-wi.x, -wi.y, wi.z)  # the mirror direction of wi
    frame = mi.Frame3f(axis)

    def sample_func(s):
        local, _ = _vmf_local(mi, dr, s, kappa)
        if half_vector:
            c = dr.dot(wi, local)
            wo = 2.0 * c * local - wi
            ok = (local.z > 0) & (c > 0) & (wo.z > 0)
        else:
            wo = frame.to_world(local)
            ok = wo.z > 0
        return dr.select(ok, wo, mi.Vector3f(0.0, 0.0, 1.0)), dr.select(ok, 1.0, 0.0)

    def pdf_func(wo):
        if half_vector:
            h = dr.normalize(wi + wo)
            gap = (h.x * h.x + h.y * h.y) / (1.0 + dr.abs(h.z))
            return dr.select((h.z > 0) & (wo.z > 0), norm * dr.exp(-kappa * gap) / (4.0 * dr.dot(wo, h)), 0.0)
        return dr.select(wo.z > 0, norm * dr.exp(-kappa * 0.5 * dr.squared_norm(axis - wo)), 0.0)

    return _run_chi2(grid, sample_func, pdf_func, count, seed, rows)


def _exact_controls(mi, dr, theta_deg, kappa, grid, count, seed, rows=CHI2_ROWS, half_vector=False) -> dict:
    """:func:`_exact_control` on :data:`CONTROL_RUNS` seeds (``seed``, ``seed`` + 10, ...), failing where any
    run's harness check fails or the smallest p is below the Sidak level 1 - 0.99^(1/runs): as likely to
    fail an able harness as one run at 1 %, and far less likely to pass a marginal one. Measured at alpha
    1e-4 and 89 deg (Beckmann half vectors, its own grid, 1e6 samples): the exact lobe fails 17 of 20 seeds
    at 1 % (median p 7e-4), Mitsuba's roughconductor 12 of 20, so one run passes by chance 15 % of the time
    and the BSDF's failure read "sampler" (p 0.32 at one seed)."""
    runs = [_exact_control(mi, dr, theta_deg, kappa, grid, count, seed + 10 * k, rows, half_vector)
            for k in range(CONTROL_RUNS)]
    p = min((r["chi2_p"] if r["chi2_p"] is not None else 0.0) for r in runs)
    ok = p >= 1.0 - 0.99 ** (1.0 / CONTROL_RUNS) and not any(r["chi2_harness_fail"] for r in runs)
    return {"chi2_p": p, "chi2_ok": bool(ok)}


def _chi2_cause(mi, dr, bsdf, pdf_bsdf, wi, grid, cell) -> dict:
    """The cause of a cell's chi-square failure: the exact control of the BSDF's shape (Phong's lobe
    about the mirror direction, every other one of half vectors) on the same grid, on
    :data:`CONTROL_RUNS` seeds (:func:`_exact_controls`); where it passes,
    the BSDF again on fresh samples (twice as many, then three times as many where that fails), and where
    both fail too with no pdf mass below
    the horizon, the same fresh samples against the pdf integrated with 8x, then 16x finer trapezoid
    nodes per cell side; where the control fails,
    both again on a grid twice as fine (2x rows and columns, 2x samples). ``chi2_cause``: "chance"
    where a fresh run passes, "harness integration" where both finer integrations pass and the pdf
    has no mass below the horizon (it has a step or an infinite slope inside cells, which the
    trapezoid rule misses), "sampler"
    where that fails too, "harness" where the exact lobe fails on both grids, "harness resolution"
    where both pass on the finer grid (else "sampler")."""
    kappa = cell.n_eff()
    half = cell.plugin != "phong"
    control = _exact_controls(mi, dr, cell.theta, kappa, grid, cell.chi2_samples, cell.seed + 7, half_vector=half)
    out = {"control_p": control["chi2_p"], "control_ok": control["chi2_ok"]}
    if control["chi2_ok"]:
        # the harness resolves the lobe: a fresh run (other samples, twice as many) tells a false alarm
        # of the 1 % level (about 1 cell in 100 of a correct sampler) from a failure that repeats
        again = _chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, scale=2)
        out.update({"retest_p": again["chi2_p"], "retest_ok": again["chi2_ok"] and not again["chi2_harness_fail"]})
        if out["retest_ok"]:
            return {**out, "chi2_cause": "chance"}
        # a second fresh run (three times the samples): a correct sampler fails the first run and the
        # fresh one at 1e-4 per cell, a few of the grid's hundreds of re-tested cells (Beckmann, alpha
        # 1e-4, 85 deg: p 0.0081 and 0.0033, then 0.49; Mitsuba's roughconductor, the same samples and
        # pdf there, gives the same p and fails 2 of 100 seeds at 1 %, as the exact lobe 1 of 100)
        third = _chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, scale=3)
        out.update({"retest2_p": third["chi2_p"], "retest_ok": third["chi2_ok"] and not third["chi2_harness_fail"]})
        if out["retest_ok"]:
            return {**out, "chi2_cause": "chance"}
        out["retest_pdf_below"] = again["chi2_pdf_below"]
        if again["chi2_pdf_below"] > 0:  # pdf mass where no sample goes (roughplastic): no rule explains it
            return {**out, "integrated_ok": False, "chi2_cause": "sampler"}
        out["integrated_ok"] = True  # the same fresh samples, the pdf integrated on finer nodes (both)
        for ires in CHI2_IRES_FINE:
            finer = _chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, scale=2, ires=ires)
            # pdf mass below the horizon (Mitsuba's roughplastic) is a mismatch, however it is integrated
            ok = finer["chi2_ok"] and finer["chi2_pdf_below"] == 0.0
            out.update({"integrated_p": finer["chi2_p"], "integrated_ok": ok})
            if not ok:
                break
        return {**out, "chi2_cause": "harness integration" if out["integrated_ok"] else "sampler"}
    fine = _chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, rows=2 * CHI2_ROWS, scale=2)
    control2 = _exact_controls(mi, dr, cell.theta, kappa, grid, 2 * cell.chi2_samples, cell.seed + 8,
                               rows=2 * CHI2_ROWS, half_vector=half)
    out.update({"fine_p": fine["chi2_p"], "fine_ok": fine["chi2_ok"], "control_fine_p": control2["chi2_p"],
                "control_fine_ok": control2["chi2_ok"]})
    if not control2["chi2_ok"]:
        return {**out, "chi2_cause": "harness"}
    return {**out, "chi2_cause": "harness resolution" if fine["chi2_ok"] else "sampler"}


def _albedo_mc(mi, dr, bsdf, wi, cell):
    """Mean sample weight f cos / pdf (channel mean), its standard error and the largest weight
    (results.json's ``albedo_max``: a bounded sampler keeps it near the albedo); also the samples."""
    n = cell.albedo_samples
    rng = mi.PCG32(size=n, initstate=cell.seed + 1)
    u1, u2, u3 = rng.next_float32(), rng.next_float32(), rng.next_float32()
    si = _si(mi, dr, wi, n)
    bs, w = bsdf.sample(mi.BSDFContext(), si, u1, mi.Point2f(u2, u3))
    weight = _channel_mean(w)
    pdf = np.asarray(bs.pdf, np.float64)
    # the BSDF's own pdf() at the directions it sampled: 0 there means sample() and pdf() disagree
    pdf_again = np.asarray(bsdf.pdf(mi.BSDFContext(), si, bs.wo), np.float64)
    wo = np.asarray(bs.wo, np.float64).T
    ok = np.isfinite(weight)
    mean = weight[ok].mean() if ok.all() else float("nan")
    se = weight[ok].std(ddof=1) / math.sqrt(n) if ok.all() else float("nan")
    mismatch = int(np.sum((weight > 0) & (pdf_again <= 0)))
    top = weight[ok].max() if ok.all() else float("nan")
    return mean, se, top, wo[(weight > 0) & ok], _bad(weight, pdf, pdf_again), mismatch


def float32_node_shift(theta_deg: float, n_eff: float) -> float:
    """How far float32 rounding moves the half vector of a quadrature node, relative to the lobe's
    half-width delta = 1/sqrt(n_eff): a unit direction rounded to float32 is off by up to eps32/2
    per component, and h = (wi + wo)/|wi + wo| divides that by |wi + wo| = 2 cos(theta_i) near the
    mirror direction (at least 2 delta): eps32 / (2 delta max(cos theta_i, delta)). A lobe about
    the reflected direction (Phong) is moved by eps32 / delta, less."""
    delta = 1.0 / math.sqrt(n_eff)
    return F32_EPS / (2.0 * delta * max(math.cos(math.radians(theta_deg)), delta))


def quadrature_rotations(theta_deg: float, n_eff: float) -> int:
    """1, or :data:`QUAD_ROTATIONS` where a single rule's float32 error (up to
    :func:`float32_node_shift` / 30, measured) can exceed the 1e-5 credited to every rule."""
    return QUAD_ROTATIONS if float32_node_shift(theta_deg, n_eff) > QUAD_ROTATE_SHIFT else 1


def _rotation_azimuths(rotations: int) -> list[float]:
    """0 for one rule; else ``rotations`` azimuths in (0, pi/4): rotations by pi/2 and reflections
    about the plane of incidence or the diagonals map the float32 grid onto itself and give the
    same rounding, so only azimuths in (0, pi/4) give other ones."""
    if rotations == 1:
        return [0.0]
    return [(k + 0.5) * 0.25 * math.pi / rotations for k in range(rotations)]


def _quadrature(mi, dr, bsdf, wi, grid, panels, rotations=1):
    """(albedo, pdf integral, pdf integral below the horizon, bad counts, float32 error): eval and
    pdf integrated over the whole sphere (a one-sided BSDF must give 0 below the horizon).

    Evaluated at float32 directions, the rule integrates float32 rounding as well as the lobe: for
    a mirror of alpha 1e-4 at 85 deg (albedo 1) it reads 0.99975, as does the model evaluated in
    float64 at the float32-rounded nodes (at the float64 nodes: 1.00000000), and the rule with half
    the panels repeats it (0.99976). With ``rotations`` > 1 wi and the nodes are turned about the
    normal by that many azimuths (:func:`_rotation_azimuths`), which leaves an isotropic BSDF's
    integral (every atlas cell's) unchanged and rounds the directions differently: the figures are
    the copies' means, the float32 error the standard error of the albedo's mean (their sample
    standard deviation / sqrt(rotations); 0 for one rule)."""
    dirs0, weights = quadrature_nodes(grid, panels, QUAD_NODES, upper_only=False)
    below = dirs0[:, 2] < 0
    albedo, pint, pbelow, bad = [], [], [], [0, 0, 0]
    for phi in _rotation_azimuths(rotations):
        c, s = math.cos(phi), math.sin(phi)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        dirs, wi_r = dirs0 @ rot.T, rot @ np.asarray(wi, np.float64)
        si = _si(mi, dr, np.repeat(wi_r[None, :], len(dirs), axis=0), len(dirs))
        f, p = bsdf.eval_pdf(mi.BSDFContext(), si, _vec(mi, dirs))
        f, p = _channel_mean(f), np.asarray(p, np.float64)
        albedo.append(float(np.sum(f * weights)))
        pint.append(float(np.sum(p * weights)))
        pbelow.append(float(np.sum((p * weights)[below])))
        bad = [b + x for b, x in zip(bad, _bad(f, p))]
    f32 = float(np.std(albedo, ddof=1) / math.sqrt(rotations)) if rotations > 1 else 0.0
    return float(np.mean(albedo)), float(np.mean(pint)), float(np.mean(pbelow)), tuple(bad), f32


def _reciprocity(mi, dr, bsdf, wi, sampled_wo, seed, n_eff):
    """max |f(wi, wo) - f(wo, wi)| / max f over sampled and uniform wo, with its float32 tolerance."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(4096, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    wo = np.concatenate([sampled_wo[:4096], v])
    wo = wo[wo[:, 2] > 1e-4]
    wi_arr = np.repeat(np.array([wi], float), len(wo), axis=0)
    ctx = mi.BSDFContext()
    fwd = _channel_mean(bsdf.eval(ctx, _si(mi, dr, wi_arr, len(wo)), _vec(mi, wo))) / wo[:, 2]
    bwd = _channel_mean(bsdf.eval(ctx, _si(mi, dr, wo, len(wo)), _vec(mi, wi_arr))) / wi[2]
    top = np.nanmax(np.concatenate([fwd, bwd])) if len(wo) else 0.0
    err = float(np.nanmax(np.abs(fwd - bwd)) / top) if top > 0 else 0.0
    return err, reciprocity_tol(n_eff), _bad(fwd, bwd)


def measure_bsdf(cell) -> dict:
    """Chi-square, pdf integral, albedo (Monte Carlo and quadrature), reciprocity and bad values."""
    mi, dr = _mi()
    try:
        bsdf = mi.load_dict(cell.bsdf_dict())
        pdf_bsdf = mi.load_dict(cell.bsdf_dict(cell.pdf_x)) if cell.pdf_x is not None else bsdf
    except Exception as e:  # a refusal is a result: the plugin declines the parameters
        return {"refused": str(e).strip().splitlines()[-1][:300]}
    wi = _direction(cell.theta)
    grid = bsdf_grid(cell.theta, cell.n_eff())
    out = {"labelled": getattr(bsdf, "nonphysical", None), "n_eff": cell.n_eff()}
    out.update(_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell))
    # Every chi-square failure is re-tested for its cause, at any incidence: the per-cell 1 % level
    # alone gives dozens of false alarms over a full grid, which a fresh run tells from a real one.
    if cell.pdf_x is None and not (out["chi2_ok"] and not out["chi2_harness_fail"]):
        out.update(_chi2_cause(mi, dr, bsdf, pdf_bsdf, wi, grid, cell))
    mean, se, top, sampled, bad_mc, mismatch = _albedo_mc(mi, dr, bsdf, wi, cell)
    rotations = quadrature_rotations(cell.theta, cell.n_eff())
    q, pint, pdf_below, bad_q, q_f32 = _quadrature(mi, dr, bsdf, wi, grid, QUAD_PANELS, rotations)
    # the rule with half the panels has 1/4 of the nodes and more float32 noise per copy: 4x the copies
    q2, pint2, _, _, _ = _quadrature(mi, dr, bsdf, wi, grid, QUAD_PANELS // 2, 4 * rotations if rotations > 1 else 1)
    rec, rec_tol, bad_r = _reciprocity(mi, dr, bsdf, wi, sampled, cell.seed, cell.n_eff())
    nan, inf, neg = (sum(t) for t in zip(bad_mc, bad_q, bad_r))
    out.update({"albedo_mc": _finite_or_none(mean), "albedo_se": _finite_or_none(se),
                "albedo_max": _finite_or_none(top),
                # the rule's error: the rule with half the panels, and the float32 rounding of its nodes
                "albedo_quad": _finite_or_none(q), "quad_err": _finite_or_none(math.hypot(q - q2, q_f32)),
                "quad_f32_err": _finite_or_none(q_f32), "quad_rotations": rotations,
                "loss": _finite_or_none(1.0 - q), "pdf_integral": _finite_or_none(pint),
                "pdf_integral_err": _finite_or_none(abs(pint - pint2)), "pdf_below": _finite_or_none(pdf_below),
                "sample_pdf_zero": mismatch,
                "reciprocity_err": _finite_or_none(rec), "reciprocity_tol": rec_tol,
                "nan": nan, "inf": inf, "neg": neg})
    return out


# --- light cells ------------------------------------------------------------------------------------

def _intensity_at(mi, dr, emitter, dirs):
    """I(d) in W/sr of a light at the origin: its sample_direction seen from receivers at unit distance."""
    it = dr.zeros(mi.Interaction3f, dr.width(dirs))
    it.p = mi.Point3f(dirs.x, dirs.y, dirs.z)
    ds, value = emitter.sample_direction(it, mi.Point2f(0.5, 0.5))
    return value[0] * ds.dist * ds.dist


def _lobe64(d, s: float) -> np.ndarray:
    """Warn's cos^s(theta) in float64 for directions ``d`` of a spot on +z (1 for s = 0)."""
    z = np.maximum(np.asarray(d.z, np.float64), 0.0)
    return np.ones_like(z) if s == 0 else z ** s


def measure_warnspot(cell, closed: float) -> dict:
    """Flux of a Warn spot three ways (flux(), quadrature of its intensity, light-tracer weights)
    against Warn's closed form; chi-square of sample_ray against I(theta)/Phi; rays sent where
    the light's own intensity is 0. ``closed``: Warn's closed form of Phi / I0 (sr), from the caller."""
    mi, dr = _mi()
    s, cut = float(cell.x), float(cell.y)
    try:
        em = mi.load_dict({"type": "warnspot", "exponent": s, "cutoff_angle": cut, "intensity": 1.0})
    except Exception as e:
        return {"refused": str(e).strip().splitlines()[-1][:300]}
    theta_eff = math.radians(min(cut, 90.0) if s > 0 else cut)
    u_split = 2.0 if theta_eff >= math.pi else 2.0 * math.sin(0.5 * theta_eff) ** 2
    grid = Grid.about(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), 0.0, 1.0 / math.sqrt(max(s, 1.0)),
                      u_split)

    def flux_by_quadrature(panels):
        dirs, weights = quadrature_nodes(grid, panels, QUAD_NODES, upper_only=False)
        i = np.asarray(_intensity_at(mi, dr, em, _vec(mi, dirs)), np.float64)
        return float(np.sum(i * weights)), i

    q, i_nodes = flux_by_quadrature(QUAD_PANELS)
    q2, _ = flux_by_quadrature(QUAD_PANELS // 2)
    n = cell.samples
    rng = mi.PCG32(size=n, initstate=cell.seed + 1)
    u = [rng.next_float32() for _ in range(5)]
    ray, w = em.sample_ray(0.0, u[0], mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
    w = np.asarray(w[0], np.float64)
    i_rays = np.asarray(_intensity_at(mi, dr, em, ray.d), np.float64)

    def sample_func(x):
        r, wt = em.sample_ray(0.0, x[0], mi.Point2f(x[1], x[2]), mi.Point2f(x[1], x[2]))
        return r.d, dr.select(wt[0] != 0.0, 1.0, 0.0)

    def pdf_func(d):
        return _intensity_at(mi, dr, em, d) * (1.0 / closed)

    out = _run_chi2(grid, sample_func, pdf_func, n, cell.seed)
    if not out["chi2_ok"]:  # a fresh run, twice the samples: a false alarm of the 1 % level, or a repeat
        again = _run_chi2(grid, sample_func, pdf_func, 2 * n, cell.seed + 1)
        out.update({"retest_p": again["chi2_p"], "chi2_cause": "chance" if again["chi2_ok"] else "repeats"})
    nan, inf, neg = _bad(w, i_rays, i_nodes)
    flux_plugin = float(np.asarray(em.flux(), np.float64).ravel()[0])
    out.update({"flux_closed": closed, "flux_plugin": flux_plugin, "flux_rel_err": flux_plugin / closed - 1.0,
                # flux() is float64; the reference's 1 - cos^(s+1) cancels: eps64 / (1 - cos theta_c)
                "flux_tol": 4.0 * 2.0 ** -52 / max(u_split, 1e-300) + 1e-12,
                "flux_eval": q, "flux_eval_rel_err": q / closed - 1.0,
                # c^s carries s ulps of float32 (4 s eps), plus the quadrature's own error
                "flux_eval_tol": 4.0 * max(s, 1.0) * F32_EPS + 1e-5 + 3.0 * abs(q - q2) / closed,
                "flux_lt": _finite_or_none(w.mean()), "flux_lt_rel_err": _finite_or_none(w.mean() / closed - 1.0),
                "flux_lt_tol": 8.0 * F32_EPS,
                # rays the light's own intensity reads as 0 where Warn's lobe (float64, the ray's own
                # direction) is not below float32's smallest normal number: cos^s may underflow at the
                # horizon, which is the lobe's own zero, not a ray outside the cone
                "outside_cone": int(np.sum((i_rays <= 0.0) & (_lobe64(ray.d, s) >= F32_TINY))), "rays": n,
                "nan": nan, "inf": inf, "neg": neg})
    return out


def measure_point(cell) -> dict:
    """E r^2 / I against 1/decay(r) for receivers at distance r (float32 positions) from a point light.

    Two comparisons: ``rel_err`` against 1/decay at the float64 distance of the float32 positions the
    light is given (the light's own error; +inf is right where that value exceeds float32), and
    ``position_err`` against 1/decay at the nominal r (what the float32 rounding of the positions
    adds, |p| 2^-24 per coordinate; steradian.selection.check_delta_light_distance refuses probes
    where it exceeds 1e-4). Far beyond 1 m, where 1/decay is below float32's smallest normal number,
    the right value is its float32 rounding: ``subnormal`` counts those receivers (selection.MAX_DISTANCE
    refuses probes there)."""
    mi, dr = _mi()
    p = dict(cell.params)
    att, pos, r = tuple(p["attenuation"]), np.asarray(p["position"], float), float(cell.x)
    d = {"type": p["plugin"], "position": [float(v) for v in pos], "intensity": 1.0}
    if p["plugin"] != "point":
        d["attenuation"] = [float(v) for v in att]
    em = mi.load_dict(d)
    rng = np.random.default_rng(cell.seed)
    dirs = rng.normal(size=(cell.samples, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    recv = (pos + r * dirs).astype(np.float32)  # the receiver as a float32 scene position
    it = dr.zeros(mi.Interaction3f, cell.samples)
    it.p = mi.Point3f(*[mi.Float(np.ascontiguousarray(recv[:, i])) for i in range(3)])
    _, value = em.sample_direction(it, mi.Point2f(0.5, 0.5))
    v = np.asarray(value[0], np.float64)
    a, b, c = att
    # I / decay(r) for I = 1 W/sr ((0, 0, 1): the inverse square), in float64
    def inverse_decay(x):
        dec = a + b * x + c * x * x
        with np.errstate(divide="ignore"):
            return np.where(dec > 0, 1.0 / np.where(dec > 0, dec, 1.0), np.inf)
    actual = inverse_decay(np.linalg.norm(recv.astype(np.float64) - pos.astype(np.float32), axis=1))
    nominal = float(inverse_decay(np.array(r)))
    overflow = actual > F32_MAX  # +inf is the right float32 answer there
    # far side: below float32's smallest normal number the right answer is the value's float32 rounding,
    # subnormal (a few ulps of 2^-149 apart: 1/r^2 then a scale) or 0 below 2^-150
    subnormal = actual < F32_TINY
    right = np.where(overflow, v == np.inf, np.isfinite(v) & (np.abs(v / np.where(overflow, 1.0, actual) - 1.0)
                                                              <= 16.0 * F32_EPS))
    with np.errstate(invalid="ignore"):  # inf - inf where the value overflows (not subnormal: masked)
        right |= subnormal & (np.abs(v - actual) <= 16.0 * F32_EPS * actual + 4.0 * 2.0 ** -149)
    finite = np.isfinite(v) & ~overflow & ~subnormal
    rel = np.abs(v[finite] / actual[finite] - 1.0)
    pos_err = np.abs(v[finite] / nominal - 1.0) if math.isfinite(nominal) and finite.any() else np.array([])
    nan, inf, neg = _bad(v[~overflow])  # infinities where the value overflows float32 are right
    nan += int(np.isnan(v[overflow]).sum())
    return {"expected": _finite_or_none(nominal), "value_median": _finite_or_none(np.median(v)),
            "rel_err": _finite_or_none(rel.max()) if rel.size else 0.0,
            "rel_tol": 16.0 * F32_EPS,  # a subtraction, a scale, a norm, a reciprocal and a square in float32
            "wrong": int((~right).sum()), "overflow": int(overflow.sum()), "subnormal": int(subnormal.sum()),
            # 0 where float32 holds the value (not where it rounds to 0, far beyond: right there)
            "zero": int(np.sum((v == 0) & (np.minimum(actual, F32_MAX).astype(np.float32) > 0))),
            "position_err": _finite_or_none(pos_err.max()) if pos_err.size else None,
            "finite": int(np.isfinite(v).sum()), "receivers": cell.samples, "nan": nan, "inf": inf, "neg": neg}


def _area_scene(mi, radius, height, radiance, bsdf=None, centre=None):
    """A 8 m x 8 m receiver on z = 0 (``bsdf``, default a white Lambertian) under a one-sided disk light of
    ``radius`` facing the origin: at ``height`` on the axis, or at ``centre`` (a point, m)."""
    T = mi.ScalarTransform4f
    if centre is None:
        place = T().translate([0.0, 0.0, height]) @ T().rotate([1.0, 0.0, 0.0], 180.0)
    else:  # look_at turns the disk's normal (+z) towards the origin
        up = [0.0, 1.0, 0.0] if abs(centre[1]) < 0.5 * math.hypot(*centre) else [1.0, 0.0, 0.0]
        place = T().look_at(origin=list(centre), target=[0.0, 0.0, 0.0], up=up)
    return mi.load_dict({
        "type": "scene",
        "floor": {"type": "rectangle", "to_world": T().scale([4.0, 4.0, 1.0]),
                  "bsdf": bsdf or {"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}}},
        "lamp": {"type": "disk", "to_world": place @ T().scale([radius, radius, 1.0]),
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}})


def _estimate_figures(e: np.ndarray, pixels: int, spp: int, exact: float, err: float) -> dict:
    """The figures of ``pixels`` x ``spp`` estimates ``e`` of a value ``exact`` known to ``err`` (absolute):
    mean and its standard error over the pixels, samples that found the light, relative variance per sample,
    max pixel / mean (fireflies) and the bias in combined standard errors."""
    nan, inf, neg = _bad(e)
    e = np.where(np.isfinite(e), e, 0.0)
    pix = e.reshape(pixels, spp).mean(axis=1)
    mean = float(pix.mean())
    se = float(pix.std(ddof=1) / math.sqrt(pixels))
    return {"exact": exact, "mean": mean, "stderr": se, "hits": int(np.sum(e > 0)), "samples": e.size, "spp": spp,
            "rel_variance": _finite_or_none(e.var() / mean ** 2) if mean > 0 else None,
            "firefly_ratio": _finite_or_none(pix.max() / mean) if mean > 0 else None,
            "bias_z": _finite_or_none((mean - exact) / math.hypot(se, err)) if math.hypot(se, err) > 0 else None,
            "nan": nan, "inf": inf, "neg": neg}


def measure_area(cell, exact: float, floor: float, pixels: int = 4096, spp: int = 16) -> dict:
    """Irradiance under a shrinking disk light (fixed irradiance 1 W/m^2 on its axis) by emitter or
    BSDF sampling at one receiver point: pixels x spp estimates, their relative variance per sample,
    max pixel / mean (fireflies) and the bias against the closed form ``exact`` (W m^-2, from the
    caller), with ``floor`` the relative float32 floor of that comparison."""
    mi, dr = _mi()
    radius, height = float(cell.x), 1.0
    radiance = (radius ** 2 + height ** 2) / (math.pi * radius ** 2)  # W m^-2 sr^-1
    scene = _area_scene(mi, radius, height, radiance)
    n = pixels * spp
    # n copies of one ray that reaches the receiver's centre from the side (below the lamp)
    ray = mi.Ray3f(mi.Point3f(dr.full(mi.Float, 2.0, n), dr.zeros(mi.Float, n), dr.full(mi.Float, 0.5, n)),
                   dr.normalize(mi.Vector3f(-2.0, 0.0, -0.5)))
    si = scene.ray_intersect(ray)
    rng = mi.PCG32(size=n, initstate=cell.seed + 1)
    u1, u2, u3 = rng.next_float32(), rng.next_float32(), rng.next_float32()
    ctx, bsdf = mi.BSDFContext(), si.bsdf()
    if dict(cell.params)["technique"] == "emitter":
        ds, em_val = scene.sample_emitter_direction(si, mi.Point2f(u1, u2), True)
        est = bsdf.eval(ctx, si, si.to_local(ds.d)) * em_val
    else:
        bs, w = bsdf.sample(ctx, si, u3, mi.Point2f(u1, u2))
        si2 = scene.ray_intersect(si.spawn_ray(si.to_world(bs.wo)))
        est = w * si2.emitter(scene).eval(si2)
    e = math.pi * np.asarray(est[0], np.float64)  # L_o = rho E / pi with rho = 1
    return _estimate_figures(e, pixels, spp, exact, floor * exact)


#: The viewer's elevation from the normal in the sharp-lobe cells (degrees; the light in the mirror direction).
LOBE_VIEW_DEG = 45.0
#: (emitter_samples, bsdf_samples) of Mitsuba's direct integrator per strategy; both = MIS (power heuristic).
LOBE_STRATEGIES = {"emitter": (1, 0), "bsdf": (0, 1), "mis": (1, 1)}


def _disk_quadrature(mi, dr, bsdf, wi, centre, radius, radiance, nodes):
    """L_o = L int_disk f(wi, wo) cos(theta_o) cos(theta_l) / d^2 dA at the origin (W m^-2 sr^-1), float64 sums
    of ``eval`` (which returns f cos theta_o) at float32 directions: composite Gauss-Legendre in the disk's
    radius (panels crowded towards the centre, where a lobe narrower than the disk peaks) and azimuth."""
    c = np.asarray(centre, np.float64)
    n_l = c / np.linalg.norm(c)
    ex = np.cross(n_l, [0.0, 1.0, 0.0])
    ex /= np.linalg.norm(ex)
    ey = np.cross(n_l, ex)
    edges = np.concatenate([[0.0], radius * np.geomspace(1e-4, 1.0, 13)])
    rho, w_rho = (np.concatenate(parts) for parts in zip(*[gauss_legendre(nodes, a, b) for a, b in
                                                          zip(edges[:-1], edges[1:])]))
    phi, w_phi = (np.concatenate(parts) for parts in zip(*[gauss_legendre(nodes, a, a + math.pi / 8)
                                                          for a in np.arange(16) * math.pi / 8]))
    R, P = np.meshgrid(rho, phi, indexing="ij")
    pts = c + R.reshape(-1, 1) * (np.cos(P).reshape(-1, 1) * ex + np.sin(P).reshape(-1, 1) * ey)
    d2 = np.einsum("ij,ij->i", pts, pts)
    wo = pts / np.sqrt(d2)[:, None]
    jac = np.outer(w_rho * rho, w_phi).ravel() * (wo @ n_l) / d2  # d omega = cos(theta_l) dA / d^2
    si = _si(mi, dr, np.repeat(np.asarray([wi], np.float64), len(wo), axis=0), len(wo))
    f = _channel_mean(bsdf.eval(mi.BSDFContext(), si, _vec(mi, wo)))
    return radiance * float(np.sum(f * jac))


def measure_lobe(cell, floor: float, pixels: int = 4096, spp: int = 16) -> dict:
    """A sharp lobe (the cell's ``bsdf``) on the receiver, seen from LOBE_VIEW_DEG, lit by a disk of radius
    x (m) at 1 m in the viewer's mirror direction (radiance 1 / (pi x^2): about 1 W m^-2 at 1 m), by
    Mitsuba's ``direct`` integrator with the cell's strategy (LOBE_STRATEGIES): pixels x spp estimates of
    the radiance at the receiver's centre against the quadrature of eval over the disk (its error: the
    rule with half the nodes, and ``floor`` relative, float32)."""
    mi, dr = _mi()
    p = dict(cell.params)
    radius = float(cell.x)
    radiance = 1.0 / (math.pi * radius ** 2)  # W m^-2 sr^-1
    wi = _direction(LOBE_VIEW_DEG)
    centre = (-wi[0], 0.0, wi[2])  # the mirror direction, 1 m away
    bsdf_dict = dict(p["bsdf"])
    scene = _area_scene(mi, radius, 1.0, radiance, bsdf=bsdf_dict, centre=centre)
    em, bs = LOBE_STRATEGIES[p["technique"]]
    integrator = mi.load_dict({"type": "direct", "emitter_samples": em, "bsdf_samples": bs})
    n = pixels * spp
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(cell.seed, n)
    origin = [2.0 * v for v in wi]
    ray = mi.Ray3f(mi.Point3f(*[dr.full(mi.Float, v, n) for v in origin]),
                   mi.Vector3f(*[dr.full(mi.Float, -v, n) for v in wi]))
    est = integrator.sample(scene, sampler, ray)[0]
    e = np.asarray(est[0], np.float64)
    bsdf = mi.load_dict(bsdf_dict)
    q = _disk_quadrature(mi, dr, bsdf, wi, centre, radius, radiance, 8)
    q2 = _disk_quadrature(mi, dr, bsdf, wi, centre, radius, radiance, 4)
    return {**_estimate_figures(e, pixels, spp, q, math.hypot(q - q2, floor * q)), "quad_err": abs(q - q2)}


def init_worker(variant: str) -> None:
    """Set ``variant`` in a worker process of the atlas, with one Dr.Jit thread: N workers then use
    N cores rather than N x N threads."""
    from . import backend

    backend.set_variant(variant)
    import drjit as dr

    if variant.startswith("llvm_"):
        dr.set_thread_count(1)
