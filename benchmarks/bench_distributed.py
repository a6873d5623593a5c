"""Dask scaling: the quick atlas and a 64-pass render on 1, 2 and 4 local single-threaded Dask workers,
against the local runs of the same work in the same run, and the per-task overhead.

Usage::

    .venv/bin/python benchmarks/bench_distributed.py [--cells N] [--workers 1,2,4] [--json PATH]

- atlas: the quick grid's cells (``compare.stability.all_cells("quick")``; ``--cells N`` takes N of
  them evenly spaced, for a shorter run) through the local process pool (``stability.run_sweep`` with
  1 and 2 processes: today's ``steradian stability --workers``) and through ``Cluster.executor`` of a
  ``local:N`` cluster (Dask's LocalCluster of N single-threaded worker processes), costly cells first
  as the pool orders them;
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


def _atlas_on(cluster, cells) -> float:
    from steradian.compare import stability

    t0 = time.perf_counter()
    stability.run_sweep(cells, executor=cluster.executor)  # the atlas's own sweep (compare.sweep.run_cells)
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


def _cluster_rows(n: int, cells) -> dict:
    from steradian.distributed import scheduler_spec
    from steradian.distributed.cluster import connect

    t0 = time.perf_counter()
    with connect(scheduler_spec(f"local:{n}"), VARIANT) as cluster:
        cluster.client.wait_for_workers(n)
        list(cluster.executor.map(_noop, range(n)))  # every worker set up and answering
        start = time.perf_counter() - t0
        row = {"workers": n, "start_s": start, "atlas_s": _atlas_on(cluster, cells), "render_s": _render_on(cluster)}
        if n == 1:
            row.update(_overhead(cluster))
    return row


def _local_rows(cells) -> dict:
    from steradian.compare import stability

    out = {}
    for n in (1, 2):
        t0 = time.perf_counter()
        stability.run_sweep(cells, VARIANT, workers=n)
        out[f"pool{n}_atlas_s"] = time.perf_counter() - t0  # includes the pool's spawn: its start-up is part of it
    out["render_local_s"] = _render_local()
    return out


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
    parser.add_argument("--json", type=Path, default=ROOT / "out" / "bench_distributed" / "results.json")
    args = parser.parse_args(argv)
    import steradian

    steradian.set_variant(VARIANT)
    cells = _cells(args.cells)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    local = _local_rows(cells)
    rows = [_cluster_rows(int(n), cells) for n in args.workers.split(",")]
    one = next((r for r in rows if r["workers"] == 1), None)
    print(f"{len(cells)} atlas cells; render {RENDER}; {os.cpu_count()} CPU threads; load average {load0:.1f} at the "
          f"start, {os.getloadavg()[0]:.1f} at the end; {time.perf_counter() - t0:.0f} s in all")
    print(_table(local, rows))
    if one is not None:
        print(f"per-task overhead (1 worker, a task that renders nothing): {one['latency_ms']:.1f} ms round trip one at "
              f"a time, {one['throughput_ms']:.2f} ms per task with 500 queued")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"cells": len(cells), "local": local, "dask": rows, "load_start": load0,
                                     "load_end": os.getloadavg()[0]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
