"""Reading luminaire photometric files: IES LM-63 (1986/1991/1995/2002/2019) and EULUMDAT.

Public API
----------
- :class:`Photometry`: a luminous intensity table I(C, gamma) in cd on the
  full sphere of C planes (0..360 degrees, the 360 row repeating the 0 row)
  and the file's gamma angles (degrees from nadir), with the lamp flux the
  file states.
- :func:`read_photometry`: the file (by extension ``.ies`` or ``.ldt``) as a
  :class:`Photometry`, every symmetry type expanded to the full C range.
- :class:`LuminaireFileError`: the one-line error naming the file and the line.

Formats
-------
- IES LM-63 (IESNA LM-63-1995, LM-63-2002, ANSI/IES LM-63-2019 [LM63]): the
  keyword lines, ``TILT=NONE`` or ``TILT=INCLUDE`` (the tilt table is read
  and not applied: it corrects for a lamp burning at another tilt than in
  the measurement), then ten numbers (lamps, lumens per lamp, candela
  multiplier, vertical and horizontal angle counts, photometric type, units,
  width, length, height), three more (ballast factor, a reserved or
  file-generation-type field, input watts), the vertical angles, the
  horizontal angles and the candela values, one run of vertical angles per
  horizontal angle. Candela = value x multiplier x ballast factor [LM63].
  Lateral symmetry from the horizontal angles: last angle 0 (symmetric about
  the vertical axis), 90 (about both the 0-180 and 90-270 planes), 180
  (about the 0-180 plane), first 90 and last 270 (about the 90-270 plane),
  360 (none). Photometric types C (type 1) and B (type 2: vertical angles
  -90..90, horizontal -90..90 or 0..90 with lateral symmetry; kept on the
  web's own pole, :func:`_type_b_web`, [LM63] [Radiance-ies2rad]
  [Cycles-IES]); type A (3) and type B with vertical angles 0..90 are
  refused with the line (docs/luminaires.md says why).
  ``TILT=<file name>`` is refused: no file named by the input is opened.
- EULUMDAT [EULUMDAT]: line-based; symmetry indicator Isym 0..4 (none,
  vertical axis, C0-C180 plane, C90-C270 plane, both planes), Mc C planes,
  Ng gamma angles, intensities in cd per 1000 lm of lamp flux; candela =
  value x (sum of the lamp sets' flux) / 1000 x the conversion factor.

Every value is checked: counts are bounded (:data:`MAX_ANGLES` per axis,
:data:`MAX_VALUES` in the table, :data:`MAX_BYTES` per file, so a hostile
file cannot make the reader work without bound), angles increase and lie in
range, candela values are finite and >= 0, and a truncated table is named.
No value is evaluated as code.

References (docs/references.md)
-------------------------------
- [LM63] ANSI/IES LM-63-19, Approved Method: IES Standard File Format for
  the Electronic Transfer of Photometric Data and Related Information
  (2019), and its predecessors IESNA LM-63-95 and LM-63-02.
- [Radiance-ies2rad] G. Ward et al., Radiance ``ies2rad`` and ``source.cal``
  (type B coordinates ``srcB_horiz``, ``srcB_vert``, ``srcB_horiz2``).
- [Cycles-IES] Blender Cycles, ``intern/cycles/util/ies.cpp``
  (``IESFile::process_type_b``) and ``kernel/svm/ies.h``.
- [EULUMDAT] I. Ashdown, "Parsing the EULUMDAT file format" (1998), after
  the format of A. Stockmar, "EULUMDAT - ein Leuchtendatenformat fuer den
  europaeischen Beleuchtungsplaner", Licht 90 (1990).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SteradianError

__all__ = ["LuminaireFileError", "Photometry", "read_photometry", "clean_text", "format_ies", "ies_from_c_gamma", "c_gamma_nodes",
           "format_ldt", "ldt_from_c_gamma", "MAX_ANGLES", "MAX_VALUES", "MAX_BYTES"]

#: At most this many angles along C or gamma.
MAX_ANGLES = 2000
#: At most this many intensity values in a file's table.
MAX_VALUES = 1_000_000
#: At most this many bytes in a file.
MAX_BYTES = 16 * 1024 * 1024
#: The largest intensity (cd) the plugins can store: they hold tables as float32.
FLOAT32_MAX = float(np.finfo(np.float32).max)

_IES_VERSIONS = {"IESNA:LM-63-1995": "LM-63-1995", "IESNA:LM-63-2002": "LM-63-2002",
                 "IES:LM-63-2019": "LM-63-2019", "IESNA:LM-63-2019": "LM-63-2019", "IESNA91": "LM-63-1991"}


class LuminaireFileError(SteradianError):
    """A luminaire file that cannot be read; the message names the file and the line."""


@dataclass(frozen=True)
class Photometry:
    """Luminous intensity I(C, gamma) in cd on polar coordinates of the luminaire.

    ``photometric_type`` ``"C"`` (type C photometry): ``c_angles``: degrees, increasing from
    0 to 360 (the last row repeats the first). ``gamma_angles``: degrees from nadir,
    increasing, within [0, 180]; no light outside their range. ``candela``: shape
    (len(c_angles), len(gamma_angles)). ``lamp_lumens``: the lamp flux the file states (lm),
    None for absolute photometry. ``format``: e.g. ``"IES LM-63-2002"``.

    ``"B"`` (IES type B): the same layout on the web's own pole (the luminaire's horizontal
    axis, -y of the emitter's frame): ``c_angles`` = V + 90 from 0 to 180 (no light outside),
    ``gamma_angles`` = 90 - H from 0 to 180 (see :func:`_type_b_web`).
    """

    source: str
    format: str
    c_angles: np.ndarray
    gamma_angles: np.ndarray
    candela: np.ndarray
    lamp_lumens: float | None
    symmetry: str
    photometric_type: str = "C"
    #: What the file says besides its table (:func:`_ies_metadata`, :func:`_ldt_metadata`): ``keywords``
    #: [(KEY, text)] in IES terms (an EULUMDAT file's text fields mapped to them), ``dimensions_m``
    #: (width, length, height; LM-63 signs: negative = round), ``input_watts``. Untrusted text,
    #: cleaned to printable one-line ASCII; carried into exports, never into messages.
    metadata: dict = field(default_factory=dict)


def _fail(path, line, what):
    raise LuminaireFileError(f"{path}: line {line}: {what}")


def _read_text(path: Path) -> list[str]:
    from ..inputfiles import read_bounded

    raw = read_bounded(path, "luminaire file", MAX_BYTES, LuminaireFileError)
    if raw.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte-order mark (EULUMDAT files from some tools carry one)
        raw = raw[3:]
    return raw.decode("latin-1").splitlines()  # both formats are ASCII in practice; cp1252/latin-1 names occur


def read_photometry(path) -> Photometry:
    """The photometric table of ``path`` (``.ies`` or ``.ldt``), expanded to all C planes."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".ies":
        return _read_ies(path, _read_text(path))
    if ext == ".ldt":
        return _read_ldt(path, _read_text(path))
    raise LuminaireFileError(f"{path}: unknown luminaire file type {ext!r}; allowed: .ies (IES LM-63), "
                             ".ldt (EULUMDAT)")


