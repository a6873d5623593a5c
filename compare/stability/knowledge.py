"""What steradian knows about each symptom the atlas finds: the handling and the test that shows it.

Three tables, plain data:

- :data:`KNOWN`: (method pattern, symptom, regime) -> :class:`Handling` (what steradian does,
  and the tests that show it), where the project documents or handles the symptom. The method
  is a prefix, with * and ? as in :mod:`fnmatch` ("" matches every method); the longest
  pattern that matches wins; a regime (BSDFs: "grazing", "below grazing", "float32 half
  vectors"; lights: "narrow cone", "far") is matched first, then the symptom in any regime.
  :data:`ACTIONS` is the same table as the text the findings print.
- :data:`DETECTED_BY`: symptom -> the test that shows the atlas detects it (the cells behind it,
  with a control that passes). A symptom with no row in :data:`KNOWN` reads "none (reported
  here only; detected: <that test>)".
- :data:`FIXED_REGIMES`: the regimes a float32 fix of the BSDF plugins cleared, reported as one
  row each with how many of their cells show none of the cleared symptoms.

tests/test_stability.py checks that every test named here exists. Adding a fix: a
:class:`Handling` with its test, and a row in :data:`KNOWN` or :data:`FIXED_REGIMES`.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

from .symptoms import CHI2_CAUSES, Symptom
from .tolerances import F32_HALF_VECTOR_SHIFT, GRAZING_DEG, POSITION_TOLERANCE

__all__ = ["Handling", "Known", "FixedRegime", "KNOWN", "ACTIONS", "DETECTED_BY", "FIXED_REGIMES", "known_action",
           "detected_by", "named_tests", "MIS_DEFAULT", "LOBE_MIS", "WARN_CLAMP", "WARN_NARROW_CONE",
           "INVERSE_SQUARE_FIX", "CLASSIC_LABEL", "CONTROL_TEST", "COMPENSATION_TEST", "KULLA_CONTY_TEST"]

T = "tests/test_stability.py::"
P = "tests/test_bsdf_precision.py::"


@dataclass(frozen=True)
class Handling:
    """What steradian does about a symptom (``what``), the tests that show it and their controls."""

    what: str
    tests: tuple[str, ...]
    controls: tuple[str, ...] = ()

    def text(self) -> str:
        """``what (test, ..., control test, ...)``: the findings table's last column."""
        return f"{self.what} ({', '.join(self.tests + tuple('control ' + c for c in self.controls))})"


class Known(NamedTuple):
    """One row of :data:`KNOWN`."""

    method: str
    symptom: Symptom
    regime: str
    handling: Handling

    @property
    def key(self) -> str:
        """The symptom as the findings match it: "symptom (regime)", or the symptom alone."""
        return f"{self.symptom} ({self.regime})" if self.regime else str(self.symptom)


class FixedRegime(NamedTuple):
    """A regime a fix cleared: the method pattern (as in :data:`KNOWN`), the regime in words, which
    cells (a predicate on a result), the symptoms the fix removed, and what steradian does (text)."""

    pattern: str
    words: str
    where: Callable[[dict], bool]
    cleared: tuple
    action: str


# --- handlings ------------------------------------------------------------------------------------

_SHARP_LOBES = P + "test_sharp_phong_family_lobes_pass_the_atlas_cell"
_LOBE_TEST = T + "test_sharp_lobe_under_a_small_light_needs_emitter_samples_and_mis_holds"
_FAR_REFUSAL = Handling("refusal: measure irradiance refuses probes farther than 2^63 = 9.2e18 m from a point or "
                        "spot light, where float32's 1/r^2 is subnormal or 0 (steradian.selection.MAX_DISTANCE)",
                        ("tests/test_probe_float32.py::test_far_from_the_light_is_refused_in_one_line",))
