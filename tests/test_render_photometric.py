"""``steradian render --photometric`` (luminance, illuminance, luminous flux
layers) and exact ``measure`` runs that need no more than one pass."""

from __future__ import annotations

import math

import numpy as np

import steradian
from steradian import commands as cli, exr, render
from steradian.render import pass_seed, split_spp

#: ITU-R BT.709-6 (table 3, item 3.3): luminance of linear Rec.709 primaries. Typed from the
#: recommendation, not taken from the code under test.
REC709 = np.array([0.2126, 0.7152, 0.0722])
#: Wrong primaries a converter could use by mistake: ITU-R BT.2020 and NTSC 1953 (BT.601) luma.
REC2020 = np.array([0.2627, 0.6780, 0.0593])
BT601 = np.array([0.299, 0.587, 0.114])
K_M = 683.0  # lm/W (SI definition of the candela)

#: Two area lights of different colours over a grey plane: the R and B channels get their noise
#: from different lights, so the channels are not perfectly correlated and the standard error of
#: the luminance is not the luminance of the standard errors.
RGB_XML = """<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="2"/></integrator>
  <sensor type="orthographic">
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="box"/></film>
  </sensor>
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
  <shape type="rectangle"><transform name="to_world"><scale value="0.3"/><rotate x="1" angle="180"/>
    <translate x="-0.8" z="1"/></transform><emitter type="area"><rgb name="radiance" value="4,0.2,0"/></emitter></shape>
  <shape type="rectangle"><transform name="to_world"><scale value="0.3"/><rotate x="1" angle="180"/>
    <translate x="0.8" z="1"/></transform><emitter type="area"><rgb name="radiance" value="0,0.5,4"/></emitter></shape>
</scene>
"""


def _passes(mi, scene, seed, spp, passes):
    """Independent re-render of the passes render_layers makes (same seeds, same split):
    radiance with the scene's integrator, irradiance and flux with a default ``irradiance``."""
    integ = mi.load_dict({"type": "irradiance"})
    out = []
    for i, n in enumerate(split_spp(spp, passes)):
        s = pass_seed(seed, i)
        L = np.array(mi.render(scene, seed=s, spp=n), np.float64)
        EF = np.array(mi.render(scene, integrator=integ, seed=s, spp=n), np.float64)
        out.append({"radiance": L[..., :3], "irradiance": EF[..., :3], "flux": EF[..., -3:]})
    return out


def test_rgb_photometric_layers_rec709_per_pass(mi_rgb, tmp_path):
    """Every layer is 683 x Rec.709 luminance of its radiometric twin, converted pass by pass:
    the mean and the standard error equal an independent conversion of re-rendered passes, and
    neither wrong primaries nor converting the standard errors afterwards would pass."""
    mi = mi_rgb
    scene_path = tmp_path / "two_lights.xml"
    scene_path.write_text(RGB_XML)
    out = tmp_path / "p.exr"
    spp, passes, seed = 16, 4, 3
    rc = cli.main(["render", str(scene_path), "--quantity", "radiance,irradiance,flux", "--photometric",
                   "--spp", str(spp), "--passes", str(passes), "--seed", str(seed), "-o", str(out), "--no-progress"])
    assert rc == 0
    f = exr.read(out)
    names = {"radiance": "luminance", "irradiance": "illuminance", "flux": "luminous_flux"}
    assert set(f.layers) == {n + s for n in names.values() for s in ("", "_stderr")}
    assert {n: f[n].units for n in names.values()} == {"luminance": "cd m^-2", "illuminance": "lx",
                                                       "luminous_flux": "lm"}
    assert all(f[n].channels == ["Y"] for n in f.layers)
    assert f.header["quantities"] == list(names.values())
    assert "0.2126 R + 0.7152 G + 0.0722 B" in f.header["photometric"]
    assert all("Rec.709" in f.header["channels_meaning"][n] for n in names.values())

    # The numbers: render_layers (what the command calls) on one loaded scene, re-rendered here
    # from the same scene object (Mitsuba loads XML objects in parallel, so the order of the two
    # emitters, and with it which light gets which random numbers, can differ between loads).
    scene = mi.load_file(str(scene_path))
    _, layers = render.render_layers(scene, list(names), spp, passes, seed, progress=False, photometric=True)
    runs = _passes(mi, scene, seed, spp, passes)
    for q, name in names.items():
        conv = np.stack([K_M * r[q] @ REC709 for r in runs])  # (K, H, W) luminous passes
        mean, se = conv.mean(0), conv.std(0, ddof=1) / math.sqrt(passes)
        got, got_se = layers[name][..., 0], layers[name + "_stderr"][..., 0]
        # float32 images (eps 6e-8) re-rendered with the same seeds: agreement to 1e-5 of the value
        # and, for the spread of 4 passes, to 1e-5 of the mean as well.
        np.testing.assert_allclose(got, mean, rtol=1e-5, atol=1e-6 * mean.max())
        np.testing.assert_allclose(got_se, se, rtol=1e-4, atol=1e-5 * mean.max())
        assert se.min() > 1e-3 * mean.max()  # the area lights make the passes really differ
        # Wrong primaries are caught (the two lights make R and B matter) ...
        for wrong in (REC2020, BT601):
            bad = np.stack([K_M * r[q] @ wrong for r in runs]).mean(0)
            assert np.max(np.abs(bad - got) / got) > 100 * 1e-5
        # ... and so is converting the RGB standard errors afterwards (it ignores the covariance).
        rgb = np.stack([r[q] for r in runs])
        se_after = K_M * (rgb.std(0, ddof=1) / math.sqrt(passes)) @ REC709
        assert np.max(np.abs(se_after - got_se) / got_se) > 0.05

    # The preview still works: grey (one channel), luminance / 683 so it is not all white.
    import matplotlib.image

    png = matplotlib.image.imread(out.with_suffix(".png"))
    assert png.shape[:2] == (4, 4)
    assert np.array_equal(png[..., 0], png[..., 1]) and np.array_equal(png[..., 1], png[..., 2])
    assert 0.0 < png[..., 0].mean() < 1.0


