"""`steradian render` with outputs that cannot be written, bad seeds and variants.

Every case: exit 2, exactly one stderr line, no traceback, no temporary file
left, and outputs of an earlier run byte-identical.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from steradian import backend, outputs
from steradian.commands import main

from _cli_checks import one_line, temp_files

DATA = Path(__file__).parent / "data"
SCENE = DATA / "constant.xml"


def run_cli(*args):
    return main([str(a) for a in args] + ["--no-progress"] * (args[0] == "render"))




@pytest.fixture
def earlier(tmp_path, capsys):
    """A finished render (EXR + PNG) and the bytes of both."""
    out = tmp_path / "keep.exr"
    assert run_cli("render", SCENE, "-o", out, "--spp", 1) == 0
    capsys.readouterr()
    return out, {p: p.read_bytes() for p in (out, out.with_suffix(".png"))}


def _unchanged(files: dict[Path, bytes]) -> None:
    for p, data in files.items():
        assert p.read_bytes() == data, f"{p} changed"
    assert temp_files(next(iter(files)).parent) == []


def test_output_problems_are_found_before_the_render(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir.exr").mkdir()
    cases = [(tmp_path / "dir.exr", "is a directory"),
             (tmp_path / "file" / "x.exr", "file is a file, not a folder"),
             (tmp_path / ("n" * 300 + ".exr"), "longer than 255 bytes")]
    if Path("/proc/self").is_dir():  # procfs refuses new folders even to root
        cases.append((Path("/proc/steradian-test/x.exr"), "cannot create the folder /proc/steradian-test"))
    for out, needle in cases:
        assert run_cli("render", SCENE, "-o", out) == 2
        err = one_line(capsys)
        assert f"-o {out}" in err and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.exr", "file"]


def test_a_read_only_folder_is_refused_before_the_render(tmp_path, capsys):
    # Root ignores the mode bits, so as root (the project's CI machines) the folder is made read-only
    # by a read-only bind mount in a private mount namespace (unshare -m), where even root cannot
    # write; otherwise by its mode. Either way the refusal comes before the render, and nothing is written.
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0:
        ro.chmod(0o555)
        try:
            assert run_cli("render", SCENE, "-o", ro / "x.exr") == 2
            assert "permission denied" in one_line(capsys)
        finally:
            ro.chmod(0o755)
    else:
        cmd = (f"mount --bind -o ro {ro} {ro} && exec {sys.executable} -m steradian render {SCENE} "
               f"-o {ro / 'x.exr'}")
        r = subprocess.run(["unshare", "-m", "sh", "-c", cmd], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        err = r.stderr.strip()
        assert "\n" not in err and "read-only file system" in err and f"-o {ro / 'x.exr'}" in err, err
    assert list(ro.iterdir()) == []


def test_a_directory_at_the_preview_path_keeps_the_earlier_pair(earlier, capsys):
    out, files = earlier
    png = out.with_suffix(".png")
    png.unlink()
    png.mkdir()
    del files[png]
    assert run_cli("render", SCENE, "-o", out, "-D", "radiance=2") == 2
    assert f"-o {png}: is a directory" in one_line(capsys)
    _unchanged(files)


def test_a_failing_preview_writes_neither_file(earlier, capsys, monkeypatch):
    out, files = earlier
    real = Path.write_bytes

    def disk_full(path, data):
        if path.suffix != ".png":
            return real(path, data)
        real(path, b"partial")  # the preview's write fails half-way
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_bytes", disk_full)
    assert run_cli("render", SCENE, "-o", out, "-D", "radiance=2") == 2
    err = one_line(capsys)
    assert str(out.with_suffix(".png")) in err and "no space left on device" in err, err
    _unchanged(files)


def test_an_exposure_beyond_float_range_is_refused_up_front(earlier, capsys):
    out, files = earlier
    assert run_cli("render", SCENE, "-o", out, "--exposure", 1100) == 2
    assert "--exposure 1100.0: must be within +-1000 stops" in one_line(capsys)
    _unchanged(files)


def test_a_249_character_name_gets_a_short_temporary_name(tmp_path, capsys):
    out = tmp_path / ("r" * 245 + ".exr")
    assert len(out.name) == 249
    assert run_cli("render", SCENE, "-o", out, "--spp", 1) == 0
    assert out.is_file() and out.with_suffix(".png").is_file() and temp_files(tmp_path) == []
    assert len(outputs._temp_affixes(out)[0]) <= outputs.TEMP_STEM_BYTES + 2


@pytest.mark.skipif(not hasattr(os, "fork") or sys.platform == "darwin", reason="RLIMIT_FSIZE in a child process")
def test_a_file_size_limit_mid_write_is_one_line_and_keeps_the_earlier_pair(earlier):
    import resource

    out, files = earlier
    # Far below the size of either file: the write fails inside OpenEXR or matplotlib (EFBIG).
    limit = 64

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    r = subprocess.run([sys.executable, "-m", "steradian", "render", str(SCENE), "-o", str(out), "-D", "radiance=2",
                        "--no-progress"], capture_output=True, text=True, preexec_fn=cap, timeout=300)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and "file too large" in r.stderr.lower(), r.stderr
    _unchanged(files)


def test_an_output_set_renames_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with pytest.raises(RuntimeError):
        with outputs.output_set():
            with outputs.atomic_path(a) as tmp:
                Path(tmp).write_text("new a")
            assert a.read_text() == "old a"  # not before the set ends
            raise RuntimeError("later step fails")
    assert a.read_text() == "old a" and not b.exists() and temp_files(tmp_path) == []
    umask = os.umask(0o027)
    try:
        with outputs.output_set():
            for p in (a, b):
                with outputs.atomic_path(p) as tmp:
                    Path(tmp).write_text("new")
    finally:
        os.umask(umask)
    assert a.read_text() == b.read_text() == "new"
    assert (a.stat().st_mode & 0o777) == (b.stat().st_mode & 0o777) == 0o640


def test_sigterm_inside_an_output_set_removes_the_temporary_files(tmp_path):
    out = tmp_path / "x.exr"
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(outputs.Terminated):
        with outputs.output_set():
            with outputs.atomic_path(out) as tmp:
                Path(tmp).write_text("half")
            os.kill(os.getpid(), signal.SIGTERM)
    assert not out.exists() and temp_files(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.parametrize("command", [["render", SCENE], ["validate", "--list"]])
@pytest.mark.parametrize("seed, ok", [(4294967296, False), (-1, False), (4294967295, True)])
def test_seeds_outside_32_bits_are_refused(capsys, command, seed, ok):
    from steradian.commands import build_parser

    if ok:
        assert build_parser().parse_args([str(c) for c in command] + ["--seed", str(seed)]).seed == seed
        return
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([str(c) for c in command] + ["--seed", str(seed)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--seed: {seed} is outside [0, 4294967295]" in err, err


@pytest.mark.skipif(backend.cuda_status()[0], reason="this machine has a CUDA device")
def test_a_cuda_variant_without_a_gpu_is_one_line(tmp_path, capsys):
    assert run_cli("render", SCENE, "-o", tmp_path / "c.exr", "--variant", "cuda_ad_rgb") == 2
    err = one_line(capsys)
    assert "variant 'cuda_ad_rgb' needs a CUDA GPU" in err and "llvm_ad_rgb" in err, err
    assert "cuda_ad_mono" not in err  # only variants that can start here are offered
    assert list(tmp_path.iterdir()) == []
    assert not any(v.startswith("cuda_") for v in backend.available_variants())


@pytest.mark.skipif(os.name != "posix", reason="SIGTERM")
def test_sigterm_during_a_render_leaves_no_temporary_file(tmp_path):
    out = tmp_path / "t.exr"
    p = subprocess.Popen([sys.executable, "-m", "steradian", "render", str(DATA / "noisy.xml"), "-o", str(out),
                          "--spp", "20000", "--passes", "2000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert p.stderr.read(1)  # the progress bar: the render (and the SIGTERM handler) has started
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=300)
    finally:
        p.kill()
    assert p.returncode == 130, err
    assert "Traceback" not in err.decode() and temp_files(tmp_path) == []
    if out.exists():  # SIGTERM after a finished pass: like Ctrl-C, the passes done are written, whole
        from steradian import exr
        assert exr.read(out).header["interrupted"] is True


PHONG_SCENE = """<scene version="3.0.0"><integrator type="direct"/>
<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
</film></sensor><emitter type="constant"/><shape type="sphere"><bsdf type="phong"/></shape></scene>
"""


@pytest.mark.skipif(os.name != "posix", reason="signals")
@pytest.mark.parametrize("how", ["raise", "swallow"])
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupt_during_scene_loading_always_stops_and_keeps_the_earlier_output(tmp_path, signum, how):
    # SIGTERM and Ctrl-C alike, whether the loader turns the interrupt into a load error or swallows
    # it: exit 130, one line, and the user's earlier file is untouched (before, SIGINT here read as
    # "failed to instantiate ... KeyboardInterrupt", exit 2, and a swallowed one rendered and
    # replaced the output with exit 0).
    scene = tmp_path / "phong.xml"
    scene.write_text(PHONG_SCENE)
    out = tmp_path / "old.exr"
    out.write_bytes(b"the user's earlier render")
    child = Path(__file__).with_name("_interrupt_child.py")
    r = subprocess.run([sys.executable, str(child), str(int(signum)), how, "render", str(scene), "-o", str(out),
                        "--spp", "1"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "steradian: interrupted; nothing was written", r.stderr
    assert "Traceback" not in r.stderr and out.read_bytes() == b"the user's earlier render"
    assert temp_files(tmp_path) == []


@pytest.mark.slow
@pytest.mark.skipif(os.name != "posix", reason="signals")
@pytest.mark.parametrize("delay", [0.05, 0.3])
def test_sigterm_inside_mitsubas_loader_stops_cleanly(tmp_path, delay):
    """SIGTERM from another thread while Mitsuba's loader runs (2000 Python-plugin spheres, a load of
    about 0.4 s here): exit 130, one line, no crash, the earlier output kept. Measured with SIGTERMs
    at random times in the 0.8 s load window of a 4000-sphere scene (plain CLI): 24 of 24 runs exited
    130; with a second SIGTERM 50 ms after the first, 14 of 24 exited 130 and 10 were ended by the
    second one (returncode -15) after printing the one line, with nothing written; none crashed
    (SIGSEGV would be returncode -11), nor in 24 runs at random times over the whole command."""
    spheres = "".join(f'<shape type="sphere"><point name="center" x="{i % 50}" y="{i // 50}" z="0"/>'
                      f'<float name="radius" value="0.4"/><bsdf type="phong"/></shape>' for i in range(2000))
    scene = tmp_path / "many.xml"
    scene.write_text(PHONG_SCENE.replace('<shape type="sphere"><bsdf type="phong"/></shape>', spheres))
    out = tmp_path / "old.exr"
    out.write_bytes(b"the user's earlier render")
    child = Path(__file__).with_name("_interrupt_child.py")
    r = subprocess.run([sys.executable, str(child), str(int(signal.SIGTERM)), f"after={delay}", "render", str(scene),
                        "-o", str(out), "--spp", "1", "--no-progress"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 130, (r.returncode, r.stderr[-2000:])
    assert r.stderr.strip().splitlines()[-1] == "steradian: interrupted; nothing was written", r.stderr
    assert "Traceback" not in r.stderr and out.read_bytes() == b"the user's earlier render"
    assert temp_files(tmp_path) == []


def test_a_handled_interrupt_is_not_raised_again(tmp_path):
    # the control of the sticky record: once the code that cut the work short has turned it into a
    # marked partial result (interrupt_handled), the files are written
    from steradian import outputs

    with outputs.interrupts_raise():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
        except outputs.Terminated:
            pass  # swallowed: still pending
        with pytest.raises(outputs.Terminated), outputs.output_set():
            with outputs.atomic_path(tmp_path / "a.txt") as tmp:
                Path(tmp).write_text("a")
        assert not (tmp_path / "a.txt").exists()
        outputs.interrupt_handled()
        with outputs.output_set(), outputs.atomic_path(tmp_path / "a.txt") as tmp:
            Path(tmp).write_text("a")
    assert (tmp_path / "a.txt").read_text() == "a"


def test_a_late_os_error_in_any_command_is_one_line(earlier, capsys, monkeypatch):
    out, _ = earlier
    from steradian.compare import compare

    def disk_full(comp, folder):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(Path(folder) / "index.html"))

    monkeypatch.setattr(compare, "write_comparison", disk_full)
    assert main(["compare", str(out), str(out), "-o", str(out.parent / "cmp")]) == 2
    err = one_line(capsys)
    assert err == f"steradian: error: {out.parent / 'cmp' / 'index.html'}: No space left on device\n"


@pytest.mark.parametrize("command", [
    ["measure", "intensity", SCENE], ["measure", "irradiance", SCENE, "--points", "{pts}"],
    ["validate", "--quick", "--cases", "point_plane"], ["compare", "{exr}", "{exr}"], ["shading", "icosphere"],
])
def test_every_command_checks_its_output_first(earlier, capsys, command):
    out, files = earlier
    pts = out.parent / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n")
    blocked = out.parent / "a-file" / ("o.csv" if "irradiance" in command else "o.exr")
    blocked.parent.write_text("x")
    args = [str(a).format(pts=pts, exr=out) for a in command]
    assert main(args + ["-o", str(blocked)]) == 2
    err = one_line(capsys)
    assert f"-o {blocked}: {blocked.parent} is a file, not a folder" in err, err
    _unchanged(files)


def test_the_output_check_leaves_no_folder_behind(tmp_path):
    """check_writable creates missing folders only to probe them: a command refused after the check
    (here: compare without a reference) must not leave an empty output folder in the user's tree."""
    from steradian import outputs

    target = tmp_path / "a" / "b" / "report"
    outputs.check_writable(target, folder=True)
    assert not (tmp_path / "a").exists()
    outputs.check_writable(tmp_path / "c" / "x.exr")
    assert not (tmp_path / "c").exists()
    # control: an existing folder stays, and the check still refuses what it cannot write
    (tmp_path / "kept").mkdir()
    outputs.check_writable(tmp_path / "kept" / "x.exr")
    assert (tmp_path / "kept").is_dir()
    (tmp_path / "file").write_text("")
    with pytest.raises(outputs.OutputError):
        outputs.check_writable(tmp_path / "file" / "x.exr")


