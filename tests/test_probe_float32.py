"""Irradiance probes next to a point light: float32 positions (steradian.selection.check_delta_light_distance).

A receiver and a light are float32 scene positions: each coordinate rounds by up to |x| 2^-24, so
a probe r from a light at |l| carries a relative error up to 3 * 2^-24 (|p| + |l|) / r in
E = I cos / r^2 (docs/stability.md, "Point light, r -> 0"). The probes refuse points where that
exceeds steradian.selection.POSITION_TOLERANCE (1e-4), and results that overflow float32.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from steradian import probes, selection

SCENE = """<scene version="3.0.0">
  <emitter type="{kind}" id="lamp">{place}<rgb name="intensity" value="1"/></emitter>
  <shape type="rectangle" id="floor"><transform name="to_world"><translate z="-10"/></transform></shape>
</scene>
"""


def scene_text(light, kind="point"):
    """A light of 1 W/sr at ``light``; a spot (warnspot) points down (-z)."""
    x, y, z = light
    place = (f'<point name="position" x="{x}" y="{y}" z="{z}"/>' if kind != "warnspot" else
             f'<transform name="to_world"><lookat origin="{x},{y},{z}" target="{x},{y},{z - 1}" up="0,1,0"/>'
             '</transform>')
    return SCENE.format(kind=kind, place=place)


def scene_at(mi, light, kind="point"):
    return mi.load_string(scene_text(light, kind))


def exact(p, n, light):
    """E = I cos / r^2 in float64 for I = 1 W/sr (the inverse-square cosine law)."""
    d = np.asarray(light, float) - p
    r = np.linalg.norm(d, axis=1)
    return np.einsum("ij,ij->i", d, n) / r ** 3


def test_far_enough_is_measured_within_the_tolerance(mi_rgb):
    """The positive control: at 0.1 m from a light at (1, 2, 3) (allowed from 1.3e-2 m there) the exact
    estimate agrees with the float64 law within the tolerance the refusal promises."""
    light = np.array([1.0, 2.0, 3.0])
    n = np.tile([0.0, 0.0, 1.0], (64, 1))
    d = np.random.default_rng(1).normal(size=(64, 3))
    d[:, 2] = -np.abs(d[:, 2]) - 0.5  # below the light, facing it
    p = light + 0.1 * d / np.linalg.norm(d, axis=1, keepdims=True)
    m = probes.irradiance_probes(scene_at(mi_rgb, light), p, n)
    assert m.exact
    rel = np.abs(m.value[:, 0] / exact(p, n, light) - 1.0)
    assert rel.max() <= selection.POSITION_TOLERANCE, rel.max()


def test_the_refusal_is_needed_closer_in(mi_rgb):
    """The negative control for the refusal: 1e-4 m from the light, unchecked (the estimator itself),
    float32 positions move E by more than the tolerance (the bound there is 1.3e-2)."""
    import mitsuba as mi

    light = np.array([1.0, 2.0, 3.0])
    n = np.tile([0.0, 0.0, 1.0], (256, 1))
    d = np.random.default_rng(2).normal(size=(256, 3))
    d[:, 2] = -np.abs(d[:, 2]) - 0.5
    p = light + 1e-4 * d / np.linalg.norm(d, axis=1, keepdims=True)
    scene = scene_at(mi, light)
    values = probes.irradiance_values(scene, p, n, 1, 0)[:, 0]
    assert np.abs(values / exact(p, n, light) - 1.0).max() > selection.POSITION_TOLERANCE
    with pytest.raises(selection.PositionPrecisionError):
        probes.irradiance_probes(scene, p, n)


def refused_then_measured(tmp_path, capsys, scene_xml, rows, allowed):
    """``measure irradiance`` on the points ``rows`` (CSV lines after the header; the last one the bad
    point, data row 2): exit 2, no output and one stderr line naming the points file, the row, the
    allowed range (``allowed``) and the light; then the first row alone (the control) is measured. Returns
    that row's irradiance (W/m^2)."""
    from steradian import commands as cli

    (tmp_path / "s.xml").write_text(scene_xml)
    pts, out = tmp_path / "points.csv", tmp_path / "o.csv"
    header = "x,y,z,nx,ny,nz\n"
    pts.write_text(header + "".join(r + "\n" for r in rows))
    args = ["measure", "irradiance", str(tmp_path / "s.xml"), "--points", str(pts), "-o", str(out), "--no-progress"]
    rc = cli.main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not out.exists()
    assert len(err) == 1 and str(pts) in err[0] and "point 1 (data row 2)" in err[0], err
    assert f"allowed: {allowed}" in err[0] and "'lamp'" in err[0], err
    pts.write_text(header + rows[0] + "\n")
    assert cli.main(args) == 0
    return float([line for line in out.read_text().splitlines() if not line.startswith("#")][1].split(",")[6])


