"""The one sweep runner of the studies: many cells, one cell function, any executor.

A study that measures many independent *cells* (the stability atlas's grid points; later the
validation cases, the shading study's renders, a fit's parameter points) writes

- its cells as picklable values, each a pure function of (parameters, seed): a frozen
  dataclass carrying its own seed, never a handle to a loaded scene or a random state;
- one module-level ``cell_function(cell) -> result`` (picklable by name, so that another
  process or machine can import and call it), returning plain data (dicts of numbers and
  strings) that the parent judges;

and calls :func:`run_cells`. The results come back in cell order, whatever the order of
completion, so that a sweep is reproducible on any number of workers.

Executors. With no ``executor`` the cells run in a local pool of spawned processes
(``concurrent.futures.ProcessPoolExecutor``; spawned, not forked: a forked Dr.Jit/LLVM runtime
is not safe), each set up once by ``initializer(*initargs)``; for Mitsuba work that is
:func:`init_worker` (one variant and one Dr.Jit thread per worker, so that N workers use N cores
rather than N x N threads). Any other ``concurrent.futures.Executor`` can be passed, e.g. a
distributed cluster's (Dask's ``Client.get_executor()``): its workers are set up by whoever made
it (for Dask, ``client.run(sweep.init_worker, variant)`` or a worker plugin), so ``initializer``
is refused with an executor rather than silently not run. The runner itself knows nothing
of any cluster. :data:`IN_PROCESS` runs the cells here, one after another in cell order (the
studies' default: no pickling, this process's variant and threads).

:func:`executor_for` is the choice a Mitsuba study makes from its ``workers`` / ``executor``
arguments: the executor given; else a local pool of ``workers`` processes set up by
:func:`init_worker`; else :data:`IN_PROCESS`.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

__all__ = ["IN_PROCESS", "executor_for", "group_cells", "init_worker", "run_cells"]

#: Guided grouping's factor: each group holds 1 / (GROUP_FACTOR x workers) of the cost still to be
#: submitted, so the first groups are large and the last ones single cells (see :func:`group_cells`).
GROUP_FACTOR = 4


class _InProcess:
    """The executor that is this process: the cells are called here, one after another, in cell order."""

    def __repr__(self) -> str:
        return "IN_PROCESS"


#: ``run_cells(..., executor=IN_PROCESS)``: each cell computed in this process, in cell order (``cost``
#: does not reorder them), ``progress`` called after each; a cell's exception stops the sweep at once.
IN_PROCESS = _InProcess()


def init_worker(variant: str) -> None:
    """Set up a worker for Mitsuba cells: set ``variant`` (with steradian's plugins) and, in an
    LLVM variant, one Dr.Jit thread, so that the workers, not Dr.Jit's pool, spread the cells; a
    cell's warnings are one line, as the command line prints them."""
    import warnings

    from steradian.distributed.worker import ensure_worker
    from steradian.errors import warning_line

    warnings.formatwarning = warning_line
    ensure_worker(variant, threads=1)  # the one worker set-up, a Dask worker's too


def run_cells(cells: Sequence, cell_function: Callable, *, executor: cf.Executor | None = None,
              workers: int | None = None, initializer: Callable | None = None, initargs: tuple = (),
              cost: Callable | None = None, progress: Callable | None = None, grouped: bool = False) -> list:
    """``[cell_function(c) for c in cells]``, computed by ``executor`` (default: a local pool of
    ``workers`` spawned processes, every core by default, each set up by ``initializer(*initargs)``).

    ``cost(cell)``: a relative cost; the costly cells are submitted first, so that the last to finish
    are short. ``progress(done, total, result)`` is called in this process as each cell finishes
    (with ``grouped``, as each group finishes, once per cell of it).
    ``grouped``: send the cells as fewer tasks, groups of decreasing cost sized for ``workers``
    parallel workers (:func:`group_cells`; with an ``executor``, ``workers`` is how many tasks it runs
    at once), so that a sweep of many short cells pays a task's fixed cost (a Dask scheduler's
    round trip) per group, not per cell; the results are the same. A cell function's exception is
    raised here (the remaining cells are cancelled).
    """
    cells = list(cells)
    if executor is not None and initializer is not None:
        raise ValueError("run_cells: an executor passed in has its workers set up by whoever made it; "
                         "initializer applies to the default process pool only")
    if workers is not None and workers < 1:
        raise ValueError(f"run_cells: workers {workers}: must be at least 1")
    if not cells:
        return []
    order = sorted(range(len(cells)), key=lambda i: -cost(cells[i])) if cost is not None else range(len(cells))
    if executor is IN_PROCESS:
        return _here(cells, cell_function, progress)
    parallel = max(1, min(workers or os.cpu_count() or 1, len(cells)))
    groups = (group_cells([cost(cells[i]) if cost is not None else 1.0 for i in order], parallel) if grouped
              else [[k] for k in range(len(order))])
    tasks = [[order[k] for k in group] for group in groups]
    if executor is not None:
        return _collect(executor, cells, tasks, cell_function, progress)
    with _pool(parallel, initializer, initargs) as pool:
        return _collect(pool, cells, tasks, cell_function, progress)


def group_cells(costs: Sequence[float], workers: int, factor: float = GROUP_FACTOR) -> list[list[int]]:
    """Positions 0..n-1 of cells already in submission order (costly first) split into consecutive
    groups by guided self-scheduling [PolychronopoulosKuck1987] with the smaller fraction of factoring
    [HummelSchonbergFlynn1992]: each group takes cells until it holds 1 / (``factor`` x ``workers``)
    of the cost not yet grouped (at least one cell). The groups shrink geometrically, so a sweep of
    n cells becomes about ``factor`` x ``workers`` x ln(n / (``factor`` x ``workers``)) tasks while
    the last groups, one cell each, keep the end of the sweep short on every worker. ``costs``: the
    cells' relative costs (>= 0; all equal when the sweep has no cost estimate)."""
    if workers < 1 or factor <= 0:
        raise ValueError(f"group_cells: workers {workers}, factor {factor}: workers >= 1 and factor > 0")
    left = float(sum(costs))
    groups: list[list[int]] = []
    group: list[int] = []
    held = 0.0
    for k, c in enumerate(costs):
        group.append(k)
        held += c
        if held >= left / (factor * workers):
            groups.append(group)
            left -= held
            group, held = [], 0.0
    if group:
        groups.append(group)
    return groups


@contextmanager
def executor_for(variant: str, workers: int | None = None, executor: cf.Executor | None = None
                 ) -> Iterator[cf.Executor | _InProcess]:
    """The executor of a Mitsuba sweep: ``executor`` as given (its maker set its workers up); else, with
    ``workers``, a local pool of that many spawned processes each set up by :func:`init_worker`
    (``variant``), shut down on leaving; else :data:`IN_PROCESS` (this process, already in its variant).
    One pool may serve several :func:`run_cells` calls (a study's cases, then its studies)."""
    if executor is not None:
        yield executor
    elif workers is None:
        yield IN_PROCESS
    else:
        if workers < 1:
            raise ValueError(f"executor_for: workers {workers}: must be at least 1")
        with _pool(workers, init_worker, (variant,)) as pool:
            yield pool


def _pool(workers: int, initializer: Callable | None, initargs: tuple) -> cf.ProcessPoolExecutor:
    """The local pool: ``workers`` spawned processes (a forked Dr.Jit/LLVM runtime is not safe)."""
    return cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=initializer, initargs=initargs)


def _here(cells: list, cell_function: Callable, progress) -> list:
    """The cells computed in this process, in cell order."""
    results = []
    for cell in cells:
        results.append(cell_function(cell))
        if progress is not None:
            progress(len(results), len(cells), results[-1])
    return results


def _cell_group(cell_function: Callable, cells: list) -> list:
    """A group of cells as one task (module-level: picklable by name)."""
    return [cell_function(c) for c in cells]


def _collect(executor: cf.Executor, cells: list, tasks: list[list[int]], cell_function: Callable, progress) -> list:
    """Submit ``tasks`` (lists of cell indices, in submission order): one cell alone as
    ``cell_function(cell)``, several as one group task; their results in cell order."""
    results: list = [None] * len(cells)
    futures = {(executor.submit(cell_function, cells[t[0]]) if len(t) == 1
                else executor.submit(_cell_group, cell_function, [cells[i] for i in t])): t for t in tasks}
    done = 0
    try:
        for fut in cf.as_completed(futures):
            task = futures[fut]
            out = fut.result()
            for i, r in zip(task, [out] if len(task) == 1 else out):
                results[i] = r
                done += 1
                if progress is not None:
                    progress(done, len(cells), r)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    return results