# --- numbers with their line numbers --------------------------------------------------------

class _Tokens:
    """Numbers of the lines from ``start`` on, each with its 1-based line number."""

    def __init__(self, path, lines, start):
        self.path, self.items, self.pos = path, [], 0
        self.last_line = len(lines)
        for i in range(start, len(lines)):
            for tok in lines[i].replace(",", " ").split():
                self.items.append((tok, i + 1))
                if len(self.items) > MAX_VALUES + 4 * MAX_ANGLES + 64:
                    _fail(path, i + 1, f"more numbers than a luminaire table may hold ({MAX_VALUES} values)")

    def number(self, what):
        if self.pos >= len(self.items):
            _fail(self.path, self.last_line, f"the file ends where {what} was expected (truncated)")
        tok, line = self.items[self.pos]
        self.pos += 1
        try:
            v = float(tok)
        except ValueError:
            _fail(self.path, line, f"not a number where {what} was expected")
        if not math.isfinite(v):
            _fail(self.path, line, f"{what} is not finite (inf or nan); allowed: a finite number")
        return v, line

    def count(self, what, lo, hi):
        v, line = self.number(what)
        if v != int(v) or not lo <= v <= hi:
            _fail(self.path, line, f"{what} = {v:g} is out of range; allowed: an integer in {lo}..{hi}")
        return int(v), line

    def array(self, n, what):
        vals = np.empty(n)
        lines = []
        for k in range(n):
            vals[k], line = self.number(f"{what} {k + 1} of {n}")
            lines.append(line)
        return vals, lines


def _check_angles(path, vals, lines, what, lo, hi):
    for k, v in enumerate(vals):
        if not lo <= v <= hi:
            _fail(path, lines[k], f"{what} {v:g} is out of range; allowed: {lo:g}..{hi:g} degrees")
        if k and v <= vals[k - 1]:
            _fail(path, lines[k], f"{what} {v:g} does not increase (after {vals[k - 1]:g}); angles must increase")


def _check_candela(path, table, lines, scale=1.0, scale_name=""):
    """Intensities >= 0 whose scaled value (cd, x ``scale``) fits float32, where the plugins store it."""
    bad = np.flatnonzero(table.ravel() < 0)
    if bad.size:
        k = int(bad[0])
        _fail(path, lines[k], f"intensity {table.ravel()[k]:g} is negative; allowed: >= 0")
    with np.errstate(over="ignore", invalid="ignore"):
        scaled = table.ravel() * scale
    big = np.flatnonzero(~(scaled <= FLOAT32_MAX))
    if big.size:
        k = int(big[0])
        by = f" x {scale_name} {scale:g}" if scale_name else ""
        _fail(path, lines[k], f"intensity {table.ravel()[k]:g}{by} exceeds float32's range ({FLOAT32_MAX:.4g} cd), "
              f"where steradian stores it; allowed: at most {FLOAT32_MAX:.4g} cd")


