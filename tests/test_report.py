"""compare.report: the Markdown twin keeps table columns intact; previews, check labels and command-line feedback."""

import pytest

from steradian.compare.report import Report


def test_pipes_in_cells_do_not_split_markdown_columns():
    r = Report("t")
    r.table(["|z| bound", "verdict"], [["4.71", "pass"]])
    header, rule, row = r.to_markdown().splitlines()[2:5]
    # Unescaped pipes are the column separators: as many in every line.
    count = lambda line: line.replace("\\|", "").count("|")
    assert count(header) == count(rule) == count(row) == 3
    assert "\\|z\\| bound" in header


def test_image_names_cannot_leave_the_images_folder(tmp_path):
    import numpy as np

    r = Report("t")
    r.image("../../escaped", np.zeros((2, 2, 3), np.uint8))
    r.image("speed-lambertian_disk", np.zeros((2, 2, 3), np.uint8))  # control: a plain name is kept as it is
    r.write(tmp_path / "out")
    assert not (tmp_path / "escaped.png").exists()
    assert sorted(p.name for p in (tmp_path / "out" / "images").iterdir()) == ["_.._escaped.png",
                                                                               "speed-lambertian_disk.png"]


# --- previews and command-line feedback --------------------------------------------------------

def test_auto_exposure_brings_the_lit_log_average_to_middle_grey():
    import numpy as np

    from steradian import preview

    img = np.zeros((4, 4, 3))
    img[:2] = 0.0098  # a dim spot (warnspot.xml's mean) on black: the black pixels must not count
    stops = preview.auto_exposure(img)
    assert stops == pytest.approx(np.log2(0.18 / 0.0098), rel=1e-12)
    lit = preview.to_srgb8(img, "auto")[0, 0, 0]
    assert lit == round(float(preview.srgb_encode(np.array(0.18))) * 255)  # 118: middle grey
    assert preview.to_srgb8(img, 0.0)[0, 0, 0] < 30  # negative control: at 0 stops it is nearly black
    assert preview.auto_exposure(np.zeros((2, 2, 3))) == 0.0


def test_version_and_each_commands_passes_default(capsys):
    from steradian import __version__, commands as cli

    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"steradian {__version__}"
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    helps = {name: next(a for a in sub[name]._actions if a.dest == "passes") for name in ("render", "shading")}
    helps["measure flux"] = next(a for a in next(a for a in sub["measure"]._actions if a.dest != "help"
                                                 and getattr(a, "choices", None)).choices["flux"]._actions
                                 if a.dest == "passes")
    for name, action in helps.items():
        assert f"(default {action.default})" in action.help, name
    assert helps["render"].default == 1 and helps["shading"].default == 4 and helps["measure flux"].default == 4


def test_check_labels_name_a_probe_by_its_point():
    from steradian.compare.validation.report import check_label

    assert check_label({"name": "x=3", "position": [0, 3, 0], "normal": [0, 0, 1]}) == "point (0, 3, 0)"
    assert check_label({"name": "x=2.83", "position": [2, 2, 0]}) == "point (2, 2, 0)"
    assert check_label({"name": "floor centre", "position": [2, 2, 0]}) == "floor centre, point (2, 2, 0)"
    assert check_label({"name": "wall (0, 2, 1.5)", "position": [0, 2, 1.5], "normal": [1, 0, 0]}) == \
        "wall (0, 2, 1.5) facing (1, 0, 0)"
    assert check_label({"name": "patch", "window": [0, 0, 4, 4]}) == "patch"


def test_z_chart_labels_clipped_bars_and_its_legend_covers_none():
    from steradian.compare import charts

    fig = charts.z_chart(["a", "b", "c", "d"], [136.0, 24.8, -0.5, 3.0], [4.0, 4.0, 4.0, 4.0])
    ax = fig.axes[0]
    # 136 and 24.8 are both beyond the axis (3 x the bound = 12) but do not look the same: each is labelled
    assert [t.get_text() for t in ax.texts] == ["+136 (clipped)", "+24.8 (clipped)"]
    assert "sigma_eff" in ax.get_xlabel()
    fig.canvas.draw()
    (legend,) = fig.legends
    assert ax.get_legend() is None
    assert legend.get_window_extent().y1 <= ax.get_window_extent().y0  # below the axes, over no bar
    charts.close(fig)


def test_top_level_images_are_written_once(tmp_path):
    import numpy as np

    r = Report("t")
    r.images_row([("relerr", np.zeros((2, 2, 3), np.uint8), "map")], top_level=True)
    r.image("preview", np.zeros((2, 2, 3), np.uint8))
    r.write(tmp_path)
    assert (tmp_path / "relerr.png").is_file() and not (tmp_path / "images" / "relerr.png").exists()
    assert (tmp_path / "images" / "preview.png").is_file()
    assert "](relerr.png)" in (tmp_path / "report.md").read_text()


def test_speed_accuracy_chart_draws_what_its_data_says():
    """Log-log, one curve per method with error bars, each point labelled with its spp, the -1/2 reference."""
    import numpy as np

    from steradian.compare import charts

    spp = [16, 64, 256]
    data = {m: {"spp": spp, "repetitions": 16, "seconds": [k * 1e-3 * n for n in spp],
                "seconds_stderr": [1e-4] * 3, "rms_rel_error": [e / np.sqrt(n) for n in spp],
                "rms_rel_error_stderr": [0.1 * e / np.sqrt(n) for n in spp]}
            for m, k, e in (("emitter sampling", 1.0, 0.01), ("BSDF sampling", 1.2, 0.2))}
    fig = charts.speed_accuracy_chart(data, title="case")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    bars = ax.containers
    assert len(bars) == 2 and all(b.has_xerr and b.has_yerr for b in bars)
    assert sorted(t.get_text() for t in ax.texts) == sorted(str(n) for n in spp * 2)
    (ref,) = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    x, y = (np.asarray(v, float) for v in ref.get_data())
    assert np.log(y[1] / y[0]) / np.log(x[1] / x[0]) == pytest.approx(-0.5)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("Monte Carlo" in t for t in labels) and any(t.startswith("BSDF sampling") for t in labels)
    assert "16 renders" in ax.get_xlabel()
    charts.close(fig)


def test_convergence_chart_draws_error_bars_where_given_and_keeps_its_legend_order():
    from steradian.compare import charts

    fig = charts.convergence_chart({"a": ([1, 4, 16], [1.0, 0.5, 0.25], [0.1, 0.05, 0.02]),
                                    "b": ([1, 4, 16], [2.0, 1.0, 0.5])})
    ax = fig.axes[0]
    assert [c.has_yerr for c in ax.containers] == [True, False]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["a (slope -0.50)", "spp^-0.5 (Monte Carlo)",
                                                                   "b (slope -0.50)"]
    charts.close(fig)


def test_table_column_shares_are_written_and_checked():
    rep = Report("t")
    rep.table(["a", "b"], [["x", "y"]], widths=[30, 70])
    html = rep.to_html()
    assert "<col style='width:30%'><col style='width:70%'>" in html and "table-layout:fixed" in html
    # a share per column, at most 100 % in all: anything else is refused, not drawn wrong
    for bad in ([30], [60, 60]):
        with pytest.raises(ValueError, match="one per column"):
            rep.table(["a", "b"], [["x", "y"]], widths=bad)
    plain = Report("t")
    plain.table(["a"], [["x"]])
    assert "<colgroup>" not in plain.to_html()
