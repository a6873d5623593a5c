"""Lighting charts (steradian.luminaires.charts) and the pages that carry them: the polar
candela diagram of ``measure intensity``, the grid page of ``measure irradiance --grid``, both
opened at a 1280 px window in headless Chromium where one is installed."""

from __future__ import annotations

import html
import re
from pathlib import Path

import numpy as np
import pytest

from steradian import commands as cli
from steradian.figures import figure_png
from steradian.luminaires.charts import plane_profiles, polar_intensity_figure
from steradian.paths import scene

DESK = str(scene("luminaires/desk_lamp.xml"))


def _table():
    c = np.arange(0, 361, 15.0)
    g = np.arange(0, 181, 10.0)
    # I(C, gamma) = 100 + 50 cos C + 20 sin C (cd): C0 150, C90 120, C180 50, C270 80 at every gamma
    t = 100 + 50 * np.cos(np.radians(c))[:, None] + 20 * np.sin(np.radians(c))[:, None] + 0 * g
    return c, g, t


def test_plane_profiles_are_the_four_half_planes():
    c, g, t = _table()
    p = plane_profiles(c, g, t)
    assert {k: float(v[0]) for k, v in p.items()} == pytest.approx({"C0": 150, "C90": 120, "C180": 50, "C270": 80})
    # Negative control: the same table turned by 90 degrees in C reads C270's 80 cd at C0.
    turned = np.roll(t[:-1], 6, axis=0)
    assert plane_profiles(c, g, np.vstack([turned, turned[:1]]))["C0"][0] == pytest.approx(80)


def test_polar_diagram_draws_c0_right_and_c180_left_with_nadir_down():
    c, g, t = _table()
    fig = polar_intensity_figure(g, plane_profiles(c, g, t), "cd")
    ax = fig.axes[0]
    assert ax.get_theta_offset() == pytest.approx(1.5 * np.pi) and ax.get_theta_direction() == 1  # 0 at the bottom
    line = ax.get_lines()[0]
    theta, r = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert np.allclose(r[theta > 1e-9], 150) and np.allclose(r[theta < -1e-9], 50)  # right: C0, left: C180
    assert "C0-C180" in [t.get_text() for t in ax.get_legend().get_texts()]
    figure_png(fig)


def test_measure_intensity_writes_the_polar_diagram(tmp_path, capsys):
    out = tmp_path / "lamp.ies"
    assert cli.main(["measure", "intensity", DESK, "--emitter", "lamp", "--resolution", "18x36", "-o", str(out),
                     "--no-progress"]) == 0
    png, page = tmp_path / "lamp_polar.png", tmp_path / "lamp_polar.html"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = html.unescape(page.read_text())
    assert "data:image/png;base64," in text and "cd" in text
    # The table's gamma = 0 row: the desk lamp's 400 cd at nadir, measured there (the file's own nodes).
    first = re.search(r"<tr><td[^>]*>0</td><td[^>]*>([0-9.e+]+)</td>", text)
    assert first and float(first.group(1)) == pytest.approx(400, rel=1e-5)
    out2 = tmp_path / "quiet.exr"
    assert cli.main(["measure", "intensity", DESK, "--emitter", "lamp", "--resolution", "9x18", "-o", str(out2),
                     "--no-progress", "--no-diagram"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lamp.ies", "lamp_polar.html", "lamp_polar.png",
                                                          "quiet.exr"]


DATA = Path(__file__).parent / "data" / "luminaires"


def test_datasheet_page_labels_the_halves_names_the_luminaire_and_tabulates_the_files_angles(tmp_path, capsys):
    from test_datasheet import scene_of

    from steradian.luminaires.charts import polar_intensity_figure
    from steradian.luminaires.files import read_photometry

    xml = scene_of(tmp_path, "asymmetric.ies")
    assert cli.main(["measure", "intensity", str(xml), "-o", str(tmp_path / "a.ies"), "--no-progress"]) == 0
    text = html.unescape((tmp_path / "a_polar.html").read_text())
    assert "Example Lighting Ltd Asym 600" in text and "lm" in text.split("</h1>")[0]
    assert "maximum intensity" in text and "at C315, gamma 55°" in text and "CIE flux code" in text
    head = re.search(r"<tr><th[^>]*>gamma \(deg\)</th>(.*?)</tr>", text).group(1)
    assert re.findall(r">(C\d+)<", head) == ["C0", "C90", "C180", "C270"]
    ph = read_photometry(DATA / "asymmetric.ies")
    rows = re.findall(r"<tr><td[^>]*>([0-9.]+)</td><td[^>]*>([0-9.e+]+)</td><td[^>]*>([0-9.e+]+)</td>", text)
    gammas = [float(r[0]) for r in rows if float(r[0]) <= 180]
    assert gammas[:37] == list(ph.gamma_angles)  # the file's own angles, nadir first
    k90 = list(ph.c_angles).index(90.0)
    assert float(rows[0][1]) == pytest.approx(ph.candela[0, 0], rel=1e-5)  # C0 at gamma = 0
    assert float(rows[4][2]) == pytest.approx(ph.candela[k90, 4], rel=1e-5)  # C90 at gamma = 20
    # the figure: both halves named, radial labels with the unit and the cd/klm scale, between the spokes
    c, g, t = _table()
    fig = polar_intensity_figure(g, plane_profiles(c, g, t), "cd", "x", per_klm=0.5)
    ax = fig.axes[0]
    words = [x.get_text() for x in ax.texts]
    assert any("C0 / C90" in w for w in words) and any("C180 / C270" in w for w in words)
    fig.canvas.draw()
    labels = [x.get_text() for x in ax.get_yticklabels() if x.get_text()]
    assert labels and all(" cd" in x and "cd/klm" in x for x in labels)
    assert ax.get_rlabel_position() % 30 != 0  # not on a spoke


def test_lighting_pages_fit_a_1280_px_window(tmp_path):
    from test_reports_browser import BROWSER, WINDOW, layout_check

    if BROWSER is None:  # fail, not skip: `make setup` installs the browser (a skip would never check the pages)
        pytest.fail("no headless Chromium installed; `make setup` (`make chromium`) installs it on Debian as root")
    assert cli.main(["measure", "intensity", DESK, "--emitter", "lamp", "--resolution", "18x36",
                     "-o", str(tmp_path / "l.ies"), "--no-progress"]) == 0
    assert cli.main(["measure", "irradiance", DESK, "--grid", "desk", "24x16", "--photometric",
                     "-o", str(tmp_path / "g.csv"), "--no-progress"]) == 0
    from test_datasheet import scene_of

    xml = scene_of(tmp_path, "asymmetric.ies")
    assert cli.main(["measure", "intensity", str(xml), "-o", str(tmp_path / "a.ldt"), "--no-progress"]) == 0
    assert cli.main(["measure", "irradiance", str(scene("luminaires/street_light.xml")), "--grid", "road", "30x8",
                     "--photometric", "-o", str(tmp_path / "road.csv"), "--no-progress"]) == 0
    for page in (tmp_path / "l_polar.html", tmp_path / "g.html", tmp_path / "a_polar.html", tmp_path / "road.html"):
        record = layout_check(page)
        assert record["viewport"] <= WINDOW[0]
        assert record["wide"] == [] and record["page"] <= record["viewport"], (page.name, record)
        assert record["broken"] == [], (page.name, record)
