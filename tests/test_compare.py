"""steradian compare (A.exr against B.exr or an analytic case), the charts and the self-contained reports."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

from steradian import commands as cli, exr
from steradian.compare import charts
from steradian.compare import compare as cmp
from steradian.paths import scene

ENCLOSURE = str(scene("validation/enclosure_cube.xml"))


def _embedded_pngs(html: str) -> list[bytes]:
    srcs = re.findall(r"<img [^>]*src='([^']*)'", html)
    assert srcs, "no images in the report"
    out = []
    for s in srcs:
        assert s.startswith("data:image/png;base64,"), s[:60]  # nothing to fetch: one file
        out.append(base64.b64decode(s.split(",", 1)[1]))
    return out


def test_compare_arrays_statistics_by_hand():
    b = np.full((4, 5, 3), 2.0)
    a = b * 1.02
    c = cmp.compare_arrays(a, b)
    assert c.mean_rel_error == pytest.approx(0.02, rel=1e-12)
    assert c.max_rel_error == pytest.approx(0.02, rel=1e-12)
    assert c.rmse == pytest.approx(0.04, rel=1e-12)
    assert c.rel_rmse == pytest.approx(0.02, rel=1e-12)
    assert c.z is None and c.consistent is None


def test_z_test_on_synthetic_pass_means():
    # Two independent 16-pass estimates of the same image: consistent; one of them 2 %
    # high with 0.5 % per-pixel noise: no pixel needs to cross the Sidak bound, the
    # pooled bias test must catch it.
    rng = np.random.default_rng(3)
    truth = np.full((32, 32), 1.0)
    sig = 0.005
    a = truth + rng.normal(0, sig, truth.shape)
    b = truth + rng.normal(0, sig, truth.shape)
    s = np.full(truth.shape, sig)
    assert cmp.compare_arrays(a, b, s, s, dof=15).consistent is True
    c = cmp.compare_arrays(a * 1.02, b, s, s, dof=15)
    assert c.consistent is False
    assert c.z_summary["max_abs_z"] < 2 * c.z_summary["sidak_bound"]
    # A local error: one pixel 20 % off.
    a2 = a.copy()
    a2[5, 7] *= 1.2
    assert cmp.compare_arrays(a2, b, s, s, dof=15).consistent is False


def test_size_mismatch_is_an_error():
    with pytest.raises(cmp.CompareError, match="cannot compare"):
        cmp.compare_arrays(np.ones((4, 4)), np.ones((4, 5)))


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    """Three renders of the closed cube (rho 0.5): two correct ones with different seeds, one 2 % too bright."""
    d = tmp_path_factory.mktemp("renders")
    common = ["--spp", "2048", "--passes", "16", "--no-preview", "--no-progress", "-D", "rho=0.5"]
    paths = {}
    for name, extra in (("a", ["--seed", "1"]), ("b", ["--seed", "2"]), ("bright", ["--seed", "3", "-D", "Le=1.02"])):
        p = d / f"{name}.exr"
        assert cli.main(["render", ENCLOSURE, "-o", str(p)] + common + extra) == 0
        paths[name] = p
    return paths


def _rel_noise(pa, pb):
    """Per-pixel relative sd of A - B (channel-mean images) from the EXRs' stderr layers, and the pixel count."""
    fa, fb = exr.read(pa), exr.read(pb)
    b = fb["radiance"].data.mean(-1)
    s = np.hypot(fa["radiance_stderr"].data.mean(-1), fb["radiance_stderr"].data.mean(-1)) / b
    return float(np.mean(s)), b.size


