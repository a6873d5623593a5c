"""What a Dask worker costs the atlas's cells, against a local pool process, and where the CPU goes.

Usage::

    .venv/bin/python benchmarks/bench_dask_worker.py [--cells N]

- cell time: N quick-atlas cells (default 120, evenly spaced) through one local pool process and
  through one ``local:1`` Dask worker started three ways: with Dask's defaults (the nanny's
  ``MALLOC_TRIM_THRESHOLD_=65536`` and the worker's statistical profiler), without the trim
  threshold, and with ``steradian.distributed.cluster.WORKER_CONFIG`` (neither). Reported: the wall
  time of the sweep and the sum of the cells' own ``seconds`` (measured inside each cell, so the
  transport is left out);
- CPU shares: the same cells on ``local:2``, with the CPU time (``resource.getrusage``) of each
  worker and of this process, which holds LocalCluster's scheduler.

Each figure is one run on a machine that may be shared (the load average is printed); compare
figures within one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

import bench_distributed  # noqa: E402  (its _cells: the quick grid evenly thinned)

VARIANT = "llvm_ad_rgb"


def _cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _cell_seconds(results) -> float:
    return sum(r["seconds"] for r in results if isinstance(r.get("seconds"), (int, float)))


def _on_dask(cells, workers: int, config: dict) -> tuple[float, float, float, dict]:
    from steradian.compare import stability
    from steradian.distributed import cluster as cluster_module
    from steradian.distributed import scheduler_spec

    kept = cluster_module.WORKER_CONFIG
    cluster_module.WORKER_CONFIG = config  # the settings local:N starts its workers with
    try:
        with cluster_module.connect(scheduler_spec(f"local:{workers}"), VARIANT) as cluster:
            cluster.client.wait_for_workers(workers)
            list(cluster.executor.map(bench_distributed._noop, range(workers)))  # set up and answering
            here0, there0 = _cpu(), cluster.client.run(_cpu)
            t0 = time.perf_counter()
            results = stability.run_sweep(cells, executor=cluster.executor)
            wall = time.perf_counter() - t0
            here, there = _cpu() - here0, cluster.client.run(_cpu)
            return wall, _cell_seconds(results), here, {w: there[w] - there0[w] for w in there}
    finally:
        cluster_module.WORKER_CONFIG = kept


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=120, help="quick-atlas cells (default 120)")
    args = parser.parse_args(argv)
    import steradian
    from steradian.compare import stability
    from steradian.distributed.cluster import WORKER_CONFIG

    steradian.set_variant(VARIANT)
    cells = bench_distributed._cells(args.cells)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    results = stability.run_sweep(cells, VARIANT, workers=1)
    rows = [("local pool, 1 process (wall includes its spawn)", time.perf_counter() - t0, _cell_seconds(results))]
    trim = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"
    for label, config in (("Dask local:1, Dask's defaults", {}),
                          ("Dask local:1, no malloc trim threshold", {trim: None}),
                          ("Dask local:1, WORKER_CONFIG", WORKER_CONFIG)):
        wall, seconds, _, _ = _on_dask(cells, 1, config)
        rows.append((label, wall, seconds))
    wall, _, here, workers = _on_dask(cells, 2, WORKER_CONFIG)
    print(f"{len(cells)} quick-atlas cells; {os.cpu_count()} CPU threads; load average {load0:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end")
    print("| run | wall s | cells' own seconds |\n|---|---:|---:|")
    for label, w, s in rows:
        print(f"| {label} | {w:.2f} | {s:.2f} |")
    shares = ", ".join(f"{v:.2f}" for v in workers.values())
    print(f"\nlocal:2 with WORKER_CONFIG: {wall:.2f} s wall; CPU s: workers {shares}; this process (client and "
          f"LocalCluster's scheduler) {here:.2f}; {sum(workers.values()) + here:.1f} of "
          f"{wall * (os.cpu_count() or 1):.1f} core-seconds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
