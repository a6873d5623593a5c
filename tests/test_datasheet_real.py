"""Datasheet figures and exports on real manufacturers' luminaire files, checked against the files'
own tables with computations written here (a small reader of the raw numbers, the plane pairs'
profiles, the flux integral), not with the code under test.

The files are listed with their public repository, commit, path, licence and SHA-256 in
tests/data/luminaires/SOURCES.md; they are not shipped (the folder tests/data/luminaires/real/ is
git-ignored), so `make test` does not collect this module (tests/conftest.py) and
`make check-real-luminaires` runs it, failing where a file is missing. The same checks on synthetic
files with the same features run in `make test` (tests/test_datasheet.py)."""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from steradian import commands as cli

DATA = Path(__file__).parent / "data" / "luminaires"
REAL = DATA / "real"


def _sources() -> dict[str, str]:
    """{file: sha256} from the table of SOURCES.md."""
    rows = [r for r in (DATA / "SOURCES.md").read_text().splitlines() if r.startswith("| `")]
    out = {}
    for r in rows:
        cells = [x.strip() for x in r.strip("|").split("|")]
        out[cells[0].strip("`")] = cells[5]
    return out


SOURCES = _sources()


def real_file(name: str) -> Path:
    path = REAL / name
    if not path.is_file():
        pytest.fail(f"{path} is not here (not shipped; tests/data/luminaires/SOURCES.md says where it is from)")
    assert hashlib.sha256(path.read_bytes()).hexdigest() == SOURCES[name], f"{path} is not the file SOURCES.md names"
    return path


# --- an independent reader of the raw tables (LM-63 [LM63], EULUMDAT after Ashdown 1998) ------------

