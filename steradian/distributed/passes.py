"""Render passes as tasks: a pure function per pass, and a combiner that merges them as they arrive.

Public API
----------
- :func:`pass_launches` ``(spp, passes, seed, lanes)``: every pass's launches as (seed, spp) pairs,
  the seeds :func:`steradian.render.render_passes` gives them in a local run (checked by the tests
  against the seeds it calls ``render_one`` with).
- :class:`PassJob` and :func:`render_pass` ``(job, blobs) -> {layer: array}``: one pass of a shipped
  scene, a pure function of (scene bundle, parameters, pass seeds, spp), run on any worker.
- :class:`MergingAccumulator`: :class:`steradian.render.Accumulator` with :meth:`~MergingAccumulator.merge`,
  the pairwise update of Chan, Golub and LeVeque [ChanGolubLeVeque1979] that combines two partial
  (count, mean, M2) summaries in any order; each arriving pass is merged as a one-element summary
  (then it is Welford's update [Welford1962], which ``Accumulator.add`` does in pass order).
- :func:`render_layers_on` ``(runner, bundle, blobs, ...) -> (PassResult, {layer: array})``: what
  :func:`steradian.render.render_layers` returns, with the passes run as tasks of ``runner`` and
  combined as they finish, so the client holds one image (the accumulator's three float64 arrays)
  whatever the pass count.
- :func:`merge_passes` ``(runner, tasks, stack, ...) -> Merged``: the one pass loop on a runner
  (a render's passes, a measurement's: :mod:`steradian.distributed.measure`): submit, merge each
  pass as it arrives, cancel on Ctrl-C, report a lost cluster.
- :class:`ClusterLost`: the scheduler or every worker was lost; ``partial`` holds the passes that
  finished (marked interrupted), for an output written as an interrupted run.

Same answer as the local run: each pass is rendered from the same seeds as locally
(:func:`pass_launches`), launches combined in float64 exactly as ``render._render_pass`` does, and
the pass images combined into the same estimators (spp-weighted mean; the unweighted spread for
the standard error, as ``Accumulator``). Only the order of the float64 combination differs
(passes arrive in any order), which is far below float32, the precision of the layers written;
a worker's Dr.Jit thread count may change the order of a pixel's float32 sample sums, the one
difference that reaches float32 (a few ulp; measured in the tests).

References (docs/references.md): [ChanGolubLeVeque1979] T. F. Chan, G. H. Golub, R. J. LeVeque,
"Updating formulae and a pairwise algorithm for computing sample variances", Stanford report
STAN-CS-79-773 (1979), eq. 2.1; [Welford1962] B. P. Welford, "Note on a method for calculating
corrected sums of squares and products", Technometrics 4(3), 1962.
"""

from __future__ import annotations

import concurrent.futures as cf
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import SteradianError
from ..render import Accumulator, PassResult, chunk_spp, pass_seed, split_spp
from .shipping import SceneBundle
from .worker import ensure_worker, loaded_scene

__all__ = ["ClusterLost", "Merged", "MergingAccumulator", "PassJob", "local_runner", "merge_passes", "pass_launches",
           "render_layers_on", "render_pass"]

#: Seconds between checks of the cluster's health while no pass finishes.
POLL_SECONDS = 1.0


class ClusterLost(SteradianError):
    """The scheduler or every worker went away; ``partial`` is the :class:`PassResult` of the finished
    passes (``interrupted=True``) with its ``layers`` in ``partial.extra``, or None when none finished."""

    def __init__(self, message: str, partial: PassResult | None = None):
        super().__init__(message)
        self.partial = partial