def test_a_rename_failing_halfway_restores_the_files_already_replaced(tmp_path, monkeypatch):
    """The second of three renames fails: the first file gets its old content back, the third
    target is untouched, and no temporary or set-aside file is left."""
    a, b, c = (tmp_path / n for n in ("a.txt", "b.txt", "c.txt"))
    a.write_text("old a")
    c.write_text("old c")
    real = outputs._publish
    calls = []

    def failing(tmp, path):
        calls.append(path)
        if path == b:
            raise OSError(28, "No space left on device")
        real(tmp, path)

    monkeypatch.setattr(outputs, "_publish", failing)
    with pytest.raises(outputs.OutputError, match="b.txt: cannot write it .*no file of the set was changed"):
        with outputs.output_set():
            for p in (a, b, c):
                with outputs.atomic_path(p) as tmp:
                    Path(tmp).write_text("new")
    assert calls[:2] == [a, b]  # a was renamed before b failed: the roll-back is exercised
    assert a.read_text() == "old a" and not b.exists() and c.read_text() == "old c"
    assert temp_files(tmp_path) == []
    # Control: without the failure the same set lands whole.
    monkeypatch.setattr(outputs, "_publish", real)
    with outputs.output_set():
        for p in (a, b, c):
            with outputs.atomic_path(p) as tmp:
                Path(tmp).write_text("new")
    assert a.read_text() == b.read_text() == c.read_text() == "new" and temp_files(tmp_path) == []


