"""What a Dask worker costs the atlas's cells, against a local pool process, and where the CPU goes.

Usage::

    .venv/bin/python benchmarks/bench_dask_worker.py [--cells N] [--repeat R]

- cell time: N quick-atlas cells (default 120, evenly spaced), for each of four worker settings (Dask's
  defaults: the nanny's ``MALLOC_TRIM_THRESHOLD_=65536`` and the worker's statistical profiler; without
  the profiler; without the trim threshold; ``steradian.distributed.cluster.WORKER_CONFIG``, neither),
  through one warm local pool process and one warm ``local:1`` Dask worker, alternating ``--repeat``
  times (default 3) so that the machine's drift over minutes falls on both alike. Reported: each
  repetition's ratio of the cells' own ``seconds`` (measured inside each cell, so the transport is
  left out), Dask over pool;
- CPU shares: the same cells on ``local:2``, with the CPU time (``resource.getrusage``) of each
  worker and of this process, which holds LocalCluster's scheduler.

Each figure is one run on a machine that may be shared (the load average is printed); compare
figures within one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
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


def _started(workers: int, config: dict):
    """A ``local:workers`` cluster whose workers start with the Dask ``config``, answering."""
    from steradian.distributed import scheduler_spec
    from steradian.distributed.cluster import connect

    cluster = connect(scheduler_spec(f"local:{workers}"), VARIANT, worker_config=config)
    cluster.client.wait_for_workers(workers)
    list(cluster.executor.map(bench_distributed._noop, range(workers)))
    return cluster


def _interleaved(cells, config: dict, repeat: int) -> list[float]:
    """Dask-over-pool ratios of the cells' own seconds, a warm pool process and a warm local:1 worker
    alternating ``repeat`` times."""
    from steradian.compare import stability, sweep

    ratios = []
    with sweep._pool(1, sweep.init_worker, (VARIANT,)) as pool, _started(1, config) as cluster:
        stability.run_sweep(cells, workers=1, executor=pool)  # warm: every kernel in each process's memory
        stability.run_sweep(cells, workers=1, executor=cluster.executor)
        for _ in range(repeat):
            here = _cell_seconds(stability.run_sweep(cells, workers=1, executor=pool))
            there = _cell_seconds(stability.run_sweep(cells, workers=1, executor=cluster.executor))
            ratios.append(there / here)
    return ratios


def _cpu_shares(cells) -> tuple[float, float, dict]:
    from steradian.compare import stability
    from steradian.distributed.cluster import WORKER_CONFIG

    with _started(2, WORKER_CONFIG) as cluster:
        here0, there0 = _cpu(), cluster.client.run(_cpu)
        t0 = time.perf_counter()
        stability.run_sweep(cells, workers=2, executor=cluster.executor)
        wall = time.perf_counter() - t0
        here, there = _cpu() - here0, cluster.client.run(_cpu)
        return wall, here, {w: there[w] - there0[w] for w in there}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=120, help="quick-atlas cells (default 120)")
    parser.add_argument("--repeat", type=int, default=3, help="alternations per setting (default 3)")
    args = parser.parse_args(argv)
    import steradian
    from steradian.distributed.cluster import WORKER_CONFIG

    steradian.set_variant(VARIANT)
    cells = bench_distributed._cells(args.cells)
    load0 = os.getloadavg()[0]
    trim = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"
    profile = "distributed.worker.profile.enabled"
    rows = [(label, _interleaved(cells, config, max(1, args.repeat)))
            for label, config in (("Dask's defaults", {}), ("without the profiler", {profile: False}),
                                  ("without the malloc trim threshold", {trim: None}),
                                  ("WORKER_CONFIG (neither)", WORKER_CONFIG))]
    wall, here, workers = _cpu_shares(cells)
    print(f"{len(cells)} quick-atlas cells; {os.cpu_count()} CPU threads; load average {load0:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end")
    print("| local:1 worker settings | Dask / pool, cells' own seconds, each repetition | median |\n|---|---|---:|")
    for label, ratios in rows:
        print(f"| {label} | {', '.join(f'{r:.2f}' for r in ratios)} | {statistics.median(ratios):.2f} |")
    shares = ", ".join(f"{v:.2f}" for v in workers.values())
    print(f"\nlocal:2 with WORKER_CONFIG: {wall:.2f} s wall; CPU s: workers {shares}; this process (client and "
          f"LocalCluster's scheduler) {here:.2f}; {sum(workers.values()) + here:.1f} of "
          f"{wall * (os.cpu_count() or 1):.1f} core-seconds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
