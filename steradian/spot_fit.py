"""Fitting Warn's spot light to a luminaire's radiant intensity (``steradian fit --emitter ID``), in
the manner of :mod:`steradian.brdf_fit`: a stated quadrature, the reference evaluated through its own
plugin, bounded least squares, Gauss-Newton standard errors.

The model
---------
Warn's spot (Warn 1983 [Warn1983]; steradian's ``warnspot``) has the radiant intensity

    I(gamma) = I0 cos^s(gamma)   for gamma <= theta_c,   0 beyond,

gamma measured from the spot's axis, which is fitted as the luminaire's own axis (gamma = 0 of its
photometry, the emitter's local +z: ``<lookat>`` points it) and not moved. Parameters: I0 (W sr^-1,
linear), the exponent s (fitted in log s), the cutoff theta_c (degrees, at most 90: Warn's lobe lives
on the front hemisphere, ``plugins/warnspot.py``).

The loss
--------
r = sqrt( sum_k w_k (I_fit(k) - I_ref(k))^2 / sum_k w_k I_ref(k)^2 ) over a grid of directions about
the axis: gamma by the midpoint rule on :data:`GAMMA_STEPS` equal steps of (0, pi) (0.25 degrees),
the azimuth C by the trapezoidal rule on :data:`C_STEPS` (5 degrees), w_k = sin(gamma) dgamma dC,
so that every direction counts with its solid angle (the intensity-space analogue of uniform
incidence). I_ref is the emitter's own ``sample_direction`` seen from receivers at 1 m (I = value
r^2), as a goniophotometer reads it.

The fit
-------
The model is axially symmetric, so the loss is the fit to the azimuthal mean of I_ref plus the
azimuthal variance, which no symmetric model removes. The cutoff enters as a step: the loss is
constant while theta_c moves between two gamma nodes, so theta_c is searched over the step
boundaries up to 90 degrees (the loss at each is the best (I0, s) there, by
``scipy.optimize.least_squares`` in log s with I0 by linear least squares at each s); the best
boundary wins and its uncertainty is half a step (:data:`GAMMA_STEPS`): any cutoff within it leaves
the same residual (a resolution, not a statistical error). I0 and s get the Gauss-Newton standard
errors s^2 (J^T J)^-1 of :mod:`steradian.brdf_fit` at that cutoff, which describe the misfit treated
as independent noise, and beside them the first-order bound of the shift that the reference's
float32 precision (:func:`float32_precision`, systematic, not independent noise) can cause: a
fit to a Warn spot itself leaves a residual at float32 level whose standard errors alone are too
small to hold the true values.

Public API: :func:`intensity_grid`, :func:`emitter_intensity`, :func:`fit_warn`, :class:`SpotFit`,
:func:`float32_precision`,
:data:`GAMMA_STEPS`, :data:`C_STEPS`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .brdf_fit import FitError

__all__ = ["C_STEPS", "GAMMA_STEPS", "SpotFit", "emitter_intensity", "fit_warn", "float32_precision",
           "intensity_grid"]

GAMMA_STEPS = 720  # 0.25 degrees
C_STEPS = 72  # 5 degrees
_S_BOUNDS = (1e-3, 1e5)


@dataclass(frozen=True)
class IntensityGrid:
    """Directions about the axis: gamma (n_g,) and C (n_c,) in radians, their solid-angle weights
    (n_g, n_c) in sr, and the gamma step's boundaries (n_g + 1,)."""

    gamma: np.ndarray
    c: np.ndarray
    weight: np.ndarray
    edges: np.ndarray


def intensity_grid(gamma_steps: int = GAMMA_STEPS, c_steps: int = C_STEPS) -> IntensityGrid:
    edges = np.linspace(0.0, math.pi, gamma_steps + 1)
    gamma = 0.5 * (edges[1:] + edges[:-1])
    c = np.arange(c_steps) * 2 * math.pi / c_steps
    weight = (np.sin(gamma) * (math.pi / gamma_steps))[:, None] * np.full(c_steps, 2 * math.pi / c_steps)[None, :]
    return IntensityGrid(gamma, c, weight, edges)


def _frame(emitter) -> tuple[np.ndarray, np.ndarray]:
    """The emitter's position and local-to-world rotation (columns: local x, y, z) from its ``to_world``."""
    import mitsuba as mi

    params = mi.traverse(emitter)
    if "to_world" not in params.keys():
        raise FitError(f"--emitter {emitter.id()}: {emitter.class_name()} has no to_world (a point-like "
                       "luminaire with an axis is fitted: photometric, warnspot, spot)")
    m = np.array(params["to_world"].matrix, np.float64).reshape(4, 4)
    return m[:3, 3].copy(), m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)


