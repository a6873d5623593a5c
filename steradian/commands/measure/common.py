"""What every ``measure`` command shares: the common options, loading the scene with the planned model
(``--variant auto``, ``--depth``, ``--interreflections``), the ``--target-error`` run, the output header
and the terminal notes.

Each command is one module of this package (:mod:`.irradiance`, :mod:`.grid`, :mod:`.intensity`,
:mod:`.flux`): parse, :func:`setup` (the scene loaded once, the model resolved), :func:`measured` (the
run, with its :class:`~.interruption.Interruption`), write, print.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path

from ...errors import MeasureError
from ...estimators import MAX_INTERREFLECTIONS
from ...render import luminaire_header, nonphysical_notes, provenance, split_spp
from ...spectral import channel_meaning
from ..options import (EXIT_TARGET_MISSED, LoadedScene, add_model_args, add_sampling_args, colour_tolerance,
                       model_target, planned_run, setup_scene, target_seconds)
from .interruption import Interruption

__all__ = ["MeasureModel", "add_common_args", "add_in_scene_arg", "exact_note", "exact_probes", "header", "measured",
           "measuring", "raise_if_lost", "say_notes", "setup", "target_status"]


@dataclass
class MeasureModel:
    """What one measure command resolved from its options and the plan (the parsed arguments stay
    as they were): the interreflections, the model choice for the header, whether a mono result
    is written as R, G, B, the final passes and the --target-error run."""

    interreflections: int
    choice: object
    mono_as_rgb: bool
    passes: int
    target: object = None
    plan: object = None  # a run of --spp: its steradian.targeting.RunPlan (cut by --max-seconds?)
    loaded: LoadedScene | None = None
    #: ``--scheduler``: what the output records of the cluster (None: run here)
    cluster: dict | None = None
    #: ``call(function, *args, **kwargs)``: the measurement ``function(scene, *args, **kwargs)`` on the
    #: loaded scene, its passes here or on the cluster (set by :func:`measured` for its ``run``)
    call: object = None
    #: ``calls(function, args, calls)``: several such calls, their passes run together on the cluster
    #: (set by :func:`measuring`; None: here, the caller's own loop)
    calls: object = None
    #: the one line of a cluster lost after some passes finished (they are the result, marked)
    lost: str | None = None


def add_common_args(q, spp: int) -> None:
    """The scene, sampling, model and unit options of every measure command (and ``--scheduler``:
    :func:`measured` runs the passes on a Dask cluster)."""
    from ..cluster import add_scheduler_arg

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
    add_scheduler_arg(q)


def add_in_scene_arg(q) -> None:
    q.add_argument("--in-scene", action="store_true",
                   help="keep the scene's geometry (and medium): measure the light that escapes the scene; "
                        "default: the chosen emitters by themselves, as on a goniophotometer")


def setup(args, quantity: str, exact=None) -> tuple[LoadedScene, MeasureModel]:
    """Load the scene for a ``measure`` command; ``quantity``
    (irradiance, flux) is what the plan's depth is planned for.

    ``exact(scene, interreflections) -> bool`` (irradiance, intensity): whether the
    measurement is exact (delta lights, no interreflections), taking one
    sample per light whatever ``--spp``/``--passes`` say; then ``--passes``
    larger than ``--spp`` is no error. Otherwise the usual rule applies.
    """
    from ...selection import check_emitters

    asked = _asked_depth(args)
    model_target(args)  # a bad --target-error fails before any work
    # Passes beyond spp are checked once the scene says whether passes matter.
    defer = exact is not None and args.spp is not None and args.passes > args.spp > 0
    loaded = setup_scene(args.scene, args.variant, args.defines, args.spp, None if defer else args.passes,
                         needs_sensor=False, choose_model=True, colour_tolerance=colour_tolerance(args))
    check_emitters(loaded.scene)
    model = _measure_model(args, loaded, asked, quantity)
    model.loaded = loaded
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


def _measure_model(args, loaded, asked, quantity: str) -> MeasureModel:
    """The interreflections to measure with and the choice (for the header); its warnings go to the
    terminal, once."""
    from ... import model, planning

    choice = model.ModelChoice()
    choice.add(loaded.variant, "auto" if args.variant == model.AUTO else "--variant")
    choice.warnings += loaded.warnings
    if asked is None:
        n = 0
        choice.add(planning.Decision("interreflections", "0", "direct light only (--depth auto: the plan's)"), "default")
    else:
        plan = planning.plan_scene(loaded.scene, quantity, model_target(args), variant=loaded.variant)
        n, decision, warns = model.measure_depth(plan, asked)
        choice.add(decision, "auto" if asked == model.AUTO else ("--depth" if args.depth is not None
                                                                 else "--interreflections"))
        choice.warnings += warns
    for w in choice.warnings:
        print(f"steradian: warning: {w}", file=sys.stderr)
    # The plan's mono for a grey scene: outputs keep the RGB model's layout (model.MONO_AS_RGB).
    mono_as_rgb = args.variant == model.AUTO and loaded.variant.choice == model.MONO and not args.photometric
    return MeasureModel(n, choice, mono_as_rgb, args.passes)


def measured(args, st: MeasureModel, run, spp: int, exact: bool):
    """``run(spp, passes, seed) -> Measurement`` at --spp (a long run says its planned work first, and
    --max-seconds cuts it: :func:`~..options.planned_run`, ``st.plan``), or sized for --target-error (not
    for an exact measurement: its error is 0; ``st.target`` records the run, ``st.passes`` its final passes).
    Returns the measurement and its :class:`~.interruption.Interruption` (Ctrl-C / SIGTERM).

    ``run`` measures through ``st.call(function, *args, **kwargs)``: ``function(scene, ...)`` on the
    loaded scene, here, or with ``--scheduler`` (or DASK_SCHEDULER_ADDRESS) its passes as tasks of a
    Dask cluster from the local run's seeds (:func:`measuring`)."""
    with measuring(args, st, exact):
        return _measured(args, st, run, spp, exact)


