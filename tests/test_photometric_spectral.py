"""The ``photometric`` emitter in spectral variants (plugins/photometric.py): the spectral radiant
intensity I_e(lambda) = I_v s(lambda) / (K_m integral s V dlambda) (CIE S 010, CIE 015) reads back
the file's candela and lumens through steradian's photometric measurements, the outputs state the
spectrum and the conversion, light-tracing weights agree with eval and flux(), RGB variants are
unchanged, and the planner does not ask for a spectral variant for a grey luminaire."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import steradian
from steradian import commands as cli, exr
from steradian.photometry import K_M, v_lambda, wavelength_grid
from test_photometric import asymmetric_file

F32 = float(np.finfo(np.float32).eps)  # 2^-23

SCENE = """<scene version="3.0.0">
  <emitter type="photometric" id="lamp">
    <string name="filename" value="{file}"/>
    {spectrum}
    <transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
  </emitter>
</scene>
"""
BLACKBODY = '<spectrum name="spectrum" type="blackbody"><float name="temperature" value="2700"/></spectrum>'


def scene_file(tmp_path, spectrum=BLACKBODY, name="lamp.xml"):
    path = tmp_path / name
    path.write_text(SCENE.format(file=asymmetric_file(tmp_path), spectrum=spectrum))
    return path


def measure_intensity(scene, variant, out):
    assert cli.main(["measure", "intensity", str(scene), "--variant", variant, "--photometric", "--grid",
                     "c-gamma", "--resolution", "7x12", "-o", str(out), "--no-progress", "--no-diagram"]) == 0
    return exr.read(out)


@pytest.mark.parametrize("spectrum", [BLACKBODY, ""], ids=["blackbody", "default-d65"])
def test_spectral_intensity_reads_the_files_candela_and_states_the_conversion(tmp_path, spectrum):
    scene = scene_file(tmp_path, spectrum)
    rgb = measure_intensity(scene, "llvm_ad_rgb", tmp_path / "rgb.exr")  # the file's candela (test_photometric)
    spec = measure_intensity(scene, "llvm_ad_spectral", tmp_path / "spec.exr")
    cd_rgb, cd_spec = rgb["luminous_intensity"].data[..., 0], spec["luminous_intensity"].data[..., 0]
    assert spec.header["exact"] is True and cd_rgb.max() > 500
    # Both exact (a delta light, one sample): they differ by float32 rounding only, a few ulps of
    # the per-wavelength value (E r^2, the spectrum, its normalisation), the 1 nm sum being in float64.
    tol = 16 * F32 * np.abs(cd_rgb) + 1e-6 * cd_rgb.max()
    assert np.all(np.abs(cd_spec - cd_rgb) <= tol), np.max(np.abs(cd_spec - cd_rgb) / np.maximum(cd_rgb, 1))
    note = spec.header["luminaire_units"][0]
    assert "I_e(lambda) = I_v s(lambda) / (K_m integral s(lambda) V(lambda) dlambda)" in note
    assert ("BlackBodySpectrum" in note and "2700" in note) if spectrum else "D65" in note
    assert rgb.header["luminaire_units"][0].startswith("photometric: candela -> W sr^-1 through K_m")

    # Negative control: dividing by K_m integral s dlambda (V(lambda) left out) reads the wrong candela.
    mi = steradian.set_variant("llvm_ad_spectral")
    lamp = mi.load_file(str(scene)).emitters()[0]
    factor = lamp.spectral_factor(wavelength_grid())  # s K_m / (K_m integral s V), nm^-1
    assert float(np.sum(factor * v_lambda())) == pytest.approx(1.0, rel=1e-6)
    wrong = cd_spec / float(np.sum(factor))  # I_v s / (K_m integral s) read through V: x (int sV / int s)
    assert np.all(np.abs(wrong - cd_rgb)[cd_rgb > 100] > 100 * tol[cd_rgb > 100])


def test_spectral_flux_reads_the_files_lumens(tmp_path, capsys):
    scene = scene_file(tmp_path)
    mi = steradian.set_variant("llvm_ad_rgb")
    lumens = K_M * float(mi.load_file(str(scene)).emitters()[0].flux()[0])  # the interpolated table's lm
    capsys.readouterr()
    assert cli.main(["measure", "flux", str(scene), "--variant", "llvm_ad_spectral", "--photometric", "--json",
                     "--resolution", "18x36", "--spp", "32", "--passes", "8", "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    value, se = out["flux"]["value"][0], out["flux"]["stderr"][0]
    assert out["flux"]["units"] == "lm" and out["plugin_flux"]["value"][0] == pytest.approx(lumens, rel=1e-6)
    # Stratified Monte Carlo over the sphere: within 5 standard errors (8 passes; a t deviate with
    # 7 dof beyond 5 has probability 2e-3), plus the float32 floor of a sum over 648 pixels.
    bound = 5 * se + 1e-4 * lumens
    assert abs(value - lumens) <= bound, (value, lumens, se)
    assert not any(n.startswith("warning: ") for n in out.get("notes", []))
    assert "BlackBodySpectrum" in out["luminaire_units"][0]
    # Negative control: K_m alone (no V(lambda) integral in the normalisation) is far outside the bound.
    mi = steradian.set_variant("llvm_ad_spectral")
    factor = mi.load_file(str(scene)).emitters()[0].spectral_factor(wavelength_grid())
    assert abs(value / float(np.sum(factor)) - lumens) > 100 * bound


def test_light_tracing_weights_agree_with_eval_and_flux(tmp_path):
    mi = steradian.set_variant("llvm_ad_spectral")
    lamp = mi.load_file(str(scene_file(tmp_path))).emitters()[0]
    phi_w = float(np.sum(lamp.flux(wavelength_grid()) * v_lambda()))  # integral V Phi_e(lambda), W
    n = 1 << 18
    rng = np.random.default_rng(3)
    ray, w = lamp.sample_ray(0.0, mi.Float(rng.random(n)), mi.Point2f(rng.random(n), rng.random(n)),
                             mi.Point2f(rng.random(n), rng.random(n)))
    wl, w = np.array(ray.wavelengths, np.float64), np.array(w, np.float64)  # (4, n)
    luminous = (w * v_lambda(wl)).mean(axis=0)  # per ray: mean over its 4 wavelengths
    mean, se = luminous.mean(), luminous.std(ddof=1) / math.sqrt(n)
    # E[w V(lambda)] = Phi x integral s V / integral s V x ... = the table's flux in W: 5 standard errors.
    assert abs(mean - phi_w) <= 5 * se, (mean, phi_w, se)
    # Negative control: the weights without V(lambda) (as if watts were lumen-watts) are far off.
    assert abs(w.mean() - phi_w) > 100 * se
    # eval: I_e(lambda) / r^2 = intensity_local x spectral_factor / r^2 at the receiver's wavelengths.
    it = dr_interaction(mi, [0.3, -0.2, 0.0], [450.0, 520.0, 600.0, 700.0])
    ds, value = lamp.sample_direction(it, mi.Point2f(0.5, 0.5))
    rotation = np.array(lamp.m_to_world.matrix, np.float64).reshape(4, 4)[:3, :3]
    local = rotation.T @ (np.array([0.3, -0.2, -2.0]) / np.linalg.norm([0.3, -0.2, -2.0]))  # light -> receiver
    expected = (lamp.intensity_local(local[None, :])[0] * lamp.spectral_factor([450.0, 520.0, 600.0, 700.0])
                / float(np.array(ds.dist)[0]) ** 2)
    np.testing.assert_allclose(np.array(value, np.float64).ravel(), expected, rtol=64 * F32)


def dr_interaction(mi, p, wavelengths):
    import drjit as dr

    it = dr.zeros(mi.Interaction3f)
    it.p = mi.Point3f(*p)
    it.wavelengths = mi.UnpolarizedSpectrum(*[float(x) for x in wavelengths])
    return it


def test_rgb_variants_are_unchanged(tmp_path):
    """Without a spectrum, and with one (not used), RGB values are I_v / 683 per channel."""
    from steradian.plugins.photometric import CONVERSION_NOTE, SPECTRUM_UNUSED_NOTE, cell_flux, radiant_table
    from steradian.luminaires.files import read_photometry

    mi = steradian.set_variant("llvm_ad_rgb")
    c, mu, table = radiant_table(read_photometry(str(asymmetric_file(tmp_path))), 1.0)
    phi = float(cell_flux(c, mu, table).sum())
    plain = mi.load_file(str(scene_file(tmp_path, "", "plain.xml"))).emitters()[0]
    tinted = mi.load_file(str(scene_file(tmp_path, BLACKBODY, "bb.xml"))).emitters()[0]
    for lamp in (plain, tinted):
        np.testing.assert_allclose(lamp.flux(), [phi] * 3, rtol=1e-12)
        assert lamp.intensity_local([[0.0, 0.0, 1.0]])[0] == pytest.approx(table[0, -1], rel=F32)
    assert plain.conversion_note == CONVERSION_NOTE
    assert tinted.conversion_note == CONVERSION_NOTE + SPECTRUM_UNUSED_NOTE


def test_planner_keeps_a_grey_luminaire_out_of_spectral_variants(tmp_path, capsys):
    for spectrum, variant in (("", "llvm_ad_mono"), (BLACKBODY, "llvm_ad_spectral")):
        scene = scene_file(tmp_path, spectrum, f"plan{bool(spectrum)}.xml")
        capsys.readouterr()
        assert cli.main(["plan", str(scene), "--quantity", "irradiance", "--json"]) == 0
        decisions = {d["topic"]: d for d in json.loads(capsys.readouterr().out)["decisions"]}
        assert decisions["variant"]["choice"] == variant, decisions["variant"]


def test_bad_spectrum_is_one_line_naming_the_parameter(tmp_path):
    mi = steradian.set_variant("llvm_ad_spectral")
    dark = '<spectrum name="spectrum" value="300:1, 350:1"/>'  # no light in 360..830 nm
    with pytest.raises(RuntimeError, match=r"photometric: spectrum has no luminous content"):
        mi.load_file(str(scene_file(tmp_path, dark, "dark.xml")))


def test_scalar_spectral_agrees_with_llvm_spectral():
    """The same luminaire in scalar_spectral: 683 cd read back, the same flux() spectrum (float32)."""
    from steradian.farfield import intensity_map

    values = {}
    for variant in ("scalar_spectral", "llvm_ad_spectral"):
        mi = steradian.set_variant(variant)
        scene = mi.load_dict({"type": "scene", "lamp": {"type": "photometric",
                                                        "spectrum": {"type": "blackbody", "temperature": 2700}}})
        cd = np.asarray(intensity_map(scene, resolution=(2, 4), photometric=True).value, np.float64)
        np.testing.assert_allclose(cd, K_M, rtol=16 * F32)  # isotropic 683 cd, exact to float32
        values[variant] = scene.emitters()[0].flux([450.0, 555.0, 650.0])
    np.testing.assert_allclose(values["scalar_spectral"], values["llvm_ad_spectral"], rtol=16 * F32)
