"""The chi-square harness of the atlas and the re-test of a failure for its cause.

Pearson's chi-square test (K. Pearson 1900) of a sampler against its own pdf through
Mitsuba 3's :class:`mitsuba.chi2.ChiSquareTest`, at the 1 % level, on the warped grid of
:mod:`.warp`. A failing BSDF cell is re-tested (:func:`chi2_cause`) against an exact sampler of
the BSDF's shape (a von Mises-Fisher lobe, Fisher 1953) on the same grid, on fresh samples and
with the pdf integrated on finer nodes, to tell the harness's limits from the sampler's.
Needs a Mitsuba variant set.
"""

from __future__ import annotations

import math

import numpy as np

from .arrays import direction, finite_or_none, surface_interaction
from .tolerances import CHI2_LEVEL
from .warp import GridDomain

__all__ = ["CHI2_ROWS", "CHI2_IRES", "CHI2_IRES_FINE", "CONTROL_RUNS", "run_chi2", "bsdf_chi2", "exact_control",
           "exact_controls", "chi2_cause"]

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
#: Independent runs of the exact control per grid in the chi-square re-test (:func:`exact_controls`),
#: judged together at the Sidak level 1 - 0.99^(1/3) = 0.0033 on their smallest p (family-wise 1 %).
CONTROL_RUNS = 3


def run_chi2(grid, sample_func, pdf_func, count, seed, rows=CHI2_ROWS, ires=CHI2_IRES) -> dict:
    from mitsuba.chi2 import ChiSquareTest

    domain = GridDomain(grid)
    test = ChiSquareTest(domain, sample_func, domain.wrap_pdf(pdf_func), sample_dim=3, res=rows,
                         ires=ires, sample_count=count, seed=seed)
    ok = test.run(CHI2_LEVEL, quiet=True)
    notes = [line for line in test.messages.splitlines() if "Failure" in line or "outside" in line
             or "negative" in line or "greater" in line]
    return {"chi2_p": finite_or_none(test.p_value), "chi2_ok": bool(ok), "chi2_harness_fail": bool(test.fail),
            "chi2_note": "; ".join(notes), "chi2_pdf_sum": finite_or_none(test.pdf_sum[0]),
            "chi2_pdf_below": _pdf_below_split(test, grid, rows, count)}


def _pdf_below_split(test, grid, rows, count) -> float:
    """The harness's integral of the pdf over the rows past the grid's step (a BSDF's horizon), where
    a one-sided BSDF's samples never go: mass there is a mismatch no integration rule explains."""
    if grid.y_split >= 1.0:
        return 0.0
    first = int(round((grid.y_split + 1.0) * 0.5 * rows))  # the row that starts at y_split
    table = np.asarray(test.pdf, np.float64).reshape(rows, -1)
    return float(table[first:].sum() / count)


def bsdf_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, rows=CHI2_ROWS, scale=1, ires=CHI2_IRES) -> dict:
    """Chi-square of the BSDF's sampling against ``pdf_bsdf`` on ``grid`` (``rows`` rows, ``scale``
    times the cell's samples, ``ires`` trapezoid nodes per cell side for the pdf's integral)."""
    ctx = mi.BSDFContext()

    def sample_func(s):
        si = surface_interaction(mi, dr, wi, dr.width(s))
        bs, w = bsdf.sample(ctx, si, s[0], mi.Point2f(s[1], s[2]))
        valid = dr.any(w != 0.0)
        # a rejected sample carries weight 0; its direction is arbitrary (keep it in the domain)
        return dr.select(valid, bs.wo, mi.Vector3f(0.0, 0.0, 1.0)), dr.select(valid, 1.0, 0.0)

    def pdf_func(wo):
        return pdf_bsdf.pdf(ctx, surface_interaction(mi, dr, wi, dr.width(wo)), wo)

    return run_chi2(grid, sample_func, pdf_func, scale * cell.chi2_samples, cell.seed + scale - 1, rows, ires)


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


def exact_control(mi, dr, theta_deg, kappa, grid, count, seed, rows=CHI2_ROWS, half_vector=False) -> dict:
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
    wi = mi.Vector3f(direction(theta_deg))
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

    return run_chi2(grid, sample_func, pdf_func, count, seed, rows)


