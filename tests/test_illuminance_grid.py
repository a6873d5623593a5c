"""Illuminance grids (steradian.luminaires.grid, ``measure irradiance --grid``).

Analytic reference: a point light of intensity I at height h over a plane gives
E = I cos(theta) / d^2 = I h / d^3 (inverse-square and cosine laws), exact for the probes
(delta light), so the grid's values and statistics are checked to float32 precision
(relative 1e-5, about 100 ulp of eps32 = 1.19e-7 after the float32 ray set-up). The
jackknife's standard errors are checked against the spread of many simulated grids.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from steradian import commands as cli
from steradian.errors import MeasureError
from steradian.luminaires.grid import (MAX_COUNT, grid_statistics, parse_counts, plane_from_shape,
                                        plane_from_vectors)

I0, H = 2.0, 1.5  # W/sr per channel, m

SCENE = """<scene version="3.0.0">
  <emitter type="point" id="bulb"><point name="position" x="0.3" y="-0.2" z="{h}"/>
    <rgb name="intensity" value="{i}"/></emitter>
  <shape type="rectangle" id="floor">
    <transform name="to_world"><scale x="2" y="1"/><rotate z="1" angle="30"/><translate x="0.5"/></transform>
  </shape>
  <shape type="disk" id="plate"><transform name="to_world"><translate z="-1"/></transform></shape>
