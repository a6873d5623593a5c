"""steradian.probes, .farfield, .flux: irradiance probes, intensity maps, flux, and the
``steradian measure`` command line (bad input included)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import steradian
from steradian import farfield, flux, probes
from steradian.compare import stats

from _unseen import UNSEEN_RTOL, unseen_error

# float32 precision: Mitsuba computes in float32; a few ulps of relative error
# accumulate through the inverse-square law and the cosine.
F32_RTOL = 8 * np.finfo(np.float32).eps


def _point_scene(mi, pos=(0.0, 0.0, 2.0), intensity=3.0):
    return mi.load_dict({"type": "scene", "light": {"type": "point", "position": list(pos),
                                                    "intensity": {"type": "rgb", "value": intensity}}})


def test_probes_point_light_exact(mi_rgb):
    """E = I h / d^3 (inverse-square cosine law) to float32 precision, zero stderr."""
    mi = mi_rgb
    scene = _point_scene(mi)
    P = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [-3, 0.5, 0]], float)
    N = np.tile([0, 0, 1.0], (4, 1))
    r = probes.irradiance_probes(scene, P, N)
    d = np.linalg.norm(P - [0, 0, 2], axis=1)
    expected = 3.0 * 2.0 / d ** 3
    assert r.exact and np.all(r.stderr == 0)
    np.testing.assert_allclose(r.value, np.repeat(expected[:, None], 3, 1), rtol=F32_RTOL)
    # A wrong law (1/d^2 without the cosine) is caught by the same check.
    assert not np.allclose(r.value[:, 0], 3.0 / d ** 2, rtol=F32_RTOL)


def test_probes_disk_light_converges(mi_rgb):
    """Lambertian disk: E = pi L R^2 / (R^2 + h^2) (Howell's catalogue)."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    R, h, L = 0.5, 1.0, 2.0
    scene = mi.load_dict({"type": "scene", "disk": {
        "type": "disk", "to_world": T().translate([0, 0, h]).scale(R) @ T().rotate([1, 0, 0], 180),
        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}},
        # a floor 10 m below that blocks nothing: the scene is not the light alone (nothing_can_block)
        "floor": {"type": "rectangle", "to_world": T().translate([0, 0, -10]).scale(100)}})
    expected = math.pi * L * R ** 2 / (R ** 2 + h ** 2)
    # Default estimator (control variate): nothing blocks the disk, so the closed form comes out to
    # float32 precision (a few ulp of the 64-node rim sum), the passes agreeing exactly; the stated error
    # is the bound on an occluder all 64 rays missed (tests/_unseen.py; the disk is sampled by area:
    # G = pi R^2 / h^2 over Omega_perp = pi R^2 / (R^2 + h^2)), not 0.
    cv = probes.irradiance_probes(scene, [[0, 0, 0]], [[0, 0, 1]], spp=64, passes=4, seed=1)
    assert cv.value[0, 0] == pytest.approx(expected, rel=float(F32_RTOL))
    assert cv.stderr[0, 0] == pytest.approx(unseen_error(cv.value[0, 0], (R * R + h * h) / (h * h), 64), rel=UNSEEN_RTOL)
    assert "control variate" in cv.method
    # Today's sampled estimator (by area, cosine MIS), checked statistically.
    r = probes.irradiance_probes(scene, [[0, 0, 0]], [[0, 0, 1]], spp=1024, passes=8, seed=1, light_sampling="area")
    assert not r.exact and r.stderr[0, 0] > 0 and "area sampling" in r.method
    # Student t with 7 dof (8 passes), two-sided level 1 %: 3.50 (the old "4 sigma ~ 1e-4" was 5e-3 at 7 dof).
    bound = stats.z_bound(1, 0.01, dof=7)
    assert abs(r.value[0, 0] - expected) < bound * r.stderr[0, 0]
    assert r.stderr[0, 0] < 0.01 * expected
    # Negative control: the small-source (point) approximation pi L R^2 / h^2, 25 % high, is rejected.
    assert abs(r.value[0, 0] - math.pi * L * R ** 2 / h ** 2) > bound * r.stderr[0, 0]


def _warnspot(I0=3.0, s=4.0, cutoff=40.0, origin=(0, 0, 2.0), target=(0, 0, 0)):
    import mitsuba as mi
    T = mi.ScalarTransform4f
    return {"type": "warnspot", "intensity": {"type": "rgb", "value": I0}, "exponent": s, "cutoff_angle": cutoff,
            "to_world": T().look_at(origin=list(origin), target=list(target), up=[0, 1, 0])}


