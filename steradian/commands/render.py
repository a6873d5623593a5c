"""``steradian render SCENE.xml``: a radiometric EXR (and a PNG preview)."""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import warnings
from pathlib import Path

from ..errors import SteradianError
from . import falsecolor
from .cluster import add_scheduler_arg, cluster_line, open_cluster
from .options import (EXIT_INTERRUPTED, EXIT_TARGET_MISSED, add_model_args, add_sampler_option, add_sampling_args,
                      auto_or, colour_tolerance, interrupted_note, model_target, planned_run, setup_scene,
                      target_seconds)

__all__ = ["MAX_EXPOSURE", "register", "run_render"]

#: Preview exposure bound in stops: 2^1024 overflows a float64.
MAX_EXPOSURE = 1000.0


#: argparse type of ``--exposure``: a number of stops or "auto".
_exposure_arg = auto_or(float, "a number of stops")


def register(sub) -> None:
    p = sub.add_parser("render", help="render an XML scene to a radiometric EXR (and a PNG preview)",
                       description="Render SCENE.xml to a radiometric EXR with units in its header.")
    p.add_argument("scene", type=Path, help="Mitsuba XML scene")
    p.add_argument("-o", "--output", type=Path, default=None, help="output EXR (default out/<scene>.exr)")
    add_sampling_args(p, variant=False)
    add_model_args(p, depth_help="the path integrator's max_depth (-1: unbounded), or auto (default): the plan's "
                                 "depth where the scene's path integrator has none (a max_depth in the scene is "
                                 "kept); a depth below the plan's gets a warning with the light it leaves out")
    p.add_argument("--preview", action=argparse.BooleanOptionalAction, default=True,
                   help="also write a PNG preview beside the EXR (default on)")
    p.add_argument("--exposure", type=_exposure_arg, default=None,
                   help="preview exposure in stops, or 'auto': the log-average luminance of the lit pixels at "
                        "0.18 (display only; default 0, and auto with --photometric, whose luminous values would "
                        "otherwise show near black)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--force", action="store_true",
                   help="replace a PNG at the preview's path that steradian did not write (default: refuse)")
    p.add_argument("--quantity", default=None,
                   help="comma-separated layers from the same camera: radiance (W m^-2 sr^-1), irradiance "
                        "(W m^-2), flux (W per pixel, orthographic camera); default radiance, or what the scene's "
                        "integrator measures (steradian's irradiance: irradiance, and flux with an orthographic "
                        "camera)")
    p.add_argument("--photometric", action="store_true",
                   help="write the photometric layers instead: luminance (cd m^-2), illuminance (lx), "
                        "luminous_flux (lm per pixel); 683 lm/W x V(lambda) in spectral variants, x Rec.709 "
                        "luminance in RGB (an assumption, stated in the header), x the channel in mono")
    add_sampler_option(p, "render")
    falsecolor.add_render_option(p)
    add_scheduler_arg(p)  # --scheduler: the passes as Dask tasks (docs/distributed.md)
    p.set_defaults(func=run_render)


def run_render(args) -> int:
    from .. import outputs
    from ..distributed import scheduler_spec

    out = args.output or Path("out") / (args.scene.stem + ".exr")
    if out.suffix.lower() != ".exr":
        raise SteradianError(f"-o {out}: the output must be an .exr file")
    exposure = _exposure(args)
    if exposure != "auto" and (not math.isfinite(exposure) or abs(exposure) > MAX_EXPOSURE):
        raise SteradianError(f"--exposure {exposure}: must be within +-{MAX_EXPOSURE:g} stops")
    for path in [out] + ([out.with_suffix(".png")] if args.preview else []) + falsecolor.render_falsecolor_path(args, out):
        outputs.check_writable(path)  # before the render: a bad -o fails in a second, not after an hour
    _keep_foreign_preview(args, out)
    model_target(args)  # a bad --target-error fails before any work
    scheduler_spec(getattr(args, "scheduler", None))  # a bad --scheduler (or DASK_SCHEDULER_ADDRESS) too
    with outputs.output_set():  # the EXR and its PNG are renamed into place together, or neither is
        result, messages, target, plan = _render_outputs(args, out)
    if result.extra.get("cluster_lost"):  # the finished passes are written, marked: one line, exit 2
        lost = result.extra["cluster_lost"]
        raise type(lost)(f"{lost}; wrote {out} with the {result.passes_done} of {result.passes_planned} passes "
                         "that finished, marked interrupted")
    for line in messages:
        print(line)
    if result.interrupted:
        return EXIT_INTERRUPTED
    missed = (target is not None and not target.met) or (plan is not None and plan.capped)
    return EXIT_TARGET_MISSED if missed and args.strict else 0