# --- IES LM-63 ---------------------------------------------------------------------------

def _ies_header(path, lines):
    """(version, index of the first line after TILT, whether a tilt table follows)."""
    if not lines:
        _fail(path, 1, "empty file; expected an IES LM-63 header")
    first = lines[0].strip()
    version = _IES_VERSIONS.get(first.upper())
    strict = version is not None and version != "LM-63-1991"
    i = 1 if version else 0
    version = version or "LM-63-1986"
    while i < len(lines):
        s = lines[i].strip()
        if s.upper().startswith("TILT"):
            break
        if strict and s and not (s.startswith("[") and "]" in s):
            _fail(path, i + 1, "not a keyword line; allowed: [KEYWORD] text, or TILT=")
        i += 1
    if i >= len(lines):
        _fail(path, len(lines), "no TILT= line (truncated or not an IES file)")
    tilt = lines[i].strip().upper().replace(" ", "")
    if tilt == "TILT=NONE":
        return version, i + 1, 0
    if tilt == "TILT=INCLUDE":
        return version, i + 1, 1
    _fail(path, i + 1, "a TILT= line naming a file; allowed: TILT=NONE or TILT=INCLUDE "
                       "(a tilt file named by the input is not opened)")


def _ies_lateral(path, h, line):
    """Symmetry name and the stored C range from the horizontal angles [LM63]."""
    first, last = h[0], h[-1]
    if len(h) == 1 and first == 0:
        return "vertical axis"
    if first == 0 and last == 90:
        return "C0-C180 and C90-C270 planes"
    if first == 0 and last == 180:
        return "C0-C180 plane"
    if first == 90 and last == 270:
        return "C90-C270 plane"
    if first == 0 and last == 360:
        return "none"
    _fail(path, line, f"horizontal angles {first:g}..{last:g}: allowed ranges for photometric type C are 0 (only), "
                      "0..90, 0..180, 90..270 and 0..360 degrees")


def _read_ies(path, lines):
    version, start, tilt = _ies_header(path, lines)
    t = _Tokens(path, lines, start)
    if tilt:  # lamp-to-luminaire geometry, pairs, angles, factors: read, not applied
        t.count("lamp-to-luminaire geometry", 1, 3)
        n, _ = t.count("number of tilt angles", 0, MAX_ANGLES)
        t.array(2 * n, "tilt value")
    n_lamps, _ = t.count("number of lamps", 1, 10_000)
    lumens, _ = t.number("lumens per lamp")
    mult, line = t.number("candela multiplier")
    if mult <= 0:
        _fail(path, line, f"candela multiplier {mult:g} is out of range; allowed: > 0")
    nv, _ = t.count("number of vertical angles", 1, MAX_ANGLES)
    nh, lh = t.count("number of horizontal angles", 1, MAX_ANGLES)
    if nv * nh > MAX_VALUES:
        _fail(path, lh, f"{nv} x {nh} intensities is too large; allowed: at most {MAX_VALUES}")
    ptype, type_line = t.count("photometric type", 1, 3)
    if ptype == 3:
        _fail(path, type_line, "photometric type A (3) is not supported (its axes are not settled by the sources "
                               "steradian follows, docs/luminaires.md); allowed: 1 (type C), 2 (type B)")
    units, _ = t.count("units type", 1, 2)
    dims = [t.number(what)[0] * (0.3048 if units == 1 else 1.0) for what in ("width", "length", "height")]
    ballast, line = t.number("ballast factor")
    if ballast <= 0:
        _fail(path, line, f"ballast factor {ballast:g} is out of range; allowed: > 0")
    t.number("file generation type / future use")
    watts, _ = t.number("input watts")
    v, vl = t.array(nv, "vertical angle")
    if ptype == 2:
        _check_angles(path, v, vl, "vertical angle", -90.0, 90.0)
        _check_type_b_vertical(path, v, vl)
    else:
        _check_angles(path, v, vl, "vertical angle", 0.0, 180.0)
        if v[0] not in (0.0, 90.0) or v[-1] not in (90.0, 180.0):
            _fail(path, vl[0], f"vertical angles {v[0]:g}..{v[-1]:g}: allowed for type C: from 0 or 90 to 90 or 180")
    h, hl = t.array(nh, "horizontal angle")
    if ptype == 2:
        _check_angles(path, h, hl, "horizontal angle", -90.0, 90.0)
        symmetry = _type_b_lateral(path, h, hl)
    else:
        _check_angles(path, h, hl, "horizontal angle", 0.0, 360.0)
        symmetry = _ies_lateral(path, h, hl[-1])
    cd, cl = t.array(nv * nh, "candela value")
    if t.pos < len(t.items):
        tok, line = t.items[t.pos]
        _fail(path, line, f"{len(t.items) - t.pos} values after the candela table ({nh} x {nv} expected); "
                          "inconsistent angle counts")
    table = cd.reshape(nh, nv)
    with np.errstate(over="ignore"):
        scale = mult * ballast
    _check_candela(path, table, cl, scale, "candela multiplier x ballast factor")
    lamp = None if lumens < 0 else n_lamps * lumens  # -1: absolute photometry [LM63]
    meta = {"keywords": _ies_keywords(lines, start), "dimensions_m": tuple(dims),
            "input_watts": watts if watts > 0 else None,
            "lamps": None if lumens < 0 else (n_lamps, lumens)}  # relative photometry: lamps x lumens per lamp
    if ptype == 2:
        c_pole, gamma_pole, cand = _type_b_web(h, v, table * scale)
        return Photometry(str(path), f"IES {version}", c_pole, gamma_pole, cand, lamp, symmetry, "B", meta)
    c_full, cand = _expand(h, table * scale, symmetry)
    return Photometry(str(path), f"IES {version}", c_full, v, cand, lamp, symmetry, metadata=meta)