#: Area lights: steradian never relies on BSDF sampling alone (the disk-light cells).
MIS_DEFAULT = Handling("better default: steradian's measurements never sample area lights by the BSDF alone "
                       "(probes and irradiance maps: the closed form with a control variate, or emitter sampling "
                       "with MIS; Mitsuba's path/direct weight both by MIS)",
                       (T + "test_measurements_sample_small_area_lights",))
#: The same for sharp lobes under a small disk light.
LOBE_MIS = Handling("better default: steradian's measurements never sample area lights by the BSDF alone (probes "
                    "and irradiance maps: emitter sampling with MIS, or the closed form); Mitsuba's path and direct "
                    "weight emitter and BSDF samples by MIS, unbiased with no fireflies from a 1 mm to a 0.3 m disk",
                    (_LOBE_TEST,))
WARN_CLAMP = Handling("clamp: emission stops at 90 deg for s > 0 (plugins/warnspot.py)",
                      ("tests/test_warnspot.py::test_flux_is_what_is_emitted_beyond_90_degrees",))
WARN_NARROW_CONE = Handling("better method: rays sampled and the cone tested on 1 - cos(theta) (plugins/warnspot.py, "
                            "Precision)",
                            ("tests/test_warnspot.py::test_narrow_cone_rays_stay_inside_and_follow_the_density",))
INVERSE_SQUARE_FIX = Handling("better method: the distance from the offset scaled by its largest component, 1/r^2 "
                              "as (1/(r sqrt c))^2: right or +inf (plugins/warnspot.py, Near the light)",
                              ("tests/test_attenuatedpoint.py::test_inverse_square_is_right_or_inf_down_to_the_light",))
CLASSIC_LABEL = Handling("label: the material sets nonphysical (written to output headers)",
                         (T + "test_classic_phong_gains_energy_and_is_labelled",))
_VCAVITY = Handling("fixed: wi.h = |wi+wo|/2, reciprocal to float32 (plugins/cooktorrance.py, half_cosine)",
                    (P + "test_vcavity_masking_is_reciprocal_and_float32_accurate_at_grazing",
                     P + "test_vcavity_brdf_is_reciprocal_at_grazing_incidence"))
_PHONG = Handling("fixed: cos^n from |R-wo|^2/2 via log1p; passes to n = 1e9 at 0-80 deg (docs/models.md, Float32 "
                  "limits); 89.9 deg remains the grazing regime",
                  (P + "test_phong_lobe_keeps_float32_precision_at_large_exponents", _SHARP_LOBES))
_BLINN = Handling("fixed: cos^n(theta_h) from tan^2 theta_h via log1p (docs/models.md, Float32 limits)",
                  (P + "test_blinn_lobe_keeps_float32_precision_at_large_exponents", _SHARP_LOBES))
_PHONG_D = Handling("fixed: Phong D as (1+tan^2)^(-n/2) (plugins/cooktorrance.py, phong_d)", (_SHARP_LOBES,))
_COMPENSATION = Handling("fixed to the tables' accuracy: tables crowd towards grazing incidence, store the losses, "
                         "normalized by the average as read (plugins/_ms_tables.py); furnace within 2e-3 of 1 at alpha "
                         "1e-4..1, 0-89.9 deg, the gain left here within it",
                         (P + "test_energy_compensation_furnace_reads_one_at_grazing_incidence",),
                         (P + "test_furnace_check_catches_a_misnormalized_compensation",))
_BECKMANN_VNDF = Handling("baseline: Mitsuba's Beckmann visible normals follow the exact Smith G1(wi) (Walter 2007, "
                          "eq. 25), its pdf and weights the rational approximation (eq. 27): the mean weight is off by "
                          "G1/G1_approx - 1, up to 0.31 %, beyond 1e-4 where alpha tan(theta_i) > 0.46 (at any "
                          "incidence); cooktorrance's pdf carries the exact G1 (plugins/_microfacet.py, "
                          "visible_scale)", (P + "test_beckmann_visible_normal_weights_follow_the_exact_smith_g1",))
