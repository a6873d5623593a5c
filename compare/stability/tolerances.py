"""Every threshold and float32 tolerance of the stability atlas, in one place.

The judge (:mod:`.judge`) compares the figures of a cell with the thresholds here; the
measurements (:mod:`.bsdf`, :mod:`.lights`) store the tolerances computed here beside the
figures they bound (``reciprocity_tol``, ``flux_tol``, ...), so that results.json carries both.
Statistical bounds (Sidak) come from :mod:`steradian.compare.stats`; these are the
deterministic ones: float32 precision, the harness's level, display thresholds.

Units: relative errors dimensionless, angles in degrees where named ``_DEG``.
"""

from __future__ import annotations

import math

import numpy as np

from steradian import selection as _selection

__all__ = ["F32_EPS", "F32_MAX", "F32_TINY", "F32_SUBNORMAL_ULP", "PDF_INTEGRAL_MAX", "CHI2_LEVEL", "FIREFLY_RATIO",
           "MIN_HITS", "QUAD_FLOOR", "QUAD_ROTATE_SHIFT", "GRAZING_DEG", "NARROW_CONE_DEG", "POSITION_TOLERANCE",
           "F32_HALF_VECTOR_SHIFT", "COMPENSATION_ACCURACY", "POINT_REL_TOL", "FLUX_LT_TOL", "reciprocity_tol",
           "float32_node_shift", "flux_tol", "flux_eval_tol"]

F32_EPS = float(np.finfo(np.float32).eps)  # 2^-23
F32_MAX = float(np.finfo(np.float32).max)  # 3.4e38
F32_TINY = float(np.finfo(np.float32).tiny)  # 1.2e-38, the smallest normal float32
F32_SUBNORMAL_ULP = 2.0 ** -149  # the spacing of float32's subnormal numbers
#: A pdf integral above this fails: the harness quadrature is good to better than 1e-3 on
#: lobes it resolves (measured on the known-good cells; docs/stability.md).
PDF_INTEGRAL_MAX = 1.01
CHI2_LEVEL = 0.01
#: A pixel this many times the mean reads as a firefly (a display threshold, not a statistic).
FIREFLY_RATIO = 10.0
#: Below this many non-zero samples the mean of an area-light estimate is not judged for bias
#: (its distribution is far from normal; the z-test would not hold its level).
MIN_HITS = 100
#: Relative accuracy credited to the albedo quadrature at least (its half-panel error estimate can
#: be smaller): lobes it resolves integrate to their closed form within 6e-6 on this grid (Beckmann,
#: alpha 1e-4, at 45 deg: 1.0000055; Lafortune's phong n = 10 at normal incidence: 1.000000).
QUAD_FLOOR = 1e-5
#: A single rule's float32 error, measured against the same rule in float64: at most 1/30 of
#: :func:`float32_node_shift` (alpha 1e-4: 1/39 at 85 deg, 1/70 at 89 deg; alpha 3e-4, 80 deg:
#: 1/30; the spread over rotated copies about 1/100). Rotated copies are taken where that
#: bound, shift / 30, exceeds the relative error the atlas credits every rule with, 1e-5
#: (QUAD_FLOOR above).
QUAD_ROTATE_SHIFT = 30 * 1e-5
#: Incidence angles from this on (degrees) are reported as their own regime.
GRAZING_DEG = 85.0
#: Spot cutoffs up to this (degrees) are reported as their own regime (float32 directions).
NARROW_CONE_DEG = 1.0
#: The relative change of E that the probes allow float32 positions to cause (steradian.selection).
POSITION_TOLERANCE = _selection.POSITION_TOLERANCE
#: Where float32 wi and wo move a microfacet lobe's half vector by this fraction of its half-width or
#: more, the harness cannot judge the sampler: at alpha 1e-4 and 89 deg (a shift of 4.8 %) the pdf at
#: float32 directions is off by 5 % rms over the lobe and an exact lobe of that shape fails 17 of 20
#: seeds (tests/test_stability.py::test_a_marginal_harness_is_judged_by_several_control_runs).
F32_HALF_VECTOR_SHIFT = 0.03
#: The compensated furnace's accuracy the tables are built to (plugins/_ms_tables.py; the tolerance of
#: tests/test_bsdf_precision.py::test_energy_compensation_furnace_reads_one_at_grazing_incidence).
COMPENSATION_ACCURACY = 2e-3
#: |E r^2 / I - 1/decay| of a point light: a subtraction, a scale, a norm, a reciprocal and a square in float32.
POINT_REL_TOL = 16.0 * F32_EPS
#: The light tracer's mean weight (float32 weights) against Warn's closed form of the flux.
FLUX_LT_TOL = 8.0 * F32_EPS


def reciprocity_tol(n_eff: float) -> float:
    """float32 tolerance of |f(wi, wo) - f(wo, wi)| / max f: c^n carries about n ulps of its base's
    error (4 n eps, as the plugin tests use), 1e-5 for the rest; capped at 1e-2 (beyond, float32
    cannot resolve the lobe and any larger asymmetry is reported as a failure)."""
    return min(4.0 * n_eff * F32_EPS + 1e-5, 1e-2)


def float32_node_shift(theta_deg: float, n_eff: float) -> float:
    """How far float32 rounding moves the half vector of a quadrature node, relative to the lobe's
    half-width delta = 1/sqrt(n_eff): a unit direction rounded to float32 is off by up to eps32/2
    per component, and h = (wi + wo)/|wi + wo| divides that by |wi + wo| = 2 cos(theta_i) near the
    mirror direction (at least 2 delta): eps32 / (2 delta max(cos theta_i, delta)). A lobe about
    the reflected direction (Phong) is moved by eps32 / delta, less."""
    delta = 1.0 / math.sqrt(n_eff)
    return F32_EPS / (2.0 * delta * max(math.cos(math.radians(theta_deg)), delta))


def flux_tol(u_split: float) -> float:
    """flux() of a Warn spot against the closed form: flux() is float64, and the reference's
    1 - cos^(s+1) cancels: eps64 / (1 - cos theta_c), ``u_split`` = 1 - cos theta_c."""
    return 4.0 * 2.0 ** -52 / max(u_split, 1e-300) + 1e-12


def flux_eval_tol(exponent: float, q: float, q2: float, closed: float) -> float:
    """The quadrature ``q`` of a Warn spot's intensity against the closed form ``closed``: c^s carries
    s ulps of float32 (4 s eps), plus the quadrature's own error (``q2``: the rule with half the panels)."""
    return 4.0 * max(exponent, 1.0) * F32_EPS + 1e-5 + 3.0 * abs(q - q2) / closed
