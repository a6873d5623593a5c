"""Render time of steradian's ``phong`` and ``blinn`` against Mitsuba's ``roughplastic``.

Usage::

    .venv/bin/python benchmarks/bench_bsdf.py [--res 256] [--spp 16] [--repeats 11] [--warm-cache]

The sphere scene of ``_timing.py`` with the sphere's BSDF swapped:
``roughplastic`` (C++, alpha 0.2, the baseline), ``phong`` and ``blinn``
(Python/Dr.Jit, exponent 30, traced into the same megakernel), at equal
resolution and spp, in ``llvm_ad_rgb``, all in this one process. What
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
        _timing.isolate_kernel_cache("bench-bsdf-")

    import drjit as dr

    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")
    diffuse = {"type": "rgb", "value": [0.5, 0.2, 0.2]}
    bsdfs = {
        "roughplastic": {"type": "roughplastic", "alpha": 0.2, "diffuse_reflectance": diffuse},
        "phong": {"type": "phong", "exponent": 30.0, "diffuse_reflectance": diffuse},
        "blinn": {"type": "blinn", "exponent": 30.0, "diffuse_reflectance": diffuse},
    }
    results = _timing.time_bsdfs(mi, bsdfs, args.res, args.spp, args.repeats)
    print(f"bench_bsdf: {args.res}x{args.res}, {args.spp} spp, {args.repeats} repeats, path max_depth 4, "
          f"llvm_ad_rgb, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, mitsuba {mi.__version__}, "
          f"drjit {dr.__version__}, {'warm' if args.warm_cache else 'empty'} kernel cache")
    worst = _timing.print_table(results, {"phong": "roughplastic", "blinn": "roughplastic"}, width=14)
    print(f"run-time target <= {TARGET:.2f}x roughplastic (fastest run): "
          f"{'met' if worst <= TARGET else 'NOT met'} (worst {worst:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
