"""``steradian measure irradiance|intensity|flux``: radiometric measurements.

The measurements are :mod:`steradian.probes` (irradiance at points),
:mod:`steradian.farfield` (intensity) and :mod:`steradian.flux`; the
point-CSV format is :mod:`steradian.pointcsv`; what the output channels mean
is :mod:`steradian.spectral`.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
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
from ..luminaires.export import export_nodes
from . import lighting
from .options import (EXIT_INTERRUPTED, EXIT_TARGET_MISSED, LoadedScene, add_model_args, add_sampling_args,
                      interrupted_note, model_target, setup_scene)

__all__ = ["register", "run_flux", "run_intensity", "run_irradiance"]


@dataclass
class _Model:
    """What one measure command resolved from its options and the plan (the parsed arguments stay
    as they were): the interreflections, the model choice for the header, whether a mono result
    is written as R, G, B, the final passes and the --target-error run."""

    interreflections: int
    choice: object
    mono_as_rgb: bool
    passes: int
    target: object = None


def register(sub) -> None:
    """``steradian measure irradiance|intensity|flux``."""
    p = sub.add_parser("measure", help="measure irradiance at points, intensity distributions, flux",
                       description="Radiometric measurements (W m^-2, W sr^-1, W; --photometric: lx, cd, lm).")
    msub = p.add_subparsers(dest="what", required=True, parser_class=type(p))

    def common(q, spp):
        q.add_argument("scene", type=Path, help="Mitsuba XML scene")
        add_sampling_args(q, spp=spp, passes=4, variant=False)  # a standard error needs >= 2 independent passes
        add_model_args(q, depth_default=None, depth_help="interreflections K, or auto: the plan's (the light "
                       "reflected more often <= --target-error of the once-reflected light); default: "
                       "--interreflections")
        q.add_argument("--photometric", action="store_true",
                       help="lux / candela / lumen instead of W m^-2 / W sr^-1 / W")
        q.add_argument("--interreflections", type=int, default=None,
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
    q.add_argument("--resolution", default=None,
                   help="THETAxPHI pixels (default 90x180); .ies/.ldt/--json: nodes every 180/THETA x 360/PHI "
                        "degrees (default: a photometric emitter's own equidistant angles, else 90x180)")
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
    q.add_argument("--json", action="store_true",
                   help="print the datasheet figures as JSON (maximum intensity and its direction, beam and field "
                        "angles, flux, downward/upward fractions, CIE flux code, zonal lumens; measured on C-gamma "
                        "table nodes); the files' messages go to standard error")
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


def _setup(args, exact=None, variant: str | None = None) -> tuple[LoadedScene, _Model]:
    """Load the scene for a ``measure`` command (``variant``: instead of --variant).

    ``exact(scene) -> bool`` (irradiance, intensity): whether the
    measurement is exact (delta lights, no interreflections), taking one
    sample per light whatever ``--spp``/``--passes`` say; then ``--passes``
    larger than ``--spp`` is no error. Otherwise the usual rule applies.
    """
    asked = _asked_depth(args)
    model_target(args)  # a bad --target-error fails before any work
    # Passes beyond spp are checked once the scene says whether passes matter.
    defer = exact is not None and args.spp is not None and args.passes > args.spp > 0
    variant = variant or args.variant
    loaded = setup_scene(args.scene, variant, args.defines, args.spp, None if defer else args.passes,
                         needs_sensor=False, choose_model=True)
    check_emitters(loaded.scene)
    model = _measure_model(args, loaded, asked, variant)
    loaded.interreflections = model.interreflections
    if defer and not exact(loaded.scene, model.interreflections):
        split_spp(args.spp, args.passes)  # the usual error: each pass needs a sample
    return loaded, model


# --- the model (--variant auto, --depth) and --target-error ---------------------------------------

def _asked_depth(args):
    """--depth or --interreflections (one of them), range-checked; None: neither (direct light only)."""
    if args.depth is not None and args.interreflections is not None:
        raise MeasureError(f"--depth {args.depth} and --interreflections {args.interreflections}: give one of them")
    name, asked = ("--depth", args.depth) if args.depth is not None else ("--interreflections", args.interreflections)
    if asked not in (None, "auto") and not 0 <= asked <= MAX_INTERREFLECTIONS:
        raise MeasureError(f"{name} {asked}: must be in [0, {MAX_INTERREFLECTIONS}] (the estimator's bounded path "
                           "depth)")
    return asked


def _measure_model(args, loaded, asked, variant: str) -> _Model:
    """The interreflections to measure with and the choice (for the header); its warnings go to the
    terminal, once."""
    from .. import model, planning

    choice = model.ModelChoice()
    source = "auto" if variant == model.AUTO else ("--variant" if variant == args.variant else "--grid's default")
    choice.add(loaded.variant, source)
    choice.warnings += loaded.warnings
    if asked is None:
        n = 0
        choice.add(planning.Decision("interreflections", "0", "direct light only (--depth auto: the plan's)"), "default")
    else:
        quantity = "flux" if args.func is run_flux else "irradiance"
        plan = planning.plan_scene(loaded.scene, quantity, model_target(args), variant=loaded.variant)
        n, decision, warns = model.measure_depth(plan, asked)
        choice.add(decision, "auto" if asked == model.AUTO else ("--depth" if args.depth is not None
                                                                 else "--interreflections"))
        choice.warnings += warns
    for w in choice.warnings:
        print(f"steradian: warning: {w}", file=sys.stderr)
    # The plan's mono for a grey scene: outputs keep the RGB model's layout (model.MONO_AS_RGB).
    mono_as_rgb = variant == model.AUTO and loaded.variant.choice == model.MONO and not args.photometric
    return _Model(n, choice, mono_as_rgb, args.passes)


def _measured(args, st: _Model, run, spp: int, exact: bool):
    """``run(spp, passes, seed) -> Measurement`` at --spp, or sized for --target-error (not for an exact
    measurement: its error is 0; ``st.target`` records the run, ``st.passes`` its final passes)."""
    from .. import targeting

    from ..model import expand_mono

    def once(n, passes, seed):
        m = run(n, passes, seed)
        if st.mono_as_rgb:
            expand_mono(m)
        return m, m.value, m.stderr, m.seconds, m.exact or m.passes >= passes

    if args.target_error is None or exact:
        return once(spp, args.passes, args.seed)[0]
    st.passes = max(args.passes, targeting.FINAL_PASSES)
    st.target = targeting.run_to_target(once, args.target_error, args.seed, max(targeting.PILOT_PASSES, spp // 4),
                                        st.passes, args.max_spp, args.max_seconds)
    print(f"steradian: {st.target.message()}", file=sys.stderr)
    return st.target.result


def _target_status(args, st: _Model) -> int:
    return EXIT_TARGET_MISSED if st.target is not None and not st.target.met and args.strict else 0

# --- end of the model -------------------------------------------------------------------------------


def _exact_note(spp: int, passes: int) -> str:
    """What an exact measurement says about the sampling options."""
    unused = "" if (spp, passes) == (1, 1) else f"; --spp {spp} --passes {passes} not needed"
    return "exact (delta lights, no interreflections): one sample per light, stderr 0" + unused


def _probes_exact(args):
    def exact(scene, interreflections: int):
        return all_delta(scene) and effective_interreflections(scene, interreflections) == 0
    return exact


def _intensity_exact(args):
    def exact(scene, interreflections: int):
        ems = select_emitters(scene, args.emitter)
        measured = scene if args.in_scene else isolated_scene(ems)
        return exact_for(measured, ems, effective_interreflections(measured, interreflections))
    return exact


def _say_notes(notes: list[str], scene) -> None:
    """Warnings and non-physical labels, once each on the terminal (standard error)."""
    for n in notes:
        if n.startswith("warning: "):
            print(f"steradian: {n}", file=sys.stderr)
    for n in nonphysical_notes(scene):
        print(f"steradian: non-physical: {n}", file=sys.stderr)


def _header(args, st: _Model, scene, extra: dict, notes: list[str]) -> dict:
    """The provenance every output of ``measure`` carries (EXR header, CSV comments, JSON fields)."""
    h = provenance(args.scene)
    h.update(extra)
    h["seed"] = args.seed
    h["interreflections"] = st.interreflections
    h["model"] = st.choice.header()
    if st.mono_as_rgb:
        from ..model import MONO_AS_RGB

        h["channels_meaning"] = f"{MONO_AS_RGB} ({h.get('channels_meaning') or channel_meaning('irradiance')})"
    if st.target is not None:
        h["target"] = st.target.header()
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

def _interrupted(st, m) -> bool:
    return not getattr(m, "exact", False) and m.passes < st.passes


def _interruption_fields(st, m) -> dict:
    """The header / JSON fields of an interrupted measurement (none otherwise: finished outputs stay as they were)."""
    return {"interrupted": True, "passes_planned": st.passes} if _interrupted(st, m) else {}


def _interruption_note(st, m) -> str:
    return interrupted_note(m.passes, st.passes) if _interrupted(st, m) else ""

# --- end of interruption --------------------------------------------------------------------------


def run_irradiance(args) -> int:
    if args.grid is not None:  # an illuminance grid: steradian.commands.lighting
        state = {}  # the variant as for points, flux and intensity (--variant auto: the plan's)

        def setup():
            loaded, state["model"] = _setup(args, _probes_exact(args))
            return loaded

        return lighting.run_grid(args, setup, lambda scene, extra, notes: _header(args, state["model"], scene, extra,
                                                                                 notes), _say_notes)
    columns, rows, P, N = read_points(args.points)  # validate before loading the scene
    if args.output is not None and args.output.suffix.lower() != ".csv":
        raise MeasureError(f"-o {args.output}: the output must be a .csv file")
    if args.output is not None:
        check_writable(args.output)  # before the measurement
    loaded, st = _setup(args, _probes_exact(args))
    r = _measured(args, st, lambda n, k, seed: irradiance_probes(
        loaded.scene, P, N, spp=n, passes=k, seed=seed, interreflections=st.interreflections,
        photometric=args.photometric, progress=not args.no_progress, source=args.points,
        light_sampling=args.light_sampling, sampler_type=args.sampler_type), loaded.spp,
        _probes_exact(args)(loaded.scene, st.interreflections))
    method = {"method": r.method} if r.method else {}  # which estimator and sampler the figures come from
    header = _header(args, st, loaded.scene, {"measured": "received: irradiance at the points, in the scene", **method,
                                          "quantity": r.quantity, "units": r.units, "channels": r.channels,
                                          "spp": r.spp, "passes": r.passes, "exact": r.exact,
                                          "channels_meaning": channel_meaning(r.quantity),
                                          **_interruption_fields(st, r)}, r.notes)  # interruption: the fields
    if _interrupted(st, r):  # interruption: an "interrupted" column (true) after the input columns
        columns, rows = list(columns) + ["interrupted"], [list(row) + ["true"] for row in rows]
    write_probe_csv(args.output, columns, rows, r, header)
    msg = f"{len(rows)} points, {r.units}" + (", " + _exact_note(loaded.spp, args.passes) if r.exact else
                                               f", {r.spp} spp in {r.passes} passes")
    if _interrupted(st, r):  # interruption
        msg += "; " + _interruption_note(st, r)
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
    return EXIT_INTERRUPTED if _interrupted(st, r) else _target_status(args, st)  # interruption


def run_intensity(args) -> int:
    if not args.json:
        return _run_intensity(args)[0]
    import contextlib

    from ..luminaires.export import figures_json

    with contextlib.redirect_stdout(sys.stderr):  # --json: stdout carries the figures only
        status, m, nodes = _run_intensity(args)
    print(json.dumps(figures_json(m, nodes[3], nodes[2]), allow_nan=False))
    return status


def _run_intensity(args):
    res = parse_resolution(args.resolution or "90x180")
    out = args.output or Path("out") / (args.scene.stem + "_intensity.exr")
    if out.suffix.lower() not in (".exr", ".ies", ".ldt"):
        raise MeasureError(f"-o {out}: the output must be an .exr, .ies or .ldt file")
    check_writable(out)  # before the measurement
    diagram = lighting.diagram_paths(out) if not args.no_diagram else ()  # polar diagram: commands.lighting
    for p in diagram:
        check_writable(p)
    # an LM-63 or EULUMDAT file, or --json: candela on C-gamma table nodes (steradian.luminaires.export)
    ies = out.suffix.lower() in (".ies", ".ldt") or args.json
    loaded, st = _setup(args, _intensity_exact(args))
    scene = loaded.scene
    nodes = export_nodes(scene, args.emitter, args.in_scene, res, args.resolution is None) if ies else None
    m = _measured(args, st, lambda n, k, seed: intensity_map(
        scene, args.emitter, res, n, k, seed, st.interreflections, args.photometric or ies, args.distance,
        progress=not args.no_progress, in_scene=args.in_scene, grid="c-gamma" if ies else args.grid,
        nodes=nodes[:2] if nodes else None), loaded.spp, _intensity_exact(args)(scene, st.interreflections))
    if out.suffix.lower() in (".ies", ".ldt"):
        status = _write_ies(out, m, loaded, nodes, args.emitter)
        if diagram:
            lighting.write_diagram(out, m, "c-gamma", args.scene.name, nodes[3])
        return status, m, nodes
    layers = {m.quantity: m.value, m.quantity + "_stderr": m.stderr}
    exr.write(out, layers, units={m.quantity: m.units, m.quantity + "_stderr": m.units},
              header={**_header(args, st, scene, m.header(), m.notes), **_interruption_fields(st, m)},  # interruption
              channels={m.quantity: m.channels, m.quantity + "_stderr": m.channels})
    axes = "gamma x C" if args.grid == "c-gamma" else "theta x phi"
    note = _interruption_note(st, m)  # interruption
    print(f"wrote {out} ({m.units}, {res[0]}x{res[1]} {axes}, r = {m.distance:g} m"
          + (", " + _exact_note(loaded.spp, args.passes) + ")" if m.exact else f", {m.spp} spp in {m.passes} passes)")
          + (f" ({note})" if note else ""))
    for n in m.notes:
        if not n.startswith("warning: "):
            print(f"  note: {n}")
    if diagram:
        lighting.write_diagram(out, m, "c-gamma" if ies else args.grid, args.scene.name, nodes[3] if nodes else None)
    _say_notes(m.notes, scene)
    return EXIT_INTERRUPTED if note else _target_status(args, st), m, nodes  # interruption


def _write_ies(out: Path, m, loaded, nodes, emitter) -> int:
    """``measure intensity -o L.ies``: the measured table as an IES LM-63 or EULUMDAT file
    (steradian.luminaires.export: the source's keywords kept, the coarse check)."""
    from ..luminaires.export import export_text
    from ..measurement import plugin_flux

    keywords = {"_STERADIAN": "measured by steradian measure intensity (c-gamma grid, table nodes)",
                "_ANGLES": nodes[2],
                "_UNITS": "; ".join(n for n in m.notes if n.startswith("photometric")), "_SAMPLING": f"{m.spp} spp in {m.passes} passes, exact={m.exact}"}
    emitted = plugin_flux(select_emitters(loaded.scene, emitter), True) if not m.in_scene else None
    try:
        text, notes = export_text(out.suffix, m, out.stem, keywords, nodes[3],
                                  float(emitted[0]) if emitted is not None else None)
    except ValueError as e:
        raise MeasureError(f"-o {out}: {e} (use .ies or .exr)") from None
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text, newline="")
    flux = float(np.sum(m.value[..., 0] * m.solid_angle[:, None]))
    print(f"wrote {out} (cd, {m.theta.size}x{m.phi.size} gamma x C nodes, {nodes[2]}, flux {flux:.6g} lm, "
          f"r = {m.distance:g} m)")
    for n in notes:
        print(f"  {n}")
    return 0