@contextlib.contextmanager
def measuring(args, st: MeasureModel, exact: bool):
    """While open, ``st.call(function, *args, **kwargs)`` is ``function(scene, *args, **kwargs)`` on the
    loaded scene, here, or with ``--scheduler`` (or DASK_SCHEDULER_ADDRESS) with their passes as tasks of
    a Dask cluster from the local run's seeds (:func:`steradian.distributed.measure.measure_on`,
    :func:`~steradian.distributed.measure.measure_calls_on`; the scene and its files shipped), where
    ``st.calls(function, args, calls)`` is ``[function(scene, *args, **kw) for kw in calls]`` with the
    passes of all the calls run together (None here: the caller loops itself); then
    ``st.cluster`` records where it ran, and ``st.lost`` a cluster lost after some passes finished.

    An exact measurement (one call) runs here either way, and the output names no cluster; a
    scheduler named for it is not contacted, which one line on standard error says."""
    from ...distributed import scheduler_spec

    spec = scheduler_spec(getattr(args, "scheduler", None))
    if spec is None or exact:
        st.call = lambda function, *a, **k: function(st.loaded.scene, *a, **k)
        st.calls = None  # the caller's own loop, here
        yield
        if spec is not None:  # not an error: the answer is the same, and no scheduler was contacted
            print(f"steradian: {spec.source}: not used: the measurement is exact (delta lights, no "
                  "interreflections), one call that ran here without the cluster", file=sys.stderr)
        return
    import mitsuba as mi

    from ...distributed.measure import MeasureRun, measure_calls_on, measure_on
    from ...distributed.shipping import bundle_scene
    from ..cluster import cluster_line, open_cluster

    bundle, blobs = bundle_scene(args.scene, st.loaded.params)  # before connecting: a bad file fails at once
    state = MeasureRun()
    with open_cluster(args, mi.variant()) as cluster:
        where = (cluster, bundle, blobs, st.loaded.params, mi.variant(), st.loaded.scene)
        st.call = lambda function, *a, **k: measure_on(*where, function, *a, state=state, **k)
        st.calls = lambda function, a, calls: measure_calls_on(  # one bar where the calls would show theirs
            *where, function, a, calls, state=state, progress=any(kw.get("progress") for kw in calls))
        yield
        st.cluster = cluster.header()
    st.lost = state.lost
    print(f"steradian: {cluster_line(st.cluster)}", file=sys.stderr)


