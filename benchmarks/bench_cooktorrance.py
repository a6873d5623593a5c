"""Render time of steradian's ``cooktorrance`` against Mitsuba's ``roughconductor``.

Usage::

    .venv/bin/python benchmarks/bench_cooktorrance.py [--res 256] [--spp 16] [--repeats 11] [--warm-cache]

The sphere scene of ``_timing.py`` with the sphere's BSDF swapped between
the C++ ``roughconductor`` (the baseline) and the Python/Dr.Jit
``cooktorrance`` with the same model (Smith masking, measured gold
``material="Au"``, visible-normal sampling), for Beckmann and GGX at alpha
0.2, at equal resolution and spp, in ``llvm_ad_rgb``, in this one process.
Each ratio is against ``roughconductor`` with the same distribution. What
"compile", "min" and "median" mean is in ``_timing.py``.
"""

from __future__ import annotations

import argparse
import os
import sys

import _timing

TARGET = 1.10


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--warm-cache", action="store_true", help="keep Dr.Jit's disk kernel cache")
    args = ap.parse_args(argv)
    if not args.warm_cache:
        _timing.isolate_kernel_cache("bench-cooktorrance-")

    import drjit as dr

    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")
    model = {"alpha": 0.2, "material": "Au"}
    bsdfs, baseline_of = {}, {}
    for dist in ("beckmann", "ggx"):
        bsdfs[f"roughconductor/{dist}"] = {"type": "roughconductor", "distribution": dist, **model}
        bsdfs[f"cooktorrance/{dist}"] = {"type": "cooktorrance", "distribution": dist, **model}
        baseline_of[f"cooktorrance/{dist}"] = f"roughconductor/{dist}"
    results = _timing.time_bsdfs(mi, bsdfs, args.res, args.spp, args.repeats)
    print(f"bench_cooktorrance: {args.res}x{args.res}, {args.spp} spp, {args.repeats} repeats, path max_depth 4, "
          f"llvm_ad_rgb, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, mitsuba {mi.__version__}, "
          f"drjit {dr.__version__}, {'warm' if args.warm_cache else 'empty'} kernel cache")
    worst = _timing.print_table(results, baseline_of)
    print(f"run-time target <= {TARGET:.2f}x roughconductor (fastest run): "
          f"{'met' if worst <= TARGET else 'NOT met'} (worst {worst:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