def emitter_intensity(emitter, grid: IntensityGrid) -> np.ndarray:
    """I (n_g, n_c) in W sr^-1 (first channel) of a point-like ``emitter`` over ``grid``, about its own
    axis (local +z): its ``sample_direction`` from receivers 1 m away, I = value r^2."""
    import drjit as dr
    import mitsuba as mi

    if mi.is_spectral:
        raise FitError("intensity fits run in an RGB or mono variant")
    pos, rot = _frame(emitter)
    g, c = np.meshgrid(grid.gamma, grid.c, indexing="ij")
    local = np.stack([np.sin(g) * np.cos(c), np.sin(g) * np.sin(c), np.cos(g)], -1).reshape(-1, 3)
    world = local @ rot.T
    n = len(world)
    it = dr.zeros(mi.Interaction3f, n)
    it.p = mi.Point3f(*((pos[j] + world[:, j]).astype(np.float32) for j in range(3)))
    ds, value = emitter.sample_direction(it, mi.Point2f(0.5, 0.5))
    out = np.array(value, np.float64)
    out = out.reshape(-1, n)[0] if out.size != n else out.reshape(n)
    dist = np.array(ds.dist, np.float64).reshape(n)
    intensity = (out * dist**2).reshape(g.shape)
    if not np.all(np.isfinite(intensity)):
        raise FitError(f"--emitter {emitter.id()}: the emitter returns NaN or infinite intensities")
    return intensity


@dataclass
class SpotFit:
    """The fitted Warn spot: I0 (W sr^-1), exponent, cutoff_angle (degrees); their Gauss-Newton standard
    errors (``cutoff_angle``: half the gamma step, a resolution) and the bound of the reference's float32
    precision on I0 and the exponent (:func:`float32_precision`); the relative residual, the part of it
    no axially symmetric model removes (``symmetric_floor``), and the record."""

    params: dict
    stderr: dict
    float32_bound: dict
    residual: float
    symmetric_floor: float
    seconds: float
    evaluations: int
    loss_curve: list[float] = field(default_factory=list)
    converged: bool = True


def _lobe(gamma: np.ndarray, s: float, cut: int) -> np.ndarray:
    out = np.cos(np.minimum(gamma, math.pi / 2)) ** s
    out[cut:] = 0.0
    return out


def _inner(mean: np.ndarray, wg: np.ndarray, gamma: np.ndarray, cut: int, x0: float):
    """Best (I0, log s) at a cutoff after ``cut`` gamma nodes, against the azimuthal mean."""
    from scipy.optimize import least_squares

    sw = np.sqrt(wg)

    def i0_at(ls):
        b = _lobe(gamma, math.exp(ls), cut)
        den = float(np.sum(wg * b * b))
        return max(float(np.sum(wg * b * mean)) / den, 0.0) if den > 0 else 0.0, b

    def res(x):
        i0, b = i0_at(x[0])
        return sw * (i0 * b - mean)

    lo, hi = math.log(_S_BOUNDS[0]), math.log(_S_BOUNDS[1])
    r = least_squares(res, [min(max(x0, lo), hi)], bounds=([lo], [hi]), method="trf", x_scale=1.0,
                      ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=200)
    i0, _ = i0_at(r.x[0])
    return float(np.sum(r.fun**2)), i0, float(r.x[0]), int(r.nfev), bool(r.status > 0)


