"""Shared timing harness of the BSDF benchmarks (bench_bsdf.py, bench_cooktorrance.py).

One scene (a sphere on a diffuse floor, one point light and a dim constant
environment, ``path`` with max_depth 4) with the sphere's BSDF swapped, every
variant rendered in one process. Per BSDF:

- compile: the first render's wall time minus the fastest warm render
  (Python tracing + code generation + LLVM), and the code-generation + LLVM
  time that ``dr.kernel_history`` reports for that first render;
- run: the fastest ("min") and the median of ``repeats`` warm renders,
  interleaved round-robin so that drift of the machine's load hits every
  BSDF alike, each ended by ``dr.eval`` + ``dr.sync_thread`` (launches are
  asynchronous). Targets are judged on the fastest run: other processes only
  ever add time, so the minimum is the least disturbed estimate.

Dr.Jit keeps compiled kernels in ``~/.drjit``; :func:`isolate_kernel_cache`
points HOME at a fresh folder before drjit is imported, so that compile
times are real compilations, not disk-cache hits.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time


def isolate_kernel_cache(prefix: str) -> None:
    """Call before importing drjit: its cache folder comes from HOME."""
    os.environ["HOME"] = tempfile.mkdtemp(prefix=prefix)


def sphere_scene(mi, bsdf: dict, res: int, spp: int):
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 4},
        "sensor": {"type": "perspective", "fov": 35,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 1.5, 5], target=[0, 0.8, 0], up=[0, 1, 0]),
                   "sampler": {"type": "independent", "sample_count": spp},
                   "film": {"type": "hdrfilm", "width": res, "height": res}},
        "sphere": {"type": "sphere", "center": [0, 1, 0], "radius": 1.0, "bsdf": bsdf},
        "floor": {"type": "rectangle", "bsdf": {"type": "diffuse"},
                  "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(10)},
        "light": {"type": "point", "position": [3, 5, 5], "intensity": 60.0},
        "env": {"type": "constant", "radiance": 0.05},
    })


def time_bsdfs(mi, bsdfs: dict[str, dict], res: int, spp: int, repeats: int) -> dict[str, dict]:
    """Render the sphere scene once per BSDF (compile), then ``repeats`` times round-robin."""
    import drjit as dr

    def render(s, seed):
        img = mi.render(s, spp=spp, seed=seed)
        dr.eval(img)
        dr.sync_thread()

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    results, scenes = {}, {}
    for name, bsdf in bsdfs.items():
        scenes[name] = s = sphere_scene(mi, bsdf, res, spp)
        dr.kernel_history()  # clear
        t0 = time.perf_counter()
        render(s, 0)
        first = time.perf_counter() - t0
        hist = dr.kernel_history([dr.KernelType.JIT])
        results[name] = dict(first=first, runs=[], kernels=len(hist),
                             jit_ms=sum(k.get("codegen_time", 0.0) + k.get("backend_time", 0.0) for k in hist),
                             hits=sum(1 for k in hist if k.get("cache_hit")))
    for i in range(repeats):
        for name, s in scenes.items():
            t0 = time.perf_counter()
            render(s, i + 1)
            results[name]["runs"].append(time.perf_counter() - t0)
    dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    for r in results.values():
        r["min"] = min(r["runs"])
        r["median"] = statistics.median(r["runs"])
        r["compile"] = r["first"] - r["min"]
    return results


def print_table(results: dict[str, dict], baseline_of: dict[str, str], width: int = 26) -> float:
    """Print the ratios against each BSDF's baseline; return the worst min-run ratio."""
    print(f"{'bsdf':<{width}}{'compile s':>10}{'(jit ms)':>10}{'min s':>8}{'median s':>10}"
          f"{'compile/base':>14}{'min/base':>10}{'median/base':>13}")
    worst = 0.0
    for name, r in results.items():
        base_name = baseline_of.get(name)
        base = results[base_name or name]
        ratio = r["min"] / base["min"]
        if base_name:
            worst = max(worst, ratio)
        print(f"{name:<{width}}{r['compile']:>10.3f}{r['jit_ms']:>10.1f}{r['min']:>8.3f}{r['median']:>10.3f}"
              f"{r['compile'] / base['compile']:>14.2f}{ratio:>10.2f}{r['median'] / base['median']:>13.2f}"
              + (f"  ({r['hits']}/{r['kernels']} kernels from cache)" if r["hits"] else ""))
    return worst


def main(name: str, doc: str, make_bsdfs, baseline_label: str, argv=None, width: int = 26) -> int:
    """The command line every BSDF benchmark shares.

    ``make_bsdfs(mi) -> (bsdfs, baseline_of)``: the BSDF dicts by name and,
    for each one judged, the name of its built-in baseline.
    """
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--warm-cache", action="store_true", help="keep Dr.Jit's disk kernel cache")
    args = ap.parse_args(argv)
    if not args.warm_cache:
        isolate_kernel_cache(f"{name}-")

    import drjit as dr

    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")
    bsdfs, baseline_of = make_bsdfs(mi)
    results = time_bsdfs(mi, bsdfs, args.res, args.spp, args.repeats)
    print(f"{name}: {args.res}x{args.res}, {args.spp} spp, {args.repeats} repeats, path max_depth 4, "
          f"llvm_ad_rgb, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, mitsuba {mi.__version__}, "
          f"drjit {dr.__version__}, {'warm' if args.warm_cache else 'empty'} kernel cache")
    worst = print_table(results, baseline_of, width=width)
    target = 1.10
    print(f"run-time target <= {target:.2f}x {baseline_label} (fastest run): "
          f"{'met' if worst <= target else 'NOT met'} (worst {worst:.2f}x)")
    return 0
