"""``render``/``measure`` with ``--variant auto`` and ``--depth``: the plan's model is used and
recorded, an explicit choice wins, and a choice below the plan gets one warning with its size.
The planned model's answer equals the full model's (spectral, deep path) within the Monte Carlo
error; each rule has a negative case."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from steradian import exr
from steradian.commands import main
from test_plan import BALL, GREY, POINT, ROOM, scene_file

RED = '<rgb name="reflectance" value="0.8,0.1,0.1"/>'
PATH = '<integrator type="path"/>'  # max_depth unbounded: --depth auto plans it


def render(path, tmp_path, *extra, name="out.exr"):
    """Render with the given options; return the EXR and the warnings given (their texts)."""
    out = tmp_path / name
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["render", str(path), "-o", str(out), "--no-progress", "--no-preview", *extra]) == 0
    # The model's warnings come from the render command (other libraries' warnings, e.g. Dr.Jit's, are not counted).
    ours = [w for w in caught if "/steradian/commands/" in w.filename.replace("\\", "/")]
    return exr.read(out), [str(w.message) for w in ours if "caustic" not in str(w.message)]


def decisions(f) -> dict:
    return {d["topic"]: d for d in f.header["model"]["decisions"]}


def image_mean(f) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel image mean and its standard error: pixels are independent estimates, so the
    standard error of their mean is sqrt(sum of their squared standard errors) / pixels."""
    data, se = f["radiance"].data.astype(np.float64), f["radiance_stderr"].data.astype(np.float64)
    n = data.shape[0] * data.shape[1]
    return data.reshape(n, -1).mean(axis=0), np.sqrt((se.reshape(n, -1) ** 2).sum(axis=0)) / n


def test_grey_scene_auto_is_mono_equals_spectral_deep_path(tmp_path):
    """Auto on a grey enclosure: mono and the planned depth, written as equal R, G, B, the choice
    in the header. Its image mean agrees with the full model's (spectral, max_depth -1) within 4
    standard errors of the difference (4 sigma: 6e-5 two-sided, normal approximation)."""
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                      ROOM.format(rho=0.5))
    planned, said = render(path, tmp_path, "--spp", "64", "--passes", "8", name="auto.exr")
    d = decisions(planned)
    assert d["variant"]["choice"] == "llvm_ad_mono" and d["variant"]["source"] == "auto"
    assert d["depth"]["choice"].startswith("max_depth ") and d["depth"]["source"] == "auto" and said == []
    assert planned["radiance"].data.shape[-1] == 3 and "copies" in planned.header["channels_meaning"]["radiance"]
    assert np.array_equal(planned["radiance"].data[..., 0], planned["radiance"].data[..., 2])
    full, said = render(path, tmp_path, "--spp", "64", "--passes", "8", "--variant", "llvm_ad_spectral",
                        "--depth", "-1", name="full.exr")
    assert decisions(full)["variant"]["source"] == "--variant" and said == []
    (m_a, s_a), (m_f, s_f) = image_mean(planned), image_mean(full)
    assert np.all(s_a > 0) and np.all(np.abs(m_a - m_f) <= 4 * np.sqrt(s_a**2 + s_f**2))


def test_depth_below_the_plan_warns_once_with_its_size_and_differs(tmp_path):
    """Negative control of the depth rule: --depth 2 (direct light only) in a grey room with walls
    of albedo 0.9 misses the interreflected light by far more than 4 standard errors, and says so
    once, with the bound rho^k / (1 - rho) = 0.9 / (1 - 0.9) = 9 at k = 1 reflection."""
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                      ROOM.format(rho=0.9))
    shallow, said = render(path, tmp_path, "--spp", "16", "--passes", "4", "--depth", "2", name="d2.exr")
    assert len(said) == 1 and "--depth 2" in said[0] and "up to 9 " in said[0] and "rho_max = 0.9" in said[0]
    assert decisions(shallow)["depth"]["source"] == "--depth" and shallow.header["model"]["warnings"] == said
    deep, said = render(path, tmp_path, "--spp", "16", "--passes", "4", name="deep.exr")
    assert said == []
    (m_s, s_s), (m_d, s_d) = image_mean(shallow), image_mean(deep)
    assert np.all(m_d - m_s > 4 * np.sqrt(s_s**2 + s_d**2))


