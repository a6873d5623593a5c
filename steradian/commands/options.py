"""Options and scene set-up shared by the rendering and measuring commands."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from ..errors import SteradianError

__all__ = ["EXIT_INTERRUPTED", "EXIT_TARGET_MISSED", "MAX_WORKERS", "SEED_LIMIT", "LoadedScene", "add_model_args",
           "add_sampler_option", "add_sampling_args", "add_workers_arg", "auto_or", "check_workers", "colour_tolerance",
           "depth_arg", "interrupted_note", "model_target", "planned_run", "seed_arg", "setup_scene", "target_seconds"]

#: Seeds are unsigned 32-bit: Mitsuba reduces larger ones modulo 2^32, which would
#: make --seed 4294967296 repeat --seed 0 while the header records another number.
SEED_LIMIT = 2**32
#: The exit code after Ctrl-C or SIGTERM (128 + SIGINT, as a shell reports a process that Ctrl-C stopped),
#: also when the finished passes were written.
EXIT_INTERRUPTED = 130
#: The exit code of a --strict run whose --target-error a cap kept it from reaching.
EXIT_TARGET_MISSED = 1
#: The most worker processes ``--workers`` asks for (each holds a Mitsuba variant: a bound on the work
#: one value may start).
MAX_WORKERS = 256


def seed_arg(text: str) -> int:
    """argparse type of ``--seed``: an integer in [0, 2^32)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"{value} is outside [0, {SEED_LIMIT - 1}] (seeds are 32-bit)")
    return value


def add_sampling_args(p: argparse.ArgumentParser, spp: int | None = None, passes: int = 1,
                      variant: bool = True) -> None:
    """The options every rendering or measuring command takes.

    ``spp=None`` means: the sample count of the scene's own sampler. ``passes``: the default the
    command uses (its help says so). ``variant=False``: the command takes ``--variant`` from
    :func:`add_model_args` instead.
    """
    p.add_argument("--spp", type=int, default=spp,
                   help="samples per pixel in total (default: " + (str(spp) if spp else "the scene's sampler") + ")")
    p.add_argument("--passes", type=int, default=passes,
                   help="independent passes the spp are split into; K >= 2 gives a standard error "
                        f"(default {passes})")
    p.add_argument("--seed", type=seed_arg, default=0, help="base seed; pass i uses a seed derived from it (default 0)")
    if variant:
        p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="fill $NAME in the scene XML (repeatable)")


def add_workers_arg(p: argparse.ArgumentParser, default: str) -> None:
    """``--workers N``: the sweep's cells on N spawned worker processes (compare/sweep.py); ``default``
    says what the command does without it. Checked by :func:`check_workers` before any work."""
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"worker processes, 1 to {MAX_WORKERS}, each with one Mitsuba variant and one Dr.Jit "
                        f"thread (default: {default})")


def check_workers(workers: int | None) -> None:
    """``--workers``: None (the command's default) or 1 to :data:`MAX_WORKERS`; else one line."""
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise SteradianError(f"--workers {workers}: allowed range 1 to {MAX_WORKERS}")


# --- the model options (--variant auto, --depth, --target-error and its caps): render, measure, validate ---

def auto_or(convert, what: str):
    """An argparse type: "auto", or ``convert(text)`` (``what`` names the other allowed kind)."""
    def parse(text: str):
        if text == "auto":
            return text
        try:
            return convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is neither {what} nor 'auto'") from None
    return parse


#: argparse type of ``--depth``: "auto" or an integer (render: max_depth, -1 unbounded; measure:
#: interreflections).
depth_arg = auto_or(int, "an integer")


def add_model_args(p: argparse.ArgumentParser, depth_default: str | None = "auto", depth_help: str = "",
                   target: bool = True) -> None:
    """``--variant auto|NAME`` (default auto: the plan's), ``--depth``, ``--target-error E`` with its caps
    ``--max-spp``, ``--max-seconds`` and ``--strict`` (``target=False``: only the first two and
    ``--target-error`` as the plan's bound). The plan: ``steradian plan``."""
    from ..targeting import DEFAULT_MAX_SECONDS, DEFAULT_MAX_SPP, MIN_TARGET_ERROR

    p.add_argument("--variant", default="auto",
                   help="Mitsuba variant, or auto (default): mono for a grey scene, spectral for spectral data on "
                        "which RGB would be off by --colour-tolerance or more, else RGB (as steradian plan decides); "
                        "the choice and why go into the output's header")
    p.add_argument("--colour-tolerance", type=float, default=None, metavar="DE",
                   help="--variant auto with spectral data: the largest CIEDE2000 an RGB render may make on the "
                        "scene's reflectances under its emitters before the spectral variant is chosen, > 0 "
                        "(default 1.0, as steradian plan)")
    if depth_help:
        p.add_argument("--depth", type=depth_arg, default=depth_default, help=depth_help)
    p.add_argument("--target-error", type=float, default=None, metavar="E",
                   help=f"relative error budget, {MIN_TARGET_ERROR:g} <= E < 1: the planned depth leaves out at most "
                        "E of the light (steradian plan's bound; default 1e-3)"
                        + ("; and the samples are sized for a standard error <= E (rms over pixels or points / "
                           "mean value) by a pilot run and a fresh final run (the pilot is not reused)"
                           if target else ""))
    if not target:
        return
    p.add_argument("--max-spp", type=int, default=DEFAULT_MAX_SPP,
                   help=f"--target-error's cap on the final run's spp (default {DEFAULT_MAX_SPP})")
    p.add_argument("--max-seconds", type=float, default=None, metavar="T",
                   help="cap on the time, estimated before the work: --target-error's final run from the pilot's "
                        f"speed (default {DEFAULT_MAX_SECONDS:g} s); a run of --spp from a short timed probe (default: "
                        "no cap): a run estimated longer is cut to the spp that fit and says so (header 'budget'); a "
                        "run estimated over a minute says its planned work first")
    p.add_argument("--strict", action="store_true",
                   help=f"exit {EXIT_TARGET_MISSED} when --target-error was not reached (a cap stopped it, or the "
                        "final run's error came out above E: about 3 %% of uncapped runs), or --max-seconds cut a "
                        "run of --spp; default: say so and exit 0")