_BECKMANN_G1 = Handling("fixed: the visible-normal pdf and weights carry the exact Smith G1(wi) (Walter 2007, eq. 25) "
                        "that Mitsuba's sampler draws with (plugins/_microfacet.py, visible_scale)",
                        (P + "test_beckmann_visible_normal_weights_follow_the_exact_smith_g1",),
                        (P + "test_beckmann_weight_check_catches_the_approximate_g1",))
_F32_HALF_VECTORS = Handling(
    "none: the harness cannot judge the sampler where float32 wi and wo move the half vector by "
    f"{F32_HALF_VECTOR_SHIFT:.0%} of the lobe's half-width or more "
    "(steradian.compare.stability.tolerances.float32_node_shift): at alpha 1e-4 and 89 deg the pdf at float32 "
    "directions is off by 5 % rms over the lobe, an exact lobe of that shape fails 17 of 20 seeds and "
    "Mitsuba's roughconductor gives the same p on the same samples; the mean weight agrees with the "
    "quadrature there", (T + "test_a_marginal_harness_is_judged_by_several_control_runs",
                         T + "test_float32_half_vector_cells_are_a_regime_apart"))
_POSITIONS_REFUSAL = ("refusal: measure irradiance refuses probes where float32 positions move E by more than "
                      f"{POSITION_TOLERANCE:g}")

# --- the tables -----------------------------------------------------------------------------------

S = Symptom
#: (method pattern, symptom, regime) -> handling, where the project documents or handles the symptom.
KNOWN = (
    Known("cooktorrance", S.ENERGY_LOSS, "", Handling(
        "fix offered: energy_compensation=true (Kulla & Conty 2017; Known fixes)",
        ("tests/test_cooktorrance.py::test_without_energy_compensation_the_furnace_loses_energy",))),
    Known("attenuatedpoint", S.INVERSE_SQUARE, "", INVERSE_SQUARE_FIX),
    Known("attenuatedpoint", S.FLOAT32_POSITIONS, "", Handling(
        _POSITIONS_REFUSAL + " (steradian.selection.check_delta_light_distance)",
        ("tests/test_probe_float32.py::test_cli_refuses_in_one_line_naming_file_row_and_range",))),
    Known("cooktorrance", S.CHI2_SAMPLER, "float32 half vectors", _F32_HALF_VECTORS),
    Known("roughconductor", S.CHI2_SAMPLER, "float32 half vectors", _F32_HALF_VECTORS),
    Known("point (Mitsuba)", S.INVERSE_SQUARE, "far", _FAR_REFUSAL),
    Known("attenuatedpoint", S.INVERSE_SQUARE, "far", _FAR_REFUSAL),  # the non-physical decay overflows float32 there
    Known("", S.FLOAT32_UNDERFLOW, "", _FAR_REFUSAL),
    Known("point (Mitsuba)", S.FLOAT32_POSITIONS, "", Handling(
        _POSITIONS_REFUSAL, ("tests/test_probe_float32.py::test_the_refusal_is_needed_closer_in",))),
    Known("disk area light, bsdf", S.FIREFLIES, "", MIS_DEFAULT),
    Known("disk area light, bsdf", S.NO_LIGHT, "", MIS_DEFAULT),
    Known("disk area light, bsdf", S.FEW_HITS, "", MIS_DEFAULT),
    Known("sharp lobe, bsdf", S.FIREFLIES, "", LOBE_MIS),
    Known("sharp lobe, bsdf", S.NO_LIGHT, "", LOBE_MIS),
    Known("sharp lobe, bsdf", S.FEW_HITS, "", LOBE_MIS),
    Known("sharp lobe, emitter", S.FIREFLIES, "", LOBE_MIS),
    Known("", S.CHI2_CHANCE, "", Handling("none needed: a false alarm of the per-cell 1 % level, not reproduced",
                                          (T + "test_a_chi2_false_alarm_is_not_reproduced",))),
    Known("", S.CHI2_HARNESS, "", Handling(
        "none: the atlas's harness cannot judge this lobe (an exact von Mises-Fisher lobe of the same width and shape "
        "fails there too); no finding about the sampler",
        (T + "test_grazing_chi2_failure_is_split_into_harness_and_sampler",))),
    Known("", S.CHI2_HARNESS_RESOLUTION, "", Handling(
        "none needed: the cell's grid is too coarse for the lobe there (the exact lobe fails on it too); on a grid "
        "twice as fine the BSDF passes, as the exact lobe",
        (T + "test_a_chi2_failure_of_the_grid_resolution_passes_on_the_finer_grid",))),
    Known("", S.CHI2_HARNESS_INTEGRATION, "", Handling(
        "none needed: the harness's 10 x 10 trapezoid nodes per cell do not integrate the pdf there (Phong at n <= "
        "0.1: max(cos, 0)^n about the mirror direction steps on a great circle that no row follows); the same "
        "samples pass with 80 x 80 and 160 x 160, as an exact uniform lobe with the same step",
        (T + "test_a_step_in_the_pdf_is_the_harness_integration_not_the_sampler",))),
    # the float32 work on the BSDF plugins (tests/test_bsdf_precision.py): a "fixed" row is what the fix
    # leaves (the regime that still fails); a regime the fix cleared has no row here (FIXED_REGIMES)
    Known("cooktorrance * energy_compensation=true", S.ENERGY_GAIN, "", _COMPENSATION),
    # the bias of Mitsuba's Beckmann visible normals, at every incidence where alpha tan(theta_i) > 0.46
    Known("roughconductor beckmann (Mitsuba)", S.WEIGHT_BIAS, "", _BECKMANN_VNDF),
)
#: :data:`KNOWN` as the findings print it: (method pattern, "symptom" or "symptom (regime)") -> text.
ACTIONS = {(k.method, k.key): k.handling.text() for k in KNOWN}
# the longest pattern first (a stable sort: among equals, the table's order)
_BY_PATTERN = sorted(KNOWN, key=lambda k: -len(k.method))

