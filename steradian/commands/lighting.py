"""Lighting outputs of ``measure``: the illuminance grid (``measure irradiance --grid``) and the
polar candela diagram of ``measure intensity``.

The grid's geometry and statistics are :mod:`steradian.luminaires.grid`; the charts
:mod:`steradian.luminaires.charts`. ``steradian.commands.measure`` calls in here through
:func:`add_grid_option`, :func:`run_grid`, :func:`add_diagram_option` and :func:`write_diagram`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import MeasureError
from ..outputs import atomic_path, check_writable, output_set

__all__ = ["add_diagram_option", "add_grid_option", "diagram_paths", "diagram_page", "grid_outputs", "luminaire_header",
           "run_grid", "write_diagram"]

_GRID_HELP = ("a calculation grid instead of --points: ORIGIN EDGE_U EDGE_V NUxNV (x,y,z vectors in m; the "
              "normal is EDGE_U x EDGE_V) or SHAPE_ID [NUxNV] (a rectangle of the scene; default 10x10); points "
              "at the cell centres (a vector that starts with '-': quote the whole spec, --grid='-2,-1,0 4,0,0 "
              "0,3,0 8x6'); writes the CSV, a false-colour map (PNG) and an HTML page with Emin, Eavg, Emax and "
              "U0 = Emin/Eavg, named after -o GRID.csv (default out/<scene>_grid.csv)")


def luminaire_header(scene) -> dict:
    """``{"luminaire_units": [...]}`` when the scene has luminaires that state their units (else empty)."""
    from ..photometry import luminaire_notes

    notes = luminaire_notes(scene)
    return {"luminaire_units": notes} if notes else {}


def add_grid_option(group) -> None:
    """``--grid`` in the (mutually exclusive) group that holds ``--points``."""
    group.add_argument("--grid", nargs="+", default=None, metavar="SPEC", help=_GRID_HELP)


def _plane(args, scene):
    from ..luminaires.grid import parse_counts, parse_vector, plane_from_shape, plane_from_vectors

    spec = _spec(args)
    if len(spec) == 4:
        o, e1, e2 = (parse_vector(t, w) for t, w in zip(spec[:3], ("ORIGIN", "EDGE_U", "EDGE_V")))
        return plane_from_vectors(o, e1, e2, parse_counts(spec[3]))
    if len(spec) in (1, 2):
        return plane_from_shape(scene, spec[0], parse_counts(spec[1] if len(spec) == 2 else "10x10"))
    raise MeasureError(f"--grid {' '.join(spec)}: give ORIGIN EDGE_U EDGE_V NUxNV (4 values) or SHAPE_ID [NUxNV]")


def _spec(args) -> list[str]:
    """The --grid values, split at white space (a quoted spec is one argument)."""
    return " ".join(args.grid).split()


def grid_outputs(csv_path: Path) -> tuple[Path, Path, Path]:
    """The CSV, its map (PNG) and its page (HTML): one stem."""
    return csv_path, csv_path.with_suffix(".png"), csv_path.with_suffix(".html")


def _check_counts_early(args) -> None:
    """Counts and vectors of a 4-value --grid before the scene loads (a shape's counts too)."""
    from ..luminaires.grid import parse_counts, parse_vector

    spec = _spec(args)
    if len(spec) == 4:
        for t, w in zip(spec[:3], ("ORIGIN", "EDGE_U", "EDGE_V")):
            parse_vector(t, w)
        parse_counts(spec[3])
    elif len(spec) == 2:
        parse_counts(spec[1])
    elif len(spec) != 1:
        raise MeasureError(f"--grid {' '.join(spec)}: give ORIGIN EDGE_U EDGE_V NUxNV (4 values) or "
                           "SHAPE_ID [NUxNV]")


def run_grid(args, setup, header, say_notes) -> int:
    """``measure irradiance --grid``. ``setup() -> LoadedScene``, ``header(scene, extra, notes) -> dict``
    and ``say_notes(notes, scene)`` are the measure command's own."""
    from ..luminaires.grid import luminaire_marks, measure_grid
    from ..spectral import channel_meaning

    _check_counts_early(args)
    out = args.output or Path("out") / f"{args.scene.stem}_grid.csv"
    if out.suffix.lower() != ".csv":
        raise MeasureError(f"-o {out}: the output must be a .csv file (the map and the page go beside it)")
    for p in grid_outputs(out):
        check_writable(p)
    loaded = setup()
    plane = _plane(args, loaded.scene)
    # The estimator's options of measure irradiance, where the parser has them (--light-sampling, --sampler-type).
    g = measure_grid(loaded.scene, plane, loaded.spp, args.passes, args.seed, loaded.interreflections,
                     args.photometric, progress=not args.no_progress,
                     light_sampling=getattr(args, "light_sampling", "control_variate"),
                     sampler_type=getattr(args, "sampler_type", "auto"))
    r = g.probes
    method = {"method": r.method} if r.method else {}  # which estimator and sampler the figures come from
    extra = {"measured": "received: irradiance on a calculation grid, in the scene", **method, "quantity": r.quantity,
             "units": r.units, "channels": r.channels, "spp": r.spp, "passes": r.passes, "exact": r.exact,
             "channels_meaning": channel_meaning(r.quantity), **plane.describe(), "grid_statistic_of": g.field_label,
             **{f"grid_{k}": v for k, v in g.stats.as_dict().items()}}
    hdr = header(loaded.scene, extra, g.notes)
    _write_grid(out, g, hdr, luminaire_marks(loaded.scene, plane))
    print(f"wrote {', '.join(str(p) for p in grid_outputs(out))} ({plane.nu}x{plane.nv} points on {plane.name}, "
          f"{r.units}, " + ("exact" if r.exact else f"{r.spp} spp in {r.passes} passes") + ")")
    for line in _summary_lines(g):
        print("  " + line)
    say_notes(g.notes, loaded.scene)
    return 0


def _pm(value: float, err: float, exact: bool) -> str:
    if exact:
        return f"{value:.6g}"
    if not np.isfinite(err):
        return f"{value:.6g} (no standard error: one pass)"
    return f"{value:.6g} +- {err:.2g}"


def _summary_lines(g) -> list[str]:
    s, u, x = g.stats, g.probes.units, g.probes.exact
    lines = [f"Emin = {_pm(s.e_min, s.e_min_stderr, x)} {u}", f"Eavg = {_pm(s.e_avg, s.e_avg_stderr, x)} {u}",
             f"Emax = {_pm(s.e_max, s.e_max_stderr, x)} {u}", f"U0 = Emin/Eavg = {_pm(s.u0, s.u0_stderr, x)}",
             f"Ud = Emin/Emax = {_pm(s.ud, s.ud_stderr, x)}", f"of: {g.field_label}; {s.method}"]
    return lines


def _grid_rows(g) -> tuple[list[str], list[list[str]]]:
    P, N = g.plane.points()
    u, v = g.plane.coordinates()
    cols = ["i", "j", "u", "v", "x", "y", "z", "nx", "ny", "nz"]
    rows = []
    for k in range(P.shape[0]):
        j, i = divmod(k, g.plane.nu)
        rows.append([str(i), str(j), f"{u[i]:.9g}", f"{v[j]:.9g}", *(f"{x:.9g}" for x in P[k]),
                     *(f"{x:.9g}" for x in N[k])])
    return cols, rows


def _grid_figures(g, marks) -> tuple[bytes, bytes | None, int]:
    """The false-colour map and, for grids up to VALUE_CHART_MAX points a side, the value chart (PNG
    bytes), and the decimals every value of the page shares."""
    from ..figures import figure_png
    from ..luminaires.charts import VALUE_CHART_MAX, illuminance_map_figure, value_chart_figure
    from ..luminaires.grid import value_decimals, world_axes

    s, units = g.stats, g.probes.units
    dec = value_decimals([s.e_min, s.e_avg, s.e_max])
    title = (f"{g.plane.name}: Emin {s.e_min:.{dec}f}, Eavg {s.e_avg:.{dec}f}, Emax {s.e_max:.{dec}f} {units}, "
             f"U0 {s.u0:.3f}, Ud {s.ud:.3f}")
    u, v = g.plane.coordinates()
    world = world_axes(g.plane)
    png = figure_png(illuminance_map_figure(g.field, u, v, g.plane.size, units, g.field_label, title,
                                            world=world, marks=marks))
    chart = None
    if max(g.plane.nu, g.plane.nv) <= VALUE_CHART_MAX:
        chart = figure_png(value_chart_figure(g.field, u, v, g.plane.size, units, dec, g.plane.name, world, marks))
    return png, chart, dec


def _write_grid(out: Path, g, hdr: dict, marks=()) -> None:
    from ..compare.report import html_page
    from ..pointcsv import write_probe_csv

    csv_path, png_path, html_path = grid_outputs(out)
    s, units = g.stats, g.probes.units
    png, chart, dec = _grid_figures(g, list(marks))
    cols, rows = _grid_rows(g)
    def err(e):  # an exact grid says so rather than print a standard error of 0.0
        return "none: exact to float32" if g.probes.exact else ("none: one pass" if not np.isfinite(e) else f"{e:.2g}")

    table = [["Emin", f"{s.e_min:.{dec}f}", err(s.e_min_stderr), units],
             ["Eavg", f"{s.e_avg:.{dec}f}", err(s.e_avg_stderr), units],
             ["Emax", f"{s.e_max:.{dec}f}", err(s.e_max_stderr), units],
             ["U0 = Emin/Eavg", f"{s.u0:.3f}", err(s.u0_stderr), "1"],
             ["Ud = Emin/Emax", f"{s.ud:.3f}", err(s.ud_stderr), "1"]]
    lum = [[m["id"], ", ".join(f"{c:.4g}" for c in m["position"]), f"{m['height_m']:.4g}",
            f"{m['x']:.4g}, {m['y']:.4g}" + ("" if m["inside"] else " (outside the grid)")] for m in marks]
    page = html_page(f"Illuminance grid: {g.plane.name}", [
        ("paragraph", f"Calculation plane {g.plane.name}: {g.plane.nu} x {g.plane.nv} points at the cell centres "
                      f"of a {g.plane.size[0]:.4g} m x {g.plane.size[1]:.4g} m plane (origin "
                      f"{g.plane.origin.tolist()}, normal {np.round(g.plane.normal, 6).tolist()}); scene "
                      f"{hdr.get('scene', '')}. Ud = Emin/Emax: the diversity (CIBSE SLL Code for Lighting; g2 of "
                      "DIN 5035)."),
        ("table", ["statistic", "value", "standard error", "unit"], table),
        ("paragraph", f"Statistics of: {g.field_label}. {s.method}."),
        ("image", "grid", png, f"false colour in {units} and contour lines at the scale bar's marks, both "
                               "interpolated linearly between the calculation points (grey: beyond the outermost "
                               "points); stars: the luminaires' foot points with their mounting heights"),
        *([("image", "values", chart, f"value chart: {units} at each calculation point")] if chart else []),
        *([("table", ["luminaire", "position (m, world)", "mounting height (m)", "foot point on the axes"], lum)]
          if lum else []),
        ("paragraph", "; ".join(g.notes + hdr.get("luminaire_units", [])) or "radiometric units"),
    ])
    with output_set():
        write_probe_csv(csv_path, cols, rows, g.probes, hdr)
        with atomic_path(png_path) as tmp:
            Path(tmp).write_bytes(png)
        with atomic_path(html_path) as tmp:
            Path(tmp).write_text(page, encoding="utf-8")


# --- the polar candela diagram of measure intensity ----------------------------------------------

def add_diagram_option(q) -> None:
    q.add_argument("--no-diagram", action="store_true",
                   help="do not write the polar intensity diagram (<output>_polar.png and .html) beside the output")


def diagram_paths(out: Path) -> tuple[Path, Path]:
    stem = out.with_suffix("")
    return stem.with_name(stem.name + "_polar.png"), stem.with_name(stem.name + "_polar.html")


def write_diagram(out: Path, m, grid: str, scene_name: str, source=None) -> tuple[Path, Path]:
    """The C0-C180 / C90-C270 polar diagram of the map ``m`` (an IntensityMap) beside ``out``, with
    the datasheet figures (``source``: the measured luminaire's file, for its name)."""

    png, page = diagram_page(m, grid, scene_name, source)
    png_path, html_path = diagram_paths(out)
    with output_set():
        with atomic_path(png_path) as tmp:
            Path(tmp).write_bytes(png)
        with atomic_path(html_path) as tmp:
            Path(tmp).write_text(page, encoding="utf-8")
    print(f"wrote {png_path}, {html_path} (polar intensity diagram)", file=sys.stdout)
    return png_path, html_path


def _luminaire_title(source, scene_name: str) -> str:
    kw = dict(source.metadata.get("keywords", [])) if source is not None else {}
    name = " ".join(v for v in (kw.get("MANUFAC"), kw.get("LUMINAIRE") or kw.get("LUMCAT")) if v)
    return name[:90] or scene_name


def _plane_table(c, gamma, table, names):
    """Rows at the table's own gamma angles, columns in the order of ``names`` (C0, C90, C180, C270)."""
    from ..luminaires.charts import plane_profiles

    c360, t360 = (c, table) if c[-1] >= 360.0 else (np.append(c, 360.0), np.vstack([table, table[:1]]))
    profiles = plane_profiles(c360, gamma, t360)
    return profiles, [[f"{g:g}"] + [f"{profiles[n][k]:.6g}" for n in names] for k, g in enumerate(gamma)]


def diagram_page(m, grid: str, scene_name: str, source=None) -> tuple[bytes, str]:
    """(PNG, HTML) of the polar diagram and, on the C-gamma grid, the datasheet figures."""
    from ..compare.report import html_page
    from ..figures import figure_png
    from ..luminaires.charts import polar_intensity_figure
    from ..luminaires.datasheet import datasheet_figures, figure_rows, zonal_rows
    from ..luminaires.export import table_of

    c, gamma, table, _ = table_of(m)
    table = np.clip(table, 0.0, None)
    label = m.quantity if m.value.shape[-1] == 1 else f"{m.quantity}, mean of the channels"
    blocks = []
    if grid == "c-gamma":
        fig = datasheet_figures(c, gamma, table, source.lamp_lumens if source is not None else None)
        klm_of = source.lamp_lumens if source is not None and source.lamp_lumens else fig["flux"]
        per_klm = 1000.0 / klm_of if m.units == "cd" and klm_of else None
        title = f"{_luminaire_title(source, scene_name)}; {fig['flux']:.5g} lm" if m.units == "cd" else scene_name
        profiles, rows = _plane_table(c, gamma, table, ("C0", "C90", "C180", "C270"))
        names, axes = ("C0", "C180", "C90", "C270"), "gamma from the luminaire's axis, C planes about it"
        blocks += [("table", ["figure", "value", "definition"], figure_rows(fig)),
                   ("table", ["zone (gamma)", "lm", "share"], zonal_rows(fig))]
        head = ["gamma (deg)", "C0", "C90", "C180", "C270"]
        klm = (f"; cd/klm = cd x 1000 / {klm_of:.6g} lm (" + ("the file's lamp flux)" if source is not None and
               source.lamp_lumens else "the measured luminaire flux: absolute photometry)")) if per_klm else ""
    else:
        per_klm, title = None, f"{scene_name}: {label}"
        profiles, rows = _plane_table(c, gamma, table, ("C0", "C90", "C180", "C270"))
        profiles = {k.replace("C", "phi"): v for k, v in profiles.items()}
        names, axes = ("phi0", "phi180", "phi90", "phi270"), "theta from world +z, phi planes from +x"
        head, klm = ["theta (deg)", "phi0", "phi90", "phi180", "phi270"], ""
    zero = "nadir (the luminaire's axis)" if grid == "c-gamma" else "world +z"
    png = figure_png(polar_intensity_figure(gamma, profiles, m.units, title, names, zero, per_klm))
    where = ("measured at the table nodes" if m.nodes else
             "nodes at gamma = 0 and 180 and at the half planes from the pixel centres by linear interpolation")
    page = html_page(f"Intensity diagram: {title}", [
        ("paragraph", f"{label} in {m.units}; {axes}; measured at r = {m.distance:g} m; {where}{klm}."),
        ("image", "polar", png, f"{names[0]}-{names[1]} solid, {names[2]}-{names[3]} dashed"),
        *blocks,
        ("table", head, rows),
        ("paragraph", "; ".join(m.notes)),
    ])
    return png, page
