"""The figures of a luminaire datasheet, from a C-gamma intensity table in cd.

Public API
----------
- :func:`datasheet_figures`: the figures as data (``measure intensity --json``): the maximum
  intensity and its direction, beam and field angles per plane, the flux, the downward and
  upward fractions, the CIE flux code and the zonal lumens.
- :func:`max_intensity`, :func:`spread_angle` (:func:`spread_arc`), :func:`table_flux`, :func:`zonal_flux`,
  :func:`flux_code`: each figure by itself.
- :func:`export_angles`: the equidistant node angles an export is measured on (the source
  file's own where it has them); :func:`table_symmetry`: the EULUMDAT symmetry indicator a
  measured table has within its error (:func:`symmetry_z`: its Monte Carlo test);
  :func:`coarse_note`: the one line of a coarse export.
- :func:`source_photometry`: the measured luminaire's own file, where it is one photometric
  emitter measured by itself.

The table: ``c`` degrees 0..360 ascending (the 360 column may repeat 0, or be absent: the table
is periodic in C), ``gamma`` degrees 0..180 ascending, ``table`` (len(c), len(gamma)) in cd.
Between nodes the intensity is bilinear in (C, cos gamma), the interpolant the ``photometric``
emitter uses, so :func:`table_flux` is the emitter's exact flux for its own table.

Definitions
-----------
- Beam angle: "the angle between the two directions for which the intensity is 50 % of the
  maximum intensity as measured in a plane through the nominal beam centerline"; field angle the
  same at 10 % (ANSI/IES RP-16-17, Nomenclature and Definitions for Illuminating Engineering,
  "beam angle", "field angle" [RP16]; IES LM-63 files carry the table they are computed from [LM63]). Here per
  plane pair (C0-C180, C90-C270), the centerline at the plane's maximum, the 50 % (10 %)
  crossings found walking outward from it on each side around the whole circle of the pair
  (through the zenith too: an uplight's beam), linear in gamma between nodes, dark outside the
  file's gamma range. The angle between two directions is at most 180 degrees: a wider arc (a
  very wide field) is given as 180 and named in ``wider_than_180``.
- CIE flux code (CIE 52:1982, Calculations for interior lighting: applied method; after CIE 40:1978) [CIE52]:
  N1, N2, N3 = the flux in the cones of pi/2, pi, 3 pi/2 sr about the nadir (gamma 41.4, 60, 75.5
  degrees) over the downward flux; N4 = downward over total luminaire flux; N5 = luminaire over
  lamp flux (light output ratio), each in % rounded to an integer; N5 is absent for absolute
  photometry (no lamp flux).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FLUX_CODE_CONES", "coarse_note", "datasheet_figures", "export_angles", "figure_rows", "flux_code",
           "max_intensity", "zonal_rows", "source_photometry", "spread_angle", "spread_arc", "symmetry_z",
           "SYMMETRY_ALPHA", "table_flux", "table_symmetry", "zonal_flux", "COARSE_LIMIT"]

#: Half angles (degrees) of the cones of pi/2, pi and 3 pi/2 sr: cos(gamma) = 1 - Omega / (2 pi).
FLUX_CODE_CONES = tuple(math.degrees(math.acos(1.0 - k / 4.0)) for k in (1, 2, 3))

#: A coarse export: its table's own integral differs from the measured flux by more than this.
COARSE_LIMIT = 0.005


def _periodic(c, table):
    """(C with the 360 column, table) so that the cells cover 0..360."""
    c = np.asarray(c, np.float64)
    t = np.asarray(table, np.float64)
    if c[-1] < 360.0 - 1e-9:
        c, t = np.append(c, c[0] + 360.0), np.vstack([t, t[:1]])
    return c, t


def _cells(c, gamma, table):
    """Flux (lm) of each (C, gamma) cell: dC x d(cos gamma) x the mean of its corners (exact, bilinear)."""
    c, t = _periodic(c, table)
    mu = np.cos(np.radians(np.asarray(gamma, np.float64)))
    corners = t[:-1, :-1] + t[1:, :-1] + t[:-1, 1:] + t[1:, 1:]
    return np.radians(np.diff(c))[:, None] * (mu[:-1] - mu[1:])[None, :] * corners / 4.0


def table_flux(c, gamma, table) -> float:
    """The flux (lm) of the table's interpolant: the integral of I over the sphere."""
    return float(_cells(c, gamma, table).sum())


