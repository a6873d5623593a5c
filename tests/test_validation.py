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
from steradian import spectral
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


def _figures(suite) -> list:
    """Every figure of a suite that does not measure time: per check, then the images and the studies."""
    rows = [(r.case, r.check, r.value, r.stderr, r.dof, r.spp, r.passes, r.variant, r.verdict.z, r.verdict.bound,
             r.verdict.passed, {k: v for k, v in r.model.items() if k != "seconds_choosing"}) for r in suite.results]
    return rows + [sorted(suite.images), suite.studies]


def test_the_suite_on_two_worker_processes_equals_the_run_in_this_process():
    """Cells are pure functions of (parameters, seed): the cases (an exact probe case, a rendered one in
    16 passes) and a convergence study (5 spp levels x 16 renders), in the plan's variant (mono: the
    workers start in llvm_ad_rgb and switch), give the same numbers, verdicts, images and study figures
    on 2 spawned workers as here."""
    import steradian
    from steradian.compare.study_render import current_variant
    from steradian.compare.validation.measure import ModelAsk

    steradian.set_variant("llvm_ad_rgb")
    # lambertian_disk's convergence study alone: its speed-accuracy study takes most of the quick suite's time
    cases = [CASES["point_plane"], dataclasses.replace(CASES["lambertian_disk"], studies=["convergence"])]
    runs, seen = {}, {}
    for workers in (None, 2):
        seen[workers] = []
        runs[workers] = validation.run_suite(
            cases, "quick", seed=0, progress=False, model=ModelAsk("auto"), workers=workers,
            on_case=lambda case, res, w=workers: seen[w].append((case.name, [r.verdict.passed for r in res])))
    here, there = runs[None], runs[2]
    assert _figures(here) == _figures(there)
    assert all(np.array_equal(a, b) for n in here.images for a, b in zip(here.images[n], there.images[n]))
    assert len(here.studies["convergence"]["lambertian_disk"]["rms_rel_error"]) == 5  # the study ran
    assert {r.variant for r in there.results} == {"llvm_ad_mono"} and here.passed and there.passed
    assert sorted(seen[None]) == sorted(seen[2]) and len(seen[2]) == 2  # each case reported, judged, as it ended
    assert (here.ran_on, there.ran_on) == ("this process", "2 worker processes")
    assert current_variant() == "llvm_ad_rgb"  # the caller's variant again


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
        factor = spectral.film_colour_factor()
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


# --- case files are input: the expression language and the schema ----------------------------

from steradian.compare.validation import expression  # noqa: E402

from _unseen import unseen_share  # noqa: E402


def _case_dir(tmp_path, **changes):
    """A copy of the bundled point_plane case in ``tmp_path`` with top-level fields changed (None: removed)."""
    from steradian.paths import scene

    data = json.loads(scene("validation/point_plane.json").read_text())
    data["scene"] = str(scene("validation/point_plane.xml"))
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    (tmp_path / "x.json").write_text(json.dumps(data))
    return tmp_path


def _with_analytic(tmp_path, text):
    from steradian.paths import scene

    checks = json.loads(scene("validation/point_plane.json").read_text())["checks"][:1]
    checks[0]["analytic"] = text
    return _case_dir(tmp_path, checks=checks)


def _load_error(directory) -> str:
    with pytest.raises(validation.ValidationError) as e:
        validation.load_cases(directory)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(directory / "x.json")), msg
    return msg


HOSTILE = {
    "().__class__.__base__.__subclasses__()": "'__subclasses__' is not allowed",
    "h.real": "'real' is not allowed",
    "10**10**10": "exponent 10000000000.0 is out of range",
    "2 ** 65": "exponent 65.0 is out of range",
    "lambda: 1": "'lambda' is not allowed",
    "[c for c in [1, 2]]": "comprehension",
    "[1, 2][0]": "subscript",
    "irradiance_point(I, h, offset=1.0)": "'offset=' (a keyword argument) is not allowed",
    "'abc'": "'abc' (a str, not a number) is not allowed",
    "__import__('os')": "'__import__' is not a function of the language",
    "open": "'open' is not a parameter of the case or a known function",
    "sqrt": "'sqrt' is a function",
    "I if h else 0": "'I if h else 0' is not allowed",
    "h < 1": "'Lt' (an operator) is not allowed",
    "irradiance_point(*[I, h])": "argument unpacking",
    "ortho_pixel_means(radians, [0, 0, 99999, 99999], 99999, 1.1)": "'ortho_pixel_means' is not a function",
    "1" + " + 1" * 600: "characters; at most 1000",
    "1" * 400: "is not a finite number",
    "(" * 300 + "1" + ")" * 300: "is not an expression (syntax error",
    "norm([" + ", ".join(["1"] * 17) + "])": "17 elements; at most 16",
}