def test_compare_two_correct_renders_is_consistent(renders, tmp_path, capsys):
    assert cli.main(["compare", str(renders["a"]), str(renders["b"]), "-o", str(tmp_path)]) == 0
    assert "consistent" in capsys.readouterr().out
    summary = json.loads((tmp_path / "comparison.json").read_text())
    assert summary["z_test"]["consistent"] is True
    # E|A - B|/B = sqrt(2/pi) s for unbiased normal noise of relative sd s (from the stderr layers, not a
    # tuned 1 %): 1.5 s leaves room for the sd-of-mean-of-channels approximation; 2 % bias is far above it.
    s, _ = _rel_noise(renders["a"], renders["b"])
    assert summary["mean_rel_error"] < 1.5 * s < 0.02
    assert (tmp_path / "relerr.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "zmap.png").is_file()
    html = (tmp_path / "index.html").read_text()
    assert len(_embedded_pngs(html)) == 4  # error map, z map, A and B previews
    assert "images/" not in html


def test_compare_detects_two_percent(renders, tmp_path):
    assert cli.main(["compare", str(renders["bright"]), str(renders["b"]), "-o", str(tmp_path)]) == 1
    summary = json.loads((tmp_path / "comparison.json").read_text())
    assert summary["z_test"]["consistent"] is False
    # |1.02 T + e_a - T - e_b| / B ~ 0.02 + noise averaged over n pixels; bound 6 s / sqrt(n) + 2 s^2
    # (the 1/B bias), derived from the stderr layers instead of an unexplained abs=0.005.
    s, n = _rel_noise(renders["bright"], renders["b"])
    assert abs(summary["mean_rel_error"] - 0.02) < 6 * s / np.sqrt(n) + 2 * s * s + 0.02 * s


def test_compare_against_analytic_case(renders, tmp_path):
    assert cli.main(["compare", str(renders["a"]), "--analytic", "enclosure_cube-rho0.5", "-o", str(tmp_path)]) == 0
    assert cli.main(["compare", str(renders["bright"]), "--analytic", "enclosure_cube-rho0.5",
                     "-o", str(tmp_path / "bright")]) == 1
    s = json.loads((tmp_path / "comparison.json").read_text())
    assert "analytic enclosure_cube-rho0.5/whole view = 2" in s["B"]


def test_compare_usage_errors(renders, tmp_path, capsys):
    assert cli.main(["compare", str(renders["a"])]) == 2
    assert cli.main(["compare", str(renders["a"]), "--analytic", "point_plane"]) == 2
    assert "has no image" in capsys.readouterr().err
    other = tmp_path / "small.exr"
    exr.write(other, {"radiance": np.ones((4, 4, 3))})
    assert cli.main(["compare", str(renders["a"]), str(other), "-o", str(tmp_path)]) == 2


# --- validate through the command line --------------------------------------------------------

def test_validate_cli_writes_a_self_contained_report(tmp_path, capsys):
    code = cli.main(["validate", "--quick", "--cases", "point_plane,lambertian_disk", "-o", str(tmp_path),
                     "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    assert "checks pass" in out
    # --no-progress still says what happens: one line per case as it finishes (before the studies), one per study
    lines = out.splitlines()
    first = [i for i, line in enumerate(lines) if line.startswith("pass  point_plane: 4/4 checks")]
    study = [i for i, line in enumerate(lines) if line.startswith("study convergence lambertian_disk:")]
    assert first and study and first[0] < study[0], out
    data = json.loads((tmp_path / "results.json").read_text())
    assert {r["case"] for r in data["cases"]} == {"point_plane", "lambertian_disk"}
    html = (tmp_path / "index.html").read_text()
    pngs = _embedded_pngs(html)
    assert all(p[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert len(pngs) >= 3  # z-scores, convergence, speed against accuracy (+ previews)
    assert (tmp_path / "report.md").read_text().startswith("# steradian validation")
    # each case's tolerance reasoning, analytic expression and probe geometry; checks named by their point
    case = json.loads(scene("validation/point_plane.json").read_text())
    assert html.count(case["tolerance_why"][:60]) == 1
    assert "irradiance_point(I, h, sqrt(8))" in html and "point (2, 2, 0), normal (0, 0, 1)" in html
    assert "<td>point (0, 3, 0)</td>" in html and "<td>x=3</td>" in html  # the name stays, beside the point


def test_validate_cli_exits_1_on_a_failing_case(tmp_path, capsys):
    # A case whose analytic answer is 2 % off must fail, and the command exit 1.
    src = scene("validation/point_plane.json")
    data = json.loads(src.read_text())
    data["scene"] = str(scene("validation/point_plane.xml"))
    data["checks"] = data["checks"][1:2]
    data["checks"][0]["analytic"] = "1.02 * " + data["checks"][0]["analytic"]
    (tmp_path / "wrong.json").write_text(json.dumps(data))
    assert cli.main(["validate", "--quick", "--case-dir", str(tmp_path), "-o", str(tmp_path / "out"),
                     "--no-progress", "--no-studies"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  wrong: 0/1 checks" in out and "point (1, 0, 0): " in out
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["cases"][0]["verdict"] == "FAIL"


# --- charts ------------------------------------------------------------------------------------

def test_fit_loglog_slope_recovers_a_power_law():
    x = np.array([4, 16, 64, 256.0])
    slope, icpt = charts.fit_loglog_slope(x, 3.0 * x ** -0.5)
    assert slope == pytest.approx(-0.5, abs=1e-12) and 10 ** icpt == pytest.approx(3.0, rel=1e-12)


def test_charts_render():
    fig = charts.convergence_chart({"a": ([1, 4, 16], [1.0, 0.5, 0.25])})
    assert "slope -0.50" in fig.axes[0].get_legend().get_texts()[0].get_text()
    charts.close(fig)
    fig = charts.speed_accuracy_chart({"m1": {"seconds": [0.1, 0.4], "rms_rel_error": [0.1, 0.05]},
                                       "m2": {"seconds": [0.2, 0.8], "rms_rel_error": [0.2, 0.1]}})
    assert len(fig.axes[0].containers) == 2  # one curve per method (tests/test_report.py: the rest of the chart)
    charts.close(fig)


def test_compare_against_a_window_mean_case_is_per_pixel(tmp_path):
    # The white-furnace lobe's analytic value is a window mean over a sphere seen at
    # varying incidence; a correct render must be compared pixel by pixel with its own
    # analytic value: against the constant window mean, the rim window's albedo change
    # across it (~20 %) puts max |z| near 11, twice the Sidak bound (5.4), at these
    # settings. A 3 % darker lobe must still fail (pooled z ~ 15).
    furnace = str(scene("validation/white_furnace_phong.xml"))
    common = ["--spp", "256", "--passes", "16", "--no-preview", "--no-progress", "-D", "rho_d=0", "-D", "n=30"]
    rim = ["--analytic", "white_furnace_phong-lobe", "--check", "rim 4x16 px (theta 44-61 deg)"]
    good, dark = tmp_path / "good.exr", tmp_path / "dark.exr"
    assert cli.main(["render", furnace, "-o", str(good), "-D", "rho_s=1"] + common) == 0
    assert cli.main(["render", furnace, "-o", str(dark), "-D", "rho_s=0.97", "--seed", "5"] + common) == 0
    assert cli.main(["compare", str(good)] + rim + ["-o", str(tmp_path / "g")]) == 0
    assert cli.main(["compare", str(dark)] + rim + ["-o", str(tmp_path / "d")]) == 1
    small = tmp_path / "small.exr"
    exr.write(small, {"radiance": np.ones((32, 32, 3))})
    assert cli.main(["compare", str(small)] + rim + ["-o", str(tmp_path / "s")]) == 2


# --- what the comparison counts, and how it is shown -----------------------------------------

def test_pixels_zero_in_both_are_left_out_and_grey():
    # Half the image black sky in both: the mean relative error is that of the lit half (0.3 exactly),
    # not half of it; counting the sky as perfect matches would give 0.15 (the negative control).
    a = np.zeros((4, 8))
    b = np.zeros((4, 8))
    a[:, :4], b[:, :4] = 1.3, 1.0
    c = cmp.compare_arrays(a, b)
    assert c.excluded == {"zero in both": 16} and int(c.mask.sum()) == 16
    assert c.mean_rel_error == pytest.approx(0.3, rel=1e-12)
    assert np.isnan(c.rel_error[:, 4:]).all()  # NaN is drawn grey by error_map_figure
    assert cmp.compare_arrays(a + (b == 0), b + (b == 0)).mean_rel_error == pytest.approx(0.15, rel=1e-12)


def test_nan_pixels_are_counted_not_averaged_and_all_nan_is_an_error():
    a = np.ones((3, 3))
    a[0, 0] = np.nan
    c = cmp.compare_arrays(a, np.ones((3, 3)))
    assert c.excluded == {"not finite in A": 1} and np.isfinite(c.rmse) and c.rmse == 0.0
    with pytest.raises(cmp.CompareError, match="no pixels to compare .*9 not finite in A"):
        cmp.compare_arrays(np.full((3, 3), np.nan), np.ones((3, 3)))


def test_expected_spread_is_the_student_t_one():
    # t with 3 dof: std sqrt(3) = 1.732, P(|t| > 1.96) = 0.145 (the normal's 1 and 0.05 would be wrong).
    std, tail = cmp.expected_z_spread(3)
    assert std == pytest.approx(np.sqrt(3.0)) and tail == pytest.approx(0.1449, abs=2e-4)
    assert cmp.expected_z_spread(2)[0] == np.inf
    std, tail = cmp.expected_z_spread(None)
    assert std == 1.0 and tail == pytest.approx(0.05, abs=1e-4)


def test_z_map_colours_only_what_exceeds_the_bound():
    z = np.array([[0.0, 2.0, -2.0, 4.5, -4.5, np.nan, 700.0]])
    rgb = charts.z_map_rgb(z, bound=4.0)
    grey = np.ptp(rgb[0], axis=1) < 1e-9  # R = G = B
    assert grey.tolist() == [True, True, True, False, False, True, False]
    assert rgb[0, 3, 0] > rgb[0, 3, 2] and rgb[0, 4, 2] > rgb[0, 4, 0]  # red above, blue below
    assert rgb[0, 1].mean() > rgb[0, 0].mean() > rgb[0, 2].mean()  # +-2 within the +-5 scale are distinct
    assert np.ptp(charts.z_map_rgb(z, bound=800.0)[0, 6]) < 1e-9  # within a bound beyond the scale: grey


def _write_plain_rgb(path, rgb):
    import OpenEXR

    chans = {c: np.ascontiguousarray(rgb[..., i], np.float32) for i, c in enumerate("RGB")}
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, chans).write(str(path))


def test_plain_rgb_exr_is_one_radiance_like_layer(tmp_path, capsys):
    rgb = np.ones((4, 4, 3), np.float32)
    rgb[..., 2] = 3.0  # blue alone would compare 3 with 3; the channel mean 5/3 with 5/3 * 1.1
    _write_plain_rgb(tmp_path / "a.exr", rgb * 1.1)
    _write_plain_rgb(tmp_path / "b.exr", rgb)
    c = cmp.compare_files(tmp_path / "a.exr", tmp_path / "b.exr")
    assert c.layer == "radiance" and c.units == "" and c.colour[0].shape == (4, 4, 3)
    assert c.mean_rel_error == pytest.approx(0.1, rel=1e-6)
    assert any("units are unknown" in n for n in c.notes)
    assert cli.main(["compare", str(tmp_path / "a.exr"), str(tmp_path / "b.exr"), "-o", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "units unknown" in out and "radiance-like" in out
    assert not (tmp_path / "r" / "images" / "relerr.png").exists()  # written once, beside the report
    assert (tmp_path / "r" / "relerr.png").is_file()
    assert "units unknown" in (tmp_path / "r" / "index.html").read_text()


def test_nan_in_an_exr_is_reported_on_the_command_line(tmp_path, capsys):
    a = np.ones((4, 4, 3), np.float32)
    a[1, 1] = np.nan
    exr.write(tmp_path / "a.exr", {"radiance": a})
    exr.write(tmp_path / "b.exr", {"radiance": np.ones((4, 4, 3), np.float32)})
    assert cli.main(["compare", str(tmp_path / "a.exr"), str(tmp_path / "b.exr"), "-o", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "1 not finite in A" in out and "RMSE 0 " in out and "RMSE nan" not in out
    exr.write(tmp_path / "n.exr", {"radiance": np.full((4, 4, 3), np.nan, np.float32)})
    assert cli.main(["compare", str(tmp_path / "n.exr"), str(tmp_path / "b.exr"), "-o", str(tmp_path / "s")]) == 2
    assert "no pixels to compare" in capsys.readouterr().err