def _with_gammas(gamma, table, extra):
    """The table with rows inserted at the gammas ``extra`` (linear in cos gamma, as the interpolant)."""
    g = np.asarray(gamma, np.float64)
    new = np.union1d(g, np.clip(np.asarray(extra, np.float64), g[0], g[-1]))
    mu, mu_new = np.cos(np.radians(g)), np.cos(np.radians(new))
    t = np.asarray(table, np.float64)
    return new, np.stack([np.interp(-mu_new, -mu, row) for row in t])


def zonal_flux(c, gamma, table, edges) -> np.ndarray:
    """Flux (lm) in each gamma zone [edges[k], edges[k+1]] (degrees), exact for the interpolant."""
    g, t = _with_gammas(gamma, table, edges)
    cells = _cells(c, g, t).sum(axis=0)
    mids = 0.5 * (g[:-1] + g[1:])
    return np.array([cells[(mids > lo) & (mids < hi)].sum() for lo, hi in zip(edges[:-1], edges[1:])])


def flux_code(c, gamma, table, lamp_lumens: float | None = None) -> dict:
    """The CIE flux code N1..N5 (CIE 52) and the fractions it is made of."""
    edges = [0.0, *FLUX_CODE_CONES, 90.0, 180.0]
    z = zonal_flux(c, gamma, table, edges)
    total, down = float(z.sum()), float(z[:4].sum())
    cones = np.cumsum(z[:3])
    n = [round(100.0 * x / down) if down > 0 else None for x in cones]
    n.append(round(100.0 * down / total) if total > 0 else None)
    n.append(round(100.0 * total / lamp_lumens) if lamp_lumens else None)
    return {"N": n, "text": " ".join("-" if v is None else str(v) for v in n),
            "downward_fraction": down / total if total > 0 else None,
            "upward_fraction": (total - down) / total if total > 0 else None,
            "downward_lm": down, "upward_lm": total - down, "flux_lm": total}


def max_intensity(c, gamma, table) -> dict:
    """The largest tabulated intensity and its direction (the first node that reaches it)."""
    t = np.asarray(table, np.float64)
    k = int(np.argmax(t))
    i, j = divmod(k, t.shape[1])
    return {"value": float(t[i, j]), "c": float(np.asarray(c)[i]) % 360.0, "gamma": float(np.asarray(gamma)[j]),
            "unit": "cd"}


def _plane(c, gamma, table, plane: float) -> np.ndarray:
    """I(gamma) in the half plane C = ``plane`` (linear in C between the table's planes)."""
    cc, t = _periodic(c, table)
    return np.array([np.interp(plane % 360.0, cc, t[:, k]) for k in range(t.shape[1])])


def _circle(c, gamma, table, plane: float):
    """``(theta, values)``: I around the great circle of the plane pair C = ``plane`` / ``plane`` + 180,
    theta = gamma in the first half plane and 360 - gamma in the second (degrees, 0 = nadir, 180 =
    zenith), nodes in increasing theta over [0, 360) (the nadir node once). Outside the file's gamma
    range the luminaire is dark, as the ``photometric`` emitter: zero values at the range's ends."""
    g = np.asarray(gamma, np.float64)
    right, left = _plane(c, g, table, plane), _plane(c, g, table, plane + 180.0)

    def half(values):
        a, v = list(g), list(values)
        if g[0] > 0:  # dark from the nadir to the first angle
            a, v = [0.0, g[0]] + a, [0.0, 0.0] + v
        if g[-1] < 180:  # dark from the last angle to the zenith
            a, v = a + [g[-1], 180.0], v + [0.0, 0.0]
        return np.array(a), np.array(v)

    ar, vr = half(right)
    al, vl = half(left)
    theta = np.concatenate([ar, 360.0 - al[::-1]])
    values = np.concatenate([vr, vl[::-1]])
    return theta[:-1], values[:-1]  # 360 is the nadir again