def pass_launches(spp: int, passes: int, seed: int, lanes: int | None,
                  chunk=None) -> list[tuple[tuple[int, int], ...]]:
    """Pass i's launches ((seed, spp), ...) as :func:`steradian.render.render_passes` renders them:
    the first launch of pass i has ``pass_seed(seed, i)``, further launches take
    ``pass_seed(seed, K), pass_seed(seed, K + 1), ...`` in pass order. ``chunk(spp, lanes)``: the
    launch split, as ``render_passes``'s (default :func:`steradian.render.chunk_spp`; a sampler's,
    :func:`steradian.samplers.launch_counts`)."""
    out, extra = [], passes
    for i, n in enumerate(split_spp(spp, passes)):
        parts = (chunk or chunk_spp)(n, lanes)
        seeds = [pass_seed(seed, i)] + [pass_seed(seed, extra + j) for j in range(len(parts) - 1)]
        extra += len(parts) - 1
        out.append(tuple(zip(seeds, parts)))
    return out


@dataclass(frozen=True)
class PassJob:
    """One pass of a shipped scene: the scene, its ``-D`` parameters, the variant, the layers (as
    ``render_layers``), the planned path depth (None: the scene's own integrator), the launches and
    the sampler swapped in for the scene's (None: the scene's own; ``render --sampler-type``)."""

    bundle: SceneBundle
    params: tuple[tuple[str, str], ...]
    variant: str
    quantities: tuple[str, ...]
    photometric: bool
    depth: int | None
    launches: tuple[tuple[int, int], ...]
    sampler: str | None = None

    @property
    def spp(self) -> int:
        return sum(n for _, n in self.launches)


def render_pass(job: PassJob, blobs: dict[str, bytes]) -> dict[str, np.ndarray]:
    """Render one pass: ``{layer: array}``, the pass image the local run accumulates: for one launch
    the launch's own image (the film's float32, or the float64 of ``--photometric``'s conversion),
    else the float64 spp-weighted mean of the launches (``render._render_pass``)."""
    from .. import model, render

    ensure_worker(job.variant)
    scene = loaded_scene(job.bundle, blobs, job.params, job.variant, job.sampler)
    integrator = model.path_integrator(scene.integrator(), job.depth) if job.depth is not None else None
    total = None
    for s, n in job.launches:
        launch = _Launch()  # the launch's image itself: render_layers's result is rounded to float32
        _, layers = render.render_layers(scene, list(job.quantities), n, 1, s, progress=False,
                                         photometric=job.photometric, integrator=integrator, tails=launch)
        names = [k for k in layers if not k.endswith("_stderr")]
        image = render._split_layers(launch.image, names, [layers[k].shape[-1] for k in names])
        if len(job.launches) == 1:
            return image
        part = {k: np.asarray(v, dtype=np.float64) * n for k, v in image.items()}
        total = part if total is None else {k: total[k] + part[k] for k in total}
    return {k: v / job.spp for k, v in total.items()}


class _Launch:
    """``render_passes``'s ``tails``, keeping the one pass image it is given."""

    image = None

    def add(self, image) -> None:
        self.image = image


class MergingAccumulator(Accumulator):
    """:class:`steradian.render.Accumulator` that can also absorb another one (a group of passes)."""

    def merge(self, other: Accumulator) -> None:
        """Combine with ``other``'s passes [ChanGolubLeVeque1979]: n = n_a + n_b, d = mean_b - mean_a,
        mean = mean_a + d n_b / n, M2 = M2_a + M2_b + d^2 n_a n_b / n; the spp-weighted mean likewise
        with the weights: W = W_a + W_b, wmean = wmean_a + (wmean_b - wmean_a) W_b / W."""
        if other.n == 0:
            return
        if self.n == 0:
            self.n, self.wsum = other.n, other.wsum
            self.mean, self.m2, self.wmean = other.mean.copy(), other.m2.copy(), other.wmean.copy()
            return
        n = self.n + other.n
        delta = other.mean - self.mean
        self.mean = self.mean + delta * (other.n / n)
        self.m2 = self.m2 + other.m2 + delta * delta * (self.n * other.n / n)
        w = self.wsum + other.wsum
        self.wmean = self.wmean + (other.wmean - self.wmean) * (other.wsum / w)
        self.n, self.wsum = n, w