def test_a_scene_without_an_integrator_renders_with_the_planned_path(tmp_path, capsys):
    # Mitsuba's default integrator is path; mi.render raised "No integrator specified!" (a traceback)
    from steradian import exr

    scene = tmp_path / "noint.xml"
    scene.write_text(SCENE.read_text().replace('<integrator type="path"/>', ""))
    assert "<integrator" not in scene.read_text()
    out = tmp_path / "n.exr"
    assert run_cli("render", scene, "-o", out, "--spp", 2) == 0
    printed = capsys.readouterr().out
    assert "the scene names no <integrator>: Mitsuba's default, path" in printed, printed
    f = exr.read(out)
    assert f.header["integrator"] == "PathIntegrator"
    assert np.all(f.layers["radiance"].data == np.float32(1.5))  # the environment seen directly, exactly


def test_a_scene_without_an_emitter_renders_black_with_a_warning(tmp_path, capsys):
    dark = tmp_path / "dark.xml"
    dark.write_text(SCENE.read_text().replace(SCENE.read_text()[SCENE.read_text().index("<emitter"):
                                                                SCENE.read_text().index("</emitter>") + 10], ""))
    import warnings

    with pytest.warns(UserWarning, match="the scene has no emitter"):  # printed as "steradian: warning: ..."
        assert run_cli("render", dark, "-o", tmp_path / "d.exr", "--spp", 1) == 0
    # the control: the scene with its environment gets no such warning
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert run_cli("render", SCENE, "-o", tmp_path / "l.exr", "--spp", 1) == 0
    assert not [w for w in seen if "no emitter" in str(w.message)]