def fit_warn(reference: np.ndarray, grid: IntensityGrid, fixed: dict[str, float] | None = None) -> SpotFit:
    """Warn's spot fitted to ``reference`` (n_g, n_c) over ``grid``; ``fixed``: ``exponent`` and/or
    ``cutoff_angle`` (degrees) held."""
    t0 = time.perf_counter()
    fixed = dict(fixed or {})
    w = grid.weight
    norm2 = float(np.sum(w * reference**2))
    if not norm2 > 0:
        raise FitError("the luminaire emits nothing over the grid (I = 0 everywhere)")
    wg = w.sum(axis=1)
    mean = (w * reference).sum(axis=1) / wg
    floor2 = float(np.sum(w * (reference - mean[:, None]) ** 2))  # what no axially symmetric model removes
    front = int(np.searchsorted(grid.edges, math.pi / 2 + 1e-12)) - 1  # boundaries up to 90 degrees
    if "cutoff_angle" in fixed:
        cuts = [int(np.searchsorted(grid.gamma, math.radians(fixed["cutoff_angle"]), side="right"))]
    else:
        cuts = list(range(1, front + 1))
    curve, evals, best = [], 0, None
    x0 = 0.0  # the search starts at s = 1 (a held exponent is not searched)
    for cut in cuts:
        if "exponent" in fixed:
            b = _lobe(grid.gamma, fixed["exponent"], cut)
            den = float(np.sum(wg * b * b))
            i0 = max(float(np.sum(wg * b * mean)) / den, 0.0) if den > 0 else 0.0
            cost, ls, n, ok = float(np.sum(wg * (i0 * b - mean) ** 2)), x0, 1, True
        else:
            cost, i0, ls, n, ok = _inner(mean, wg, grid.gamma, cut, x0)
        evals += n
        curve.append(math.sqrt((cost + floor2) / norm2))
        if best is None or cost < best[0]:
            best = (cost, i0, ls, cut, ok)
    cost, i0, ls, cut, ok = best
    s = float(fixed["exponent"]) if "exponent" in fixed else math.exp(ls)
    params = {"intensity": i0, "exponent": s, "cutoff_angle": math.degrees(grid.edges[cut])}
    stderr, f32 = _stderr(reference, grid, i0, s, cut, norm2, "exponent" in fixed)
    stderr["cutoff_angle"] = None if "cutoff_angle" in fixed else math.degrees(grid.edges[1] - grid.edges[0]) / 2
    if "exponent" in fixed:
        stderr["exponent"] = None
    if "cutoff_angle" in fixed:
        params["cutoff_angle"] = float(fixed["cutoff_angle"])
    return SpotFit(params, stderr, f32, math.sqrt((cost + floor2) / norm2), math.sqrt(floor2 / norm2),
                   time.perf_counter() - t0, evals, curve, ok)


def _stderr(reference, grid, i0, s, cut, norm2, s_fixed) -> dict:
    """Gauss-Newton standard errors of I0 and s over the full grid's weighted residuals (as brdf_fit)."""
    sw = np.sqrt(grid.weight).ravel() / math.sqrt(norm2)
    b = _lobe(grid.gamma, s, cut)
    model = (i0 * b)[:, None] * np.ones(len(grid.c))[None, :]
    r = (model - reference).ravel() * sw
    cols = [(b[:, None] * np.ones(len(grid.c))).ravel() * sw]
    if not s_fixed:
        with np.errstate(divide="ignore"):
            logc = np.where(b > 0, np.log(np.cos(np.minimum(grid.gamma, math.pi / 2)).clip(1e-300)), 0.0)
        cols.append(((i0 * b * logc * s)[:, None] * np.ones(len(grid.c))).ravel() * sw)  # d/d log s
    jac = np.stack(cols, 1)
    m, p = jac.shape
    s2 = float(np.sum(r * r)) / max(m - p, 1)
    try:
        inv = np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return {"intensity": None, "exponent": None}, {"intensity": None, "exponent": None}
    cov = inv * s2
    # first-order bound of the shift a per-sample reference error |e_k| <= rho |I_ref,k| causes, through the
    # least-squares pseudo-inverse (J^T J)^-1 J^T: sum_k |P_jk| rho |I_ref,k| sw_k
    rho = float32_precision(s)
    bound = np.abs(inv @ jac.T) @ (rho * np.abs(reference).ravel() * sw)
    out = {"intensity": float(math.sqrt(max(cov[0, 0], 0.0)))}
    out["exponent"] = float(math.sqrt(max(cov[1, 1], 0.0)) * s) if not s_fixed else None
    f32 = {"intensity": float(bound[0]), "exponent": float(bound[1] * s) if not s_fixed else None}
    return out, f32


def float32_precision(exponent: float) -> float:
    """The relative precision bound of a reference intensity read in float32 through ``sample_direction``:
    (1 + s) 2^-21. Measured (tests/test_fit.py) on Warn spots against their float64 formula at three
    positions: largest relative deviation 6.4e-7 (s = 3.3), 1.4e-6 (s = 10), 1.04e-5 (s = 100), about
    (1 + s) 1e-7 (the float32 direction's rounding raised to the power s); the bound is 4.6x the largest."""
    return (1.0 + exponent) * 2.0**-21
