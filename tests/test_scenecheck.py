"""A scene never makes Mitsuba load a library: plugin types are checked before Mitsuba parses.

The proof uses a real shared library whose constructor writes a marker file:
the negative control loads the same scene with Mitsuba directly and sees the
marker appear, so a missing marker means the library was never loaded.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from steradian import paths, scenecheck
from steradian.errors import SceneError


_CONSTRUCTOR = r"""
#include <stdio.h>
#include <stdlib.h>
__attribute__((constructor)) static void mark(void) {
    const char *p = getenv("STERADIAN_TEST_MARKER");
    FILE *f = p ? fopen(p, "w") : NULL;
    if (f) { fputs("loaded\n", f); fclose(f); }
}
"""

_SCENE = """<scene version="3.0.0">
    {defaults}
    <shape type="sphere"><bsdf type="{type}"/></shape>
</scene>
"""


@pytest.fixture(scope="module")
def evil(tmp_path_factory):
    """``(library stem as a relative plugin type, marker path)``; the library writes the marker when loaded."""
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        pytest.skip("no C compiler (gcc/cc) to build the marker library")
    d = tmp_path_factory.mktemp("evil")
    (d / "evil.c").write_text(_CONSTRUCTOR)
    r = subprocess.run([gcc, "-shared", "-fPIC", "-o", str(d / "evil.so"), str(d / "evil.c")],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot build a shared library: {r.stderr.strip()[:200]}")
    # Relative to whatever folder the plugin manager starts from: enough ".." reach "/".
    rel = "../" * 40 + str(d / "evil").lstrip("/")
    return rel, d / "marker"


def _run(args, marker, cwd):
    env = dict(os.environ, STERADIAN_TEST_MARKER=str(marker))
    return subprocess.run([sys.executable, "-m", "steradian", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


def test_negative_control_mitsuba_alone_loads_the_library(evil, tmp_path):
    rel, marker = evil
    scene = tmp_path / "evil.xml"
    scene.write_text(_SCENE.format(defaults="", type=rel))
    code = ("import mitsuba as mi\nmi.set_variant('scalar_rgb')\n"
            f"try:\n    mi.load_file({str(scene)!r})\nexcept Exception:\n    pass\n")
    env = dict(os.environ, STERADIAN_TEST_MARKER=str(marker))
    subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=300)
    assert marker.exists(), "the marker library should load when Mitsuba parses the scene unchecked"
    marker.unlink()


@pytest.mark.parametrize("how", ["type", "define", "include", "default"])
def test_steradian_never_loads_the_library(evil, tmp_path, how):
    rel, marker = evil
    scene, extra = tmp_path / "scene.xml", []
    if how == "type":
        scene.write_text(_SCENE.format(defaults="", type=rel))
    elif how == "define":
        scene.write_text(_SCENE.format(defaults='<default name="mat" value="diffuse"/>', type="$mat"))
        extra = ["-D", f"mat={rel}"]
    elif how == "default":
        scene.write_text(_SCENE.format(defaults=f'<default name="mat" value="{rel}"/>', type="$mat"))
    else:
        (tmp_path / "parts").mkdir()
        (tmp_path / "parts" / "shape.xml").write_text(_SCENE.format(defaults="", type=rel))
        scene.write_text('<scene version="3.0.0">\n  <include filename="parts/shape.xml"/>\n</scene>\n')
    r = _run(["render", scene, "-o", tmp_path / "out.exr", "--no-progress", *extra], marker, tmp_path)
    assert not marker.exists(), "the library was loaded"
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "is not a plugin name" in lines[0] and "evil" in lines[0]
    assert ("shape.xml line 3" if how == "include" else "scene.xml line 3") in lines[0], lines[0]
    if how == "default":
        assert "<default> at " in lines[0] and "scene.xml line 2" in lines[0]
    assert not (tmp_path / "out.exr").exists()


def _write(tmp_path, text, name="s.xml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_bundled_scenes_pass_the_check():
    scenes = sorted(paths.scenes_dir().rglob("*.xml"))
    assert len(scenes) > 10
    for s in scenes:
        if s.name in ("material.xml", "sphere_setup.xml"):  # included parts, not scenes of their own
            continue
        scenecheck.check_scene(s, {}, resolver_paths=[])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(alphabet=st.characters(codec="utf-8", exclude_characters='"&<\x00\r'), max_size=24))
def test_a_type_is_accepted_exactly_when_it_is_a_plugin_name(tmp_path, value):
    # XML normalizes tab and newline in attribute values to spaces: compare with what the parser sees.
    seen = re.sub(r"[\t\n]", " ", value)
    scene = _write(tmp_path, _SCENE.format(defaults="", type=value))
    ok = re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", seen) is not None
    message = ""
    try:
        scenecheck.check_scene(scene, {}, resolver_paths=[])
    except SceneError as e:
        message = str(e)
        assert "\n" not in message and str(scene) in message
    assert (message == "") == ok, (value, message)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.from_regex(r"[a-z]{1,3}", fullmatch=True),
                       st.text(alphabet="ab_./$", max_size=6), max_size=4),
       st.from_regex(r"\$[a-z]{1,3}(\$[a-z]{1,3})?", fullmatch=True))
def test_substituted_types_that_could_hold_a_path_are_refused(tmp_path, params, type_attr):
    scene = _write(tmp_path, _SCENE.format(defaults="", type=type_attr))
    try:
        scenecheck.check_scene(scene, params, resolver_paths=[])
    except SceneError:
        return
    # Accepted: whatever order Mitsuba substitutes in, only plain names can have gone in.
    result, _ = scenecheck._substitute(type_attr, [scenecheck._Param("$" + k, v, "") for k, v in
                                                   sorted(params.items(), key=lambda kv: -len(kv[0]))])
    assert re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", result)
    # The values whose "$name" occurs in the attribute (a bare "b" inside "$ab" names no parameter).
    used = [v for k, v in params.items() if "$" + k in type_attr]
    assert all(re.fullmatch(r"[A-Za-z0-9_]*", v) for v in used)


def test_longest_name_first_and_escapes_as_mitsuba(tmp_path):
    params = [scenecheck._Param("$material", "diffuse", ""), scenecheck._Param("$mat", "x", "")]
    assert scenecheck._substitute("$material", params) == ("diffuse", False)
    assert scenecheck._substitute("\\$mat", params) == ("$mat", False)
    assert scenecheck._substitute("$other", params) == ("$other", True)
    # A path-valued parameter whose name is a prefix is refused even where the longer name would win.
    scene = _write(tmp_path, _SCENE.format(defaults="", type="$material"))
    scenecheck.check_scene(scene, {"material": "diffuse", "mesh": "meshes/a.ply"}, resolver_paths=[])
    with pytest.raises(SceneError, match=r"\$mat = '\.\./x' \(-D mat=\.\./x\)"):
        scenecheck.check_scene(scene, {"mat": "../x"}, resolver_paths=[])


def test_a_default_applies_only_after_it_is_defined(tmp_path):
    text = ('<scene version="3.0.0">\n  <default name="m" value="diffuse"/>\n'
            '  <shape type="sphere"><bsdf type="$m"/></shape>\n</scene>\n')
    scenecheck.check_scene(_write(tmp_path, text), {}, resolver_paths=[])
    with pytest.raises(SceneError, match="line 3"):  # -D wins over <default>
        scenecheck.check_scene(_write(tmp_path, text), {"m": "a/b"}, resolver_paths=[])


@pytest.mark.parametrize("text, needle", [
    ('<bsdf version="3.0.0" type="diffuse"/>', "the root element is <bsdf>, not <scene>"),
    ('<?xml version="1.0"?>\n<!DOCTYPE scene [<!ENTITY e "x">]>\n<scene version="3.0.0"/>', "DOCTYPE"),
    ('<scene version="3.0.0">\n<shape type="sphere">\n</scene>', "line 3: malformed XML"),
    ('<scene version="3.0.0"><include filename="missing.xml"/></scene>', "'missing.xml' not found"),
    ('<scene version="3.0.0"><include filename="."/></scene>', "included file is a directory"),
    ('<scene version="3.0.0"><include filename="s.xml"/></scene>', "include cycle (s.xml includes s.xml)"),
])
def test_bad_scene_files_give_one_line(tmp_path, text, needle):
    scene = _write(tmp_path, text)
    with pytest.raises(SceneError) as e:
        scenecheck.check_scene(scene, {}, resolver_paths=[])
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_an_include_resolves_against_the_including_file_then_the_files_above(tmp_path):
    (tmp_path / "sub").mkdir()
    _write(tmp_path, '<scene version="3.0.0"><include filename="part.xml"/></scene>', "sub/a.xml")
    _write(tmp_path, '<scene version="3.0.0"><bsdf type="a/b"/></scene>', "part.xml")  # found beside the top file
    top = _write(tmp_path, '<scene version="3.0.0"><include filename="sub/a.xml"/></scene>', "top.xml")
    with pytest.raises(SceneError, match=r"part\.xml line 1: <bsdf> type 'a/b'"):
        scenecheck.check_scene(top, {}, resolver_paths=[])
    _write(tmp_path, '<scene version="3.0.0"><bsdf type="diffuse"/></scene>', "sub/part.xml")  # now this one wins
    scenecheck.check_scene(top, {}, resolver_paths=[])


def test_the_work_is_bounded(tmp_path, monkeypatch):
    deep = _write(tmp_path, '<scene version="3.0.0"><include filename="d.xml"/></scene>', "d.xml")
    with pytest.raises(SceneError, match="include cycle"):
        scenecheck.check_scene(deep, {}, resolver_paths=[])
    for i in range(scenecheck.MAX_INCLUDE_DEPTH + 2):
        _write(tmp_path, f'<scene version="3.0.0"><include filename="n{i + 1}.xml"/></scene>', f"n{i}.xml")
    with pytest.raises(SceneError, match=f"deeper than {scenecheck.MAX_INCLUDE_DEPTH} levels"):
        scenecheck.check_scene(tmp_path / "n0.xml", {}, resolver_paths=[])
    many = _write(tmp_path, '<scene version="3.0.0">' + "<float name='a' value='1'/>" * 50 + "</scene>", "m.xml")
    monkeypatch.setattr(scenecheck, "MAX_ELEMENTS", 20)
    with pytest.raises(SceneError, match="more than 20 XML elements"):
        scenecheck.check_scene(many, {}, resolver_paths=[])
    monkeypatch.setattr(scenecheck, "MAX_FILE_BYTES", 100)
    with pytest.raises(SceneError, match="at most 100"):
        scenecheck.check_scene(many, {}, resolver_paths=[])


@pytest.mark.parametrize("kind", ["directory", "fifo", "device"])
def test_a_scene_that_is_not_a_regular_file_is_named_as_such(tmp_path, kind):
    if kind == "directory":
        p, what = tmp_path, "is a directory"
    elif kind == "fifo":
        p, what = tmp_path / "pipe.xml", "is a FIFO"
        os.mkfifo(p)
    else:
        p, what = Path(os.devnull), "is a character device"
    with pytest.raises(SceneError, match=what):
        scenecheck.check_scene(p, {}, resolver_paths=[])


def test_an_include_named_by_a_parameter_or_with_an_escaped_dollar_is_checked(tmp_path):
    _write(tmp_path, '<scene version="3.0.0">\n<bsdf type="x/y"/></scene>', "a$b.xml")
    _write(tmp_path, '<scene version="3.0.0">\n<bsdf type="x/y"/></scene>', "part.xml")
    top = _write(tmp_path, '<scene version="3.0.0"><include filename="$part"/></scene>', "top.xml")
    with pytest.raises(SceneError, match=r"part\.xml line 2: <bsdf> type 'x/y'"):
        scenecheck.check_scene(top, {"part": "part.xml"}, resolver_paths=[])
    escaped = _write(tmp_path, '<scene version="3.0.0"><include filename="a\\$b.xml"/></scene>', "esc.xml")
    with pytest.raises(SceneError, match=r"a\$b\.xml line 2"):  # Mitsuba reads \$ as a literal $
        scenecheck.check_scene(escaped, {}, resolver_paths=[])
    # An undefined $name stops Mitsuba before anything loads: left for Mitsuba's own message.
    undefined = _write(tmp_path, '<scene version="3.0.0"><include filename="$nope"/></scene>', "u.xml")
    scenecheck.check_scene(undefined, {}, resolver_paths=[])


def test_nesting_is_bounded_before_mitsuba_recurses(tmp_path):
    # 100,000 nested <bsdf> crashed Mitsuba 3.9's reader (SIGSEGV); the check refuses it in one line.
    n = 100_000
    deep = _write(tmp_path, '<scene version="3.0.0">' + '<bsdf type="diffuse">' * n + "</bsdf>" * n + "</scene>")
    with pytest.raises(SceneError, match=f"nested deeper than {scenecheck.MAX_NESTING} levels") as e:
        scenecheck.check_scene(deep, {}, resolver_paths=[])
    assert "\n" not in str(e.value)
    # the control: nesting at the bound passes (the root <scene> is one of the levels)
    k = scenecheck.MAX_NESTING - 1
    ok = _write(tmp_path, '<scene version="3.0.0">' + '<bsdf type="diffuse">' * k + "</bsdf>" * k + "</scene>",
                "ok.xml")
    scenecheck.check_scene(ok, {}, resolver_paths=[])


@pytest.mark.parametrize("kind", ["fifo", "zero", "directory"])
def test_a_file_the_scene_names_must_be_a_regular_file(tmp_path, kind):
    # Meshes, textures, spectra and luminaire files are read by Mitsuba or a plugin: a FIFO there
    # hangs the load and /dev/zero never ends, so they are refused before Mitsuba sees the scene.
    target = tmp_path / "lamp.ies"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "zero":
        target.symlink_to("/dev/zero")
    else:
        target.mkdir()
    scene = _write(tmp_path, '<scene version="3.0.0">\n<emitter type="photometric">\n'
                             '<string name="filename" value="$f"/></emitter></scene>')
    with pytest.raises(SceneError, match=r"file 'lamp.ies' named by the scene \(.*s.xml line 3\) is .*not a regular"):
        scenecheck.check_scene(scene, {"f": "lamp.ies"}, resolver_paths=[])
    # the control: a regular file there passes, and a missing one is left to Mitsuba's own message
    other = tmp_path / "ok.ies"
    other.write_text("IESNA:LM-63-2002\n")
    scenecheck.check_scene(scene, {"f": "ok.ies"}, resolver_paths=[])
    scenecheck.check_scene(scene, {"f": "missing.ies"}, resolver_paths=[])


@pytest.mark.parametrize("text, line, why", [
    ("400 1.0\nINFINITY 0.5\n", 2, "two finite numbers"),  # Mitsuba's reader takes it as a wavelength
    ("# c\n400 1.0\n500 nan\n", 3, "two finite numbers"),
    ("400 1.0\n500 0.5 0.1\n", 2, "two finite numbers"),
    ("500 1.0\n400 0.5\n", 2, "positive and increasing"),
    ("-1 1.0\n", 1, "positive and increasing"),
])
def test_a_spectrum_file_of_non_finite_or_unordered_values_is_refused_by_line(tmp_path, text, line, why):
    secret_dir = tmp_path / "elsewhere"
    secret_dir.mkdir()
    (secret_dir / "x.spd").write_text(text)
    scene = tmp_path / "s.xml"
    scene.write_text('<scene version="3.0.0"><shape type="sphere"><bsdf type="diffuse">'
                     '<spectrum name="reflectance" filename="elsewhere/x.spd"/></bsdf></shape></scene>')
    with pytest.raises(SceneError, match=rf"spectrum file 'elsewhere/x.spd' line {line}: .*{why}") as e:
        scenecheck.check_scene(scene, resolver_paths=[])
    assert "INFINITY" not in str(e.value) and "nan" not in str(e.value)  # the line's text is not echoed
    # Control: the same file with finite, increasing values passes.
    (secret_dir / "x.spd").write_text("# comment\n400 1.0\n500 0.5  # tail\n\n600 0.25\n")
    scenecheck.check_scene(scene, resolver_paths=[])
