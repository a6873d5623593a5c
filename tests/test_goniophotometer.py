"""Luminaire measurements as a goniophotometer does them, emitted and received flux, and the
consistency guards: regression cases with closed forms (steradian.farfield, steradian.flux,
``steradian measure``).

Closed forms: Warn (1983) spot I(theta) = I0 cos^s(theta) inside the cutoff theta_c, flux
2 pi I0 (1 - cos^(s+1) theta_c) / (s + 1); isotropic point light flux 4 pi I (Pharr et al. 2023,
sec. 12.1). Tolerances: exact figures at float32 precision; Monte Carlo figures within a Student-t
bound of their standard error (4 passes: 3 dof), as said at each check.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from steradian import farfield, flux
from steradian.compare import stats
from steradian.errors import MeasureError

F32_RTOL = 8 * np.finfo(np.float32).eps
# The literal tolerances below are float32 floors, not fitted: rtol 1e-6 is about 8 ulp
# (eps32 = 1.19e-7: one chain of a few float32 operations); rtol/atol 1e-5 is about 84 ulp, for
# chains through cos^s, a transform and a distance (intensity maps), atol covering the zeros past
# the cutoff; the negative controls use 1e-3, far above that floor and far below the largest
# difference they must detect (a missing cos(gamma) is 23 % at the 40 deg cutoff).
#: Two-sided 0.1 % bound of Student t with 3 degrees of freedom (4 passes): 12.9.
T3 = stats.z_bound(1, 1e-3, dof=3)

I0, S, CUTOFF, H = 10.0, 2.0, 40.0, 2.0


def _spot_flux(i0=I0, s=S, theta=CUTOFF):
    """Flux of a Warn spot within polar angle ``theta`` (degrees) of its axis, theta <= cutoff:
    integral of I0 cos^s 2 pi sin = 2 pi I0 (1 - cos^(s+1) theta) / (s + 1)."""
    return 2 * math.pi * i0 * (1 - math.cos(math.radians(theta)) ** (s + 1)) / (s + 1)


def _spot(mi, origin=(0, 0, H)):
    T = mi.ScalarTransform4f
    return {"type": "warnspot", "intensity": {"type": "rgb", "value": I0}, "exponent": S, "cutoff_angle": CUTOFF,
            "to_world": T().look_at(origin=list(origin), target=[origin[0], origin[1], 0], up=[0, 1, 0])}


def _floor(mi, half=3.0):
    return {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(half),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}}


def _beside_scene(mi):
    """A Warn spot 2 m above a blocking floor, beside a second (point) emitter."""
    return mi.load_dict({"type": "scene", "spot": _spot(mi), "floor": _floor(mi),
                         "other": {"type": "point", "position": [3, 0, 2], "intensity": {"type": "rgb", "value": 5}}})


def test_spot_beside_emitter_and_floor_exact_on_c_gamma_grid(mi_rgb):
    """--emitter spot: I(gamma) = I0 cos^s(gamma) exactly on the C-gamma grid, the same on every C plane
    (old code: the floor blocked the whole cone, an all-zero map labelled exact; the centre was the
    bounding box's)."""
    m = farfield.intensity_map(_beside_scene(mi_rgb), "spot", resolution=(45, 12), grid="c-gamma")
    gamma = (np.arange(45) + 0.5) * math.pi / 45
    expected = np.where(gamma <= math.radians(CUTOFF), I0 * np.cos(gamma) ** S, 0.0)
    assert m.exact and np.all(m.stderr == 0)
    np.testing.assert_allclose(m.value[..., 0], np.repeat(expected[:, None], 12, 1), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(m.frame[2], [0, 0, -1], atol=1e-6)  # the spot's axis: nadir
    assert m.header()["grid"]["type"].startswith("C-gamma") and "gamma" in m.header()["grid"]["axes"]
    # Negative controls: in the scene the floor blocks the cone (and says so); the exponent s+1 is caught.
    blocked = farfield.intensity_map(_beside_scene(mi_rgb), "spot", resolution=(45, 12), grid="c-gamma",
                                     in_scene=True)
    assert not np.any(blocked.value) and any("all zero" in n for n in blocked.notes)
    assert not np.allclose(m.value[..., 0], np.repeat((expected * np.cos(gamma))[:, None], 12, 1), rtol=1e-3)


def test_spot_beside_emitter_flux_and_escaping(mi_rgb):
    """Emitted flux of the spot alone = its closed form within T3 standard errors (3 dof); with
    --in-scene the floor stops all of it and the guard warns (old code: 0 +- 0 W by default)."""
    scene = _beside_scene(mi_rgb)
    f = flux.emitted_flux(scene, "spot")
    exact = _spot_flux()
    assert f.kind == "emitted" and "emitted" in f.label()
    assert abs(f.value[0] - exact) < T3 * f.stderr[0] and f.stderr[0] < 1e-3 * exact
    np.testing.assert_allclose(f.plugin_flux[0], exact, rtol=1e-6)
    assert not any(n.startswith("warning") for n in f.notes)
    esc = flux.emitted_flux(scene, "spot", in_scene=True, resolution=(18, 36), spp=4)
    assert esc.kind == "escaping" and esc.value[0] == 0
    assert any(n.startswith("warning: the escaping flux is all zero") and "blocked" in n for n in esc.notes)


def test_point_above_floor_emits_four_pi_i(mi_rgb):
    """A point light above a floor: emitted flux 4 pi I (old code: 74 W for I = 8, the floor's shadow)."""
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "floor": _floor(mi, 5.0),
                          "lamp": {"type": "point", "position": [0, 0, 2], "intensity": {"type": "rgb", "value": 8}}})
    f = flux.emitted_flux(scene)
    # Isotropic: every jittered direction reads I exactly, so only float32 rounding is left.
    np.testing.assert_allclose(f.value, 4 * math.pi * 8, rtol=1e-5)
    esc = flux.emitted_flux(scene, in_scene=True, resolution=(18, 36), spp=8)
    assert esc.value[0] < 0.8 * 4 * math.pi * 8  # negative control: the floor's shadow is seen in the scene


