"""The analysis behind benchmarks/bench_time_to_error.py and bench_scaling.py on fake results (no timing
assertions): the fit's time to an error, the reference-noise correction, the generated Markdown section
and chart, and the PLY mesh of the triangle-count sweep."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import _convergence as cv  # noqa: E402
import bench_scaling  # noqa: E402


def _points(err_of, time_of, spps=(1, 4, 16, 64, 256)):
    return [cv.Point(n, time_of(n), 0.0, err_of(n), 0.0, 4) for n in spps]


def test_fit_reads_the_time_to_an_error_off_the_two_lines():
    # err = 0.1 spp^-1/2 and t = 0.01 s + 1 ms per spp: 1 % at 100 spp, 0.11 s; 0.1 % at 1e4 spp, 10.01 s;
    # efficiency 1 / (a^2 t1) = 1 / (0.01 * 1e-3) = 1e5 s^-1.
    f = cv.fit(_points(lambda n: 0.1 / np.sqrt(n), lambda n: 0.01 + 1e-3 * n))
    assert f["slope"] == pytest.approx(-0.5, abs=1e-9)
    assert f["spp"][1e-2] == pytest.approx(100.0, rel=1e-9)
    assert f["fitted"][1e-2] == pytest.approx(0.11, rel=1e-9)
    assert f["fitted"][1e-3] == pytest.approx(10.01, rel=1e-9)
    assert f["efficiency"] == pytest.approx(1e5, rel=1e-9)
    assert f["measured"][1e-2] == pytest.approx(0.01 + 0.256)  # first point at <= 1 %: 256 spp (0.625 %)
    assert f["measured"][1e-3] is None


def test_fit_refuses_to_extrapolate_a_biased_method():
    # Negative control: an error that levels off at 5 % (a bias) has slope ~0: no time, no efficiency.
    f = cv.fit(_points(lambda n: 0.05 + 0.1 / np.sqrt(n) * 1e-3, lambda n: 1e-3 * n))
    assert abs(f["slope"]) < 0.01
    assert f["fitted"] == {1e-2: None, 1e-3: None} and f["efficiency"] is None


def test_fit_sees_an_error_that_levels_off_at_the_end():
    # A 1 % bias under a noise of 0.1 spp^-1/2: the slope over all points (-0.39) is near -1/2, that of the
    # last two (-0.22) is not; 1 % is unreachable, so no fitted time.
    f = cv.fit(_points(lambda n: np.sqrt(0.01 ** 2 + 0.01 / n), lambda n: 1e-3 * n))
    assert abs(f["slope"] + 0.5) <= cv.SLOPE_TOLERANCE and f["last_slope"] > -0.3
    assert f["kind"] is None and f["fitted"][1e-2] is None


def test_fit_follows_a_steeper_free_slope():
    # err = 0.1 spp^-3/4 (jittered sampling of an edge): 1 % at 10^(4/3) = 21.5 spp along the free slope.
    f = cv.fit(_points(lambda n: 0.1 * n ** -0.75, lambda n: 1e-3 * n))
    assert f["kind"] == "free slope" and f["slope"] == pytest.approx(-0.75)
    assert f["spp"][1e-2] == pytest.approx(10 ** (4 / 3), rel=1e-9) and f["efficiency"] is None


def test_relative_mse_subtracts_the_reference_variance():
    rng = np.random.default_rng(1)
    truth = np.full((64, 64, 3), 2.0)
    ref_var = np.full(truth.shape, 0.01 ** 2)
    ref = truth + rng.normal(0, 0.01, truth.shape)
    img = truth + rng.normal(0, 0.02, truth.shape)
    # exact answer: Var img / r^2 = 0.02^2 / 4 = 1e-4; the residual noise of the estimate over 12288 values
    # is about sqrt(2 / 12288) * (0.02^2 + 0.01^2) / 4 = 1.6e-6, so 1e-5 is six standard errors.
    assert cv.relative_mse(img, ref, ref_var) == pytest.approx(1e-4, abs=1e-5)
    # negative control: without the correction the reference's variance (2.5e-5) is counted as error
    assert cv.relative_mse(img, ref) == pytest.approx(1.25e-4, abs=1e-5)
    mask = np.zeros((64, 64), bool)
    mask[:8] = True
    assert cv.relative_error(img, ref, ref_var, mask) == pytest.approx(0.01, rel=0.1)
    with pytest.raises(ValueError, match="shape"):
        cv.relative_mse(img[:2], ref)


def test_sweep_averages_the_squared_error_over_repetitions():
    calls = []

    def render(spp, seed):
        calls.append((spp, seed))
        return np.full(3, 1.0 + (0.1 if seed % 2 else -0.1) / np.sqrt(spp))

    pts = cv.sweep(render, lambda img: cv.relative_mse(img, np.ones(3)), [1, 4], reps=2)
    assert [p.spp for p in pts] == [1, 4] and len(calls) == 1 + 4  # one warm-up
    assert len({seed for _, seed in calls}) == len(calls)
    assert [p.error for p in pts] == pytest.approx([0.1, 0.05])


def test_section_is_replaced_not_duplicated(tmp_path):
    doc = tmp_path / "performance.md"
    doc.write_text("# Performance\n\n## Old section\n\ntext\n\n## References\n\n- [x]\n")
    cv.replace_section(doc, "demo", "## Demo\n\nfirst")
    cv.replace_section(doc, "demo", "## Demo\n\nsecond")
    text = doc.read_text()
    assert text.count("begin generated: demo") == 1 and "second" in text and "first" not in text
    assert text.index("## Old section") < text.index("## Demo") < text.index("## References")
    assert text.endswith("- [x]\n")
    assert "text\n\n<!-- begin generated: demo -->" in text and "end generated: demo -->\n\n## References" in text
    cv.replace_section(doc, "other", "## Other")  # a second section: its own block, a blank line between
    text = doc.read_text()
    assert "end generated: demo -->\n\n<!-- begin generated: other -->" in text and text.count("## Demo") == 1


def test_chart_and_table_from_fake_curves(tmp_path):
    good = cv.Curve("g", "scene A", "mis", _points(lambda n: 0.2 / np.sqrt(n), lambda n: 1e-3 * n))
    biased = cv.Curve("g", "scene A", "flat", _points(lambda n: 0.3, lambda n: 1e-3 * n))
    other = cv.Curve("g", "scene B", "bsdf", _points(lambda n: 2.0 / np.sqrt(n), lambda n: 2e-3 * n))
    png = tmp_path / "chart.png"
    cv.chart([good, biased, other], png, "fake")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = cv.markdown_table([good, biased]).splitlines()
    assert len(rows) == 4
    assert "| 400 | 400 ms | 1 |" in rows[2]  # spp to 1 %: (0.2 / 0.01)^2 at 1 ms per spp; the fastest of A
    assert rows[3].count("| - |") >= 3  # the biased curve: no fitted times, no efficiency


def test_grid_ply_has_the_triangles_it_reports(tmp_path):
    path = tmp_path / "grid.ply"
    n = bench_scaling.write_grid_ply(path, 3)
    data = path.read_bytes()
    header, _, body = data.partition(b"end_header\n")
    assert n == 18 and b"element vertex 16" in header and b"element face 18" in header
    assert len(body) == 16 * 12 + 18 * 13
    faces = np.frombuffer(body[16 * 12:], dtype=[("n", "u1"), ("i", "<i4", 3)])
    assert (faces["n"] == 3).all() and faces["i"].max() == 15 and faces["i"].min() == 0