@pytest.mark.parametrize("text", list(HOSTILE))
def test_hostile_analytic_text_is_rejected_at_load_with_one_line(tmp_path, text):
    msg = _load_error(_with_analytic(tmp_path, text))
    assert "check 'x=0': analytic: " in msg and HOSTILE[text] in msg, msg


def test_expression_language_computes_what_it_states(tmp_path):
    # Negative control of the rejections: the same file with a legal expression of every allowed
    # construct loads, and evaluates to the value Python arithmetic gives (float64, so to 1e-15).
    text = "2 * irradiance_point(I, h, 1.0) - 1 / 4 + (-h) ** 2 + norm([3, 4]) + pi * sqrt(radians(180.0) / pi)"
    case = validation.load_cases(_with_analytic(tmp_path, text))[0]
    I, h = case.params["I"], case.params["h"]
    want = 2 * an.irradiance_point(I, h, 1.0) - 1 / 4 + (-h) ** 2 + 5.0 + math.pi
    assert case.analytic_values()[0] == pytest.approx(want, rel=1e-15)


@pytest.mark.parametrize("text, why", [("2 ** (h * 40)", "is out of range (|exponent| <= 64)"), ("1 / 0", "ZeroDivisionError"),
                                        ("1e308 * h * 10", "not finite"), ("irradiance_point(I)", "TypeError"),
                                        ("(-h) ** 0.5", "complex where a number is needed"),
                                        ("with_args(irradiance_point, h)", "function where a number is needed"),
                                        ("irradiance_point([I, I], h)", "gives an array of shape (2,), not one number"),
                                        ("solid_angle_meter_expectation(0.5, [1, 1, 1], 10 ** 9)",
                                         "argument 3 is 1000000000.0; it sets the work and must be a number in [0, 2048]")])
def test_expressions_failing_at_evaluation_give_one_line(tmp_path, text, why):
    case = validation.load_cases(_with_analytic(tmp_path, text))[0]
    with pytest.raises(validation.ValidationError) as e:
        case.analytic_values()
    assert why in str(e.value) and "\n" not in str(e.value) and "x.json: check 'x=0'" in str(e.value)


def test_every_bundled_expression_means_what_python_means():
    # Oracle: Python's own evaluation of the same (bundled, trusted) text. The language is a subset
    # of Python's expression syntax with Python's semantics, so the values must agree exactly.
    namespace = dict(an.FUNCTIONS, **expression.MATH)
    n = 0
    for case in CASES.values():
        for i, check in enumerate(case.checks):
            want = eval(str(check["analytic"]), {"__builtins__": {}}, {**namespace, **case.params})  # noqa: S307
            assert case.analytic_values()[i] == float(want), (case.name, check["name"])
            n += 1
    assert n >= 30


def test_window_mean_without_lambda_is_the_lambda_window_mean():
    # The furnace lobe cases used a lambda; with_args hands over the same curve.
    case = CASES["white_furnace_phong-lobe"]
    n, res = case.params["n"], case.params["res"]
    want = case.params["L"] * an.ortho_window_mean(lambda c: an.albedo_phong(c, 1.0, n), [24, 24, 40, 40], res, 1.1,
                                                   1.0)
    assert case.analytic_values()[0] == want


SCHEMA = [
    ({"title": None}, "missing field 'title'"),
    ({"checks": None}, "missing field 'checks'"),
    ({"tolerance": None}, "missing field 'tolerance'"),
    ({"tolerance": "0.01"}, "tolerance: must be a positive number"),
    ({"tolerance": -1}, "tolerance: must be a positive number"),
    ({"title": 3}, "title: must be a string"),
    ({"checks": {"name": "a"}}, "checks: must be a non-empty list of objects"),
    ({"checks": [[0, 0, 0]]}, "checks: must be a non-empty list of objects"),
    ({"params": [1, 2]}, "params: must be an object"),
    ({"params": {"I": "10"}}, "params: 'I': must be a name with a number"),
    ({"quick": {"spp": 1.5, "passes": 1}}, "quick: spp: must be an integer"),
    ({"quick": {"spp": 4, "passes": 8}}, "quick: passes 8 exceeds spp 4"),
    ({"quick": [1]}, "quick: must be an object"),
    ({"measure": "eval"}, "measure: must be one of irradiance, pixels, solid_angle, flux_box"),
    ({"studies": ["everything"]}, "studies: 'everything': must be one of"),
    ({"colour": "red"}, "unknown field 'colour'"),
    ({"checks": [{"name": f"c{i}", "analytic": 1, "position": [0, 0, 0], "normal": [0, 0, 1]} for i in range(65)]},
     "checks: has 65 entries; at most 64"),
]


