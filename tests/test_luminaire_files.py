"""The IES LM-63 and EULUMDAT reader (steradian/luminaires/files.py): symmetry
expansion against a known function, and one-line errors naming file and line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from steradian.luminaires.files import MAX_ANGLES, LuminaireFileError, format_ies, read_photometry


def lobe(c_deg, g_deg):
    """A test distribution with both plane symmetries (C0-C180 and C90-C270), cd."""
    c, g = np.radians(c_deg), np.radians(g_deg)
    return 100.0 * np.cos(g / 2) ** 2 * (1.5 + np.cos(2 * c))


def lobe_c0(c_deg, g_deg):
    """Symmetric about the C0-C180 plane only."""
    c, g = np.radians(c_deg), np.radians(g_deg)
    return 100.0 * np.cos(g / 2) ** 2 * (1.5 + np.cos(c))


def lobe_c90(c_deg, g_deg):
    """Symmetric about the C90-C270 plane only."""
    c, g = np.radians(c_deg), np.radians(g_deg)
    return 100.0 * np.cos(g / 2) ** 2 * (1.5 + np.sin(c))


def lobe_none(c_deg, g_deg):
    c, g = np.radians(c_deg), np.radians(g_deg)
    return 100.0 * np.cos(g / 2) ** 2 * (1.5 + np.sin(c) * np.cos(c) + 0.3 * np.cos(c))


G = np.arange(0.0, 181.0, 10.0)


def write_ies(tmp_path, h, f, name="t.ies"):
    h = np.asarray(h, dtype=float)
    path = tmp_path / name
    path.write_text(format_ies(h, G, f(h[:, None], G[None, :]), lumens=1000.0))
    return path


@pytest.mark.parametrize("h, f, symmetry", [
    ([0.0], lambda c, g: 50 + 0 * c * g, "vertical axis"),
    (np.arange(0, 91, 15.0), lobe, "C0-C180 and C90-C270 planes"),
    (np.arange(0, 181, 15.0), lobe_c0, "C0-C180 plane"),
    (np.arange(90, 271, 15.0), lobe_c90, "C90-C270 plane"),
    (np.arange(0, 361, 15.0), lobe_none, "none"),
])
def test_ies_symmetries_expand_to_the_function(tmp_path, h, f, symmetry):
    p = read_photometry(write_ies(tmp_path, h, f))
    assert p.symmetry == symmetry and p.format == "IES LM-63-2002" and p.lamp_lumens == 1000.0
    assert p.c_angles[0] == 0 and p.c_angles[-1] == 360
    # rows at the grid's C angles are the function there (nodes map onto nodes): float rounding only
    np.testing.assert_allclose(p.candela, f(p.c_angles[:, None], G[None, :]), rtol=1e-8, atol=1e-9)


def test_wrong_symmetry_fails_the_expansion_check(tmp_path):
    # negative control: lobe_c0 stored as a quadrant table is not lobe_c0 on the full circle
    p = read_photometry(write_ies(tmp_path, np.arange(0, 91, 15.0), lobe_c0))
    assert not np.allclose(p.candela, lobe_c0(p.c_angles[:, None], G[None, :]), rtol=1e-3)


def ldt_text(isym, mc, f, g=G, flux=2000.0, factor=1.0):
    """A EULUMDAT file (format after [EULUMDAT]) of f in cd/klm for symmetry isym."""
    dc = 360.0 / mc
    c_all = np.arange(mc) * dc
    stored = {0: list(range(mc)), 1: [0], 2: list(range(mc // 2 + 1)),
              3: [(3 * mc // 4 + k) % mc for k in range(mc // 2 + 1)], 4: list(range(mc // 4 + 1))}[isym]
    lines = ["steradian test", "1", str(isym), str(mc), f"{dc:g}", str(len(g)), f"{g[1] - g[0]:g}", "report",
             "name", "number", "file.ldt", "date", "100", "50", "20", "90", "40", "0", "0", "0", "0", "100", "90",
             f"{factor:g}", "0", "1", "1", "LED", f"{flux:g}", "4000", "80", "20"]
    lines += ["0.5"] * 10 + [f"{c:g}" for c in c_all] + [f"{v:g}" for v in g]
    lines += [f"{v:.12g}" for i in stored for v in f(c_all[i], g)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("isym, f", [(0, lobe_none), (1, lambda c, g: 50 + 0 * c * g), (2, lobe_c0),
                                     (3, lobe_c90), (4, lobe)])
def test_ldt_symmetries_expand_to_the_function(tmp_path, isym, f):
    path = tmp_path / "t.ldt"
    path.write_text(ldt_text(isym, 24, f, flux=2000.0, factor=1.5))
    p = read_photometry(path)
    assert p.format == "EULUMDAT" and p.lamp_lumens == 2000.0
    # cd = cd/klm x 2000 lm / 1000 x conversion factor 1.5 [EULUMDAT]
    np.testing.assert_allclose(p.candela, 3.0 * f(p.c_angles[:, None], G[None, :]), rtol=1e-8, atol=1e-9)


# --- bad files: one line naming the file and the line -------------------------------------

GOOD = format_ies(np.array([0.0]), np.array([0.0, 45.0, 90.0]), np.array([[10.0, 5.0, 0.0]]), lumens=100.0)


def lines_of(text):
    return text.splitlines()


def edited(line_no, new):
    lines = lines_of(GOOD)
    lines[line_no - 1] = new
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, line, words", [
    (edited(2, "TEST steradian"), 2, "not a keyword line"),
    ("\n".join(lines_of(GOOD)[:-1]) + "\n", 8, "truncated"),
    (edited(9, "10 -5 0"), 9, "negative"),
    (GOOD + "7\n", 10, "inconsistent angle counts"),
    (edited(5, "1 100 1 3 2 1 2 0 0 0"), 9, "allowed ranges"),  # 2 horizontal angles: counts inconsistent
    (edited(5, "1 100 1 100000 1 1 2 0 0 0"), 5, "out of range"),   # absurd size, refused before reading
    (edited(5, "1 100 1 3 1 3 2 0 0 0"), 5, "type A (3) is not supported"),
    (edited(5, "1 100 1 3 1 2 2 0 0 0"), 7, "type B vertical angles 0..90 are not supported"),  # V from 0
    (edited(4, "TILT=lamp.tilt"), 4, "TILT=NONE or TILT=INCLUDE"),
    (edited(7, "0 90 45"), 7, "does not increase"),
    (edited(9, "10 x 0"), 9, "not a number"),
    (edited(9, "10 nan 0"), 9, "is not finite"),
])
def test_bad_ies_files_name_file_and_line(tmp_path, text, line, words):
    path = tmp_path / "bad.ies"
    path.write_text(text)
    with pytest.raises(LuminaireFileError) as e:
        read_photometry(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: line {line}: ") and words in msg, msg


def test_good_file_reads(tmp_path):
    # the control for the table above: the unedited file is fine
    path = tmp_path / "good.ies"
    path.write_text(GOOD)
    assert read_photometry(path).candela.tolist() == [[10.0, 5.0, 0.0], [10.0, 5.0, 0.0]]


@pytest.mark.parametrize("edit, line, words", [
    ((5, "0"), 6, "out of range"),                     # Ng = 0
    ((4, str(MAX_ANGLES + 1)), 4, "out of range"),     # absurd Mc
    ((3, "5"), 3, "out of range"),                     # Isym 5
    ((4, "6"), 4, "does not suit symmetry"),           # Mc not a multiple of 4 for Isym 4
])
def test_bad_ldt_headers(tmp_path, edit, line, words):
    lines = ldt_text(4, 24, lobe).splitlines()
    lines[edit[0] - 1 + (1 if edit[0] == 5 else 0)] = edit[1]
    path = tmp_path / "bad.ldt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LuminaireFileError) as e:
        read_photometry(path)
    assert str(e.value).startswith(f"{path}: line {line}: ") and words in str(e.value), str(e.value)


def test_bad_ldt_table(tmp_path):
    text = ldt_text(4, 24, lobe)
    lines = text.splitlines()
    path = tmp_path / "bad.ldt"
    path.write_text("\n".join(lines[:-3]) + "\n")
    with pytest.raises(LuminaireFileError, match=r"line \d+: .*truncated"):
        read_photometry(path)
    lines[-1] = "-1"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LuminaireFileError, match=rf"line {len(lines)}: intensity -1 is negative"):
        read_photometry(path)
    path.write_text(text + "5\n")
    with pytest.raises(LuminaireFileError, match=r"inconsistent angle counts"):
        read_photometry(path)


def test_unknown_extension_and_oversize(tmp_path, monkeypatch):
    with pytest.raises(LuminaireFileError, match="unknown luminaire file type"):
        read_photometry(tmp_path / "x.txt")
    import steradian.luminaires.files as lf
    monkeypatch.setattr(lf, "MAX_BYTES", 10)
    path = tmp_path / "big.ies"
    path.write_text(GOOD)
    with pytest.raises(LuminaireFileError, match="too large"):
        read_photometry(path)


def test_tilt_include_is_read_and_not_applied(tmp_path):
    lines = lines_of(GOOD)
    lines[3:4] = ["TILT=INCLUDE", "1", "3", "0 45 90", "1 0.9 0.8"]
    path = tmp_path / "tilt.ies"
    path.write_text("\n".join(lines) + "\n")
    assert read_photometry(path).candela.tolist() == [[10.0, 5.0, 0.0], [10.0, 5.0, 0.0]]
    lines[6] = "0 45"  # one tilt angle short: the rest shifts and the table no longer fits
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LuminaireFileError):
        read_photometry(path)


def test_written_ies_lines_stay_within_the_lm63_limit_and_read_back(tmp_path):
    from steradian.luminaires.files import format_ies

    c = np.arange(0.0, 361.0, 5.0)
    g = np.arange(0.0, 180.1, 2.5)
    cd = 1000.0 + 123.456789 * np.outer(np.cos(np.radians(c)), np.sin(np.radians(g)) ** 2)
    text = format_ies(c, g, cd, keywords={"OTHER": "word " * 120})
    assert max(len(line) for line in text.splitlines()) <= 256  # LM-63-2002: 256 characters a line
    assert text.count("[MORE]") >= 2
    path = tmp_path / "wide.ies"
    path.write_text(text)
    p = read_photometry(path)
    assert np.allclose(p.candela, cd, rtol=1e-8) and np.array_equal(p.gamma_angles, g)
    # Negative control: the same table on unwrapped 1200-character lines breaks the limit.
    assert max(len(" ".join(f"{v:.9g}" for v in row)) for row in cd) > 256


# --- IES photometric type B ------------------------------------------------------------------

def type_b_file(tmp_path, h, v, f, name="b.ies"):
    """An LM-63-2002 type B file (photometric type 2) of f(H, V) in cd, rows per H [LM63]."""
    rows = [" ".join(f"{f(a, b):.12g}" for b in v) for a in h]
    text = ["IESNA:LM-63-2002", "[TEST] type B", "TILT=NONE", f"1 -1 1 {len(v)} {len(h)} 2 2 0 0 0", "1 1 0",
            " ".join(f"{b:g}" for b in v), " ".join(f"{a:g}" for a in h)] + rows
    path = tmp_path / name
    path.write_text("\n".join(text) + "\n")
    return path


def test_type_b_table_is_kept_on_its_own_pole(tmp_path):
    # c = V + 90, gamma = 90 - H (ascending), candela[c, gamma] = I(H, V): a function telling H from V
    h, v = np.array([-90.0, -30.0, 0.0, 40.0, 90.0]), np.array([-90.0, -45.0, 0.0, 60.0, 90.0])
    f = lambda a, b: 300.0 + 2.0 * a + 0.5 * b  # noqa: E731
    p = read_photometry(type_b_file(tmp_path, h, v, f))
    assert p.photometric_type == "B" and p.symmetry == "none"
    np.testing.assert_array_equal(p.c_angles, v + 90.0)
    np.testing.assert_array_equal(p.gamma_angles, 90.0 - h[::-1])
    np.testing.assert_allclose(p.candela, f(90.0 - p.gamma_angles[None, :], p.c_angles[:, None] - 90.0), rtol=1e-12)
    # negative control: H and V exchanged is another table
    assert not np.allclose(p.candela, f(p.c_angles[:, None] - 90.0, 90.0 - p.gamma_angles[None, :]))


def test_type_b_lateral_symmetry_mirrors_h_about_zero(tmp_path):
    h, v = np.array([0.0, 30.0, 90.0]), np.array([-90.0, 0.0, 90.0])
    f = lambda a, b: 10.0 + abs(a) + 0.1 * b  # noqa: E731
    p = read_photometry(type_b_file(tmp_path, h, v, f))
    np.testing.assert_array_equal(p.gamma_angles, [0.0, 60.0, 90.0, 120.0, 180.0])
    np.testing.assert_allclose(p.candela, f(90.0 - p.gamma_angles[None, :], p.c_angles[:, None] - 90.0), rtol=1e-12)
    assert p.symmetry == "H0 plane (lateral)"


# --- hostile files: special files, float32 overflow, foreign text ---------------------------

@pytest.mark.parametrize("target", ["/dev/zero", "fifo"])
def test_a_luminaire_file_that_is_a_device_or_fifo_is_refused(tmp_path, target):
    import os

    path = tmp_path / "lamp.ies"
    if target == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to(target)
    with pytest.raises(LuminaireFileError, match="not a regular file") as e:
        read_photometry(path)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("edit, words", [
    ((9, "1e300 5 0"), "intensity 1e+300 x candela multiplier x ballast factor 1 exceeds float32's range"),
    ((5, "1 100 1e300 3 1 1 2 0 0 0"), "x candela multiplier x ballast factor 1e+300 exceeds float32's range"),
])
def test_intensities_beyond_float32_are_refused_before_they_are_stored(tmp_path, edit, words):
    path = tmp_path / "big.ies"
    path.write_text(edited(*edit))
    with pytest.raises(LuminaireFileError) as e:
        read_photometry(path)
    assert words in str(e.value) and str(e.value).startswith(f"{path}: line 9: "), str(e.value)


def test_intensities_at_float32s_edge_still_read(tmp_path):
    # the control: 3e38 cd fits float32 (largest 3.4028e38) and is stored as it is
    path = tmp_path / "edge.ies"
    path.write_text(edited(9, "3e38 5 0"))
    p = read_photometry(path)
    assert np.isfinite(np.float32(p.candela.max())) and p.candela.max() == 3e38


def test_ldt_flux_times_factor_beyond_float32_is_refused(tmp_path):
    path = tmp_path / "big.ldt"
    path.write_text(ldt_text(1, 24, lambda c, g: 50 + 0 * c * g, flux=1e300, factor=1e10))
    with pytest.raises(LuminaireFileError, match="lamp flux / 1000 lm x conversion factor .* exceeds float32"):
        read_photometry(path)


_SECRET = st.text(alphabet="abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_#@", min_size=6, max_size=30)


@settings(max_examples=30, deadline=None)
@given(secret=_SECRET, line_no=st.sampled_from([2, 4, 5, 7, 9]))
def test_errors_never_echo_the_files_text(tmp_path_factory, secret, line_no):
    # A scene may name a file outside its folder (../secret/private.ldt): what is read there must
    # not come back in a message. Every header, angle and table line replaced by a secret is refused
    # by line number and expectation only.
    path = tmp_path_factory.mktemp("echo") / "private.ies"
    path.write_text(edited(line_no, secret))
    with pytest.raises(LuminaireFileError) as e:
        read_photometry(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: line ") and secret not in msg.replace(str(path), ""), msg


@settings(max_examples=20, deadline=None)
@given(secret=_SECRET, line_no=st.sampled_from([3, 4, 6, 24, 26, 43]))
def test_ldt_errors_never_echo_the_files_text(tmp_path_factory, secret, line_no):
    lines = ldt_text(1, 24, lambda c, g: 50 + 0 * c * g).splitlines()
    lines[line_no - 1] = secret
    path = tmp_path_factory.mktemp("echo") / "private.ldt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LuminaireFileError) as e:
        read_photometry(path)
    assert secret not in str(e.value).replace(str(path), ""), str(e.value)


def test_a_utf8_byte_order_mark_is_not_part_of_the_company_name(tmp_path):
    # Some tools write EULUMDAT files with a UTF-8 byte-order mark; read as latin-1 it would become three
    # characters of the company field (cleaned to "???" in the metadata) instead of nothing.
    from steradian.luminaires.files import format_ldt

    text = format_ldt([0.0], [0.0, 90.0], [[100.0, 0.0]], 500.0, 100.0, {"company": "Example GmbH"}, isym=1)
    (tmp_path / "bom.ldt").write_bytes(b"\xef\xbb\xbf" + text.encode("ascii"))
    (tmp_path / "plain.ldt").write_bytes(text.encode("ascii"))
    bom, plain = read_photometry(tmp_path / "bom.ldt"), read_photometry(tmp_path / "plain.ldt")
    assert dict(bom.metadata["keywords"])["MANUFAC"] == "Example GmbH" == dict(plain.metadata["keywords"])["MANUFAC"]
    assert np.array_equal(bom.candela, plain.candela)