</scene>
"""


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "bulb.xml"
    p.write_text(SCENE.format(h=H, i=I0))
    return p


def analytic(points):
    d = points - np.array([0.3, -0.2, H])
    r = np.linalg.norm(d, axis=1)
    return I0 * H / r ** 3


def test_counts_are_capped_with_one_line_naming_the_option():
    assert parse_counts("256x256") == (256, 256)
    for bad, what in (("257x1", f"[1, {MAX_COUNT}]"), ("0x4", "[1, "), ("10x", "NUxNV"), ("1e3x2", "NUxNV")):
        with pytest.raises(MeasureError, match="--grid") as e:
            parse_counts(bad)
        assert what in str(e.value) and "\n" not in str(e.value)


def test_plane_from_vectors_points_at_cell_centres():
    pl = plane_from_vectors([0, 0, 0], [2, 0, 0], [0, 1, 0], (4, 2))
    P, N = pl.points()
    assert np.allclose(P[:4, 0], [0.25, 0.75, 1.25, 1.75]) and np.allclose(P[:4, 1], 0.25)
    assert np.allclose(P[4:, 1], 0.75) and np.allclose(N, [0, 0, 1])
    # the right-hand rule: swapping the edges turns the normal
    assert np.allclose(plane_from_vectors([0, 0, 0], [0, 1, 0], [2, 0, 0], (2, 4)).normal, [0, 0, -1])
    with pytest.raises(MeasureError, match="span no area"):
        plane_from_vectors([0, 0, 0], [1, 0, 0], [2, 0, 0], (2, 2))


def test_plane_from_a_rectangle_of_the_scene(scene_file):
    from steradian import backend, render

    backend.set_variant("llvm_ad_rgb")
    scene = render.load_scene(scene_file, {})
    pl = plane_from_shape(scene, "floor", (3, 3))
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    assert np.allclose(pl.edge_u, [4 * c, 4 * s, 0], atol=1e-6)
    assert np.allclose(pl.edge_v, [-2 * s, 2 * c, 0], atol=1e-6)
    assert np.allclose(pl.origin + 0.5 * (pl.edge_u + pl.edge_v), [0.5, 0, 0], atol=1e-6)
    assert np.allclose(pl.normal, [0, 0, 1])
    with pytest.raises(MeasureError, match="plate: the shape is a Disk"):
        plane_from_shape(scene, "plate", (3, 3))
    with pytest.raises(MeasureError, match="not in the scene"):
        plane_from_shape(scene, "nope", (3, 3))


def test_grid_of_a_point_light_matches_the_inverse_square_cosine_law(scene_file, tmp_path):
    from steradian import backend, render
    from steradian.luminaires.grid import measure_grid

    backend.set_variant("llvm_ad_rgb")
    scene = render.load_scene(scene_file, {})
    pl = plane_from_vectors([-2, -1.5, 0], [4, 0, 0], [0, 3, 0], (16, 12))
    g = measure_grid(scene, pl, spp=4, passes=2)
    want = analytic(pl.points()[0])
    assert g.probes.exact and g.stats.u0_stderr == 0
    assert np.allclose(g.field.ravel(), want, rtol=1e-5, atol=0)
    u0 = want.min() / want.mean()
    assert g.stats.u0 == pytest.approx(u0, rel=1e-5)
    assert g.stats.e_max == pytest.approx(want.max(), rel=1e-5)
    assert g.stats.ud == pytest.approx(want.min() / want.max(), rel=1e-5) and g.stats.ud_stderr == 0
    assert g.stats.ud != pytest.approx(g.stats.u0, rel=1e-2)  # Emin/Emax, not Emin/Eavg
    # Negative control: the inverse-square law without the cosine (E = I / d^2) is another U0.
    r = np.linalg.norm(pl.points()[0] - np.array([0.3, -0.2, H]), axis=1)
    wrong = I0 / r ** 2
    assert abs(wrong.min() / wrong.mean() - g.stats.u0) > 100 * 1e-5 * u0


def _simulate(rng, K, N, common):
    """K passes of N points: a field with one clear minimum, per-point noise and a per-pass
    factor shared by all points (``common``: its relative spread, as a sampled light's flux)."""
    base = np.linspace(1.0, 3.0, N)
    return base * (1 + common * rng.standard_normal((K, 1))) + 0.05 * rng.standard_normal((K, N))


def test_jackknife_standard_errors_match_the_spread_of_repeated_grids():
    rng = np.random.default_rng(1)
    K, N, R = 8, 40, 3000
    est, err = [], []
    for _ in range(R):
        s = grid_statistics(_simulate(rng, K, N, 0.1))
        est.append([s.e_avg, s.u0])
        err.append([s.e_avg_stderr, s.u0_stderr])
    est, err = np.array(est), np.array(err)
    true_sd = est.std(axis=0, ddof=1)
    mean_var = (err ** 2).mean(axis=0)
    # The variance estimates have K - 1 = 7 degrees of freedom (relative sd sqrt(2/7) = 0.53 each, 0.01 over
    # R); the replicates' variance has relative sd sqrt(2/R) = 0.026: 0.15 is over 5 of these combined.
    assert mean_var / true_sd ** 2 == pytest.approx([1, 1], abs=0.15)
    # The shared factor cancels in U0: its spread is far smaller than Emin's relative spread ...
    assert true_sd[1] / est[:, 1].mean() < 0.5 * 0.1
    # ... so propagating Emin's error alone (negative control: no covariance) overstates U0's by far.
    naive = []
    for _ in range(200):
        X = _simulate(rng, K, N, 0.1)
        s = grid_statistics(X)
        naive.append(s.e_min_stderr / s.e_avg)
    assert np.mean(naive) ** 2 / true_sd[1] ** 2 > 4


def test_jackknife_of_eavg_is_the_standard_error_over_passes():
    X = np.random.default_rng(3).random((5, 7))
    s = grid_statistics(X)
    assert s.e_avg_stderr == pytest.approx(X.mean(axis=1).std(ddof=1) / np.sqrt(5), rel=1e-12)
    assert np.isnan(grid_statistics(X[:1]).u0_stderr)
    assert grid_statistics(X, exact=True).u0_stderr == 0


def test_statistics_of_passes_that_agree_exactly_state_the_points_unseen_bounds_not_zero():
    """Passes identical at every point (a control variate whose rays were never blocked): the jackknife
    gives 0, and the statistics state what the points' bounds b allow instead: Emin and Emax move by at
    most max b, Eavg by mean b, U0 = Emin / Eavg and Ud = Emin / Emax by their relative bounds' sum.
    Control: with no bounds given the errors are the jackknife's zeros; a point with a spread keeps its
    jackknife figure for the statistics it sets."""
    field = np.array([1.0, 2.0, 4.0, 5.0])
    X = np.tile(field, (4, 1))
    b = np.array([0.01, 0.02, 0.04, 0.05])
    s = grid_statistics(X, unseen=b)
    e_min, e_avg, e_max = 1.0, 3.0, 5.0
    assert [s.e_min_stderr, s.e_avg_stderr, s.e_max_stderr] == pytest.approx([0.05, 0.03, 0.05], rel=1e-12)
    assert s.u0_stderr == pytest.approx(e_min / e_avg * (0.05 / e_min + 0.03 / e_avg), rel=1e-12)
    assert s.ud_stderr == pytest.approx(e_min / e_max * (0.05 / e_min + 0.05 / e_max), rel=1e-12)
    assert "no shadow ray blocked" in s.method
    plain = grid_statistics(X)
    assert [plain.e_min_stderr, plain.e_avg_stderr, plain.e_max_stderr, plain.u0_stderr] == [0, 0, 0, 0]
    noisy = X.copy()
    noisy[:, 0] += np.array([0.1, -0.1, 0.05, -0.05])  # Emin's point has a spread: its jackknife stands
    s2 = grid_statistics(noisy, unseen=b * np.array([0, 1, 1, 1]))
    assert s2.e_min_stderr == pytest.approx(grid_statistics(noisy).e_min_stderr) and s2.e_min_stderr > 0
    assert s2.e_max_stderr == pytest.approx(0.05, rel=1e-12)


def test_a_grid_under_an_unoccluded_area_light_states_no_zero_error(mi_rgb, tmp_path):
    """measure_grid under a rectangle light and a floor far below: every point's passes agree exactly,
    and every point states |E| min(1, q Omega / Omega_perp) (tests/_unseen.py, compare.analytic's
    solid angles), the statistics their bounds, the notes how many points; nothing states 0."""
    from steradian.compare import analytic as an
    from steradian.luminaires.grid import CalculationPlane, measure_grid

    from _unseen import UNSEEN_RTOL, unseen_error

    mi = mi_rgb
    T = mi.ScalarTransform4f
    scene = mi.load_dict({"type": "scene", "light": {
        "type": "rectangle", "to_world": T().translate([0, 0, 2]).rotate([1, 0, 0], 180).scale(0.5),
        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 10.0}}},
        # a floor 10 m below that blocks nothing: the scene is not the light alone (nothing_can_block)
        "floor": {"type": "rectangle", "to_world": T().translate([0, 0, -10]).scale(100)}})
    plane = CalculationPlane(np.array([-1.0, -1.0, 0.0]), np.array([2.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0]),
                             np.array([0.0, 0.0, 1.0]), 3, 3)
    g = measure_grid(scene, plane, spp=32, passes=4, seed=2)
    P, _ = plane.points()
    corners = [[-0.5, -0.5, 2], [0.5, -0.5, 2], [0.5, 0.5, 2], [-0.5, 0.5, 2]]
    n = np.array([0.0, 0.0, 1.0])
    want = [unseen_error(v, an.solid_angle_polygon(corners, p) / an.projected_solid_angle_polygon(corners, p, n), 32)
            for v, p in zip(g.probes.value[:, 0], P)]
    assert g.probes.stderr[:, 0] == pytest.approx(want, rel=UNSEEN_RTOL) and np.all(g.probes.stderr > 0)
    assert g.field_stderr.ravel() == pytest.approx(want, rel=UNSEEN_RTOL)
    assert g.stats.e_max_stderr == pytest.approx(max(want), rel=UNSEEN_RTOL) and g.stats.e_min_stderr > 0
    assert any("9 point(s) saw no blocked shadow ray in 32 per light" in t for t in g.notes)