def run_flux(args) -> int:
    res = parse_resolution(args.resolution)
    loaded, st = _setup(args)
    scene = loaded.scene
    if args.receiver is not None:
        if args.in_scene:
            raise MeasureError("--in-scene is for emitted flux: a received flux is always measured in the scene")
        def run(n, k, seed):
            return received_flux(scene, args.receiver, n, k, seed, st.interreflections, args.photometric,
                                 args.sides, progress=not args.no_progress, resolution=res)
    else:
        def run(n, k, seed):
            return emitted_flux(scene, args.emitter, res, n, k, seed, st.interreflections, args.photometric,
                                args.distance, progress=not args.no_progress, in_scene=args.in_scene)
    f = _measured(args, st, run, loaded.spp, False)
    status = EXIT_INTERRUPTED if _interrupted(st, f) else _target_status(args, st)  # interruption
    if args.json:
        header = _header(args, st, scene, {"channels_meaning": channel_meaning(f.quantity)}, [])
        data = f.as_json(header)
        data["flux"]["channels_meaning"] = data.pop("channels_meaning")
        print(json.dumps({**data, **_interruption_fields(st, f)}, allow_nan=False))  # interruption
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
        print(f"  {_interruption_note(st, f)}")
    _say_notes(f.notes, scene)
    return status
