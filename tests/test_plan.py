"""``steradian plan``: each rule gives the expected decision on a small scene, with a negative case,
and the planned model's answer equals the full model's within the Monte Carlo error."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from steradian import planning
from steradian.commands import main

SENSOR = """<sensor type="perspective"><float name="fov" value="60"/>
  <transform name="to_world"><lookat origin="{eye}" target="0,0,0" up="0,1,0"/></transform>
  <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
  <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>"""
POINT = '<emitter type="point" id="lamp"><point name="position" x="0.5" y="1.5" z="1.5"/>{spectrum}</emitter>'
BALL = '<shape type="sphere" id="ball"><float name="radius" value="0.5"/><bsdf type="{bsdf}" id="ballbsdf">{param}</bsdf></shape>'
ROOM = """<shape type="cube" id="room"><boolean name="flip_normals" value="true"/>
  <transform name="to_world"><scale value="3"/></transform>
  <bsdf type="diffuse" id="walls"><rgb name="reflectance" value="{rho},{rho},{rho}"/></bsdf></shape>"""
GREY = '<rgb name="reflectance" value="0.5,0.5,0.5"/>'


def scene_file(tmp_path, *parts, eye="0,0,2.5", name="scene.xml"):
    path = tmp_path / name
    path.write_text('<scene version="3.0.0">' + SENSOR.format(eye=eye) + "".join(parts) + "</scene>")
    return path


def plan(path, *extra, capsys):
    assert main(["plan", str(path), "--json", *extra]) == 0
    text = capsys.readouterr().out
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    return {d["topic"]: d for d in data["decisions"]}, data


def test_grey_scene_is_mono_and_a_coloured_one_rgb(tmp_path, capsys):
    grey = scene_file(tmp_path, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY))
    assert plan(grey, capsys=capsys)[0]["variant"]["choice"] == "llvm_ad_mono"
    red = scene_file(tmp_path, POINT.format(spectrum=""),
                     BALL.format(bsdf="diffuse", param='<rgb name="reflectance" value="0.8,0.1,0.1"/>'))
    variant = plan(red, capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_rgb" and "'ball'" in variant["element"] and "ballbsdf" in variant["element"]


def test_spectral_data_is_weighed_by_the_colour_error_rgb_would_make(tmp_path, capsys):
    # Gold's normal reflectance under the default (D65) light: the RGB model takes a reflectance's colour
    # under D65, so it is right there (dE2000 << 1) and the plan says RGB with the figure; a grey ball under a
    # 3000 K blackbody likewise (a grey reflectance keeps the light's colour in three bands). A plain mirror
    # carries no spectral data (mono). The colour errors themselves: tests/test_colorimetry.py.
    gold = scene_file(tmp_path, POINT.format(spectrum=""),
                      BALL.format(bsdf="conductor", param='<string name="material" value="Au"/>'))
    variant = plan(gold, capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_rgb" and "ballbsdf" in variant["element"], variant
    assert "RGB: largest dE2000" in variant["why"] and "(eta, k)" in variant["why"]
    variant = plan(gold, "--colour-tolerance", "1e-6", capsys=capsys)[0]["variant"]  # control: a tolerance below it
    assert variant["choice"] == "llvm_ad_spectral" and "RGB would be off by dE2000" in variant["why"]
    hot = scene_file(tmp_path, POINT.format(spectrum='<spectrum name="intensity" type="blackbody">'
                                                     '<float name="temperature" value="3000"/></spectrum>'),
                     BALL.format(bsdf="diffuse", param=GREY))
    variant = plan(hot, capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_rgb" and "largest dE2000 0.00" in variant["why"] and "lamp" in variant["why"]
    mirror = scene_file(tmp_path, POINT.format(spectrum=""),
                        BALL.format(bsdf="conductor", param='<string name="material" value="none"/>'))
    assert plan(mirror, capsys=capsys)[0]["variant"]["choice"] == "llvm_ad_mono"


def test_colorchecker_is_rgb_under_d65_and_spectral_under_fl11(tmp_path, capsys):
    # One ColorChecker reflectance (orange, inside the sRGB gamut) under a directional light of the bundled
    # D65 and FL11 spectra: RGB is exact under D65 (below 0.1) and off by several units under FL11.
    from steradian.compare.spectral import cases
    from steradian.paths import scene

    orange = next(p for p in cases.patches(scene(cases.SCENE)) if p.name == "orange").reflectance
    values = ", ".join(f"{w:g}:{v:g}" for w, v in zip(orange.wavelengths, orange.values))
    for name, choice, figure in (("D65", "llvm_ad_rgb", "RGB: largest dE2000 0.0"),
                                 ("FL11", "llvm_ad_spectral", "RGB would be off by dE2000")):
        spd = scene(f"spectral/illuminants/{name}.spd")
        light = (f'<emitter type="directional" id="sun"><vector name="direction" x="0" y="0" z="-1"/>'
                 f'<spectrum name="irradiance" filename="{spd}"/></emitter>')
        path = scene_file(tmp_path, light, BALL.format(bsdf="diffuse", param=f'<spectrum name="reflectance" '
                                                                            f'value="{values}"/>'), name=f"{name}.xml")
        variant = plan(path, capsys=capsys)[0]["variant"]
        assert variant["choice"] == choice and figure in variant["why"], variant
    # The whole chart under D65: cyan lies outside the sRGB gamut, its clipped RGB is off by 2.4, so spectral;
    # with a tolerance of 3 the same figure gives RGB.
    chart = scene(cases.SCENE)
    variant = plan(chart, "-D", "illuminant=D65", capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_spectral" and "2.4 on shape 'cyan'" in variant["why"], variant
    variant = plan(chart, "-D", "illuminant=D65", "--colour-tolerance", "3", capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_rgb" and "largest dE2000 2.4" in variant["why"], variant
    variant = plan(chart, "-D", "illuminant=FL11", capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_spectral" and "10.5 on shape 'orange_yellow'" in variant["why"], variant
    # The chart's 23 in-gamut patches (cyan, outside the sRGB gamut, taken out): RGB under D65 with the figure
    # (every patch's RGB was taken under D65: only the scene's 380 nm start of D65 differs, below 0.1), and
    # still spectral under FL11 with the figure of the same patch.
    import re

    text = chart.read_text()
    text = re.sub(r'<shape type="rectangle" id="cyan">.*?</shape>', "", text, flags=re.S)
    text = text.replace('filename="illuminants/', f'filename="{chart.parent / "illuminants"}/')
    inside = tmp_path / "in_gamut.xml"
    inside.write_text(text)
    variant = plan(inside, "-D", "illuminant=D65", capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_rgb" and "cyan" not in variant["why"], variant
    assert float(variant["why"].split("largest dE2000 ")[1].split()[0]) < 0.1, variant
    variant = plan(inside, "-D", "illuminant=FL11", capsys=capsys)[0]["variant"]
    assert variant["choice"] == "llvm_ad_spectral" and "10.5 on shape 'orange_yellow'" in variant["why"], variant


def test_bad_colour_tolerance_is_refused(tmp_path, capsys):
    path = scene_file(tmp_path, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY))
    assert main(["plan", str(path), "--colour-tolerance", "0"]) == 2
    assert "--colour-tolerance 0.0: allowed range" in capsys.readouterr().err


def test_black_walls_give_direct_reflecting_walls_a_path(tmp_path, capsys):
    parts = (POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY))
    black = scene_file(tmp_path, *parts, ROOM.format(rho=0))
    decisions, data = plan(black, capsys=capsys)
    assert decisions["integrator"]["choice"] == "direct" and "ball" in decisions["integrator"]["element"]
    assert "depth" not in decisions
    grey = scene_file(tmp_path, *parts, ROOM.format(rho=0.5))
    decisions, _ = plan(grey, capsys=capsys)
    assert decisions["integrator"]["choice"] == "path" and decisions["depth"]["choice"].startswith("max_depth")


def test_a_sphere_lit_from_inside_is_not_direct(tmp_path, capsys):
    # An integrating sphere: the light and the camera inside, light reflects across the inside.
    inside = scene_file(tmp_path, '<emitter type="point"><point name="position" x="0" y="0" z="0"/></emitter>',
                        BALL.format(bsdf="diffuse", param=GREY).replace('value="0.5"/><bsdf', 'value="5"/><bsdf'),
                        eye="0,0,1")
    assert plan(inside, capsys=capsys)[0]["integrator"]["choice"] == "path"


def test_enclosure_depth_follows_the_albedo_bound(tmp_path, capsys):
    room = scene_file(tmp_path, POINT.format(spectrum=""), ROOM.format(rho=0.9), eye="0,0,2")
    decisions, data = plan(room, capsys=capsys)
    rho = data["rho_max"]
    assert rho == pytest.approx(0.9, abs=1e-6)  # diffuse: every sample weight is the reflectance
    # rho^k / (1 - rho) <= 1e-3: k = ceil(ln(1e-4) / ln(0.9)) = ceil(87.42) = 88, max_depth = 89.
    assert decisions["depth"]["choice"] == "max_depth 89"
    k = 88
    assert rho**k / (1 - rho) <= 1e-3 < rho ** (k - 1) / (1 - rho)
    looser, _ = plan(room, "--target-error", "1e-2", capsys=capsys)  # ceil(ln(1e-3) / ln(0.9)) = 66
    assert looser["depth"]["choice"] == "max_depth 67"
    irradiance, _ = plan(room, "--quantity", "irradiance", capsys=capsys)
    assert irradiance["interreflections"]["choice"] == "64" and irradiance["exact"]["choice"] == "no"


def test_depth_for_matches_the_bound_and_refuses_what_has_none():
    for rho in (0.1, 0.5, 0.9, 0.99):
        for target in (1e-1, 1e-3, 1e-6):
            k = planning.depth_for(rho, target)
            assert rho**k / (1 - rho) <= target * (1 + 1e-9)
            assert k == 1 or rho ** (k - 1) / (1 - rho) > target  # the smallest such k
    for rho in (0.0, 1.0, math.nan):
        with pytest.raises(planning.PlanError):
            planning.depth_for(rho, 1e-3)


def test_exact_under_delta_lights_without_reflectors_only(tmp_path, capsys):
    black = scene_file(tmp_path, POINT.format(spectrum=""), ROOM.format(rho=0))
    decisions, _ = plan(black, "--quantity", "irradiance", capsys=capsys)
    assert decisions["exact"]["choice"] == "yes" and decisions["interreflections"]["choice"] == "0"
    lit = scene_file(tmp_path, POINT.format(spectrum=""), ROOM.format(rho=0.5))
    assert plan(lit, "--quantity", "irradiance", capsys=capsys)[0]["exact"]["choice"] == "no"


def test_point_light_through_glass_warns_and_names_ptracer(tmp_path, capsys):
    glass = BALL.format(bsdf="dielectric", param="")
    _, data = plan(scene_file(tmp_path, POINT.format(spectrum=""), glass, ROOM.format(rho=0.5)), capsys=capsys)
    assert len(data["warnings"]) == 1 and "ptracer" in data["warnings"][0]
    _, data = plan(scene_file(tmp_path, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                              ROOM.format(rho=0.5)), capsys=capsys)
    assert data["warnings"] == []


def test_bad_target_error_is_one_line_exit_2(tmp_path, capsys):
    path = scene_file(tmp_path, POINT.format(spectrum=""))
    for bad in ("0", "1", "nan", "-1e-3"):
        assert main(["plan", str(path), f"--target-error={bad}"]) == 2
        err = capsys.readouterr().err
        assert "--target-error" in err and "0 < E < 1" in err and len(err.strip().splitlines()) == 1


def _pass_means(scene, integrator, passes: int, spp: int, seed0: int) -> np.ndarray:
    import mitsuba as mi

    return np.array([float(np.mean(np.array(mi.render(scene, integrator=integrator, seed=seed0 + i, spp=spp))))
                     for i in range(passes)])


@pytest.mark.parametrize("walls, agree", [(0, True), (0.5, False)])
def test_planned_direct_equals_deep_path(tmp_path, capsys, mi_rgb, walls, agree):
    """Direct lighting (the plan for black walls) against path max_depth 64: the image means of K
    independent passes each agree within 4 standard errors of their difference (the standard error
    from the spread over passes, sqrt(s_a^2 / K + s_b^2 / K); 4 sigma: 6e-5 two-sided under a normal
    approximation). Negative control: with grey walls the plan says path, and direct misses the
    interreflected light by far more than that."""
    path = scene_file(tmp_path, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                      ROOM.format(rho=walls))
    decisions, _ = plan(path, capsys=capsys)
    assert (decisions["integrator"]["choice"] == "direct") == agree
    mi = mi_rgb
    scene = mi.load_file(str(path))
    k = 8
    direct = _pass_means(scene, mi.load_dict({"type": "direct"}), k, 16, 0)
    deep = _pass_means(scene, mi.load_dict({"type": "path", "max_depth": 64}), k, 16, 1000)
    se = math.sqrt(direct.var(ddof=1) / k + deep.var(ddof=1) / k)
    assert se > 0
    assert (abs(direct.mean() - deep.mean()) <= 4 * se) == agree


def _variant_pass_means(path, variant: str, passes: int, spp: int) -> np.ndarray:
    import steradian

    mi = steradian.set_variant(variant)
    scene = mi.load_file(str(path))
    means = [np.array(mi.render(scene, seed=i, spp=spp), np.float64).reshape(-1, 1 if "mono" in variant else 3)
             .mean(axis=0) for i in range(passes)]
    return np.array(means)


@pytest.mark.parametrize("reflectance, agree", [("0.5,0.5,0.5", True), ("0.8,0.1,0.1", False)])
def test_planned_mono_equals_spectral(tmp_path, capsys, reflectance, agree):
    """Mono (the plan for a grey scene) against the spectral variant, path max_depth 64 in both:
    the image mean of 8 passes agrees with each spectral channel's within 4 standard errors of
    the difference (from the spread over passes, as above). Negative control: with a red sphere
    the plan says RGB, and mono's one channel misses the spectral render's red channel."""
    ball = BALL.format(bsdf="diffuse", param=f'<rgb name="reflectance" value="{reflectance}"/>')
    path = scene_file(tmp_path, '<integrator type="path"><integer name="max_depth" value="64"/></integrator>',
                      POINT.format(spectrum=""), ball, ROOM.format(rho=0.5))
    decisions, _ = plan(path, capsys=capsys)
    assert (decisions["variant"]["choice"] == "llvm_ad_mono") == agree
    k = 8
    try:
        mono = _variant_pass_means(path, "llvm_ad_mono", k, 16)[:, 0]
        spectral = _variant_pass_means(path, "llvm_ad_spectral", k, 16)
    finally:
        import steradian

        steradian.set_variant("llvm_ad_rgb")
    se = np.sqrt(mono.var(ddof=1) / k + spectral.var(axis=0, ddof=1) / k)
    assert np.all(se > 0)
    assert bool(np.all(np.abs(spectral.mean(axis=0) - mono.mean()) <= 4 * se)) == agree


@pytest.mark.parametrize("pixels, coloured", [([[0.2, 0.6, 0.1], [0.3, 0.3, 0.3]], True),
                                              ([[0.2, 0.2, 0.2], [0.7, 0.7, 0.7]], False)])
def test_a_bitmap_texture_is_coloured_only_with_unequal_channels(tmp_path, capsys, mi_rgb, pixels, coloured):
    image = np.array([pixels, pixels[::-1]], np.float32)  # 2 x 2 pixels, 3 channels
    mi_rgb.Bitmap(image).write(str(tmp_path / "tex.exr"))
    texture = ('<texture type="bitmap" name="reflectance"><string name="filename" value="tex.exr"/>'
               '<boolean name="raw" value="true"/></texture>')
    path = scene_file(tmp_path, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=texture))
    variant = plan(path, capsys=capsys)[0]["variant"]
    assert (variant["choice"] == "llvm_ad_rgb") == coloured
    assert ("texture" in variant["why"]) == coloured
