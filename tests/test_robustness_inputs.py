"""Bad input files: one line naming the file and what is wrong, exit 2, never a traceback."""

from __future__ import annotations

import codecs
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from steradian import exr, pointcsv
from steradian.commands import main
from steradian.errors import SteradianError
from steradian.inputfiles import require_regular_file
from steradian.errors import MeasureError

DATA = Path(__file__).parent / "data"
_FAST = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _cli_one_line(capsys, *args) -> str:
    assert main([str(a) for a in args]) == 2
    cap = capsys.readouterr()
    assert cap.err.startswith("steradian: error: ") and cap.err.count("\n") == 1, cap.err
    assert "Traceback" not in cap.err
    return cap.err


@pytest.mark.parametrize("kind, needle", [("dir", "is a directory"), ("fifo", "is a FIFO (named pipe)"),
                                          ("device", "is a character device"), ("missing", "does not exist")])
def test_regular_file_check_names_what_the_path_is(tmp_path, kind, needle):
    p = {"dir": tmp_path, "fifo": tmp_path / "fifo", "device": Path(os.devnull), "missing": tmp_path / "no"}[kind]
    if kind == "fifo":
        os.mkfifo(p)
    with pytest.raises(SteradianError) as e:
        require_regular_file(p, "scene file")
    assert str(e.value) == f"{p}: scene file {needle}" + (", not a regular file" if kind != "missing" else "")


def test_render_of_a_directory_or_a_non_scene_root(tmp_path, capsys):
    err = _cli_one_line(capsys, "render", tmp_path, "-o", tmp_path / "o.exr")
    assert "scene file is a directory" in err and "does not exist" not in err
    bsdf = tmp_path / "b.xml"
    bsdf.write_text('<bsdf version="3.0.0" type="diffuse"/>\n')
    assert "the root element is <bsdf>, not <scene>" in _cli_one_line(capsys, "render", bsdf, "-o", tmp_path / "o.exr")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.xml"]


@pytest.fixture
def good_exr(tmp_path):
    p = tmp_path / "good.exr"
    exr.write(p, {"radiance": np.ones((4, 4, 3), np.float32)}, header={"spp": 4})
    return p


def _exr_with(tmp_path, key, text):
    import OpenEXR

    hdr = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
           "steradian:layers": '{"radiance": "W m^-2 sr^-1"}', "steradian:" + key: text}
    p = tmp_path / f"bad_{key}.exr"
    OpenEXR.File(hdr, {"radiance.R": np.zeros((2, 2), np.float32)}).write(str(p))
    return p


@pytest.mark.parametrize("key, text, needle", [
    ("layers", "{radiance", "header attribute steradian:layers is not valid JSON"),
    ("layers", '["radiance"]', "header steradian:layers must be a JSON object of layer units"),
    ("spp", "1e999", "number 1e999 overflows a float64"),
    ("spp", "9" * 5000, "header attribute steradian:spp is not valid JSON"),
    ("spp", "[" * 50000, "header attribute steradian:spp is not valid JSON"),
])
def test_exr_headers_that_are_not_steradian_json(tmp_path, key, text, needle):
    p = _exr_with(tmp_path, key, text)
    with pytest.raises(SteradianError) as e:
        exr.read(p)
    assert str(e.value).startswith(f"{p}: ") and needle in str(e.value) and "\n" not in str(e.value)


