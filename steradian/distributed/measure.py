"""A measurement's passes as tasks: ``measure irradiance|intensity|flux --scheduler``.

Public API
----------
- :class:`MeasureJob` and :func:`measure_pass` ``(job, blobs, seed, spp) -> array``: one pass of a
  measurement of a shipped scene, a pure function of (scene bundle, parameters, the measurement's
  function and arguments, the pass's seed and spp), run on any worker.
- :func:`measure_on` ``(runner, bundle, blobs, params, variant, scene, function, *args, **kwargs)``:
  ``function(scene, *args, **kwargs)`` (one of steradian's measurements:
  :func:`steradian.probes.irradiance_probes`, :func:`steradian.farfield.intensity_map`,
  :func:`steradian.flux.emitted_flux`, :func:`steradian.flux.received_flux`) with its Monte Carlo
  passes run as tasks of ``runner`` and merged as they arrive
  (:func:`steradian.distributed.passes.merge_passes`).
- :func:`measure_calls_on` ``(runner, ..., function, args, calls)``: several calls of a measurement
  (``measure irradiance --grid``: one per pass of the grid) with all their passes as tasks at once.
- :class:`MeasureRun`: what the command learns of the run (a lost cluster's one line, the passes kept).

How: every measurement samples through :func:`steradian.measurement.sample_passes`, whose pass i
is ``one(pass_seed(seed, i), n_i)``, ``one`` built by the measurement's own set-up (the emitters
chosen, the directions, the sampler). On the client the measurement runs as usual, but with
:func:`steradian.measurement.passes_run_by` handing its passes to the cluster; on a worker the
same function is called with the same arguments on the worker's load of the scene, and its
``sample_passes`` computes the one pass asked for and ends the call (:class:`_OnePass`). So a
worker's pass is the local run's pass i, and the passes are combined into the same estimators
(the spp-weighted mean, the unweighted spread over passes: :class:`steradian.render.Accumulator`);
only the float64 order of the combination differs (passes arrive in any order), below the float32
of the pass loop's result. A measurement that samples through ``sample_passes`` more than once
per call is refused (none does: ``measure irradiance --grid`` calls the probes once per pass, and
:func:`measure_calls_on` runs those calls' passes together).

A lost cluster with passes finished returns them (as an interrupted run) and records the one
line in the caller's :class:`MeasureRun` for the command to raise once they are written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measurement import Passes, passes_run_by
from ..render import pass_seed, split_spp
from .passes import ClusterLost, merge_passes
from .shipping import SceneBundle
from .worker import ensure_worker, loaded_scene

__all__ = ["MeasureJob", "MeasureRun", "measure_calls_on", "measure_on", "measure_pass"]


@dataclass(frozen=True)
class MeasureJob:
    """A measurement of a shipped scene: ``function(scene, *args, **kwargs)`` in ``variant``."""

    bundle: SceneBundle
    params: tuple[tuple[str, str], ...]
    variant: str
    function: object  # a module-level steradian function (pickled by name)
    args: tuple
    kwargs: tuple[tuple[str, object], ...]


class _OnePass(BaseException):
    """Ends the measurement's call on a worker once its one pass is computed (a BaseException, so
    that no ``except Exception`` on the way takes it for an error)."""

    def __init__(self, image):
        super().__init__("one pass")
        self.image = image


def measure_pass(job: MeasureJob, blobs: dict[str, bytes], seed: int, spp: int) -> np.ndarray:
    """The measurement's pass of ``spp`` samples from ``seed``: what its ``one(seed, spp)`` returns."""
    ensure_worker(job.variant)
    scene = loaded_scene(job.bundle, blobs, job.params, job.variant)

    def one_pass(one, _spp, _passes, _seed, _progress, _desc):
        raise _OnePass(np.asarray(one(seed, spp)))

    with passes_run_by(one_pass):
        try:
            job.function(scene, *job.args, **dict(job.kwargs))
        except _OnePass as done:
            return done.image
    raise RuntimeError(f"{getattr(job.function, '__name__', job.function)}: took no Monte Carlo pass")


@dataclass
class MeasureRun:
    """What a measurement on a runner left for its command: ``lost``, the one line of a lost cluster
    whose finished passes were kept (None: not lost); ``passes``: those kept."""

    lost: str | None = None
    passes: int = 0


def _passes(acc, spp_done: int, seconds: float) -> Passes:
    """What ``sample_passes`` returns, from the merged passes of one measurement."""
    mean, stderr = acc.result()
    mean = np.asarray(mean, np.float64)
    stderr = np.asarray(stderr, np.float64) if stderr is not None else np.full_like(mean, np.nan)
    return Passes(mean, stderr, spp_done, acc.n, seconds)


def _job(bundle, params, variant, function, args, kwargs) -> MeasureJob:
    work = {**kwargs, "progress": False} if "progress" in kwargs else kwargs  # no bar on a worker
    return MeasureJob(bundle, tuple(sorted(params.items())), variant, function, tuple(args),
                      tuple(sorted(work.items())))


