"""Limits and interruption: film size, spp and their product checked before the work; passes split
into launches (correct, and interruptible within a launch); Ctrl-C in every command marks what it
wrote; messages name the option the user typed.

Bad input: exit 2, exactly one stderr line, no traceback, no temporary file left, earlier outputs
byte-identical. Interruption: exit 130, whole passes only, the output says so.
"""

from __future__ import annotations

import json
import os
import runpy
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from steradian import exr, render
from steradian.commands import main

from _cli_checks import one_line, temp_files

DATA = Path(__file__).parent / "data"
SCENE = DATA / "constant.xml"
NOISY = DATA / "noisy.xml"

#: A film and sampler set by -D parameters.
SIZED_XML = """<scene version="3.0.0">
    <default name="w" value="8"/><default name="h" value="6"/><default name="spp" value="4"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="$h"/>
            <rfilter type="box"/></film>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
</scene>
"""




@pytest.fixture
def sized(tmp_path, capsys):
    """The sized scene, and a finished render (EXR + PNG) at the -o path the bad runs use, with its bytes."""
    scene = tmp_path / "sized.xml"
    scene.write_text(SIZED_XML)
    out = tmp_path / "keep.exr"
    assert main(["render", str(scene), "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    return scene, out, {p: p.read_bytes() for p in (out, out.with_suffix(".png"))}


# --- 1. film size, spp and their product, before the work -----------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["-D", "h=0"], "-D h=0: the film is 8 x 0 pixels; width and height must be at least 1"),
    (["-D", "w=0", "-D", "h=0"], "-D w=0 -D h=0: the film is 0 x 0 pixels"),  # as -D res=0 in a square scene
    (["-D", "w=100000", "-D", "h=100000"], "the film is 100000 x 100000 = 10000000000 pixels, more than the "
                                           "limit of 33554432"),
    (["--spp", str(2**32 + 4)], f"--spp {2**32 + 4}: must be at most 4294967295"),
    (["-D", "w=4096", "-D", "h=4096", "--spp", str(2**21)], "4096 x 4096 pixels x 2097152 spp (--spp) = 3.52e+13 "
                                                             "samples, more than the limit of 2^44"),
    (["-D", "w=4096", "-D", "h=4096", "-D", f"spp={2**21}"], "(the sampler's sample_count) = 3.52e+13 samples"),
    (["-D", "spp=0"], "the sample_count 0 of the sampler in {scene} -D spp=0: must be a positive integer"),
    (["-D", "spp=2", "--passes", "3"], "--passes 3: must not exceed the sample_count 2 of the sampler in {scene}"),
    (["--spp", "0"], "--spp 0: must be a positive integer"),
])
def test_film_and_sample_limits_are_one_line_before_the_render(sized, capsys, args, needle):
    scene, out, files = sized
    assert main(["render", str(scene), "-o", str(out), "--no-progress", *args]) == 2
    err = one_line(capsys)
    assert needle.format(scene=scene) in err, err
    assert "--spp 0" not in err or args == ["--spp", "0"]  # a scene's sample_count is not blamed on --spp
    for p, data in files.items():
        assert p.read_bytes() == data
    assert temp_files(out.parent) == []


def test_chunks_keep_every_launch_within_the_limits():
    for lanes, spp in [(1, 2**32 - 1), (render.MAX_FILM_PIXELS, 200), (2**20, 2**13), (7, 5), (2**21, 1)]:
        parts = render.chunk_spp(spp, lanes)
        assert sum(parts) == spp and min(parts) >= 1 and max(parts) - min(parts) <= 1
        assert max(parts) * lanes <= max(render.LAUNCH_SAMPLES, lanes) <= render.MAX_LAUNCH_SAMPLES
    assert render.chunk_spp(10**6, None) == [10**6]  # no lanes: one call, as before
    # what Mitsuba refused ("sample_count should be a multiple of samples_per_wavefront"): 2 x 1 pixels x 2^31+1
    assert max(render.chunk_spp(2**31 + 1, 2)) * 2 <= render.MAX_LAUNCH_SAMPLES


def test_a_launch_beyond_mitsubas_wavefront_is_one_line(mi_rgb, monkeypatch):
    scene = render.load_scene(SCENE)
    fn = render.mitsuba_render_fn(scene)
    monkeypatch.setattr(render, "MAX_LAUNCH_SAMPLES", 8 * 6 * 3)  # the real bound, 2^32 - 1, scaled to the film
    assert fn(0, 3).shape == (6, 8, 3)
    with pytest.raises(render.SteradianError) as e:
        fn(0, 4)
    assert str(e.value) == "8 x 6 pixels x 4 spp = 192 samples in one pass, more than Mitsuba's 144 samples per " \
                           "launch: use more passes"


