"""``steradian measure intensity SCENE``: the far-field intensity distribution I(theta, phi) of the
emitters (:mod:`steradian.farfield`), to an EXR, an IES LM-63 file or a EULUMDAT file, with a polar
candela diagram (PNG and HTML) beside it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ... import exr
from ...errors import MeasureError
from ...farfield import GRIDS, intensity_map, isolated_scene, parse_resolution
from ...outputs import atomic_path, check_writable, output_set
from ...spectral import colour_rendering_notes
from .common import (add_common_args, add_in_scene_arg, exact_note, header, measured, say_notes, setup,
                     target_status)

__all__ = ["diagram_paths", "ldt_text", "register", "run_intensity", "write_diagram"]


def register(msub) -> None:
    q = msub.add_parser("intensity", help="far-field intensity distribution I(theta, phi) to an EXR")
    add_common_args(q, 16)
    q.add_argument("--emitter", default=None, metavar="ID", help="one emitter (its id or its shape's id)")
    q.add_argument("--resolution", default="90x180", help="THETAxPHI pixels (default 90x180)")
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
    res = parse_resolution(args.resolution)
    out = args.output or Path("out") / (args.scene.stem + "_intensity.exr")
    if out.suffix.lower() not in (".exr", ".ies", ".ldt"):
        raise MeasureError(f"-o {out}: the output must be an .exr, .ies or .ldt file")
    check_writable(out)  # before the measurement
    diagram = diagram_paths(out) if not args.no_diagram else ()  # the polar diagram (below)
    for p in diagram:
        check_writable(p)
    ies = out.suffix.lower() in (".ies", ".ldt")  # an LM-63 or EULUMDAT file: candela on the C-gamma grid
    exact = _exact(args)
    loaded, st = setup(args, "irradiance", exact)
    scene = loaded.scene
    m, cut = measured(args, st, lambda n, k, seed: intensity_map(
        scene, args.emitter, res, n, k, seed, st.interreflections, args.photometric or ies, args.distance,
        progress=not args.no_progress, in_scene=args.in_scene, grid="c-gamma" if ies else args.grid),
        loaded.spp, exact(scene, st.interreflections))
    if ies:
        status = _write_ies(out, m, loaded)
        if diagram:
            write_diagram(out, m, "c-gamma", args.scene.name)
        return status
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
        write_diagram(out, m, args.grid, args.scene.name)
    say_notes(m.notes, scene)
    return cut.exit_code(target_status(args, st))


def _write_ies(out: Path, m, loaded) -> int:
    """``measure intensity -o L.ies``: the measured map as an IES LM-63 file, with its flux."""
    from ...luminaires.files import ies_from_c_gamma

    flux = float(np.sum(m.value[..., 0] * m.solid_angle[:, None]))
    keywords = {"_STERADIAN": "measured by steradian measure intensity (c-gamma grid, pixel centres)",
                "_FLUX": f"{flux:.9g} lm (sum of I dOmega over the measured grid)",
                "_UNITS": "; ".join(n for n in m.notes if n.startswith("photometric")), "_SAMPLING": f"{m.spp} spp in {m.passes} passes, exact={m.exact}"}
    if out.suffix.lower() == ".ldt":  # EULUMDAT
        text = ldt_text(out, m, flux, keywords)
    else:
        text = ies_from_c_gamma(m.value[..., 0], keywords)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text, newline="")
    print(f"wrote {out} (cd, {m.theta.size}x{m.phi.size} gamma x C, flux {flux:.6g} lm, r = {m.distance:g} m)")
    return 0


# --- the polar candela diagram ------------------------------------------------------------------

def diagram_paths(out: Path) -> tuple[Path, Path]:
    stem = out.with_suffix("")
    return stem.with_name(stem.name + "_polar.png"), stem.with_name(stem.name + "_polar.html")


def write_diagram(out: Path, m, grid: str, scene_name: str) -> tuple[Path, Path]:
    """The C0-C180 / C90-C270 polar diagram of the map ``m`` (an IntensityMap) beside ``out``."""
    from ...compare.report import html_page
    from ...figures import figure_png
    from ...luminaires.charts import plane_profiles, polar_intensity_figure
    from ...luminaires.files import c_gamma_nodes

    c, gamma, table = c_gamma_nodes(m.value.mean(axis=-1))
    profiles = plane_profiles(c, gamma, table)
    if grid == "c-gamma":
        names, axes = ("C0", "C180", "C90", "C270"), "gamma from the luminaire's axis, C planes about it"
    else:
        profiles = {k.replace("C", "phi"): v for k, v in profiles.items()}
        names, axes = ("phi0", "phi180", "phi90", "phi270"), "theta from world +z, phi planes from +x"
    label = m.quantity if m.value.shape[-1] == 1 else f"{m.quantity}, mean of the channels"
    zero = "nadir (the luminaire's axis)" if grid == "c-gamma" else "world +z"
    fig = polar_intensity_figure(gamma, profiles, m.units, f"{scene_name}: {label}", names, zero)
    png = figure_png(fig)
    rows = [[f"{g:g}"] + [f"{profiles[n][k]:.6g}" for n in names] for k, g in enumerate(gamma)]
    page = html_page(f"Intensity diagram: {scene_name}", [
        ("paragraph", f"{label} in {m.units}; {axes}; measured at r = {m.distance:g} m; nodes at gamma = 0 and "
                      "180 and at the half planes from the pixel centres by linear interpolation."),
        ("image", "polar", png, f"{names[0]}-{names[1]} solid, {names[2]}-{names[3]} dashed"),
        ("table", ["angle (deg)", *names], rows),
        ("paragraph", "; ".join(m.notes)),
    ])
    png_path, html_path = diagram_paths(out)
    with output_set():
        with atomic_path(png_path) as tmp:
            Path(tmp).write_bytes(png)
        with atomic_path(html_path) as tmp:
            Path(tmp).write_text(page, encoding="utf-8")
    print(f"wrote {png_path}, {html_path} (polar intensity diagram)", file=sys.stdout)
    return png_path, html_path


# --- measure intensity -o L.ldt --------------------------------------------------------------------

def ldt_text(out: Path, m, flux: float, keywords: dict) -> str:
    """The EULUMDAT text of a measured C-gamma map in cd (``flux``: the sum of I dOmega over the grid, lm)."""
    from ...luminaires.files import ldt_from_c_gamma

    if not flux > 0:
        raise MeasureError(f"-o {out}: the measured flux is {flux:g} lm; EULUMDAT stores cd per 1000 lm and "
                           "needs a positive flux (use .ies or .exr)")
    down = float(np.sum((m.value[..., 0] * m.solid_angle[:, None])[m.theta < np.pi / 2]))  # gamma < 90 deg
    texts = {"report": "steradian measure intensity; cd at K_m = 683 lm/W (photometric conversion)",
             "name": out.stem, "number": "", "file": out.name, "date": keywords.get("_SAMPLING", "")}
    return ldt_from_c_gamma(m.value[..., 0], flux, 100.0 * down / flux, texts)