def exact_controls(mi, dr, theta_deg, kappa, grid, count, seed, rows=CHI2_ROWS, half_vector=False) -> dict:
    """:func:`exact_control` on :data:`CONTROL_RUNS` seeds (``seed``, ``seed`` + 10, ...), failing where any
    run's harness check fails or the smallest p is below the Sidak level 1 - 0.99^(1/runs): as likely to
    fail an able harness as one run at 1 %, and far less likely to pass a marginal one. Measured at alpha
    1e-4 and 89 deg (Beckmann half vectors, its own grid, 1e6 samples): the exact lobe fails 17 of 20 seeds
    at 1 % (median p 7e-4), Mitsuba's roughconductor 12 of 20, so one run passes by chance 15 % of the time
    and the BSDF's failure read "sampler" (p 0.32 at one seed)."""
    runs = [exact_control(mi, dr, theta_deg, kappa, grid, count, seed + 10 * k, rows, half_vector)
            for k in range(CONTROL_RUNS)]
    p = min((r["chi2_p"] if r["chi2_p"] is not None else 0.0) for r in runs)
    ok = p >= 1.0 - 0.99 ** (1.0 / CONTROL_RUNS) and not any(r["chi2_harness_fail"] for r in runs)
    return {"chi2_p": p, "chi2_ok": bool(ok)}


def chi2_cause(mi, dr, bsdf, pdf_bsdf, wi, grid, cell) -> dict:
    """The cause of a cell's chi-square failure: the exact control of the BSDF's shape (Phong's lobe
    about the mirror direction, every other one of half vectors) on the same grid, on
    :data:`CONTROL_RUNS` seeds (:func:`exact_controls`); where it passes,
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
    control = exact_controls(mi, dr, cell.theta, kappa, grid, cell.chi2_samples, cell.seed + 7, half_vector=half)
    out = {"control_p": control["chi2_p"], "control_ok": control["chi2_ok"]}
    if control["chi2_ok"]:
        # the harness resolves the lobe: a fresh run (other samples, twice as many) tells a false alarm
        # of the 1 % level (about 1 cell in 100 of a correct sampler) from a failure that repeats
        again = bsdf_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, scale=2)
        out.update({"retest_p": again["chi2_p"], "retest_ok": again["chi2_ok"] and not again["chi2_harness_fail"]})
        if out["retest_ok"]:
            return {**out, "chi2_cause": "chance"}
        # a second fresh run (three times the samples): a correct sampler fails the first run and the
        # fresh one at 1e-4 per cell, a few of the grid's hundreds of re-tested cells (Beckmann, alpha
        # 1e-4, 85 deg: p 0.0081 and 0.0033, then 0.49; Mitsuba's roughconductor, the same samples and
        # pdf there, gives the same p and fails 2 of 100 seeds at 1 %, as the exact lobe 1 of 100)
        third = bsdf_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, scale=3)
        out.update({"retest2_p": third["chi2_p"], "retest_ok": third["chi2_ok"] and not third["chi2_harness_fail"]})
        if out["retest_ok"]:
            return {**out, "chi2_cause": "chance"}
        out["retest_pdf_below"] = again["chi2_pdf_below"]
        if again["chi2_pdf_below"] > 0:  # pdf mass where no sample goes (roughplastic): no rule explains it
            return {**out, "integrated_ok": False, "chi2_cause": "sampler"}
        out["integrated_ok"] = True  # the same fresh samples, the pdf integrated on finer nodes (both)
        for ires in CHI2_IRES_FINE:
            finer = bsdf_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, scale=2, ires=ires)
            # pdf mass below the horizon (Mitsuba's roughplastic) is a mismatch, however it is integrated
            ok = finer["chi2_ok"] and finer["chi2_pdf_below"] == 0.0
            out.update({"integrated_p": finer["chi2_p"], "integrated_ok": ok})
            if not ok:
                break
        return {**out, "chi2_cause": "harness integration" if out["integrated_ok"] else "sampler"}
    fine = bsdf_chi2(mi, dr, bsdf, pdf_bsdf, wi, grid, cell, rows=2 * CHI2_ROWS, scale=2)
    control2 = exact_controls(mi, dr, cell.theta, kappa, grid, 2 * cell.chi2_samples, cell.seed + 8,
                               rows=2 * CHI2_ROWS, half_vector=half)
    out.update({"fine_p": fine["chi2_p"], "fine_ok": fine["chi2_ok"], "control_fine_p": control2["chi2_p"],
                "control_fine_ok": control2["chi2_ok"]})
    if not control2["chi2_ok"]:
        return {**out, "chi2_cause": "harness"}
    return {**out, "chi2_cause": "harness resolution" if fine["chi2_ok"] else "sampler"}