def test_a_scene_max_depth_is_kept_an_unbounded_one_planned(tmp_path):
    parts = (POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY), ROOM.format(rho=0.5))
    fixed = scene_file(tmp_path, '<integrator type="path"><integer name="max_depth" value="3"/></integrator>',
                       *parts, name="fixed.xml")
    f, said = render(fixed, tmp_path, "--spp", "2", name="fixed.exr")
    assert decisions(f)["depth"]["choice"] == "max_depth 3" and len(said) == 1 and "max_depth 3" in said[0]
    free = scene_file(tmp_path, '<integrator type="path"/>', *parts, name="free.xml")
    f, said = render(free, tmp_path, "--spp", "2", name="free.exr")
    # walls 0.5: rho^k / (1 - rho) <= 1e-3 at k = ceil(ln(5e-4) / ln(0.5)) = 11, max_depth 12
    assert decisions(f)["depth"]["choice"] == "max_depth 12" and said == []


def test_black_room_plans_direct_light_as_max_depth_2(tmp_path):
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                      ROOM.format(rho=0))
    f, said = render(path, tmp_path, "--spp", "2")
    assert decisions(f)["depth"]["choice"] == "max_depth 2" and said == []


def test_explicit_variant_wins_and_mono_for_a_colour_warns_once(tmp_path):
    red = scene_file(tmp_path, PATH, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=RED), ROOM.format(rho=0))
    f, said = render(red, tmp_path, "--spp", "2", name="auto.exr")
    assert decisions(f)["variant"]["choice"] == "llvm_ad_rgb" and said == []  # negative case: colour -> RGB
    f, said = render(red, tmp_path, "--spp", "2", "--variant", "llvm_ad_mono", name="mono.exr")
    assert f.header["variant"] == "llvm_ad_mono" and f["radiance"].data.shape[-1] == 1  # as asked: one channel
    assert len(said) == 1 and "colour is lost" in said[0] and "88%" in said[0]  # (0.8 - 0.1) / 0.8
    grey = scene_file(tmp_path, PATH, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                      ROOM.format(rho=0), name="grey.xml")
    f, said = render(grey, tmp_path, "--spp", "2", "--variant", "llvm_ad_rgb", name="rgb.exr")
    assert f.header["variant"] == "llvm_ad_rgb" and said == []  # more than needed: no warning


def test_spectral_data_follows_the_colour_rule_of_plan(tmp_path):
    """render --variant auto weighs spectral data as plan --colour-tolerance does: gold under the default (D65)
    light is rendered RGB (its RGB is taken under D65: dE2000 far below 1) with the figure in the header, and
    an explicit RGB then gets no warning; with --colour-tolerance 1e-6 (below the figure: the control) auto
    renders spectral, and an explicit RGB warns that it loses the spectral data the plan asks for."""
    gold = scene_file(tmp_path, PATH, POINT.format(spectrum=""),
                      BALL.format(bsdf="conductor", param='<string name="material" value="Au"/>'), ROOM.format(rho=0))
    f, said = render(gold, tmp_path, "--spp", "2", name="auto.exr")
    variant = decisions(f)["variant"]
    assert f.header["variant"] == "llvm_ad_rgb" and "RGB: largest dE2000" in variant["why"] and said == [], variant
    f, said = render(gold, tmp_path, "--spp", "2", "--variant", "llvm_ad_rgb")
    assert f.header["variant"] == "llvm_ad_rgb" and said == []
    f, said = render(gold, tmp_path, "--spp", "2", "--colour-tolerance", "1e-6", name="strict.exr")
    assert f.header["variant"] == "llvm_ad_spectral" and said == []
    assert "RGB would be off by dE2000" in decisions(f)["variant"]["why"]
    f, said = render(gold, tmp_path, "--spp", "2", "--variant", "llvm_ad_rgb", "--colour-tolerance", "1e-6",
                     name="rgb.exr")
    assert len(said) == 1 and "spectral data" in said[0] and "llvm_ad_spectral" in said[0]
    assert main(["render", str(gold), "--colour-tolerance", "0", "-o", str(tmp_path / "x.exr")]) == 2


