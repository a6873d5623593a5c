"""Luminaire datasheets (steradian.luminaires.datasheet, .export): the figures against the files'
tables and closed forms, and exports that keep what the source file said.

The files are tests/data/luminaires/ (synthetic, with the features of manufacturers' files:
asymmetric with its maximum off the C0/C90 planes, bilateral with absolute photometry, a EULUMDAT
file of symmetry Isym 0; tests/data/luminaires/make_luminaires.py writes them)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from steradian import commands as cli
from steradian.luminaires.datasheet import (datasheet_figures, flux_code, spread_angle, table_flux,
                                            table_symmetry, zonal_flux)
from steradian.luminaires.files import read_photometry

DATA = Path(__file__).parent / "data" / "luminaires"


def scene_of(tmp_path: Path, name: str) -> Path:
    """A scene of one photometric emitter of the file ``name`` (local frame = world frame)."""
    shutil.copy(DATA / name, tmp_path / name)
    xml = tmp_path / (Path(name).stem + ".xml")
    xml.write_text(f'<scene version="3.0.0"><emitter type="photometric" id="lamp">'
                   f'<string name="filename" value="{name}"/></emitter></scene>')
    return xml


def measure(args, capsys) -> tuple[int, str, str]:
    code = cli.main(["measure", "intensity", *map(str, args), "--no-progress"])
    out = capsys.readouterr()
    return code, out.out, out.err


# --- figures against closed forms and the file's table -------------------------------------------

def cos_power_table(s, step=0.5, tilt=0.0):
    """I = 1000 cos^s(gamma - tilt) in the C0 half plane and cos^s(gamma + tilt) in C180 (a lobe tilted
    by ``tilt`` towards C0 in the C0-C180 plane), tabulated every ``step`` degrees."""
    c = np.array([0.0, 90.0, 180.0, 270.0, 360.0])
    g = np.arange(0.0, 180.0 + step / 2, step)
    signed = {0.0: g, 90.0: None, 180.0: -g, 270.0: None, 360.0: g}
    rows = []
    for cc in c:
        a = signed[cc] if signed[cc] is not None else g
        rows.append(1000.0 * np.clip(np.cos(np.radians(a - (tilt if signed[cc] is not None else 0.0))), 0, None) ** s)
    return c, g, np.array(rows)


@pytest.mark.parametrize("s", [2.0, 10.0, 50.0])
def test_beam_and_field_angles_against_the_closed_form(s):
    # I = I0 cos^s: I / I0 = f at gamma = acos(f^(1/s)), so the full angle is 2 acos(f^(1/s)) (RP-16).
    c, g, t = cos_power_table(s)
    for f in (0.5, 0.1):
        want = 2 * math.degrees(math.acos(f ** (1 / s)))
        # linear interpolation between 0.5 degree nodes: error <= h^2 max|I''| / (8 |I'|), < 0.05 degree here
        assert spread_angle(c, g, t, 0.0, f) == pytest.approx(want, abs=0.05)
        assert spread_angle(c, g, t, 90.0, f) == pytest.approx(want, abs=0.05)
    # Negative control: the half angle, or 50 % taken as 1/e, is far from it.
    assert abs(spread_angle(c, g, t, 0.0, 0.5) - math.degrees(math.acos(0.5 ** (1 / s)))) > 5


def test_beam_angle_of_a_tilted_lobe_is_taken_about_its_own_centreline():
    c, g, t = cos_power_table(20.0, tilt=25.0)
    want = 2 * math.degrees(math.acos(0.5 ** (1 / 20)))
    assert spread_angle(c, g, t, 0.0, 0.5) == pytest.approx(want, abs=0.05)


def test_flux_zones_and_code_against_the_closed_form():
    # I = I0 cos(gamma) below the horizontal: flux in the cone to gamma = I0 pi sin^2(gamma); total I0 pi.
    c = np.arange(0.0, 361.0, 30.0)
    g = np.arange(0.0, 180.1, 0.25)
    t = np.tile(np.clip(np.cos(np.radians(g)), 0, None) * 100.0, (len(c), 1))
    assert table_flux(c, g, t) == pytest.approx(100 * math.pi, rel=1e-5)  # trapezoid in cos: exact for cos
    z = zonal_flux(c, g, t, [0.0, 30.0, 60.0, 90.0, 180.0])
    want = [100 * math.pi * (math.sin(math.radians(b)) ** 2 - math.sin(math.radians(a)) ** 2)
            for a, b in ((0, 30), (30, 60), (60, 90))]
    assert z[:3] == pytest.approx(want, rel=1e-5) and z[3] == pytest.approx(0, abs=1e-9)
    code = flux_code(c, g, t, lamp_lumens=100 * math.pi / 0.8)
    # N1..N3: sin^2 of 41.41, 60, 75.52 degrees = 1/4... of (1 - cos)(1 + cos): 43.75, 75, 93.75 %
    assert code["N"] == [44, 75, 94, 100, 80]
    assert code["downward_fraction"] == pytest.approx(1.0)


def test_figures_json_gives_imax_and_its_direction_of_the_files_table(tmp_path, capsys):
    for name in ("asymmetric.ies", "isym0.ldt", "bilateral.ies"):
        ph = read_photometry(DATA / name)
        i, j = np.unravel_index(np.argmax(ph.candela), ph.candela.shape)
        code, out, _ = measure([scene_of(tmp_path, name), "--json"], capsys)
        assert code == 0
        fig = json.loads(out)
        mx = fig["max_intensity"]
        # exact (delta light), at the file's own nodes: float32 rounding of the directions
        assert mx["value"] == pytest.approx(ph.candela[i, j], rel=1e-5)
        assert (mx["c"], mx["gamma"]) == (ph.c_angles[i] % 360, ph.gamma_angles[j])
        assert fig["flux"] == pytest.approx(table_flux(ph.c_angles, ph.gamma_angles, ph.candela), rel=1e-5)
        assert set(fig["beam_angle"]) >= {"C0-C180", "C90-C270"} and len(fig["zonal_lumens"]) == 18
    # the asymmetric file's maximum is off the C0/C90 planes (C315): a C0-C90 diagram alone misses it
    assert (mx["c"], mx["gamma"]) != (0.0, 0.0)
    asym = read_photometry(DATA / "asymmetric.ies")
    assert np.argmax(asym.candela.max(axis=1)) == list(asym.c_angles).index(315.0)


def test_a_cut_off_file_has_no_upward_flux_and_absolute_photometry_no_n5():
    ph = read_photometry(DATA / "bilateral.ies")
    fig = datasheet_figures(ph.c_angles, ph.gamma_angles, ph.candela)
    assert fig["upward_fraction"] == pytest.approx(0.0, abs=1e-12)  # the file stops at 90 degrees, cut off
    assert fig["cie_flux_code"]["N1..N5"][3] == 100 and fig["cie_flux_code"]["N1..N5"][4] is None  # absolute


# --- exports -----------------------------------------------------------------------------------

def test_ies_export_keeps_the_source_keywords_dimensions_and_its_angles(tmp_path, capsys):
    xml = scene_of(tmp_path, "asymmetric.ies")
    code, out, _ = measure([xml, "-o", tmp_path / "out.ies", "--no-diagram"], capsys)
    assert code == 0 and "warning" not in out
    src, back = read_photometry(DATA / "asymmetric.ies"), read_photometry(tmp_path / "out.ies")
    kw = dict(back.metadata["keywords"])
    for key, text in src.metadata["keywords"]:
        assert kw[key] == text, key
    assert kw["MANUFAC"] == "Example Lighting Ltd" and "_FLUX" in kw and "_UNITS" in kw
    assert back.metadata["dimensions_m"] == pytest.approx(src.metadata["dimensions_m"])
    assert back.metadata["input_watts"] == 18
    # the file's own equidistant angles, and its table back to float32 precision
    assert np.array_equal(back.c_angles, src.c_angles) and np.array_equal(back.gamma_angles, src.gamma_angles)
    assert np.abs(back.candela - src.candela).max() <= 1e-5 * src.candela.max()


def test_ldt_export_of_a_ldt_keeps_text_fields_and_sets_dc_dg_and_isym(tmp_path, capsys):
    xml = scene_of(tmp_path, "isym0.ldt")
    assert measure([xml, "-o", tmp_path / "out.ldt", "--no-diagram"], capsys)[0] == 0
    lines = (tmp_path / "out.ldt").read_text().splitlines()
    src = (DATA / "isym0.ldt").read_text().splitlines()
    assert lines[0] == src[0] and lines[8] == src[8] and lines[9] == src[9]  # company, name, number
    assert (lines[2], lines[4], lines[6]) == ("0", "15", "10")  # Isym 0 (asymmetric), Dc, Dg
    assert lines[12] == "220" and lines[14] == "80"  # the luminaire's diameter and height (mm)
    back = read_photometry(tmp_path / "out.ldt")
    ph = read_photometry(DATA / "isym0.ldt")
    assert np.abs(back.candela[:, :19] - ph.candela).max() <= 1e-5 * ph.candela.max()
    # the bilateral IES file exports as Isym 2 (symmetric about C0-C180 within float32)
    xml = scene_of(tmp_path, "bilateral.ies")
    assert measure([xml, "-o", tmp_path / "road.ldt", "--no-diagram"], capsys)[0] == 0
    road = (tmp_path / "road.ldt").read_text().splitlines()
    assert (road[2], road[3], road[4], road[6]) == ("2", "36", "10", "2.5")
    assert road[0] == "Example Roads Inc" and read_photometry(tmp_path / "road.ldt").symmetry == "C0-C180 plane"


def test_table_symmetry_within_its_error_and_its_negative_control():
    c = np.arange(0.0, 360.0, 15.0)
    both = np.outer(1 + 0.3 * np.cos(np.radians(2 * c)), np.ones(5))
    assert table_symmetry(c, both, 1e-9) == 4
    one = np.outer(1 + 0.3 * np.cos(np.radians(c)), np.ones(5))
    assert table_symmetry(c, one, 1e-9) == 2
    turned = np.outer(1 + 0.3 * np.sin(np.radians(c)), np.ones(5))
    assert table_symmetry(c, turned, 1e-9) == 3
    assert table_symmetry(c, np.ones((24, 5)), 1e-9) == 1
    noisy = one + 1e-6 * np.arange(24)[:, None]
    assert table_symmetry(c, noisy, 1e-9) == 0 and table_symmetry(c, noisy, 1e-4) == 2


def test_a_coarse_export_says_how_far_its_integral_is_from_the_flux(tmp_path, capsys):
    xml = scene_of(tmp_path, "asymmetric.ies")
    code, out, _ = measure([xml, "-o", tmp_path / "coarse.ies", "--resolution", "7x13", "--no-diagram"], capsys)
    assert code == 0
    warn = [line for line in out.splitlines() if "warning: the exported table integrates" in line]
    assert len(warn) == 1 and "limit 0.5 %" in warn[0]
    assert "[_WARNING]" in (tmp_path / "coarse.ies").read_text()
    # the source's own angles: the same interpolant, no warning (the negative control of the check)
    code, out, _ = measure([xml, "-o", tmp_path / "fine.ies", "--no-diagram"], capsys)
    assert code == 0 and "warning" not in out and "[_WARNING]" not in (tmp_path / "fine.ies").read_text()


# --- beam and field angles around the whole circle; at most 180 degrees ---------------------------

def test_an_uplights_beam_is_measured_through_the_zenith():
    # I = 1000 cos^s(180 - gamma) in every plane (a beam straight up): its 50 % directions are at
    # gamma = 180 -+ acos(0.5^(1/s)), one in each half plane, so the walk must pass the zenith.
    s = 20.0
    c = np.array([0.0, 90.0, 180.0, 270.0, 360.0])
    g = np.arange(0.0, 180.1, 0.5)
    t = np.tile(1000.0 * np.clip(-np.cos(np.radians(g)), 0, None) ** s, (len(c), 1))
    want = 2 * math.degrees(math.acos(0.5 ** (1 / s)))
    assert spread_angle(c, g, t, 0.0, 0.5) == pytest.approx(want, abs=0.05)  # (same bound as above)
    # negative control: the walk as a line from -180 to 180 (no wrap through the zenith) has no crossing
    # beyond gamma 180 on either side, which gave None


def test_a_field_wider_than_a_half_turn_is_180_and_named():
    # I = 500 (1 + cos gamma): 10 % of the nadir's 1000 at cos gamma = -0.8, gamma = 143.13 deg on each
    # side, an arc of 286.26 deg through the nadir; RP-16's "angle between the two directions" is at most
    # 180, so the figure is 180 and the plane is named; the beam (50 %: gamma 90, arc 180) is itself.
    c = np.array([0.0, 90.0, 180.0, 270.0, 360.0])
    g = np.arange(0.0, 180.1, 0.25)
    t = np.tile(500.0 * (1 + np.cos(np.radians(g))), (len(c), 1))
    from steradian.luminaires.datasheet import spread_arc
    assert spread_arc(c, g, t, 0.0, 0.1) == pytest.approx(2 * math.degrees(math.acos(-0.8)), abs=0.01)
    fig = datasheet_figures(c, g, t)
    assert fig["field_angle"]["C0-C180"] == 180.0 and fig["field_angle"]["wider_than_180"] == ["C0-C180", "C90-C270"]
    assert fig["beam_angle"]["C0-C180"] == pytest.approx(180.0, abs=0.01) and fig["beam_angle"]["wider_than_180"] == []


def test_a_file_dark_beyond_its_gamma_range_crosses_at_its_last_angle():
    # gamma 0..60 only, 100 cd everywhere: the emitter is dark beyond 60, so the 50 % directions are at
    # +-60 deg (a step), an angle of 120 deg; without the dark continuation there is no crossing at all.
    c = np.array([0.0, 360.0])
    g = np.arange(0.0, 60.1, 5.0)
    assert spread_angle(c, g, np.full((2, len(g)), 100.0), 0.0, 0.5) == pytest.approx(120.0)


# --- exports keep relative photometry, store the symmetric planes only ----------------------------

def test_ies_export_of_relative_photometry_keeps_its_lamp_lumens(tmp_path, capsys):
    # asymmetric.ies: relative photometry, 1 lamp of 2000 lm; the export states the same, and a reader's
    # light output ratio (luminaire flux over lamp flux) is the source's.
    xml = scene_of(tmp_path, "asymmetric.ies")
    assert measure([xml, "-o", tmp_path / "rel.ies", "--no-diagram"], capsys)[0] == 0
    tilt = (tmp_path / "rel.ies").read_text().splitlines()
    first = tilt[tilt.index("TILT=NONE") + 1].split()
    assert first[:2] == ["1", "2000"]
    back, src = read_photometry(tmp_path / "rel.ies"), read_photometry(DATA / "asymmetric.ies")
    assert back.lamp_lumens == src.lamp_lumens == 2000
    # absolute photometry stays absolute (lumens -1)
    xml = scene_of(tmp_path, "bilateral.ies")
    assert measure([xml, "-o", tmp_path / "abs.ies", "--no-diagram"], capsys)[0] == 0
    lines = (tmp_path / "abs.ies").read_text().splitlines()
    assert lines[lines.index("TILT=NONE") + 1].split()[:2] == ["1", "-1"]
    assert read_photometry(tmp_path / "abs.ies").lamp_lumens is None


def test_ldt_export_of_relative_photometry_keeps_lamp_flux_and_output_ratio(tmp_path, capsys):
    xml = scene_of(tmp_path, "isym0.ldt")
    assert measure([xml, "-o", tmp_path / "rel.ldt", "--no-diagram"], capsys)[0] == 0
    lines = (tmp_path / "rel.ldt").read_text().splitlines()
    ph = read_photometry(DATA / "isym0.ldt")
    flux = table_flux(ph.c_angles, ph.gamma_angles, ph.candela)
    assert float(lines[28]) == 3000  # the lamp set's flux (line 29), as the source
    assert float(lines[22]) == pytest.approx(100 * flux / 3000, rel=1e-5)  # LORL % (line 23)
    back = read_photometry(tmp_path / "rel.ldt")
    assert back.lamp_lumens == 3000
    assert np.abs(back.candela[:, :19] - ph.candela).max() <= 1e-5 * ph.candela.max()


def test_ies_export_stores_the_horizontal_angles_of_its_symmetry(tmp_path, capsys):
    # bilateral.ies (0..180, symmetric about C0-C180) exports as 0..180 and reads back as that symmetry;
    # asymmetric.ies keeps 0..360 (the negative control).
    for name, want in (("bilateral.ies", ("0", "180", "C0-C180 plane")), ("asymmetric.ies", ("0", "360", "none"))):
        xml = scene_of(tmp_path, name)
        assert measure([xml, "-o", tmp_path / ("x" + name), "--no-diagram"], capsys)[0] == 0
        back = read_photometry(tmp_path / ("x" + name))
        text = (tmp_path / ("x" + name)).read_text().split("TILT=NONE")[1].split()
        nv, nh = int(text[3]), int(text[4])
        h = text[13 + nv:13 + nv + nh]
        assert (h[0], h[-1], back.symmetry) == want


# --- the symmetry test of a Monte Carlo table ----------------------------------------------------

class _MapStub:
    """A measured C-gamma node map as export_text reads it (farfield.IntensityMap's fields)."""

    def __init__(self, c, g, value, stderr, exact=False):
        self.phi, self.theta = np.radians(c), np.radians(g)
        self.value, self.stderr = value.T[..., None], stderr.T[..., None]
        self.nodes, self.exact = True, exact


def test_monte_carlo_symmetry_is_decided_within_the_standard_errors():
    from steradian.luminaires.datasheet import SYMMETRY_ALPHA, symmetry_z
    from steradian.luminaires.export import export_text

    # A table symmetric about the C0-C180 plane (C 0..345 by 15, gamma 0..180 by 10), measured with a
    # relative standard error of 1 % per value: the symmetric table plus N(0, se) noise, fixed seed.
    c, g = np.arange(0.0, 360.0, 15.0), np.arange(0.0, 181.0, 10.0)
    C, G = np.meshgrid(c, g, indexing="ij")
    true = 100 + 80 * np.cos(np.radians(C)) * np.sin(np.radians(G)) ** 2 + 20 * np.cos(np.radians(G))
    se = 0.01 * true
    rng = np.random.default_rng(26)
    noisy = true + se * rng.standard_normal(true.shape)
    # z: the Bonferroni quantile over the 456 values, n P(|N(0,1)| > z) = n erfc(z / sqrt 2) = 1e-3, so a
    # symmetric table is called asymmetric with probability <= 1e-3 (z = 4.73)
    z = symmetry_z(true.size)
    assert SYMMETRY_ALPHA == 1e-3 and true.size * math.erfc(z / math.sqrt(2)) == pytest.approx(1e-3, rel=1e-6)
    text, _ = export_text(".ldt", _MapStub(c, g, noisy, se), "mc", {})
    assert text.splitlines()[2] == "2"
    # slightly asymmetric: the C30..C150 side 10 % brighter at gamma 60..120, 10 standard errors (the
    # allowance is z sqrt(2) = 6.7 of them): Isym 0
    tilted = noisy.copy()
    tilted[(C >= 30) & (C <= 150) & (G >= 60) & (G <= 120)] *= 1.10
    text, _ = export_text(".ldt", _MapStub(c, g, tilted, se), "mc", {})
    assert text.splitlines()[2] == "0"
    # an asymmetry of one standard error is within the error: still Isym 2
    small = noisy.copy()
    small[(C >= 30) & (C <= 150) & (G >= 60) & (G <= 120)] *= 1.01
    assert export_text(".ldt", _MapStub(c, g, small, se), "mc", {})[0].splitlines()[2] == "2"
    # negative control: the same noisy table judged as exact (float32 allowance 1e-5 of the peak): Isym 0
    assert export_text(".ldt", _MapStub(c, g, noisy, se, exact=True), "mc", {})[0].splitlines()[2] == "0"


def test_the_coarse_check_says_in_one_line_when_it_was_skipped(tmp_path, capsys):
    # An area light has no flux() of its own: nothing independent of the table to compare its integral
    # with, so the check is skipped and one line says so (no silent pass); a photometric emitter (which
    # has flux()) gets no such line.
    area = Path(cli.__file__).parent.parent.parent / "scenes" / "lights" / "area.xml"
    code, out, _ = measure([area, "-o", tmp_path / "a.ies", "--resolution", "6x12", "--spp", "2", "--passes", "2",
                            "--no-diagram"], capsys)
    lines = [line for line in out.splitlines() if "coarse-export check was skipped" in line]
    assert code == 0 and len(lines) == 1 and "panel_light" in lines[0] and "measure flux" in lines[0]
    code, out, _ = measure([scene_of(tmp_path, "isym0.ldt"), "-o", tmp_path / "b.ies", "--no-diagram"], capsys)
    assert code == 0 and "skipped" not in out
    # measured in the scene, the emitter's own flux() does not apply (other objects may block or add light)
    code, out, _ = measure([scene_of(tmp_path, "isym0.ldt"), "-o", tmp_path / "c.ies", "--in-scene", "--no-diagram"],
                           capsys)
    lines = [line for line in out.splitlines() if "coarse-export check was skipped" in line]
    assert code == 0 and len(lines) == 1 and "--in-scene" in lines[0]


def test_an_exr_maps_diagram_says_its_poles_and_planes_are_not_measured_there(tmp_path, capsys):
    # An .exr map is at pixel centres (gamma = (i + 1/2) 180/H): its diagram page must not pass the mean
    # of the first pixel row off as the nadir, nor the interpolated half planes as measured ones.
    xml = scene_of(tmp_path, "isym0.ldt")
    code = cli.main(["measure", "intensity", str(xml), "-o", str(tmp_path / "m.exr"), "--grid", "c-gamma",
                     "--resolution", "18x24", "--no-progress"])
    capsys.readouterr()
    page = (tmp_path / "m_polar.html").read_text()
    assert code == 0 and "pixel centres (gamma = (i + 1/2) x 10, C or phi = (j + 1/2) x 15 degrees)" in page
    assert "0 (mean of the first pixel row)" in page and "180 (mean of the last pixel row)" in page
    assert "-o L.ies, -o L.ldt or --json" in page
    # the node measurement's page (-o L.ldt) says it was measured at the nodes, and has no such rows
    assert cli.main(["measure", "intensity", str(xml), "-o", str(tmp_path / "n.ldt"), "--no-progress"]) == 0
    node_page = (tmp_path / "n_polar.html").read_text()
    assert "measured at the table nodes" in node_page and "mean of the first pixel row" not in node_page


def test_ies_export_keeps_the_number_of_lamps(tmp_path, capsys):
    # two lamps of 1000 lm: the export states "2 1000", not "1 2000" (the same lamp flux, as the file said)
    from steradian.luminaires.files import format_ies

    c, g = np.arange(0.0, 361.0, 90.0), np.arange(0.0, 181.0, 10.0)
    table = np.tile(300.0 * np.clip(np.cos(np.radians(g)), 0, None) + 5.0, (len(c), 1))
    (tmp_path / "two.ies").write_text(format_ies(c, g, table, lumens=1000.0, lamps=2, keywords={"MANUFAC": "X"}))
    xml = tmp_path / "two.xml"
    xml.write_text('<scene version="3.0.0"><emitter type="photometric" id="lamp">'
                   '<string name="filename" value="two.ies"/></emitter></scene>')
    assert measure([xml, "-o", tmp_path / "out.ies", "--no-diagram"], capsys)[0] == 0
    lines = (tmp_path / "out.ies").read_text().splitlines()
    first = lines[lines.index("TILT=NONE") + 1].split()
    assert first[:2] == ["2", "1000"] and first[4] == "1"  # and rotationally symmetric: one horizontal angle
    assert read_photometry(tmp_path / "out.ies").lamp_lumens == 2000
