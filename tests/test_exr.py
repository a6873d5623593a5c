"""Radiometric EXR: layers, units, header round trip and atomic writes."""

from __future__ import annotations

import os

import numpy as np
import pytest

from steradian import exr


def test_float32_values_round_trip_bit_exactly(tmp_path):
    rng = np.random.default_rng(1)
    # Include subnormals, huge values and zero: lossless ZIP must keep every bit.
    data = rng.standard_normal((5, 7, 3)).astype(np.float32) * np.float32(1e3)
    data[0, 0] = [np.float32(1e-42), np.finfo(np.float32).max, 0.0]
    path = exr.write(tmp_path / "a.exr", {"radiance": data})
    back = exr.read(path)["radiance"]
    assert back.data.dtype == np.float32
    assert np.array_equal(back.data.view(np.uint32), data.view(np.uint32))
    assert back.channels == ["R", "G", "B"]


def test_units_and_layer_names_follow_the_convention(tmp_path):
    rad = np.ones((2, 3, 3), np.float32)
    irr = np.full((2, 3, 1), 2.0, np.float32)
    path = exr.write(tmp_path / "b.exr", {"radiance": rad, "radiance_stderr": rad * 0, "irradiance": irr})
    import OpenEXR

    names = set(OpenEXR.File(str(path), separate_channels=True).channels())
    assert names == {"radiance.R", "radiance.G", "radiance.B", "radiance_stderr.R", "radiance_stderr.G",
                     "radiance_stderr.B", "irradiance.Y"}
    f = exr.read(path)
    assert f.header["quantity"] == "radiance"
    assert f.header["units"] == "W m^-2 sr^-1"
    assert f["radiance_stderr"].units == "W m^-2 sr^-1"
    assert f["irradiance"].units == "W m^-2"
    assert list(f.layers) == ["radiance", "radiance_stderr", "irradiance"]


def test_header_values_round_trip_exactly(tmp_path):
    header = {"spp": 1024, "render_seconds": 0.1 + 0.2, "seed": 2**40, "nonphysical": ["decay a=1"],
              "versions": {"mitsuba": "3.9.1"}, "interrupted": False}
    f = exr.read(exr.write(tmp_path / "c.exr", {"flux": np.zeros((1, 1))}, header=header))
    for key, value in header.items():
        assert f.header[key] == value, key
    assert f.header["units"] == "W"


def test_a_failed_write_keeps_the_earlier_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "keep.exr"
    exr.write(path, {"radiance": np.full((2, 2, 3), 7.0, np.float32)})
    before = path.read_bytes()

    import OpenEXR

    def broken_write(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(OpenEXR.File, "write", broken_write)
    with pytest.raises(OSError):
        exr.write(path, {"radiance": np.zeros((2, 2, 3), np.float32)})
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["keep.exr"]


def test_mismatched_layer_shapes_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="layer 'b'"):
        exr.write(tmp_path / "d.exr", {"a": np.zeros((2, 2)), "b": np.zeros((3, 2))})
    assert not (tmp_path / "d.exr").exists()


def test_reading_a_missing_or_broken_file_names_it(tmp_path):
    from steradian.errors import SteradianError

    with pytest.raises(SteradianError, match="does not exist"):
        exr.read(tmp_path / "none.exr")
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"not an exr")
    with pytest.raises(SteradianError, match="bad.exr"):
        exr.read(bad)


@pytest.mark.parametrize("keep", [0.25, 0.9, -10])
def test_an_exr_cut_anywhere_is_one_line(tmp_path, keep):
    # Cut inside the pixel data, OpenEXR opens the file and then reports "file has 0 parts"
    # (a ValueError) on the first read: that too is the one-line refusal.
    from steradian.errors import SteradianError

    whole = tmp_path / "whole.exr"
    exr.write(whole, {"radiance": np.ones((8, 8, 3), np.float32)})
    data = whole.read_bytes()
    cut = tmp_path / "cut.exr"
    cut.write_bytes(data[:int(len(data) * keep)] if keep > 0 else data[:keep])
    with pytest.raises(SteradianError, match="cut.exr: not a readable EXR file, or a truncated one") as e:
        exr.read(cut)
    assert "\n" not in str(e.value)
    assert exr.read(whole).layers["radiance"].data.shape == (8, 8, 3)  # the control: the whole file reads


def test_outputs_get_the_mode_a_plain_open_would_give(tmp_path):
    # The temporary file is created 0600; the renamed result must honour the umask instead.
    umask = os.umask(0o022)
    try:
        path = exr.write(tmp_path / "m.exr", {"radiance": np.zeros((1, 1, 3), np.float32)})
    finally:
        os.umask(umask)
    assert (path.stat().st_mode & 0o777) == 0o644


@pytest.mark.parametrize("n, names", [(1, ["Y"]), (3, ["R", "G", "B"]), (4, ["R", "G", "B", "A"]),
                                      (2, ["ch00", "ch01"])])
def test_channel_suffixes_come_from_the_one_list_of_output_channels(tmp_path, n, names):
    """exr names a layer's channels by steradian.spectral.channel_names, which also names the
    measurements' output channels (color_channels: Y or R, G, B)."""
    from steradian import spectral

    assert spectral.channel_names(n) == names
    f = exr.read(exr.write(tmp_path / "c.exr", {"radiance": np.zeros((1, 2, n), np.float32)}))
    assert f["radiance"].channels == names


def test_color_channels_follow_the_variant(mi_any):
    from steradian import spectral

    rgb = ["Y"] if mi_any.is_monochromatic else ["R", "G", "B"]
    assert spectral.color_channels() == spectral.color_channels(False) == rgb
    assert spectral.color_channels(True) == ["Y"]