def test_library_renders_check_the_film_too(mi_rgb, tmp_path):
    """The validation and shading studies render through mitsuba_render_fn: an empty film is one line
    there as well, not Dr.Jit's "jit_var_shr ... incompatible sizes"."""
    scene_path = tmp_path / "s.xml"
    scene_path.write_text(SIZED_XML)
    with pytest.raises(render.SceneError) as e:
        render.mitsuba_render_fn(render.load_scene(scene_path, {"w": "0", "h": "0"}))
    assert str(e.value) == "the scene: the film is 0 x 0 pixels; width and height must be at least 1"
    assert render.mitsuba_render_fn(render.load_scene(scene_path))(0, 1).shape == (6, 8, 3)


# --- a split render is correct ---------------------------------------------------------------------

def _small_launches(monkeypatch, pixels: int, spp: int) -> None:
    """Launches of ``spp`` samples per pixel at most (2^21 samples scaled to a small film)."""
    monkeypatch.setattr(render, "LAUNCH_SAMPLES", pixels * spp)


def test_a_split_pass_is_the_spp_weighted_mean_of_its_launches(mi_rgb, monkeypatch):
    scene = render.load_scene(NOISY)
    fn = render.mitsuba_render_fn(scene)
    _small_launches(monkeypatch, 32 * 32, 4)
    seed, spp, passes = 7, 22, 2  # passes of 11 spp: launches of 4, 4, 3
    assert render.chunk_spp(11, 32 * 32) == [4, 4, 3]
    res = render.render_passes(fn, spp, passes, seed, progress=False, lanes=32 * 32)
    # The documented seeds: a pass's first launch pass_seed(seed, i), the further ones pass_seed(seed, K + e).
    seeds = [[render.pass_seed(seed, 0), render.pass_seed(seed, 2), render.pass_seed(seed, 3)],
             [render.pass_seed(seed, 1), render.pass_seed(seed, 4), render.pass_seed(seed, 5)]]
    images = [sum(n * fn(s, n).astype(np.float64) for s, n in zip(ss, (4, 4, 3))) / 11 for ss in seeds]
    eps = np.finfo(np.float32).eps  # results are float32; the means are taken in float64
    np.testing.assert_allclose(res.mean, (images[0] + images[1]) / 2, rtol=4 * eps, atol=1e-7)
    np.testing.assert_allclose(res.stderr, np.abs(images[0] - images[1]) / 2, rtol=1e-5, atol=1e-6)
    assert (res.passes_done, res.spp_done, res.interrupted) == (2, 22, False)
    # Negative control: every launch of a pass with the pass's seed repeats its samples, and is seen.
    same = [sum(n * fn(ss[0], n).astype(np.float64) for n in (4, 4, 3)) / 11 for ss in seeds]
    assert np.abs(res.mean - (same[0] + same[1]) / 2).max() > 100 * eps * np.abs(res.mean).max()


def test_a_split_render_matches_an_unsplit_one_statistically(mi_rgb, monkeypatch):
    """The image mean of a render in launches of 1 spp and of one in whole passes (different
    random numbers, the same estimator): their difference over its standard error,
    sqrt(se_a^2 + se_b^2) with each se the spread of the K = 8 per-pass image means over sqrt(K),
    is a Welch t statistic with about 14 degrees of freedom; |t| < 4.5 fails by chance about 1 in
    2000 (and the seeds are fixed, so the outcome is reproducible). A 1 % error is caught: here the
    standard error is about 0.14 % of the mean, so 1 % is about 7 standard errors."""
    scene = render.load_scene(NOISY)
    fn = render.mitsuba_render_fn(scene)
    K, spp = 8, 16

    def image_means(lanes):
        means = []
        for i in range(K):  # each pass separately: its image mean is one sample of the estimator
            r = render.render_passes(fn, spp, 1, 1000 * i + (lanes is not None), progress=False, lanes=lanes)
            means.append(float(r.mean.mean()))
        return np.mean(means), np.std(means, ddof=1) / np.sqrt(K)

    _small_launches(monkeypatch, 32 * 32, 1)
    split, se_split = image_means(32 * 32)
    whole, se_whole = image_means(None)
    se = np.hypot(se_split, se_whole)
    assert abs(split - whole) < 4.5 * se, (split, whole, se)
    assert abs(1.01 * split - whole) > 4.5 * se  # negative control: a 1 % bias would fail