def test_colour_science_is_imported_only_for_spectral_data(tmp_path):
    """The colour check (and colour-science's import, about 2 s) is on the path of spectral data only: a fresh
    process renders a grey scene without importing it, then a spectral one (the control) imports it."""
    import subprocess
    import sys

    grey = scene_file(tmp_path, PATH, POINT.format(spectrum=""), BALL.format(bsdf="diffuse", param=GREY),
                      ROOM.format(rho=0), name="grey.xml")
    hot = scene_file(tmp_path, PATH, POINT.format(spectrum='<spectrum name="intensity" type="blackbody">'
                                                           '<float name="temperature" value="3000"/></spectrum>'),
                     BALL.format(bsdf="diffuse", param=RED), ROOM.format(rho=0), name="hot.xml")
    code = ("import sys; from steradian.commands import main\n"
            "for p in sys.argv[1:]:\n"
            "    assert main(['render', p, '--spp', '2', '-o', p + '.exr', '--no-progress', '--no-preview']) == 0\n"
            "    print('IMPORTED', 'colour' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code, str(grey), str(hot)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    said = [line.split()[1] for line in out.stdout.splitlines() if line.startswith("IMPORTED ")]
    assert said == ["False", "True"], out.stdout


def test_measure_depth_auto_and_below_plan(tmp_path, capsys):
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), ROOM.format(rho=0.5))
    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,-2.9,0,0,1\n")

    def measure(*extra):
        rc = main(["measure", "irradiance", str(path), "--points", str(pts), "-o", str(tmp_path / "o.csv"),
                   "--spp", "16", "--no-progress", *extra])
        from steradian import pointcsv

        return rc, pointcsv.read_comments(tmp_path / "o.csv"), capsys.readouterr().err

    rc, meta, err = measure("--depth", "auto")
    d = {x["topic"]: x for x in meta["model"]["decisions"]}
    assert rc == 0 and d["interreflections"]["choice"] == "11" and meta["interreflections"] == 11
    assert "warning" not in err
    rc, meta, err = measure("--interreflections", "1")
    assert rc == 0 and meta["interreflections"] == 1 and err.count("warning:") == 1 and "the plan asks for 11" in err
    rc, meta, err = measure()  # the default: direct light only, no plan, no warning
    assert rc == 0 and meta["interreflections"] == 0 and "warning" not in err
    assert main(["measure", "irradiance", str(path), "--points", str(pts), "--depth", "2", "--interreflections", "2",
                 "--no-progress"]) == 2
    assert "give one of them" in capsys.readouterr().err


def test_bad_depth_and_target_are_one_line_exit_2(tmp_path, capsys):
    path = scene_file(tmp_path, POINT.format(spectrum=""))
    for bad, words in ((["--target-error", "1e-6"], "1e-05 <= E < 1"), (["--target-error", "nan"], "1e-05 <= E"),
                       (["--max-spp", "3", "--target-error", "0.1"], "--max-spp 3")):
        assert main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--no-progress", *bad]) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
    with pytest.raises(SystemExit) as stop:  # argparse: usage and one error line
        main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--depth", "x"])
    assert stop.value.code == 2 and "neither an integer nor 'auto'" in capsys.readouterr().err
    assert not (tmp_path / "o.exr").exists()