def test_probes_warnspot_and_two_lights_exact(mi_rgb):
    """E = I0 cos^s(theta) cos(xi) / d^2 (Warn 1983 + inverse-square law), and
    two delta lights add exactly (every light is sampled, none picked at random)."""
    mi = mi_rgb
    I0, s = 3.0, 4.0
    scene = mi.load_dict({"type": "scene", "spot": _warnspot(I0, s, 40.0),
                          "lamp": {"type": "point", "position": [1, 0, 1], "intensity": {"type": "rgb", "value": 0.5}}})
    P = np.array([[0, 0, 0], [0.5, 0.2, 0], [1.0, -0.4, 0], [3.0, 0, 0]])
    N = np.tile([0, 0, 1.0], (4, 1))
    r = probes.irradiance_probes(scene, P, N)
    d = np.linalg.norm(P - [0, 0, 2], axis=1)
    cos_t = 2.0 / d
    spot = np.where(cos_t >= math.cos(math.radians(40.0)), I0 * cos_t ** s * cos_t / d ** 2, 0.0)
    d2 = np.linalg.norm(P - [1, 0, 1], axis=1)
    expected = spot + 0.5 * 1.0 / d2 ** 3
    assert r.exact and spot[-1] == 0 and spot[0] > 0
    np.testing.assert_allclose(r.value[:, 1], expected, rtol=F32_RTOL)


def test_probes_shadow_is_exactly_zero(mi_rgb):
    mi = mi_rgb
    T = mi.ScalarTransform4f
    scene = mi.load_dict({"type": "scene", "light": {"type": "point", "position": [0, 0, 2]},
                          "blocker": {"type": "rectangle", "to_world": T().translate([0, 0, 1]).scale(0.2)}})
    r = probes.irradiance_probes(scene, [[0, 0, 0], [1, 0, 0]], [[0, 0, 1], [0, 0, 1]], spp=1, passes=1)
    assert r.value[0, 0] == 0.0 and r.value[1, 0] > 0


