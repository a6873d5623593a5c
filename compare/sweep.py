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

__all__ = ["IN_PROCESS", "executor_for", "init_worker", "run_cells"]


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
              cost: Callable | None = None, progress: Callable | None = None) -> list:
    """``[cell_function(c) for c in cells]``, computed by ``executor`` (default: a local pool of
    ``workers`` spawned processes, every core by default, each set up by ``initializer(*initargs)``).

    ``cost(cell)``: a relative cost; the costly cells are submitted first, so that the last to finish
    are short. ``progress(done, total, result)`` is called in this process as each cell finishes.
    A cell function's exception is raised here (the remaining cells are cancelled).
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
    if executor is not None:
        return _collect(executor, cells, order, cell_function, progress)
    with _pool(max(1, min(workers or os.cpu_count() or 1, len(cells))), initializer, initargs) as pool:
        return _collect(pool, cells, order, cell_function, progress)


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


def _collect(executor: cf.Executor, cells: list, order, cell_function: Callable, progress) -> list:
    """Submit ``cells`` in ``order``; their results in cell order."""
    results: list = [None] * len(cells)
    futures = {executor.submit(cell_function, cells[i]): i for i in order}
    try:
        for done, fut in enumerate(cf.as_completed(futures), 1):
            i = futures[fut]
            results[i] = fut.result()
            if progress is not None:
                progress(done, len(cells), results[i])
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    return results
