"""Render time of steradian's ``cooktorrance`` against Mitsuba's ``roughconductor``.

Usage::

    .venv/bin/python benchmarks/bench_cooktorrance.py [--res 256] [--spp 16] [--repeats 11] [--warm-cache]

One scene (a sphere on a diffuse floor, one point light and a dim constant
environment, ``path`` integrator with max_depth 4), rendered with the sphere's
BSDF swapped between the C++ ``roughconductor`` (the baseline) and the
Python/Dr.Jit ``cooktorrance`` with the same model (Smith masking, measured
gold ``material="Au"``, visible-normal sampling), for Beckmann and GGX at
alpha 0.2, at equal resolution and spp, in ``llvm_ad_rgb``, in this one
process.

Two times per BSDF, printed with their ratios to the baseline of the same
distribution:

- compile: the first render's wall time minus the median warm render time
  (Python tracing + code generation + LLVM compilation), and the
  code-generation + LLVM time that ``dr.kernel_history`` reports for it;
- run: the fastest and the median wall time of ``--repeats`` further renders
  (interleaved round-robin so that load drift hits every BSDF alike), each
  ended by ``dr.eval`` and ``dr.sync_thread`` (launches are asynchronous).
  The target is judged on the fastest run: on a shared machine other
  processes only ever add time, so the minimum is the least disturbed
  estimate; the median ratio is printed beside it.

The compile time is the first render's wall time minus the fastest warm
render.

Dr.Jit keeps compiled kernels in ``~/.drjit``; by default HOME points at a
fresh temporary folder first so that compile times are real compilations
(``--warm-cache`` keeps the user's cache).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

TARGET = 1.10


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--warm-cache", action="store_true", help="keep Dr.Jit's disk kernel cache")
    args = ap.parse_args(argv)

    if not args.warm_cache:  # before drjit is imported: its cache folder comes from HOME
        os.environ["HOME"] = tempfile.mkdtemp(prefix="bench-cooktorrance-")

    import drjit as dr

    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")

    model = {"alpha": 0.2, "material": "Au"}
    pairs = {  # name: (bsdf, its baseline)
        "roughconductor/beckmann": ({"type": "roughconductor", "distribution": "beckmann", **model}, None),
        "cooktorrance/beckmann": ({"type": "cooktorrance", "distribution": "beckmann", **model},
                                  "roughconductor/beckmann"),
        "roughconductor/ggx": ({"type": "roughconductor", "distribution": "ggx", **model}, None),
        "cooktorrance/ggx": ({"type": "cooktorrance", "distribution": "ggx", **model}, "roughconductor/ggx"),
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
    for name, (bsdf, _) in pairs.items():
        scenes[name] = s = scene(bsdf)
        dr.kernel_history()  # clear
        t0 = time.perf_counter()
        render(s, 0)
        first = time.perf_counter() - t0
        hist = dr.kernel_history([dr.KernelType.JIT])
        results[name] = dict(first=first, runs=[], kernels=len(hist),
                             jit_ms=sum(k.get("codegen_time", 0.0) + k.get("backend_time", 0.0) for k in hist),
                             hits=sum(1 for k in hist if k.get("cache_hit")))
    for i in range(args.repeats):
        for name, s in scenes.items():
            t0 = time.perf_counter()
            render(s, i + 1)
            results[name]["runs"].append(time.perf_counter() - t0)
    dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    for r in results.values():
        r["run"] = min(r["runs"])
        r["median"] = statistics.median(r["runs"])
        r["compile"] = r["first"] - r["run"]

    print(f"bench_cooktorrance: {args.res}x{args.res}, {args.spp} spp, path max_depth 4, llvm_ad_rgb, "
          f"{os.cpu_count()} CPUs, mitsuba {mi.__version__}, drjit {dr.__version__}, "
          f"{'warm' if args.warm_cache else 'empty'} kernel cache")
    print(f"{'bsdf':<26}{'compile s':>10}{'(jit ms)':>10}{'run s':>8}{'median s':>10}"
          f"{'compile/base':>14}{'run/base':>10}{'median/base':>13}")
    worst = 0.0
    for name, (_, base_name) in pairs.items():
        r = results[name]
        base = results[base_name or name]
        ratio = r["run"] / base["run"]
        if base_name:
            worst = max(worst, ratio)
        print(f"{name:<26}{r['compile']:>10.3f}{r['jit_ms']:>10.1f}{r['run']:>8.3f}{r['median']:>10.3f}"
              f"{r['compile'] / base['compile']:>14.2f}{ratio:>10.2f}{r['median'] / base['median']:>13.2f}"
              + (f"  ({r['hits']}/{r['kernels']} kernels from cache)" if r["hits"] else ""))
    print(f"run-time target <= {TARGET:.2f}x roughconductor: {'met' if worst <= TARGET else 'NOT met'} "
          f"(worst {worst:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
