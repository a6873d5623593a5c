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
per call is refused (none does: ``measure irradiance --grid`` runs its own loop and does not take
``--scheduler``).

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

__all__ = ["MeasureJob", "MeasureRun", "measure_on", "measure_pass"]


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


def measure_on(runner, bundle: SceneBundle, blobs: dict[str, bytes], params: dict[str, str], variant: str, scene,
               function, *args, state: MeasureRun | None = None, **kwargs):
    """``function(scene, *args, **kwargs)`` with its passes as tasks of ``runner`` (a
    :class:`~steradian.distributed.cluster.Cluster`, or :func:`~steradian.distributed.passes.local_runner`).

    Ctrl-C: the finished passes, as locally (none: the interrupt propagates). A lost cluster:
    :class:`~steradian.distributed.passes.ClusterLost` when no pass finished, else the finished ones
    with ``state.lost`` set (``state``: a :class:`MeasureRun` of the caller's)."""
    state = state if state is not None else MeasureRun()
    work = {**kwargs, "progress": False} if "progress" in kwargs else kwargs
    job = MeasureJob(bundle, tuple(sorted(params.items())), variant, function, tuple(args), tuple(sorted(work.items())))
    shipped = runner.ship(blobs)
    calls = []

    def on_runner(one, spp, passes, seed, progress, desc):
        calls.append(seed)
        if len(calls) > 1:
            raise RuntimeError(f"{getattr(function, '__name__', function)}: samples passes more than once; "
                               "not run on a cluster")
        tasks = [(measure_pass, (job, shipped, pass_seed(seed, i), n), n) for i, n in enumerate(split_spp(spp, passes))]
        merged = merge_passes(runner, tasks, progress=None, bar_spp=spp if progress else None, desc=desc)
        if merged.lost is not None:
            if merged.acc.n == 0:
                raise ClusterLost(merged.lost)
            state.lost, state.passes = merged.lost, merged.acc.n
        mean, stderr = merged.acc.result()
        mean = np.asarray(mean, np.float64)
        stderr = np.asarray(stderr, np.float64) if stderr is not None else np.full_like(mean, np.nan)
        return Passes(mean, stderr, merged.spp_done, merged.acc.n, merged.seconds)

    with passes_run_by(on_runner):
        return function(scene, *args, **kwargs)