#: The test that shows the atlas detects each symptom (the cells behind it, with a control that passes).
DETECTED_BY = {
    S.CHI2: T + "test_wrong_pdf_fails_chi_square",
    S.ENERGY_GAIN: T + "test_classic_phong_gains_energy_and_is_labelled",
    S.WEIGHT_BIAS: T + "test_weight_bias_is_detected",
    S.PDF_INTEGRAL: T + "test_pdf_integral_and_pdf_below_the_horizon_are_detected",
    S.PDF_BELOW_HORIZON: T + "test_pdf_integral_and_pdf_below_the_horizon_are_detected",
    S.RECIPROCITY: T + "test_reciprocity_check_detects_an_asymmetric_bsdf",
    S.SAMPLE_PDF_ZERO: T + "test_judge_flags_each_symptom",
    S.BAD_VALUES: T + "test_judge_flags_each_symptom",
    S.ALBEDO_NOT_FINITE: T + "test_judge_flags_each_symptom",
    S.INVERSE_SQUARE: T + "test_point_light_near_the_light_is_right_or_inf",
    S.FLOAT32_POSITIONS: T + "test_float32_positions_are_flagged",
    S.FLOAT32_UNDERFLOW: T + "test_point_light_far_side_is_right_subnormal_or_flagged",
    S.FIREFLIES: T + "test_bsdf_sampling_misses_a_small_area_light",
    S.NO_LIGHT: T + "test_bsdf_sampling_misses_a_small_area_light",
    S.FEW_HITS: T + "test_bsdf_sampling_misses_a_small_area_light",
    S.BIASED: T + "test_judge_flags_each_symptom",
    S.RAYS_WHERE_ZERO: "tests/test_warnspot.py::test_narrow_cone_rays_stay_inside_and_follow_the_density",
    S.FLUX: T + "test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form",
    S.FLUX_EVAL: T + "test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form",
    S.FLUX_LIGHT_TRACER: T + "test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form",
    S.REFUSED: T + "test_judge_flags_each_symptom",
    **{cause: T + "test_grazing_chi2_failure_is_split_into_harness_and_sampler" for cause in CHI2_CAUSES.values()},
    S.CHI2_REPEATS: T + "test_wrong_pdf_fails_chi_square",
    S.CHI2_HARNESS_INTEGRATION: T + "test_a_step_in_the_pdf_is_the_harness_integration_not_the_sampler",
    S.CHI2_HARNESS_RESOLUTION: T + "test_a_chi2_failure_of_the_grid_resolution_passes_on_the_finer_grid",
}
#: The test behind a negative control's row (it must fail).
CONTROL_TEST = DETECTED_BY[S.CHI2]
#: The compensated furnace's tests (the known-fixes rows).
KULLA_CONTY_TEST = "tests/test_cooktorrance.py::test_energy_compensation_white_furnace_reads_one"
COMPENSATION_TEST = P + "test_energy_compensation_furnace_reads_one_at_grazing_incidence"