def test_point_intensity_centre_is_the_light(mi_rgb):
    """scenes/lights/point.xml-like: I = 8 W/sr everywhere, measured about the light (old code: about the
    bounding box's centre, maximum 8.40)."""
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "floor": _floor(mi, 5.0),
                          "lamp": {"type": "point", "position": [0.3, 0.8, 3], "intensity": {"type": "rgb", "value": 8}}})
    m = farfield.intensity_map(scene, resolution=(9, 18))
    np.testing.assert_allclose(m.center, [0.3, 0.8, 3], atol=1e-6)
    np.testing.assert_allclose(m.value, 8.0, rtol=F32_RTOL * 4)
    assert m.distance == 1.0


def test_distance_bound_refuses_float32_breaking_values(mi_rgb):
    scene = _beside_scene(mi_rgb)
    for d in (1e19, 2000.0):
        with pytest.raises(MeasureError, match="float32-safe bound"):
            farfield.intensity_map(scene, "spot", resolution=(2, 2), distance=d)
    assert farfield.far_field_distance(0.0, 1000.0) == 1000.0  # the bound itself is allowed


def test_received_flux_of_a_spot_on_a_disk_catching_part_of_the_cone(mi_rgb):
    """A disk of radius R centred 2 m under the spot sees the cone out to alpha = atan(R / h) < theta_c:
    Phi = 2 pi I0 (1 - cos^(s+1) alpha) / (s + 1), within 0.5 % at the default budget (16 spp, 4 passes)
    and within T3 standard errors (3 dof)."""
    mi = mi_rgb
    R = 1.0
    scene = mi.load_dict({"type": "scene", "spot": _spot(mi),
                          "disk": {"type": "disk", "to_world": mi.ScalarTransform4f().scale(R)}})
    f = flux.received_flux(scene, "disk", spp=16, passes=4)
    exact = _spot_flux(theta=math.degrees(math.atan(R / H)))
    assert f.kind == "received" and "received" in f.label() and "disk" in f.label()
    assert abs(f.value[0] - exact) < 0.005 * exact
    assert abs(f.value[0] - exact) < T3 * f.stderr[0] + 1e-5 * exact
    # Negative control: the whole cone's flux (what a receiver catching all of it gets) is rejected.
    assert abs(f.value[0] - _spot_flux()) > T3 * f.stderr[0] + 0.005 * exact
    # Sides: the light reaches the disk's front (+z) face only.
    front = flux.received_flux(scene, "disk", spp=16, passes=4, sides="front")
    back = flux.received_flux(scene, "disk", spp=4, passes=2, sides="back", resolution=(18, 36))
    np.testing.assert_allclose(front.value, f.value, rtol=1e-6)
    assert back.value.shape == (3,) and np.all(back.value == 0)


def test_received_flux_of_a_fully_caught_spot_is_precise(mi_rgb):
    """A 6 x 6 m floor catches the whole cone: Phi = the spot's flux within 0.5 % at the default budget
    (old code, area sampling: 12.5 +- 8.2 W for a 12.7 W spot)."""
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "spot": _spot(mi), "floor": _floor(mi)})
    f = flux.received_flux(scene, "floor", spp=16, passes=4)
    exact = _spot_flux()
    assert abs(f.value[0] - exact) < 0.005 * exact and f.stderr[0] < 0.001 * exact


