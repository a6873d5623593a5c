"""``steradian fit`` (BRDF space): synthetic references recovered by their own model, the classic
lobes rejected where they cannot reproduce a reference, the Gauss-Newton uncertainties' coverage
over repeated noisy trials (with a negative control), bad input, and the page in a browser."""

from __future__ import annotations

import json
import math

import pytest

from steradian.commands import main

SCENE = """<scene version="3.0.0">
  <shape type="sphere" id="ball"><bsdf type="phong" id="mat"><float name="exponent" value="40"/>
    <float name="diffuse_reflectance" value="0.3"/><float name="specular_reflectance" value="0.6"/></bsdf></shape>
  <shape type="rectangle" id="floor"><bsdf type="roughconductor" id="metal">
    <string name="distribution" value="ggx"/><float name="alpha" value="0.2"/></bsdf></shape>
  <shape type="disk" id="odd"><bsdf type="diffuse" id="broken"><float name="reflectance" value="nan"/></bsdf></shape>
  <emitter type="point" id="lamp"><point name="position" x="0" y="0" z="3"/></emitter>
</scene>"""


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("fit") / "scene.xml"
    path.write_text(SCENE)
    return path


def fit(scene, capsys, *args):
    assert main(["fit", str(scene), "--json", *args]) == 0
    return json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))


def test_a_phong_reference_is_recovered_by_phong_and_named_simplest(scene, tmp_path):
    phong_fit = tmp_path / "fit.json"
    assert main(["fit", str(scene), "--bsdf", "mat", "--model", "phong,blinn", "-o", str(phong_fit)]) == 0
    result = json.loads(phong_fit.read_text())
    fits = {f["model"]: f for f in result["fits"]}
    p = fits["phong"]["params"]
    assert abs(p["exponent"] / 40 - 1) < 0.02
    assert abs(p["diffuse_reflectance"] - 0.3) < 0.01 and abs(p["specular_reflectance"] - 0.6) < 0.01
    assert fits["phong"]["suffices"] and result["simplest"] == "phong"
    # the same check fails on a wrong answer: blinn's lobe is not phong's, its residual is far over 1 %
    assert not fits["blinn"]["suffices"] and fits["blinn"]["residual"] > 0.1
    assert abs(fits["blinn"]["params"]["exponent"] / 40 - 1) > 0.02
    assert fits["phong"]["xml"].startswith('<bsdf type="phong">')
    assert phong_fit.with_suffix(".html").is_file()


def test_ggx_roughconductor_needs_cooktorrance(scene, capsys):
    # the distributions searched; masking and Fresnel held (the full search: docs/fitting.md) to keep it short
    result = fit(scene, capsys, "--bsdf", "metal", "--tolerance", "0.01", "--fix", "masking=smith",
                 "--fix", "fresnel=schlick")
    fits = {f["model"]: f for f in result["fits"]}
    ct = fits["cooktorrance"]
    assert ct["params"]["distribution"] == "ggx" and abs(ct["params"]["alpha"] / 0.2 - 1) < 0.02
    assert ct["suffices"] and ct["residual"] < 1e-3
    assert not fits["phong"]["suffices"] and not fits["blinn"]["suffices"]
    assert fits["phong"]["residual"] > 0.01 and fits["blinn"]["residual"] > 0.01
    assert result["simplest"] == "cooktorrance"
    # the search tried the other distributions, and a Beckmann lobe does not pass for GGX
    tried = {t["form"]: t["residual"] for t in ct["tried"]}
    assert tried["cooktorrance distribution=beckmann masking=smith fresnel=schlick"] > 0.01


def test_uncertainties_cover_the_true_values_at_the_stated_rate():
    """16 noisy trials (the noise is independent and normal on each weighted residual, sigma 2 %):
    95 % intervals must hold the true value at a rate a binomial(16, 0.95) allows (p >= 1e-3); the
    same intervals shrunk 3x (coverage about 50 %) must fail."""
    import steradian
    from steradian.compare.fit import cases, judge, run

    steradian.set_variant(run.FIT_VARIANT)
    c = cases.COVERAGE
    trials = run.coverage_trials(c["sigma"], 16, seed=3)
    truth = cases.SYNTHETIC[c["reference"]][2]
    for name, value in truth.items():
        values = [t["params"][name] for t in trials]
        errs = [t["stderr"][name] for t in trials]
        ok = judge.coverage(values, errs, value, c["z"], c["level"], c["p_fail"])
        assert ok["pass"], (name, ok)
        shrunk = judge.coverage(values, [e / c["shrink"] for e in errs], value, c["z"], c["level"], c["p_fail"])
        assert not shrunk["pass"], (name, shrunk)