def test_a_truncated_exr_or_a_bad_header_through_compare(tmp_path, good_exr, capsys):
    data = good_exr.read_bytes()
    for n in (len(data) // 2, 20, 0):
        cut = tmp_path / f"cut{n}.exr"
        cut.write_bytes(data[:n])
        err = _cli_one_line(capsys, "compare", good_exr, cut, "-o", tmp_path / "cmp")
        assert f"{cut}: not a readable EXR file" in err, err
    err = _cli_one_line(capsys, "compare", good_exr, _exr_with(tmp_path, "layers", "nope"), "-o", tmp_path / "cmp")
    assert "steradian:layers is not valid JSON" in err
    assert "EXR file is a directory" in _cli_one_line(capsys, "compare", good_exr, tmp_path, "-o", tmp_path / "cmp")


_HEADER = "x,y,z,nx,ny,nz\n"
_ROW = "0.5,1,2,0,0,1\n"


@pytest.mark.parametrize("raw, needle", [
    ((_HEADER + "0,0,0,0,0,1,caf\u00e9\n").replace("nz\n", "nz,note\n").encode("latin-1"),
     "line 2: not UTF-8 text (byte 0xe9)"),
    ((_HEADER + _ROW).encode("utf-16"), "UTF-16 text; save the point file as UTF-8"),
    (bytes(range(256)) * 4, "line 1: binary content (a NUL byte)"),
    ((_HEADER.replace("nz\n", "nz,big\n") + _ROW.replace("1\n", "1,") + "a" * 131073 + "\n").encode(),
     "line 2: not a readable CSV row (a field is longer than 131072 characters)"),
    ("x,y,z,nx,ny,nz,y\n0,0,0,0,0,1,2\n".encode(), "line 1: column 'y' appears twice (fields 2 and 7)"),
    (b"\n \n", "empty file"),
])
def test_point_files_that_are_not_utf8_csv(tmp_path, raw, needle):
    p = tmp_path / "p.csv"
    p.write_bytes(raw)
    with pytest.raises(MeasureError) as e:
        pointcsv.read_points(p)
    assert str(e.value).startswith(str(p)) and needle in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_bom_and_leading_blank_lines_are_accepted(tmp_path):
    p = tmp_path / "p.csv"
    for raw in (codecs.BOM_UTF8 + (_HEADER + _ROW).encode(), ("\n\n \n" + _HEADER + _ROW).encode()):
        p.write_bytes(raw)
        columns, rows, pos, nrm = pointcsv.read_points(p)
        assert columns == list(pointcsv.POINT_COLUMNS) and pos.tolist() == [[0.5, 1, 2]] and nrm.tolist() == [[0, 0, 1]]
    p.write_bytes(("\n\n" + _HEADER + "0,0,0,0,0,0\n").encode())
    with pytest.raises(MeasureError, match="line 4: zero-length normal"):  # line numbers count the blank lines
        pointcsv.read_points(p)


def test_a_point_file_that_is_a_directory_through_measure(tmp_path, capsys):
    err = _cli_one_line(capsys, "measure", "irradiance", DATA / "constant.xml", "--points", tmp_path)
    assert f"{tmp_path}: point file is a directory" in err


@_FAST
@given(st.binary(max_size=300))
def test_any_bytes_give_points_or_one_line(tmp_path, raw):
    p = tmp_path / "p.csv"
    p.write_bytes(raw)
    try:
        pointcsv.read_points(p)
    except MeasureError as e:
        assert "\n" not in str(e) and str(e).startswith(str(p))


_number = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False).map(lambda v: f"{v:.6g}")


@_FAST
@given(st.lists(st.tuples(_number, _number, _number, _number, _number, _number), min_size=1, max_size=5),
       st.booleans(), st.integers(0, 3), st.sampled_from(["\n", "\r\n"]))
def test_generated_point_files_round_trip(tmp_path, points, bom, blanks, newline):
    points = [p for p in points if sum(float(v) ** 2 for v in p[3:]) ** 0.5 >= 1e-12]
    if not points:
        return
    text = newline * blanks + "x,y,z,nx,ny,nz" + newline + "".join(",".join(p) + newline for p in points)
    p = tmp_path / "p.csv"
    p.write_bytes((codecs.BOM_UTF8 if bom else b"") + text.encode())
    _, rows, pos, nrm = pointcsv.read_points(p)
    expected = np.array([[float(v) for v in q] for q in points])
    assert np.array_equal(pos, expected[:, :3]) and np.array_equal(nrm, expected[:, 3:]) and len(rows) == len(points)


# --- measurement options beyond what the estimator does ------------------------------------------

def test_interreflections_beyond_the_estimators_depth_are_refused(tmp_path, capsys):
    from steradian.estimators import MAX_INTERREFLECTIONS

    pts = tmp_path / "p.csv"
    pts.write_text(_HEADER + _ROW)
    scene = Path(__file__).resolve().parents[1] / "scenes" / "lights" / "point.xml"
    err = _cli_one_line(capsys, "measure", "irradiance", scene, "--points", pts, "--no-progress",
                        "--interreflections", MAX_INTERREFLECTIONS + 1)
    assert f"--interreflections {MAX_INTERREFLECTIONS + 1}: must be in [0, {MAX_INTERREFLECTIONS}]" in err
    # control: the largest allowed depth is accepted (the point light's scene has a floor to bounce from)
    assert main(["measure", "irradiance", str(scene), "--points", str(pts), "--no-progress", "--spp", "4",
                 "--interreflections", str(MAX_INTERREFLECTIONS), "-o", str(tmp_path / "e.csv")]) == 0