# --- what a file says besides its table ------------------------------------------------------

#: At most this many keywords are kept from a file, each at most :data:`_TEXT_MAX` characters.
_KEYWORDS_MAX = 64
_TEXT_MAX = 1000


def clean_text(text: str, limit: int = _TEXT_MAX) -> str:
    """Untrusted text as one line of printable ASCII (other characters become '?'), at most ``limit``."""
    s = "".join(ch if " " <= ch <= "~" else ("?" if ch not in "\t\r\n" else " ") for ch in str(text))
    return " ".join(s.split())[:limit]


def _ies_keywords(lines, tilt_index) -> list[tuple[str, str]]:
    """The ``[KEYWORD] text`` lines before TILT= (``[MORE]`` joined to the line before) [LM63]."""
    out = []
    for s in lines[1:max(tilt_index - 1, 1)]:
        s = s.strip()
        if not (s.startswith("[") and "]" in s):
            continue
        key, text = s[1:s.index("]")].strip().upper(), clean_text(s[s.index("]") + 1:])
        if not key or any(not (ch.isalnum() or ch in "_-") for ch in key) or len(key) > 40:
            continue
        if key == "MORE" and out:
            out[-1] = (out[-1][0], clean_text(f"{out[-1][1]} {text}"))
        elif len(out) < _KEYWORDS_MAX:
            out.append((key, text))
    return out


# --- IES type B ----------------------------------------------------------------------------

def _check_type_b_vertical(path, v, lines):
    """Type B vertical angles run from -90 (or 0) to 90 [LM63]; only -90..90 is read."""
    if v[-1] != 90.0:
        _fail(path, lines[-1], f"type B vertical angles end at {v[-1]:g}; allowed: the last is 90")
    if v[0] == 0.0:
        _fail(path, lines[0], "type B vertical angles 0..90 are not supported (LM-63 does not say whether the "
                              "V < 0 half is dark or mirrored, and reference readers differ); allowed: -90..90")
    if v[0] != -90.0:
        _fail(path, lines[0], f"type B vertical angles start at {v[0]:g}; allowed: the first is -90")


def _type_b_lateral(path, h, lines):
    """Type B horizontal angles: -90..90 (no symmetry) or 0..90 (symmetric about the vertical plane
    H = 0, I(-H, V) = I(H, V)) [LM63] [Radiance-ies2rad] [Cycles-IES]."""
    if h[-1] != 90.0:
        _fail(path, lines[-1], f"type B horizontal angles end at {h[-1]:g}; allowed: the last is 90")
    if h[0] == -90.0:
        return "none"
    if h[0] == 0.0 and len(h) > 1:
        return "H0 plane (lateral)"
    _fail(path, lines[0], f"type B horizontal angles start at {h[0]:g}; allowed: -90 (no symmetry) or 0 "
                          "(lateral symmetry)")


