"""``steradian measure irradiance|intensity|flux``: radiometric measurements.

The measurements are :mod:`steradian.probes` (irradiance at points),
:mod:`steradian.farfield` (intensity) and :mod:`steradian.flux`; the
point-CSV format is :mod:`steradian.pointcsv`; what the output channels mean
is :mod:`steradian.spectral`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .. import exr
from ..farfield import GRIDS, intensity_map, isolated_scene, parse_resolution
from ..flux import emitted_flux, received_flux
from ..errors import MeasureError
from ..estimators import MAX_INTERREFLECTIONS
from ..outputs import atomic_path, check_writable
from ..probes import SAMPLERS, irradiance_probes
from ..area_sampling import LIGHT_SAMPLING
from ..pointcsv import read_points, write_probe_csv
from ..render import nonphysical_notes, provenance, split_spp
from ..selection import all_delta, check_emitters, effective_interreflections, exact_for, select_emitters
from ..spectral import channel_meaning
from . import lighting
from .options import EXIT_INTERRUPTED, LoadedScene, add_sampling_args, interrupted_note, setup_scene

__all__ = ["register", "run_flux", "run_intensity", "run_irradiance"]


def register(sub) -> None:
    """``steradian measure irradiance|intensity|flux``."""
    p = sub.add_parser("measure", help="measure irradiance at points, intensity distributions, flux",
                       description="Radiometric measurements (W m^-2, W sr^-1, W; --photometric: lx, cd, lm).")
    msub = p.add_subparsers(dest="what", required=True, parser_class=type(p))

    def common(q, spp):
        q.add_argument("scene", type=Path, help="Mitsuba XML scene")
        add_sampling_args(q, spp=spp, passes=4)  # a standard error needs >= 2 independent passes
        q.add_argument("--photometric", action="store_true",
                       help="lux / candela / lumen instead of W m^-2 / W sr^-1 / W")
        q.add_argument("--interreflections", type=int, default=0,
                       help="count light reflected up to K times (default 0: direct light only)")
        q.add_argument("--no-progress", action="store_true", help="no progress bar")

    q = msub.add_parser("irradiance", help="irradiance at points from a CSV (x,y,z,nx,ny,nz)")
    common(q, 256)
    where = q.add_mutually_exclusive_group(required=True)  # --grid: steradian.commands.lighting
    where.add_argument("--points", type=Path, help="CSV with columns x,y,z,nx,ny,nz (world space)")
    lighting.add_grid_option(where)
    q.add_argument("-o", "--output", type=Path, default=None, help="output CSV (default: standard output)")
    _estimator_args(q)
    q.set_defaults(func=run_irradiance)

    q = msub.add_parser("intensity", help="far-field intensity distribution I(theta, phi) to an EXR")
    common(q, 16)
    q.add_argument("--emitter", default=None, metavar="ID", help="one emitter (its id or its shape's id)")
    q.add_argument("--resolution", default="90x180", help="THETAxPHI pixels (default 90x180)")
    q.add_argument("--distance", type=float, default=None,
                   help="measuring distance in m (default and minimum: 5 x luminaire size, at least 1 m; at most "
                        "1000 x that, float32)")
    q.add_argument("--grid", choices=GRIDS, default="theta-phi",
                   help="theta-phi: theta from world +z, phi from +x (default); c-gamma: gamma from the "
                        "luminaire's axis, C planes about it (IES type C; the header states the axes)")
    _in_scene_arg(q)
    q.add_argument("-o", "--output", type=Path, default=None, help="output EXR (default out/<scene>_intensity.exr), or .ies: an IES LM-63 file in cd on the "
                        "C-gamma grid with the measured flux, or .ldt: the same as EULUMDAT")
    lighting.add_diagram_option(q)
    q.set_defaults(func=run_intensity)

    q = msub.add_parser("flux", help="emitted flux of the emitters, or flux received by a shape")
    common(q, 16)
    g = q.add_mutually_exclusive_group()
    g.add_argument("--emitter", default=None, metavar="ID", help="one emitter (its id or its shape's id)")
    g.add_argument("--receiver", default=None, metavar="SHAPE_ID", help="flux received by this shape")
    q.add_argument("--sides", choices=("front", "back", "both"), default="both",
                   help="receiver faces counted (default both)")
    q.add_argument("--resolution", default="90x180",
                   help="THETAxPHI strata of the integral over directions (emitted flux; received flux of delta "
                        "lights)")
    q.add_argument("--distance", type=float, default=None, help="measuring distance in m for emitted flux")
    _in_scene_arg(q)
    q.add_argument("--json", action="store_true", help="print JSON")
    q.set_defaults(func=run_flux)


# --- the irradiance estimator's options (steradian.probes.irradiance_probes) ----------------------

def _estimator_args(q) -> None:
    """``--light-sampling`` and ``--sampler-type``; argparse refuses other values in one line (exit 2)."""
    q.add_argument("--light-sampling", choices=LIGHT_SAMPLING, default=LIGHT_SAMPLING[0],
                   help="estimator for uniform area lights (rectangle, triangle mesh, sphere, disk): "
                        "control_variate (default: the closed-form unoccluded irradiance, exact where nothing "
                        "blocks the light), solid_angle (sampling the light's solid angle) or area (Mitsuba's "
                        "emitter sampling with cosine MIS, what every other light gets); see "
                        "steradian/area_sampling.py")
    q.add_argument("--sampler-type", choices=SAMPLERS, default=SAMPLERS[0],
                   help="Mitsuba sampler of each pass's samples per point (not the scene's <sampler>): "
                        "auto (default: multijitter where the samples per pass fill its grid, else "
                        "independent), independent, stratified (squares), multijitter or ldsampler (powers "
                        "of four); passes stay independent")

# --- end of the irradiance estimator's options ---------------------------------------------------


def _in_scene_arg(q) -> None:
    q.add_argument("--in-scene", action="store_true",
                   help="keep the scene's geometry (and medium): measure the light that escapes the scene; "
                        "default: the chosen emitters by themselves, as on a goniophotometer")


def _setup(args, exact=None) -> LoadedScene:
    """Load the scene for a ``measure`` command.

    ``exact(scene) -> bool`` (irradiance, intensity): whether the
    measurement is exact (delta lights, no interreflections), taking one
    sample per light whatever ``--spp``/``--passes`` say; then ``--passes``
    larger than ``--spp`` is no error. Otherwise the usual rule applies.
    """
    if not 0 <= args.interreflections <= MAX_INTERREFLECTIONS:
        raise MeasureError(f"--interreflections {args.interreflections}: must be in [0, {MAX_INTERREFLECTIONS}] "
                           "(the estimator's bounded path depth)")
    # Passes beyond spp are checked once the scene says whether passes matter.
    defer = exact is not None and args.spp is not None and args.passes > args.spp > 0
    loaded = setup_scene(args.scene, args.variant, args.defines, args.spp, None if defer else args.passes,
                         needs_sensor=False)
    check_emitters(loaded.scene)
    if defer and not exact(loaded.scene):
        split_spp(args.spp, args.passes)  # the usual error: each pass needs a sample
    return loaded


def _exact_note(spp: int, passes: int) -> str:
    """What an exact measurement says about the sampling options."""
    unused = "" if (spp, passes) == (1, 1) else f"; --spp {spp} --passes {passes} not needed"
    return "exact (delta lights, no interreflections): one sample per light, stderr 0" + unused


def _probes_exact(args):
    def exact(scene):
        return all_delta(scene) and effective_interreflections(scene, args.interreflections) == 0
    return exact


def _intensity_exact(args):
    def exact(scene):
        ems = select_emitters(scene, args.emitter)
        measured = scene if args.in_scene else isolated_scene(ems)
        return exact_for(measured, ems, effective_interreflections(measured, args.interreflections))
    return exact


def _say_notes(notes: list[str], scene) -> None:
    """Warnings and non-physical labels, once each on the terminal (standard error)."""
    for n in notes:
        if n.startswith("warning: "):
            print(f"steradian: {n}", file=sys.stderr)
    for n in nonphysical_notes(scene):
        print(f"steradian: non-physical: {n}", file=sys.stderr)


def _header(args, scene, extra: dict, notes: list[str]) -> dict:
    """The provenance every output of ``measure`` carries (EXR header, CSV comments, JSON fields)."""
    h = provenance(args.scene)
    h.update(extra)
    h["seed"] = args.seed
    h["interreflections"] = args.interreflections
    nonphys = nonphysical_notes(scene)
    if nonphys:
        h["nonphysical"] = nonphys
    h.update(lighting.luminaire_header(scene))  # luminaires: the 683 lm/W conversion of their files
    if notes:
        h["notes"] = notes
    return h


# --- interruption (Ctrl-C / SIGTERM): mark what was written, exit 130 ----------------------------
# The pass loop (steradian.render.render_passes) returns the whole passes finished before Ctrl-C and
# nothing else; a Monte Carlo measurement with fewer passes than asked for was therefore interrupted.
# An exact measurement is one call, which Ctrl-C ends with nothing written.

def _interrupted(args, m) -> bool:
    return not getattr(m, "exact", False) and m.passes < args.passes


def _interruption_fields(args, m) -> dict:
    """The header / JSON fields of an interrupted measurement (none otherwise: finished outputs stay as they were)."""
    return {"interrupted": True, "passes_planned": args.passes} if _interrupted(args, m) else {}


def _interruption_note(args, m) -> str:
    return interrupted_note(m.passes, args.passes) if _interrupted(args, m) else ""

# --- end of interruption --------------------------------------------------------------------------


def run_irradiance(args) -> int:
    if args.grid is not None:  # an illuminance grid: steradian.commands.lighting
        return lighting.run_grid(args, lambda: _setup(args, _probes_exact(args)),
                                 lambda scene, extra, notes: _header(args, scene, extra, notes), _say_notes)
    columns, rows, P, N = read_points(args.points)  # validate before loading the scene
    if args.output is not None and args.output.suffix.lower() != ".csv":
        raise MeasureError(f"-o {args.output}: the output must be a .csv file")
    if args.output is not None:
        check_writable(args.output)  # before the measurement
    loaded = _setup(args, _probes_exact(args))
    r = irradiance_probes(loaded.scene, P, N, spp=loaded.spp, passes=args.passes, seed=args.seed,
                          interreflections=args.interreflections, photometric=args.photometric,
                          progress=not args.no_progress, source=args.points, light_sampling=args.light_sampling,
                          sampler_type=args.sampler_type)
    method = {"method": r.method} if r.method else {}  # which estimator and sampler the figures come from
    header = _header(args, loaded.scene, {"measured": "received: irradiance at the points, in the scene", **method,
                                          "quantity": r.quantity, "units": r.units, "channels": r.channels,
                                          "spp": r.spp, "passes": r.passes, "exact": r.exact,
                                          "channels_meaning": channel_meaning(r.quantity),
                                          **_interruption_fields(args, r)}, r.notes)  # interruption: the fields
    if _interrupted(args, r):  # interruption: an "interrupted" column (true) after the input columns
        columns, rows = list(columns) + ["interrupted"], [list(row) + ["true"] for row in rows]
    write_probe_csv(args.output, columns, rows, r, header)
    msg = f"{len(rows)} points, {r.units}" + (", " + _exact_note(loaded.spp, args.passes) if r.exact else
                                               f", {r.spp} spp in {r.passes} passes")
    if _interrupted(args, r):  # interruption
        msg += "; " + _interruption_note(args, r)
    if r.notes:
        msg += "; " + "; ".join(r.notes)
    import mitsuba as mi  # after set_variant: Dr.Jit picks its libLLVM at import

    if mi.is_spectral and not args.photometric:
        msg += "; " + channel_meaning(r.quantity)
    if args.output is not None:
        print(f"wrote {args.output} ({msg})")
    else:
        print(f"steradian: {msg}", file=sys.stderr)
    _say_notes(r.notes, loaded.scene)
    return EXIT_INTERRUPTED if _interrupted(args, r) else 0  # interruption


def run_intensity(args) -> int:
    res = parse_resolution(args.resolution)
    out = args.output or Path("out") / (args.scene.stem + "_intensity.exr")
    if out.suffix.lower() not in (".exr", ".ies", ".ldt"):
        raise MeasureError(f"-o {out}: the output must be an .exr, .ies or .ldt file")
    check_writable(out)  # before the measurement
    diagram = lighting.diagram_paths(out) if not args.no_diagram else ()  # polar diagram: commands.lighting
    for p in diagram:
        check_writable(p)
    ies = out.suffix.lower() in (".ies", ".ldt")  # an LM-63 or EULUMDAT file: candela on the C-gamma grid
    loaded = _setup(args, _intensity_exact(args))
    scene = loaded.scene
    m = intensity_map(scene, args.emitter, res, loaded.spp, args.passes, args.seed, args.interreflections,
                      args.photometric or ies, args.distance, progress=not args.no_progress,
                      in_scene=args.in_scene, grid="c-gamma" if ies else args.grid)
    if ies:
        status = _write_ies(out, m, loaded)
        if diagram:
            lighting.write_diagram(out, m, "c-gamma", args.scene.name)
        return status
    layers = {m.quantity: m.value, m.quantity + "_stderr": m.stderr}
    exr.write(out, layers, units={m.quantity: m.units, m.quantity + "_stderr": m.units},
              header={**_header(args, scene, m.header(), m.notes), **_interruption_fields(args, m)},  # interruption
              channels={m.quantity: m.channels, m.quantity + "_stderr": m.channels})
    axes = "gamma x C" if args.grid == "c-gamma" else "theta x phi"
    note = _interruption_note(args, m)  # interruption
    print(f"wrote {out} ({m.units}, {res[0]}x{res[1]} {axes}, r = {m.distance:g} m"
          + (", " + _exact_note(loaded.spp, args.passes) + ")" if m.exact else f", {m.spp} spp in {m.passes} passes)")
          + (f" ({note})" if note else ""))
    for n in m.notes:
        if not n.startswith("warning: "):
            print(f"  note: {n}")
    if diagram:
        lighting.write_diagram(out, m, args.grid, args.scene.name)
    _say_notes(m.notes, scene)
    return EXIT_INTERRUPTED if note else 0  # interruption


def _write_ies(out: Path, m, loaded) -> int:
    """``measure intensity -o L.ies``: the measured map as an IES LM-63 file, with its flux."""
    from ..luminaire_files import ies_from_c_gamma

    flux = float(np.sum(m.value[..., 0] * m.solid_angle[:, None]))
    keywords = {"_STERADIAN": "measured by steradian measure intensity (c-gamma grid, pixel centres)",
                "_FLUX": f"{flux:.9g} lm (sum of I dOmega over the measured grid)",
                "_UNITS": "; ".join(n for n in m.notes if n.startswith("photometric")), "_SAMPLING": f"{m.spp} spp in {m.passes} passes, exact={m.exact}"}
    if out.suffix.lower() == ".ldt":  # EULUMDAT: steradian.commands.lighting
        text = lighting.ldt_text(out, m, flux, keywords)
    else:
        text = ies_from_c_gamma(m.value[..., 0], keywords)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text, newline="")
    print(f"wrote {out} (cd, {m.theta.size}x{m.phi.size} gamma x C, flux {flux:.6g} lm, r = {m.distance:g} m)")
    return 0


def run_flux(args) -> int:
    res = parse_resolution(args.resolution)
    loaded = _setup(args)
    scene = loaded.scene
    if args.receiver is not None:
        if args.in_scene:
            raise MeasureError("--in-scene is for emitted flux: a received flux is always measured in the scene")
        f = received_flux(scene, args.receiver, loaded.spp, args.passes, args.seed, args.interreflections,
                          args.photometric, args.sides, progress=not args.no_progress, resolution=res)
    else:
        f = emitted_flux(scene, args.emitter, res, loaded.spp, args.passes, args.seed, args.interreflections,
                         args.photometric, args.distance, progress=not args.no_progress, in_scene=args.in_scene)
    status = EXIT_INTERRUPTED if _interrupted(args, f) else 0  # interruption
    if args.json:
        header = _header(args, scene, {}, [])
        print(json.dumps({**f.as_json(header), **_interruption_fields(args, f)}, allow_nan=False))  # interruption
        _say_notes(f.notes, scene)
        return status
    print(f"{f.label()}:")
    for i, c in enumerate(f.channels):
        line = f"{f.quantity}.{c} = {f.value[i]:.6g} +- {f.stderr[i]:.2g} {f.units}"
        if f.plugin_flux is not None:
            line += f"   (emitted, plugin flux(): {f.plugin_flux[i]:.6g} {f.units})"
        print(line)
    print(f"  {f.method}; {f.spp} spp in {f.passes} passes")
    print(f"  channels: {channel_meaning(f.quantity)}")
    for n in f.notes:
        if not n.startswith("warning: "):
            print(f"  note: {n}")
    if status:  # interruption
        print(f"  {_interruption_note(args, f)}")
    _say_notes(f.notes, scene)
    return status