def test_flux_guard_names_the_cause():
    """The guard's error bound: 5 standard errors (or 1e-4 relative); a 1 % miss with a 0.01 % stderr warns."""
    class Lamp:
        nonphysical = None

    assert flux.flux_guard([10.0], [0.001], [10.003], [Lamp()], False) == []
    w = flux.flux_guard([9.9], [0.001], [10.0], [Lamp()], True)
    assert len(w) == 1 and w[0].startswith("warning: emitted flux") and "blocked" in w[0]
    Lamp.nonphysical = "decay 1/(1 + r) instead of 1/r^2"
    assert "distance" in flux.flux_guard([9.9], [0.001], [10.0], [Lamp()], False)[0]


def _cli(argv, capsys):
    from steradian import commands as cli

    rc = cli.main(argv)
    return rc, capsys.readouterr()


def test_cli_flux_json_is_valid_with_provenance(mi_rgb, tmp_path, capsys):
    """--json with one pass: stderr null (not NaN, which is no JSON), a note why, and the provenance."""
    scene = tmp_path / "s.xml"
    scene.write_text("""<scene version="3.0.0"><emitter type="point" id="lamp"><point name="position" x="0" y="0"
        z="2"/><rgb name="intensity" value="1"/></emitter></scene>""")
    rc, cap = _cli(["measure", "flux", str(scene), "--spp", "1", "--passes", "1", "--resolution", "4x8", "--json",
                    "--no-progress"], capsys)
    assert rc == 0
    data = json.loads(cap.out, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert data["flux"]["stderr"] == [None, None, None] and data["flux"]["measured"] == "emitted"
    assert any("stderr null" in n for n in data["notes"])
    assert data["variant"] == "llvm_ad_mono" and len(data["scene_sha256"]) == 64  # --variant auto: a grey scene
    np.testing.assert_allclose(data["flux"]["value"], 4 * math.pi, rtol=1e-5)


def test_cli_flux_labels_received_and_warns_once(mi_rgb, tmp_path, capsys):
    scene = tmp_path / "s.xml"
    scene.write_text("""<scene version="3.0.0">
      <emitter type="warnspot" id="spot"><rgb name="intensity" value="10"/><float name="exponent" value="2"/>
        <float name="cutoff_angle" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/></transform></emitter>
      <shape type="rectangle" id="floor"><transform name="to_world"><scale value="3"/></transform></shape>
    </scene>""")
    rc, cap = _cli(["measure", "flux", str(scene), "--receiver", "floor", "--resolution", "18x36", "--no-progress"],
                   capsys)
    assert rc == 0 and cap.out.startswith("received flux by shape 'floor'")
    rc, cap = _cli(["measure", "flux", str(scene), "--in-scene", "--resolution", "18x36", "--spp", "4",
                    "--no-progress"], capsys)
    assert rc == 0 and cap.out.startswith("escaping flux")
    warnings = [line for line in cap.err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "all zero" in warnings[0]


def test_area_light_keeps_its_shape_and_ids(mi_rgb):
    """An area light is measured with its own shape only: a Lambertian disk (radiance L, radius R)
    under a blocking floor emits pi L pi R^2 (Pharr et al. 2023, sec. 4.1) within T3 standard errors
    (3 dof); measuring leaves the scene's ids as they were."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    L, R = 2.0, 0.2
    scene = mi.load_dict({"type": "scene", "floor": _floor(mi),
                          "panel": {"type": "disk", "to_world": T().translate([0, 0, 1]).scale(R)
                                    @ T().rotate([1, 0, 0], 180),
                                    "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}})
    before = sorted(s.id() for s in scene.shapes())
    f = flux.emitted_flux(scene, "panel", resolution=(18, 36), spp=16, passes=4)
    exact = math.pi * L * math.pi * R ** 2
    # The far-field reading of an extended source is low by about (R / r)^2 = (0.2 / 2)^2 / 4 < 0.3 %,
    # inside the bound below.
    assert abs(f.value[0] - exact) < T3 * f.stderr[0] + 3e-3 * exact
    assert sorted(s.id() for s in scene.shapes()) == before
    esc = flux.emitted_flux(scene, "panel", in_scene=True, resolution=(18, 36), spp=16, passes=4)
    assert esc.value[0] < 0.5 * exact  # negative control: in the scene the floor stops the downward light


POINT_XML = """<scene version="3.0.0">
  <emitter type="attenuatedpoint" id="lamp"><point name="position" x="0" y="0" z="2"/>
    <rgb name="intensity" value="1"/><vector name="attenuation" x="1" y="0" z="1"/></emitter>
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="3"/></transform></shape>
</scene>"""


def test_cli_csv_carries_provenance_read_back(mi_rgb, tmp_path, capsys):
    """measure irradiance writes the provenance as '# steradian:' comment lines before the header; steradian's
    reader skips them (the output measures again to the same figures) and read_comments gives them back;
    the non-physical decay is printed once on the terminal."""
    from steradian import pointcsv

    scene = tmp_path / "s.xml"
    scene.write_text(POINT_XML)
    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n1,0,0,0,0,1\n")
    out = tmp_path / "o.csv"
    rc, cap = _cli(["measure", "irradiance", str(scene), "--points", str(pts), "-o", str(out), "--no-progress"],
                   capsys)
    assert rc == 0
    text = out.read_text()
    assert text.startswith(pointcsv.COMMENT)
    meta = pointcsv.read_comments(out)
    assert meta["units"] == "W m^-2" and meta["quantity"] == "irradiance" and meta["exact"] is True
    assert meta["variant"] == "llvm_ad_mono" and len(meta["scene_sha256"]) == 64 and meta["nonphysical"]
    assert cap.err.count("non-physical") == 1
    columns, rows, P, N = pointcsv.read_points(out)
    assert columns[:6] == list(pointcsv.POINT_COLUMNS) and len(rows) == 2
    np.testing.assert_allclose(P, [[0, 0, 0], [1, 0, 0]])
    # E = I h / d^3 / (1 + d^2) with the decay (a, b, c) = (1, 0, 1) instead of 1/d^2 (d^2 -> 1 + d^2).
    E = np.array([float(r[6]) for r in rows])
    d = np.array([2.0, math.sqrt(5.0)])
    np.testing.assert_allclose(E, 1.0 * (2.0 / d) / (1.0 + d ** 2), rtol=F32_RTOL)
    # Negative control: a comment line after the header is no comment, and the reader says which line.
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z,nx,ny,nz\n# steradian:units \"W\"\n")
    with pytest.raises(MeasureError, match="line 2"):
        pointcsv.read_points(bad)


@pytest.mark.parametrize("argv, needle", [
    (["measure", "intensity", "{s}", "--distance", "1e19", "-o", "{out}"], "float32-safe bound"),
    (["measure", "intensity", "{fog}", "-o", "{out}", "--in-scene"], "scatters (albedo > 0)"),
    (["measure", "irradiance", "{fog}", "--points", "{pts}", "-o", "{out}"], "scatters (albedo > 0)"),
])
def test_cli_refusals_are_one_line(mi_rgb, tmp_path, capsys, argv, needle):
    scene = tmp_path / "s.xml"
    scene.write_text(POINT_XML)
    fog = tmp_path / "fog.xml"
    fog.write_text("""<scene version="3.0.0"><medium type="homogeneous" id="fog"><rgb name="albedo" value="0.5"/>
      <rgb name="sigma_t" value="0.4"/></medium><emitter type="point"><point name="position" x="0" y="0" z="2"/>
      <ref id="fog"/></emitter></scene>""")
    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n")
    out = tmp_path / ("o.csv" if "irradiance" in argv else "o.exr")
    args = [a.format(s=scene, fog=fog, pts=pts, out=out) for a in argv] + ["--no-progress"]
    rc, cap = _cli(args, capsys)
    assert rc == 2 and not out.exists()
    err = cap.err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_an_area_light_alone_is_exact_and_in_its_scene_states_the_unseen_bound(mi_rgb):
    """The panel of scenes/lights/area.xml measured by itself: its one shape cannot shade itself, so every
    direction's intensity is the closed form and its zero spread stands (the notes say why). With
    --in-scene the floor, sphere and cube could block: directions whose rays were never blocked state the
    unseen-occluder bound, so none states 0 where the panel is seen."""
    from steradian import paths, render

    scene = render.load_scene(paths.scene("lights/area.xml"), {})
    alone = farfield.intensity_map(scene, "panel_light", resolution=(12, 8), spp=16, passes=4)
    assert not alone.exact and np.all(alone.stderr == 0)
    assert any("nothing in the scene can block the light" in t for t in alone.notes)
    inside = farfield.intensity_map(scene, "panel_light", resolution=(12, 8), spp=16, passes=4, in_scene=True)
    lit = inside.value[..., 0] > 0
    assert lit.any() and np.all(inside.stderr[..., 0][lit] > 0)
    assert any("saw no blocked shadow ray" in t for t in inside.notes)
