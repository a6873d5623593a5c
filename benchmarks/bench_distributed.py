"""Dask scaling: the quick atlas and a 64-pass render on 1, 2 and 4 local single-threaded Dask workers,
against the local runs of the same work in the same run, and the per-task overhead.

Usage::

    .venv/bin/python benchmarks/bench_distributed.py [--cells N] [--workers 1,2,4] [--repeat R] [--json PATH]

- atlas: the quick grid's cells (``compare.stability.all_cells("quick")``; ``--cells N`` takes N of
  them evenly spaced, for a shorter run) through the local process pool (``stability.run_sweep`` with
  1 and 2 processes: today's ``steradian stability --workers``) and through ``Cluster.executor`` of a
  ``local:N`` cluster (Dask's LocalCluster of N single-threaded worker processes), costly cells first
  in guided groups as the pool sends them;
- the goal's comparison, two workers against the pool of two, is repeated ``--repeat`` times (default
  3) with the runs interleaved (a fresh pool as the command spawns it; the same pool kept warm; the
  ``local:2`` cluster in groups; the same cluster one cell per task), because on a shared virtual
  machine one run of the same sweep varies by 10-30 % from one minute to the next: the ratios of
  each repetition and their median are reported;
- render: ``scenes/shading/sphere.xml`` at 64 x 64, 256 spp in 64 passes, locally
  (``render.render_layers`` in this process, Dr.Jit's threads over every core) and as 64 tasks
  (``steradian.distributed.passes.render_layers_on``);
- overhead: a task that renders nothing (returns its argument): the round trip of one task at a time
  (latency) and the time per task of 500 submitted at once (throughput), on the 1-worker cluster.

Every cluster is started and warmed (one task per worker) before its clock starts: start-up is
reported apart. Times are wall seconds of one run each on a machine that may be shared (the load
average is printed); speed-ups are ratios within this run. Efficiency of N workers: t(1 worker) /
(N t(N workers)).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

__all__ = ["main"]

SPHERE = ROOT / "scenes" / "shading" / "sphere.xml"
RENDER = {"params": {"res": "64"}, "spp": 256, "passes": 64, "seed": 0}
VARIANT = "llvm_ad_rgb"


def _noop(x):
    return x


def _cells(count: int | None) -> list:
    from steradian.compare import stability

    cells = stability.all_cells("quick", 0)
    if count is None or count >= len(cells):
        return cells
    step = len(cells) / count
    return [cells[int(i * step)] for i in range(count)]


def _atlas_on(executor, cells, workers: int, grouped: bool = True) -> float:
    from steradian.compare import stability, sweep
    from steradian.compare.stability.grid import cost

    t0 = time.perf_counter()
    if grouped:  # the atlas's own sweep (compare.sweep.run_cells, guided groups)
        stability.run_sweep(cells, workers=workers, executor=executor)
    else:  # the same cells, one task each
        sweep.run_cells(cells, stability.run_cell, executor=executor, workers=workers, cost=cost)
    return time.perf_counter() - t0


def _pool_fresh(cells, n: int) -> float:
    """The pool as ``steradian stability --workers n`` spawns it: its start-up is part of the time."""
    from steradian.compare import stability

    t0 = time.perf_counter()
    stability.run_sweep(cells, VARIANT, workers=n)
    return time.perf_counter() - t0


def _render_on(cluster) -> float:
    from steradian import render
    from steradian.distributed.passes import render_layers_on
    from steradian.distributed.shipping import bundle_scene

    scene = render.load_scene(SPHERE, RENDER["params"])
    w, h = render.film_pixels(scene.sensors()[0])
    bundle, blobs = bundle_scene(SPHERE, RENDER["params"])
    t0 = time.perf_counter()
    render_layers_on(cluster, bundle, blobs, RENDER["params"], VARIANT, ["radiance"], RENDER["spp"],
                     RENDER["passes"], RENDER["seed"], w * h)
    return time.perf_counter() - t0


def _render_local() -> float:
    from steradian import render

    scene = render.load_scene(SPHERE, RENDER["params"])
    render.render_layers(scene, ["radiance"], 4, 1, 0, progress=False)  # compile first, as the workers are warmed
    t0 = time.perf_counter()
    render.render_layers(scene, ["radiance"], RENDER["spp"], RENDER["passes"], RENDER["seed"], progress=False)
    return time.perf_counter() - t0


def _overhead(cluster) -> dict:
    t0 = time.perf_counter()
    for i in range(50):
        cluster.executor.submit(_noop, i).result()
    latency = (time.perf_counter() - t0) / 50
    t0 = time.perf_counter()
    futures = [cluster.executor.submit(_noop, i) for i in range(500)]
    for f in futures:
        f.result()
    return {"latency_ms": 1e3 * latency, "throughput_ms": 1e3 * (time.perf_counter() - t0) / 500}


def _started(n: int):
    """A ``local:n`` cluster, started, every worker set up and answering; and its start-up seconds."""
    from steradian.distributed import scheduler_spec
    from steradian.distributed.cluster import connect

    t0 = time.perf_counter()
    cluster = connect(scheduler_spec(f"local:{n}"), VARIANT)
    cluster.client.wait_for_workers(n)
    list(cluster.executor.map(_noop, range(n)))
    return cluster, time.perf_counter() - t0


def _cluster_row(n: int, cells) -> dict:
    cluster, start = _started(n)
    with cluster:
        row = {"workers": n, "start_s": start, "atlas_s": _atlas_on(cluster.executor, cells, n),
               "render_s": _render_on(cluster)}
        if n == 1:
            row.update(_overhead(cluster))
    return row


def _two_workers(cells, repeat: int) -> dict:
    """The goal's comparison, interleaved ``repeat`` times: a fresh pool of 2, a warm pool of 2, the
    warm ``local:2`` cluster in groups and one cell per task. Warm: one untimed sweep first."""
    from steradian.compare import sweep

    from steradian.compare import stability

    runs = {"pool_fresh": [], "pool_warm": [], "dask_grouped": [], "dask_per_cell": []}
    cluster, _ = _started(2)
    with cluster, sweep._pool(2, sweep.init_worker, (VARIANT,)) as pool:
        # the warm-up sweeps, compared: every cell's figures but its seconds, pool against cluster
        here = stability.run_sweep(cells, workers=2, executor=pool)
        there = stability.run_sweep(cells, workers=2, executor=cluster.executor)
        runs["cells_equal"] = sum(_figures(a) == _figures(b) for a, b in zip(here, there))
        for _ in range(repeat):
            runs["pool_fresh"].append(_pool_fresh(cells, 2))
            runs["pool_warm"].append(_atlas_on(pool, cells, 2))
            runs["dask_grouped"].append(_atlas_on(cluster.executor, cells, 2))
            runs["dask_per_cell"].append(_atlas_on(cluster.executor, cells, 2, grouped=False))
    return runs


def _figures(result: dict) -> str:
    """A cell's result without its timing, comparable across runs."""
    return json.dumps({k: v for k, v in result.items() if k != "seconds"}, sort_keys=True, default=str)


