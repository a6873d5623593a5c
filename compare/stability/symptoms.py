"""The symptoms a stability cell can show, and the checks that more than one kind of cell shares.

:class:`Symptom` is a ``str`` enum: its values are the words results.json, the findings table
and docs/stability.md print (``"1/r^2 error"``, ``"pdf integral > 1"``), so a flag compares
equal to its text and is written as it. A chi-square failure that the measurement re-tested
for its cause (``chi2_cause``, :mod:`.harness`) is reported as the symptom of that cause
(:data:`CHI2_CAUSES`).
"""

from __future__ import annotations

import enum

from .tolerances import CHI2_LEVEL, MIN_HITS

__all__ = ["Symptom", "CHI2_CAUSES", "chi2_failed", "has_bad_values"]


class Symptom(enum.StrEnum):
    """What a cell's figures show, in the words of the report."""

    # BSDF cells (and the chi-square of Warn-spot cells)
    CHI2 = "chi2"
    PDF_INTEGRAL = "pdf integral > 1"
    PDF_BELOW_HORIZON = "pdf > 0 below the horizon"
    SAMPLE_PDF_ZERO = "samples where pdf() = 0"
    ALBEDO_NOT_FINITE = "albedo not finite"
    ENERGY_GAIN = "energy gain"
    ENERGY_LOSS = "energy loss"
    #: The mean sample weight disagrees with the quadrature of eval beyond both their errors.
    WEIGHT_BIAS = "mean weight != quadrature of eval"
    RECIPROCITY = "reciprocity"
    #: A cell that produced NaN, Inf or negative values.
    BAD_VALUES = "non-finite or negative values"
    #: The plugin declined the cell's parameters (a refusal is a result).
    REFUSED = "refused"
    # Warn spot
    FLUX = "flux() error"
    FLUX_EVAL = "eval'd flux error"
    FLUX_LIGHT_TRACER = "light-tracer flux error"
    RAYS_WHERE_ZERO = "rays where I = 0"
    # point lights
    INVERSE_SQUARE = "1/r^2 error"
    #: Receivers whose float32 positions move 1/r^2 by more than the probes accept.
    FLOAT32_POSITIONS = "float32 positions"
    #: Receivers so far from a point light that 1/r^2 is below float32's smallest normal number.
    FLOAT32_UNDERFLOW = "float32 underflow"
    # area lights and sharp lobes under them
    NO_LIGHT = "no light found"
    FEW_HITS = f"under {MIN_HITS} hits"
    BIASED = "biased"
    FIREFLIES = "fireflies"
    # a chi-square failure by its cause (compare/stability/harness.py, chi2_cause), at any incidence
    CHI2_SAMPLER = ("chi2: sampler (an exact lobe of that width passes the harness there; two fresh runs fail "
                    "again)")
    CHI2_CHANCE = ("chi2: not reproduced (a fresh run with twice or three times the samples passes: the 1 % "
                   "level's false alarms)")
    CHI2_REPEATS = "chi2 (a fresh run with twice the samples fails again)"
    CHI2_HARNESS = "chi2: harness (an exact lobe of that width fails too)"
    CHI2_HARNESS_RESOLUTION = "chi2: harness resolution (passes on a 2x finer grid, as the exact lobe)"
    CHI2_HARNESS_INTEGRATION = ("chi2: harness integration (a fresh run fails, the same samples pass with the pdf "
                                "integrated on 8x and 16x finer nodes per cell)")


#: A cell's chi-square failure by its cause (the measurement's ``chi2_cause``).
CHI2_CAUSES = {"sampler": Symptom.CHI2_SAMPLER, "chance": Symptom.CHI2_CHANCE, "repeats": Symptom.CHI2_REPEATS,
               "harness": Symptom.CHI2_HARNESS, "harness resolution": Symptom.CHI2_HARNESS_RESOLUTION,
               "harness integration": Symptom.CHI2_HARNESS_INTEGRATION}


def chi2_failed(r: dict) -> bool:
    """p below the level, no p, or the harness's own sanity checks rejected (e.g. a sample in a cell
    of expected frequency 0): for BSDF and Warn-spot cells alike."""
    return r.get("chi2_p") is None or not r["chi2_p"] >= CHI2_LEVEL or bool(r.get("chi2_harness_fail"))


def has_bad_values(r: dict) -> bool:
    """The cell counted NaN, Inf or negative values (``nan``, ``inf``, ``neg``)."""
    return bool(r.get("nan", 0) or r.get("inf", 0) or r.get("neg", 0))
