"""Measuring the atlas's cells through Mitsuba: one cell (:func:`run_cell`, in the current variant)
and a sweep of cells over workers (:func:`run_sweep`, through :func:`steradian.compare.sweep.run_cells`).

:func:`run_cell` is the cell function of the sweep: module-level and a pure function of the
cell (its parameters and seed), so any executor's workers can run it once their variant is set
(:func:`steradian.compare.sweep.init_worker`).
"""

from __future__ import annotations

import time
from dataclasses import asdict

from .. import sweep
from .bsdf import measure_bsdf
from .grid import cost
from .lights import LIGHTS

__all__ = ["run_cell", "run_sweep"]


def run_cell(cell) -> dict:
    """Measure one cell (in the current Mitsuba variant); a dict of plain numbers and strings."""
    t0 = time.perf_counter()
    out = measure_bsdf(cell) if cell.kind == "bsdf" else LIGHTS[cell.light].measure(cell)
    base = {"kind": cell.kind, **{k: v for k, v in asdict(cell).items() if k != "params"},
            "params": dict(cell.params)}
    return {**base, **out, "seconds": time.perf_counter() - t0}


def run_sweep(cells: list, variant: str = "llvm_ad_rgb", workers: int | None = None, progress=None,
              executor=None) -> list[dict]:
    """Run ``cells`` over ``workers`` spawned processes set to ``variant`` (default: every core), or
    on ``executor`` (its workers set up by its maker with ``sweep.init_worker(variant)``; ``workers``:
    how many cells it runs at once); results in cell order. ``progress(done, total, result)`` is
    called as cells finish. The cells travel in guided groups (``sweep.group_cells``): most of the
    atlas's cells take under a tenth of a second, about 20-25 times the 3.4-3.7 ms a Dask task cost on two cores
    (docs/distributed.md)."""
    if executor is not None:
        return sweep.run_cells(cells, run_cell, executor=executor, workers=workers, cost=cost, progress=progress,
                               grouped=True)
    return sweep.run_cells(cells, run_cell, workers=workers, initializer=sweep.init_worker, initargs=(variant,),
                           cost=cost, progress=progress, grouped=True)