def colour_tolerance(args) -> float:
    """``--colour-tolerance`` (checked: one line naming the option and range), else the plan's default."""
    import math

    from ..planning import DEFAULT_COLOUR_TOLERANCE, PlanError

    value = getattr(args, "colour_tolerance", None)
    if value is None:
        return DEFAULT_COLOUR_TOLERANCE
    if not (value > 0) or math.isinf(value):
        raise PlanError(f"--colour-tolerance {value}: allowed range 0 < dE2000 < inf")
    return value


def model_target(args) -> float:
    """The plan's bound: --target-error (checked: one line naming the option and range, with its caps),
    else the default (--max-seconds is checked either way: it caps a run of --spp too)."""
    from ..planning import DEFAULT_TARGET_ERROR
    from ..targeting import check_max_seconds, check_target

    check_max_seconds(getattr(args, "max_seconds", None))
    if args.target_error is None:
        return DEFAULT_TARGET_ERROR
    check_target(args.target_error, getattr(args, "max_spp", 2**20), target_seconds(args))
    return args.target_error


def target_seconds(args) -> float:
    """--target-error's cap on the time: --max-seconds, else :data:`steradian.targeting.DEFAULT_MAX_SECONDS`."""
    from ..targeting import DEFAULT_MAX_SECONDS

    given = getattr(args, "max_seconds", None)
    return DEFAULT_MAX_SECONDS if given is None else given