@dataclass
class _Run:
    """The passes of one render under way on a runner."""

    acc: MergingAccumulator
    names: list[str]
    widths: list[int] | None = None
    spp_done: int = 0


def _stack(run: _Run, layers: dict[str, np.ndarray]) -> np.ndarray:
    arrays = [np.asarray(layers[n]) for n in run.names]
    run.widths = [a.shape[-1] for a in arrays]
    return np.concatenate([a.astype(np.float64) for a in arrays], axis=-1)


def _layers(run: _Run, passes: int, seconds: float, interrupted: bool) -> tuple[PassResult, dict]:
    """The accumulated passes as ``render_layers`` returns them (first layer's result, all layers)."""
    from ..render import _split_layers

    mean, stderr = run.acc.result()
    layers = _split_layers(mean, run.names, run.widths)  # in render_layers's order: the means, then the errors
    if stderr is not None:
        layers.update(_split_layers(stderr, run.names, run.widths, "_stderr"))
    first = run.names[0]
    res = PassResult(layers[first], layers.get(first + "_stderr"), run.acc.n, passes, run.spp_done, seconds,
                     interrupted)
    res.extra["quantities"] = list(run.names)
    return res, layers


def render_layers_on(runner, bundle: SceneBundle, blobs: dict[str, bytes], params: dict[str, str], variant: str,
                     quantities: list[str], spp: int, passes: int, seed: int, lanes: int, photometric: bool = False,
                     depth: int | None = None, progress=None, chunk=None, sampler: str | None = None, tails=None,
                     bar: bool = False, desc: str = "render") -> tuple[PassResult, dict]:
    """:func:`steradian.render.render_layers` with each pass a task of ``runner`` (a
    :class:`~steradian.distributed.cluster.Cluster`, or :func:`local_runner` of any executor).

    ``lanes``: the film's pixels (``render.film_pixels`` of the client's load), which decide the
    launches as locally; ``chunk``: the launch split (``render_layers``'s); ``sampler``: the sampler
    each worker swaps in for the scene's (``render --sampler-type``; None: the scene's own);
    ``tails``: given every pass image as it arrives (:class:`steradian.reliability.TailStatistics`,
    as ``render_passes`` gives it). ``progress(done_passes, passes, spp_done)`` is called as passes
    finish; ``bar``: a progress bar in spp (as the local run's). Ctrl-C cancels the passes still
    queued or running (on the cluster) and returns the finished ones marked interrupted (none
    finished: the interrupt propagates); a lost cluster raises :class:`ClusterLost` with them.
    """
    from ..render import render_layer_names

    names = render_layer_names(quantities, photometric)
    shipped = runner.ship(blobs)
    jobs = [PassJob(bundle, tuple(sorted(params.items())), variant, tuple(quantities), photometric, depth, launches,
                    sampler) for launches in pass_launches(spp, passes, seed, lanes, chunk)]
    run = _Run(MergingAccumulator(), names)

    def stack(layers):
        image = _stack(run, layers)
        if tails is not None:
            tails.add(image)
        return image

    merged = merge_passes(runner, [(render_pass, (job, shipped), job.spp) for job in jobs], stack, progress,
                          spp if bar else None, desc)
    run.acc, run.spp_done = merged.acc, merged.spp_done
    if merged.lost is not None:
        partial = _layers(run, passes, merged.seconds, True) if run.acc.n else None
        if partial is not None:
            partial[0].extra["layers"] = partial[1]
        raise ClusterLost(merged.lost, partial[0] if partial else None)
    return _layers(run, passes, merged.seconds, merged.interrupted)


@dataclass
class Merged:
    """What :func:`merge_passes` returns: the merged passes, their spp, whether Ctrl-C cut the run
    short, and ``lost``: the one line saying the cluster went away (None: it did not)."""

    acc: MergingAccumulator
    spp_done: int
    seconds: float
    interrupted: bool = False
    lost: str | None = None
    #: with ``groups``: each group's passes merged by themselves, ``{group: (accumulator, spp_done)}``
    by_group: dict = field(default_factory=dict)


