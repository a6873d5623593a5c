"""``validate --variant auto``, ``--depth`` and ``--target-error``: each case runs in the model asked for,
what was chosen and why is recorded per case, and each option has a negative control.

Tolerances are the cases' own (their JSON files) and the Sidak / Student-t bounds of
steradian.compare.stats; the target-error runs are judged by the same verdict, with the standard
error of the fresh run's passes (steradian.targeting)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from steradian.commands import main
from steradian.compare import validation
from steradian.compare.validation.measure import ModelAsk

CASES = {c.name: c for c in validation.load_cases()}
FURNACE = "white_furnace_diffuse-rho0.5"  # a small Monte Carlo case (64 x 64 px, one Lambertian sphere)
GREY = "point_plane"  # exact: a point light above a black plane


def validate(tmp_path, *extra, out="out"):
    """Run ``steradian validate --quick`` with ``extra``; return (exit code, results.json)."""
    rc = main(["validate", "--quick", "--no-studies", "--no-progress", "-o", str(tmp_path / out), *extra])
    path = tmp_path / out / "results.json"
    return rc, (json.loads(path.read_text()) if path.is_file() else None)


def by_case(results: dict) -> dict:
    return {c["case"]: c for c in results["cases"]}


def topics(check: dict) -> dict:
    return {d["topic"]: d for d in check["model"]["decisions"]}


# --- the options are checked before anything runs --------------------------------------------

@pytest.mark.parametrize("extra, message", [
    (["--target-error", "2"], "--target-error 2: allowed range 1e-05 <= E < 1"),
    (["--target-error", "1e-7"], "--target-error 1e-07: allowed range"),
    (["--target-error", "0.01", "--max-spp", "4"], "--max-spp 4: allowed range 32"),
    (["--target-error", "0.01", "--max-seconds", "0"], "--max-seconds 0: allowed range"),
    (["--max-spp", "64"], "--max-spp: applies to --target-error, which was not given"),
    (["--strict"], "--strict: applies to --target-error"),
    (["--depth", "0"], "--depth 0: allowed -1 (unbounded), an integer >= 1"),
    (["--variant", "no_such_variant"], "unknown variant 'no_such_variant'"),
])
def test_bad_model_options_are_one_line_errors(tmp_path, capsys, extra, message):
    rc, results = validate(tmp_path, "--cases", GREY, *extra)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and results is None and not (tmp_path / "out").exists()
    assert "\n" not in err and message in err, err


def test_depth_that_is_not_a_number_is_refused_by_the_parser(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        validate(tmp_path, "--cases", GREY, "--depth", "deep")
    assert e.value.code == 2
    assert "--depth: 'deep' is neither an integer nor 'auto'" in capsys.readouterr().err.strip().splitlines()[-1]


# --- --variant auto ---------------------------------------------------------------------------

_COLOURED_PLANE = """<scene version="3.0.0">
    <default name="I" value="10"/>
    <default name="h" value="2"/>
    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.1, 0.1"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="0" z="$h"/>
        <rgb name="intensity" value="$I"/>
    </emitter>
</scene>
"""


def test_auto_runs_a_grey_case_in_mono_and_a_coloured_one_in_rgb(tmp_path, capsys):
    """The bundled point_plane is grey: mono, its exact values unchanged (float32 floor). The same
    case over a red plane (the probes see direct light only, so the analytic values hold) keeps RGB:
    the negative case of the rule. Both recorded in results.json with the reason; the variant
    active before the suite is active after it."""
    import steradian
    from steradian.compare.study_render import current_variant

    steradian.set_variant("llvm_ad_rgb")
    cases = tmp_path / "cases"
    cases.mkdir()
    data = json.loads(CASES[GREY].expectation.read_text())
    data["title"] = "Point source over a red plane"
    (cases / "red_plane.json").write_text(json.dumps(data))
    (cases / "red_plane.xml").write_text(_COLOURED_PLANE)
    before = current_variant()
    rc, grey = validate(tmp_path, "--cases", GREY, "--variant", "auto", out="grey")
    assert rc == 0 and grey["variant"] == "auto" and grey["model_asked"]["variant"] == "auto"
    assert current_variant() == before
    checks = [c for c in grey["cases"] if c["case"] == GREY]
    assert checks and all(c["variant"] == "llvm_ad_mono" and c["verdict"] == "pass" for c in checks)
    variant = topics(checks[0])["variant"]
    assert variant["source"] == "auto" and "grey" in variant["why"]
    said = capsys.readouterr().out
    assert "model: variant llvm_ad_mono (auto: every reflectance" in said
    rc, red = validate(tmp_path, "--case-dir", str(cases), "--variant", "auto", out="red")
    assert rc == 0
    checks = red["cases"]
    assert checks and all(c["variant"] == "llvm_ad_rgb" and c["verdict"] == "pass" for c in checks)
    variant = topics(checks[0])["variant"]
    assert variant["source"] == "auto" and "unequal channels" in variant["why"] and "0.8" in variant["why"]
    report = (tmp_path / "red" / "report.md").read_text()
    assert "## Model: variant, depth and target per case" in report and "| red_plane | llvm_ad_rgb |" in report


def test_the_default_is_auto_and_says_so(tmp_path, capsys):
    """No --variant: the plan's variant per case (mono for the grey case), recorded with its source."""
    rc, results = validate(tmp_path, "--cases", GREY)
    check = results["cases"][0]
    assert rc == 0 and check["variant"] == "llvm_ad_mono" and topics(check)["variant"]["source"] == "auto"
    assert check["target"] is None and "depth" not in topics(check)
    assert "model: variant llvm_ad_mono (auto:" in capsys.readouterr().out