def _pass_tasks(job: MeasureJob, shipped, seed: int, spp: int, passes: int) -> list:
    """The measurement's passes as tasks: pass i is ``one(pass_seed(seed, i), n_i)``, as locally."""
    return [(measure_pass, (job, shipped, pass_seed(seed, i), n), n) for i, n in enumerate(split_spp(spp, passes))]


def _record_loss(merged, state: MeasureRun) -> None:
    """A cluster lost mid-run: :class:`ClusterLost` when no pass finished, else the finished passes stand
    and ``state`` records the one line for the command to raise once they are written."""
    if merged.lost is not None:
        if merged.acc.n == 0:
            raise ClusterLost(merged.lost)
        state.lost, state.passes = merged.lost, merged.acc.n


def _name(function) -> str:
    return getattr(function, "__name__", str(function))


def measure_on(runner, bundle: SceneBundle, blobs: dict[str, bytes], params: dict[str, str], variant: str, scene,
               function, *args, state: MeasureRun | None = None, **kwargs):
    """``function(scene, *args, **kwargs)`` with its passes as tasks of ``runner`` (a
    :class:`~steradian.distributed.cluster.Cluster`, or :func:`~steradian.distributed.passes.local_runner`).

    Ctrl-C: the finished passes, as locally (none: the interrupt propagates). A lost cluster:
    :class:`~steradian.distributed.passes.ClusterLost` when no pass finished, else the finished ones
    with ``state.lost`` set (``state``: a :class:`MeasureRun` of the caller's)."""
    state = state if state is not None else MeasureRun()
    job = _job(bundle, params, variant, function, args, kwargs)
    shipped = runner.ship(blobs)
    calls = []

    def on_runner(one, spp, passes, seed, progress, desc):
        calls.append(seed)
        if len(calls) > 1:
            raise RuntimeError(f"{_name(function)}: samples passes more than once; not run on a cluster")
        merged = merge_passes(runner, _pass_tasks(job, shipped, seed, spp, passes), progress=None,
                              bar_spp=spp if progress else None, desc=desc)
        _record_loss(merged, state)
        return _passes(merged.acc, merged.spp_done, merged.seconds)

    with passes_run_by(on_runner):
        return function(scene, *args, **kwargs)


class _Planned(BaseException):
    """Ends a measurement's call on the client once it has said which passes it samples."""

    def __init__(self, spp: int, passes: int, seed: int, desc: str):
        super().__init__("planned")
        self.spp, self.passes, self.seed, self.desc = spp, passes, seed, desc


def measure_calls_on(runner, bundle: SceneBundle, blobs: dict[str, bytes], params: dict[str, str], variant: str,
                     scene, function, args: tuple, calls: list[dict], state: MeasureRun | None = None,
                     progress: bool = False) -> list:
    """``[function(scene, *args, **kw) for kw in calls]`` with the passes of *all* the calls as tasks of
    ``runner`` at once (``measure irradiance --grid``: one call per pass of the grid), each pass
    :func:`measure_pass`, the task of every measurement.

    Each call runs on the client three times over: first up to its ``sample_passes`` (which says its
    spp, passes and seed, and ends the call), then, once every call's passes are merged as they
    arrive (:func:`~steradian.distributed.passes.merge_passes`, one group per call), again with its
    merged passes as what ``sample_passes`` returns; so a call's result is the local call's, with its
    passes computed on the workers from the same seeds. A call that samples no passes (an exact one)
    returns at once. Ctrl-C or a lost cluster: the calls whose passes finished, in order (for a lost
    cluster ``state.lost`` is set; none finished: the interrupt propagates, or
    :class:`~steradian.distributed.passes.ClusterLost`); a call with some of its passes keeps those."""
    state = state if state is not None else MeasureRun()
    shipped = runner.ship(blobs)
    planned, results = {}, {}

    def plan(one, spp, passes, seed, _progress, desc):
        raise _Planned(spp, passes, seed, desc)

    for g, kw in enumerate(calls):
        with passes_run_by(plan):
            try:
                results[g] = function(scene, *args, **kw)
            except _Planned as p:
                planned[g] = p
    tasks, groups = [], []
    for g, p in planned.items():
        for t in _pass_tasks(_job(bundle, params, variant, function, args, calls[g]), shipped, p.seed, p.spp,
                             p.passes):
            tasks.append(t)
            groups.append(g)
    if tasks:
        total = sum(n for *_, n in tasks)
        desc = next(iter(planned.values())).desc
        merged = merge_passes(runner, tasks, progress=None, bar_spp=total if progress else None, desc=desc,
                              groups=groups)
        _record_loss(merged, state)
        for g in planned:
            if g not in merged.by_group:
                continue  # none of its passes finished (Ctrl-C, a lost cluster)
            acc, spp_done = merged.by_group[g]
            done = []

            def replay(one, spp, passes, seed, _progress, _desc, acc=acc, spp_done=spp_done, done=done):
                if done:
                    raise RuntimeError(f"{_name(function)}: samples passes more than once; not run on a cluster")
                done.append(seed)
                # the run's time shared by the calls in proportion to their spp: the calls' times add up to it
                return _passes(acc, spp_done, merged.seconds * spp_done / max(merged.spp_done, 1))

            with passes_run_by(replay):
                results[g] = function(scene, *args, **calls[g])
    return [results[g] for g in sorted(results)]
