"""Property-based checks of the hostile-input classes (few examples each, in-process, seconds):

- special files (a FIFO, a link to /dev/zero or /dev/urandom, a directory, a link to one) wherever an
  input names a file: the one reader (steradian.inputfiles.read_bounded) and every kind of file a
  scene references (include, mesh, texture, spectrum, luminaire file), refused in one line naming
  the file, without blocking or reading without end;
- foreign text never echoed: a file a scene references that Mitsuba fails to parse (a spectrum
  file, a PLY header) does not come back in the message (steradian.render.foreign_text_elided);
- bad command-line values: one line, exit 2, no traceback, nothing written.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from steradian import render, scenecheck
from steradian.commands import main
from steradian.errors import SceneError, SteradianError
from steradian.inputfiles import read_bounded

from _cli_checks import one_line, temp_files

DATA = Path(__file__).parent / "data"
SCENE = DATA / "constant.xml"
FEW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

KINDS = ["fifo", "dev_zero", "dev_urandom", "directory", "link_to_directory", "link_to_fifo"]


def _special(folder: Path, name: str, kind: str) -> Path:
    """``folder/name`` made into a special file of ``kind``."""
    target = folder / name
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "dev_zero":
        target.symlink_to("/dev/zero")
    elif kind == "dev_urandom":
        target.symlink_to("/dev/urandom")
    elif kind == "directory":
        target.mkdir()
    elif kind == "link_to_directory":
        (folder / "somewhere").mkdir()
        target.symlink_to(folder / "somewhere")
    else:  # a link to a FIFO: the check follows links, as open() would
        os.mkfifo(folder / "pipe")
        target.symlink_to(folder / "pipe")
    return target


@pytest.fixture
def bounded():
    """A blocked open or an endless read fails the test instead of hanging the suite."""
    def stop(*_):
        raise AssertionError("blocked or read without end")
    old = signal.signal(signal.SIGALRM, stop)
    signal.alarm(30)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@FEW
@given(kind=st.sampled_from(KINDS), bound=st.integers(min_value=0, max_value=1 << 30))
def test_read_bounded_refuses_every_special_file(tmp_path_factory, bounded, kind, bound):
    path = _special(tmp_path_factory.mktemp("special"), "input.ies", kind)
    with pytest.raises(SteradianError, match="not a regular file") as e:
        read_bounded(path, "luminaire file", bound)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


#: Every way a scene names a file, with ``$f`` for the file: an include, a mesh, a bitmap texture, a
#: spectrum file and a luminaire file.
REFERENCES = {
    "include": '<include filename="$f"/>',
    "mesh": '<shape type="ply"><string name="filename" value="$f"/></shape>',
    "texture": '<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">'
               '<string name="filename" value="$f"/></texture></bsdf></shape>',
    "spectrum": '<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" filename="$f"/></bsdf>'
                '</shape>',
    "luminaire": '<emitter type="photometric"><string name="filename" value="$f"/></emitter>',
}


@FEW
@given(kind=st.sampled_from(KINDS), reference=st.sampled_from(sorted(REFERENCES)))
def test_every_file_a_scene_names_must_be_a_regular_file(tmp_path_factory, bounded, kind, reference):
    folder = tmp_path_factory.mktemp("scene")
    _special(folder, "data.bin", kind)
    scene = folder / "s.xml"
    scene.write_text(f'<scene version="3.0.0">\n{REFERENCES[reference]}\n</scene>')
    with pytest.raises(SceneError, match="data.bin.*not a regular file") as e:
        scenecheck.check_scene(scene, {"f": "data.bin"}, resolver_paths=[])
    assert "\n" not in str(e.value)


# Not a number a parser reads: "INFINITY" is a float to Mitsuba's spectrum reader (an example the
# property once drew), and the line would then load instead of failing.
_SECRET = st.text(alphabet="abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_", min_size=8,
                  max_size=24).filter(lambda s: not s.lower().startswith(("inf", "nan")))

#: A file Mitsuba parses that a scene names, written with ``secret`` where Mitsuba fails to read it,
#: and the element naming it.
FOREIGN = {
    "spectrum": ("x.spd", "400 1.0\n{secret} 0.5\n",
                 '<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" filename="x.spd"/>'
                 '</bsdf></shape>', "llvm_ad_spectral"),
    "ply": ("x.ply", "ply\nformat ascii 1.0\n{secret}\nend_header\n",
            '<shape type="ply"><string name="filename" value="x.ply"/></shape>', "llvm_ad_rgb"),
}


@FEW
@given(secret=_SECRET, kind=st.sampled_from(sorted(FOREIGN)))
def test_a_file_mitsuba_fails_to_read_is_not_echoed(tmp_path_factory, secret, kind):
    import steradian

    name, text, element, variant = FOREIGN[kind]
    folder = tmp_path_factory.mktemp("echo")
    secrets = folder / "elsewhere"  # outside the scene's folder, as a scene may name ../secret/x
    secrets.mkdir()
    (secrets / name).write_text(text.format(secret=secret))
    scene_dir = folder / "scene"
    scene_dir.mkdir()
    scene = scene_dir / "s.xml"
    scene.write_text('<scene version="3.0.0">' + element.replace(name, f"../elsewhere/{name}") + "</scene>")
    steradian.set_variant(variant)
    with pytest.raises(SceneError) as e:
        render.load_scene(scene)
    msg = str(e.value)
    assert secret not in msg and "\n" not in msg, msg
    assert name in msg  # the message still names the file


def test_the_elision_keeps_the_scenes_own_text(tmp_path):
    """The control of the elision: quoted text from the scene (a type, a file name) stays, quoted text
    from elsewhere goes."""
    scene = tmp_path / "s.xml"
    scene.write_text('<scene version="3.0.0"><shape type="ply"><string name="filename" value="m.ply"/></shape>'
                     '</scene>')
    (tmp_path / "m.ply").write_text("ply\n")
    checked = scenecheck.check_scene(scene, {}, resolver_paths=[])
    msg = 'type "ply": file "m.ply": unknown token "hunter2"'
    assert render.foreign_text_elided(msg, checked) == f'type "ply": file "m.ply": unknown token {render.ELIDED}'


_WORDS = st.text(alphabet="abcxyz_!%", min_size=1, max_size=8)
_HUGE = st.integers(min_value=2**64, max_value=2**80).map(str)
#: Per option, values it must refuse (argparse's or steradian's one line, exit 2).
BAD = {
    "--spp": st.one_of(_WORDS, st.integers(max_value=0).map(str), _HUGE),
    "--passes": st.one_of(_WORDS, st.integers(max_value=0).map(str), st.just(str(2**20 + 1))),
    "--seed": st.one_of(_WORDS, st.integers(max_value=-1).map(str), _HUGE),
    "--exposure": st.one_of(_WORDS, st.sampled_from(["nan", "inf", "-inf", "1e400", "1001"])),
    "--max-seconds": st.one_of(_WORDS, st.sampled_from(["0", "-1", "nan", "inf", "1e9"])),
    "--target-error": st.one_of(_WORDS, st.sampled_from(["0", "1", "-0.1", "nan", "1e-9"])),
    "--depth": st.one_of(_WORDS, st.sampled_from(["-2", "0", "-100"])),
    "--sampler-type": _WORDS,
}


#: measure flux takes the sampling and model options but no preview: its own bad values (--depth 0 is
#: a valid number of interreflections there).
BAD_MEASURE = {**{k: v for k, v in BAD.items() if k not in ("--exposure", "--sampler-type", "--depth")},
               "--depth": st.one_of(_WORDS, st.sampled_from(["-1", "65", "-100"])),
               "--resolution": st.one_of(_WORDS, st.sampled_from(["0x10", "10x0", "-5x5", "1e9x2"]))}


@settings(max_examples=24, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_bad_command_line_value_is_one_line_and_exit_2(tmp_path, capsys, data):
    command = data.draw(st.sampled_from(["render", "measure flux"]))
    bad = BAD if command == "render" else BAD_MEASURE
    option = data.draw(st.sampled_from(sorted(bad)))
    value = data.draw(bad[option])
    out = tmp_path / "r.exr"
    args = (["render", str(SCENE), "-o", str(out)] if command == "render"
            else ["measure", "flux", str(DATA / "unshadowed.xml")])
    try:
        rc = main(args + ["--no-progress", f"{option}={value}"])
    except SystemExit as e:  # argparse's refusal: the parser's one line, exit 2
        rc = e.code
    assert rc == 2, (command, option, value)
    err = one_line(capsys)
    assert option in err or "argument" in err, err
    assert not out.exists() and not out.with_suffix(".png").exists() and temp_files(tmp_path) == []