def _crossing(theta, values, start, level, step):
    """The angle (unwrapped, degrees) where ``values`` first falls below ``level`` walking around the
    circle from node ``start`` by ``step`` (+1 / -1), linear between nodes; None within a full turn."""
    n = len(values)
    for i in range(n):
        k, j = start + step * i, start + step * (i + 1)
        a, b = values[k % n], values[j % n]
        if b < level:
            ta, tb = theta[k % n] + 360.0 * (k // n), theta[j % n] + 360.0 * (j // n)
            return ta + (tb - ta) * (a - level) / (a - b)
    return None


def spread_arc(c, gamma, table, plane: float, fraction: float) -> float | None:
    """The arc (degrees, up to 360) through the plane pair's centreline (its maximum) between the
    two directions where I falls to ``fraction`` of that maximum, walking outward on both sides
    around the whole circle (through the nadir and the zenith); None where it does not fall that
    low, or the pair is dark."""
    theta, values = _circle(c, gamma, table, plane)
    peak = int(np.argmax(values))
    if not values[peak] > 0:
        return None
    level = fraction * values[peak]
    lo, hi = _crossing(theta, values, peak, level, -1), _crossing(theta, values, peak, level, +1)
    return None if lo is None or hi is None else float(hi - lo)


def spread_angle(c, gamma, table, plane: float, fraction: float) -> float | None:
    """The angle (degrees) between the two directions of the plane pair C = ``plane`` and
    C = ``plane`` + 180 where I falls to ``fraction`` of the pair's maximum (RP-16; 0.5: beam
    angle, 0.1: field angle): :func:`spread_arc`, at most 180 degrees (the angle between two
    directions, RP-16's definition, is at most a half-turn; a wider arc gives 180, and
    :func:`datasheet_figures` names the plane); None where it does not fall that low."""
    arc = spread_arc(c, gamma, table, plane, fraction)
    return None if arc is None else min(arc, 180.0)


def datasheet_figures(c, gamma, table, lamp_lumens: float | None = None, zone_step: float = 10.0) -> dict:
    """Every figure of :mod:`steradian.luminaires.datasheet` as plain data (JSON-ready)."""
    code = flux_code(c, gamma, table, lamp_lumens)
    edges = np.arange(0.0, 180.0 + zone_step / 2, zone_step)
    zones = zonal_flux(c, gamma, table, edges)
    planes = {"C0-C180": 0.0, "C90-C270": 90.0}
    rp16 = ("ANSI/IES RP-16-17: the angle between the two directions at this fraction of the plane's maximum, "
            "about its centreline; at most 180 (wider_than_180: the planes whose arc is wider)")

    def spread(fraction):
        arcs = {k: spread_arc(c, gamma, table, p, fraction) for k, p in planes.items()}
        return {**{k: None if a is None else min(a, 180.0) for k, a in arcs.items()},
                "wider_than_180": [k for k, a in arcs.items() if a is not None and a > 180.0],
                "unit": "deg", "definition": f"{100 * fraction:g} % (" + rp16 + ")"}

    return {"max_intensity": max_intensity(c, gamma, table),
            "beam_angle": spread(0.5), "field_angle": spread(0.1),
            "flux": code["flux_lm"], "flux_unit": "lm",
            "downward_fraction": code["downward_fraction"], "upward_fraction": code["upward_fraction"],
            "cie_flux_code": {"N1..N5": code["N"], "text": code["text"],
                              "definition": "CIE 52:1982: N1-N3 cones of pi/2, pi, 3pi/2 sr over downward flux; "
                                            "N4 downward/total; N5 total/lamp flux (absent: absolute photometry)"},
            "zonal_lumens": [{"gamma_from": float(a), "gamma_to": float(b), "lm": float(z)}
                             for a, b, z in zip(edges[:-1], edges[1:], zones)]}


# --- exports: node angles, symmetry, the coarse check ------------------------------------------

def _step(a) -> float | None:
    d = np.diff(np.asarray(a, np.float64))
    return float(d[0]) if d.size and np.allclose(d, d[0], rtol=0, atol=1e-6) else None


def export_angles(resolution, source=None) -> tuple[np.ndarray, np.ndarray, str]:
    """``(gamma, c, why)``: equidistant node angles (degrees) of an export: gamma 0..180, C from 0
    in [0, 360). The source file's own angles when they are equidistant from 0 (gamma extended to
    180 with its step, dark beyond the file's range) and have at least 4 C planes after the
    symmetry expansion (a rotationally symmetric file: its gamma angles and 360/W degree C steps);
    else 180/H and 360/W degree steps from ``resolution`` (H, W)."""
    h, w = (int(v) for v in resolution)
    if source is not None and source.photometric_type == "C" and source.symmetry == "vertical axis":
        sg = _step(source.gamma_angles)  # one C plane: its gamma angles, any C step (--resolution's)
        if sg and source.gamma_angles[0] == 0 and abs(180.0 / sg - round(180.0 / sg)) < 1e-6:
            return (np.linspace(0.0, 180.0, round(180.0 / sg) + 1), np.linspace(0.0, 360.0, w + 1)[:-1],
                    f"the source file's gamma angles ({sg:g} degrees; rotationally symmetric, C every {360.0 / w:g})")
    if source is not None and source.photometric_type == "C":
        sg, sc = _step(source.gamma_angles), _step(source.c_angles)
        if (sg and sc and source.gamma_angles[0] == 0 and source.c_angles[0] == 0 and len(source.c_angles) >= 5
                and abs(180.0 / sg - round(180.0 / sg)) < 1e-6 and abs(360.0 / sc - round(360.0 / sc)) < 1e-6):
            gamma = np.linspace(0.0, 180.0, round(180.0 / sg) + 1)
            c = np.linspace(0.0, 360.0, round(360.0 / sc) + 1)[:-1]
            return gamma, c, f"the source file's angles ({sc:g} x {sg:g} degrees)"
    return (np.linspace(0.0, 180.0, h + 1), np.linspace(0.0, 360.0, w + 1)[:-1],
            f"equidistant {360.0 / w:.6g} x {180.0 / h:.6g} degrees (C x gamma, from --resolution {h}x{w})")


def _mirror(c, plane: float):
    """Indices of C' = 2 plane - C among ``c`` (equidistant from 0 over [0, 360)), or None."""
    n = len(c)
    m = 2.0 * plane * n / 360.0  # the mirror in steps
    if abs(m - round(m)) > 1e-9:
        return None
    return (int(round(m)) - np.arange(n)) % n


#: A symmetric Monte Carlo table is called asymmetric with at most this probability (:func:`table_symmetry`).
SYMMETRY_ALPHA = 1e-3


def symmetry_z(n_values: int, alpha: float = SYMMETRY_ALPHA) -> float:
    """The two-sided standard normal quantile at ``alpha`` / ``n_values`` (Bonferroni over the values
    compared): the z of :func:`table_symmetry`'s Monte Carlo test."""
    from statistics import NormalDist

    return NormalDist().inv_cdf(1.0 - alpha / (2.0 * max(int(n_values), 1)))


def table_symmetry(c, table, tolerance, stderr=None) -> int:
    """The EULUMDAT symmetry indicator [EULUMDAT] of a table (rows per C, equidistant over [0, 360))
    symmetric within its error: 1 the vertical axis, 4 both planes, 2 the C0-C180 plane, 3 the C90-C270
    plane, else 0.

    ``tolerance`` (cd, scalar or per value): the allowance of an exact measurement (float32 rounding);
    two values mirror each other when they differ by at most the sum of theirs. ``stderr`` (cd, per
    value): a Monte Carlo measurement's standard errors; then the allowance of a pair is
    z sqrt(se_a^2 + se_b^2) (their difference's standard error; independent passes per direction)
    plus the tolerances, z = :func:`symmetry_z` of the number of values (Bonferroni): a table that
    is symmetric is called asymmetric with probability at most :data:`SYMMETRY_ALPHA` per test."""
    t = np.asarray(table, np.float64)
    tol = np.broadcast_to(np.asarray(tolerance, np.float64), t.shape)
    se = None if stderr is None else np.broadcast_to(np.abs(np.asarray(stderr, np.float64)), t.shape)
    z = symmetry_z(t.size)

    def within(idx):
        allow = tol + tol[idx]
        if se is not None:
            allow = allow + z * np.hypot(se, se[idx])
        return bool(np.all(np.abs(t - t[idx]) <= allow))

    def same(idx):
        return idx is not None and within(idx)

    if within(np.zeros(len(t), int)):
        return 1
    s0, s90 = same(_mirror(c, 0.0)), same(_mirror(c, 90.0))
    if len(c) % 4 == 0 and s0 and s90:
        return 4
    if len(c) % 2 == 0 and s0:
        return 2
    if len(c) % 4 == 0 and s90:
        return 3
    return 0


def coarse_note(exported_lm: float, measured_lm: float | None, what: str) -> str | None:
    """One line when the exported table's own integral differs from the measured flux by more than
    :data:`COARSE_LIMIT`, else None."""
    if not measured_lm or not math.isfinite(measured_lm):
        return None
    rel = exported_lm / measured_lm - 1.0
    if abs(rel) <= COARSE_LIMIT:
        return None
    return (f"warning: the exported table integrates to {exported_lm:.6g} lm, {100 * rel:+.2f} % from the measured "
            f"{measured_lm:.6g} lm ({what}; limit {100 * COARSE_LIMIT:g} %): its angles are too coarse for this "
            "distribution (a finer --resolution follows it better)")


def source_photometry(emitters, in_scene: bool):
    """The :class:`~steradian.luminaires.files.Photometry` of the measured luminaire when it is one
    ``photometric`` emitter with a file, measured by itself (``in_scene`` False); else None."""
    if in_scene or len(emitters) != 1:
        return None
    ph = getattr(emitters[0], "m_photometry", None)
    return ph if ph is not None and getattr(ph, "metadata", None) else None


def _deg(v, wide=False) -> str:
    return "not reached" if v is None else ("wider than 180°" if wide else f"{v:.1f}°")


def _planes(spread: dict) -> str:
    wide = spread.get("wider_than_180", [])
    return ", ".join(f"{k} {_deg(spread[k], k in wide)}" for k in ("C0-C180", "C90-C270"))


def figure_rows(fig: dict) -> list[list[str]]:
    """The figures of :func:`datasheet_figures` as the rows (figure, value, definition) of a datasheet table."""
    mx, b, f, code = fig["max_intensity"], fig["beam_angle"], fig["field_angle"], fig["cie_flux_code"]
    down = fig["downward_fraction"]
    return [["maximum intensity", f"{mx['value']:.6g} cd at C{mx['c']:g}, gamma {mx['gamma']:g}°",
             "the largest tabulated value"],
            ["beam angle (50 %)", _planes(b), b["definition"]],
            ["field angle (10 %)", _planes(f), f["definition"]],
            ["luminous flux", f"{fig['flux']:.6g} lm", "integral of the table (bilinear in C and cos gamma)"],
            ["downward / upward", "-" if down is None else f"{100 * down:.1f} % / {100 * (1 - down):.1f} %",
             "flux below / above the horizontal (gamma 90°)"],
            ["CIE flux code", code["text"], code["definition"]]]


def zonal_rows(fig: dict, step: float = 30.0) -> list[list[str]]:
    """The zonal lumens merged into ``step``-degree zones: (zone, lm, % of the flux)."""
    rows, total = [], fig["flux"] or 1.0
    zones = fig["zonal_lumens"]
    for lo in np.arange(0.0, 180.0, step):
        lm = sum(z["lm"] for z in zones if lo <= z["gamma_from"] < lo + step)
        rows.append([f"{lo:g}-{lo + step:g}°", f"{lm:.5g}", f"{100 * lm / total:.1f} %"])
    return rows