@pytest.mark.parametrize("args, message", [
    (["--bsdf", "nothere"], "no BSDF with this id"),
    (["--bsdf", "lamp"], "is a emitter, not a BSDF"),
    (["--bsdf", "ball"], "is a shape, not a BSDF"),
    (["--bsdf", "mat", "--model", "ward"], "--model ward"),
    (["--bsdf", "mat", "--model", "phong", "--fix", "alpha=0.1"], "has a parameter 'alpha'"),
    (["--bsdf", "mat", "--model", "cooktorrance", "--fix", "distribution=ward"], "--fix distribution=ward"),
    (["--bsdf", "mat", "--model", "phong", "--fix", "exponent=nan"], "not a finite number"),
    (["--bsdf", "broken", "--model", "phong"], "NaN"),
    (["--bsdf", "mat", "--model", "phong", "--fix", "specular_reflectance=1.5"], "allowed range [0, 1]"),
    (["--bsdf", "mat", "--model", "phong", "--fix", "specular_reflectance=0.6", "--fix", "diffuse_reflectance=0.6"],
     "exceed 1"),
    (["--bsdf", "mat", "--tolerance", "2"], "--tolerance 2.0: allowed range 0 < T < 1"),
])
def test_bad_input_is_one_line_and_exit_2(scene, capsys, tmp_path, args, message):
    out = tmp_path / "fit.json"
    assert main(["fit", str(scene), *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


def test_quadrature_integrates_a_lambertian_lobe():
    """The quadrature's weights: a Lambertian lobe (albedo 1) integrates to 2 pi over wi and wo within
    2e-4, and to 1 at each incidence within 5e-3 (measured 4e-3 at normal incidence: the horizon cuts
    the theta_h panels); the solid angle (2 pi)^2 within 5e-3. A 1 % wrong weight fails."""
    import numpy as np

    from steradian import brdf_fit

    q = brdf_fit.brdf_quadrature()
    total = float(np.sum(q.weight * q.wo[:, 2] / math.pi))  # = int dwi (albedo 1) = 2 pi
    assert abs(total / (2 * math.pi) - 1) < 2e-4
    assert abs(total * 1.01 / (2 * math.pi) - 1) > 2e-4  # negative control
    assert abs(float(np.sum(q.weight)) / (2 * math.pi) ** 2 - 1) < 5e-3  # int dwi dwo = (2 pi)^2
    for inc in (0, 60, 85):
        one = brdf_fit.brdf_quadrature(incidence_deg=inc)
        assert abs(float(np.sum(one.weight * one.wo[:, 2] / math.pi)) / (2 * math.pi) - 1) < 5e-3


def test_fit_page_fits_a_1280_px_window(scene, tmp_path):
    import test_reports_browser as browser

    if browser.BROWSER is None:  # fail, not skip: `make setup` installs the browser
        pytest.fail("no headless Chromium (chromium-headless-shell or chromium); `make setup` installs it")
    out = tmp_path / "fit.json"
    assert main(["fit", str(scene), "--bsdf", "mat", "--model", "phong", "-o", str(out)]) == 0
    page = out.with_suffix(".html")
    record = browser.layout_check(page)
    assert record["wide"] == [] and record["page"] <= record["viewport"] and record["broken"] == [], record
    text = page.read_text()
    assert "the fitted XML" in text and text.count("<img") == 2


PLAN_SCENE = """<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="60"/>
  <transform name="to_world"><lookat origin="0,0,3" target="0,0,0" up="0,1,0"/></transform>
  <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>
  <shape type="sphere" id="ball"><bsdf type="phong" id="mat"><float name="exponent" value="40"/>
    <float name="diffuse_reflectance" value="0.3"/><float name="specular_reflectance" value="0.6"/></bsdf></shape>
  <shape type="rectangle" id="floor"><bsdf type="roughplastic" id="shiny"><float name="alpha" value="0.2"/></bsdf></shape>
  <emitter type="point" id="lamp"><point name="position" x="0" y="0" z="3"/></emitter>
</scene>"""


def test_plan_materials_names_the_simplest_model_or_none(tmp_path, capsys, monkeypatch):
    """One decision per BSDF: phong for the phong ball (its parameters), none of the candidates for a
    rough plastic (its Fresnel-weighted lobe is no Phong lobe). The candidates are cut to phong and
    blinn to keep the test short (cooktorrance's search: test_ggx_roughconductor_needs_cooktorrance)."""
    from steradian import planning

    monkeypatch.setattr(planning, "MATERIAL_MODELS", ("phong", "blinn"))
    path = tmp_path / "scene.xml"
    path.write_text(PLAN_SCENE)
    assert main(["plan", str(path), "--materials", "--json", "--target-error", "0.01"]) == 0
    data = json.loads(capsys.readouterr().out)
    materials = {d["element"]: d for d in data["decisions"] if d["topic"] == "material"}
    ball = next(d for e, d in materials.items() if "'mat'" in e)
    floor = next(d for e, d in materials.items() if "'shiny'" in e)
    assert ball["choice"].startswith("phong (exponent=40,") and "specular_reflectance=0.6" in ball["choice"]
    assert floor["choice"].startswith("none of the classic models (residual ")
    assert float(floor["choice"].split("residual ")[1].rstrip(")")) > 0.01
    assert main(["plan", str(path), "--json"]) == 0  # without the flag: no material decision
    assert "material" not in {d["topic"] for d in json.loads(capsys.readouterr().out)["decisions"]}


IMAGE_SCENE = """<scene version="3.0.0">
  <default name="n" value="40"/>
  <integrator type="path"><integer name="max_depth" value="8"/></integrator>
  <sensor type="perspective"><float name="fov" value="30"/>
    <transform name="to_world"><lookat origin="0,0,4" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere" id="ball"><bsdf type="phong" id="mat"><float name="exponent" value="$n"/>
    <float name="diffuse_reflectance" value="0.3"/><float name="specular_reflectance" value="0.6"/></bsdf></shape>
  <emitter type="point" id="lamp"><point name="position" x="2" y="2" z="4"/><float name="intensity" value="10"/></emitter>
</scene>"""


def test_image_space_fit_recovers_the_exponent_from_a_wrong_start(tmp_path, capsys):
    """The reference: the scene with exponent 40 rendered by steradian (256 spp in 4 passes, its
    stderr layer); the fit starts from the scene as written with exponent 20. The fitted exponent
    must lie within 3 of its standard errors of 40 (a 0.3 % chance to fail for a right normal
    estimate), the interval must be informative (stderr under 5 % of the value), and the start must
    lie outside it (the check fails on the unfitted answer). A reference of another size is refused."""
    scene = tmp_path / "scene.xml"
    scene.write_text(IMAGE_SCENE)
    ref = tmp_path / "ref.exr"
    assert main(["render", str(scene), "--variant", "llvm_ad_rgb", "--spp", "256", "--passes", "4", "--seed", "5",
                 "-o", str(ref), "--no-progress", "--no-preview"]) == 0
    capsys.readouterr()
    result = fit(scene, capsys, "-D", "n=20", "--bsdf", "mat", "--model", "phong", "--space", "image",
                 "--reference", str(ref))
    f = result["fits"][0]
    n, se = f["params"]["exponent"], f["stderr"]["exponent"]
    assert abs(n - 40) <= 3 * se and se < 0.05 * n, (n, se)
    assert abs(20 - 40) > 3 * se
    assert abs(f["params"]["specular_reflectance"] - 0.6) <= 3 * f["stderr"]["specular_reflectance"]
    small = tmp_path / "small.exr"
    assert main(["render", str(scene), "--variant", "llvm_ad_rgb", "-D", "n=40", "--spp", "4", "-o", str(small),
                 "--no-progress", "--no-preview"]) == 0
    capsys.readouterr()
    scene.write_text(IMAGE_SCENE.replace('value="24"/><integer name="height" value="24"',
                                         'value="20"/><integer name="height" value="24"'))
    assert main(["fit", str(scene), "--bsdf", "mat", "--model", "phong", "--space", "image", "--reference",
                 str(small)]) == 2
    err = capsys.readouterr().err.strip()
    assert "24x24 pixels, the scene's film is 20x24" in err and len(err.splitlines()) == 1


def test_plan_measure_tail_reports_the_measured_depth_beside_the_bound(tmp_path, capsys):
    """A grey ball in a room of reflectance 0.5: the bound plans a deep path; the pilot measures a
    shorter depth whose image-mean change, plus 3 standard errors over its passes, is within the
    target, and direct light alone (max_depth 2) is measured to leave more than the target (the
    check fails on a too-short depth)."""
    room = """<shape type="cube" id="room"><boolean name="flip_normals" value="true"/>
      <transform name="to_world"><scale value="3"/></transform>
      <bsdf type="diffuse" id="walls"><rgb name="reflectance" value="0.5,0.5,0.5"/></bsdf></shape>"""
    ball = """<shape type="sphere" id="ball"><float name="radius" value="0.5"/>
      <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.5,0.5,0.5"/></bsdf></shape>"""
    path = tmp_path / "room.xml"
    start, end = PLAN_SCENE.index('<shape type="sphere"'), PLAN_SCENE.index('<emitter')
    path.write_text(PLAN_SCENE[:start] + ball + room + PLAN_SCENE[end:])
    assert main(["plan", str(path), "--measure-tail", "--json", "--target-error", "0.01"]) == 0
    data = json.loads(capsys.readouterr().out)
    d = {x["topic"]: x for x in data["decisions"]}
    planned = int(d["depth"]["choice"].split()[-1])
    tail = d["depth tail"]["choice"]
    assert tail.startswith(f"bound: {planned}; measured: ")
    measured = int(tail.split("measured: ")[1].split()[0])
    left = float(tail.split("leaves ")[1])
    assert 2 < measured < planned and left <= 0.01
    direct = float(d["depth tail"]["why"].split("per depth: 2: ")[1].split(",")[0])
    assert direct > 0.01


def test_image_space_without_reference_fits_each_model_in_place(tmp_path, capsys):
    """No --reference: the target is the scene rendered with its own BSDF (phong, exponent 40; 8 passes,
    their spread the target's noise). phong (starting from the scene's BSDF as written, diffuse_reflectance
    held by --fix) recovers 40 within 3 of its standard errors and suffices; blinn replaces the BSDF in place,
    starting from its BRDF-space fit, and does not suffice (its lobe is not phong's: the check fails on a
    wrong model). The page shows the target and one residual map per model."""
    scene = tmp_path / "scene.xml"
    scene.write_text(IMAGE_SCENE)
    out = tmp_path / "fit.json"
    assert main(["fit", str(scene), "--bsdf", "mat", "--model", "phong,blinn", "--space", "image",
                 "--fix", "diffuse_reflectance=0.3", "-o", str(out)]) == 0
    capsys.readouterr()
    result = json.loads(out.read_text())
    assert result["reference"]["image"] is None and "rendered with its BSDF 'mat'" in result["reference"]["target"]
    fits = {f["model"]: f for f in result["fits"]}
    p = fits["phong"]
    assert p["start"] == "the scene's BSDF as written" and p["held"] == {"diffuse_reflectance": 0.3}
    assert "diffuse_reflectance" not in p["params"] and 'name="diffuse_reflectance" value="0.3"' in p["xml"]
    assert abs(p["params"]["exponent"] - 40) <= 3 * p["stderr"]["exponent"] and p["suffices"]
    b = fits["blinn"]
    assert b["start"].startswith("its BRDF-space fit") and b["xml"].startswith('<bsdf type="blinn">')
    assert not b["suffices"] and result["simplest"] == "phong"
    assert all(f["render_cost"] > 0 for f in result["fits"])
    page = out.with_suffix(".html").read_text()
    assert page.count("<img") == 2 + 2 and "phong: residual map" in page and "blinn: residual map" in page
    import test_reports_browser as browser

    if browser.BROWSER is None:  # fail, not skip: `make setup` installs the browser
        pytest.fail("no headless Chromium (chromium-headless-shell or chromium); `make setup` installs it")
    record = browser.layout_check(out.with_suffix(".html"))
    assert record["wide"] == [] and record["page"] <= record["viewport"] and record["broken"] == [], record


def test_simplest_orders_by_parameter_count_then_measured_cost_then_as_listed():
    """The ordering rule of "simplest" on injected costs (ns per lane; no timing here): fewer parameters
    win whatever the cost; among equal counts the cheaper wins when the costs differ by more than the
    resolution, else the first listed; a model that does not suffice is never chosen."""
    from steradian.brdf_fit import COST_RESOLUTION, simplest

    order = ["phong", "blinn", "cooktorrance"]
    fits = [("phong", 3, True, 10.0), ("blinn", 3, True, 4.0), ("cooktorrance", 4, True, 1.0)]
    assert simplest(fits, order) == "blinn"  # equal count, blinn measured 2.5x cheaper
    near = 10.0 / (1 + COST_RESOLUTION / 2)
    assert simplest([("phong", 3, True, 10.0), ("blinn", 3, True, near)], order) == "phong"  # within resolution
    assert simplest([("phong", 3, True, 10.0), ("blinn", 3, True, near)], order, resolution=0.0) == "blinn"
    assert simplest([("phong", 3, False, 1.0), ("cooktorrance", 4, True, 50.0)], order) == "cooktorrance"
    assert simplest([("phong", 3, True, 10.0), ("blinn", 3, True, None)], order) == "phong"  # unmeasured ranks last
    assert simplest([("phong", 3, True), ("blinn", 3, True)], order) == "phong"  # no costs: as listed
    assert simplest([("phong", 3, False, 1.0)], order) is None


SPOT_SCENE = """<scene version="3.0.0">
  <emitter type="warnspot" id="spot"><rgb name="intensity" value="2"/><float name="exponent" value="3.3"/>
    <float name="cutoff_angle" value="47.1"/>
    <transform name="to_world"><lookat origin="1.5, -0.3, 2.2" target="1, 0, 0" up="0, 0, 1"/></transform></emitter>
  <emitter type="photometric" id="lamp"><string name="filename" value="{ies}"/>
    <transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/></transform></emitter>
  <shape type="sphere" id="ball"/>
</scene>"""


def test_warn_spot_fit_recovers_a_synthetic_spot_within_its_stated_uncertainty(tmp_path, capsys):
    """A Warn spot (I0 2 W/sr, s 3.3, cutoff 47.1 degrees, off the grid's 0.25-degree boundaries, tilted and
    off the origin) fitted in intensity space: I0 and s within 3 Gauss-Newton standard errors plus the
    float32 bound, the cutoff within half a gamma step; the same checks fail for values 1 % (0.4 degrees)
    off (negative control). The desk lamp's IES file (a cos^1.5 downlight leaning towards C0) gives an
    exponent near 1.5 and a residual that the lean (no axially symmetric model removes it) dominates."""
    from steradian.paths import scene as bundled

    path = tmp_path / "spots.xml"
    path.write_text(SPOT_SCENE.format(ies=bundled("luminaires/desk_lamp.ies")))
    truth = {"intensity": 2.0, "exponent": 3.3, "cutoff_angle": 47.1}
    f = fit(path, capsys, "--emitter", "spot")["fits"][0]
    for k in ("intensity", "exponent"):
        allowed = 3 * f["stderr"][k] + f["float32_bound"][k]
        assert abs(f["params"][k] - truth[k]) <= allowed, (k, f)
        assert abs(f["params"][k] - 1.01 * truth[k]) > allowed  # a 1 % wrong value is outside
    assert abs(f["params"]["cutoff_angle"] - 47.1) <= f["stderr"]["cutoff_angle"] == 0.125
    assert abs(f["params"]["cutoff_angle"] - 47.5) > f["stderr"]["cutoff_angle"]
    assert f["residual"] < 1e-5 and f["xml"].startswith('<emitter type="warnspot">')
    lamp = fit(path, capsys, "--emitter", "lamp")["fits"][0]
    assert abs(lamp["params"]["exponent"] - 1.5) < 0.05 and lamp["params"]["cutoff_angle"] == 90
    assert 0.1 < lamp["symmetric_floor"] <= lamp["residual"] < 0.25, lamp
    held = fit(path, capsys, "--emitter", "lamp", "--fix", "cutoff_angle=60")["fits"][0]
    assert held["params"]["cutoff_angle"] == 60 and held["residual"] > lamp["residual"]
    flat = fit(path, capsys, "--emitter", "lamp", "--fix", "exponent=0")["fits"][0]  # a uniform cone
    assert flat["params"]["exponent"] == 0 and flat["stderr"]["exponent"] is None and flat["residual"] > lamp["residual"]
    for args, message in ((["--emitter", "ball"], "no emitter with this id"),
                          (["--emitter", "lamp", "--fix", "alpha=1"], "no parameter 'alpha'"),
                          (["--emitter", "lamp", "--fix", "cutoff_angle=120"], "allowed range (0, 90]"),
                          (["--emitter", "lamp", "--fix", "exponent=nan"], "allowed range [0, 100000]"),
                          (["--emitter", "lamp", "--space", "image"], "no --space image")):
        assert main(["fit", str(path), *args]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err


def test_intensity_reference_precision_is_within_the_stated_float32_bound():
    """The bound spot_fit.float32_precision states against the reference's measured precision: a Warn spot's
    intensity read through sample_direction against its float64 formula, at s = 1, 10 and 100."""
    import numpy as np

    import steradian
    from steradian import spot_fit

    steradian.set_variant("llvm_ad_rgb")
    import mitsuba as mi

    grid = spot_fit.intensity_grid(180, 12)
    to_world = mi.ScalarTransform4f().look_at([1.5, -0.3, 2.2], [1, 0, 0], [0, 0, 1])
    for s in (1.0, 10.0, 100.0):
        e = mi.load_dict({"type": "warnspot", "exponent": s, "cutoff_angle": 80.0, "to_world": to_world})
        got = spot_fit.emitter_intensity(e, grid)
        exact = np.where(grid.gamma <= np.radians(80), np.cos(grid.gamma) ** s, 0.0)
        lit = exact > 1e-6
        dev = np.abs(got[lit] / exact[lit, None] - 1).max()
        assert dev <= spot_fit.float32_precision(s), (s, dev)
        assert dev > spot_fit.float32_precision(s) / 100  # the bound is not vacuous: within 100x of the deviation


SPECTRAL_SCENE = """<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
  </film></sensor>
  <emitter type="point" id="lamp"><point name="position" x="0" y="0" z="3"/>
    <spectrum name="intensity" type="blackbody"><float name="temperature" value="3000"/></spectrum></emitter>
  <shape type="sphere" id="ball"><bsdf type="phong" id="mat"><float name="exponent" value="40"/>
    <spectrum name="diffuse_reflectance" value="400:0.1, 500:0.2, 600:0.3, 700:0.35"/>
    <float name="specular_reflectance" value="0.6"/></bsdf></shape>
  <shape type="disk" id="plate"><bsdf type="phong" id="plain"><float name="exponent" value="10"/></bsdf></shape>
</scene>"""


def test_spectral_references_are_fitted_per_channel_and_say_so(tmp_path, capsys, monkeypatch):
    """A BSDF with a spectral reflectance is fitted per channel to its RGB conversion and the result says
    so (fit's notes, plan --materials' decision of a scene planned spectral), never a silent "not fitted"; a
    BSDF of the same scene without spectral data gets no such note (control)."""
    from steradian import planning

    path = tmp_path / "spectral.xml"
    path.write_text(SPECTRAL_SCENE)
    result = fit(path, capsys, "--bsdf", "mat", "--model", "phong")
    assert any("fitted per channel to its RGB conversion" in n for n in result["reference"]["notes"]), result
    ph = result["fits"][0]
    assert ph["suffices"] and len(ph["params"]["diffuse_reflectance"]) == 3  # one value per channel
    assert abs(ph["params"]["exponent"] / 40 - 1) < 0.02
    assert not fit(path, capsys, "--bsdf", "plain", "--model", "phong")["reference"]["notes"]
    monkeypatch.setattr(planning, "MATERIAL_MODELS", ("phong",))
    assert main(["plan", str(path), "--materials", "--json", "--colour-tolerance", "0.01"]) == 0
    data = json.loads(capsys.readouterr().out)
    d = {x["topic"]: x for x in data["decisions"]}
    assert d["variant"]["choice"] == "llvm_ad_spectral"
    mats = {x["element"]: x for x in data["decisions"] if x["topic"] == "material"}
    mat = next(x for e, x in mats.items() if "'mat'" in e)
    plain = next(x for e, x in mats.items() if "'plain'" in e)
    assert mat["choice"].startswith("phong (exponent=40") and "fitted per channel to its RGB conversion" in mat["why"]
    assert plain["choice"].startswith("phong (exponent=10") and "per channel" not in plain["why"]
    # the same scene planned RGB (RGB is off by dE2000 3.4 on 'mat' under the 3000 K light: tolerance 5)
    assert main(["plan", str(path), "--materials", "--json", "--colour-tolerance", "5"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {x["topic"]: x for x in data["decisions"]}["variant"]["choice"] == "llvm_ad_rgb"
    mats = {x["element"]: x for x in data["decisions"] if x["topic"] == "material"}
    assert "fitted per channel" in next(x for e, x in mats.items() if "'mat'" in e)["why"]
    assert "per channel" not in next(x for e, x in mats.items() if "'plain'" in e)["why"]