def _type_b_web(h, v, table):
    """A type B table (rows per H, a run of V in each) on the web's own polar coordinates.

    Type B [LM63]: the photometric planes share a horizontal axis, the polar axis; V is the angle
    of the plane about that axis (V = 0 photometric zero, V = 90 photometric horizontal, as in
    type C), H the angle in the plane from the vertical plane H = 0 (which holds photometric zero
    and photometric horizontal) towards the pole, counted clockwise where type C's horizontal
    angle is counterclockwise [LM63]. As a direction in the emitter's frame (nadir
    +z, C0 along +x; Radiance ``source.cal``: ``srcB_vert = atan(-Dx/Dz)``, ``srcB_horiz =
    asin(Dy)`` in its frame, nadir -z [Radiance-ies2rad]; Cycles reads the same web with V the
    azimuth and H + 90 the angle from the pole [Cycles-IES]):

        d(H, V) = (cos H sin V, -sin H, cos H cos V).

    Returned as ``(c_pole, gamma_pole, candela)``: ``c_pole = V + 90`` (0..180 degrees, the
    azimuth about the pole), ``gamma_pole = 90 - H`` (0..180, ascending, the angle from the pole
    d(90, V) = -y), ``candela`` of shape (len(c_pole), len(gamma_pole)); a lateral-symmetric
    table (H 0..90) mirrored to -90..90 first.
    """
    if h[0] == 0.0:  # I(-H, V) = I(H, V)
        h = np.concatenate([-h[:0:-1], h])
        table = np.vstack([table[:0:-1], table])
    # rows per V (azimuth about the pole), columns per gamma_pole = 90 - H ascending (H descending)
    return v + 90.0, (90.0 - h)[::-1], table.T[:, ::-1].copy()


# --- EULUMDAT ----------------------------------------------------------------------------

_LDT_SYMMETRY = {0: "none", 1: "vertical axis", 2: "C0-C180 plane", 3: "C90-C270 plane",
                 4: "C0-C180 and C90-C270 planes"}


def _ldt_line(path, lines, i, what, kind=float, lo=None, hi=None):
    if i >= len(lines):
        _fail(path, len(lines), f"the file ends where {what} (line {i + 1}) was expected (truncated)")
    s = lines[i].strip().replace(",", ".")
    try:
        v = float(s)
    except ValueError:
        _fail(path, i + 1, f"not a number where {what} was expected")
    if not math.isfinite(v):
        _fail(path, i + 1, f"{what} is not finite (inf or nan); allowed: a finite number")
    if kind is int and v != int(v):
        _fail(path, i + 1, f"{what} = {v:g} must be an integer")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        _fail(path, i + 1, f"{what} = {v:g} is out of range; allowed: {lo:g}..{hi:g}")
    return kind(v)