# --- 3. interruption ----------------------------------------------------------------------------

def _interrupt_on_call(k: int, fn):
    """``fn`` that raises KeyboardInterrupt (as Ctrl-C would, after the launch) on its k-th call."""
    calls = []

    def wrapped(*args, **kwargs):
        calls.append(args[:2])
        if len(calls) == k:
            raise KeyboardInterrupt
        return fn(*args, **kwargs)

    return wrapped, calls


def test_an_interrupted_split_pass_is_discarded_whole():
    def constant(seed, spp):  # each launch returns its seed: which launches were kept is visible
        return np.full((1, 1, 1), float(seed))

    # 9 spp over 3 passes: 3 spp a pass, in launches of 2 + 1 spp (2^20 lanes, 2^21 samples a launch)
    assert render.chunk_spp(3, 1 << 20) == [2, 1]
    fn, calls = _interrupt_on_call(5, constant)  # the 5th call is pass 3's first launch
    res = render.render_passes(fn, 9, 3, 0, progress=False, lanes=1 << 20)
    assert (res.passes_done, res.passes_planned, res.spp_done, res.interrupted) == (2, 3, 6, True)
    kept = [(calls[0][0] * 2 + calls[1][0]) / 3, (calls[2][0] * 2 + calls[3][0]) / 3]
    np.testing.assert_allclose(res.mean.ravel(), [np.mean(kept)], rtol=1e-6)
    assert res.discarded_spp == 0  # the cut pass had finished no launch
    fn, _ = _interrupt_on_call(6, constant)  # pass 3's second launch: its first (2 spp) is thrown away
    res = render.render_passes(fn, 9, 3, 0, progress=False, lanes=1 << 20)
    assert (res.passes_done, res.discarded_spp) == (2, 2)
    fn, _ = _interrupt_on_call(2, constant)  # within the first pass: nothing to keep
    with pytest.raises(KeyboardInterrupt):
        render.render_passes(fn, 9, 3, 0, progress=False, lanes=1 << 20)


def test_ctrl_c_in_render_writes_whole_passes_and_says_so(tmp_path, capsys, monkeypatch):
    real = render.mitsuba_render_fn

    def interrupted_fn(scene, sensor=0, integrator=None):
        return _interrupt_on_call(6, real(scene, sensor, integrator))[0]

    monkeypatch.setattr(render, "mitsuba_render_fn", interrupted_fn)
    _small_launches(monkeypatch, 32 * 32, 2)
    out = tmp_path / "i.exr"
    rc = main(["render", str(NOISY), "-o", str(out), "--spp", "24", "--passes", "4", "--no-progress"])
    assert rc == 130
    h = exr.read(out).header  # passes of 6 spp in launches of 2: the 6th launch is pass 2's third
    assert (h["interrupted"], h["passes"], h["passes_planned"], h["spp"], h["discarded_spp"]) == (True, 1, 4, 6, 4)
    assert capsys.readouterr().out.splitlines()[0] == (
        f"wrote {out} (radiance) (interrupted: 1 of 4 passes kept; the 4 spp rendered of pass 2 were discarded "
        "(whole passes only))")
    assert temp_files(tmp_path) == []


@pytest.fixture
def points(tmp_path):
    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0.5,0.2,0,0,0,1\n")
    return pts


@pytest.mark.parametrize("what", ["irradiance", "intensity", "intensity-ies", "intensity-ldt", "intensity-json",
                                  "flux", "flux-json"])
