"""The verdicts of the stability atlas: measured figures (plain dicts) in, symptoms out.

:func:`judge` runs in the parent process, after the sweep: the Sidak bound of the Monte Carlo
comparisons (Z. Sidak 1967, :func:`steradian.compare.stats.z_bound`) depends on how many cells
were run. A BSDF cell (incidence ``wi`` at ``theta`` from the normal) is flagged for

- ``chi2``: the chi-square p below the 1 % level (or the harness's sanity checks failed);
- ``pdf integral > 1``: above :data:`.tolerances.PDF_INTEGRAL_MAX`; ``pdf > 0 below the horizon``;
- ``energy gain``: the Monte Carlo albedo (mean f cos / pdf) above 1 by more than its Sidak bound;
  ``mean weight != quadrature of eval``: it disagrees with the quadrature of eval beyond both errors;
- ``reciprocity``: max |f(wi, wo) - f(wo, wi)| / max f above its float32 tolerance;
- ``samples where pdf() = 0``, ``albedo not finite``, ``non-finite or negative values``.

A light cell is flagged by its kind (:data:`.lights.LIGHTS`). No Mitsuba here.
"""

from __future__ import annotations

import math

from .. import stats
from .lights import kind_of
from .symptoms import Symptom, chi2_failed, has_bad_values
from .tolerances import CHI2_LEVEL, PDF_INTEGRAL_MAX, QUAD_FLOOR

__all__ = ["judge", "bsdf_flags"]


def judge(results: list[dict], alpha: float = stats.DEFAULT_ALPHA) -> dict:
    """Add ``flags`` (a list of :class:`Symptom`) to every result; return the bounds used.

    Monte Carlo comparisons use the two-sided Sidak bound over every such comparison of
    the sweep (:func:`steradian.compare.stats.z_bound`), so that a correct model is
    flagged anywhere in the sweep with probability at most ``alpha``.
    """
    kinds = [kind_of(r) for r in results]
    # two per BSDF cell (energy gain, mean weight against eval); the light kinds' own (a bias z-test each)
    m = max(1, sum(2 if k is None else k.comparisons for k in kinds))
    bound = stats.z_bound(m, alpha)
    for r, kind in zip(results, kinds):
        flags = bsdf_flags(r, bound) if kind is None else kind.flags(r, bound)
        r["flags"] = flags + ([Symptom.BAD_VALUES] if has_bad_values(r) else [])
    return {"z_bound": bound, "comparisons": m, "alpha": alpha, "chi2_level": CHI2_LEVEL,
            "pdf_integral_max": PDF_INTEGRAL_MAX}


def _quadrature_error(r: dict, bound: float) -> float | None:
    """The error of the quadrature of eval judged against ``bound``: the cell's (the rule with half
    the panels and the float32 rounding of the nodes, :func:`.bsdf.quadrature`), at
    least QUAD_FLOOR relative. The float32 part is the standard error of the mean of the cell's
    rotated copies of the rule, from their spread: with few copies it is itself uncertain, so it is
    scaled by Student's t over the normal quantile at the bound's level (1.6 for 16 copies at
    |z| = 4.83), which keeps a correct cell's false-alarm probability at the bound's. Also stored
    as ``albedo_quad_err``."""
    q, qe = r.get("albedo_quad"), r.get("quad_err")
    if q is None or qe is None:
        return None
    qe = max(qe, QUAD_FLOOR * abs(q))
    f32, copies = r.get("quad_f32_err") or 0.0, r.get("quad_rotations") or 1
    if copies > 1 and f32 > 0:
        tail = 0.5 * math.erfc(bound / math.sqrt(2.0))
        t = stats.t_ppf(1.0 - tail, copies - 1) / bound
        qe = math.sqrt(qe * qe + (t * t - 1.0) * f32 * f32)  # f32 enters quad_err once already
    r["albedo_quad_err"] = qe
    return qe


def bsdf_flags(r: dict, bound: float) -> list[Symptom]:
    """The symptoms of BSDF result ``r`` but bad values; ``bound``: the sweep's Sidak |z| bound."""
    flags = [Symptom.CHI2] if chi2_failed(r) else []
    if r.get("pdf_integral") is not None and r["pdf_integral"] > PDF_INTEGRAL_MAX:
        flags.append(Symptom.PDF_INTEGRAL)
    if r.get("pdf_below") is not None and r["pdf_below"] > 0:
        flags.append(Symptom.PDF_BELOW_HORIZON)
    if r.get("sample_pdf_zero", 0) > 0:
        flags.append(Symptom.SAMPLE_PDF_ZERO)
    a, se = r.get("albedo_mc"), r.get("albedo_se")
    q, qe = r.get("albedo_quad"), _quadrature_error(r, bound)
    if a is None or se is None:
        flags.append(Symptom.ALBEDO_NOT_FINITE)
    else:
        r["gain_z"] = (a - 1.0) / math.hypot(se, stats.FLOAT32_FLOOR)
        if r["gain_z"] > bound:
            flags.append(Symptom.ENERGY_GAIN)
        if q is not None and qe is not None:
            r["consistency_z"] = (a - q) / math.sqrt(se * se + qe * qe + (stats.FLOAT32_FLOOR * max(q, 1e-30)) ** 2)
            if abs(r["consistency_z"]) > bound:
                flags.append(Symptom.WEIGHT_BIAS)
    if r.get("reciprocity_err") is None or r["reciprocity_err"] > r["reciprocity_tol"]:
        flags.append(Symptom.RECIPROCITY)
    return flags