def _exposure(args):
    """--exposure as given, else 0 stops, or auto with --photometric (luminous values / 683 near black)."""
    if args.exposure is not None:
        return args.exposure
    return "auto" if getattr(args, "photometric", False) else 0.0


def _keep_foreign_preview(args, out: Path) -> None:
    """A PNG beside ``-o holiday.exr`` that steradian did not write (holiday.png, the user's photo) is
    not replaced without --force; steradian's previews carry a mark (preview.written_by_steradian)."""
    from .. import preview

    png = out.with_suffix(".png")
    if args.preview and not args.force and png.is_file() and not preview.written_by_steradian(png):
        raise SteradianError(f"-o {out}: {png} exists and was not written by steradian; allowed: --no-preview, "
                             "another -o, or --force to replace it")


def _model(args, loaded, quantities):
    """The planned model (:mod:`steradian.model`): the integrator to render radiance with (None: the
    scene's own), its path depth (None: the scene's own) and the choice to record; each warning is
    given once."""
    from .. import model, planning

    choice = model.ModelChoice()
    choice.add(loaded.variant, "auto" if args.variant == model.AUTO else "--variant")
    choice.warnings += loaded.warnings
    integrator = depth = None
    if not loaded.scene.emitters():  # emitting shapes are emitters too: nothing at all lights this scene
        choice.warnings.append("the scene has no emitter (no <emitter>, no emitting shape): the render is black")
    if "radiance" in quantities:
        plan = planning.plan_scene(loaded.scene, "radiance", model_target(args), variant=loaded.variant)
        depth, decision, warns = model.render_depth(plan, loaded.scene.integrator(), args.depth)
        choice.add(decision, "auto" if args.depth == model.AUTO else "--depth")
        choice.warnings += warns
        if depth is not None:
            integrator = model.path_integrator(loaded.scene.integrator(), depth)
    for w in choice.warnings:
        warnings.warn(w, stacklevel=2)
    return integrator, depth, choice


def _sampled_scene(args, loaded, choice):
    """The scene with the per-pass sampler (:func:`steradian.samplers.choose_sampler`), that sampler's
    name and the sampler swapped in (None: the scene's own); the decision goes into ``choice``."""
    import mitsuba as mi

    from .. import model, samplers

    asked = getattr(args, "sampler_type", samplers.AUTO)
    passes = args.passes if args.target_error is None else 2  # a target error needs error bars (>= 2 passes)
    picked = samplers.choose_sampler(loaded.scene, asked, scalar=mi.variant().startswith("scalar"), passes=passes,
                                     spp=loaded.spp if args.target_error is None else None)
    choice.add(picked.decision(), "auto" if asked == samplers.AUTO else "--sampler-type")
    scene = loaded.scene
    if picked.replace:
        scene = model.quiet_load(lambda: samplers.load_with_sampler(args.scene, loaded.params, picked.name))
    return scene, picked.name, picked.name if picked.replace else None


def _tails_factory(quantities, photometric):
    """A fresh :class:`steradian.reliability.TailStatistics` per run, over the first layer's channels."""
    from .. import reliability, spectral

    width = 1 if photometric else len(spectral.color_channels())
    return lambda: reliability.TailStatistics(width)


def _reliability(result, layers, names, header) -> None:
    """The ``<layer>_stderr_reliable`` layer of the first layer, its share in the header and on stderr."""
    import sys

    from .. import reliability

    tails = result.extra.pop("tails", None)
    flag = tails.reliable() if tails is not None else None
    if flag is None or names[0] + "_stderr" not in layers:
        return
    name = names[0] + "_stderr_reliable"
    layers[name] = flag
    share = float(1.0 - flag.mean())
    header["stderr_reliable"] = {
        "layer": name, "unreliable_share": share, "test": "Grubbs' one-sided outlier test on the largest pass "
        f"(level {reliability.ALPHA:g}); a pixel is also flagged where the mean spike of the outliers in its "
        f"{2 * reliability.RADIUS + 1} x {2 * reliability.RADIUS + 1} neighbourhood exceeds "
        f"{reliability.SPIKE_SHARE:g} of its own standard error (steradian.reliability)",
        "meaning": "1: the error bar passed the heavy-tail check; 0: rare "
        "paths dominate near this pixel, its stderr may be too small"}
    print(f"steradian: {100 * share:.1f} % of the pixels failed the heavy-tail check of their error bars "
          f"({name} = 0)", file=sys.stderr)