_GAIN_FIXES = (S.CHI2, S.PDF_INTEGRAL, S.WEIGHT_BIAS)
#: Regimes a float32 fix of the BSDF plugins cleared. A cell of the regime that still shows a cleared
#: symptom keeps its own row in the table with the default handling.
FIXED_REGIMES = (
    FixedRegime("cooktorrance */vcavity/", "grazing", lambda r: r["theta"] >= GRAZING_DEG, (S.RECIPROCITY,),
                _VCAVITY.text()),
    FixedRegime("phong", "exponent 1e4 and up, below grazing", lambda r: r["x"] >= 1e4 and r["theta"] < GRAZING_DEG,
                _GAIN_FIXES, _PHONG.text()),
    FixedRegime("blinn", "exponent 1e4 and up, below grazing", lambda r: r["x"] >= 1e4 and r["theta"] < GRAZING_DEG,
                _GAIN_FIXES, _BLINN.text()),
    FixedRegime("cooktorrance blinn/", "alpha 0.01 and below, below grazing",
                lambda r: r["x"] <= 0.01 and r["theta"] < GRAZING_DEG, _GAIN_FIXES, _PHONG_D.text()),
    # where Mitsuba's approximate G1 departs from the exact one by more than 1e-4 (alpha tan(theta_i) > 0.46)
    FixedRegime("cooktorrance beckmann/", "alpha tan(theta_i) above 0.46",
                lambda r: r["x"] * math.tan(math.radians(r["theta"])) > 0.46, (S.WEIGHT_BIAS,), _BECKMANN_G1.text()),
)


def known_action(method: str, symptom: str, regime: str) -> str | None:
    """The text of :data:`KNOWN`'s row for ``symptom`` of ``method`` in ``regime``, or None."""
    for key in ([f"{symptom} ({regime})"] if regime else []) + [str(symptom)]:
        for k in _BY_PATTERN:
            if fnmatch.fnmatchcase(method, k.method + "*") and k.key == key:
                return k.handling.text()
    return None


def detected_by(symptom: str) -> str:
    """The test that shows the atlas detects ``symptom``."""
    return DETECTED_BY.get(symptom, T + "test_judge_flags_each_symptom")


def named_tests() -> list[str]:
    """Every test these tables name (``path::name``), for the check that each exists."""
    handlings = [k.handling for k in KNOWN] + [_VCAVITY, _PHONG, _BLINN, _PHONG_D, _BECKMANN_G1, MIS_DEFAULT,
                                               LOBE_MIS, WARN_CLAMP, WARN_NARROW_CONE, CLASSIC_LABEL]
    ids = [t for h in handlings for t in h.tests + h.controls] + list(DETECTED_BY.values())
    return sorted(set(ids + [KULLA_CONTY_TEST, COMPENSATION_TEST]))
