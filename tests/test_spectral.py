"""The spectral composition study: its scene, its renders against the exact colorimetry, its controls.

Tolerances: the spectral check is the study's own (each XYZ component of each patch against Mitsuba's
film model, z from the passes' standard error with the float32 floor, Sidak-corrected Student-t bound
at family-wise 1 %); CIEDE2000 "well below 1" is asked at 256 spp x 8 passes, where its jackknife
standard error is at most about 0.3 (FL11, the narrow-band lamp). The RGB check allows the conversion
table differences (:data:`steradian.compare.spectral.judge.RGB_TOLERANCE`).
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from steradian import colorimetry as cm
from steradian import commands as cli
from steradian.compare.spectral import cases, judge, run
from steradian.paths import scene

ROOT = Path(__file__).resolve().parents[1]
PATH = scene(cases.SCENE)
BUDGET = cases.Budget(spp=256, passes=8, ladder=(4,), repeats=1)
LIGHTS = ("D65", "FL11")


@pytest.fixture(scope="module")
def patches():
    return cases.patches(PATH)


@pytest.fixture(scope="module")
def raw(patches):
    return run.run_study(PATH, BUDGET, 3, LIGHTS, patches)


@pytest.fixture(scope="module")
def judged(patches, raw):
    return judge.judge_study(patches, {n: cases.light(PATH, n) for n in LIGHTS}, raw)


def test_generator_writes_the_committed_files():
    spec = importlib.util.spec_from_file_location("make_colorchecker", ROOT / "scenes/spectral/make_colorchecker.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    for path, text in gen.files().items():
        assert path.read_text(encoding="utf-8") == text, f"{path} differs from a fresh run of its generator"


def test_scene_holds_the_ohta_data_and_each_read_box_sees_one_patch(patches, raw):
    data = dict(cm.colorchecker())
    for p in patches:
        assert np.allclose(p.reflectance.values, data[p.name].values, rtol=1e-5, atol=1e-7)
    # In RGB every sample of a patch is the same colour: the box reads one patch only, so its passes agree
    # to float32 rounding, and neighbouring boxes differ (the boxes are not all on the board).
    rgb = np.asarray(raw["D65"]["rgb"]["passes"])
    assert np.abs(rgb - rgb[0]).max() <= 1e-6 * np.abs(rgb).max()
    assert len({tuple(np.round(c, 4)) for c in rgb[0]}) == len(patches)


def test_spectral_renders_agree_with_the_exact_colorimetry(judged):
    for name, light in judged["illuminants"].items():
        assert light["spectral_agrees"], (name, light["spectral_z_max"], light["z_bound"])
        de = np.array([p["delta_e_spectral"] for p in light["patches"]])
        assert de.max() < 1.0, (name, de.max())
        # The share of Mitsuba's 5 nm colour-matching table in that error is small and is what the check allows.
        assert max(p["delta_e_cmf_table"] for p in light["patches"]) < 0.1


def test_rgb_renders_reproduce_the_colorimetric_estimate(judged):
    for name, light in judged["illuminants"].items():
        assert light["rgb_reproduces_estimate"], (name, light["rgb_estimate_gap_max"])
        se = max(p["delta_e_rgb_stderr"] for p in light["patches"])
        assert 0 < se < 1e-3  # float32 floor only: the RGB render has no colour noise, and no stderr of 0
    assert judged["illuminants"]["FL11"]["delta_e_rgb_max"] > 5  # the error the study is about
    d65 = {p["name"]: p["delta_e_rgb"] for p in judged["illuminants"]["D65"]["patches"]}
    assert max(v for k, v in d65.items() if k != "cyan") < 0.15 and d65["cyan"] > 2  # cyan: out of gamut


def test_a_wrong_illuminant_or_a_perturbed_reflectance_is_detected(patches, raw):
    # Negative controls on the same renders: the FL11 render judged as if lit by FL2, and one patch's
    # reflectance 2 % higher above 600 nm, must both fail the spectral check.
    m = 3 * len(patches) * len(LIGHTS)
    wrong = judge.judge_light(patches, cases.light(PATH, "FL2"), raw["FL11"], m)
    assert not wrong["spectral_agrees"]
    i = [p.name for p in patches].index("red")
    refl = patches[i].reflectance
    bumped = cm.Spectrum(refl.wavelengths, refl.values * np.where(refl.wavelengths > 600, 1.02, 1.0))
    changed = list(patches)
    changed[i] = dataclasses.replace(patches[i], reflectance=bumped)
    off = judge.judge_light(changed, cases.light(PATH, "D65"), raw["D65"], m)
    assert not off["spectral_agrees"]
    assert np.abs(off["patches"][i]["z_spectral"]).max() > off["z_bound"]
    assert max(np.abs(p["z_spectral"]).max() for j, p in enumerate(off["patches"]) if j != i) <= off["z_bound"]


def test_judge_and_report_import_no_mitsuba_and_no_run_module():
    for part in ("judge", "report", "cases"):
        tree = ast.parse((ROOT / "compare/spectral" / f"{part}.py").read_text(encoding="utf-8"))
        names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {f"{n.module or ''}" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        names |= {f"{n.module}.{a.name}" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module
                  for a in n.names}
        assert not any(x.split(".")[0] in ("mitsuba", "drjit") or x.endswith("run") for x in names), (part, names)


def test_bad_illuminant_is_one_line_and_writes_nothing(tmp_path, capsys):
    assert cli.main(["spectral", "--illuminants", "FL99", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--illuminants" in err[0] and "FL11" in err[0]
    assert not (tmp_path / "out").exists()


def test_measure_photometric_states_the_lights_colour_rendering(tmp_path, capsys):
    # A point light of the bundled FL11 spectrum: Ra within 1 of CIE 15's 83; the same light given as an RGB
    # value (no spectral data of its own) gets no such note (control).
    spd = scene("spectral/illuminants/FL11.spd")
    for value, expect in ((f'<spectrum name="intensity" filename="{spd}"/>', True),
                          ('<rgb name="intensity" value="1, 0.9, 0.8"/>', False)):
        path = tmp_path / "lamp.xml"
        path.write_text(f'<scene version="3.0.0"><emitter type="point" id="lamp">{value}</emitter></scene>')
        assert cli.main(["measure", "flux", str(path), "--photometric", "--variant", "llvm_ad_spectral",
                         "--spp", "2", "--passes", "2", "--resolution", "9x18", "--no-progress"]) == 0
        notes = [line for line in capsys.readouterr().out.splitlines() if "colour rendering" in line]
        assert bool(notes) == expect, notes
        if expect:
            ra = float(notes[0].split("Ra ")[1].split()[0])
            assert abs(ra - 83) <= 1 and "Rf 80" in notes[0]
