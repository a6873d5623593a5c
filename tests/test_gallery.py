"""steradian gallery: every bundled scene rendered small on one self-contained page."""

from __future__ import annotations

import base64
import re

import pytest

from steradian import commands as cli
from steradian.compare import gallery
from steradian.paths import scenes_dir


def test_bundled_scenes_are_every_scene_but_no_mesh():
    names = {p.relative_to(scenes_dir()).as_posix() for p in gallery.bundled_scenes()}
    assert {"lights/warnspot.xml", "demo/glass.xml", "validation/point_plane.xml"} <= names
    assert not any("meshes/" in n for n in names)


def test_description_is_the_first_comment_collapsed_and_bounded():
    text = "<scene>\n  <!-- Two  lines\n     of text. -->\n <!-- second --></scene>"
    assert gallery.scene_description(text) == "Two lines of text."
    assert gallery.scene_description("<scene/>") == ""
    long = gallery.scene_description("<!-- " + "word " * 200 + "-->")
    assert len(long) == 400 and long.endswith("...")


def test_small_params_only_set_what_the_scene_declares():
    assert gallery.small_params({"res": "256", "spp": "64"}, 32, 4) == {"res": "32", "spp": "4"}
    # width and height keep the aspect ratio (showcase.xml is 480 x 320)
    assert gallery.small_params({"width": "480", "height": "320"}, 48, 4) == {"width": "48", "height": "32"}
    assert gallery.small_params({"h": "2"}, 32, 4) == {}


def test_gallery_command_writes_one_page_with_name_description_and_command(tmp_path, capsys):
    out = tmp_path / "g"
    assert cli.main(["gallery", "-o", str(out), "--size", "16", "--spp", "2",
                     "--scenes", "lights/warnspot,shading/material,validation/point_plane"]) == 0
    printed = capsys.readouterr().out
    assert "1 of 3 scenes rendered" in printed and "lights/warnspot.xml" in printed
    html = (out / "index.html").read_text()
    srcs = re.findall(r"<img [^>]*src='([^']*)'", html)
    assert len(srcs) == 1 and srcs[0].startswith("data:image/png;base64,")  # self-contained
    assert base64.b64decode(srcs[0].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Three Warn spot lights" in html  # the scene's own first comment
    assert "steradian render scenes/lights/warnspot.xml --exposure auto" in html
    assert "shading/material.xml" in html and "validation/point_plane.xml" in html  # listed, no picture
    assert (out / "report.md").is_file()


@pytest.mark.parametrize("args, message", [
    (["--scenes", "lights/nosuch"], "--scenes lights/nosuch: no such bundled scene"),
    (["--size", "0"], "--size 0: must be in [1, 512]"),
    (["--spp", "5000"], "--spp 5000: must be in [1, 1024]"),
    (["--workers", "300"], "--workers 300: allowed range 1 to 256"),
])
def test_gallery_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, args, message):
    out = tmp_path / "g"
    assert cli.main(["gallery", "-o", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()
