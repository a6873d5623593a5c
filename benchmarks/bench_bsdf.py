"""Render time of steradian's ``phong`` and ``blinn`` against Mitsuba's ``roughplastic``.

Usage::

    .venv/bin/python benchmarks/bench_bsdf.py [--res 256] [--spp 16] [--repeats 5] [--warm-cache]

One scene (a sphere on a floor, one point light and a dim constant
environment, ``path`` integrator with max_depth 4), rendered with the
sphere's BSDF swapped: ``roughplastic`` (C++, the baseline), ``phong`` and
``blinn`` (Python/Dr.Jit, traced into the same megakernel), at equal
resolution and spp, in ``llvm_ad_rgb``, all in this one process.

Two times per BSDF, printed with their ratios to the baseline:

- compile: the first render's wall time minus the median warm render time
  (Python tracing + code generation + LLVM compilation), and the
  code-generation + LLVM time that ``dr.kernel_history`` reports for it;
- run: the median wall time of ``--repeats`` further renders, each ended by
  ``dr.eval`` and ``dr.sync_thread`` (launches are asynchronous).

Dr.Jit keeps compiled kernels in ``~/.drjit``; by default this script points
HOME at a fresh temporary folder first so that compile times are real
compilations, not disk-cache hits (``--warm-cache`` keeps the user's cache).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--warm-cache", action="store_true", help="keep Dr.Jit's disk kernel cache")
    args = ap.parse_args(argv)

    if not args.warm_cache:  # before drjit is imported: its cache folder comes from HOME
        os.environ["HOME"] = tempfile.mkdtemp(prefix="bench-bsdf-")

    import drjit as dr

    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")

    bsdfs = {
        "roughplastic": {"type": "roughplastic", "alpha": 0.2,
                         "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.2]}},
        "phong": {"type": "phong", "exponent": 30.0,
                  "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.2]}},
        "blinn": {"type": "blinn", "exponent": 30.0,
                  "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.2]}},
    }

    def scene(bsdf):
        return mi.load_dict({
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 4},
            "sensor": {"type": "perspective", "fov": 35,
                       "to_world": mi.ScalarTransform4f().look_at(origin=[0, 1.5, 5], target=[0, 0.8, 0], up=[0, 1, 0]),
                       "sampler": {"type": "independent", "sample_count": args.spp},
                       "film": {"type": "hdrfilm", "width": args.res, "height": args.res}},
            "sphere": {"type": "sphere", "center": [0, 1, 0], "radius": 1.0, "bsdf": bsdf},
            "floor": {"type": "rectangle", "bsdf": {"type": "diffuse"},
                      "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(10)},
            "light": {"type": "point", "position": [3, 5, 5], "intensity": 60.0},
            "env": {"type": "constant", "radiance": 0.05},
        })

    def render(s, seed):
        img = mi.render(s, spp=args.spp, seed=seed)
        dr.eval(img)
        dr.sync_thread()
        return img

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    results, scenes = {}, {}
    for name, bsdf in bsdfs.items():
        scenes[name] = s = scene(bsdf)
        dr.kernel_history()  # clear
        t0 = time.perf_counter()
        render(s, 0)
        first = time.perf_counter() - t0
        hist = dr.kernel_history([dr.KernelType.JIT])
        results[name] = dict(first=first, runs=[], kernels=len(hist),
                             jit_ms=sum(k.get("codegen_time", 0.0) + k.get("backend_time", 0.0) for k in hist),
                             hits=sum(1 for k in hist if k.get("cache_hit")))
    # Warm renders interleaved round-robin, so that drift of the machine's load
    # affects every BSDF alike.
    for i in range(args.repeats):
        for name, s in scenes.items():
            t0 = time.perf_counter()
            render(s, i + 1)
            results[name]["runs"].append(time.perf_counter() - t0)
    dr.kernel_history()
    for r in results.values():
        r["run"] = statistics.median(r["runs"])
        r["spread"] = max(r["runs"]) - min(r["runs"])
        r["compile"] = r["first"] - r["run"]

    base = results["roughplastic"]
    print(f"bench_bsdf: {args.res}x{args.res}, {args.spp} spp, path max_depth 4, llvm_ad_rgb, "
          f"{os.cpu_count()} CPUs, mitsuba {mi.__version__}, drjit {dr.__version__}, "
          f"{'warm' if args.warm_cache else 'empty'} kernel cache")
    print(f"{'bsdf':<14}{'compile s':>10}{'(jit ms)':>10}{'run s':>9}{'spread s':>10}"
          f"{'compile/base':>14}{'run/base':>10}")
    for name, r in results.items():
        print(f"{name:<14}{r['compile']:>10.3f}{r['jit_ms']:>10.1f}{r['run']:>9.3f}{r['spread']:>10.3f}"
              f"{r['compile'] / base['compile']:>14.2f}{r['run'] / base['run']:>10.2f}"
              + (f"  ({r['hits']}/{r['kernels']} kernels from cache)" if r["hits"] else ""))
    target = 1.10
    worst = max(results[n]["run"] / base["run"] for n in ("phong", "blinn"))
    print(f"run-time target <= {target:.2f}x roughplastic: {'met' if worst <= target else 'NOT met'} "
          f"(worst {worst:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