def _measured(args, st: MeasureModel, run, spp: int, exact: bool):
    from ... import targeting
    from ...model import expand_mono

    def once(n, passes, seed):
        m = run(n, passes, seed)
        if st.mono_as_rgb:
            expand_mono(m)
        return m, m.value, m.stderr, m.seconds, m.exact or m.passes >= passes

    if exact:  # one call whatever --spp says
        m = once(spp, args.passes, args.seed)[0]
    elif args.target_error is None:
        st.plan = planned_run(args, once, spp, args.passes)
        st.passes = st.plan.passes
        m = once(st.plan.spp, st.plan.passes, args.seed)[0]
    else:
        st.passes = max(args.passes, targeting.FINAL_PASSES)
        st.target = targeting.run_to_target(once, args.target_error, args.seed, max(targeting.PILOT_PASSES, spp // 4),
                                            st.passes, args.max_spp, target_seconds(args))
        print(f"steradian: {st.target.message()}", file=sys.stderr)
        m = st.target.result
    return m, Interruption.of(m, st.passes)


def target_status(args, st: MeasureModel) -> int:
    """The exit code of a finished measurement: 1 under --strict for a missed --target-error or a run that
    --max-seconds cut, else 0. Called once the outputs are written: a cluster lost after some passes
    finished (they were written, marked interrupted) ends the command here in one line, exit 2."""
    raise_if_lost(st)
    missed = (st.target is not None and not st.target.met) or (st.plan is not None and st.plan.capped)
    return EXIT_TARGET_MISSED if missed and args.strict else 0


def raise_if_lost(st: MeasureModel) -> None:
    """After the outputs are written: a cluster lost once some passes had finished ends the command in
    one line (exit 2); the outputs hold those passes, marked interrupted."""
    if st.lost is not None:
        from ...distributed.passes import ClusterLost

        raise ClusterLost(f"{st.lost}; the passes that finished were written, marked interrupted")


# --- end of the model -------------------------------------------------------------------------------


def exact_probes(scene, interreflections: int) -> bool:
    """Irradiance at points (or a grid) is exact under delta lights only, with no interreflections:
    one sample per light."""
    from ...selection import all_delta, effective_interreflections

    return all_delta(scene) and effective_interreflections(scene, interreflections) == 0


def exact_note(spp: int, passes: int) -> str:
    """What an exact measurement says about the sampling options."""
    unused = "" if (spp, passes) == (1, 1) else f"; --spp {spp} --passes {passes} not needed"
    return "exact (delta lights, no interreflections): one sample per light, stderr 0" + unused


def say_notes(notes: list[str], scene) -> None:
    """Warnings and non-physical labels, once each on the terminal (standard error)."""
    for n in notes:
        if n.startswith("warning: "):
            print(f"steradian: {n}", file=sys.stderr)
    for n in nonphysical_notes(scene):
        print(f"steradian: non-physical: {n}", file=sys.stderr)


def header(args, st: MeasureModel, scene, extra: dict, notes: list[str]) -> dict:
    """The provenance every output of ``measure`` carries (EXR header, CSV comments, JSON fields)."""
    h = provenance(args.scene)
    h.update(extra)
    h["seed"] = args.seed
    h["interreflections"] = st.interreflections
    h["model"] = st.choice.header()
    if st.mono_as_rgb:
        from ...model import MONO_AS_RGB

        h["channels_meaning"] = f"{MONO_AS_RGB} ({h.get('channels_meaning') or channel_meaning('irradiance')})"
    if st.target is not None:
        h["target"] = st.target.header()
    if st.plan is not None:
        h.update(st.plan.header())  # a run that --max-seconds cut says so
    if st.cluster is not None:  # which scheduler and how many workers measured it
        h["cluster"] = st.cluster
    nonphys = nonphysical_notes(scene)
    if nonphys:
        h["nonphysical"] = nonphys
    h.update(luminaire_header(scene))  # luminaires: the 683 lm/W conversion of their files
    if notes:
        h["notes"] = notes
    return h
