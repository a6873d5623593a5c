"""End-to-end tests of `steradian render` on tiny scenes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from steradian import exr, render
from steradian.commands import main

DATA = Path(__file__).parent / "data"


def run_cli(*args):
    return main([str(a) for a in args] + ["--no-progress"] * (args[0] == "render"))


def test_render_writes_radiance_with_units_and_provenance(tmp_path, capsys):
    out = tmp_path / "c.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--spp", 4) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and str(out.with_suffix(".png")) in printed
    f = exr.read(out)
    assert f["radiance"].units == "W m^-2 sr^-1"
    # Every ray sees the environment: the mean is 1.5 in float32 exactly.
    assert np.all(f["radiance"].data == np.float32(1.5))
    h = f.header
    assert h["spp"] == 4 and h["passes"] == 1 and h["seed"] == 0 and h["variant"] == "llvm_ad_mono"
    # --variant auto: a grey scene is rendered in mono and written as three equal channels
    assert h["model"]["decisions"][0] == {**h["model"]["decisions"][0], "choice": "llvm_ad_mono", "source": "auto"}
    assert f["radiance"].data.shape[-1] == 3
    assert h["integrator"] == "PathIntegrator"
    assert h["scene_sha256"] == render.file_sha256(DATA / "constant.xml")
    assert set(h["versions"]) == {"mitsuba", "drjit", "steradian"}
    assert h["render_seconds"] > 0 and h["interrupted"] is False
    assert "radiance_stderr" not in f.layers  # one pass: no error estimate


def test_define_fills_scene_parameters(tmp_path):
    out = tmp_path / "d.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out, "-D", "radiance=2.25", "--no-preview") == 0
    f = exr.read(out)
    assert np.all(f["radiance"].data == np.float32(2.25))
    assert f.header["defines"] == {"radiance": "2.25"}
    assert not out.with_suffix(".png").exists()


def test_constant_scene_has_zero_standard_error(tmp_path):
    out = tmp_path / "s.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--spp", 8, "--passes", 4, "--no-preview") == 0
    f = exr.read(out)
    assert f.header["passes"] == 4 and f.header["spp"] == 8
    assert np.all(f["radiance_stderr"].data == 0)


def test_standard_error_shrinks_like_one_over_sqrt_passes(tmp_path):
    # Same spp per pass (4), K = 4 and K = 16 passes: the error of the mean
    # should halve. We compare RMS stderr (sqrt of the mean unbiased variance
    # estimate), whose expectation scales exactly as 1/sqrt(K).
    f4 = tmp_path / "k4.exr"
    f16 = tmp_path / "k16.exr"
    run_cli("render", DATA / "noisy.xml", "-o", f4, "--spp", 16, "--passes", 4, "--no-preview")
    run_cli("render", DATA / "noisy.xml", "-o", f16, "--spp", 64, "--passes", 16, "--seed", 7, "--no-preview")
    s4 = exr.read(f4)["radiance_stderr"].data
    s16 = exr.read(f16)["radiance_stderr"].data
    noisy = s16 > 0
    n = int(noisy.sum())
    assert n > 1000
    ratio = np.sqrt(np.mean(s4[noisy] ** 2) / np.mean(s16[noisy] ** 2))
    # A variance estimate from K passes has relative sd sqrt(2/(K-1)); averaged
    # over n pixels (treated as independent) that is sqrt(2/3/n) for K = 4,
    # which dominates. 4 sigma of it, halved by the square root:
    tol = 2.0 * 4 * 0.5 * np.sqrt(2 / 3 / n)
    assert abs(ratio - 2.0) < tol, (ratio, tol)


def test_per_pixel_stderr_matches_the_actual_error(tmp_path):
    # Against a 16x higher-spp reference, the normalized error (x - ref)/stderr
    # must have unit spread: too small a stderr would inflate it.
    ref = tmp_path / "ref.exr"
    est = tmp_path / "est.exr"
    run_cli("render", DATA / "noisy.xml", "-o", ref, "--spp", 1024, "--passes", 4, "--seed", 99, "--no-preview")
    run_cli("render", DATA / "noisy.xml", "-o", est, "--spp", 64, "--passes", 16, "--no-preview")
    e = exr.read(est)
    r = exr.read(ref)["radiance"].data
    s = e["radiance_stderr"].data
    mask = s > 0
    z = (e["radiance"].data[mask] - r[mask]) / s[mask]
    # t-distributed with 15 dof (var 15/13) plus the reference's own noise (1/16
    # of ours): expected sd about 1.10. Bound 0.9..1.3 is more than 5 standard
    # errors of a sd estimated from > 1000 pixels.
    assert 0.9 < np.std(z) < 1.3, np.std(z)


def test_passes_must_not_exceed_spp_and_spp_must_be_positive(tmp_path, capsys):
    out = tmp_path / "x.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--spp", 0) == 2
    assert "--spp 0" in capsys.readouterr().err
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--spp", 2, "--passes", 3) == 2
    assert "--passes 3" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("args, expected", [
    (["render", "missing.xml"], "missing.xml: scene file does not exist"),
    (["render", DATA / "syntax_error.xml"], "line 4"),
    (["render", DATA / "unknown_plugin.xml"], 'type "nosuchbsdf"'),
    (["render", DATA / "constant.xml", "-D", "radiance"], "-D 'radiance'"),
    (["render", DATA / "constant.xml", "-D", "1x=2"], "-D '1x=2'"),
    (["render", DATA / "constant.xml", "--variant", "nosuch_rgb"], "unknown variant 'nosuch_rgb'"),
    (["render", DATA / "no_sensor.xml"], "no_sensor.xml: the scene has no <sensor>"),
    # A Python plugin's constructor error: Mitsuba's file/line, then the plugin's own message, no traceback.
    (["render", DATA / "bad_plugin_parameter.xml"], "bad_plugin_parameter.xml (line 3, col 7): failed to instantiate"
     ' bsdf plugin of type "phong": phong: exponent = -3 is outside the allowed range'),
])
def test_bad_input_gives_one_line_exit_2_and_no_output(tmp_path, capsys, args, expected):
    out = tmp_path / "bad.exr"
    assert run_cli(*args, "-o", out) == 2
    err = capsys.readouterr().err
    assert err.startswith("steradian: error: ") and err.count("\n") == 1, err
    assert expected in err
    assert list(tmp_path.iterdir()) == []


def test_failed_render_keeps_the_earlier_file(tmp_path, capsys):
    out = tmp_path / "keep.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out) == 0
    before = out.read_bytes()
    # A bad -D value makes Mitsuba fail while loading: nothing is replaced.
    assert run_cli("render", DATA / "constant.xml", "-o", out, "-D", "radiance=abc") == 2
    assert 'constant.xml (line 10, col 31): could not parse RGB value "abc"' in capsys.readouterr().err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.exr", "keep.png"]


def test_ctrl_c_after_a_pass_writes_the_completed_passes(tmp_path, monkeypatch, capsys):
    real = render.mitsuba_render_fn

    def interrupting(scene, *a, **k):
        one = real(scene, *a, **k)
        calls = []

        def render_one(seed, spp):
            calls.append(seed)
            if len(calls) == 3:
                raise KeyboardInterrupt
            return one(seed, spp)
        return render_one

    monkeypatch.setattr(render, "mitsuba_render_fn", interrupting)
    out = tmp_path / "partial.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--spp", 8, "--passes", 4, "--no-preview") == 130
    assert "interrupted" in capsys.readouterr().out
    h = exr.read(out).header
    assert h["interrupted"] is True and h["passes"] == 2 and h["passes_planned"] == 4 and h["spp"] == 4


def test_ctrl_c_before_any_pass_writes_nothing(tmp_path, monkeypatch, capsys):
    def interrupting(scene, *a, **k):
        def render_one(seed, spp):
            raise KeyboardInterrupt
        return render_one

    monkeypatch.setattr(render, "mitsuba_render_fn", interrupting)
    out = tmp_path / "none.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out) == 130
    assert "nothing was written" in capsys.readouterr().err
    assert not out.exists()


def test_console_script_and_module_are_the_same_cli(tmp_path):
    exe = shutil.which("steradian", path=os.path.dirname(sys.executable))
    assert exe is not None, "the console script is installed with the package"
    a = subprocess.run([exe, "render", "--help"], capture_output=True, text=True)
    b = subprocess.run([sys.executable, "-m", "steradian", "render", "--help"], capture_output=True, text=True)
    assert a.returncode == b.returncode == 0
    assert a.stdout.replace(os.path.basename(exe), "steradian") == b.stdout
    c = subprocess.run([sys.executable, "-m", "steradian", "render", "nope.xml"], capture_output=True, text=True)
    assert c.returncode == 2 and c.stderr.strip() == "steradian: error: nope.xml: scene file does not exist"


def test_nonphysical_integrator_option_is_labelled_in_the_header(tmp_path):
    out = tmp_path / "u.exr"
    with pytest.warns(UserWarning):  # the sphere is not a mesh: gouraud falls back and says so
        assert run_cli("render", DATA / "unshadowed.xml", "-o", out, "--no-preview") == 0
    header = exr.read(out).header
    assert any("shadows=false" in note for note in header["nonphysical"])
    assert header["integrator"] != "SamplingIntegrator"  # the plugin's own name, not its base class
    # The control: a scene without non-physical options carries no label.
    assert run_cli("render", DATA / "constant.xml", "-o", tmp_path / "p.exr", "--no-preview") == 0
    assert "nonphysical" not in exr.read(tmp_path / "p.exr").header


def test_spectral_render_states_per_nanometre_units(tmp_path):
    # Mitsuba's film colour of a spectral density keeps the density's unit (per nm).
    out = tmp_path / "spec.exr"
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--variant", "llvm_ad_spectral", "--no-preview") == 0
    f = exr.read(out)
    assert f["radiance"].units == "W m^-2 sr^-1 nm^-1"
    assert "radiance" in f.header["channels_meaning"]
    assert run_cli("render", DATA / "constant.xml", "-o", out, "--no-preview") == 0
    assert exr.read(out)["radiance"].units == "W m^-2 sr^-1"


# --- the render path's imports and its PNG preview -------------------------------------------------

_IMPORTS = """import json, sys
from steradian.commands import main
assert main(sys.argv[1:]) == 0
heavy = ("matplotlib", "scipy", "colour", "PIL")
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules if m.split(".")[0] in heavy}
                        | {m for m in sys.modules if m.startswith("steradian.commands.") and m.count(".") == 2})))