def test_a_png_steradian_did_not_write_is_kept_unless_forced(tmp_path, capsys):
    # -o holiday.exr must not overwrite the user's holiday.png; steradian's previews carry a tEXt mark
    from steradian import preview

    photo = tmp_path / "holiday.png"
    photo.write_bytes(b"\x89PNG\r\n\x1a\nthe user's photo")
    out = tmp_path / "holiday.exr"
    assert run_cli("render", SCENE, "-o", out, "--spp", 1) == 2
    err = one_line(capsys)
    assert f"{photo} exists and was not written by steradian" in err and "--force" in err, err
    assert photo.read_bytes() == b"\x89PNG\r\n\x1a\nthe user's photo" and not out.exists()
    assert run_cli("render", SCENE, "-o", out, "--spp", 1, "--no-preview") == 0  # no preview: nothing to keep
    assert photo.read_bytes() == b"\x89PNG\r\n\x1a\nthe user's photo"
    assert run_cli("render", SCENE, "-o", out, "--spp", 1, "--force") == 0
    assert preview.written_by_steradian(photo)
    # the control: steradian's own preview is replaced without --force
    capsys.readouterr()
    assert run_cli("render", SCENE, "-o", out, "--spp", 1, "-D", "radiance=2") == 0
    assert preview.written_by_steradian(photo)