@pytest.mark.parametrize("kind", ["point", "attenuatedpoint", "warnspot"])
def test_cli_refuses_in_one_line_naming_file_row_and_range(mi_rgb, tmp_path, capsys, kind):
    # row 2: 1e-3 m below the light; the control, row 1, is 1 m away
    value = refused_then_measured(tmp_path, capsys, scene_text((1, 2, 3), kind),
                                  ["1,2,2,0,0,1", "1,2,2.999,0,0,1"], "at least 0.0134 m")
    assert abs(value - 1.0) <= 16 * 2.0 ** -23  # I / r^2 at 1 m, float32


def test_next_to_a_light_at_the_origin_is_refused(mi_rgb):
    """A light at the origin and a probe 1e-25 m from it: the positions are exact (the rounding bound is
    2e-7), but float32 cannot square the offset: Mitsuba's point returned 0 there (its shadow ray has no
    direction), unchecked. Refused below selection.MIN_DISTANCE = 1.5e-17 m, naming the point."""
    import mitsuba as mi

    scene = scene_at(mi, (0.0, 0.0, 0.0))
    p = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1e-25]])
    n = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    assert probes.irradiance_values(scene, p, n, 1, 0)[1, 0] == 0.0  # what the estimator says, unchecked
    with pytest.raises(selection.PositionPrecisionError, match=r"pts.csv: point 1 \(data row 2\).*at least 1.53e-17 m"):
        probes.irradiance_probes(scene, p, n, source="pts.csv")
    m = probes.irradiance_probes(scene, p[:1], n[:1])  # the control: the far point alone
    assert math.isclose(m.value[0, 0], 1.0, rel_tol=16 * 2.0 ** -23)


def test_overflow_is_refused_not_written(mi_rgb):
    """1e30 W/sr at 1e-5 m: positions fine, I / r^2 = 1e40 beyond float32: refused (no inf written)."""
    import mitsuba as mi

    scene = mi.load_string(scene_text((0.0, 0.0, 0.0)).replace('value="1"', 'value="1e30"'))
    p, n = np.array([[0.0, 0.0, -1e-5]]), np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(selection.MeasureError, match=r"point 0 \(data row 1\).*not a finite float32"):
        probes.irradiance_probes(scene, p, n)
    assert math.isclose(probes.irradiance_probes(scene, 1e5 * p, n).value[0, 0], 1e30, rel_tol=1e-6)  # control


@pytest.mark.parametrize("kind", ["point", "attenuatedpoint"])
def test_far_from_the_light_is_refused_in_one_line(mi_rgb, tmp_path, capsys, kind):
    """Beyond 2^63 = 9.2e18 m from a 1 W/sr light float32's 1/r^2 is subnormal: Mitsuba's point returned 0
    from 2e19 m (its r^2 overflows), attenuatedpoint 2 % low at 1e22 m and 0 at 1e25 m, unchecked (the
    first assertion). Refused in one line naming the file, the row and the largest distance allowed; the
    control: 1e18 m from it is measured right (1e-36 W/m^2 within float32's 16 eps)."""
    import mitsuba as mi

    scene = mi.load_string(scene_text((0, 0, 0), kind))
    far = {"point": 2e19, "attenuatedpoint": 1e22}[kind]
    unchecked = probes.irradiance_values(scene, np.array([[0.0, 0.0, -far]]), np.array([[0.0, 0.0, 1.0]]), 1, 0)
    assert abs(unchecked[0, 0] * far ** 2 - 1.0) > 0.01, unchecked  # what the estimator says there
    value = refused_then_measured(tmp_path, capsys, scene_text((0, 0, 0), kind),
                                  ["0,0,-1e18,0,0,1", f"0,0,{-far:g},0,0,1"], "at most 9.22e+18 m")
    assert abs(value * 1e36 - 1.0) <= 16 * 2.0 ** -23