def test_a_spectral_variant_says_what_its_channels_are(tmp_path):
    import steradian

    try:
        rc, results = validate(tmp_path, "--cases", GREY, "--variant", "llvm_ad_spectral")
    finally:
        steradian.set_variant("llvm_ad_rgb")  # validate leaves the variant it ran in active
    check = results["cases"][0]
    assert rc == 0 and check["variant"] == "llvm_ad_spectral" and topics(check)["variant"]["source"] == "--variant"
    assert "per-nm" in check["model"]["channels"] and check["film_factor"] != 1.0


# --- --depth ----------------------------------------------------------------------------------

def test_depth_below_the_plan_warns_with_the_light_it_leaves_out(tmp_path, capsys):
    """enclosure_cube-rho0.5 (L = Le / (1 - rho), all orders of reflection): --depth auto takes the
    plan's depth (its bound 0.5^11 / 0.5 ~ 1e-3 of the once-reflected light, far inside the 1 %
    tolerance) and passes; --depth 3 keeps 2 reflections, loses 1/8 of L and fails: the warning
    states the plan's bound rho^2 / (1 - rho) = 0.5, once on the console and in results.json."""
    case = "enclosure_cube-rho0.5"
    rc, auto = validate(tmp_path, "--cases", case, "--depth", "auto", out="auto")
    assert rc == 0
    depth = topics(auto["cases"][0])["depth"]
    assert depth["choice"] == "max_depth 12" and depth["source"] == "auto" and "rho_max = 0.5" in depth["why"]
    assert auto["cases"][0]["model"]["warnings"] == []
    capsys.readouterr()
    rc, shallow = validate(tmp_path, "--cases", case, "--depth", "3", out="shallow")
    assert rc == 1
    check = shallow["cases"][0]
    assert topics(check)["depth"]["choice"] == "max_depth 3" and check["verdict"] == "FAIL"
    assert check["value"] == pytest.approx(1.75, rel=0.01)  # Le (1 + rho + rho^2), Le = 1
    (warning,) = check["model"]["warnings"]
    assert "--depth 3 keeps 2 reflection(s); the plan asks for max_depth 12" in warning and "up to 0.5 " in warning
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "warning:" in ln]
    assert len(lines) == 1 and warning in lines[0]


def test_depth_leaves_probe_cases_alone(tmp_path):
    rc, results = validate(tmp_path, "--cases", GREY, "--depth", "3")
    assert rc == 0 and "depth" not in topics(results["cases"][0])


# --- --target-error -----------------------------------------------------------------------------

def _targeted(error: float, render_params: dict | None = None, max_spp: int = 2**20):
    case = CASES[FURNACE]
    res, m = validation.run_case(case, "quick", render_params=render_params,
                                 model=ModelAsk(target_error=error, max_spp=max_spp))
    validation.judge(res, {case.name: case.tolerance}, m=1)
    return res[0], m


def test_target_error_is_reached_and_a_larger_one_takes_fewer_samples():
    """The fresh run's relative standard error is at most E (by design it exceeds E with probability
    0.033 per run, targeting.SAFETY; the seed is fixed), with at least 32 passes (Student t, 31
    degrees of freedom), and the verdict passes; E 4x larger needs about 16x fewer spp."""
    fine, m_fine = _targeted(5e-4)
    coarse, m_coarse = _targeted(2e-3)
    for r, m in ((fine, m_fine), (coarse, m_coarse)):
        assert m.target["target_met"] and m.target["achieved_error"] <= m.target["target_error"]
        assert r.passes >= 32 and r.dof == r.passes - 1 and r.verdict.passed, r.verdict.reason
        assert r.stderr / r.value == pytest.approx(m.target["achieved_error"], rel=1e-6)  # one check: its rel. error
        assert m.target["pilot"]["reused"] is False and r.spp == m.target["final_spp"]
    assert coarse.spp < fine.spp / 4


def test_target_error_negative_controls():
    """A render 2 % too bright fails at the same target (the relative error 0.02 > tolerance 0.01);
    a cap below what the target needs is reported as not met."""
    wrong, _ = _targeted(2e-3, render_params={"L": CASES[FURNACE].params["L"] * 1.02})
    assert not wrong.verdict.passed and "tolerance" in wrong.verdict.reason
    capped, m = _targeted(1e-4, max_spp=64)
    assert not m.target["target_met"] and m.target["capped_by"] == "--max-spp 64" and capped.spp == 64
    assert "TARGET NOT MET" in m.target_message


def test_target_error_on_the_command_line(tmp_path, capsys):
    """Exact cases keep one sample; a missed target exits 0 but says so, and 1 with --strict."""
    rc, results = validate(tmp_path, "--cases", f"{GREY},{FURNACE}", "--target-error", "1e-4", "--max-spp", "64")
    assert rc == 0 and results["target_missed"] == [FURNACE]
    cases = by_case(results)
    assert cases[GREY]["target"]["exact"] and cases[GREY]["spp"] == 1
    assert cases[FURNACE]["target"]["capped_by"] == "--max-spp 64" and cases[FURNACE]["spp"] == 64
    said = capsys.readouterr().out
    assert f"target not met  {FURNACE}: --target-error 0.0001" in said and "capped by --max-spp 64" in said
    rc, _ = validate(tmp_path, "--cases", FURNACE, "--target-error", "1e-4", "--max-spp", "64", "--strict",
                     out="strict")
    assert rc == 1
    rc, _ = validate(tmp_path, "--cases", FURNACE, "--target-error", "2e-3", "--strict", out="met")
    assert rc == 0


def test_documented(tmp_path):
    text = (Path(__file__).parent.parent / "docs" / "validation.md").read_text()
    for option in ("--variant auto", "--depth", "--target-error", "--max-spp", "--max-seconds", "--strict"):
        assert option in text, option