@contextlib.contextmanager
def _quiet_sampler_rounding(probe: bool):
    """A timing probe runs its small spp on the even split, which an orthogonal or stratified sampler
    rounds up (Mitsuba warns on the terminal each time); the probe's rate then counts fewer samples
    than ran, so the estimate errs long, never short. Its warnings are not the user's run: Error level
    while it runs."""
    if not probe:
        yield
        return
    import mitsuba as mi

    level = mi.logger().log_level()
    mi.logger().set_log_level(mi.LogLevel.Error)
    try:
        yield
    finally:
        mi.logger().set_log_level(level)


def _render_targeted(args, scene, quantities, spp, photometric, integrator, chunk=None, tails=None, on=None,
                     keep=None):
    """``render_layers`` at the given spp (sized by :func:`~.options.planned_run`: its planned work said
    first when long, cut to --max-seconds), or sized for --target-error (:mod:`steradian.targeting`):
    the pilot and the final run on the same sampler (``chunk``). ``on(n, passes, seed, tracker)``: the
    passes rendered elsewhere instead (``--scheduler``: :func:`_cluster_renderer`). ``keep(n)``: the
    largest count <= n the pass sampler runs as asked, for a run cut to --max-seconds. Returns the
    result, its layers, the target's record and the run's plan (one of the two is None)."""
    from .. import render, targeting

    def run(n, passes, seed, probe=False):
        tracker = tails() if tails and not probe else None
        if on is not None:
            res, layers = on(n, passes, seed, tracker)
        else:
            with _quiet_sampler_rounding(probe):
                res, layers = render.render_layers(scene, quantities, n, passes, seed,
                                                   progress=not (args.no_progress or probe), desc=args.scene.name,
                                                   photometric=photometric, integrator=integrator,
                                                   chunk=None if probe else chunk, tails=tracker)
        res.extra["layers"] = layers
        if tracker is not None:
            res.extra["tails"] = tracker
        return res, res.mean, res.stderr, res.seconds, not res.interrupted

    w, h = render.film_pixels(scene.sensors()[0])
    if args.target_error is None:
        # The probes time the scene on the even launch split (a sampler's count rules only round them);
        # a run cut to --max-seconds keeps counts the pass sampler runs as asked (keep).
        plan = planned_run(args, functools.partial(run, probe=True), spp, args.passes, w * h, keep)
        res = run(plan.spp, plan.passes, args.seed)[0]
        return res, res.extra.pop("layers"), None, plan
    cap = min(args.max_spp, render.MAX_RENDER_SAMPLES // (w * h))
    target = targeting.run_to_target(run, args.target_error, args.seed, max(targeting.PILOT_PASSES, spp // 4),
                                     max(args.passes, targeting.FINAL_PASSES), cap, target_seconds(args))
    return target.result, target.result.extra.pop("layers"), target, None


def _cluster_renderer(args, cluster, shipped, loaded, scene, quantities, photometric, depth, chunk, sampler):
    """``on`` of :func:`_render_targeted` for ``--scheduler``: the passes as tasks of ``cluster``, each
    from the seeds, sampler and launches of the local run (:func:`steradian.distributed.passes.render_layers_on`),
    the scene and its files shipped (``shipped``: :func:`steradian.distributed.shipping.bundle_scene`'s
    bundle and bytes). A lost cluster with passes finished returns them marked interrupted
    (``extra["cluster_lost"]``: the error to raise once they are written)."""
    import mitsuba as mi

    from .. import render
    from ..distributed.passes import ClusterLost, render_layers_on

    bundle, blobs = shipped
    w, h = render.film_pixels(scene.sensors()[0])
    variant = mi.variant()

    def on(n, passes, seed, tracker):
        try:
            res, layers = render_layers_on(cluster, bundle, blobs, loaded.params, variant, quantities, n, passes,
                                           seed, w * h, photometric, depth, chunk=chunk, sampler=sampler,
                                           tails=tracker, bar=not args.no_progress, desc=args.scene.name)
        except ClusterLost as lost:
            if lost.partial is None:
                raise
            res = lost.partial
            layers = res.extra.pop("layers")
            res.extra["cluster_lost"] = lost
        return res, layers

    return on


def _render_outputs(args, out: Path):
    from .. import exr, model, preview, render, samplers
    from ..distributed import scheduler_spec

    from .. import spectral  # --quantity: several layers from the same camera

    asked = getattr(args, "quantity", None)
    quantities = render.parse_quantities(asked) if asked is not None else None
    loaded = setup_scene(args.scene, args.variant, args.defines, args.spp, args.passes, needs_sensor=True,
                         choose_model=True, colour_tolerance=colour_tolerance(args))
    scene = loaded.scene
    if quantities is None:
        quantities = render.default_quantities(scene)
    photometric = bool(getattr(args, "photometric", False))
    integrator, depth, choice = _model(args, loaded, quantities)
    scene, pass_sampler, sampler = _sampled_scene(args, loaded, choice)
    chunk = functools.partial(samplers.launch_counts, pass_sampler)  # a pass as launches of counts it keeps
    shipped = None
    if scheduler_spec(getattr(args, "scheduler", None)) is not None:  # the scene's files, read before connecting
        from ..distributed.shipping import bundle_scene

        shipped = bundle_scene(args.scene, loaded.params)
    import mitsuba as mi  # after setup_scene: its libLLVM check comes before Dr.Jit's import

    with open_cluster(args, mi.variant()) as cluster:  # --scheduler: the passes as Dask tasks (docs/distributed.md)
        on = None if cluster is None else _cluster_renderer(args, cluster, shipped, loaded, scene, quantities,
                                                            photometric, depth, chunk, sampler)
        result, layers, target, plan = _render_targeted(args, scene, quantities, loaded.spp, photometric,
                                                        integrator, chunk, _tails_factory(quantities, photometric), on,
                                                        functools.partial(samplers.largest_kept, pass_sampler))
        ran_on = cluster.header() if cluster is not None else None
    mono_as_rgb = args.variant == model.AUTO and loaded.variant.choice == model.MONO and not photometric
    if mono_as_rgb:  # the plan's mono for a grey scene, in the RGB model's layout
        layers = {k: model.as_rgb(v) for k, v in layers.items()}
        result.mean = model.as_rgb(result.mean)
    names = render.render_layer_names(quantities, photometric)
    header = render.provenance(args.scene)
    header.update(render.output_header(scene, result, args.seed, integrator))
    header["model"] = choice.header()
    if target is not None:
        header["target"] = target.header()
    if plan is not None:
        header.update(plan.header())  # a run that --max-seconds cut says so
    header["quantities"] = names
    header["defines"] = loaded.params
    if ran_on is not None:  # which scheduler and how many workers rendered it
        header["cluster"] = ran_on
    _reliability(result, layers, names, header)
    header.update(render.luminaire_header(scene))  # luminaires: the 683 lm/W conversion of their files
    # In spectral variants the channels are per-nm densities; photometric layers state their weighting.
    units = {q: spectral.output_units(q) for q in names}
    header["channels_meaning"] = {q: (f"{q}.R, .G, .B in {units[q]}: {model.MONO_AS_RGB}" if mono_as_rgb
                                      else spectral.render_channel_meaning(q)) for q in names}
    if photometric:
        header["photometric"] = spectral.render_photometric_assumption()
    exr.write(out, layers, units=units, header=header)
    note = interrupted_note(result.passes_done, result.passes_planned, result.discarded_spp)
    messages = [f"wrote {out} ({', '.join(names)})" + (f" ({note})" if result.interrupted else "")]
    messages += [f"steradian: non-physical: {note}" for note in header.get("nonphysical", [])]
    if photometric:
        messages.append(f"  {', '.join(f'{q} ({units[q]})' for q in names)}: {header['photometric']}")
    if args.preview:
        from .. import photometry

        # Photometric layers are 683x their radiometric size: the preview shows them / 683 so that
        # --exposure means the same for both (display only).
        shown = result.mean / photometry.k_m() if photometric else result.mean
        stops = preview.resolve_exposure(shown, _exposure(args))
        png = preview.write_png(out.with_suffix(".png"), shown, stops,
                                {"cluster": ran_on} if ran_on is not None else None)  # as the EXR header
        messages.append(f"wrote {png}" + (" (grey: luminous value / 683)" if photometric else "")
                        + (f" (auto exposure {stops:+.2f} stops)" if _exposure(args) == "auto" else ""))
    if getattr(args, "falsecolor", None):  # steradian.commands.falsecolor
        messages.append(falsecolor.render_falsecolor(args, out, layers, names, units))
    messages += choice.lines() + ([target.message()] if target is not None else [])
    if plan is not None and plan.capped:
        messages.append(f"steradian: {plan.capped_note()}")
    if ran_on is not None:
        messages.append(cluster_line(ran_on))
    return result, messages, target, plan
