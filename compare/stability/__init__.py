"""Stability atlas: where each BSDF and light model fails, measured cell by cell.

A *cell* is one point of a parameter grid (a BSDF at one exponent or roughness and one
incidence angle; a light at one exponent and cutoff; a receiver at one distance; an area light
at one radius). The study's parts, data flowing one way:

=================  ==========================================================================
``grid``           the cells (pure data: parameters and seed) and the BSDF grids
``lights/``        one module per light kind: its grid, measurement, flags, words and figures
``run``            one cell measured through Mitsuba (``run_cell``, a pure function of the
                   cell) and the sweep over workers (``run_sweep``, via ``compare/sweep.py``);
                   with ``bsdf``, ``harness`` (chi-square), ``warp`` (the warped grid) and
                   ``arrays``, the only modules that call Mitsuba
``judge``          figures in, :class:`~.symptoms.Symptom` flags out, in the parent process
                   (the Sidak bound depends on how many cells were run)
``tolerances``     every threshold and float32 tolerance
``knowledge``      what steradian does about each symptom, and the tests that show it
``findings``       the table ``method | regime | symptom | measured figure | what steradian does``
``figures``        heat maps and line charts; ``report``: index.html, stability.md, results.json
``doc``            the generated part of docs/stability.md
=================  ==========================================================================

``judge``, ``knowledge``, ``findings``, ``figures``, ``report`` and ``doc`` import neither
Mitsuba nor the measuring modules; the light kinds they use import both inside ``measure``
only (tests/test_stability.py checks both). This package re-exports what the command and the
tests use; ``judge`` and ``findings`` here are the functions, so import their modules' other
names by full path (``from steradian.compare.stability.judge import bsdf_flags``).

Figures of a BSDF cell (incidence ``wi`` at ``theta`` from the normal):

- ``chi2_p``: Pearson chi-square p-value of the BSDF's sampling against its own
  ``pdf`` (Mitsuba's :class:`mitsuba.chi2.ChiSquareTest`, 1 % level), on a
  warped grid about the mirror direction (:mod:`.warp`): rows get finer
  towards the lobe's axis so that sharp lobes span many cells. On Mitsuba's
  plain (phi, cos theta) grid a lobe of exponent 1e3 falls into one row and the
  test fails for integration reasons, not sampler reasons.
- ``pdf_integral``: the chi-square harness's quadrature of ``pdf`` over the
  sphere (must not exceed 1; below 1 where samples are rejected).
- ``albedo_mc`` +- ``albedo_se``: the directional albedo from the plugin's own
  sample weights, mean of f cos / pdf, with its Monte Carlo standard error;
  ``albedo_quad`` +- ``quad_err``: an independent quadrature of ``eval`` over
  the same warped grid (composite Gauss-Legendre in both parameters; the error
  is the difference to the rule with half the panels). Energy gain: the Monte
  Carlo albedo exceeds 1 by more than its Sidak-corrected bound.
- ``reciprocity_err``: max |f(wi, wo) - f(wo, wi)| / max f over sampled and
  uniform ``wo``, with the float32 tolerance ``4 n_eff eps + 1e-5`` (``c^n``
  carries about n ulps of its base's error; ``n_eff`` the exponent or
  ``2/alpha^2``, Walter et al. 2007, sec. 5.2), capped at 1e-2.
- ``nan``/``inf``/``neg``: counts over every eval, pdf, sample weight and
  sample pdf the cell computed.

The figures of the light cells are described in their modules (:mod:`.lights`).
Units: BSDF values in sr^-1, albedo dimensionless, flux in W for I0 = 1 W/sr,
irradiance in W m^-2, distances in m, angles in degrees where named ``_deg``.

References: K. Pearson (1900) and Mitsuba 3's ``chi2.py`` for the test;
Z. Sidak (1967) for the bound (:mod:`steradian.compare.stats`); D. R. Warn,
"Lighting controls for synthetic images", SIGGRAPH 1983, for the spot's flux;
B. Walter et al., "Microfacet models for refraction through rough surfaces",
EGSR 2007, for n = 2/alpha^2 - 2.
"""

from __future__ import annotations

from .doc import DOC_BEGIN, DOC_END, check_doc, doc_block, update_doc
from .findings import COMPENSATED, TABLE_HEADERS, UNCOMPENSATED, findings, known_fixes, verified_rows
from .grid import ALPHAS, ANGLES, EXPONENTS, SAMPLES, BsdfCell, LightCell, StabilityError, bsdf_cells, control_cells
from .judge import judge
from .knowledge import ACTIONS, DETECTED_BY, FIXED_REGIMES
from .lights import LIGHTS, light_cells
from .lights.lobe import SHARP_LOBES
from .lights.warnspot import warn_flux
from .report import build_report, load_note, machine, write_outputs
from .run import run_cell, run_sweep
from .symptoms import CHI2_CAUSES, Symptom
from .tolerances import CHI2_LEVEL, MIN_HITS, PDF_INTEGRAL_MAX

__all__ = ["BsdfCell", "LightCell", "StabilityError", "EXPONENTS", "ALPHAS", "ANGLES", "SAMPLES", "bsdf_cells",
           "control_cells", "light_cells", "all_cells", "LIGHTS", "SHARP_LOBES", "warn_flux", "run_cell", "run_sweep",
           "judge", "Symptom", "CHI2_CAUSES", "CHI2_LEVEL", "MIN_HITS", "PDF_INTEGRAL_MAX", "ACTIONS", "DETECTED_BY",
           "FIXED_REGIMES", "TABLE_HEADERS", "UNCOMPENSATED", "COMPENSATED", "findings", "verified_rows",
           "known_fixes", "build_report", "write_outputs", "machine", "load_note", "DOC_BEGIN", "DOC_END",
           "doc_block", "check_doc", "update_doc"]


def all_cells(mode: str = "quick", seed: int = 0) -> list:
    """The whole atlas of ``mode`` (``quick`` or ``full``): the BSDF grid with its negative controls,
    then every light kind's cells."""
    return bsdf_cells(mode, seed) + light_cells(mode, seed)