def merge_passes(runner, tasks: list, stack=np.asarray, progress=None, bar_spp: int | None = None,
                 desc: str = "passes", groups: list | None = None) -> Merged:
    """Run ``tasks`` (``[(function, args, spp)]``, one per pass, each a pure function of its
    arguments) on ``runner`` and merge their results as they arrive: ``stack(result)`` is the pass
    image, weighted by its spp in the mean (as :class:`steradian.render.Accumulator`). The one pass
    loop of a render and a measurement on a cluster.

    ``progress(done, passes, spp_done)`` as each pass arrives; ``bar_spp``: show a progress bar of
    that many spp. Ctrl-C: the unfinished tasks are cancelled (on the cluster); with a pass finished
    the result is marked interrupted and the interrupt handled (as ``render_passes``), else it
    propagates. A lost cluster: ``lost`` says so, with the passes that finished.

    ``groups``: task i's group (several measurements' passes run at once, ``measure irradiance
    --grid``); each group is also merged by itself into ``Merged.by_group``.
    """
    from .. import outputs
    from ..render import _NoBar, _progress_bar

    merged, t0 = Merged(MergingAccumulator(), 0, 0.0), time.perf_counter()
    bar = _progress_bar(bar_spp, desc) if bar_spp else _NoBar()
    keys = groups if groups is not None else [None] * len(tasks)
    pending = {runner.executor.submit(fn, *args): (n, g) for (fn, args, n), g in zip(tasks, keys)}

    def arrived(n: int) -> None:
        bar.update(n)
        if progress is not None:
            progress(merged.acc.n, len(tasks), merged.spp_done)

    try:
        _collect(runner, pending, merged, stack, arrived)
    except KeyboardInterrupt:
        runner.cancel(pending)
        if merged.acc.n == 0:
            raise
        merged.interrupted = True
        outputs.interrupt_handled()  # the passes done are the result, marked as interrupted
    except Exception as e:
        lost = str(e) if isinstance(e, _Lost) else runner.failure(e)
        runner.cancel(pending)
        if lost is None:
            raise
        merged.lost, merged.interrupted = lost, True
    finally:
        bar.close()
    merged.seconds = time.perf_counter() - t0
    return merged


def _collect(runner, pending: dict, merged: Merged, stack, arrived) -> None:
    """Merge each finished pass into ``merged`` (and forget it); check the cluster while none finishes."""
    while pending:
        done, _ = cf.wait(pending, timeout=POLL_SECONDS, return_when=cf.FIRST_COMPLETED)
        if not done:
            message = runner.health()
            if message is not None:
                raise _Lost(message)
            continue
        for fut in done:
            n, g = pending.pop(fut)
            one = Accumulator()  # a pass is a one-element summary, merged as it arrives
            one.add(stack(fut.result()), n)
            merged.acc.merge(one)
            merged.spp_done += n
            if g is not None:
                acc, spp = merged.by_group.get(g, (MergingAccumulator(), 0))
                acc.merge(one)
                merged.by_group[g] = (acc, spp + n)
            arrived(n)


class _Lost(Exception):
    """Raised by :func:`_collect` when the runner reports the cluster gone (its text: the message)."""


class _LocalRunner:
    """A runner over any ``concurrent.futures`` executor: files travel as they are, nothing is lost."""

    def __init__(self, executor: cf.Executor):
        self.executor = executor

    def ship(self, blobs: dict[str, bytes]) -> dict[str, bytes]:
        return blobs

    def health(self) -> str | None:
        return None

    def failure(self, exc: BaseException) -> str | None:
        return None

    def cancel(self, futures) -> None:
        for f in futures:
            f.cancel()


def local_runner(executor: cf.Executor) -> _LocalRunner:
    """:func:`render_layers_on`'s runner for a plain executor (a process pool; tests)."""
    return _LocalRunner(executor)