def test_ctrl_c_in_measure_marks_the_output_and_exits_130(tmp_path, capsys, monkeypatch, points, what):
    from steradian import probes

    area = Path(render.__file__).parent.parent / "scenes" / "lights" / "area.xml"
    fn, _ = _interrupt_on_call(3, probes.irradiance_values)  # every measurement samples through it
    monkeypatch.setattr(probes, "irradiance_values", fn)
    out = tmp_path / {"irradiance": "m.csv", "intensity-ies": "m.ies", "intensity-ldt": "m.ldt"}.get(what, "m.exr")
    args = {"irradiance": ["irradiance", str(area), "--points", str(points), "-o", str(out)],
            "intensity": ["intensity", str(area), "--resolution", "3x6", "-o", str(out)],
            "intensity-ies": ["intensity", str(area), "--resolution", "3x6", "-o", str(out)],
            "intensity-ldt": ["intensity", str(area), "--resolution", "3x6", "-o", str(out)],
            "intensity-json": ["intensity", str(area), "--resolution", "3x6", "--json", "-o", str(out)],
            "flux": ["flux", str(area), "--resolution", "3x6"],
            "flux-json": ["flux", str(area), "--resolution", "3x6", "--json"]}[what]
    rc = main(["measure", *args, "--spp", "4", "--passes", "4", "--no-progress"])
    assert rc == 130
    text = capsys.readouterr().out
    if what == "irradiance":
        head, first = [line for line in out.read_text().splitlines() if not line.startswith("#")][:2]
        assert head.split(",")[6] == "interrupted" and first.split(",")[6] == "true"
    if what == "intensity":
        h = exr.read(out).header
        assert (h["interrupted"], h["passes"], h["passes_planned"]) == (True, 2, 4)
    if what in ("intensity-ies", "intensity-ldt"):  # the finished passes, marked where the file keeps notes
        written = out.read_text()
        assert "2 spp in 2 passes, exact=False; interrupted: 2 of 4 passes kept" in written
        assert (tmp_path / "m_polar.html").exists()
    if what in ("flux-json", "intensity-json"):
        d = json.loads(text)
        assert (d["interrupted"], d["passes"], d["passes_planned"]) == (True, 2, 4)
    else:
        assert "interrupted: 2 of 4 passes kept" in text, text
    assert temp_files(tmp_path) == []


def test_ctrl_c_in_a_grid_writes_nothing_and_exits_130(tmp_path, capsys, monkeypatch):
    # steradian.luminaires.grid.measure_grid runs each pass as its own one-pass measurement, so Ctrl-C
    # keeps no pass: the CSV, map and page are all left out (the measure commands' one interruption
    # helper would mark a grid that kept some passes).
    from steradian import probes

    area = Path(render.__file__).parent.parent / "scenes" / "lights" / "area.xml"
    fn, _ = _interrupt_on_call(3, probes.irradiance_values)
    monkeypatch.setattr(probes, "irradiance_values", fn)
    out = tmp_path / "g.csv"
    rc = main(["measure", "irradiance", str(area), "--grid", "floor", "3x3", "-o", str(out), "--spp", "4",
               "--passes", "4", "--no-progress"])
    assert rc == 130 and capsys.readouterr().err == "steradian: interrupted; nothing was written\n"
    assert list(tmp_path.iterdir()) == [] and temp_files(tmp_path) == []


def test_an_uninterrupted_measurement_has_no_mark(capsys, points):
    area = Path(render.__file__).parent.parent / "scenes" / "lights" / "area.xml"
    assert main(["measure", "flux", str(area), "--resolution", "3x6", "--json", "--spp", "2", "--passes", "2",
                 "--no-progress"]) == 0
    assert "interrupted" not in json.loads(capsys.readouterr().out)  # as before: finished outputs unchanged