def test_cli_grid_writes_csv_map_and_page(scene_file, tmp_path, capsys):
    out = tmp_path / "g" / "bulb.csv"
    assert cli.main(["measure", "irradiance", str(scene_file), "--grid=-2,-1.5,0 4,0,0 0,3,0 8x6",
                     "-o", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "U0 = Emin/Eavg" in text and "W m^-2" in text
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = out.with_suffix(".html").read_text()
    assert "data:image/png;base64," in page and "U0 = Emin/Eavg" in page
    from steradian.pointcsv import read_comments, read_points

    hdr = read_comments(out)
    _, rows, P, _ = read_points(out)
    assert len(rows) == 48
    want = analytic(P)
    assert hdr["grid_u0"] == pytest.approx(want.min() / want.mean(), rel=1e-5)


def test_cli_grid_on_a_shape_photometric(scene_file, tmp_path, capsys):
    out = tmp_path / "f.csv"
    assert cli.main(["measure", "irradiance", str(scene_file), "--grid", "floor", "6x3", "--photometric",
                     "-o", str(out), "--no-progress"]) == 0
    assert " lx" in capsys.readouterr().out
    from steradian.pointcsv import read_comments

    assert read_comments(out)["units"] == "lx"


def test_cli_grid_refuses_too_many_points_and_writes_nothing(scene_file, tmp_path, capsys):
    out = tmp_path / "x.csv"
    assert cli.main(["measure", "irradiance", str(scene_file), "--grid", "floor", "300x3", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--grid counts 300x3" in err and f"[1, {MAX_COUNT}]" in err
    assert not any(tmp_path.glob("x.*"))
    assert cli.main(["measure", "irradiance", str(scene_file), "--grid", "plate", "-o", str(out)]) == 2
    assert "Disk" in capsys.readouterr().err and not any(tmp_path.glob("x.*"))


def test_cli_grid_monte_carlo_has_standard_errors(scene_file, tmp_path, capsys):
    out = tmp_path / "mc.csv"
    # Facing down just above the floor: only light the floor reflects, one interreflection (Monte Carlo).
    assert cli.main(["measure", "irradiance", str(scene_file), "--grid", "0,-0.5,0.01", "0,1,0", "1,0,0", "4x3",
                     "--interreflections", "1", "--spp", "16", "--passes", "4", "-o", str(out),
                     "--no-progress"]) == 0
    from steradian.pointcsv import read_comments

    h = read_comments(out)
    assert not h["exact"] and h["grid_method"].startswith("standard errors: delete-one-pass jackknife")
    assert h["grid_e_min"] <= h["grid_e_avg"] <= h["grid_e_max"]
    assert h["grid_e_min"] > 0 and 0 < h["grid_u0_stderr"] < 0.5 * h["grid_u0"]


def test_a_negative_emin_in_a_shadow_is_flagged(scene_file, tmp_path, capsys):
    from steradian.paths import scene

    # Under an area light with occluders the control variate (closed form minus the sampled blocked part)
    # fluctuates about 0 in full shadow; the smallest of 256 such points lands below 0 (seed 0, deterministic).
    out = tmp_path / "a.csv"
    assert cli.main(["measure", "irradiance", str(scene("lights/area.xml")), "--grid", "floor", "16x16", "-o",
                     str(out), "--no-progress"]) == 0
    from steradian.pointcsv import read_comments

    h = read_comments(out)
    assert h["grid_e_min"] < 0 and any(n.startswith("warning: Emin") for n in h["notes"])
    assert "warning: Emin" in capsys.readouterr().err
    # Negative control: the exact point-light grid (all E > 0) carries no such warning.
    assert cli.main(["measure", "irradiance", str(scene_file), "--grid", "floor", "4x4", "-o", str(tmp_path / "b.csv"),
                     "--no-progress"]) == 0
    h = read_comments(tmp_path / "b.csv")
    assert h["grid_e_min"] > 0 and not any(n.startswith("warning") for n in h.get("notes", []))
    assert "warning" not in capsys.readouterr().err


def test_grid_passes_the_estimator_options_to_the_probes():
    from steradian import backend, render
    from steradian.luminaires.grid import measure_grid
    from steradian.paths import scene

    backend.set_variant("llvm_ad_rgb")
    sc = render.load_scene(scene("lights/area.xml"), {})
    plane = plane_from_shape(sc, "floor", (3, 3))
    cv = measure_grid(sc, plane, spp=16, passes=2)
    area = measure_grid(sc, plane, spp=16, passes=2, light_sampling="area", sampler_type="independent")
    assert "control variate" in cv.probes.method and "independent" in area.probes.method
    assert area.probes.method != cv.probes.method  # negative control: the option is not ignored
    with pytest.raises(MeasureError, match="light_sampling 'nope'"):
        measure_grid(sc, plane, spp=16, passes=2, light_sampling="nope")


@pytest.mark.parametrize("scale, outcome", [('x="0" y="1"', "span no area"), ('x="2" y="1" z="0"', [0, 0, 1]),
                                            ('x="2" y="1" z="-1"', [0, 0, -1])])
def test_a_degenerate_or_mirrored_rectangle_gives_one_line_or_mitsubas_normal(tmp_path, scale, outcome):
    # A rectangle scaled to zero width used to reach numpy's LinAlgError (singular matrix); one scaled
    # to zero along z still spans an area, with the normal Mitsuba gives it; a mirror turns the normal.
    from steradian import backend, render

    backend.set_variant("llvm_ad_rgb")
    p = tmp_path / "flat.xml"
    p.write_text('<scene version="3.0.0"><shape type="rectangle" id="flat"><transform name="to_world">'
                 f'<scale {scale}/></transform></shape></scene>')
    scene = render.load_scene(p, {})
    if isinstance(outcome, str):
        with pytest.raises(MeasureError, match=outcome) as e:
            plane_from_shape(scene, "flat", (8, 8))
        assert "\n" not in str(e.value)
    else:
        assert np.allclose(plane_from_shape(scene, "flat", (8, 8)).normal, outcome)


def test_jackknife_gives_ud_a_standard_error():
    rng = np.random.default_rng(3)
    X = 10 + rng.normal(size=(6, 20))
    s = grid_statistics(X)
    m = X.mean(axis=0)
    assert s.ud == pytest.approx(m.min() / m.max(), rel=1e-12) and 0 < s.ud_stderr < 0.2
    assert np.isnan(grid_statistics(X[:1]).ud_stderr) and grid_statistics(X, exact=True).ud_stderr == 0


def test_luminaire_marks_are_the_lamps_foot_points_and_heights_in_world_coordinates():
    from steradian import backend, render
    from steradian.luminaires.grid import luminaire_marks, plane_from_shape, world_axes
    from steradian.paths import scene

    backend.set_variant("llvm_ad_rgb")
    sc = render.load_scene(scene("luminaires/street_light.xml"), {})
    pl = plane_from_shape(sc, "road", (10, 6))
    (x, _, xlabel, ax_u), (y, _, ylabel, ax_v) = world_axes(pl)
    assert (ax_u, ax_v) == (0, 1) and xlabel.startswith("x") and ylabel.startswith("y")
    assert x[0] == pytest.approx(-13.5, abs=1e-5) and np.all(np.diff(x) > 0)  # cell centres, 3 m apart
    marks = {m["id"]: m for m in luminaire_marks(sc, pl)}
    # the scene's lamps: 8 m above the road at (-15, 0.5) and (15, 0.5) (world), at its edges
    for name, xw in (("lamp_west", -15.0), ("lamp_east", 15.0)):
        m = marks[name]
        assert (m["x"], m["y"], m["height_m"]) == pytest.approx((xw, 0.5, 8.0), abs=1e-5) and m["inside"]
    # the same road with its edges turned (u along -x): the same world coordinates, increasing
    flipped = plane_from_vectors(pl.origin + pl.edge_u, -pl.edge_u, pl.edge_v, (10, 6))
    (xf, flip, _, _), _ = world_axes(flipped)
    assert flip and np.allclose(xf, x)
    turned = {m["id"]: m for m in luminaire_marks(sc, flipped)}
    for name, m in marks.items():
        assert (turned[name]["x"], turned[name]["y"]) == pytest.approx((m["x"], m["y"]), abs=1e-5)
        assert turned[name]["height_m"] == pytest.approx(-8.0, abs=1e-5)  # -edge_u x edge_v faces down
    # Negative control: the plane lifted by 3 m puts the lamps 5 m above it
    lifted = plane_from_vectors(pl.origin + [0, 0, 3.0], pl.edge_u, pl.edge_v, (10, 6))
    assert {m["id"]: m["height_m"] for m in luminaire_marks(sc, lifted)} == pytest.approx(
        {"lamp_west": 5.0, "lamp_east": 5.0})


def test_grid_page_of_a_grey_luminaire_uses_the_plans_variant_and_shows_ud_and_the_lamps(tmp_path, capsys):
    import html as html_lib

    from steradian.paths import scene
    from steradian.pointcsv import read_comments

    out = tmp_path / "road.csv"
    assert cli.main(["measure", "irradiance", str(scene("luminaires/street_light.xml")), "--grid", "road", "10x6",
                     "--photometric", "-o", str(out), "--no-progress"]) == 0
    h = read_comments(out)
    assert "llvm_ad_mono" in json.dumps(h)  # a grey scene: mono, as flux and intensity choose
    page = html_lib.unescape(out.with_suffix(".html").read_text())
    assert "Ud = Emin/Emax" in page and f"{h['grid_ud']:.3f}" in page
    assert "lamp_west" in page and "lamp_east" in page and page.count("data:image/png") == 2  # map, value chart
    assert "Rec.709" not in page and "Rec. 709" not in page


def _relative_error_in_file(path):
    """rms over the CSV's entries of stderr / mean |value|: --target-error's meaning (targeting.relative_error),
    computed here from the written columns."""
    import csv

    rows = [r for r in csv.reader(line for line in path.read_text().splitlines() if not line.startswith("#"))]
    head, body = rows[0], np.array(rows[1:], float)
    value = body[:, [i for i, c in enumerate(head) if c.startswith("irradiance.")]]
    stderr = body[:, [i for i, c in enumerate(head) if c.startswith("irradiance_stderr.")]]
    return float(np.sqrt(np.mean(stderr ** 2)) / np.mean(np.abs(value)))


def test_cli_grid_honours_target_error(scene_file, tmp_path, capsys):
    # A Monte Carlo grid (one interreflection) sized for --target-error as points are: the stated error read
    # back from the written CSV meets the target, and the header records the target's run.
    from steradian.pointcsv import read_comments

    args = ["measure", "irradiance", str(scene_file), "--grid", "0,-0.5,0.01", "0,1,0", "1,0,0", "4x3",
            "--interreflections", "1", "--no-progress"]
    target = 1e-3
    assert cli.main(args + ["--target-error", str(target), "-o", str(tmp_path / "t.csv")]) == 0
    h = read_comments(tmp_path / "t.csv")
    assert h["target"]["target_error"] == target and h["target"]["target_met"]
    assert _relative_error_in_file(tmp_path / "t.csv") <= target
    assert "target error 0.001: achieved" in capsys.readouterr().err
    # Control: the same grid at a small fixed size misses that error, so the check above can fail.
    assert cli.main(args + ["--spp", "8", "--passes", "4", "-o", str(tmp_path / "f.csv")]) == 0
    assert _relative_error_in_file(tmp_path / "f.csv") > target
    assert "target" not in read_comments(tmp_path / "f.csv")