def raw_table(path: Path):
    """``(c_stored, gamma, cd, symmetry, lamp_lm, text)``: the file's stored planes in cd, the symmetry
    as 'none', 'rot', 'c0' (C0-C180 plane), 'c90' (C90-C270 plane) or 'quad' (both)."""
    text = path.read_bytes().decode("latin-1")
    if path.suffix.lower() == ".ldt":
        lines = text.lstrip("\ufeff\u00ef\u00bb\u00bf").splitlines()
        isym, mc, ng, n = int(lines[2]), int(lines[3]), int(lines[5]), int(lines[25])
        factor = float(lines[23])
        lamp = sum(float(lines[26 + 2 * n + k]) for k in range(n))
        i0 = 26 + 6 * n + 10
        c = np.array([float(x) for x in lines[i0:i0 + mc]])
        g = np.array([float(x) for x in lines[i0 + mc:i0 + mc + ng]])
        planes = {0: list(range(mc)), 1: [0], 2: list(range(mc // 2 + 1)),
                  3: [(3 * mc // 4 + k) % mc for k in range(mc // 2 + 1)], 4: list(range(mc // 4 + 1))}[isym]
        vals = np.array([float(x) for x in lines[i0 + mc + ng:] if x.strip()])
        cd = vals.reshape(len(planes), ng) * lamp / 1000.0 * factor
        sym = {0: "none", 1: "rot", 2: "c0", 3: "c90", 4: "quad"}[isym]
        return c[planes], g, cd, sym, lamp, text
    tokens = re.split(r"[\s,]+", text.split("TILT=NONE", 1)[1].strip())
    nums = [float(t) for t in tokens]
    lamps, lumens, mult, nv, nh = nums[0], nums[1], nums[2], int(nums[3]), int(nums[4])
    ballast = nums[10]
    v = np.array(nums[13:13 + nv])
    h = np.array(nums[13 + nv:13 + nv + nh])
    cd = np.array(nums[13 + nv + nh:13 + nv + nh + nv * nh]).reshape(nh, nv) * mult * ballast
    sym = {(0, 0): "rot", (0, 90): "quad", (0, 180): "c0", (90, 270): "c90", (0, 360): "none"}[(h[0], h[-1])]
    return h, v, cd, sym, (lamps * lumens if lumens > 0 else None), text


#: The C angles equivalent to C under each symmetry (mirror images) [LM63] [EULUMDAT].
IMAGES = {"none": lambda x: [x], "c0": lambda x: [x, -x], "c90": lambda x: [x, 180.0 - x],
          "quad": lambda x: [x, -x, 180.0 - x, x - 180.0]}


def intensity_at(raw, c_deg: float) -> np.ndarray:
    """I(gamma) of the file in the half plane C = ``c_deg``: a stored plane or its mirror image."""
    c, _, cd, sym, _, _ = raw
    if sym == "rot":
        return cd[0]
    for x in IMAGES[sym](c_deg):
        k = np.flatnonzero(np.isclose(np.mod(c, 360.0), x % 360.0, atol=1e-9))
        if k.size:
            return cd[k[0]]
    raise AssertionError(f"C = {c_deg} is not a node of the file")


def c_nodes(raw) -> np.ndarray:
    """C angles 0..360 of the file's planes and their mirror images ([0, 360] for a rotational file)."""
    if raw[3] == "rot":
        return np.array([0.0, 360.0])
    images = [x % 360.0 for c in raw[0] for x in IMAGES[raw[3]](float(c))]
    return np.append(np.unique(np.round(np.concatenate([images, [0.0]]), 9)), 360.0)


def full_table(raw, c_full):
    return np.array([intensity_at(raw, cc) for cc in c_full])


def symmetry_of_values(raw, rel=1e-6) -> str:
    """The symmetry the file's numbers have (whatever it declares), within ``rel`` of the peak:
    'rot', 'quad', 'c0', 'c90' or 'none' (the first that holds, in EULUMDAT's order 1, 4, 2, 3)."""
    if raw[3] == "rot":
        return "rot"
    c = c_nodes(raw)[:-1]
    t = full_table(raw, c)
    tol = rel * t.max()
    key = list(np.round(c, 6))

    def holds(f):
        try:
            idx = [key.index(round(f(x) % 360.0, 6)) for x in c]
        except ValueError:
            return False
        return bool(np.abs(t - t[idx]).max() <= tol)

    if np.abs(t - t[:1]).max() <= tol:
        return "rot"
    s0, s90 = holds(lambda x: -x), holds(lambda x: 180.0 - x)
    return "quad" if s0 and s90 else "c0" if s0 else "c90" if s90 else "none"


def trapezoid_flux(c, g, t) -> float:
    """Flux (lm): per cell dC x d(cos gamma) x the mean of its four corners (the exact integral of the
    interpolant bilinear in C and cos gamma that the photometric emitter uses)."""
    mu = np.cos(np.radians(g))
    dc = np.radians(np.diff(c))
    corners = t[:-1, :-1] + t[1:, :-1] + t[:-1, 1:] + t[1:, 1:]
    return float(np.sum(dc[:, None] * (mu[:-1] - mu[1:])[None, :] * corners / 4.0))


def spread_by_dense_walk(raw, plane: float, fraction: float, step: float = 0.001) -> float | None:
    """The angle between the 'fraction of the maximum' directions of the plane pair, about its
    maximum (RP-16), by walking a 0.001 degree grid of the circle (I linear in gamma between the file's
    nodes, dark outside its gamma range), at most 180 degrees."""
    g = raw[1]
    right, left = intensity_at(raw, plane), intensity_at(raw, plane + 180.0)

    def on(theta):
        theta = np.mod(theta, 360.0)
        gam = np.where(theta <= 180.0, theta, 360.0 - theta)
        prof = np.where(theta <= 180.0, np.interp(gam, g, right), np.interp(gam, g, left))
        return np.where((gam >= g[0]) & (gam <= g[-1]), prof, 0.0)

    theta = np.arange(0.0, 360.0, step)
    vals = on(theta)
    k = int(np.argmax(vals))
    level = fraction * vals[k]
    if not vals[k] > 0:
        return None
    n = len(theta)
    up = next((i for i in range(1, n) if vals[(k + i) % n] < level), None)
    down = next((i for i in range(1, n) if vals[(k - i) % n] < level), None)
    if up is None or down is None:
        return None
    return min((up + down) * step, 180.0)


def ascii_text(field: str) -> str:
    """A text field as the exports write untrusted text: printable ASCII, others as '?'."""
    return re.sub(r"[^\x20-\x7e]", "?", field.strip())


# --- the checks --------------------------------------------------------------------------------

NAMES = sorted(SOURCES)


def scene_of(tmp_path: Path, path: Path) -> Path:
    shutil.copy(path, tmp_path / path.name)
    xml = tmp_path / (path.stem + ".xml")
    xml.write_text(f'<scene version="3.0.0"><emitter type="photometric" id="lamp">'
                   f'<string name="filename" value="{path.name}"/></emitter></scene>')
    return xml


def measure(args, capsys):
    code = cli.main(["measure", "intensity", *map(str, args), "--no-progress", "--no-diagram"])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("name", NAMES)
def test_datasheet_figures_of_a_real_file_against_its_own_table(tmp_path, capsys, name):
    path = real_file(name)
    raw = raw_table(path)
    code, out, _ = measure([scene_of(tmp_path, path), "--json"], capsys)
    assert code == 0
    fig = json.loads(out)
    # Imax: the largest stored value; its direction a node where the file has that value (any of the
    # symmetric images). Exact (a delta light): float32 rounding of the directions.
    peak = raw[2].max()
    mx = fig["max_intensity"]
    assert mx["value"] == pytest.approx(peak, rel=1e-5)
    at = intensity_at(raw, mx["c"])
    j = int(np.flatnonzero(np.isclose(raw[1], mx["gamma"]))[0])
    assert at[j] == pytest.approx(peak, rel=1e-9)
    # beam (50 %) and field (10 %) angles per plane pair against the dense walk (0.001 degree grid:
    # within 0.002 degree of the linear crossing, plus the float32 measurement; 0.01 allowed)
    for key, fraction in (("beam_angle", 0.5), ("field_angle", 0.1)):
        for plane_name, plane in (("C0-C180", 0.0), ("C90-C270", 90.0)):
            want = spread_by_dense_walk(raw, plane, fraction)
            got = fig[key][plane_name]
            assert (got is None) == (want is None), (key, plane_name, got, want)
            if want is not None:
                assert got == pytest.approx(want, abs=0.01), (key, plane_name)
    # flux: the independent integral of the file's table expanded over C 0..360 at its own planes
    c_full = c_nodes(raw)
    flux = trapezoid_flux(c_full, raw[1], full_table(raw, c_full))
    assert fig["flux"] == pytest.approx(flux, rel=2e-6)  # float32 intensities at the nodes
    # and the file's own statement (EULUMDAT: light output ratio x lamp flux; manufacturers integrate
    # their own way and round the ratio): within 1 %
    if path.suffix.lower() == ".ldt":
        lines = raw[5].lstrip("\ufeff\u00ef\u00bb\u00bf").splitlines()
        assert flux == pytest.approx(float(lines[22]) / 100 * raw[4], rel=0.01)


@pytest.mark.parametrize("name", NAMES)
def test_exports_of_a_real_file_keep_its_metadata_angles_symmetry_and_table(tmp_path, capsys, name):
    path = real_file(name)
    raw = raw_table(path)
    xml = scene_of(tmp_path, path)
    for suffix in (".ies", ".ldt"):
        out = tmp_path / ("out" + suffix)
        code, text, _ = measure([xml, "-o", out], capsys)
        assert code == 0 and "warning" not in text
        back = raw_table(out)
        # the table: the file's own nodes (gamma extended to 180, dark beyond), float32 precision
        g_src = raw[1]
        assert np.array_equal(back[1][:len(g_src)], g_src) and np.all(back[2][:, len(g_src):] == 0)
        steps = np.diff(back[1])
        assert np.allclose(steps, steps[0]) and back[1][0] == 0 and back[1][-1] == 180  # equidistant
        planes = np.mod(back[0], 360.0)
        for k, cc in enumerate(planes):
            assert np.abs(back[2][k, :len(g_src)] - intensity_at(raw, cc)).max() <= 1e-5 * raw[2].max(), cc
        # the symmetry the source's numbers have (exact measurement, within float32): the one it declares
        # (eulumdat-py_sample3.ldt declares none and is symmetric about C90-C270 to the last digit)
        assert back[3] == symmetry_of_values(raw)
        # relative photometry kept: the lamp flux the source states
        assert back[4] == pytest.approx(raw[4])
        if suffix == ".ldt":
            lines = back[5].splitlines()
            src = raw[5].lstrip("\ufeff\u00ef\u00bb\u00bf").splitlines()
            step_c = np.diff(np.mod(raw[0], 360.0))
            if raw[3] != "rot":
                assert float(lines[4]) == pytest.approx(step_c[0])  # Dc: the source's C step
            assert float(lines[6]) == pytest.approx(g_src[1] - g_src[0])  # Dg
            if path.suffix.lower() == ".ldt":  # company, luminaire name and number, dimensions (mm), wattage
                assert lines[0] == src[0].strip() and lines[8:10] == [ascii_text(x) for x in src[8:10]]
                assert [float(x) for x in lines[12:15]] == [float(x) for x in src[12:15]]
                n = int(src[25])
                assert float(lines[31]) == pytest.approx(sum(float(src[26 + 5 * n + k]) for k in range(n)))
            else:
                assert lines[0] == re.search(r"^\[MANUFAC\] ?(.*?)\s*$", raw[5], flags=re.M).group(1)
        else:
            kw = dict(re.findall(r"^\[(\w+)\] ?(.*)$", back[5], flags=re.M))
            assert "_FLUX" in kw and "_UNITS" in kw
            if path.suffix.lower() == ".ies":  # every keyword of the source, as it said it
                for key, val in re.findall(r"^\[(\w+)\] ?(.*?)\s*$", raw[5].split("TILT=")[0], flags=re.M):
                    if key != "MORE":
                        assert kw[key].startswith(" ".join(val.split())), key


@pytest.mark.parametrize("resolution", ["7x13", "18x36"])
@pytest.mark.parametrize("name", NAMES)
def test_the_coarse_export_warning_of_a_real_file(tmp_path, capsys, name, resolution):
    # --resolution 7x13 (C every 27.7 deg, gamma every 25.7 deg) and 18x36 (10 x 10 deg): the warning is
    # printed exactly when the exported table's own integral (its raw numbers, integrated here) is more
    # than 0.5 % from the file's flux (integrated here), and states that difference. 7x13 is off by
    # 0.8 to 15 % for these files; 18x36 by +0.80 % (sample2) and +1.50 % (sample5, a narrow downlight)
    # and within 0.5 % for the other four (both branches; figures: docs/luminaires.md).
    path = real_file(name)
    raw = raw_table(path)
    c_full = c_nodes(raw)
    flux = trapezoid_flux(c_full, raw[1], full_table(raw, c_full))
    out = tmp_path / "coarse.ldt"
    code, text, _ = measure([scene_of(tmp_path, path), "-o", out, "--resolution", resolution], capsys)
    assert code == 0
    back = raw_table(out)
    w = int(resolution.split("x")[1])
    cb = np.linspace(0.0, 360.0, w + 1) if back[3] != "rot" else np.array([0.0, 360.0])  # C every 360/W
    exported = trapezoid_flux(cb, back[1], full_table(back, cb))
    rel = exported / flux - 1.0
    warned = [line for line in text.splitlines() if "warning: the exported table integrates" in line]
    print(f"{name}: {resolution} export {exported:.6g} lm against {flux:.6g} lm, {100 * rel:+.2f} %")
    assert bool(warned) == (abs(rel) > 0.005), (rel, warned)
    if warned:
        assert f"{100 * rel:+.2f} %" in warned[0]