def _sigint_after_progress(args: list[str], tmp_path: Path, wait: float) -> tuple[float, int, str, str]:
    """Start ``python -m steradian ARGS``, send SIGINT ``wait`` s after its progress bar shows a finished
    launch; return the seconds from SIGINT to exit, the exit code, stdout and stderr."""
    p = subprocess.Popen([sys.executable, "-m", "steradian", *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, cwd=tmp_path)
    seen = b""
    try:
        while b"spp, pass" not in seen:  # tqdm draws "n/total spp, pass i/K" once a launch is done
            chunk = p.stderr.read1(4096)
            assert chunk, seen.decode(errors="replace")
            seen += chunk
        time.sleep(wait)
        t0 = time.perf_counter()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
        return time.perf_counter() - t0, p.returncode, out.decode(), (seen + err).decode(errors="replace")
    finally:
        p.kill()


@pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process")
def test_ctrl_c_mid_pass_answers_within_a_launch(tmp_path):
    """One pass of 256 x 256 x 4096 spp is 2.7e8 samples (a minute or more here, one launch before the
    split); Ctrl-C is seen after the current launch of 2^21 samples: under a second on an idle
    two-core machine, a few seconds on a loaded one. Nothing is written: no pass finished."""
    point = Path(render.__file__).parent.parent / "scenes" / "lights" / "point.xml"
    out = tmp_path / "x.exr"
    seconds, rc, _, err = _sigint_after_progress(["render", str(point), "-o", str(out), "--spp", "4096"], tmp_path,
                                                 0.5)
    assert rc == 130, err
    assert err.rstrip().endswith("steradian: interrupted; nothing was written") and "Traceback" not in err
    assert seconds < 8, seconds
    assert not out.exists() and temp_files(tmp_path) == []


@pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process")
def test_ctrl_c_in_measure_irradiance_writes_the_finished_passes_marked(tmp_path):
    """20 passes of 10000 samples at 500 points (well over a second each here); SIGINT after the first
    pass: exit 130 within a pass, the CSV written with its interrupted column."""
    area = Path(render.__file__).parent.parent / "scenes" / "lights" / "area.xml"
    pts = tmp_path / "p.csv"
    grid = np.linspace(-2, 2, 25)
    pts.write_text("x,y,z,nx,ny,nz\n" + "".join(f"{x},{y},0,0,0,1\n" for x in grid for y in grid[:20]))
    out = tmp_path / "e.csv"
    seconds, rc, text, err = _sigint_after_progress(["measure", "irradiance", str(area), "--points", str(pts),
                                                     "--spp", "200000", "--passes", "20", "-o", str(out)], tmp_path, 0.2)
    assert rc == 130, err
    assert seconds < 8, seconds
    assert "passes kept" in text and "Traceback" not in err, (text, err)
    lines = [line for line in out.read_text().splitlines() if not line.startswith("#")]  # past the provenance
    assert len(lines) == 501 and lines[0].split(",")[6] == "interrupted" and lines[1].split(",")[6] == "true"
    assert temp_files(tmp_path) == []


# --- Ctrl-C during start-up --------------------------------------------------------------------

def test_ctrl_c_while_the_commands_are_imported_is_one_line(capsys, monkeypatch):
    import steradian.commands as commands

    def interrupted(*_command):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "build_parser", interrupted)  # where the command modules are imported
    assert main(["render", str(SCENE)]) == 130
    assert capsys.readouterr().err == "steradian: interrupted; nothing was written\n"


def test_ctrl_c_while_python_m_steradian_imports_is_one_line(capsys, monkeypatch):
    class Interrupting(types.ModuleType):
        def __getattr__(self, name):
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "steradian.commands", Interrupting("steradian.commands"))
    monkeypatch.delitem(sys.modules, "steradian.__main__", raising=False)
    with pytest.raises(SystemExit) as e:
        runpy.run_module("steradian", run_name="__main__")
    assert e.value.code == 130
    assert capsys.readouterr().err == "steradian: interrupted; nothing was written\n"


# --- 4. progress within a pass ------------------------------------------------------------------

def test_the_progress_bar_advances_per_launch_and_no_progress_is_silent(tmp_path, capsys, monkeypatch):
    def slow(seed, spp):
        time.sleep(0.12)  # longer than tqdm's 0.1 s refresh interval: every launch is drawn
        return np.zeros((1, 1, 1))

    render.render_passes(slow, 6, 2, 0, progress=True, desc="bar", lanes=render.LAUNCH_SAMPLES)
    err = capsys.readouterr().err
    for seen in ("bar: 1/6 spp, pass 1/2", "bar: 2/6 spp, pass 1/2", "bar: 4/6 spp, pass 2/2"):
        assert seen in err, err
    assert main(["render", str(NOISY), "-o", str(tmp_path / "q.exr"), "--spp", "8", "--passes", "2",
                 "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


# --- 2. messages name the option typed ------------------------------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["--reference-spp", "1"], "--passes 4: must not exceed --reference-spp 1 (each pass needs a sample)"),
    (["--passes", "0"], "--passes 0: must be a positive integer"),
    (["--res", "100000"], "--res 100000: must be at most 5792 (a 100000 x 100000 image is 10000000000 pixels"),
    (["--room-res", "6000"], "--room-res 6000: must be at most 5792"),
    (["--room-spp", "1"], "the room's 4 passes (--passes, at least 2): must not exceed --room-spp 1"),
    (["--res", "5000", "--spp", "200"], "--res 5000 with --spp 200: 5000 x 5000 pixels x 200 spp = 5000000000 "
                                        "samples in one Mitsuba launch, more than its limit of 4294967295"),
    (["--res", "5000", "--spp", "1", "--reference-spp", "800"],
     "--res 5000 with --reference-spp 800 over 4 passes: 5000 x 5000 pixels x 200 spp"),
    (["--spp", str(2**32)], f"--spp {2**32}: must be at most 4294967295"),
])
def test_shading_options_are_checked_by_their_own_names(tmp_path, capsys, args, needle):
    out = tmp_path / "sh"
    assert main(["shading", "-o", str(out), *args]) == 2
    err = one_line(capsys)
    assert needle in err, err
    assert not out.exists()