def _local_rows(cells) -> dict:
    return {"pool1_atlas_s": _pool_fresh(cells, 1), "pool2_atlas_s": _pool_fresh(cells, 2),
            "render_local_s": _render_local()}


def _ratios(runs: dict) -> str:
    """Each repetition's Dask-to-pool time ratios, and their medians."""
    import statistics

    lines = ["| repetition | pool of 2, fresh s | pool of 2, warm s | Dask local:2 grouped s | Dask local:2 one cell "
             "a task s | grouped / fresh pool | grouped / warm pool | one cell a task / warm pool |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    fresh, warm, grouped, per_cell = (runs[k] for k in ("pool_fresh", "pool_warm", "dask_grouped", "dask_per_cell"))
    for i, row in enumerate(zip(fresh, warm, grouped, per_cell), 1):
        f, w, g, c = row
        lines.append(f"| {i} | {f:.1f} | {w:.1f} | {g:.1f} | {c:.1f} | {g / f:.2f} | {g / w:.2f} | {c / w:.2f} |")
    med = statistics.median
    lines.append(f"| median | {med(fresh):.1f} | {med(warm):.1f} | {med(grouped):.1f} | {med(per_cell):.1f} | "
                 f"{med(g / f for g, f in zip(grouped, fresh)):.2f} | {med(g / w for g, w in zip(grouped, warm)):.2f} | "
                 f"{med(c / w for c, w in zip(per_cell, warm)):.2f} |")
    return "\n".join(lines)


def _table(local: dict, rows: list[dict]) -> str:
    one = next((r for r in rows if r["workers"] == 1), rows[0])
    lines = ["| run | atlas s | atlas vs pool of 2 | atlas efficiency | render s | render vs local | start s |",
             "|---|---:|---:|---:|---:|---:|---:|",
             f"| local pool, 1 process | {local['pool1_atlas_s']:.1f} | {local['pool2_atlas_s'] / local['pool1_atlas_s']:.2f} "
             f"| - | - | - | - |",
             f"| local pool, 2 processes / render in-process | {local['pool2_atlas_s']:.1f} | 1.00 | "
             f"{local['pool1_atlas_s'] / (2 * local['pool2_atlas_s']):.2f} | {local['render_local_s']:.2f} | 1.00 | - |"]
    for r in rows:
        eff = one["atlas_s"] / (r["workers"] * r["atlas_s"])
        lines.append(f"| Dask local:{r['workers']} | {r['atlas_s']:.1f} | {local['pool2_atlas_s'] / r['atlas_s']:.2f} | "
                     f"{eff:.2f} | {r['render_s']:.2f} | {local['render_local_s'] / r['render_s']:.2f} | {r['start_s']:.1f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=None, help="atlas cells (default: the whole quick grid)")
    parser.add_argument("--workers", default="1,2,4", help="worker counts of the Dask runs (default 1,2,4)")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of the two-worker comparison (default 3)")
    parser.add_argument("--json", type=Path, default=ROOT / "out" / "bench_distributed" / "results.json")
    args = parser.parse_args(argv)
    import steradian

    steradian.set_variant(VARIANT)
    cells = _cells(args.cells)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    local = _local_rows(cells)
    rows = [_cluster_row(int(n), cells) for n in args.workers.split(",")]
    two = _two_workers(cells, max(1, args.repeat))
    one = next((r for r in rows if r["workers"] == 1), None)
    print(f"{len(cells)} atlas cells; render {RENDER}; {os.cpu_count()} CPU threads; load average {load0:.1f} at the "
          f"start, {os.getloadavg()[0]:.1f} at the end; {time.perf_counter() - t0:.0f} s in all")
    print(_table(local, rows))
    print(f"\ntwo workers against the pool of two, {max(1, args.repeat)} interleaved repetitions:")
    print(_ratios(two))
    print(f"cells equal between the warm pool of 2 and local:2 (every figure but seconds): {two['cells_equal']} of "
          f"{len(cells)}")
    if one is not None:
        print(f"per-task overhead (1 worker, a task that renders nothing): {one['latency_ms']:.1f} ms round trip one at "
              f"a time, {one['throughput_ms']:.2f} ms per task with 500 queued")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"cells": len(cells), "local": local, "dask": rows, "two_workers": two, "load_start": load0,
                                     "load_end": os.getloadavg()[0]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
