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
from .common import exact_probes, header, say_notes, setup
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
    from ...backend import DEFAULT_VARIANT
    from ...luminaires.grid import measure_grid
    from ...spectral import channel_meaning

    _check_counts_early(args)
    out = args.output or Path("out") / f"{args.scene.stem}_grid.csv"
    if out.suffix.lower() != ".csv":
        raise MeasureError(f"-o {out}: the output must be a .csv file (the map and the page go beside it)")
    for p in grid_outputs(out):
        check_writable(p)
    # --variant auto does not reach grids yet (their CSV and map keep the RGB layout): llvm_ad_rgb.
    loaded, st = setup(args, "irradiance", exact_probes, DEFAULT_VARIANT if args.variant == "auto" else None)
    plane = _plane(args, loaded.scene)
    # The estimator's options of measure irradiance, where the parser has them (--light-sampling, --sampler-type).
    g = measure_grid(loaded.scene, plane, loaded.spp, args.passes, args.seed, loaded.interreflections,
                     args.photometric, progress=not args.no_progress,
                     light_sampling=getattr(args, "light_sampling", "control_variate"),
                     sampler_type=getattr(args, "sampler_type", "auto"))
    r = g.probes
    cut = Interruption.of(r, args.passes)
    method = {"method": r.method} if r.method else {}  # which estimator and sampler the figures come from
    extra = {"measured": "received: irradiance on a calculation grid, in the scene", **method, "quantity": r.quantity,
             "units": r.units, "channels": r.channels, "spp": r.spp, "passes": r.passes, "exact": r.exact,
             "channels_meaning": channel_meaning(r.quantity), **plane.describe(), "grid_statistic_of": g.field_label,
             **{f"grid_{k}": v for k, v in g.stats.as_dict().items()}, **cut.fields()}
    hdr = header(args, st, loaded.scene, extra, g.notes)
    _write_grid(out, g, hdr, cut)
    print(f"wrote {', '.join(str(p) for p in grid_outputs(out))} ({plane.nu}x{plane.nv} points on {plane.name}, "
          f"{r.units}, " + ("exact" if r.exact else f"{r.spp} spp in {r.passes} passes") + ")"
          + (f" ({cut.note()})" if cut else ""))
    for line in _summary_lines(g):
        print("  " + line)
    say_notes(g.notes, loaded.scene)
    return cut.exit_code(0)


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
             f"of: {g.field_label}; {s.method}"]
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


def _write_grid(out: Path, g, hdr: dict, cut: Interruption) -> None:
    from ...compare.report import html_page
    from ...figures import figure_png
    from ...luminaires.charts import illuminance_map_figure
    from ...pointcsv import write_probe_csv

    csv_path, png_path, html_path = grid_outputs(out)
    s, units = g.stats, g.probes.units
    title = (f"{g.plane.name}: Emin {s.e_min:.4g}, Eavg {s.e_avg:.4g}, Emax {s.e_max:.4g} {units}, "
             f"U0 {s.u0:.3f}")
    u, v = g.plane.coordinates()
    png = figure_png(illuminance_map_figure(g.field, u, v, g.plane.size, units, g.field_label, title))
    cols, rows = cut.mark_rows(*_grid_rows(g))

    def err(e):  # an exact grid says so rather than print a standard error of 0.0
        return "none: exact to float32" if g.probes.exact else ("none: one pass" if not np.isfinite(e) else e)

    table = [["Emin", s.e_min, err(s.e_min_stderr), units], ["Eavg", s.e_avg, err(s.e_avg_stderr), units],
             ["Emax", s.e_max, err(s.e_max_stderr), units], ["U0 = Emin/Eavg", s.u0, err(s.u0_stderr), "1"]]
    page = html_page(f"Illuminance grid: {g.plane.name}", [
        ("paragraph", f"{g.plane.nu} x {g.plane.nv} points at the cell centres of a {g.plane.size[0]:.4g} m x "
                      f"{g.plane.size[1]:.4g} m plane (origin {g.plane.origin.tolist()}, normal "
                      f"{np.round(g.plane.normal, 6).tolist()}); scene {hdr.get('scene', '')}."),
        ("table", ["statistic", "value", "standard error", "unit"], table),
        ("paragraph", f"Statistics of: {g.field_label}. {s.method}."),
        ("image", "grid", png, f"false colour in {units}, contour lines at the scale bar's marks"),
        ("paragraph", "; ".join(([cut.note()] if cut else []) + g.notes + hdr.get("luminaire_units", []))
         or "radiometric units"),
    ])
    with output_set():
        write_probe_csv(csv_path, cols, rows, g.probes, hdr)
        with atomic_path(png_path) as tmp:
            Path(tmp).write_bytes(png)
        with atomic_path(html_path) as tmp:
            Path(tmp).write_text(page, encoding="utf-8")
