"""The warped spherical grid of the atlas's chi-square tests and quadratures.

Rows get finer towards a lobe's axis so that sharp lobes span many cells: on Mitsuba's plain
(phi, cos theta) grid a lobe of exponent 1e3 falls into one row and the chi-square test fails
for integration reasons, not sampler reasons. :class:`Grid` is the map (NumPy in float64 for the
quadratures, Dr.Jit for the harness), :class:`GridDomain` the same map as a ``mitsuba.chi2``
domain, :func:`quadrature_nodes` a composite Gauss-Legendre rule on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from steradian.quadrature import gauss_legendre

from .arrays import mi_dr

__all__ = ["QUAD_PANELS", "QUAD_NODES", "Grid", "GridDomain", "quadrature_nodes", "bsdf_grid"]

#: Composite Gauss-Legendre rule of the albedo and pdf quadratures: panels in y over the warped rows
#: (twice as many in x, an eighth below the horizon), nodes per panel: 144 x 288 nodes above the
#: horizon. Its error estimate is the rule with half the panels.
QUAD_PANELS, QUAD_NODES = 24, 6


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
        self.mi, self.dr = mi_dr()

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


def bsdf_grid(theta_deg: float, n_eff: float) -> Grid:
    """The grid for a BSDF lit from azimuth 0 at ``theta_deg``: centred on the mirror direction
    (every lobe here peaks near it), the horizon on a row boundary, half-width 1/sqrt(n_eff)
    (cos^n falls to exp(-1/2) there)."""
    t = math.radians(theta_deg)
    frame = ((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))  # azimuth 0 = the mirror side
    delta = 1.0 / math.sqrt(n_eff)
    return Grid.about(frame, 2.0 * math.sin(0.5 * t) ** 2, delta, u_split=1.0, squeeze=max(math.cos(t), delta))