H = 1.0      # point light height above the plane z = 0, m
HALF = 0.5   # the orthographic view covers [-HALF, HALF]^2
RES = 4

SPECTRAL_XML = f"""<scene version="3.0.0">
  <integrator type="irradiance"/>
  <sensor type="orthographic">
    <transform name="to_world"><scale x="{HALF}" y="{HALF}"/><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{RES}" /><integer name="height" value="{RES}"/><rfilter type="box"/></film>
  </sensor>
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
  <emitter type="point"><point name="position" x="0" y="0" z="{H}"/><spectrum name="intensity" value="1"/></emitter>
</scene>
"""


def _pixel_average_h_over_d3(n=8):
    """Mean of h / d^3 over each pixel (n x n Gauss-Legendre; smooth integrand). The light is
    above the centre, so the map is symmetric and the pixel order does not matter."""
    g, w = np.polynomial.legendre.leggauss(n)
    edges = np.linspace(-HALF, HALF, RES + 1)
    out = np.zeros((RES, RES))
    for i in range(RES):
        ys = 0.5 * (edges[i] + edges[i + 1]) + 0.5 * (edges[i + 1] - edges[i]) * g
        for j in range(RES):
            xs = 0.5 * (edges[j] + edges[j + 1]) + 0.5 * (edges[j + 1] - edges[j]) * g
            X, Y = np.meshgrid(xs, ys)
            out[i, j] = (np.outer(w, w) * H / (X * X + Y * Y + H * H) ** 1.5).sum() / 4.0
    return out


def test_spectral_flat_spectrum_illuminance(tmp_path):
    """A point light of flat spectral intensity 1 W sr^-1 nm^-1: E_v = 683 x sum V(lambda) 1 nm x h/d^3
    (inverse-square cosine law), V from colour-science's CIE 1924 table, not from steradian."""
    import warnings

    mi = steradian.set_variant("llvm_ad_spectral")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    sd = colour.colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"]
    wl, v = np.asarray(sd.wavelengths), np.asarray(sd.values)
    integral_v = v[(wl >= 360) & (wl <= 830)].sum() * 1.0  # nm; the table is at 1 nm
    scene_path = tmp_path / "flat.xml"
    scene_path.write_text(SPECTRAL_XML)
    out = tmp_path / "s.exr"
    passes = 8
    rc = cli.main(["render", str(scene_path), "--variant", "llvm_ad_spectral", "--quantity", "irradiance,flux",
                   "--photometric", "--spp", "64", "--passes", str(passes), "-o", str(out), "--no-preview",
                   "--no-progress"])
    assert rc == 0
    f = exr.read(out)
    assert f["illuminance"].units == "lx" and "V(lambda)" in f.header["channels_meaning"]["illuminance"]
    expected = K_M * integral_v * _pixel_average_h_over_d3()
    E, se = f["illuminance"].data[..., 0], f["illuminance_stderr"].data[..., 0]
    z = np.abs(E - expected) / se
    # t with 7 dof over 16 pixels: P(|t| > 7) ~ 2e-4 per pixel, under 0.4 % for the map.
    assert z.max() < 7
    # Reading the film's Y as watts (683 Y, the RGB rule, = E_v x MI_CIE_Y_NORMALIZATION) is 107x
    # off and is caught.
    assert np.min(np.abs(E * float(mi.MI_CIE_Y_NORMALIZATION) - expected) / se) > 7
    # Luminous flux per pixel is E_v times the pixel's area (face-on view): (2 HALF / RES)^2 m^2.
    np.testing.assert_allclose(f["luminous_flux"].data[..., 0], E * (2 * HALF / RES) ** 2, rtol=1e-5)