@pytest.mark.parametrize("changes, why", SCHEMA)
def test_case_file_schema_names_the_file_and_the_field(tmp_path, changes, why):
    assert why in _load_error(_case_dir(tmp_path, **changes))


def test_case_file_schema_checks_each_check(tmp_path):
    from steradian.paths import scene

    base = json.loads(scene("validation/point_plane.json").read_text())["checks"]
    no_position = [dict(base[0])]
    no_position[0].pop("position")
    assert "checks[0] 'x=0': missing field 'position'" in _load_error(_case_dir(tmp_path, checks=no_position))
    bad_normal = [dict(base[0], normal=[0, 0])]
    assert "checks[0] 'x=0': normal: must be a list of 3 numbers" in _load_error(_case_dir(tmp_path,
                                                                                              checks=bad_normal))
    (tmp_path / "x.json").write_text("[1, 2]")
    assert "must be a JSON object, not a list" in _load_error(tmp_path)
    # Negative control: the unchanged file loads, with the bundled case's values.
    case = validation.load_cases(_case_dir(tmp_path))[0]
    assert case.analytic_values() == CASES["point_plane"].analytic_values()


def test_validate_refuses_a_hostile_case_dir_before_running_anything(tmp_path, capsys, monkeypatch):
    from steradian import commands as cli
    from steradian.compare.validation import run

    ran = []
    monkeypatch.setattr(run, "measure", lambda *a, **k: ran.append(a))  # a render would be recorded
    (tmp_path / "cases").mkdir()
    hostile = _with_analytic(tmp_path / "cases", "().__class__.__base__.__subclasses__()")
    out = tmp_path / "out"
    assert cli.main(["validate", "--quick", "--case-dir", str(hostile), "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'__subclasses__' is not allowed" in err and "x.json: check 'x=0'" in err
    assert not ran and not out.exists()
    missing = tmp_path / "nowhere"
    assert cli.main(["validate", "--quick", "--case-dir", str(missing), "-o", str(out), "--no-progress"]) == 2
    assert capsys.readouterr().err.startswith(f"steradian: error: --case-dir {missing}: ")
    assert cli.main(["validate", "--quick", "--workers", "0", "-o", str(out), "--no-progress"]) == 2
    assert capsys.readouterr().err == "steradian: error: --workers 0: allowed range 1 to 256\n"
    assert cli.main(["validate", "--quick", "--case-dir", str(tmp_path), "-o", str(out), "--no-progress"]) == 2
    assert "no case file with 'quick' settings" in capsys.readouterr().err
    # Negative control: the same folder with the bundled expression runs its case.
    monkeypatch.undo()
    _case_dir(tmp_path / "cases")
    assert cli.main(["validate", "--quick", "--case-dir", str(tmp_path / "cases"), "-o", str(out),
                     "--no-progress", "--no-studies"]) == 0
    assert out.is_dir()


def test_variant_names_are_file_name_safe(tmp_path):
    # A variant name becomes part of the case's name, which names report files.
    variants = [{"name": "../../outside", "params": {}}]
    assert "variant: name: must be 1 to 64 letters" in _load_error(_case_dir(tmp_path, variants=variants))
    bad_base = _case_dir(tmp_path, params=[1], variants=[{"name": "a", "params": {"h": 1}}])
    assert "x.json: params: must be an object" in _load_error(bad_base)
    ok = validation.load_cases(_case_dir(tmp_path, variants=[{"name": "rho0.5", "params": {}}]))  # control
    assert [c.name for c in ok] == ["x-rho0.5"]


def test_any_mistyped_field_of_a_bundled_case_gives_one_validation_line(tmp_path):
    # Every field of every bundled file (top level, first check, first variant) replaced by each
    # value of the wrong kind: loading either succeeds (the field allows it) or raises one
    # ValidationError line, never another exception (a traceback).
    from steradian.paths import scene

    wrong = [None, [], {}, "x", -1, True, [[1]], {"a": "b"}]
    tried = failed = 0
    for src in sorted(scene("validation").glob("*.json")):
        base = json.loads(src.read_text())
        base["scene"] = str(src.with_suffix(".xml"))
        targets = [(base, k) for k in base if k != "scene"]
        if base.get("checks"):
            targets += [(base["checks"][0], k) for k in base["checks"][0]]
        if base.get("variants"):
            targets += [(base["variants"][0], k) for k in base["variants"][0]]
        for obj, key in targets:
            for value in wrong:
                old = obj[key]
                obj[key] = value
                (tmp_path / "x.json").write_text(json.dumps(base))
                obj[key] = old
                tried += 1
                try:
                    validation.load_cases(tmp_path)
                except validation.ValidationError as e:
                    assert "\n" not in str(e) and str(e).startswith(str(tmp_path / "x.json")), str(e)
                    failed += 1
    assert tried > 500 and failed > tried // 2  # most wrong kinds are refused (the check is not vacuous)


def test_expected_over_a_mode_param_that_one_mode_lacks(tmp_path):
    from steradian.paths import scene

    checks = json.loads(scene("validation/point_plane.json").read_text())["checks"][:1]
    checks[0]["expected"] = "2 * res"
    case = validation.load_cases(_case_dir(tmp_path, checks=checks, full={"spp": 1, "passes": 1,
                                                                          "params": {"res": 8}}))[0]
    assert validation.expected_values(case, "full") == [16.0]  # control: the mode that has it
    with pytest.raises(validation.ValidationError, match="expected: parameter 'res' has no value here"):
        validation.expected_values(case, "quick")


# --- budgets: the tolerance derivation holds at the quick settings ------------------------------

#: What every case's tolerance_why derives its 1 % tolerance from: a relative standard error <= 0.15 %
#: (4.85 sigma <= 0.7 % < 1 %; a 2 % bias is >= 13 sigma).
DERIVATION_REL_STDERR = 0.0015


def test_every_quick_check_has_the_standard_error_its_tolerance_assumes(quick_suite):
    rel = {(r.case, r.check): r.stderr / abs(r.analytic) for r in quick_suite.results if r.analytic}
    too_noisy = {k: v for k, v in rel.items() if not v <= DERIVATION_REL_STDERR}
    assert not too_noisy
    assert max(rel.values()) > DERIVATION_REL_STDERR / 3  # the cheapest budgets are near the limit, not far below


def test_a_budget_too_small_breaks_the_derivation(mi_rgb):
    # Negative control of the check above: white_furnace_diffuse-rho0.5 at 16 passes of 1 spp
    # (256 times fewer than its quick budget) has a relative standard error near 1.3 %.
    case = CASES["white_furnace_diffuse-rho0.5"]
    m = validation.measure(case, 16, 16, seed=0)
    assert m.stderr[0] / case.analytic_values()[0] > DERIVATION_REL_STDERR


def test_area_light_probe_budgets_hold_without_the_control_variate(mi_rgb):
    """The area-light cases see no blocked shadow ray with the control variate (the closed form; their stated
    error is the unseen-occluder bound, at least q of the value and never 0); their quick budget is still what
    plain solid-angle sampling needs for the derivation (their tolerance_why), and 64 times less is not."""
    from steradian import probes, render

    for name in ("cie171_room", "disk_source", "sphere_source"):
        case = CASES[name]
        s = case.settings("quick")
        scene = render.load_scene(case.scene, {k: str(v) for k, v in case.params.items()})
        P = np.array([c["position"] for c in case.checks], float)
        N = np.array([c["normal"] for c in case.checks], float)
        cv = probes.irradiance_probes(scene, P, N, spp=s["spp"], passes=s["passes"], seed=1)
        rel = cv.stderr[:, 0] / cv.value[:, 0]  # G >= Omega_perp: the bound is at least q of the value
        assert np.all(rel >= unseen_share(s["spp"]) * (1 - 1e-6)) and np.all(rel <= 1), name
        assert any("saw no blocked shadow ray" in t for t in cv.notes), name
        sa = probes.irradiance_probes(scene, P, N, spp=s["spp"], passes=s["passes"], seed=1,
                                      light_sampling="solid_angle")
        assert np.max(sa.stderr[:, 0] / sa.value[:, 0]) <= DERIVATION_REL_STDERR, name
    case = CASES["disk_source"]
    scene = render.load_scene(case.scene, {k: str(v) for k, v in case.params.items()})
    P = np.array([c["position"] for c in case.checks], float)
    N = np.array([c["normal"] for c in case.checks], float)
    small = probes.irradiance_probes(scene, P, N, spp=case.settings("quick")["spp"] // 64, passes=16, seed=1,
                                     light_sampling="solid_angle")
    assert np.max(small.stderr[:, 0] / small.value[:, 0]) > DERIVATION_REL_STDERR


def test_results_record_each_cases_time(quick_suite, tmp_path):
    data = json.loads(validation.write_outputs(quick_suite, tmp_path)["json"].read_text())
    times = data["case_seconds"]
    assert set(times) == {r.case for r in quick_suite.results}
    assert all(t > 0 for t in times.values()) and sum(times.values()) <= data["seconds"]
    for row in data["cases"]:
        assert row["case_seconds"] == times[row["case"]] and row["case_seconds"] >= row["seconds"] * 0.999
    cpu = data["case_cpu_seconds"]  # this process's CPU time over each case: what a shared machine changes least
    assert set(cpu) == set(times) and all(c >= 0 for c in cpu.values()) and 0 < sum(cpu.values()) <= data["cpu_seconds"]
    # The table shows a case's time once, on its first row, so that the column adds up to the cases' time.
    rows = validation.summary_rows(quick_suite)
    col = validation.HEADERS.index("time (s)")
    shown = [float(r[col]) for r in rows if r[col]]
    assert len(shown) == len(times) and sum(shown) == pytest.approx(sum(times.values()), abs=0.01 * len(times))


# --- the speed-accuracy study: the data behind its chart ---------------------------------------

#: The speed-accuracy data of the report before each point was a mean over repetitions with error bars
#: (quick, lambertian_disk, seed 0): 6 renders per point, no error bars, and BSDF sampling's RMS error
#: rising from 64 to 256 spp. Kept as the negative control of the checks below.
OLD_SPEED_ACCURACY = {
    "emitter sampling": {"spp": [16, 64, 256, 1024, 4096],
                         "seconds": [0.00115, 0.00158, 0.00330, 0.00979, 0.0346],
                         "rms_rel_error": [8.37e-4, 4.44e-4, 3.05e-4, 1.28e-4, 7.47e-5]},
    "BSDF sampling": {"spp": [16, 64, 256, 1024, 4096],
                      "seconds": [0.00139, 0.00195, 0.00367, 0.0118, 0.0429],
                      "rms_rel_error": [0.0566, 0.0113, 0.0158, 0.00475, 0.00263]},
    "MIS": {"spp": [16, 64, 256, 1024, 4096],
            "seconds": [0.00178, 0.00246, 0.00512, 0.0186, 0.0559],
            "rms_rel_error": [7.93e-4, 4.31e-4, 2.34e-4, 1.57e-4, 8.14e-5]},
}


@pytest.fixture(scope="module")
def speed_study():
    import steradian

    steradian.set_variant("llvm_ad_rgb")
    return validation.speed_accuracy_study(CASES["lambertian_disk"], "quick", seed=0)


def test_speed_accuracy_points_are_means_with_error_bars_and_monotone(speed_study):
    from steradian.compare.validation.judge import speed_accuracy_problems

    assert set(speed_study) == set(CASES["lambertian_disk"].methods)
    for method, d in speed_study.items():
        assert d["repetitions"] >= 2
        n = len(d["spp"])
        assert n >= 4 and all(len(d[k]) == n for k in ("seconds", "seconds_stderr", "rms_rel_error",
                                                       "rms_rel_error_stderr"))
        assert all(0 < se < e for e, se in zip(d["rms_rel_error"], d["rms_rel_error_stderr"])), method
        assert all(se > 0 for se in d["seconds_stderr"]), method
        # 256 times the spp: the error falls by about 16 (Monte Carlo); at least 4 even at 3 standard errors.
        assert d["rms_rel_error"][0] > 4 * d["rms_rel_error"][-1], method
    assert speed_accuracy_problems(speed_study) == []


def test_the_old_single_render_data_is_refused():
    from steradian.compare.validation.judge import speed_accuracy_problems

    problems = speed_accuracy_problems(OLD_SPEED_ACCURACY)
    assert len(problems) == 3 and all("single-render points without error bars" in p for p in problems)


def test_a_rise_beyond_the_error_bars_or_a_single_repetition_is_refused(speed_study):
    from steradian.compare.validation.judge import speed_accuracy_problems

    d = json.loads(json.dumps(speed_study))  # a copy
    bsdf = d["BSDF sampling"]
    e, se = bsdf["rms_rel_error"], bsdf["rms_rel_error_stderr"]
    e[2] = e[1] + 6 * math.hypot(se[1], se[2])  # BSDF sampling's 256 spp point 6 combined sigma above 64's
    problems = speed_accuracy_problems(d)
    assert len(problems) == 1 and "BSDF sampling" in problems[0] and "64 spp" in problems[0] \
        and "not monotone within its error" in problems[0]
    d = json.loads(json.dumps(speed_study))
    d["MIS"]["repetitions"] = 1
    d["MIS"]["rms_rel_error_stderr"][0] = float("nan")
    problems = speed_accuracy_problems(d)
    assert any("MIS: 1 repetition(s)" in p for p in problems) and any("error bars" in p for p in problems)