def test_probes_interreflections_in_closed_sphere(mi_rgb):
    """Closed emitting diffuse enclosure: with k reflections counted,
    E = pi Le (1 + rho + ... + rho^k) at any interior point (the series of
    L = Le / (1 - rho); e.g. Modest, Radiative Heat Transfer, ch. 5)."""
    mi = mi_rgb
    Le, rho = 1.0, 0.5
    scene = mi.load_dict({"type": "scene", "shell": {
        "type": "sphere", "radius": 1.0, "flip_normals": True,
        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rho}},
        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": Le}}}})
    r = probes.irradiance_probes(scene, [[0.2, 0.1, 0]], [[0, 1, 0]], spp=512, passes=8, interreflections=2)
    expected = math.pi * Le * (1 + rho + rho ** 2)
    # 4.5 sigma with 8 passes (t, 7 dof): false alarm ~3e-3.
    assert abs(r.value[0, 0] - expected) < 4.5 * r.stderr[0, 0]
    assert abs(r.value[0, 0] - math.pi * Le * (1 + rho)) > 4.5 * r.stderr[0, 0]  # one bounce fewer is caught


def test_intensity_map_point_and_warnspot(mi_rgb):
    """Isotropic point: I everywhere; warnspot: I0 cos^s(theta) inside the cone, 0 outside."""
    mi = mi_rgb
    m = farfield.intensity_map(_point_scene(mi, intensity=2.5), resolution=(18, 36))
    assert m.exact and m.units == "W sr^-1"
    np.testing.assert_allclose(m.value, 2.5, rtol=F32_RTOL)
    np.testing.assert_allclose(m.solid_angle.sum() * 36, 4 * math.pi, rtol=1e-12)
    I0, s, cutoff = 3.0, 4.0, 40.0
    # Aimed at -z: theta' from the spot axis is pi - theta.
    scene = mi.load_dict({"type": "scene", "spot": _warnspot(I0, s, cutoff, origin=(0, 0, 0), target=(0, 0, -1))})
    m = farfield.intensity_map(scene, resolution=(45, 8))
    cos_a = -np.cos(m.theta)
    expected = np.where(cos_a >= math.cos(math.radians(cutoff)), I0 * np.maximum(cos_a, 0) ** s, 0.0)
    np.testing.assert_allclose(m.value[..., 0], np.repeat(expected[:, None], 8, 1), rtol=F32_RTOL, atol=1e-6)
    assert (expected > 0).sum() >= 5 and (expected == 0).sum() >= 5
    assert not np.allclose(m.value[:, 0, 0], I0 * np.maximum(cos_a, 0) ** (s + 1), rtol=1e-3)


def test_emitted_flux_point_warnspot_disk(mi_rgb):
    """Point: 4 pi I; warnspot: 2 pi I0 (1 - c^(s+1)) / (s+1) (Warn 1983
    integrated); Lambertian disk: pi L A."""
    mi = mi_rgb
    f = flux.emitted_flux(_point_scene(mi, intensity=2.0), resolution=(18, 36), spp=2, passes=2)
    np.testing.assert_allclose(f.value, 4 * math.pi * 2.0, rtol=F32_RTOL)
    I0, s, cutoff = 3.0, 4.0, 40.0
    scene = mi.load_dict({"type": "scene", "spot": _warnspot(I0, s, cutoff)})
    f = flux.emitted_flux(scene, resolution=(45, 16), spp=8, passes=8)
    closed = 2 * math.pi * I0 * (1 - math.cos(math.radians(cutoff)) ** (s + 1)) / (s + 1)
    # 4.5 sigma, 8 passes (t, 7 dof): false alarm ~3e-3; the cone edge makes it stochastic.
    assert abs(f.value[0] - closed) < 4.5 * f.stderr[0] and f.stderr[0] < 0.01 * closed
    np.testing.assert_allclose(f.plugin_flux, closed, rtol=1e-6)
    wrong = 2 * math.pi * I0 * (1 - math.cos(math.radians(cutoff)) ** s) / s
    assert abs(f.value[0] - wrong) > 4.5 * f.stderr[0]
    T = mi.ScalarTransform4f
    R, L = 0.1, 2.0
    scene = mi.load_dict({"type": "scene", "disk": {"type": "disk", "id": "lamp", "to_world": T().scale(R),
                                                    "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}})
    f = flux.emitted_flux(scene, emitter="lamp", resolution=(30, 30), spp=8, passes=8)
    # 4.5 sigma, t with 7 dof: false alarm ~3e-3.
    assert abs(f.value[0] - math.pi * L * math.pi * R * R) < 4.5 * f.stderr[0]
    assert f.stderr[0] < 0.02 * math.pi * L * math.pi * R * R


def test_received_flux_matches_solid_angle(mi_rgb):
    """Point light at h over a centred a x a square: Phi = I Omega,
    Omega = 4 arcsin(a^2 / (a^2 + 4 h^2))."""
    mi = mi_rgb
    I, h, a = 2.0, 1.0, 2.0
    scene = mi.load_dict({"type": "scene", "light": {"type": "point", "position": [0, 0, h],
                                                     "intensity": {"type": "rgb", "value": I}},
                          "floor": {"type": "rectangle", "id": "floor"}})
    f = flux.received_flux(scene, "floor", spp=4096, passes=8)
    expected = I * 4 * math.asin(a * a / (a * a + 4 * h * h))
    # 4.5 sigma, t with 7 dof (8 passes): false alarm ~3e-3.
    assert abs(f.value[0] - expected) < 4.5 * f.stderr[0] and f.stderr[0] < 0.02 * expected
    # Negative control: the same check rejects Omega ~ A / h^2 (no obliquity, 4 sr instead of 2.09 sr).
    assert abs(f.value[0] - I * a * a / h ** 2) > 4.5 * f.stderr[0]
    f1 = flux.received_flux(scene, "floor", spp=64, passes=2, sides="back")
    assert np.all(f1.value == 0)


def test_photometric_555nm_is_683_lumen():
    """1 W at 555 nm is 683 lm (K_m V(555), V(555) = 1) in the spectral variant."""
    mi = steradian.set_variant("llvm_ad_spectral")
    # Triangle 554..556 nm of area 1/(4 pi) W sr^-1: total flux 4 pi * that = 1 W.
    v = 1.0 / (4 * math.pi)
    scene = mi.load_dict({"type": "scene", "light": {"type": "point", "position": [0, 0, 0], "intensity": {
        "type": "irregular", "wavelengths": "554, 555, 556", "values": f"0, {v!r}, 0"}}})
    f = flux.emitted_flux(scene, resolution=(6, 12), spp=2, passes=2, photometric=True)
    assert f.units == "lm"
    np.testing.assert_allclose(f.value, 683.0, rtol=F32_RTOL)
    r = probes.irradiance_probes(scene, [[0, 0, 1]], [[0, 0, -1]], photometric=True)
    np.testing.assert_allclose(r.value, 683.0 / (4 * math.pi), rtol=F32_RTOL)
    assert r.units == "lx" and r.exact


# --- command line: bad input ---------------------------------------------------------------

SCENE = """<scene version="3.0.0">
  <emitter type="point" id="lamp"><point name="position" x="0" y="0" z="1"/><rgb name="intensity" value="2"/></emitter>
  <shape type="rectangle" id="floor"/>
</scene>
"""
EMPTY = """<scene version="3.0.0"><shape type="rectangle" id="floor"/></scene>"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "s.xml").write_text(SCENE)
    (tmp_path / "empty.xml").write_text(EMPTY)
    return tmp_path


def _run(args, capsys):
    from steradian import commands as cli
    rc = cli.main(args)
    return rc, capsys.readouterr()


def test_cli_irradiance_csv(mi_rgb, files, capsys):
    pts = files / "p.csv"
    pts.write_text("id,x,y,z,nx,ny,nz\na,0,0,0,0,0,1\nb,1,0,0,0,0,2\n")
    out = files / "o.csv"
    rc, _ = _run(["measure", "irradiance", str(files / "s.xml"), "--points", str(pts), "-o", str(out)], capsys)
    assert rc == 0
    lines = [line for line in out.read_text().splitlines() if not line.startswith("#")]
    assert lines[0] == ("id,x,y,z,nx,ny,nz,irradiance.R,irradiance.G,irradiance.B,"
                        "irradiance_stderr.R,irradiance_stderr.G,irradiance_stderr.B")
    row = lines[2].split(",")
    assert row[:7] == ["b", "1", "0", "0", "0", "0", "2"]
    np.testing.assert_allclose(float(row[7]), 2.0 * 1.0 / 2 ** 1.5, rtol=F32_RTOL)
    assert float(row[10]) == 0.0


@pytest.mark.parametrize("content, needle", [
    ("x,y,z,nx,ny\n0,0,0,0,0\n", "missing column(s) nz"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0,nan,0,0,0,1\n", "line 3: column y is nan"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0,0,0,0,0,1\n1,1,1,0,0,0\n", "line 4: zero-length normal"),
    ("x,y,z,nx,ny,nz\n0,zero,0,0,0,1\n", "line 2: column y is not a number"),
])
def test_cli_bad_points(mi_rgb, files, capsys, content, needle):
    pts = files / "bad.csv"
    pts.write_text(content)
    out = files / "o.csv"
    rc, cap = _run(["measure", "irradiance", str(files / "s.xml"), "--points", str(pts), "-o", str(out)], capsys)
    assert rc == 2 and not out.exists()
    err = cap.err.strip()
    assert needle in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("args, needle", [
    (["intensity", "{s}", "--emitter", "nope", "-o", "{out}"], "emitter 'nope' is not in the scene"),
    (["flux", "{s}", "--emitter", "nope"], "emitter 'nope' is not in the scene"),
    (["flux", "{s}", "--receiver", "wall"], "shape 'wall' is not in the scene"),
    (["intensity", "{empty}", "-o", "{out}"], "no emitter"),
    (["irradiance", "{empty}", "--points", "{pts}", "-o", "{out}"], "no emitter"),
])
def test_cli_bad_ids_and_no_emitter(mi_rgb, files, capsys, args, needle):
    pts = files / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n")
    out = files / ("o.exr" if args[0] == "intensity" else "o.csv")
    argv = ["measure"] + [a.format(s=files / "s.xml", empty=files / "empty.xml", out=out, pts=pts) for a in args]
    rc, cap = _run(argv, capsys)
    assert rc == 2 and not out.exists()
    assert needle in cap.err and len(cap.err.strip().splitlines()) == 1


def test_cli_intensity_exr_and_flux_json(mi_rgb, files, capsys):
    import json

    from steradian import exr
    out = files / "i.exr"
    rc, _ = _run(["measure", "intensity", str(files / "s.xml"), "--resolution", "9x18", "-o", str(out),
                  "--no-progress"], capsys)
    assert rc == 0
    f = exr.read(out)
    assert f["intensity"].data.shape == (9, 18, 3) and f["intensity"].units == "W sr^-1"
    assert f.header["far_field_distance_m"] >= 5 * f.header["luminaire_size_m"]
    assert len(f.header["solid_angle_per_row_sr"]) == 9
    rc, cap = _run(["measure", "flux", str(files / "s.xml"), "--receiver", "floor", "--json", "--spp", "256",
                    "--no-progress"], capsys)
    assert rc == 0
    j = json.loads(cap.out)
    assert j["flux"]["units"] == "W" and len(j["flux"]["value"]) == 3 and len(j["flux"]["stderr"]) == 3


def test_environment_adds_nothing_to_intensity_or_flux(mi_rgb):
    """An environment emitter has no intensity distribution: beside it a point
    light still reads I everywhere and 4 pi I in all (with the environment
    counted, E r^2 would add pi L_env r^2 = pi W sr^-1 here)."""
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "env": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}},
                          "light": {"type": "point", "position": [0, 0, 0], "intensity": {"type": "rgb", "value": 2.0}}})
    m = farfield.intensity_map(scene, resolution=(6, 12))
    assert m.exact
    np.testing.assert_allclose(m.value, 2.0, rtol=F32_RTOL)
    f = flux.emitted_flux(scene, resolution=(6, 12), spp=2, passes=2)
    np.testing.assert_allclose(f.value, 4 * math.pi * 2.0, rtol=F32_RTOL)


def test_spectral_channels_are_cie_weighted_densities():
    """Spectral variants: R,G,B are Mitsuba's film colour of the spectral
    density S (per nm), XYZ = MI_CIE_Y_NORMALIZATION * integral cmf S dlambda:
    a flat S = 1 W sr^-1 nm^-1 has luminance Y = integral ybar / 106.750 =
    1.001 (ybar summed from colour-science's CIE table), in W sr^-1 nm^-1; the
    wavelength-integrated intensity would be 470 W sr^-1."""
    from steradian import photometry

    mi = steradian.set_variant("llvm_ad_spectral")
    scene = mi.load_dict({"type": "scene", "light": {"type": "point", "position": [0, 0, 0],
                                                     "intensity": {"type": "uniform", "value": 1.0}}})
    m = farfield.intensity_map(scene, resolution=(2, 2))
    assert m.units == "W sr^-1 nm^-1" and "ybar-weighted" in m.header()["channels_meaning"]
    Y = m.value[0, 0] @ photometry.luminance_weights()
    expected = photometry.v_lambda().sum() * float(mi.MI_CIE_Y_NORMALIZATION)
    # Mitsuba's and colour-science's 1 nm CIE tables agree to ~1e-6; the sRGB matrices to ~1e-5.
    assert Y == pytest.approx(expected, rel=1e-4) and abs(expected - 1.001) < 5e-4
    # The photometric figure integrates instead: 683 * integral V(lambda) * 1 W sr^-1 nm^-1.
    mp = farfield.intensity_map(scene, resolution=(2, 2), photometric=True)
    assert mp.units == "cd"
    np.testing.assert_allclose(mp.value[0, 0, 0], 683.0 * photometry.v_lambda().sum(), rtol=F32_RTOL * 4)


def test_scalar_emitted_flux_ignores_unnamed_environment(mi_scalar):
    """XML emitters without ids all have id '': the chosen emitters are told
    apart by identity, so a disk's flux pi L A (here 0.197 W) does not take in
    the environment's (which would make it about 66 W)."""
    mi = mi_scalar
    scene = mi.load_string("""<scene version="3.0.0">
      <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
      <shape type="disk"><transform name="to_world"><scale value="0.1"/></transform>
        <emitter type="area"><rgb name="radiance" value="2"/></emitter></shape></scene>""")
    f = flux.emitted_flux(scene, resolution=(4, 4), spp=4, passes=4)
    expected = math.pi * 2.0 * math.pi * 0.1 ** 2
    # t with 3 dof: |t| < 8 has P ~ 0.4 %; the far-field bias (R/r)^2 ~ 0.5 % is far below the stderr.
    assert abs(f.value[0] - expected) < 8 * f.stderr[0] and f.stderr[0] < 0.2 * expected


@pytest.mark.parametrize("bsdf, reflects", [({"type": "null"}, False), ({"type": "diffuse"}, True),
                                            ({"type": "phong"}, True), ({"type": "dielectric"}, True),
                                            ({"type": "mask", "opacity": 0.5, "material": {"type": "diffuse"}}, True)])
def test_reflectors_are_told_by_the_bsdf_lobes(mi_any, bsdf, reflects):
    """Only a BSDF with nothing but Mitsuba's Null lobe reflects nothing: then interreflections are skipped
    (and a far-field measurement says nothing about reflections left out); the point light alone has no
    shape at all."""
    from steradian import selection

    mi = mi_any
    scene = mi.load_dict({"type": "scene", "light": {"type": "point", "position": [0, 0, 2]},
                          "sheet": {"type": "rectangle", "bsdf": bsdf}})
    assert selection.has_reflectors(scene) is reflects
    assert selection.effective_interreflections(scene, 3) == (3 if reflects else 0)
    assert selection.has_reflectors(_point_scene(mi)) is False
    notes = farfield.intensity_map(scene, resolution=(2, 2), in_scene=True).notes
    assert (farfield._DIRECT_ONLY in notes) is reflects
    # By default the emitter is measured alone (goniophotometer): no geometry, so no reflection is left out.
    alone = farfield.intensity_map(scene, resolution=(2, 2)).notes
    assert farfield._DIRECT_ONLY not in alone and any(n.startswith("goniophotometer") for n in alone)


#: An orthographic camera whose sampler takes $n samples, for SCENE.
CAMERA = """<default name="n" value="4"/><integrator type="path"/>
  <sensor type="orthographic"><sampler type="independent"><integer name="sample_count" value="$n"/></sampler>
    <film type="hdrfilm"><integer name="width" value="2"/><integer name="height" value="2"/></film></sensor>
</scene>"""


@pytest.mark.parametrize("argv", [
    ["measure", "irradiance", "{s}", "--points", "{pts}", "--spp", "2", "--passes", "4", "-o", "{out}.csv"],
    ["measure", "intensity", "{s}", "--resolution", "2x3", "--spp", "2", "--passes", "4", "-o", "{out}.exr"],
    ["measure", "flux", "{s}", "--resolution", "2x3", "--spp", "4", "--passes", "2"],
    ["render", "{r}", "--passes", "2", "-D", "n=2", "-o", "{out}.exr", "--no-preview"],
])
def test_commands_leave_their_arguments_alone(mi_rgb, files, argv, capsys):
    """The commands hand typed values to the library and read --spp from the scene's sampler without
    writing it into the parsed arguments (exact measurements with --passes > --spp included); a command
    that wrote into them is caught by comparing the namespace before and after."""
    from steradian import commands as cli

    pts = files / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n")
    (files / "r.xml").write_text(SCENE.replace("</scene>", CAMERA))
    args = cli.build_parser().parse_args([a.format(s=files / "s.xml", r=files / "r.xml", pts=pts, out=files / "o")
                                          for a in argv] + ["--no-progress"])
    before = dict(vars(args))
    assert args.func(args) == 0
    assert vars(args) == before
    args.params = {}  # what the command layer used to write (with --spp from the sampler)
    assert vars(args) != before  # the comparison sees a change


def _plugin_imports(source: str) -> list[str]:
    """The imports of steradian's plugins package in a module's source (absolute or relative)."""
    import ast

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            mod = ("." * node.level) + (node.module or "")
            names = [a.name for a in node.names]
            if mod.startswith(("steradian.plugins", ".plugins")) or (mod in ("steradian", ".") and "plugins" in names):
                found.append(mod)
        elif isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.startswith("steradian.plugins")]
    return found


def test_the_core_modules_import_no_plugin():
    """Data flows core <- plugins: no module of steradian/ imports steradian.plugins (the package root
    only imports it to register the plugins); the check finds each spelling of such an import."""
    from pathlib import Path

    core = Path(steradian.__file__).parent
    offenders = {p.name: _plugin_imports(p.read_text()) for p in sorted(core.glob("*.py")) if p.name != "__init__.py"}
    assert {k: v for k, v in offenders.items() if v} == {}
    for bad in ("from steradian.plugins import irradiance", "from .plugins import irradiance",
                "from steradian import plugins", "import steradian.plugins.irradiance",
                "def f():\n    from . import plugins\n"):
        assert _plugin_imports(bad), bad
    assert _plugin_imports("from steradian import estimators\nfrom .render import render_passes") == []
