"""``steradian measure intensity SCENE``: the far-field intensity distribution I(theta, phi) of the
emitters (:mod:`steradian.farfield`), to an EXR, an IES LM-63 file or a EULUMDAT file, with a polar
candela diagram (PNG and HTML) beside it."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ... import exr
from ...errors import MeasureError
from ...farfield import GRIDS, intensity_map, isolated_scene, parse_resolution
from ...luminaires.export import export_nodes
from ...outputs import atomic_path, check_writable, output_set
from ...spectral import colour_rendering_notes
from .common import (add_common_args, add_in_scene_arg, exact_note, header, measured, raise_if_lost, say_notes,
                     setup, target_status)

__all__ = ["diagram_page", "diagram_paths", "register", "run_intensity", "write_diagram"]


def register(msub) -> None:
    q = msub.add_parser("intensity", help="far-field intensity distribution I(theta, phi) to an EXR")
    add_common_args(q, 16)
    q.add_argument("--emitter", default=None, metavar="ID", help="one emitter (its id or its shape's id)")
    q.add_argument("--resolution", default=None,
                   help="THETAxPHI pixels (default 90x180); .ies/.ldt/--json: nodes every 180/THETA x 360/PHI "
                        "degrees (default: a photometric emitter's own equidistant angles, else 90x180)")
    q.add_argument("--distance", type=float, default=None,
                   help="measuring distance in m (default and minimum: 5 x luminaire size, at least 1 m; at most "
                        "1000 x that, float32)")
    q.add_argument("--grid", choices=GRIDS, default="theta-phi",
                   help="theta-phi: theta from world +z, phi from +x (default); c-gamma: gamma from the "
                        "luminaire's axis, C planes about it (IES type C; the header states the axes)")
    add_in_scene_arg(q)
    q.add_argument("-o", "--output", type=Path, default=None, help="output EXR (default out/<scene>_intensity.exr), or .ies: an IES LM-63 file in cd on the "
                        "C-gamma grid with the measured flux, or .ldt: the same as EULUMDAT")
    q.add_argument("--no-diagram", action="store_true",
                   help="do not write the polar intensity diagram (<output>_polar.png and .html) beside the output")
    q.add_argument("--json", action="store_true",
                   help="print the datasheet figures as JSON (maximum intensity and its direction, beam and field "
                        "angles, flux, downward/upward fractions, CIE flux code, zonal lumens; measured on C-gamma "
                        "table nodes); the files' messages go to standard error")
    q.set_defaults(func=run_intensity)


def _exact(args):
    """Whether the intensity of the chosen emitters (by themselves or in the scene) is exact."""
    def exact(scene, interreflections: int):
        from ...selection import effective_interreflections, exact_for, select_emitters

        ems = select_emitters(scene, args.emitter)
        measured_scene = scene if args.in_scene else isolated_scene(ems)
        return exact_for(measured_scene, ems, effective_interreflections(measured_scene, interreflections))
    return exact


def run_intensity(args) -> int:
    if not args.json:
        return _run_intensity(args)[0]
    import contextlib

    from ...luminaires.export import figures_json

    with contextlib.redirect_stdout(sys.stderr):  # --json: stdout carries the figures only
        status, m, nodes, cut = _run_intensity(args)
    print(json.dumps({**figures_json(m, nodes[3], nodes[2]), **cut.fields()}, allow_nan=False))
    return status


def _run_intensity(args):
    res = parse_resolution(args.resolution or "90x180")
    out = args.output or Path("out") / (args.scene.stem + "_intensity.exr")
    if out.suffix.lower() not in (".exr", ".ies", ".ldt"):
        raise MeasureError(f"-o {out}: the output must be an .exr, .ies or .ldt file")
    check_writable(out)  # before the measurement
    diagram = diagram_paths(out) if not args.no_diagram else ()  # the polar diagram (below)
    for p in diagram:
        check_writable(p)
    # an LM-63 or EULUMDAT file, or --json: candela on C-gamma table nodes (steradian.luminaires.export)
    ies = out.suffix.lower() in (".ies", ".ldt") or args.json
    exact = _exact(args)
    loaded, st = setup(args, "irradiance", exact)
    scene = loaded.scene
    nodes = export_nodes(scene, args.emitter, args.in_scene, res, args.resolution is None) if ies else None
    m, cut = measured(args, st, lambda n, k, seed: st.call(
        intensity_map, args.emitter, res, n, k, seed, st.interreflections, args.photometric or ies, args.distance,
        progress=not args.no_progress, in_scene=args.in_scene, grid="c-gamma" if ies else args.grid,
        nodes=nodes[:2] if nodes else None), loaded.spp, exact(scene, st.interreflections))
    if out.suffix.lower() in (".ies", ".ldt"):
        _write_ies(out, m, loaded, nodes, args.emitter, cut, st.cluster)
        if diagram:
            write_diagram(out, m, "c-gamma", args.scene.name, nodes[3])
        say_notes(m.notes, scene)
        return cut.exit_code(target_status(args, st)), m, nodes, cut
    layers = {m.quantity: m.value, m.quantity + "_stderr": m.stderr}
    exr.write(out, layers, units={m.quantity: m.units, m.quantity + "_stderr": m.units},
              header={**header(args, st, scene, m.header(), m.notes), **cut.fields()},
              channels={m.quantity: m.channels, m.quantity + "_stderr": m.channels})
    axes = "gamma x C" if args.grid == "c-gamma" else "theta x phi"
    print(f"wrote {out} ({m.units}, {res[0]}x{res[1]} {axes}, r = {m.distance:g} m"
          + (", " + exact_note(loaded.spp, args.passes) + ")" if m.exact else f", {m.spp} spp in {m.passes} passes)")
          + (f" ({cut.note()})" if cut else ""))
    for n in m.notes + (colour_rendering_notes(scene, args.emitter) if args.photometric else []):
        if not n.startswith("warning: "):
            print(f"  note: {n}")
    if diagram:
        write_diagram(out, m, "c-gamma" if ies else args.grid, args.scene.name, nodes[3] if nodes else None)
    say_notes(m.notes, scene)
    return cut.exit_code(target_status(args, st)), m, nodes, cut


def _write_ies(out: Path, m, loaded, nodes, emitter, cut, cluster: dict | None = None) -> None:
    """``measure intensity -o L.ies``: the measured table as an IES LM-63 or EULUMDAT file
    (steradian.luminaires.export: the source's keywords kept, the coarse check). An interrupted
    measurement (``cut``) writes the whole passes it finished, marked in ``[_SAMPLING]`` (EULUMDAT:
    its date/user line) and on the terminal, as the other measure outputs; ``cluster`` (``--scheduler``:
    the header's ``cluster`` field) is recorded as ``[_CLUSTER]`` (EULUMDAT: on that line too)."""
    from ...luminaires.export import export_text
    from ...measurement import plugin_flux
    from ...selection import emitter_names, select_emitters

    keywords = {"_STERADIAN": "measured by steradian measure intensity (c-gamma grid, table nodes)",
                "_ANGLES": nodes[2],
                "_UNITS": "; ".join(n for n in m.notes if n.startswith("photometric")),
                "_SAMPLING": f"{m.spp} spp in {m.passes} passes, exact={m.exact}" + (f"; {cut.note()}" if cut else "")}
    ems = select_emitters(loaded.scene, emitter)
    emitted = plugin_flux(ems, True) if not m.in_scene else None
    try:
        text, notes = export_text(out.suffix, m, out.stem, keywords, nodes[3],
                                  float(emitted[0]) if emitted is not None else None, cluster=cluster)
    except ValueError as e:
        raise MeasureError(f"-o {out}: {e} (use .ies or .exr)") from None
    if emitted is None:  # the coarse check needs a flux independent of the table
        why = ("measured in the scene (--in-scene): no emitter flux() applies" if m.in_scene else
               "no flux() of its own for " + ", ".join(emitter_names(ems)) + " (steradian measure flux gives "
               "the flux to compare with the table's [_FLUX])")
        notes.append(f"note: the coarse-export check was skipped: {why}")
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text, newline="")
    flux = float(np.sum(m.value[..., 0] * m.solid_angle[:, None]))
    print(f"wrote {out} (cd, {m.theta.size}x{m.phi.size} gamma x C nodes, {nodes[2]}, flux {flux:.6g} lm, "
          f"r = {m.distance:g} m)" + (f" ({cut.note()})" if cut else ""))
    for n in notes:
        print(f"  {n}")


# --- the polar candela diagram ------------------------------------------------------------------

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
    from ...luminaires.charts import plane_profiles

    c360, t360 = (c, table) if c[-1] >= 360.0 else (np.append(c, 360.0), np.vstack([table, table[:1]]))
    profiles = plane_profiles(c360, gamma, t360)
    return profiles, [[f"{g:g}"] + [f"{profiles[n][k]:.6g}" for n in names] for k, g in enumerate(gamma)]


def diagram_page(m, grid: str, scene_name: str, source=None) -> tuple[bytes, str]:
    """(PNG, HTML) of the polar diagram and, on the C-gamma grid, the datasheet figures."""
    from ...compare.report import html_page
    from ...figures import figure_png
    from ...luminaires.charts import polar_intensity_figure
    from ...luminaires.datasheet import datasheet_figures, figure_rows, zonal_rows
    from ...luminaires.export import table_of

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
    if not m.nodes:  # an EXR map: the table rows at the poles and the half planes are not measured values
        h, w = m.value.shape[:2]
        rows[0][0], rows[-1][0] = "0 (mean of the first pixel row)", "180 (mean of the last pixel row)"
        axis = "gamma" if grid == "c-gamma" else "theta"
        where = (f"an EXR map at pixel centres ({axis} = (i + 1/2) x {180 / h:g}, C or phi = (j + 1/2) x {360 / w:g} "
                 f"degrees): the rows at 0 and 180 are the means of the first and last pixel rows and the half "
                 "planes are interpolated linearly between pixel centres, not measured there"
                 + ("; the figures are of that interpolated table (measure with -o L.ies, -o L.ldt or --json for "
                    "them at table nodes)" if grid == "c-gamma" else ""))
    else:
        where = "measured at the table nodes"
    page = html_page(f"Intensity diagram: {title}", [
        ("paragraph", f"{label} in {m.units}; {axes}; measured at r = {m.distance:g} m; {where}{klm}."),
        ("image", "polar", png, f"{names[0]}-{names[1]} solid, {names[2]}-{names[3]} dashed"),
        *blocks,
        ("table", head, rows),
        ("paragraph", "; ".join(m.notes)),
    ])
    return png, page
