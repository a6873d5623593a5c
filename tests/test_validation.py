"""The validation suite: case files, the statistics of the verdict, correct renders pass, wrong ones fail.

Tolerances here are the cases' own (stated and explained in each JSON file)
and the Sidak/Student-t bounds of steradian.compare.stats; the simulation
tests derive theirs from the binomial standard error of a rejection rate.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from steradian.compare import analytic as an
from steradian.compare import stats, validation

CASES = {c.name: c for c in validation.load_cases()}


# --- the case files --------------------------------------------------------------------------

def test_case_files_are_complete():
    required = {"point_plane", "warnspot_plane", "disk_source", "sphere_source", "cie171_room", "flux_black_room",
                "enclosure_cube-rho0.5", "enclosure_cube-rho0.9", "integrating_sphere-rho0.5",
                "integrating_sphere-rho0.9", "solid_angle_sphere", "lambertian_disk", "white_furnace_diffuse-rho1",
                "white_furnace_phong-lobe", "white_furnace_blinn-lobe", "white_furnace_cooktorrance-lobe"}
    assert required <= set(CASES)
    for case in CASES.values():
        assert case.scene.is_file() and case.source and case.tolerance_why, case.name
        assert 0 < case.tolerance <= 0.01, case.name
        assert "quick" in case.modes and "full" in case.modes, case.name
        values = case.analytic_values()
        assert all(math.isfinite(v) for v in values), case.name


def test_cie171_checks_use_the_room_geometry():
    # The expectation is Lambert's contour integral over the source as placed in the XML.
    case = CASES["cie171_room"]
    a = case.analytic_values()[0]
    zs = case.params["zs"]
    corners = np.array([[1.5, 1.5, zs], [2.5, 1.5, zs], [2.5, 2.5, zs], [1.5, 2.5, zs]])
    assert a == pytest.approx(an.irradiance_polygon(case.params["L"], corners, [2, 2, 0], [0, 0, 1]), rel=1e-12)


def test_flux_box_nodes_integrate_the_point_source_exactly():
    # The flux case sums E over Gauss-Legendre nodes; with the closed-form E the sum
    # must give 4 pi I to 1e-9 (the quadrature error, 1e-10 at 24 nodes), far below
    # the case's 1e-4 tolerance.
    c = CASES["flux_black_room"]
    box, n = c.checks[0]["box"], c.checks[0]["nodes"]
    P, N, W = validation.box_nodes(box, n)
    src = [c.params["px"], c.params["py"], c.params["pz"]]
    E = np.array([an.irradiance_point_at(c.params["I"], src, p, nn) for p, nn in zip(P, N)])
    assert np.sum(W) == pytest.approx(2 * (2 * 3 + 2 * 2.5 + 3 * 2.5), rel=1e-12)
    assert np.sum(W * E) == pytest.approx(an.flux_point(c.params["I"]), rel=1e-9)


def test_pixel_solid_angles_tile_the_sphere():
    om = validation.pixel_solid_angles(64)
    assert 6 * om.sum() == pytest.approx(4 * np.pi, rel=1e-12)


def test_select_by_pattern():
    cases = list(CASES.values())
    assert {c.name for c in validation.select(cases, "enclosure", "quick")} == {"enclosure_cube-rho0.5",
                                                                                "enclosure_cube-rho0.9"}
    assert [c.name for c in validation.select(cases, "point_plane,flux_*", "quick")] == ["flux_black_room",
                                                                                      "point_plane"]


def test_skip_reason_names_the_missing_plugin(mi_rgb):
    case = dataclasses.replace(CASES["white_furnace_phong-lobe"], requires=["nosuchbsdf"])
    assert "nosuchbsdf" in validation.skip_reason(case)
    assert validation.skip_reason(CASES["point_plane"]) is None


# --- statistics ------------------------------------------------------------------------------

def test_t_quantiles_against_published_tables():
    # Student t table values (e.g. NIST/SEMATECH e-Handbook, table 1.3.6.7.2), 4 digits.
    assert stats.t_ppf(0.975, 15) == pytest.approx(2.131, abs=5e-4)
    assert stats.t_ppf(0.995, 3) == pytest.approx(5.841, abs=5e-4)
    assert stats.t_ppf(0.95, 1) == pytest.approx(6.314, abs=5e-4)
    assert stats.t_ppf(0.975, None) == pytest.approx(1.95996, abs=1e-5)


def test_sidak_alpha():
    assert stats.sidak_alpha(0.05, 1) == pytest.approx(0.05, rel=1e-12)
    assert (1 - stats.sidak_alpha(0.01, 30)) ** 30 == pytest.approx(0.99, rel=1e-12)


def test_sidak_bound_holds_the_family_wise_rate():
    # m = 30 checks, each a mean of K = 8 normal passes judged with its own estimated
    # stderr: the suite must wrongly fail a correct renderer with probability alpha.
    # 20000 simulated suites: binomial stderr of the rate sqrt(a (1 - a) / n) = 7e-4
    # at alpha = 0.01, so 4 stderr (0.0028) bounds the deviation.
    rng = np.random.default_rng(1)
    m, K, n, alpha = 30, 8, 20000, 0.01
    passes = rng.normal(size=(n, m, K))
    z = passes.mean(axis=2) / (passes.std(axis=2, ddof=1) / np.sqrt(K))
    rate = np.mean(np.any(np.abs(z) > stats.z_bound(m, alpha, K - 1), axis=1))
    assert abs(rate - alpha) < 4 * math.sqrt(alpha * (1 - alpha) / n)
    # With the normal bound instead of Student's t the rate is far too high.
    rate_normal = np.mean(np.any(np.abs(z) > stats.z_bound(m, alpha, None), axis=1))
    assert rate_normal > 5 * alpha


def test_verdict_needs_both_z_and_tolerance():
    # Noisy but unbiased-looking: z small, relative error 3 % above a 1 % tolerance -> fail.
    v = stats.verdict(1.03, 0.05, 1.0, tolerance=0.01, m=10, dof=15)
    assert abs(v.z) < v.bound and not v.passed and "tolerance" in v.reason
    # Precise but biased: 0.5 % inside the tolerance, z = 50 -> fail.
    v = stats.verdict(1.005, 1e-4, 1.0, tolerance=0.01, m=10, dof=15)
    assert v.rel_error < 0.01 and not v.passed and "|z|" in v.reason
    # Exact estimator: judged on the float32 floor.
    assert stats.verdict(1.0 + 2e-7, 0.0, 1.0, 1e-4, m=10).passed
    assert not stats.verdict(1.0 + 1e-4 * 0.5, 0.0, 1.0, 1e-4, m=10).passed
    # No error estimate: cannot be judged.
    assert not stats.verdict(1.0, math.nan, 1.0, 0.01).passed


# --- renders: the quick suite passes, wrong renders fail ------------------------------------

@pytest.fixture(scope="module")
def quick_suite():
    import steradian

    steradian.set_variant("llvm_ad_rgb")
    cases = validation.select(list(CASES.values()), None, "quick")
    return validation.run_suite(cases, "quick", seed=0, progress=False, studies=False)


def test_quick_suite_passes(quick_suite):
    assert not quick_suite.skipped, quick_suite.skipped
    failures = [(r.case, r.check, r.verdict.reason) for r in quick_suite.failures]
    assert not failures
    assert quick_suite.m >= 30


def test_quick_suite_results_json(quick_suite, tmp_path):
    out = validation.write_outputs(quick_suite, tmp_path)
    data = json.loads(out["json"].read_text())
    row = data["cases"][0]
    for key in ("value", "stderr", "analytic", "expected", "z", "rel_error", "verdict", "spp", "seconds"):
        assert key in row
    assert data["passed"] is True and data["checks"] == quick_suite.m
    sa = [r for r in data["cases"] if r["case"] == "solid_angle_sphere"][0]
    assert sa["expected"] != sa["analytic"] and sa["expected"] is not None


def _judge_alone(results, case, m):
    return validation.judge(results, {case.name: case.tolerance}, m=m)


def test_intensity_two_percent_high_fails_exact_case(mi_rgb, quick_suite):
    case = CASES["point_plane"]
    res, _ = validation.run_case(case, "quick", render_params={"I": case.params["I"] * 1.02})
    assert not any(r.verdict.passed for r in _judge_alone(res, case, quick_suite.m))


def test_intensity_two_percent_high_fails_monte_carlo_case(mi_rgb, quick_suite):
    # Area source 2 % too bright: relative standard error ~0.1 % at the quick settings.
    case = CASES["disk_source"]
    res, _ = validation.run_case(case, "quick", render_params={"L": case.params["L"] * 1.02})
    assert not any(r.verdict.passed for r in _judge_alone(res, case, quick_suite.m))
    case = CASES["enclosure_cube-rho0.5"]
    res, _ = validation.run_case(case, "quick", render_params={"Le": case.params["Le"] * 1.02})
    assert not _judge_alone(res, case, quick_suite.m)[0].verdict.passed


def test_missing_cosine_fails(mi_rgb, quick_suite):
    # Measuring with the receiver facing the source drops the receiver's cos factor
    # (E = I / d^2 instead of I h / d^3): the classic bug must fail.
    case = CASES["point_plane"]
    p = np.array(case.checks[1]["position"], float)
    to_src = np.array([0, 0, case.params["h"]]) - p
    wrong = validation.replace_check(case, 1, normal=list(to_src / np.linalg.norm(to_src)))
    res, _ = validation.run_case(wrong, "quick")
    verdicts = _judge_alone(res, wrong, quick_suite.m)
    assert not verdicts[1].verdict.passed and verdicts[0].verdict.passed  # x = 0 has cos = 1 anyway
    # The same in a Monte Carlo case (area source, CIE room floor point).
    case = CASES["cie171_room"]
    p = np.array(case.checks[1]["position"], float)
    to_src = np.array([2, 2, case.params["zs"]]) - p
    wrong = validation.replace_check(case, 1, normal=list(to_src / np.linalg.norm(to_src)))
    res, _ = validation.run_case(wrong, "quick")
    assert not _judge_alone(res, wrong, quick_suite.m)[1].verdict.passed


def test_solid_angle_meter_judged_against_its_own_expectation(mi_rgb, quick_suite):
    # z is against the estimator's exact expectation (pixel coverage x pixel solid angle), the
    # relative error against Omega. At 16 px the footprint bias is +0.59 % (inside the 1 %
    # tolerance) and 16 x 16384 spp make the relative standard error ~6e-4 (measured), so a verdict that
    # ignored the bias (z against Omega, ~10 sigma; bound 4.7) fails while the correct one passes.
    case = CASES["solid_angle_sphere"]
    res16 = dataclasses.replace(case, modes={"quick": {"spp": 16384, "passes": 16, "params": {"res": 16}}})
    res, _ = validation.run_case(res16, "quick")
    r = res[0]
    omega = an.solid_angle_sphere(case.params["R"], np.linalg.norm([case.params[k] for k in ("cx", "cy", "cz")]))
    # The expectation is the construction test_analytic checks against brute-force supersampling
    # (not a number pasted from a run); here only its wiring and the premise (bias in (0, tol)).
    c = [case.params[k] for k in ("cx", "cy", "cz")]
    assert r.analytic == pytest.approx(omega, rel=1e-12)
    assert r.expected == pytest.approx(an.solid_angle_meter_expectation(case.params["R"], c, 16), rel=1e-12)
    assert 0 < r.expected / omega - 1 < case.tolerance
    assert _judge_alone(res, res16, quick_suite.m)[0].verdict.passed
    ignored = stats.verdict(r.value, r.stderr, r.analytic, case.tolerance, quick_suite.m, dof=r.dof)
    assert not ignored.passed and "|z|" in ignored.reason and ignored.rel_error < case.tolerance
    # A source 2 % too large in solid angle (R 1 % larger) fails at the quick settings.
    res, _ = validation.run_case(case, "quick", render_params={"R": case.params["R"] * 1.01})
    v = _judge_alone(res, case, quick_suite.m)[0].verdict
    assert not v.passed and v.rel_error > case.tolerance and abs(v.z) > v.bound


# --- other variants: exact delta-light cases and one Monte Carlo case ----------------------

_VARIANT_SUBSET = ("point_plane", "warnspot_plane", "flux_black_room", "disk_source")


@pytest.mark.parametrize("variant", ["llvm_ad_mono", "llvm_ad_spectral"])
def test_quick_subset_passes_in_other_variants(variant):
    # The same verdict as in llvm_ad_rgb (Sidak bound over this subset's checks, the cases'
    # own tolerances). Spectral: the analytic values carry the film's rgb round-trip factor
    # (validation.film_colour_factor); without it the exact cases are 1.09e-4 low and fail.
    import steradian

    steradian.set_variant(variant)
    try:
        cases = [CASES[n] for n in _VARIANT_SUBSET]
        suite = validation.run_suite(cases, "quick", seed=0, progress=False, studies=False)
        assert not suite.skipped, suite.skipped
        failures = [(r.case, r.check, r.verdict.reason) for r in suite.failures]
        assert not failures
        exact = [r for r in suite.results if r.case != "disk_source"]
        assert exact and all(r.stderr == 0 for r in exact)
        factor = validation.film_colour_factor()
        if variant == "llvm_ad_mono":
            assert factor == 1.0
        else:
            # Not pinned to a pasted run value: the exact cases passing above on the float32 floor
            # already pin it; here only that it is not 1, i.e. the check below is not vacuous.
            assert abs(factor - 1) > 1e-5
            unfactored = [stats.verdict(r.value, r.stderr, r.analytic, CASES[r.case].tolerance, suite.m, dof=r.dof)
                          for r in exact if r.analytic > 0]
            assert unfactored and not any(v.passed for v in unfactored)
    finally:
        steradian.set_variant("llvm_ad_rgb")
