"""The point-CSV format of ``steradian measure irradiance``.

Public API
----------
- :func:`read_points` ``(path) -> (columns, rows, positions, normals)``: a CSV
  with (at least) columns ``x,y,z,nx,ny,nz`` (:data:`POINT_COLUMNS`, world
  space); errors name the file and line.
- :func:`write_probe_csv` ``(out, columns, rows, result, header=None)``: the
  provenance as ``#`` comment lines (:data:`COMMENT`), then the input columns,
  then ``<quantity>.<c>`` and ``<quantity>_stderr.<c>`` of a
  :func:`steradian.probes.irradiance_probes` result (written atomically;
  standard output when ``out`` is None).
- :func:`read_comments` ``(path) -> dict``: the ``#`` provenance lines of such
  a file, back as a dict.

Comment lines: before the header line, each ``# steradian:<key> <JSON value>``
(one key per line: units, quantity, channels, spp, passes, seed, exact,
variant, versions, scene, scene_sha256, nonphysical, notes ...), as the EXR
header's ``steradian:*`` attributes. :func:`read_points` skips every line
that starts with ``#`` before the header, so an output file can be measured
again.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import MeasureError
from .measurement import Measurement

__all__ = ["COMMENT", "MAX_POINT_FILE_BYTES", "POINT_COLUMNS", "read_comments", "read_points", "write_probe_csv"]


# --- point files -------------------------------------------------------------------------

POINT_COLUMNS = ("x", "y", "z", "nx", "ny", "nz")
#: The prefix of a provenance comment line.
COMMENT = "# steradian:"


def _split_comments(text: str) -> tuple[list[str], str]:
    """The leading ``#`` lines of a CSV text, and the text with each of them left blank (so that
    line numbers stay those of the file; blank lines before the header are skipped)."""
    lines = text.splitlines(keepends=True)
    comments = []
    for i, line in enumerate(lines):
        if not line.startswith("#"):
            break
        comments.append(line.rstrip("\r\n"))
        lines[i] = "\n"
    return comments, "".join(lines)


def read_comments(path) -> dict:
    """The ``# steradian:<key> <JSON>`` lines at the top of a CSV, as ``{key: value}``; other
    comment lines and values that are no JSON are skipped."""
    import json

    from .inputfiles import require_regular_file

    path = require_regular_file(path, "point file", MeasureError)
    out = {}
    for c in _split_comments(_decode(path))[0]:
        if not c.startswith(COMMENT):
            continue
        key, _, value = c[len(COMMENT):].partition(" ")
        try:
            out[key] = json.loads(value)
        except ValueError:
            continue
    return out


def read_points(path) -> tuple[list[str], list[list[str]], np.ndarray, np.ndarray]:
    """Read a CSV with (at least) columns x,y,z,nx,ny,nz; return
    ``(columns, rows, positions, normals)``. Errors name the file and line.

    The file must be UTF-8 (a byte-order mark is accepted); ``#`` comment
    lines and blank lines before the header are skipped; each column name may
    appear once.
    """
    import csv
    import io

    from .inputfiles import require_regular_file

    path = require_regular_file(path, "point file", MeasureError)
    reader = csv.reader(io.StringIO(_split_comments(_decode(path))[1], newline=""))
    try:
        columns, rows, values = _parse_points(path, reader)
    except csv.Error as e:
        why = str(e)
        if "field larger than field limit" in why:
            why = f"a field is longer than {csv.field_size_limit()} characters"
        raise MeasureError(f"{path} line {reader.line_num}: not a readable CSV row ({why})") from None
    if not values:
        raise MeasureError(f"{path}: no points (only a header)")
    a = np.array(values, dtype=np.float64)
    return columns, rows, a[:, :3], a[:, 3:]


#: Bytes of a point file (about 5 million points): beyond that the measurement itself is the problem.
MAX_POINT_FILE_BYTES = 256 * 2**20


def _decode(path) -> str:
    """The file as text: UTF-8 (BOM accepted); one-line errors for anything else."""
    from .inputfiles import read_bounded

    raw = read_bounded(path, "point file", MAX_POINT_FILE_BYTES, MeasureError)
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise MeasureError(f"{path}: UTF-16 text; save the point file as UTF-8")
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise MeasureError(f"{path} line {_line_of(raw, nul)}: binary content (a NUL byte); "
                           "expected a UTF-8 CSV")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise MeasureError(f"{path} line {_line_of(raw, e.start)}: not UTF-8 text (byte "
                           f"0x{raw[e.start]:02x}); save the point file as UTF-8") from None


def _line_of(raw: bytes, offset: int) -> int:
    return raw.count(b"\n", 0, offset) + 1


def _parse_points(path, reader):
    columns = None
    for row in reader:  # blank lines before the header are skipped
        if row and any(c.strip() for c in row):
            columns = [c.strip() for c in row]
            break
    if columns is None:
        raise MeasureError(f"{path}: empty file; expected a header line {','.join(POINT_COLUMNS)}")
    header_line = reader.line_num
    seen: dict[str, int] = {}
    for i, c in enumerate(columns, start=1):
        if c and c in seen:
            raise MeasureError(f"{path} line {header_line}: column {c!r} appears twice (fields {seen[c]} and {i})")
        seen[c] = i
    missing = [c for c in POINT_COLUMNS if c not in columns]
    if missing:
        raise MeasureError(f"{path} line {header_line}: missing column(s) {', '.join(missing)} "
                           f"(need {','.join(POINT_COLUMNS)})")
    idx = [columns.index(c) for c in POINT_COLUMNS]
    rows, values = [], []
    for row in reader:
        line = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(columns):
            raise MeasureError(f"{path} line {line}: {len(row)} fields, the header has {len(columns)}")
        vals = []
        for c, i in zip(POINT_COLUMNS, idx):
            text = row[i].strip()
            try:
                v = float(text)
            except ValueError:
                raise MeasureError(f"{path} line {line}: column {c} is not a number ({text[:40]!r})") from None
            if not math.isfinite(v):
                raise MeasureError(f"{path} line {line}: column {c} is {text[:40]} (need a finite number)")
            vals.append(v)
        if math.sqrt(sum(v * v for v in vals[3:])) < 1e-12:
            raise MeasureError(f"{path} line {line}: zero-length normal (nx, ny, nz)")
        rows.append([c.strip() for c in row])
        values.append(vals)
    return columns, rows, values


def write_probe_csv(out, columns, rows, result: Measurement, header: dict | None = None) -> None:
    """``header`` as ``# steradian:<key> <JSON>`` lines, then the input columns, then
    ``<quantity>.<c>`` and ``<quantity>_stderr.<c>``."""
    import csv
    import io
    import json

    from .outputs import atomic_path

    q = result.quantity
    head = list(columns) + [f"{q}.{c}" for c in result.channels] + [f"{q}_stderr.{c}" for c in result.channels]
    buf = io.StringIO()
    for key, value in (header or {}).items():
        buf.write(f"{COMMENT}{key} {json.dumps(value, default=str, allow_nan=False)}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for row, m, s in zip(rows, result.value, result.stderr):
        w.writerow(list(row) + [f"{v:.9g}" for v in m] + [f"{v:.9g}" for v in s])
    if out is None:
        import sys
        sys.stdout.write(buf.getvalue())
        return
    with atomic_path(out) as tmp:
        with open(tmp, "w", newline="") as f:
            f.write(buf.getvalue())