POINT_XML = """<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="2"/><integer name="height" value="2"/></film></sensor>
  <emitter type="point" id="lamp"><point name="position" x="0" y="0" z="0"/><rgb name="intensity" value="2"/></emitter>
  {extra}
</scene>
"""
AREA = ('<shape type="disk" id="disk"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>')


def test_exact_measurements_need_one_pass(mi_rgb, tmp_path, capsys):
    """Delta lights without interreflections are exact: ``--spp 1 --passes 4`` is accepted, says
    so, and gives I to float32 precision; the same options on an area light are still refused."""
    scene = tmp_path / "point.xml"
    scene.write_text(POINT_XML.format(extra=""))
    out = tmp_path / "i.exr"
    rc = cli.main(["measure", "intensity", str(scene), "--spp", "1", "--passes", "4", "--resolution", "3x4",
                   "-o", str(out), "--no-progress"])
    assert rc == 0
    msg = capsys.readouterr().out
    assert "exact" in msg and "--passes 4 not needed" in msg
    f = exr.read(out)
    assert f.header["exact"] is True and f.header["passes"] == 1
    # Isotropic point light: I = 2 W/sr everywhere, float32 (8 ulps through E r^2).
    np.testing.assert_allclose(f["intensity"].data, 2.0, rtol=8 * np.finfo(np.float32).eps)
    assert np.all(f["intensity_stderr"].data == 0)

    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,-1,0,0,1\n")
    csv = tmp_path / "e.csv"
    rc = cli.main(["measure", "irradiance", str(scene), "--points", str(pts), "--spp", "1", "--passes", "4",
                   "-o", str(csv), "--no-progress"])
    assert rc == 0 and "not needed" in capsys.readouterr().out
    rows = [line for line in csv.read_text().splitlines() if not line.startswith("#")]  # provenance comments
    assert rows[1].split(",")[6:9] == ["2", "2", "2"]  # E = I / 1 m^2

    area = tmp_path / "area.xml"
    area.write_text(POINT_XML.format(extra=AREA))
    out2 = tmp_path / "a.exr"
    for args in (["intensity", str(area), "-o", str(out2)], ["irradiance", str(area), "--points", str(pts),
                                                             "-o", str(csv.with_name("a.csv"))]):
        rc = cli.main(["measure", *args, "--spp", "1", "--passes", "4", "--no-progress"])
        assert rc == 2 and "--passes 4: must not exceed --spp 1" in capsys.readouterr().err
    assert not out2.exists() and not csv.with_name("a.csv").exists()


def test_outputs_of_a_scene_with_luminaires_state_the_683_lm_per_w_conversion(tmp_path):
    from steradian.paths import scene
    from steradian.pointcsv import read_comments

    desk, plain = str(scene("luminaires/desk_lamp.xml")), str(scene("lights/point.xml"))
    assert cli.main(["render", desk, "-D", "res=8", "--spp", "2", "-o", str(tmp_path / "d.exr"), "--no-progress",
                     "--no-preview"]) == 0
    notes = exr.read(tmp_path / "d.exr").header["luminaire_units"]
    assert len(notes) == 1 and "683 lm/W" in notes[0]
    assert cli.main(["measure", "irradiance", desk, "--grid", "desk", "2x2", "-o", str(tmp_path / "g.csv"),
                     "--no-progress"]) == 0
    assert read_comments(tmp_path / "g.csv")["luminaire_units"] == notes
    assert "683 lm/W" in (tmp_path / "g.html").read_text()
    # Negative control: a scene without luminaires carries no such note.
    assert cli.main(["render", plain, "-D", "res=8", "--spp", "2", "-o", str(tmp_path / "p.exr"), "--no-progress",
                     "--no-preview"]) == 0
    assert "luminaire_units" not in exr.read(tmp_path / "p.exr").header


def test_a_photometric_preview_is_exposed_automatically(tmp_path, capsys):
    # Luminous values / 683 at exposure 0 showed the desk lamp near black; --photometric defaults to
    # auto exposure (the log-average luminance of the lit pixels at 0.18), an explicit one is kept.
    import mitsuba as mi

    from steradian.paths import scene

    desk = str(scene("luminaires/desk_lamp.xml"))

    def preview_mean(*extra):
        out = tmp_path / "d.exr"
        assert cli.main(["render", desk, "-D", "res=16", "--spp", "4", "-o", str(out), "--no-progress",
                         "--photometric", *extra]) == 0
        return capsys.readouterr().out, float(np.array(mi.Bitmap(str(out.with_suffix(".png")))).mean())

    said, auto = preview_mean()
    assert "auto exposure" in said, said
    said0, plain = preview_mean("--exposure", "0")  # the control: exposure 0 as asked
    assert "auto exposure" not in said0 and plain < auto
