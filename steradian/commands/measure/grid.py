"""``steradian measure irradiance --grid``: irradiance on a calculation grid, written as a point CSV,
a false-colour map (PNG) and an HTML page with Emin, Eavg, Emax and U0 = Emin/Eavg.

The grid's geometry and statistics are :mod:`steradian.luminaires.grid`; the map and the page
:mod:`steradian.luminaires.charts`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import MeasureError
from ...outputs import atomic_path, check_writable, output_set
from ..options import planned_run
from .common import exact_probes, header, measuring, say_notes, setup, target_status
from .interruption import Interruption

__all__ = ["add_grid_option", "grid_outputs", "run_grid"]

_GRID_HELP = ("a calculation grid instead of --points: ORIGIN EDGE_U EDGE_V NUxNV (x,y,z vectors in m; the "
              "normal is EDGE_U x EDGE_V) or SHAPE_ID [NUxNV] (a rectangle of the scene; default 10x10); points "
              "at the cell centres (a vector that starts with '-': quote the whole spec, --grid='-2,-1,0 4,0,0 "
              "0,3,0 8x6'); writes the CSV, a false-colour map (PNG) and an HTML page with Emin, Eavg, Emax and "
              "U0 = Emin/Eavg, named after -o GRID.csv (default out/<scene>_grid.csv)")


def add_grid_option(group) -> None:
    """``--grid`` in the (mutually exclusive) group that holds ``--points``."""
    group.add_argument("--grid", nargs="+", default=None, metavar="SPEC", help=_GRID_HELP)


def _plane(args, scene):
    from ...luminaires.grid import parse_counts, parse_vector, plane_from_shape, plane_from_vectors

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
    from ...luminaires.grid import parse_counts, parse_vector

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


def run_grid(args) -> int:
    """``measure irradiance --grid``."""
    from ...luminaires.grid import luminaire_marks, measure_grid
    from ...spectral import channel_meaning

    _check_counts_early(args)
    out = args.output or Path("out") / f"{args.scene.stem}_grid.csv"
    if out.suffix.lower() != ".csv":
        raise MeasureError(f"-o {out}: the output must be a .csv file (the map and the page go beside it)")
    for p in grid_outputs(out):
        check_writable(p)
    loaded, st = setup(args, "irradiance", exact_probes)  # the variant as for points, flux and intensity
    plane = _plane(args, loaded.scene)
    # The estimator's options of measure irradiance, where the parser has them (--light-sampling, --sampler-type).

    def run(n, k, seed, progress=not args.no_progress):
        return measure_grid(loaded.scene, plane, n, k, seed, loaded.interreflections, args.photometric,
                            progress=progress, light_sampling=getattr(args, "light_sampling", "control_variate"),
                            sampler_type=getattr(args, "sampler_type", "auto"), run_calls=st.calls)

    spp, passes = loaded.spp, args.passes
    exact = exact_probes(loaded.scene, loaded.interreflections)
    # --scheduler: the passes' probe calls run together on the cluster (common.measuring); exact: here
    with measuring(args, st, exact):
        if not exact:  # a long run says so; --max-seconds cuts it
            def probe(n, k, seed):
                r = run(n, k, seed, progress=False).probes
                return r, r.value, r.stderr, r.seconds, r.passes >= k
            st.plan = planned_run(args, probe, spp, passes)
            spp, passes = st.plan.spp, st.plan.passes
        g = run(spp, passes, args.seed)
    r = g.probes
    cut = Interruption.of(r, passes)
    method = {"method": r.method} if r.method else {}  # which estimator and sampler the figures come from
    extra = {"measured": "received: irradiance on a calculation grid, in the scene", **method, "quantity": r.quantity,
             "units": r.units, "channels": r.channels, "spp": r.spp, "passes": r.passes, "exact": r.exact,
             "channels_meaning": channel_meaning(r.quantity), **plane.describe(), "grid_statistic_of": g.field_label,
             **{f"grid_{k}": v for k, v in g.stats.as_dict().items()}, **cut.fields()}
    hdr = header(args, st, loaded.scene, extra, g.notes)
    _write_grid(out, g, hdr, cut, luminaire_marks(loaded.scene, plane))
    print(f"wrote {', '.join(str(p) for p in grid_outputs(out))} ({plane.nu}x{plane.nv} points on {plane.name}, "
          f"{r.units}, " + ("exact" if r.exact else f"{r.spp} spp in {r.passes} passes") + ")"
          + (f" ({cut.note()})" if cut else ""))
    for line in _summary_lines(g):
        print("  " + line)
    say_notes(g.notes, loaded.scene)
    # a cluster lost after some passes: they were written, marked; one line, exit 2 (target_status)
    return cut.exit_code(target_status(args, st))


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
    from ...figures import figure_png
    from ...luminaires.charts import VALUE_CHART_MAX, illuminance_map_figure, value_chart_figure
    from ...luminaires.grid import value_decimals, world_axes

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


def _write_grid(out: Path, g, hdr: dict, cut: Interruption, marks=()) -> None:
    from ...compare.report import html_page
    from ...pointcsv import write_probe_csv

    csv_path, png_path, html_path = grid_outputs(out)
    s, units = g.stats, g.probes.units
    png, chart, dec = _grid_figures(g, list(marks))
    cols, rows = cut.mark_rows(*_grid_rows(g))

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
        ("paragraph", "; ".join(([cut.note()] if cut else []) + g.notes + hdr.get("luminaire_units", []))
         or "radiometric units"),
    ])
    with output_set():
        write_probe_csv(csv_path, cols, rows, g.probes, hdr)
        with atomic_path(png_path) as tmp:
            Path(tmp).write_bytes(png)
        with atomic_path(html_path) as tmp:
            Path(tmp).write_text(page, encoding="utf-8")