def _ldt_stored_planes(isym, mc, n):
    """Indices (0-based, into the Mc C angles) of the planes a file stores [EULUMDAT]."""
    if isym == 0:
        return list(range(mc))
    if isym == 1:
        return [0]
    if isym == 2:
        return list(range(mc // 2 + 1))
    if isym == 3:  # C270 .. C360=C0 .. C90
        return [(3 * mc // 4 + k) % mc for k in range(mc // 2 + 1)]
    return list(range(mc // 4 + 1))


def _read_ldt(path, lines):
    isym = _ldt_line(path, lines, 2, "symmetry indicator Isym", int, 0, 4)
    mc = _ldt_line(path, lines, 3, "number of C planes Mc", int, 1, MAX_ANGLES)
    ng = _ldt_line(path, lines, 5, "number of gamma angles Ng", int, 1, MAX_ANGLES)
    if (isym == 2 and mc % 2) or (isym in (3, 4) and mc % 4):
        _fail(path, 4, f"Mc = {mc} does not suit symmetry Isym = {isym} (Mc must divide into the symmetric parts)")
    factor = _ldt_line(path, lines, 23, "conversion factor", float, 0.0)
    n_sets = _ldt_line(path, lines, 25, "number of lamp sets", int, 1, 20)
    flux = sum(_ldt_line(path, lines, 26 + 2 * n_sets + k, f"lamp flux of set {k + 1}", float, 0.0)
               for k in range(n_sets))
    i = 26 + 6 * n_sets + 10  # after the lamp sets and the ten direct ratios
    c_all = np.array([_ldt_line(path, lines, i + k, f"C angle {k + 1} of {mc}") for k in range(mc)])
    c_lines = [i + k + 1 for k in range(mc)]
    i += mc
    g = np.array([_ldt_line(path, lines, i + k, f"gamma angle {k + 1} of {ng}") for k in range(ng)])
    _check_angles(path, g, [i + k + 1 for k in range(ng)], "gamma angle", 0.0, 180.0)
    i += ng
    _check_angles(path, c_all, c_lines, "C angle", 0.0, 360.0 - 1e-9)
    stored = _ldt_stored_planes(isym, mc, ng)
    n_vals = len(stored) * ng
    if n_vals > MAX_VALUES:
        _fail(path, 4, f"{len(stored)} x {ng} intensities is too large; allowed: at most {MAX_VALUES}")
    vals = np.array([_ldt_line(path, lines, i + k, f"intensity {k + 1} of {n_vals}") for k in range(n_vals)])
    rest = [s for s in lines[i + n_vals:] if s.strip()]
    if rest:
        _fail(path, i + n_vals + 1, f"{len(rest)} lines after the intensity table ({n_vals} expected); "
                                    "inconsistent angle counts")
    table = vals.reshape(len(stored), ng)
    with np.errstate(over="ignore"):
        scale = flux / 1000.0 * factor
    _check_candela(path, table, [i + k + 1 for k in range(n_vals)], scale,
                   "lamp flux / 1000 lm x conversion factor")
    c_stored = c_all[stored]
    if isym == 3:
        c_stored = np.where(c_stored >= 270.0, c_stored - 360.0, c_stored)  # -90 .. 90
    c_full, cand = _expand(c_stored, table * scale, _LDT_SYMMETRY[isym])
    return Photometry(str(path), "EULUMDAT", c_full, g, cand, flux, _LDT_SYMMETRY[isym],
                      metadata=_ldt_metadata(path, lines, n_sets))


#: EULUMDAT text lines (0-based) and the IES keywords [LM63] they correspond to [EULUMDAT].
_LDT_KEYWORDS = ((0, "MANUFAC"), (7, "TEST"), (8, "LUMINAIRE"), (9, "LUMCAT"), (10, "_SOURCEFILE"), (11, "DATE"))


def _ldt_metadata(path, lines, n_sets) -> dict:
    """An EULUMDAT file's text fields as IES keywords, its luminaire dimensions (mm -> m: width,
    length, height as LM-63 orders them) and the lamp sets' wattage [EULUMDAT] [LM63]."""
    kw = [(key, clean_text(lines[i], 78)) for i, key in _LDT_KEYWORDS if clean_text(lines[i], 78)]
    base = 26  # 0-based line of the first set's number of lamps: then types, flux, colour, CRI, watts
    lamp = "; ".join(t for t in (clean_text(lines[base + n_sets + k], 78) for k in range(n_sets)) if t)
    colour = "; ".join(t for t in (clean_text(lines[base + 3 * n_sets + k], 78) for k in range(n_sets)) if t)
    if lamp:
        kw.append(("LAMP", lamp))
    if colour:
        kw.append(("_COLOUR", colour))
    length = _ldt_line(path, lines, 12, "luminaire length or diameter (mm)", float, 0.0)
    width = _ldt_line(path, lines, 13, "luminaire width (mm)", float, 0.0)
    height = _ldt_line(path, lines, 14, "luminaire height (mm)", float, 0.0)
    watts = sum(_ldt_line(path, lines, base + 5 * n_sets + k, f"wattage of lamp set {k + 1}", float, 0.0)
                for k in range(n_sets))
    dims = (-length / 1000.0, 0.0, height / 1000.0) if width == 0 and length > 0 else (
        width / 1000.0, length / 1000.0, height / 1000.0)  # width 0: round, diameter (LM-63: negative width)
    return {"keywords": kw, "dimensions_m": dims, "input_watts": watts if watts > 0 else None}


# --- symmetry expansion ------------------------------------------------------------------

_REFLECTIONS = {"none": [lambda c: c], "vertical axis": [lambda c: 0.0 * c],
                "C0-C180 plane": [lambda c: c, lambda c: -c],
                "C90-C270 plane": [lambda c: c, lambda c: 180.0 - c],
                "C0-C180 and C90-C270 planes": [lambda c: c, lambda c: -c, lambda c: 180.0 - c,
                                                lambda c: c - 180.0]}


def _fold(c, stored, symmetry):
    """The angle in the stored range equivalent to C under the file's symmetry."""
    lo, hi = stored[0] - 1e-9, stored[-1] + 1e-9
    for g in _REFLECTIONS[symmetry]:
        for shift in (0.0, -360.0, 360.0):
            x = g(c) + shift
            if lo <= x <= hi:
                return x
    return None  # a C outside what the file and its symmetry cover


def _expand(stored_c, table, symmetry):
    """(C angles 0..360, intensities) for all C planes; linear in C between stored planes."""
    if symmetry == "vertical axis":
        return np.array([0.0, 360.0]), np.vstack([table[0], table[0]])
    orbit = {round((g(a)) % 360.0, 9) for a in stored_c for g in _REFLECTIONS[symmetry]}
    c_full = np.array(sorted(orbit | {360.0}))
    if c_full[0] != 0.0:
        c_full = np.concatenate([[0.0], c_full])
    out = np.empty((len(c_full), table.shape[1]))
    for k, c in enumerate(c_full):
        x = _fold(c % 360.0, stored_c, symmetry)
        if x is None:  # no symmetry covers it (full table without 0 or 360): wrap periodically
            x = c % 360.0
        j = int(np.clip(np.searchsorted(stored_c, x), 1, max(len(stored_c) - 1, 1)))
        if len(stored_c) == 1:
            out[k] = table[0]
            continue
        if symmetry == "none" and (x < stored_c[0] or x > stored_c[-1]):
            out[k] = _wrap(x, stored_c, table)
            continue
        c0, c1 = stored_c[j - 1], stored_c[j]
        w = min(max((x - c0) / (c1 - c0), 0.0), 1.0)
        out[k] = (1 - w) * table[j - 1] + w * table[j]
    return c_full, out


def _wrap(x, stored_c, table):
    """Linear between the last stored plane and the first + 360 (a full table not ending at 360)."""
    c0, c1 = stored_c[-1], stored_c[0] + 360.0
    x = x + 360.0 if x < stored_c[0] else x
    w = (x - c0) / (c1 - c0)
    return (1 - w) * table[-1] + w * table[0]


# --- writing ------------------------------------------------------------------------------

#: LM-63-2002 limits a line to 256 characters [LM63]: keyword text longer than this continues on
#: ``[MORE]`` lines, and number lists are wrapped at :data:`_PER_LINE` values (at most 16 characters each).
_KEYWORD_TEXT = 200
_PER_LINE = 10


def _keyword_lines(key: str, text: str) -> list[str]:
    words, lines, line = " ".join(str(text).split()).split(" "), [], ""
    for w in words:
        if line and len(line) + 1 + len(w) > _KEYWORD_TEXT:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}" if line else w
    lines.append(line)
    return [f"[{key}] {lines[0]}"] + [f"[MORE] {t}" for t in lines[1:]]


def _number_lines(values) -> list[str]:
    v = [f"{x:.9g}" for x in values]
    return [" ".join(v[i:i + _PER_LINE]) for i in range(0, len(v), _PER_LINE)]


def format_ies(c_angles, gamma_angles, candela, lumens: float | None = None, keywords=None,
               dimensions_m=None, input_watts: float | None = None, lamps: int = 1) -> str:
    """An IES LM-63-2002 file [LM63] of a type C table (cd; rows per C angle, as the file stores them).

    ``lumens``: the lumens per lamp to state, ``lamps`` the number of lamps (relative photometry: the
    candela are still absolute, as LM-63 stores them, and the lamps' rated flux is stated beside
    them); None: absolute photometry, lumens -1. ``keywords``: ``[KEY] text``
    lines, a mapping or (KEY, text) pairs in order (``[TEST]`` and ``[MANUFAC]``, which LM-63-2002
    requires, are "steradian" where they are not given); every line of the file is at most 256
    characters (long text continues on ``[MORE]`` lines, numbers wrap). ``dimensions_m``: the
    luminous opening (width, length, height) in m (units type 2); ``input_watts``: as stated.
    """
    c = np.asarray(c_angles, dtype=np.float64)
    g = np.asarray(gamma_angles, dtype=np.float64)
    cd = np.asarray(candela, dtype=np.float64).reshape(len(c), len(g))
    pairs = list(keywords.items()) if isinstance(keywords, dict) else list(keywords or [])
    given = {k for k, _ in pairs}
    pairs = [(k, "steradian") for k in ("TEST", "MANUFAC") if k not in given] + pairs
    out = ["IESNA:LM-63-2002"]
    for k, v in pairs:
        out += _keyword_lines(k, v)
    w, length, h = dimensions_m or (0.0, 0.0, 0.0)
    out += ["TILT=NONE", f"{int(lamps)} {-1 if lumens is None else lumens:.9g} 1 {len(g)} {len(c)} 1 2 {w:.6g} "
            f"{length:.6g} {h:.6g}", f"1 1 {input_watts or 0:.6g}"]
    out += _number_lines(g)
    out += _number_lines(c)
    for row in cd:
        out += _number_lines(row)
    return "\n".join(out) + "\n"


def c_gamma_nodes(candela) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A measured C-gamma map (``candela`` (H, W) at the pixel centres gamma = (i + 0.5) 180/H,
    C = (j + 0.5) 360/W, :func:`steradian.farfield.angular_grid`) on table nodes that start at
    gamma = 0 and C = 0 and end at 180 and 360, as LM-63 and EULUMDAT tables do [LM63]:
    ``(c (W + 2,), gamma (H + 2,), table (W + 2, H + 2))``.

    gamma = 0 and 180 carry the mean of the first and last rows (at the poles the intensity does
    not depend on C), C = 0 and 360 the mean of the first and last columns (linear interpolation
    across C = 0, the columns being equidistant). Values below 0 (noise) become 0.
    """
    cd = np.clip(np.asarray(candela, dtype=np.float64), 0.0, None)
    h, w = cd.shape
    gamma = np.concatenate([[0.0], (np.arange(h) + 0.5) * 180.0 / h, [180.0]])
    c = np.concatenate([[0.0], (np.arange(w) + 0.5) * 360.0 / w, [360.0]])
    rows = np.vstack([np.full(w, cd[0].mean()), cd, np.full(w, cd[-1].mean())])  # (h + 2, w)
    seam = 0.5 * (rows[:, :1] + rows[:, -1:])
    return c, gamma, np.hstack([seam, rows, seam]).T  # (C, gamma), as the files store it


def ies_from_c_gamma(candela, keywords=None) -> str:
    """An IES file of a measured C-gamma map (nodes: :func:`c_gamma_nodes`). Absolute photometry
    (lumens -1)."""
    c, gamma, table = c_gamma_nodes(candela)
    return format_ies(c, gamma, table, lumens=None, keywords=keywords)


def _ldt_text(text: str, width: int = 78) -> str:
    """A EULUMDAT text field: one line, at most ``width`` characters [EULUMDAT]."""
    return " ".join(str(text).split())[:width]


def format_ldt(c_angles, gamma_angles, candela, luminaire_flux: float, downward_percent: float,
               texts=None, isym: int = 0, dimensions_m=None, watts: float | None = None,
               lamp_flux: float | None = None) -> str:
    """A EULUMDAT file of a type C table ``candela`` (C, gamma) in cd on ``c_angles`` in [0, 360)
    and ``gamma_angles`` 0..180 (layout: I. Ashdown, "Parsing the EULUMDAT file format", 1998
    [EULUMDAT]); ``isym`` 0..4: the planes stored (the table must have that symmetry).

    EULUMDAT stores cd per 1000 lm of lamp flux: one lamp set of ``lamp_flux`` lm (the source's
    rated lamp flux, relative photometry) with the light output ratio ``luminaire_flux`` /
    ``lamp_flux``; without ``lamp_flux`` (absolute photometry) a lamp set of ``luminaire_flux`` lm
    and light output ratio 100 %. The conversion factor is 1, so that a reader's cd/klm x flux /
    1000 x factor gives back ``candela``. ``downward_percent``: the downward flux
    fraction (line 22). The ten direct ratios (utilisation factors of room indices 0.6 .. 5) are
    not computed: written as 0. ``texts``: ``company`` (line 1), ``report``, ``name``, ``number``,
    ``file``, ``date`` (lines 8 to 12), ``lamp`` (the lamp type), ``colour``; at most 78
    characters each. ``dimensions_m``: (width, length, height) in m as LM-63 orders them
    (negative width: round, its diameter), written in mm; ``watts``: the lamp set's wattage.
    """
    c = np.asarray(c_angles, dtype=np.float64)
    g = np.asarray(gamma_angles, dtype=np.float64)
    cd = np.asarray(candela, dtype=np.float64).reshape(len(c), len(g))
    if not luminaire_flux > 0:
        raise ValueError(f"luminaire_flux {luminaire_flux}: must be positive (EULUMDAT stores cd per 1000 lm)")
    t = {"company": "steradian", "report": "", "name": "", "number": "", "file": "", "date": "",
         "lamp": "measured luminaire (absolute photometry)", "colour": "-", **(texts or {})}

    def step(a):
        d = np.diff(a)
        return float(d[0]) if d.size and np.allclose(d, d[0], rtol=0, atol=1e-9) else 0.0  # 0: not equidistant

    w, length, h = dimensions_m or (0.0, 0.0, 0.0)
    dims = [abs(w) * 1000.0, 0.0, h * 1000.0] if w < 0 else [length * 1000.0, w * 1000.0, h * 1000.0]
    out = [_ldt_text(t["company"]), "3", str(isym), str(len(c)), f"{step(c):.9g}", str(len(g)), f"{step(g):.9g}"]
    out += [_ldt_text(t[k]) for k in ("report", "name", "number", "file", "date")]
    out += [f"{v:.6g}" for v in dims] + ["0"] * 6  # luminaire (mm); luminous area: not known
    lamp = lamp_flux if lamp_flux and lamp_flux > 0 else luminaire_flux
    out += [f"{downward_percent:.6g}", f"{100.0 * luminaire_flux / lamp:.6g}", "1", "0"]  # DFF %, LORL %, factor, tilt
    out += ["1", "1", _ldt_text(t["lamp"]), f"{lamp:.9g}", _ldt_text(t["colour"]), "-", f"{watts or 0:.6g}"]
    out += ["0"] * 10  # direct ratios: not computed
    out += [f"{v:.9g}" for v in c]
    out += [f"{v:.9g}" for v in g]
    stored = cd[_ldt_stored_planes(isym, len(c), len(g))]
    out += [f"{v:.9g}" for v in (stored * (1000.0 / lamp)).ravel()]
    return "\r\n".join(out) + "\r\n"  # EULUMDAT files are DOS text


def ldt_from_c_gamma(candela, luminaire_flux: float, downward_percent: float, texts=None) -> str:
    """A EULUMDAT file of a measured C-gamma map (nodes: :func:`c_gamma_nodes`; C = 360 is left
    out, EULUMDAT's planes run over [0, 360))."""
    c, gamma, table = c_gamma_nodes(candela)
    return format_ldt(c[:-1], gamma, table[:-1], luminaire_flux, downward_percent, texts)