"""


def _imported(tmp_path, *extra) -> list[str]:
    """The heavy libraries and the command modules a ``render`` process has imported when it ends."""
    r = subprocess.run([sys.executable, "-c", _IMPORTS, "render", str(DATA / "constant.xml"), "-o",
                        str(tmp_path / "i.exr"), "--no-progress", "--spp", "1", *extra],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_render_imports_no_plotting_library_and_no_other_command(tmp_path):
    """The PNG preview is written by Mitsuba's Bitmap: no matplotlib (0.5 s), and nothing on the path
    imports colour-science or SciPy; the command line imports the render command's modules only.
    Negative control: --photometric needs colour-science (K_m), and the same check sees it."""
    # commands.cluster: render's --scheduler option (it imports nothing of Dask unless one is named)
    assert _imported(tmp_path) == ["steradian.commands.cluster", "steradian.commands.falsecolor",
                                   "steradian.commands.options", "steradian.commands.render"]
    assert "colour" in _imported(tmp_path, "--photometric")


def test_the_png_preview_is_the_exr_in_srgb(tmp_path):
    from PIL import Image

    from steradian import preview

    out = tmp_path / "p.exr"
    assert run_cli("render", DATA / "noisy.xml", "-o", out, "--spp", 2, "--exposure", "auto") == 0
    shown = np.asarray(Image.open(out.with_suffix(".png")).convert("RGB"))
    expected = preview.to_srgb8(exr.read(out)["radiance"].data, "auto")
    assert shown.shape == expected.shape and np.array_equal(shown, expected)
    assert len(np.unique(shown)) > 1  # not a flat image, which any writer would get right
