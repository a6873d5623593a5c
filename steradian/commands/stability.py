"""``steradian stability [--quick] [-o DIR] [--variant V] [--seed S] [--doc PAGE]``: the stability atlas.

Sweeps every BSDF over exponent or roughness x incidence angle and every light over its
failure regimes (:mod:`steradian.compare.stability`), and writes DIR/index.html,
DIR/stability.md and DIR/results.json (and, with ``--doc``, the generated part of a Markdown
page such as docs/stability.md). Exit 0 when the sweep ran (symptoms are
findings, not errors), 1 when a negative control failed to fail (the checks are blind).
"""

from __future__ import annotations

import datetime
import os
import shlex
import sys
import time
from pathlib import Path

from .cluster import add_scheduler_arg, cluster_line, open_cluster
from .options import add_workers_arg, check_workers

__all__ = ["EXIT_BLIND", "register", "run_stability"]

EXIT_BLIND = 1


def register(sub) -> None:
    p = sub.add_parser("stability", help="map where each BSDF and light fails; writes a report",
                       description="Measure every BSDF (chi-square, pdf integral, albedo, reciprocity, NaN/Inf) "
                                   "over exponent or roughness x incidence, and the lights (Warn spot flux, "
                                   "point light as r -> 0, area light shrinking to a point); write "
                                   "DIR/index.html, DIR/stability.md and DIR/results.json.")
    p.add_argument("--quick", action="store_true", help="the quick grid (under 5 minutes on 2 cores)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/stability"), help="report folder (out/stability)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("--seed", type=int, default=0, help="base seed; each cell derives its own (default 0)")
    add_workers_arg(p, "one per core")
    p.add_argument("--no-progress", action="store_true", help="no progress line")
    add_scheduler_arg(p)
    p.add_argument("--doc", type=Path, default=None,
                   help="also rewrite the generated part of this Markdown page (between its two "
                        "'steradian stability' marks, e.g. docs/stability.md)")
    p.set_defaults(func=run_stability)


def run_stability(args) -> int:
    # Imported here: every command builds this parser.
    from .. import backend
    from ..compare import stability

    if args.seed < 0:
        raise stability.StabilityError(f"--seed {args.seed}: must be >= 0")
    check_workers(args.workers)
    if args.output.exists() and not args.output.is_dir():
        raise stability.StabilityError(f"-o {args.output}: exists and is not a folder")
    variant = args.variant or backend.DEFAULT_VARIANT
    # The cells evaluate thousands of directions per call (JIT arrays) and read one RGB or mono
    # channel; spectral variants would need the wavelengths of every interaction set.
    if not (variant.startswith(("llvm_", "cuda_")) and variant.endswith(("_rgb", "_mono"))):
        raise stability.StabilityError(f"--variant {variant!r}: the sweep runs in a JIT RGB or mono variant "
                                       "(llvm_ad_rgb, llvm_ad_mono, cuda_ad_rgb, cuda_ad_mono)")
    if variant.startswith("llvm_"):
        backend.check_llvm()  # before Dr.Jit is imported (steradian/backend.py)
    if variant not in backend.available_variants():
        raise stability.StabilityError(f"--variant {variant!r}: available: {', '.join(backend.available_variants())}")
    if args.doc is not None:
        stability.check_doc(args.doc)  # before the sweep: a page without the marks is refused at once
    mode = "quick" if args.quick else "full"
    cells = stability.all_cells(mode, args.seed)
    load_before = os.getloadavg()
    t0 = time.perf_counter()

    def progress(done, total, result):
        if not args.no_progress:
            print(f"\r{done}/{total} cells ({time.perf_counter() - t0:.0f} s)", end="", file=sys.stderr, flush=True)

    with open_cluster(args, variant) as cluster:  # --scheduler: the cells as Dask tasks (docs/distributed.md)
        workers = cluster.header()["worker_threads"] if cluster is not None else args.workers
        results = stability.run_sweep(cells, variant, workers, progress,
                                      executor=cluster.executor if cluster is not None else None)
        ran_on = cluster.header() if cluster is not None else None
    if not args.no_progress:
        print(file=sys.stderr)
    bounds = stability.judge(results)
    meta = {"command": "steradian " + " ".join(shlex.quote(a) for a in sys.argv[1:]), "mode": mode,
            "variant": variant, "seed": args.seed, "seconds": time.perf_counter() - t0,
            "machine": stability.machine() + stability.load_note(load_before, os.getloadavg(),
                                                                 time.perf_counter() - t0),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "versions": backend.versions(), **({"cluster": ran_on} if ran_on is not None else {})}
    out = stability.write_outputs(results, args.output, meta, bounds)
    if args.doc is not None:
        stability.update_doc(args.doc, stability.doc_block(results, meta, bounds))
    for row in stability.findings(results):
        print(" | ".join(row))
    blind = [r["method"] for r in results if r["method"].startswith("control") and "chi2" not in r.get("flags", [])]
    print(f"{len(results)} cells, {sum(1 for r in results if r.get('flags'))} with a symptom, "
          f"{meta['seconds']:.0f} s; wrote {out['html']}, {out['markdown']}, {out['json']}")
    if ran_on is not None:
        print(cluster_line(ran_on))
    if blind:
        print(f"steradian: error: negative controls passed (the chi-square check is blind): {', '.join(blind)}",
              file=sys.stderr)
        return EXIT_BLIND
    return 0