def planned_run(args, measure, spp: int, passes: int, samples_per_spp: int | None = None, keep=None):
    """A run of --spp in --passes (no --target-error) sized by :func:`steradian.targeting.plan_run`: its
    planned work said on standard error before it starts when estimated over a minute, and cut to
    --max-seconds when given. Returns the :class:`~steradian.targeting.RunPlan`."""
    import contextlib
    import io
    import sys
    import warnings

    from ..targeting import plan_run

    def quiet(n, k, seed):  # a probe shows no progress bar, and what it would say the run says
        # (warnings ignored, not shown into the void: shown once per place, they would be lost to the run)
        with contextlib.redirect_stderr(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return measure(n, k, seed)

    plan = plan_run(quiet, spp, passes, args.seed, getattr(args, "max_seconds", None), samples_per_spp, keep)
    if plan.announce():
        print(f"steradian: {plan.line()}", file=sys.stderr, flush=True)
    return plan

# --- end of the model options -------------------------------------------------------------------------


@dataclass
class LoadedScene:
    """What :func:`setup_scene` loaded."""

    scene: object
    params: dict[str, str]  # the -D parameters: recorded in output headers, what the scene was rendered with
    spp: int  # --spp, or the sample count of the scene's own sampler
    variant: object = None  # the planning.Decision of the variant (choose_model=True)
    warnings: list = None  # what an explicit --variant loses (choose_model=True)
    interreflections: int | None = None  # what a measure command resolved (--depth, --interreflections)


def setup_scene(scene_path: Path, variant: str | None, defines: list[str], spp: int | None, passes: int | None,
                needs_sensor: bool, choose_model: bool = False, colour_tolerance: float | None = None) -> LoadedScene:
    """Select the variant, then load the scene with ``-D`` parameters.

    ``spp=None``: the sample count of the scene's sampler (the scene needs a
    sensor then). ``passes``: checked against ``spp`` before any work
    (:func:`steradian.render.split_spp`); None leaves that check to the caller
    (a measurement that may turn out exact). ``needs_sensor``: the scene must
    have a camera (render), whose film is checked (:func:`steradian.render.check_film`);
    measurements work from its emitters and shapes. Messages name the option the
    user typed, or the scene's sampler when the spp came from there. ``choose_model``:
    ``variant`` may be "auto", and the variant is chosen (or an explicit one checked) by
    :func:`steradian.model.load_in_variant` before the scene is loaded in it.

    One way through: the XML is parsed once (:func:`steradian.scenecheck.check_scene`), the variant is
    decided from it (:func:`steradian.model.xml_sources`) and the inspection loads that can find
    something, and the scene is loaded once in the chosen variant where that load decided it. ``colour_tolerance``: the
    variant of spectral data follows the colour error RGB would make (``plan``, ``render`` and ``measure`` pass
    :func:`colour_tolerance`; None: spectral for any spectral data).
    """
    from .. import backend, model, render, scenecheck

    variant = variant or backend.DEFAULT_VARIANT
    params = render.parse_defines(defines)
    if spp is not None:
        render.split_spp(spp, 1 if passes is None else passes)  # validate before any work
    if variant != model.AUTO:
        backend.set_variant(variant)  # an unknown name fails here, before the scene is read
    else:  # the plan's variants are llvm_*: Dr.Jit, which the scene check imports, picks its libLLVM at import
        backend.check_llvm()
    checked = scenecheck.check_scene(scene_path, params)  # the XML, parsed once: checked, then read by the plan
    if variant.startswith("scalar_"):
        backend.warn_if_slow(variant, Path(scene_path).read_text(errors="replace"))

    def load(name: str):
        backend.set_variant(name)
        if "_mono" in name and choose_model and variant == model.AUTO:
            # A mono variant the plan chose: Mitsuba's film warns on every load that it writes
            # luminance; the header and the model line say so instead.
            return model.quiet_load(lambda: render.load_scene(scene_path, params, checked))
        return render.load_scene(scene_path, params, checked)

    decision, variant_warnings = None, []
    if choose_model:
        scene, decision, variant_warnings = model.load_in_variant(load, variant, model.xml_sources(checked),
                                                                       colour_tolerance)
    else:
        scene = load(variant)
    if not scene.sensors() and (needs_sensor or spp is None):
        raise SteradianError(f"{scene_path}: the scene has no <sensor>; add one to render or measure from it")
    where = f"{scene_path}" + "".join(f" -D {k}={v}" for k, v in params.items())
    source = "--spp"
    if spp is None:  # the scene's sampler: messages name it, not --spp (none was given)
        spp, source = scene.sensors()[0].sampler().sample_count(), "the sampler's sample_count"
        escaped = where.replace("{", "{{").replace("}", "}}")
        render.split_spp(spp, 1 if passes is None else passes,
                         spp_name="the sample_count {} of the sampler in " + escaped)
    if needs_sensor:  # the film is rendered: its size, and its pixels x spp, before any work
        render.check_film(scene.sensors()[0], spp, where, source)
    return LoadedScene(scene, params, spp, decision, variant_warnings)


def interrupted_note(done: int, planned: int, discarded_spp: int = 0) -> str:
    """What an output written after Ctrl-C says: the whole passes kept, and the
    samples of the cut pass that were rendered and thrown away."""
    note = f"interrupted: {done} of {planned} passes kept"
    if discarded_spp:
        note += f"; the {discarded_spp} spp rendered of pass {done + 1} were discarded (whole passes only)"
    return note


#: What ``--sampler-type`` means to each command (its one definition: :func:`add_sampler_option`).
_SAMPLER_USES = {
    "render": "Mitsuba sampler of every pass of the render (the scene's <sampler> swapped where another is asked); "
              "auto (default): a sampler the scene names other than independent is kept, else multijitter for one "
              "pass (a picture without an error layer; unbiased, less noise per sample), orthogonal for 2 or more "
              "passes of at least 392 spp each on a film of at most 42799 pixels (error bars measured calibrated "
              "like independent's there, docs/performance.md), and independent otherwise (and with --target-error)",
    "probes": "Mitsuba sampler of each pass's samples per point (not the scene's <sampler>); auto (default): "
              "multijitter in RGB and mono variants, independent in spectral and scalar ones",
}


def add_sampler_option(p, use: str) -> None:
    """``--sampler-type``: one of :data:`steradian.samplers.SAMPLER_TYPES`, each pass with its own seed
    (``use``: "render" or "probes", what the sampler draws)."""
    from ..samplers import SAMPLER_TYPES

    p.add_argument("--sampler-type", choices=SAMPLER_TYPES, default=SAMPLER_TYPES[0],
                   help=_SAMPLER_USES[use] + "; or independent, stratified, multijitter, orthogonal, ldsampler. "
                        "Each pass runs it with its own seed (passes stay independent replicates, so the error bar "
                        "from them stays valid); the spp asked is the spp run: multijitter and stratified split a "
                        "pass into launches of counts they keep, orthogonal into prime squares of at most 49 spp "
                        "(refusing a pass it cannot make: 1-3, 5-7, 10, 11, 14, 15, 19, 23), and ldsampler (powers of "
                        "four) refuses counts it would round")