def test_an_empty_receiver_id_matches_no_shape(tmp_path, capsys):
    # Mitsuba gives a shape without id="..." the id "": '' must not pick an unnamed shape
    scene = Path(__file__).resolve().parents[1] / "scenes" / "lights" / "warnspot.xml"
    err = _cli_one_line(capsys, "measure", "flux", scene, "--receiver", "", "--no-progress")
    assert "shape id '' is empty" in err
    unnamed = tmp_path / "unnamed.xml"
    unnamed.write_text('<scene version="3.0.0"><emitter type="point"><point name="position" x="0" y="0" z="1"/>'
                       '</emitter><shape type="rectangle"/></scene>')
    err = _cli_one_line(capsys, "measure", "flux", unnamed, "--receiver", "", "--no-progress")
    assert "shape id '' is empty" in err


def test_an_output_name_that_is_not_utf8_is_refused_before_the_render(tmp_path, capsys):
    # bytes that are not UTF-8 (b"\xff") arrive as a lone surrogate; OpenEXR refused it after the render
    out = tmp_path / os.fsdecode(b"\xffx.exr")
    err = _cli_one_line(capsys, "render", DATA / "constant.xml", "-o", out, "--spp", 1)
    assert "the name is not UTF-8 text" in err and "-o " in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_negative_coordinate_unquoted_gets_the_quoting_hint(tmp_path, capsys):
    scene = Path(__file__).resolve().parents[1] / "scenes" / "lights" / "point.xml"
    with pytest.raises(SystemExit) as e:  # argparse's usage errors exit from the parser
        main(["measure", "irradiance", str(scene), "--grid", "-3,-3,0", "6,0,0", "0,6,0", "4x4"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1, err
    assert "expected at least one argument" in err and "quote it with a leading space" in err, err
    # the hint works: the same grid with the leading space measures
    assert main(["measure", "irradiance", str(scene), "--grid", " -3,-3,0", "6,0,0", "0,6,0", "4x4",
                 "-o", str(tmp_path / "g.csv"), "--no-progress"]) == 0


@pytest.mark.parametrize("name", ["optimize", "parallel", "update_scene"])
def test_a_define_named_like_a_loader_argument_is_refused(name):
    """mi.load_file takes these as its own keywords: -D optimize=... would switch mesh merging, not set a
    scene parameter. Control: a parameter of another name passes."""
    from steradian.render import SceneError, parse_defines

    with pytest.raises(SceneError, match=f"-D '{name}=1': {name} is an argument of Mitsuba's scene loader"):
        parse_defines([f"{name}=1"])
    assert parse_defines([f"{name}x=1"]) == {f"{name}x": "1"}


def test_a_shape_id_survives_loading_when_its_mesh_shares_a_bsdf():
    """Mitsuba merges meshes that share a BSDF (the occluding plate of the plate room with the walls)
    unless steradian loads with optimize=False; the grid and flux commands find shapes by id."""
    from steradian import backend
    from steradian.render import load_scene
    from steradian.selection import find_shape

    backend.set_variant("llvm_ad_rgb")
    scene = load_scene(Path(__file__).parent.parent / "scenes/validation/cie171_room_plate.xml")
    assert find_shape(scene, "plate").id() == "plate"
    with pytest.raises(Exception, match="'nothere' is not in the scene .*plate"):
        find_shape(scene, "nothere")


@pytest.mark.parametrize("depth, needle", [(-2, "--depth -2: allowed: -1 (unbounded) or a max_depth >= 1"),
                                           (0, "--depth 0: allowed: -1 (unbounded) or a max_depth >= 1")])
def test_a_render_depth_that_renders_nothing_or_is_meaningless_is_refused(tmp_path, capsys, depth, needle):
    # --depth -2 reached Mitsuba's RuntimeError; --depth 0 wrote a black image with exit 0
    err = _cli_one_line(capsys, "render", DATA / "constant.xml", "-o", tmp_path / "d.exr", "--depth", depth)
    assert needle in err, err
    assert list(tmp_path.iterdir()) == []
    # the control: max_depth 1 (the emitters seen directly) renders the environment
    assert main(["render", str(DATA / "constant.xml"), "-o", str(tmp_path / "d.exr"), "--depth", "1",
                 "--spp", "1", "--no-progress"]) == 0
    assert np.allclose(exr.read(tmp_path / "d.exr").layers["radiance"].data, 1.5)

