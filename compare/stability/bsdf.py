"""One BSDF cell measured through Mitsuba (needs a variant set): chi-square, pdf integral,
albedo by Monte Carlo and by quadrature, reciprocity, bad values.

The figures and what they mean are listed in :mod:`steradian.compare.stability`; the
thresholds they are judged by are in :mod:`.tolerances`.
"""

from __future__ import annotations

import math

import numpy as np

from . import harness
from .arrays import bad_counts, channel_mean, direction, finite_or_none, mi_dr, surface_interaction, vec3
from .tolerances import QUAD_ROTATE_SHIFT, float32_node_shift, reciprocity_tol
from .warp import QUAD_NODES, QUAD_PANELS, bsdf_grid, quadrature_nodes

__all__ = ["QUAD_ROTATIONS", "quadrature_rotations", "quadrature", "reciprocity",
           "measure_bsdf"]

#: Rotated copies of the albedo quadrature where the float32 rounding of its node directions
#: matters (:func:`quadrature_rotations`); their spread is that rounding's error.
QUAD_ROTATIONS = 16


def _albedo_mc(mi, dr, bsdf, wi, cell):
    """Mean sample weight f cos / pdf (channel mean), its standard error and the largest weight
    (results.json's ``albedo_max``: a bounded sampler keeps it near the albedo); also the samples."""
    n = cell.albedo_samples
    rng = mi.PCG32(size=n, initstate=cell.seed + 1)
    u1, u2, u3 = rng.next_float32(), rng.next_float32(), rng.next_float32()
    si = surface_interaction(mi, dr, wi, n)
    bs, w = bsdf.sample(mi.BSDFContext(), si, u1, mi.Point2f(u2, u3))
    weight = channel_mean(w)
    pdf = np.asarray(bs.pdf, np.float64)
    # the BSDF's own pdf() at the directions it sampled: 0 there means sample() and pdf() disagree
    pdf_again = np.asarray(bsdf.pdf(mi.BSDFContext(), si, bs.wo), np.float64)
    wo = np.asarray(bs.wo, np.float64).T
    ok = np.isfinite(weight)
    mean = weight[ok].mean() if ok.all() else float("nan")
    se = weight[ok].std(ddof=1) / math.sqrt(n) if ok.all() else float("nan")
    mismatch = int(np.sum((weight > 0) & (pdf_again <= 0)))
    top = weight[ok].max() if ok.all() else float("nan")
    return mean, se, top, wo[(weight > 0) & ok], bad_counts(weight, pdf, pdf_again), mismatch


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


def quadrature(mi, dr, bsdf, wi, grid, panels, rotations=1):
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
        si = surface_interaction(mi, dr, np.repeat(wi_r[None, :], len(dirs), axis=0), len(dirs))
        f, p = bsdf.eval_pdf(mi.BSDFContext(), si, vec3(mi, dirs))
        f, p = channel_mean(f), np.asarray(p, np.float64)
        albedo.append(float(np.sum(f * weights)))
        pint.append(float(np.sum(p * weights)))
        pbelow.append(float(np.sum((p * weights)[below])))
        bad = [b + x for b, x in zip(bad, bad_counts(f, p))]
    f32 = float(np.std(albedo, ddof=1) / math.sqrt(rotations)) if rotations > 1 else 0.0
    return float(np.mean(albedo)), float(np.mean(pint)), float(np.mean(pbelow)), tuple(bad), f32


def reciprocity(mi, dr, bsdf, wi, sampled_wo, seed, n_eff):
    """max |f(wi, wo) - f(wo, wi)| / max f over sampled and uniform wo, with its float32 tolerance."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(4096, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    wo = np.concatenate([sampled_wo[:4096], v])
    wo = wo[wo[:, 2] > 1e-4]
    wi_arr = np.repeat(np.array([wi], float), len(wo), axis=0)
    ctx = mi.BSDFContext()
    fwd = channel_mean(bsdf.eval(ctx, surface_interaction(mi, dr, wi_arr, len(wo)), vec3(mi, wo))) / wo[:, 2]
    bwd = channel_mean(bsdf.eval(ctx, surface_interaction(mi, dr, wo, len(wo)), vec3(mi, wi_arr))) / wi[2]
    top = np.nanmax(np.concatenate([fwd, bwd])) if len(wo) else 0.0
    err = float(np.nanmax(np.abs(fwd - bwd)) / top) if top > 0 else 0.0
    return err, reciprocity_tol(n_eff), bad_counts(fwd, bwd)


def measure_bsdf(cell) -> dict:
    """Chi-square, pdf integral, albedo (Monte Carlo and quadrature), reciprocity and bad values."""
    mi, dr = mi_dr()
    try:
        bsdf = mi.load_dict(cell.bsdf_dict())
        pdf_bsdf = mi.load_dict(cell.bsdf_dict(cell.pdf_x)) if cell.pdf_x is not None else bsdf
    except Exception as e:  # a refusal is a result: the plugin declines the parameters
        return {"refused": str(e).strip().splitlines()[-1][:300]}
    wi = direction(cell.theta)
    grid = bsdf_grid(cell.theta, cell.n_eff())
    out = {"labelled": getattr(bsdf, "nonphysical", None), "n_eff": cell.n_eff()}
    out.update(harness.bsdf_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell))
    # Every chi-square failure is re-tested for its cause, at any incidence: the per-cell 1 % level
    # alone gives dozens of false alarms over a full grid, which a fresh run tells from a real one.
    if cell.pdf_x is None and not (out["chi2_ok"] and not out["chi2_harness_fail"]):
        out.update(harness.chi2_cause(mi, dr, bsdf, pdf_bsdf, wi, grid, cell))
    mean, se, top, sampled, bad_mc, mismatch = _albedo_mc(mi, dr, bsdf, wi, cell)
    rotations = quadrature_rotations(cell.theta, cell.n_eff())
    q, pint, pdf_below, bad_q, q_f32 = quadrature(mi, dr, bsdf, wi, grid, QUAD_PANELS, rotations)
    # the rule with half the panels has 1/4 of the nodes and more float32 noise per copy: 4x the copies
    q2, pint2, _, _, _ = quadrature(mi, dr, bsdf, wi, grid, QUAD_PANELS // 2, 4 * rotations if rotations > 1 else 1)
    rec, rec_tol, bad_r = reciprocity(mi, dr, bsdf, wi, sampled, cell.seed, cell.n_eff())
    nan, inf, neg = (sum(t) for t in zip(bad_mc, bad_q, bad_r))
    out.update({"albedo_mc": finite_or_none(mean), "albedo_se": finite_or_none(se),
                "albedo_max": finite_or_none(top),
                # the rule's error: the rule with half the panels, and the float32 rounding of its nodes
                "albedo_quad": finite_or_none(q), "quad_err": finite_or_none(math.hypot(q - q2, q_f32)),
                "quad_f32_err": finite_or_none(q_f32), "quad_rotations": rotations,
                "loss": finite_or_none(1.0 - q), "pdf_integral": finite_or_none(pint),
                "pdf_integral_err": finite_or_none(abs(pint - pint2)), "pdf_below": finite_or_none(pdf_below),
                "sample_pdf_zero": mismatch,
                "reciprocity_err": finite_or_none(rec), "reciprocity_tol": rec_tol,
                "nan": nan, "inf": inf, "neg": neg})
    return out
