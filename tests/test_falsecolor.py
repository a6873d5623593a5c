"""False colour (steradian.luminaires.falsecolor, ``steradian falsecolor``, ``render --falsecolor``)."""

from __future__ import annotations

import numpy as np
import pytest

from steradian import commands as cli
from steradian import exr
from steradian.errors import SteradianError
from steradian.luminaires.falsecolor import read_layer, scalar_image

PNG = b"\x89PNG\r\n\x1a\n"


def test_scalar_image_weights_rgb_by_rec709_and_picks_channels():
    data = np.zeros((2, 3, 3))
    data[..., 0], data[..., 1], data[..., 2] = 1.0, 2.0, 4.0
    img, what = scalar_image(data, ["R", "G", "B"])
    assert np.allclose(img, 0.2126 * 1 + 0.7152 * 2 + 0.0722 * 4, rtol=1e-4) and "Rec. 709" in what
    # Negative control: the plain channel mean is another figure.
    assert not np.allclose(img, data.mean(axis=-1), rtol=1e-2)
    assert np.allclose(scalar_image(data, ["R", "G", "B"], "B")[0], 4.0)
    with pytest.raises(SteradianError, match="no channel 'Y'; channels available: R, G, B"):
        scalar_image(data, ["R", "G", "B"], "Y")


@pytest.fixture
def exr_file(tmp_path):
    y, x = np.mgrid[0:20, 0:30]
    path = tmp_path / "e.exr"
    exr.write(path, {"irradiance": (x + 1.0)[..., None], "irradiance_stderr": np.full((20, 30, 1), 0.1)},
              units={"irradiance": "W m^-2"}, channels={"irradiance": ["Y"], "irradiance_stderr": ["Y"]})
    return path


def test_figure_scale_follows_the_data_and_is_labelled_in_the_unit():
    from steradian.figures import figure_png
    from steradian.luminaires.charts import falsecolor_figure

    img = np.linspace(1, 1000, 600).reshape(20, 30)
    fig = falsecolor_figure(img, "lx", "illuminance")
    im = fig.axes[0].images[0]
    assert (im.norm.vmin, im.norm.vmax) == (0.0, 1000.0) and fig.axes[1].get_ylabel() == "illuminance (lx)"
    figure_png(fig)
    fig = falsecolor_figure(img, "cd m^-2", "luminance", log=True)
    im = fig.axes[0].images[0]
    assert im.norm.vmin == pytest.approx(np.percentile(img, 1)) and "log" in fig.axes[1].get_ylabel()
    assert type(im.norm).__name__ == "LogNorm"
    figure_png(fig)


def test_cli_writes_the_png_of_the_primary_or_named_layer(exr_file, tmp_path, capsys):
    out = tmp_path / "fc.png"
    assert cli.main(["falsecolor", str(exr_file), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG
    assert "irradiance: channel Y, W m^-2, linear scale" in capsys.readouterr().out
    assert cli.main(["falsecolor", str(exr_file), "--layer", "irradiance_stderr", "--log"]) == 0
    assert (tmp_path / "e_falsecolor.png").read_bytes()[:8] == PNG
    assert read_layer(exr_file, "irradiance_stderr").units == "W m^-2"


def test_cli_refuses_a_missing_layer_and_a_bad_file_in_one_line(exr_file, tmp_path, capsys):
    out = tmp_path / "no.png"
    assert cli.main(["falsecolor", str(exr_file), "--layer", "radiance", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(exr_file) in err and "'radiance'" in err
    assert "layers available: irradiance, irradiance_stderr" in err
    bad = tmp_path / "bad.exr"
    bad.write_bytes(exr_file.read_bytes()[:200])  # truncated
    assert cli.main(["falsecolor", str(bad), "--layer", "irradiance", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(bad) in err and "layer irradiance" in err
    assert cli.main(["falsecolor", str(tmp_path / "none.exr"), "-o", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.exists()


def test_render_falsecolor_writes_the_first_layer(tmp_path, capsys):
    from steradian.paths import scene

    out = tmp_path / "r.exr"
    assert cli.main(["render", str(scene("luminaires/desk_lamp.xml")), "-D", "res=24", "--spp", "4",
                     "--falsecolor", "log", "-o", str(out), "--no-progress", "--no-preview"]) == 0
    assert (tmp_path / "r_falsecolor.png").read_bytes()[:8] == PNG
    assert "radiance: Rec. 709" in capsys.readouterr().out


def test_every_band_is_labelled_and_the_title_gives_min_avg_max():
    from steradian.luminaires.charts import BANDS, falsecolor_figure

    img = np.linspace(1, 1000, 600).reshape(20, 30)
    for log in (False, True):
        fig = falsecolor_figure(img, "lx", "illuminance", log=log, title="floor")
        bar = fig.axes[1]
        ticks = np.asarray(bar.get_yticks())
        assert ticks.size == BANDS + 1 and fig.axes[0].images[0].cmap.N == BANDS  # one label per band edge
        labels = [float(t.get_text()) for t in bar.get_yticklabels()]
        assert labels == pytest.approx(ticks, rel=5e-3)  # 3 significant figures of each edge
        steps = np.diff(np.log(ticks)) if log else np.diff(ticks)
        assert np.allclose(steps, steps[0])  # equal bands (in log with --log)
        title = fig.axes[0].get_title()
        assert title.startswith("floor: ") and f"min 1, avg {img.mean():.4g}, max 1000 lx" in title
