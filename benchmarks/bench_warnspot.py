"""warnspot against Mitsuba's built-in spot at equal spp on the same scene.

Run: .venv/bin/python benchmarks/bench_warnspot.py [--res 256] [--spp 64] [--reps 7]

Both lights sit at the same place with the same cone (spot: cutoff 35 deg,
beam_width 25 deg; warnspot: exponent 4, cutoff 35 deg) over a floor, a sphere
and a cube. Each (integrator, light) pair is rendered once to compile its
kernel, then the pairs are timed in alternation (dr.eval + dr.sync_thread).
Reported: the minimum and the median over the repetitions and the ratio
warnspot / spot of each, measured in this one run on this machine. On a shared
machine the minimum is the robust figure (other load only ever adds time).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import steradian


def scene_dict(mi, light: str, integrator: str, res: int, spp: int):
    to_world = mi.ScalarTransform4f().look_at(origin=[0.5, -1.0, 3.0], target=[0.0, 0.2, 0.0], up=[0, 0, 1])
    if light == "spot":
        emitter = {"type": "spot", "intensity": {"type": "rgb", "value": 10.0}, "cutoff_angle": 35.0,
                   "beam_width": 25.0, "to_world": to_world}
    else:
        emitter = {"type": "warnspot", "intensity": {"type": "rgb", "value": 10.0}, "exponent": 4.0,
                   "cutoff_angle": 35.0, "to_world": to_world}
    return {
        "type": "scene",
        "integrator": {"type": integrator, **({} if integrator == "direct" else {"max_depth": 4})},
        "sensor": {"type": "perspective", "fov": 45,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, -5, 3.5], target=[0, 0, 0.5], up=[0, 0, 1]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(5),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}},
        "ball": {"type": "sphere", "center": [-0.8, 0.3, 0.7], "radius": 0.7,
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.3, 0.3]}}},
        "box": {"type": "cube", "to_world": mi.ScalarTransform4f().translate([0.9, 0.4, 0.4]).scale(0.4),
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.6, 0.3]}}},
        "light": emitter,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--reps", type=int, default=11)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    args = ap.parse_args()

    mi = steradian.set_variant(args.variant)
    import drjit as dr

    def timed(scene, seed):
        t0 = time.perf_counter()
        img = mi.render(scene, seed=seed, spp=args.spp)
        dr.eval(img)
        dr.sync_thread()
        return time.perf_counter() - t0

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"variant {args.variant}; {args.res}x{args.res}, {args.spp} spp, {args.reps} repetitions; "
          f"load average {os.getloadavg()[0]:.1f}")
    for integrator in ("path", "direct", "ptracer"):
        scenes = {light: mi.load_dict(scene_dict(mi, light, integrator, args.res, args.spp))
                  for light in ("spot", "warnspot")}
        first = {light: timed(s, 0) for light, s in scenes.items()}  # includes the kernel compile
        times = {light: [] for light in scenes}
        for rep in range(args.reps):
            for light, s in scenes.items():  # alternate, so drifts hit both alike
                times[light].append(timed(s, rep + 1))
        med = {light: statistics.median(t) for light, t in times.items()}
        best = {light: min(t) for light, t in times.items()}
        print(f"{integrator:8s} min: spot {best['spot'] * 1e3:7.1f} ms, warnspot {best['warnspot'] * 1e3:7.1f} ms, "
              f"ratio {best['warnspot'] / best['spot']:.3f} | median: spot {med['spot'] * 1e3:7.1f} ms, "
              f"warnspot {med['warnspot'] * 1e3:7.1f} ms, ratio {med['warnspot'] / med['spot']:.3f} "
              f"| first call incl. compile: {first['spot']:.2f} s vs {first['warnspot']:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
